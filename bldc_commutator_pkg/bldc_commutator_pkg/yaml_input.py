"""YAML and files that a user gives, read within limits: the one loader of every tool and node.

What comes from a user's command line (a message's VALUES, a parameter's VALUE, a config, a
motor file, a --params-file) may be a mistake or hostile. Everything here is refused in one
line (`InputError`, naming the argument or file and what is wrong) before it can cost more than
a fraction of a second or a few megabytes:

- `read_file`: a regular file only (a FIFO would block for ever, /dev/zero never ends, a
  directory is no text), at most MAX_FILE_BYTES, UTF-8;
- `load`: text without surrogates (what an undecodable byte of a command line becomes), at
  most MAX_DEPTH levels of nesting (PyYAML's composer recurses) and MAX_NODES nodes, an alias
  counted as the whole node it repeats, so an alias bomb ("billion laughs") is refused before
  it is expanded; a recursive alias or an anchor given twice is refused too. Tags: the plain
  ones only (!!str, !!int, !!float, !!bool, !!null, !!timestamp, !!seq, !!map), each value
  checked (`!!float abc`, `!!bool maybe`, a date 2001-13-45 and an integer beyond Python's
  4300 digits are one error naming the value and where it is); any other tag is refused. A key
  given twice in a mapping is refused (YAML would keep the last silently);
- `load_file`: both.

Values are read as ros2 reads them (YAML 1.1: `120` an integer, `120.0` a float, `true` a
bool, `abc` a string, `2001-12-14` a date), and also YAML 1.2's exponent floats (`1e300`,
`-2.5E-3`) and bare `nan`, `inf` and `-inf` as floats, as rcl types a parameter. A float
literal beyond a double (`1e400`) is an `OverflowedFloat` (inf, with its text) for the caller
to refuse.

The events are checked first (libyaml's parser, iterative), then the document is loaded; both
in C where PyYAML has libyaml. No ROS here: the nodes use it before rclpy reads their
--params-file, the terminal commands and the plant's parameter files too.
"""

from __future__ import annotations

import os
import re
import stat
import sys
from pathlib import Path
from typing import Any

import yaml
from yaml.constructor import ConstructorError

MAX_FILE_BYTES = 1 << 20     # a motor file is 3 kB, a dumped params file of both nodes 5 kB
MAX_DEPTH = 64               # a params file nests 4 deep, a message 10
MAX_NODES = 20_000           # 0.1-0.3 s and 10 MB to load; an alias counts as the node it
                             # repeats (a command line holds at most 128 kB)
# rcl's params-file parser takes quadratic time (30,000 keys 1.6 s, 300,000 list items 180 s
# measured): a file it is to read is held to fewer nodes.
MAX_RCL_NODES = 10_000
_TAG = 'tag:yaml.org,2002:'
# The tags accepted, and what a node of each must be (for the message about a bad value).
KINDS = {'str': 'a string', 'int': 'an integer', 'float': 'a float',
         'bool': 'a bool (true or false)', 'null': 'null', 'timestamp': 'a date or time',
         'seq': 'a list', 'map': 'a mapping'}
ACCEPTED_TAGS = frozenset(_TAG + name for name in KINDS) | {'!'}
_BASE: Any = getattr(yaml, 'CSafeLoader', yaml.SafeLoader)
_COLLECTION_START = (yaml.SequenceStartEvent, yaml.MappingStartEvent)
_COLLECTION_END = (yaml.SequenceEndEvent, yaml.MappingEndEvent)


class InputError(Exception):
    """Input refused: one line naming where it came from and what is wrong."""


class OverflowedFloat(float):
    """A float literal beyond a double's range (1e400): inf to Python, refused as a value."""

    text = ''


def _short_tag(tag: str) -> str:
    return '!!' + tag[len(_TAG):] if tag.startswith(_TAG) else tag


def _shown(value: object, limit: int = 40) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[:limit - 4] + "...'"


class Loader(_BASE):
    """PyYAML's safe loader (libyaml's parser where there is one), with YAML 1.2's exponent
    floats and bare nan/inf as floats, every value checked and keys unique."""

    def construct_object(self, node: yaml.Node, deep: bool = False) -> Any:
        try:
            return super().construct_object(node, deep)
        except (ValueError, KeyError, TypeError, OverflowError) as exc:
            raise ConstructorError(None, None, _bad_value(self, node, exc), node.start_mark
                                   ) from None

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict:
        seen: dict[Any, yaml.Mark] = {}
        for key_node, _ in node.value:
            if key_node.tag == _TAG + 'merge':
                continue
            key = self.construct_object(key_node)
            try:
                first = seen.get(key)
            except TypeError:           # unhashable: PyYAML names it below
                continue
            if first is not None:
                second = key_node.start_mark
                where = (f'columns {first.column + 1} and {second.column + 1}'
                         if first.line == second.line
                         else f'lines {first.line + 1} and {second.line + 1}')
                raise ConstructorError(None, None, f'key {_shown(key)} is given twice ({where})')
            seen[key] = key_node.start_mark
        return super().construct_mapping(node, deep)

    def construct_yaml_float(self, node: yaml.ScalarNode) -> float:
        value = super().construct_yaml_float(node)
        if value in (float('inf'), float('-inf')) and 'inf' not in str(node.value).lower():
            overflowed = OverflowedFloat(value)
            overflowed.text = str(node.value)
            return overflowed
        return value


Loader.add_constructor(_TAG + 'float', Loader.construct_yaml_float)
Loader.add_constructor(_TAG + 'value', Loader.construct_yaml_str)   # a plain '=': text
Loader.add_implicit_resolver(
    _TAG + 'float',
    re.compile(r'''^(?:[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+
                  |[-+]?\.[0-9_]+[eE][-+]?[0-9]+
                  |[-+]?(?:[iI][nN][fF](?:[iI][nN][iI][tT][yY])?)
                  |[nN][aA][nN])$''', re.X),
    list('-+0123456789.iInN'))


def _bad_value(loader: Loader, node: yaml.Node, exc: Exception) -> str:
    """What is wrong with a scalar its tag's constructor refused: the tag is named where it
    was written, not where YAML read the plain text so (a date 2001-13-45)."""
    name = node.tag[len(_TAG):] if node.tag.startswith(_TAG) else node.tag
    value = node.value if isinstance(node.value, str) else ''
    implicit = loader.resolve(yaml.ScalarNode, value, (True, False)) == node.tag
    reason = ''
    if 'digits' in str(exc):
        reason = f' (more than {sys.get_int_max_str_digits()} digits)'
    elif name == 'timestamp':
        reason = f' ({exc})'               # month must be in 1..12
    if implicit:
        reason = reason[:-1] + '; quoted, it is text)' if reason else ' (quoted, it is text)'
    tag = '' if implicit else _short_tag(node.tag) + ' '
    return f'{tag}{_shown(value)} is not {KINDS.get(name, name)}{reason}'


def _place(mark: Any) -> str:
    return f'line {mark.line + 1}, column {mark.column + 1}'


def _where(mark: Any, text: str) -> str:
    """' at column C' (one-line text), ' at line L, column C', or ' at the end'."""
    if mark is None:
        return ''
    if mark.index >= len(text.rstrip('\n')):
        return ' at the end'
    if '\n' not in text.rstrip('\n'):
        return f' at column {mark.column + 1}'
    return f' at {_place(mark)}'


def _check_events(text: str, what: str, max_nodes: int, max_depth: int) -> None:
    """Depth, node count (aliases counted expanded), anchors and tags, from the parser's
    events: nothing is built, so nothing can blow up here."""
    nodes = 0
    depth = 0
    sizes: dict[str, int] = {}                   # anchor -> nodes of its finished node
    open_collections: list[tuple[str | None, int]] = []     # (anchor, nodes before it)
    for event in yaml.parse(text, Loader=Loader):
        if isinstance(event, yaml.AliasEvent):
            anchor = event.anchor
            if anchor not in sizes:
                recursive = any(a == anchor for a, _ in open_collections)
                raise InputError(f'{what}: {"recursive" if recursive else "undefined"} alias '
                                 f'*{anchor}{_where(event.start_mark, text)}')
            nodes += sizes[anchor]
        elif isinstance(event, (yaml.ScalarEvent, *_COLLECTION_START)):
            tag = event.tag
            if tag is not None and tag not in ACCEPTED_TAGS:
                raise InputError(f'{what}: tag {_short_tag(tag)} is not accepted'
                                 f'{_where(event.start_mark, text)} (the tags taken: '
                                 f'{", ".join("!!" + k for k in KINDS)})')
            anchor = event.anchor
            if anchor is not None and (anchor in sizes or any(
                    a == anchor for a, _ in open_collections)):
                raise InputError(f'{what}: anchor &{anchor} is given twice'
                                 f'{_where(event.start_mark, text)}')
            if isinstance(event, yaml.ScalarEvent):
                nodes += 1
                if anchor is not None:
                    sizes[anchor] = 1
            else:
                depth += 1
                if depth > max_depth:
                    raise InputError(f'{what}: YAML nested more than {max_depth} levels deep'
                                     f'{_where(event.start_mark, text)}')
                open_collections.append((anchor, nodes))
                nodes += 1
        elif isinstance(event, _COLLECTION_END):
            depth -= 1
            anchor, before = open_collections.pop()
            if anchor is not None:
                sizes[anchor] = nodes - before
        if nodes > max_nodes:
            raise InputError(f'{what}: more than {max_nodes} YAML nodes (an alias counts as '
                             'the node it repeats); not loaded')


def check_text(text: str, what: str) -> None:
    """Text that UTF-8 can hold: an undecodable byte of a command line arrives as a lone
    surrogate (PEP 383), which neither libyaml nor a ROS string takes."""
    try:
        text.encode('utf-8')
    except UnicodeEncodeError as exc:
        char = ord(text[exc.start])
        shown = (f'the byte 0x{char - 0xDC00:02x}' if 0xDC80 <= char <= 0xDCFF
                 else f'the lone surrogate U+{char:04X}')
        raise InputError(f'{what}: not UTF-8 text ({shown} at character {exc.start + 1})'
                         ) from None


def load(text: str, what: str, *, max_nodes: int = MAX_NODES,
         max_depth: int = MAX_DEPTH) -> Any:
    """The value of YAML `text` (None for an empty one); InputError naming `what` (e.g.
    'VALUES' or 'config x.yaml') for text that is not YAML or is beyond the limits."""
    if len(text) > MAX_FILE_BYTES:
        raise InputError(f'{what}: {len(text)} characters of YAML, more than the '
                         f'{MAX_FILE_BYTES} taken; not loaded')
    check_text(text, what)
    try:
        _check_events(text, what, max_nodes, max_depth)
        return yaml.load(text, Loader=Loader)   # noqa: S506 (a safe loader)
    except ConstructorError as exc:      # a value its tag refuses, a key given twice
        raise InputError(f'{what}: {exc.problem}{_where(exc.problem_mark, text)}') from None
    except yaml.MarkedYAMLError as exc:
        problem = exc.problem or exc.context or type(exc).__name__
        context = (f' ({exc.context}{_where(exc.context_mark, text)})'
                   if exc.problem and exc.context and exc.context_mark else '')
        raise InputError(f'{what} is not YAML: {problem}{_where(exc.problem_mark, text)}'
                         f'{context}') from None
    except yaml.reader.ReaderError as exc:       # a character YAML does not allow
        raise InputError(f'{what} is not YAML: {exc.reason} (#x{exc.character:04x}) at '
                         f'character {exc.position + 1}') from None
    except yaml.YAMLError as exc:
        raise InputError(f'{what} is not YAML: {" ".join(str(exc).split())}') from None


def _file_kind(mode: int) -> str:
    kinds = ((stat.S_ISDIR, 'a directory'), (stat.S_ISFIFO, 'a FIFO (named pipe)'),
             (stat.S_ISCHR, 'a character device'), (stat.S_ISBLK, 'a block device'),
             (stat.S_ISSOCK, 'a socket'))
    return next((name for test, name in kinds if test(mode)), 'not a regular file')


def read_file(path: str | os.PathLike[str], what: str, *,
              max_bytes: int = MAX_FILE_BYTES) -> str:
    """The UTF-8 text of a regular file of at most `max_bytes`; InputError naming `what`
    otherwise. Opened without blocking, so a FIFO is refused rather than waited on."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_NOCTTY | os.O_CLOEXEC)
    except OSError as exc:
        raise InputError(f'{what}: {(exc.strerror or type(exc).__name__).lower()}') from None
    except ValueError:                   # a NUL in the name
        raise InputError(f'{what}: not a file name') from None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise InputError(f'{what}: {_file_kind(info.st_mode)}, not a regular file')
        if info.st_size > max_bytes:
            raise InputError(f'{what}: {info.st_size} bytes, more than the {max_bytes} taken')
        chunks = []
        left = max_bytes + 1            # a file can grow, or say 0 (/proc): read bounded
        while left > 0:
            chunk = os.read(fd, min(left, 1 << 16))
            if not chunk:
                break
            chunks.append(chunk)
            left -= len(chunk)
        if left <= 0:
            raise InputError(f'{what}: more than the {max_bytes} bytes taken')
    except OSError as exc:
        raise InputError(f'{what}: {(exc.strerror or type(exc).__name__).lower()}') from None
    finally:
        os.close(fd)
    data = b''.join(chunks)
    try:
        return data.decode('utf-8')
    except UnicodeDecodeError as exc:
        raise InputError(f'{what}: not UTF-8 text (the byte 0x{data[exc.start]:02x} at offset '
                         f'{exc.start})') from None


def load_file(path: str | os.PathLike[str], what: str | None = None, *,
              max_nodes: int = MAX_NODES, max_depth: int = MAX_DEPTH) -> Any:
    """The YAML document of a file, read and loaded within the limits; InputError naming
    `what` (default: the path)."""
    what = str(Path(path)) if what is None else what
    return load(read_file(path, what), what, max_nodes=max_nodes, max_depth=max_depth)
