"""ROS 2 message definitions (.msg) read and parsed, without rclpy.

Where definitions come from:
- the installed interface packages: `<prefix>/share/<pkg>/msg/<Type>.msg` and `<Type>.json`
  (the RIHS01 type hashes), under the venv and every AMENT_PREFIX_PATH entry; `make` installs
  bldc_interfaces there as the ROS wheels install common_interfaces;
- a `ros2msg` schema, as rosbag2 writes it into a bag: the type's `.msg` text, then for every
  nested type a line of 80 `=`, `MSG: pkg/Type` and that type's text (`Definitions.from_schema`).

`Definition` holds a type's fields and constants in order; the CDR codec (cdr.py) is compiled
from it, so the .msg files the rosidl generators build the ROS types from are also what this
project's own encoders and decoders follow.
"""

from __future__ import annotations

import functools
import json
import os
import re
import sys
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

__all__ = ['PRIMITIVES', 'SEPARATOR', 'Constant', 'Definition', 'DefinitionError',
           'Definitions', 'Field', 'INSTALLED', 'installed_text', 'message_definition',
           'nested_types', 'split_type', 'type_hash']

# Primitive types: their struct code and size (CDR aligns each to its size). char is a uint8 in
# ROS 2, byte an octet.
PRIMITIVES: dict[str, tuple[str, int]] = {
    'bool': ('?', 1), 'byte': ('B', 1), 'char': ('B', 1), 'int8': ('b', 1), 'uint8': ('B', 1),
    'int16': ('h', 2), 'uint16': ('H', 2), 'int32': ('i', 4), 'uint32': ('I', 4),
    'int64': ('q', 8), 'uint64': ('Q', 8), 'float32': ('f', 4), 'float64': ('d', 8),
}
STRINGS = frozenset({'string', 'wstring'})
SEPARATOR = '=' * 80
_NAME = r'[A-Za-z][A-Za-z0-9_]*'
_FIELD = re.compile(rf'^(?P<type>{_NAME}(?:/{_NAME}){{0,2}})(?P<strbound><=\d+)?'
                    rf'(?P<array>\[(?P<arraybound><=)?(?P<size>\d*)\])?\s+(?P<name>{_NAME})'
                    r'(?:\s*(?P<eq>=)?\s*(?P<value>.*))?$')


class DefinitionError(ValueError):
    """A definition that is missing, malformed or refers to a type not known."""


@dataclass(frozen=True)
class Field:
    """One field: `type` is a primitive, string/wstring, or a message 'pkg/msg/Type'."""

    name: str
    type: str
    length: int | None = None          # a fixed array of this many elements
    sequence: bool = False             # a sequence (bounded by `bound` when not None)
    bound: int | None = None
    string_bound: int | None = None
    default: Any = None

    @property
    def is_message(self) -> bool:
        return self.type not in PRIMITIVES and self.type not in STRINGS


@dataclass(frozen=True)
class Constant:
    name: str
    type: str
    value: Any


@dataclass(frozen=True)
class Definition:
    """A message type: its name ('pkg/msg/Type'), fields and constants, in order."""

    name: str
    fields: tuple[Field, ...]
    constants: tuple[Constant, ...] = ()

    def constant(self, name: str) -> Any:
        for c in self.constants:
            if c.name == name:
                return c.value
        raise KeyError(f'{self.name} has no constant {name}')


def split_type(msgtype: str) -> tuple[str, str]:
    """'pkg/msg/Type' or 'pkg/Type' -> ('pkg', 'Type')."""
    parts = msgtype.split('/')
    if len(parts) == 3 and parts[1] == 'msg':
        return parts[0], parts[2]
    if len(parts) == 2:
        return parts[0], parts[1]
    raise DefinitionError(f'bad message type name {msgtype!r} (expected pkg/msg/Type)')


def full_name(msgtype: str) -> str:
    pkg, name = split_type(msgtype)
    return f'{pkg}/msg/{name}'


def _literal(text: str, type_: str) -> Any:
    text = text.strip()
    if type_ in STRINGS:
        if len(text) >= 2 and text[0] == text[-1] and text[0] in '"\'':
            return text[1:-1]
        return text
    if type_ == 'bool':
        if text.lower() in ('true', '1'):
            return True
        if text.lower() in ('false', '0'):
            return False
        raise DefinitionError(f'bad bool literal {text!r}')
    try:
        return float(text) if type_.startswith('float') else int(text, 0)
    except ValueError:
        raise DefinitionError(f'bad {type_} literal {text!r}') from None


def parse(msgtype: str, text: str) -> Definition:
    """The definition of `msgtype` ('pkg/msg/Type') from its .msg text."""
    pkg, _ = split_type(msgtype)
    fields: list[Field] = []
    constants: list[Constant] = []
    for number, raw in enumerate(text.splitlines(), 1):
        line = raw.split('#', 1)[0].strip()
        if not line:
            continue
        match = _FIELD.match(line)
        if match is None:
            raise DefinitionError(f'{msgtype}, line {number}: not a field or constant: '
                                  f'{raw.strip()!r}')
        type_ = match['type']
        if type_ == 'Header':
            type_ = 'std_msgs/msg/Header'
        elif type_ not in PRIMITIVES and type_ not in STRINGS:
            type_ = full_name(type_ if '/' in type_ else f'{pkg}/{type_}')
        value = match['value'] or None
        if match['eq']:
            if match['array'] or value is None:
                raise DefinitionError(f'{msgtype}, line {number}: a constant needs a scalar '
                                      f'type and a value')
            constants.append(Constant(match['name'], type_, _literal(value, type_)))
            continue
        length = sequence = bound = None
        if match['array']:
            size = match['size']
            if match['arraybound'] or not size:
                sequence, bound = True, int(size) if size else None
            else:
                length = int(size)
        string_bound = int(match['strbound'][2:]) if match['strbound'] else None
        default = None
        if value is not None and length is None and not sequence and type_ not in (
                'std_msgs/msg/Header',) and (type_ in PRIMITIVES or type_ in STRINGS):
            default = _literal(value, type_)
        fields.append(Field(match['name'], type_, length, bool(sequence), bound,
                            string_bound, default))
    return Definition(full_name(msgtype), tuple(fields), tuple(constants))


# -- where definitions come from -------------------------------------------------------------
def share_dirs() -> list[Path]:
    dirs = [Path(sys.prefix) / 'share']
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        if prefix and Path(prefix) / 'share' not in dirs:
            dirs.append(Path(prefix) / 'share')
    return dirs


def _interface_file(msgtype: str, suffix: str) -> Path:
    pkg, name = split_type(msgtype)
    for share in share_dirs():
        path = share / pkg / 'msg' / f'{name}{suffix}'
        if path.is_file():
            return path
    raise DefinitionError(f'no installed definition for {full_name(msgtype)} (looked for '
                          f'{pkg}/msg/{name}{suffix} under '
                          f'{", ".join(str(d) for d in share_dirs())})')


@functools.cache
def installed_text(msgtype: str) -> str:
    """The installed `.msg` text of `msgtype`."""
    return _interface_file(msgtype, '.msg').read_text()


@functools.cache
def type_hash(msgtype: str) -> str:
    """The RIHS01 type hash of `msgtype` from its installed `.json`, or '' if none."""
    try:
        data = json.loads(_interface_file(msgtype, '.json').read_text())
    except (DefinitionError, ValueError):
        return ''
    for entry in data.get('type_hashes', []):
        if entry.get('type_name') == full_name(msgtype):
            return str(entry.get('hash_string', ''))
    return ''


class Definitions:
    """Parsed definitions by type name, read from `texts` (type name -> .msg text) as they
    are asked for."""

    def __init__(self, texts: Callable[[str], str]) -> None:
        self._texts = texts
        self._parsed: dict[str, Definition] = {}

    def __call__(self, msgtype: str) -> Definition:
        name = full_name(msgtype)
        found = self._parsed.get(name)
        if found is None:
            try:
                text = self._texts(name)
            except (KeyError, OSError) as exc:
                raise DefinitionError(f'no definition of {name}: {exc}') from None
            found = self._parsed[name] = parse(name, text)
        return found

    @classmethod
    def from_schema(cls, msgtype: str, schema: str, fallback: Callable[[str], str] | None = None
                    ) -> Definitions:
        """The definitions a `ros2msg` schema holds (the type's, then each `MSG:` section's);
        types it lacks from `fallback` (e.g. installed_text), if given."""
        texts = {full_name(msgtype): ''}
        current = full_name(msgtype)
        lines: list[str] = []
        for line in schema.splitlines():
            if line.strip() == SEPARATOR:
                texts[current] = '\n'.join(lines)
                current, lines = '', []
            elif not current and line.startswith('MSG:'):
                current = full_name(line[4:].strip())
            else:
                lines.append(line)
        if current:
            texts[current] = '\n'.join(lines)

        def text(name: str) -> str:
            if name in texts:
                return texts[name]
            if fallback is None:
                raise KeyError('not in the schema')
            return fallback(name)
        return cls(text)


INSTALLED = Definitions(installed_text)


def nested_types(msgtype: str, definitions: Definitions = INSTALLED) -> list[str]:
    """Every message type `msgtype` uses, directly or not, in the order rosbag2 writes them
    (depth first, each once), as 'pkg/msg/Type'."""
    out: list[str] = []

    def visit(name: str) -> None:
        for f in definitions(name).fields:
            if f.is_message and f.type not in out:
                out.append(f.type)
                visit(f.type)
    visit(msgtype)
    return out


@functools.cache
def message_definition(msgtype: str) -> str:
    """The complete `ros2msg` schema text of an installed `msgtype`, as rosbag2 writes it."""
    parts = [installed_text(msgtype)]
    for dep in nested_types(msgtype):
        pkg, name = split_type(dep)
        parts.append(f'\n{SEPARATOR}\nMSG: {pkg}/{name}\n{installed_text(dep)}')
    return ''.join(parts)


def field_names(definition: Definition) -> Iterable[str]:
    return (f.name for f in definition.fields)
