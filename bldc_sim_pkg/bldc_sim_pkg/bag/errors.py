"""The one exception of the bag layer: a user-facing problem, said in one line."""


class BagError(Exception):
    """A bag that cannot be used as asked (missing, truncated, corrupt, not a rosbag2 bag,
    already there when recording). Its text is one line meant for the terminal."""
