"""Message definitions and type hashes from the installed interface packages.

The ROS wheels install `<prefix>/share/<pkg>/msg/<Type>.msg` (the definition text) and
`<Type>.json` (`type_hashes`, RIHS01 strings). A `ros2msg` schema is the type's `.msg` text,
then for every nested type not yet written: a newline, a line of 80 `=`, `MSG: pkg/Type` and
that type's `.msg` text (as rosbag2 writes it).
"""

from __future__ import annotations

import functools
import json
import os
import re
import sys
from pathlib import Path

from .errors import BagError

PRIMITIVES = frozenset({
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
    'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring',
})
SEPARATOR = '=' * 80
_FIELD = re.compile(r'^\s*([A-Za-z][\w/]*)(?:<=\d+)?(?:\[[^\]]*\])?\s+([A-Za-z]\w*)(.*)$')


def _share_dirs() -> list[Path]:
    dirs = [Path(sys.prefix) / 'share']
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        if prefix:
            dirs.append(Path(prefix) / 'share')
    return dirs


def _split_type(msgtype: str) -> tuple[str, str]:
    """'pkg/msg/Type' or 'pkg/Type' -> ('pkg', 'Type')."""
    parts = msgtype.split('/')
    if len(parts) == 3 and parts[1] == 'msg':
        return parts[0], parts[2]
    if len(parts) == 2:
        return parts[0], parts[1]
    raise BagError(f'bad message type name {msgtype!r} (expected pkg/msg/Type)')


def _interface_file(msgtype: str, suffix: str) -> Path:
    pkg, name = _split_type(msgtype)
    for share in _share_dirs():
        path = share / pkg / 'msg' / f'{name}{suffix}'
        if path.is_file():
            return path
    raise BagError(f'no installed definition for {msgtype} (looked for {pkg}/msg/{name}{suffix} '
                   f'under {", ".join(str(d) for d in _share_dirs())})')


@functools.cache
def msg_text(msgtype: str) -> str:
    """The installed `.msg` text of `msgtype`."""
    return _interface_file(msgtype, '.msg').read_text()


def nested_types(msgtype: str) -> list[str]:
    """The non-primitive field types of `msgtype`, as 'pkg/Type', in order of appearance."""
    pkg, _ = _split_type(msgtype)
    out: list[str] = []
    for line in msg_text(msgtype).splitlines():
        line = line.split('#', 1)[0].strip()
        match = _FIELD.match(line)
        if not match or match.group(3).lstrip().startswith('='):
            continue                                    # not a field, or a constant
        base = match.group(1)
        if base in PRIMITIVES:
            continue
        full = base if '/' in base else f'{pkg}/{base}'
        if full not in out:
            out.append(full)
    return out


@functools.cache
def message_definition(msgtype: str) -> str:
    """The complete `ros2msg` schema text of `msgtype` ('pkg/msg/Type')."""
    parts = [msg_text(msgtype)]
    seen = {'/'.join(_split_type(msgtype))}
    stack = list(reversed(nested_types(msgtype)))
    while stack:
        dep = stack.pop()
        if dep in seen:
            continue
        seen.add(dep)
        parts.append(f'\n{SEPARATOR}\nMSG: {dep}\n{msg_text(dep)}')
        stack.extend(reversed(nested_types(dep)))
    return ''.join(parts)


@functools.cache
def type_hash(msgtype: str) -> str:
    """The RIHS01 type hash of `msgtype` from its installed `.json`, or '' if none."""
    try:
        data = json.loads(_interface_file(msgtype, '.json').read_text())
    except (BagError, ValueError):
        return ''
    pkg, name = _split_type(msgtype)
    for entry in data.get('type_hashes', []):
        if entry.get('type_name') == f'{pkg}/msg/{name}':
            return entry.get('hash_string', '')
    return ''
