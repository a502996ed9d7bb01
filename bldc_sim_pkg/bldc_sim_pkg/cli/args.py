"""Typed argparse helpers shared by the terminal commands (in the manner of rosbag2_py's).

Each turns a flag's text into a value or raises argparse.ArgumentTypeError, so a user's
mistake ends as one line from argparse and exit code 2, never a traceback.
"""

from __future__ import annotations

import argparse
import math
import sys


def finite_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'not a number: {text!r}') from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f'must be finite, got {text!r}')
    return value


def positive_float(text: str) -> float:
    value = finite_float(text)
    if value <= 0.0:
        raise argparse.ArgumentTypeError(f'must be > 0, got {text!r}')
    return value


def nonnegative_float(text: str) -> float:
    value = finite_float(text)
    if value < 0.0:
        raise argparse.ArgumentTypeError(f'must be >= 0, got {text!r}')
    return value


def positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'not a whole number: {text!r}') from None
    if value <= 0:
        raise argparse.ArgumentTypeError(f'must be > 0, got {text!r}')
    return value


def user_error(prog: str, error: Exception | str) -> int:
    """Report a user's mistake found after parsing as argparse does: one line, exit code 2."""
    print(f'{prog}: error: {error}', file=sys.stderr)
    return 2
