"""Messages from YAML and back, for the terminal tools: the one place where a user's text
becomes a ROS message (bldc_topic pub, bldc_service call) or a message becomes text (bldc_topic
echo, the service responses).

- `load_yaml` reads the text `ros2 topic pub` takes (`"{data: 120.0}"`) and `load_yaml_file`
  a YAML file, both through the one loader (`bldc_commutator_pkg.yaml_input`: limits, checked
  tags, UTF-8), a mistake one line (UsageError). YAML 1.1 as ros2 reads it, and also YAML
  1.2's floats: `1e300` and `-2.5E-3` (no dot) are numbers, as are unquoted `nan`, `inf` and
  `-inf`; quoted, they stay strings.
- `fill` walks a message's fields by their ROS types (`SLOT_TYPES`), so it works for any
  installed message: nested messages as mappings, arrays and sequences as lists, a
  builtin_interfaces/Time as `{sec: .., nanosec: ..}` or `now`, a std_msgs/Header as a mapping
  or `auto` (stamp now, no frame). A field the message lacks, a value of the wrong kind (a
  string for a float, a float for an int, a number for a bool or a string) or out of the
  field's range (an int8 of 300, a uint8 of -1, a float32 of 1e300, nan for an int, a list of
  the wrong length) raises FieldError naming the field's path, before the message is used.
  Floats take any finite value in range, and inf and nan (both are values of an IEEE field;
  whoever reads the field judges them), but not a literal beyond a double's range (1e400).
- `to_text` prints a message as YAML-like text (nested fields indented, long arrays cut).

No rclpy here: the message classes are plain Python (rosidl's generated code), so this is
tested without ROS processes (tests/cli/test_ros_values.py).
"""

from __future__ import annotations

import importlib
import math
import os
import re
import time
from collections.abc import Callable, Mapping
from typing import Any

from rosidl_parser.definition import (
    AbstractGenericString,
    AbstractNestedType,
        Array,
    BasicType,
    BoundedSequence,
    NamespacedType,
)

from bldc_commutator_pkg import yaml_input
from bldc_commutator_pkg.yaml_input import OverflowedFloat

from ..argtypes import UsageError

# The ROS name of each IDL basic type (as a .msg file writes it), and the integer ranges.
ROS_NAMES = {'boolean': 'bool', 'octet': 'byte', 'float': 'float32', 'double': 'float64',
             'long double': 'float128', 'char': 'char', 'wchar': 'wchar'}
INTEGER_RANGES = {
    **{f'int{n}': (-2 ** (n - 1), 2 ** (n - 1) - 1) for n in (8, 16, 32, 64)},
    **{f'uint{n}': (0, 2 ** n - 1) for n in (8, 16, 32, 64)},
    'octet': (0, 255),
}
# The largest magnitude a field takes (rosidl's generated setters check the same bounds).
FLOAT_LIMITS = {'float': 3.402823466e+38, 'double': 1.7976931348623157e+308}
TIME_TYPE = 'builtin_interfaces/msg/Time'
HEADER_TYPE = 'std_msgs/msg/Header'
TYPE_NAME = re.compile(r'^([A-Za-z][\w]*)/(?:(msg|srv|action)/)?([A-Za-z][\w]*)$')


class FieldError(UsageError):
    """A value that does not fit its field: one line naming the field (exit code 2)."""


# -- YAML ------------------------------------------------------------------------------------
def out_of_double_range(value: Any) -> bool:
    """A float literal that no double holds (1e400, -1e999)."""
    return isinstance(value, OverflowedFloat)


def load_yaml(text: str, what: str) -> Any:
    """The value of YAML `text` given on the command line (None for an empty one), read by
    the one loader; a mistake (not YAML, beyond its limits, a bad tagged value) is one line
    naming `what` (e.g. 'VALUES'), where, and the text."""
    try:
        return yaml_input.load(text, what)
    except yaml_input.InputError as exc:
        shown = repr(text) if len(text) <= 60 else repr(text[:57]) + '...'
        raise UsageError(f'{exc}: {shown}') from None


def load_yaml_file(path: str | os.PathLike[str], what: str) -> Any:
    """The YAML document of a file named on the command line, read by the one loader; one
    line naming `what` (e.g. 'config x.yaml') if it is no regular file, too big, not UTF-8,
    not YAML or beyond the loader's limits."""
    try:
        return yaml_input.load_file(path, what)
    except yaml_input.InputError as exc:
        raise UsageError(str(exc)) from None


# -- types -----------------------------------------------------------------------------------
def interface_class(type_name: str, kind: str) -> tuple[str, Any]:
    """('pkg/kind/Name', the class) of 'pkg/kind/Name' or 'pkg/Name' (kind: 'msg' or 'srv');
    UsageError naming what is wrong."""
    m = TYPE_NAME.match(type_name)
    if not m or (m.group(2) or kind) != kind:
        example = 'std_msgs/msg/Float64' if kind == 'msg' else 'std_srvs/srv/SetBool'
        raise UsageError(f'{type_name!r} is not a {"message" if kind == "msg" else "service"} '
                         f'type (e.g. {example})')
    package, name = m.group(1), m.group(3)
    full = f'{package}/{kind}/{name}'
    try:
        module = importlib.import_module(f'{package}.{kind}')
    except ImportError:
        raise UsageError(f'no {full}: no interface package {package!r} is installed') from None
    cls = getattr(module, name, None)
    valid = (hasattr(cls, 'get_fields_and_field_types') if kind == 'msg'
             else hasattr(cls, 'Request') and hasattr(cls, 'Response'))
    if cls is None or not valid:
        raise UsageError(f'no {full}: package {package!r} has no {kind} {name!r}')
    return full, cls


def message_class(type_name: str) -> tuple[str, Any]:
    return interface_class(type_name, 'msg')


def service_class(type_name: str) -> tuple[str, Any]:
    return interface_class(type_name, 'srv')


def type_name_of(cls: Any) -> str:
    """'pkg/msg/Name' of a message class (a service's request: 'pkg/srv/Name_Request')."""
    package, kind = cls.__module__.split('.')[:2]
    return f'{package}/{kind}/{cls.__name__}'


def _namespaced_class(t: NamespacedType) -> Any:
    return getattr(importlib.import_module('.'.join(t.namespaces)), t.name)


def _namespaced_name(t: NamespacedType) -> str:
    return '/'.join([*t.namespaces, t.name])


def ros_type_name(t: Any) -> str:
    """A field's type as a .msg file writes it: float64, int8[3], string<=10, sequence
    items as float64[] or float64[<=5], nested messages as pkg/msg/Name."""
    if isinstance(t, BasicType):
        return ROS_NAMES.get(t.typename, t.typename)
    if isinstance(t, NamespacedType):
        return _namespaced_name(t)
    if isinstance(t, AbstractGenericString):
        base = 'wstring' if 'WString' in type(t).__name__ else 'string'
        return f'{base}<={t.maximum_size}' if t.has_maximum_size() else base
    if isinstance(t, AbstractNestedType):
        item = ros_type_name(t.value_type)
        if isinstance(t, Array):
            return f'{item}[{t.size}]'
        if isinstance(t, BoundedSequence):
            return f'{item}[<={t.maximum_size}]'
        return f'{item}[]'
    return str(t)


def fields_of(msg_or_cls: Any) -> dict[str, Any]:
    """Field name -> its rosidl type, in the message's order."""
    return dict(zip(msg_or_cls.get_fields_and_field_types(), msg_or_cls.SLOT_TYPES,
                    strict=True))


# -- filling a message ------------------------------------------------------------------------
def _shown(value: Any) -> str:
    text = repr(value)
    text = text if len(text) <= 40 else text[:37] + '...'
    return f'the string {text}' if isinstance(value, str) else text


def _article(name: str) -> str:
    return 'an' if name[:1] in 'aeio' else 'a'


def _basic(t: BasicType, value: Any, path: str) -> Any:
    """A basic field's value, checked and converted to what its Python setter takes."""
    name = ROS_NAMES.get(t.typename, t.typename)
    what = f'{path}: {_article(name)} {name}'
    if t.typename == 'boolean':
        if not isinstance(value, bool):
            raise FieldError(f'{what} must be true or false, got {_shown(value)}')
        return value
    if t.typename in FLOAT_LIMITS or t.typename == 'long double':
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            hint = ' (unquoted, it would be a number)' if isinstance(value, str) and \
                _is_number(value) else ''
            raise FieldError(f'{what} must be a number, got {_shown(value)}{hint}')
        limit = FLOAT_LIMITS.get(t.typename, FLOAT_LIMITS['double'])
        if isinstance(value, OverflowedFloat):
            raise FieldError(f'{what} must lie within +-{limit:.7g} (or be inf or nan), got '
                             f'{value.text}')
        try:
            number = float(value)
        except OverflowError:
            number = math.inf
        if math.isfinite(number) and abs(number) > limit or (
                isinstance(value, int) and math.isinf(number)):
            raise FieldError(f'{what} must lie within +-{limit:.7g} (or be inf or nan), got '
                             f'{_shown(value)}')
        return number
    if t.typename in INTEGER_RANGES:
        low, high = INTEGER_RANGES[t.typename]
        if isinstance(value, bool) or not isinstance(value, int):
            kind = 'a float' if isinstance(value, float) else _shown(value)
            shown = f'{kind} ({value!r})' if isinstance(value, float) else kind
            raise FieldError(f'{what} must be a whole number in [{low}, {high}], got {shown}')
        if not low <= value <= high:
            raise FieldError(f'{what} must be a whole number in [{low}, {high}], got '
                             f'{_shown(value)}')
        return bytes([value]) if t.typename == 'octet' else value
    if t.typename in ('char', 'wchar'):
        if not isinstance(value, str) or len(value) != 1 or (
                t.typename == 'char' and ord(value) > 127):
            raise FieldError(f'{what} must be one ASCII character, got {_shown(value)}')
        return value
    raise FieldError(f'{path}: type {t.typename} is not supported')


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _string(t: AbstractGenericString, value: Any, path: str) -> str:
    if not isinstance(value, str):
        shown = f' (quote it: \'{value}\')' if isinstance(value, (int, float)) else ''
        raise FieldError(f'{path}: a {ros_type_name(t)} field needs text, got '
                         f'{_shown(value)}{shown}')
    if t.has_maximum_size() and len(value) > t.maximum_size:
        raise FieldError(f'{path}: a {ros_type_name(t)} holds at most {t.maximum_size} '
                         f'characters, got {len(value)}')
    if 'WString' not in type(t).__name__ and '\x00' in value:
        raise FieldError(f'{path}: a string cannot hold a NUL character')
    return value


def _time_now(now_ns: Callable[[], int]) -> dict[str, int]:
    ns = now_ns()
    return {'sec': ns // 10 ** 9, 'nanosec': ns % 10 ** 9}


def _value(t: Any, value: Any, path: str, now_ns: Callable[[], int]) -> Any:
    """A field's new value (for a nested message: a new instance of its class)."""
    if value is None:
        raise FieldError(f'{path}: no value (leave the field out for its default)')
    if isinstance(t, BasicType):
        return _basic(t, value, path)
    if isinstance(t, AbstractGenericString):
        return _string(t, value, path)
    if isinstance(t, NamespacedType):
        cls = _namespaced_class(t)
        name = _namespaced_name(t)
        if name == TIME_TYPE and value == 'now':
            value = _time_now(now_ns)
        elif name == HEADER_TYPE and value == 'auto':
            value = {'stamp': _time_now(now_ns)}
        if not isinstance(value, Mapping):
            special = {TIME_TYPE: " or 'now'", HEADER_TYPE: " or 'auto'"}.get(name, '')
            raise FieldError(f'{path}: a {name} must be a mapping of its fields{special}, '
                             f'got {_shown(value)}')
        return fill(cls(), value, now_ns=now_ns, path=path)
    if isinstance(t, AbstractNestedType):
        if not isinstance(value, list):
            raise FieldError(f'{path}: a {ros_type_name(t)} must be a list, got '
                             f'{_shown(value)}')
        if isinstance(t, Array) and len(value) != t.size:
            raise FieldError(f'{path}: a {ros_type_name(t)} must have {t.size} items, got '
                             f'{len(value)}')
        if isinstance(t, BoundedSequence) and len(value) > t.maximum_size:
            raise FieldError(f'{path}: a {ros_type_name(t)} has at most {t.maximum_size} '
                             f'items, got {len(value)}')
        return [_value(t.value_type, item, f'{path}[{i}]', now_ns)
                for i, item in enumerate(value)]
    raise FieldError(f'{path}: type {t!r} is not supported')


def fill(msg: Any, values: Mapping[str, Any] | None, *,
         now_ns: Callable[[], int] = time.time_ns, path: str = '') -> Any:
    """`msg` with the fields in `values` set (the others keep their defaults); FieldError
    names the first field that does not fit. `now_ns` gives the time for `now` and `auto`."""
    if values is None:
        return msg
    if not isinstance(values, Mapping):
        raise FieldError(f'{path or "VALUES"}: must be a mapping of field names to values '
                         f'(e.g. "{{data: 1.0}}"), got {_shown(values)}')
    fields = fields_of(msg)
    for key, value in values.items():
        where = f'{path}.{key}' if path else str(key)
        if key not in fields:
            known = ', '.join(fields) if fields else 'none'
            raise FieldError(f'{where}: {type_name_of(type(msg))} has no field {key!r} (its '
                             f'fields: {known})')
        setattr(msg, key, _value(fields[key], value, where, now_ns))
    return msg


def message_from_yaml(cls: Any, text: str | None, *,
                      now_ns: Callable[[], int] = time.time_ns) -> Any:
    """A new `cls` message filled from YAML text (None or '' : the defaults)."""
    values = load_yaml(text or '', 'VALUES')
    if values is not None and not isinstance(values, Mapping):
        raise FieldError(f'VALUES must be a YAML mapping of field names to values (e.g. '
                         f'"{{data: 1.0}}"), got {_shown(values)}')
    return fill(cls(), values, now_ns=now_ns)


# -- printing --------------------------------------------------------------------------------
def to_text(msg: Any, max_items: int = 16, indent: str = '') -> str:
    """A message as YAML-like text (nested fields indented, arrays cut after `max_items`
    elements; 0: all)."""
    lines = []
    for field in msg.get_fields_and_field_types():
        value = getattr(msg, field)
        if hasattr(value, 'get_fields_and_field_types'):
            lines.append(f'{indent}{field}:')
            lines.append(to_text(value, max_items, indent + '  '))
            continue
        if isinstance(value, (list, tuple)) or hasattr(value, 'tolist'):
            items = value.tolist() if hasattr(value, 'tolist') else list(value)
            shown = items if not max_items else items[:max_items]
            if shown and hasattr(shown[0], 'get_fields_and_field_types'):
                lines.append(f'{indent}{field}:')
                for item in shown:
                    body = to_text(item, max_items, indent + '  ')
                    lines.append(f'{indent}- ' + body.lstrip())
            else:
                more = f', ... ({len(items)} items)' if len(shown) < len(items) else ''
                lines.append(f'{indent}{field}: [{", ".join(map(repr, shown))}{more}]')
            continue
        lines.append(f'{indent}{field}: {value!r}')
    return '\n'.join(line for line in lines if line)
