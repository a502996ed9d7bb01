"""Typed argparse helpers shared by the terminal commands and the nodes' command lines (in the
manner of rosbag2_py's): each turns a flag's text into a value or raises ArgumentTypeError, so
a user's mistake ends as one line and exit code 2, never a traceback.

At the package root, below every layer that parses a command line (nodes and cli alike).
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable
from typing import NoReturn, TypeVar

Number = TypeVar('Number', int, float)


class OneLineParser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line on stderr (no usage block) and exit code 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f'{self.prog}: error: {message}\n')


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


def whole_number(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'not a whole number: {text!r}') from None


def positive_int(text: str) -> int:
    value = whole_number(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f'must be > 0, got {text!r}')
    return value


def nonnegative_int(text: str) -> int:
    value = whole_number(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f'must be >= 0, got {text!r}')
    return value


def at_most(parse: Callable[[str], Number], high: Number) -> Callable[[str], Number]:
    """`parse` (one of the helpers above) that also refuses values above `high`."""

    def parse_at_most(text: str) -> Number:
        value = parse(text)
        if value > high:
            raise argparse.ArgumentTypeError(f'must be <= {high:g}, got {text!r}')
        return value

    parse_at_most.__name__ = parse.__name__
    return parse_at_most


def remap(text: str) -> tuple[str, str]:
    old, sep, new = text.partition(':=')
    if not sep or not old or not new:
        raise argparse.ArgumentTypeError(f'{text!r} is not old:=new')
    return old, new


def split_ros_args(argv: list[str]) -> tuple[list[str], list[str]]:
    """(our arguments, ROS arguments from `--ros-args` on, with `--ros-args` itself)."""
    if '--ros-args' in argv:
        i = argv.index('--ros-args')
        return argv[:i], argv[i:]
    return argv, []


def user_error(prog: str, error: Exception | str) -> int:
    """Report a user's mistake found after parsing as argparse does: one line, exit code 2."""
    print(f'{prog}: error: {error}', file=sys.stderr)
    return 2
