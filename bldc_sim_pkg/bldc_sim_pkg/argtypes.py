"""Typed argparse helpers shared by the terminal commands (in the manner of rosbag2_py's): each
turns a flag's text into a value or raises ArgumentTypeError, so a user's mistake ends as one
line and exit code 2, never a traceback; and the old spellings of renamed flags, kept for one
release.

At the package root, below every layer that parses a command line.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable
from typing import Any, TypeVar

# One parser for the nodes and the commands of both packages: one-line errors, negative numbers
# as values (the commutator package's, the lower of the two).
from bldc_commutator_pkg.command_line import OneLineParser as OneLineParser
from bldc_commutator_pkg.command_line import split_ros_args as split_ros_args
from bldc_commutator_pkg.interface.specs import Spec

Number = TypeVar('Number', int, float)


class UsageError(Exception):
    """A user's mistake found after parsing: reported in one line, exit code 2 (`user_error`)."""


def finite_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'not a number: {text!r}') from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f'must be finite, got {text!r}')
    return value


def whole_number(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'not a whole number: {text!r}') from None


def above_zero(parse: Callable[[str], Number], *, or_zero: bool) -> Callable[[str], Number]:
    """`parse` that also refuses values below 0 (and 0 itself unless `or_zero`)."""

    def parse_signed(text: str) -> Number:
        value = parse(text)
        if value < 0 or (value == 0 and not or_zero):
            raise argparse.ArgumentTypeError(f'must be {">=" if or_zero else ">"} 0, got '
                                             f'{text!r}')
        return value

    parse_signed.__name__ = f'{"nonnegative" if or_zero else "positive"}_{parse.__name__}'
    return parse_signed


positive_float = above_zero(finite_float, or_zero=False)
nonnegative_float = above_zero(finite_float, or_zero=True)
positive_int = above_zero(whole_number, or_zero=False)
nonnegative_int = above_zero(whole_number, or_zero=True)


def at_most(parse: Callable[[str], Number], high: Number) -> Callable[[str], Number]:
    """`parse` (one of the helpers above) that also refuses values above `high`."""

    def parse_at_most(text: str) -> Number:
        value = parse(text)
        if value > high:
            raise argparse.ArgumentTypeError(f'must be <= {high:g}, got {text!r}')
        return value

    parse_at_most.__name__ = parse.__name__
    return parse_at_most


def spec_rule(spec: Spec, value: float, owner: str = '') -> str | None:
    """None if `value` is in the range of `spec`, else what the flag must be: its range and
    unit, and with `owner` (a node) the parameter of it that the flag sets."""
    if spec.in_range(value):
        return None
    unit = '' if spec.unit in ('', '-') else f' {spec.unit}'
    text = spec.range_text().removesuffix(', whole')
    rule = f'must be {text}' if text[0] in '<>' else f'must be in {text}'
    return f'{rule}{unit}' + (f' (the {owner}\'s {spec.name})' if owner else '')


def spec_value(spec: Spec | Callable[[], Spec], owner: str = '') -> Callable[[str], float]:
    """A flag's number, checked by the range of `spec` (or of the spec a function gives, for
    one whose module is slow to import): with `owner`, the node parameter the flag sets, so
    the limits are the node's, and named in the error."""

    def parse_by_spec(text: str) -> float:
        value = (whole_number if resolved().kind is int else finite_float)(text)
        rule = spec_rule(resolved(), value, owner)
        if rule:
            raise argparse.ArgumentTypeError(f'{rule}, got {text!r}')
        return value

    def resolved() -> Spec:
        return spec if isinstance(spec, Spec) else spec()

    parse_by_spec.__name__ = 'number'
    return parse_by_spec


def remap(text: str) -> tuple[str, str]:
    old, sep, new = text.partition(':=')
    if not sep or not old or not new:
        raise argparse.ArgumentTypeError(f'{text!r} is not old:=new')
    return old, new


def user_error(prog: str, error: Exception | str) -> int:
    """Report a user's mistake found after parsing as argparse does: one line, exit code 2."""
    print(f'{prog}: error: {error}', file=sys.stderr)
    return 2


class DeprecatedAlias(argparse.Action):
    """The old spelling of a renamed flag: not in --help, stores into `dest` as the new flag
    would, and says on stderr what to write instead (old spellings last one release)."""

    def __init__(self, option_strings: list[str], dest: str, *, instead: str,
                 **kwargs: Any) -> None:
        self.instead = instead
        kwargs.setdefault('default', argparse.SUPPRESS)     # the new flag's default stands
        super().__init__(option_strings, dest, help=argparse.SUPPRESS, **kwargs)

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace,
                 values: Any, option_string: str | None = None) -> None:
        warn_deprecated(parser.prog, option_string or self.dest, self.instead)
        setattr(namespace, self.dest, values)


def add_deprecated_alias(parser: argparse.ArgumentParser, old: str, *, dest: str,
                         instead: str, **kwargs: Any) -> None:
    """Accept `old` (e.g. '--out') as a hidden alias filling `dest`; kwargs as add_argument's."""
    parser.add_argument(old, dest=dest, action=DeprecatedAlias, instead=instead, **kwargs)


def warn_deprecated(prog: str, old: str, instead: str) -> None:
    print(f'{prog}: warning: {old} is deprecated and goes in the next release; use {instead}',
          file=sys.stderr)
