"""Terminal commands (the only layer that knows about processes and the terminal)."""
