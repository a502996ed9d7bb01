"""The one CDR codec of the project, compiled from the message definitions (msgdef.py).

CDR as ROS 2 writes it (XCDR1, plain CDR): a 4-byte encapsulation header (00 01 little endian,
00 00 big endian), then the fields in order, each primitive aligned to its size counted from
the end of that header, nested messages inline. A string is a uint32 length (counting its
terminating NUL) and the bytes; a sequence is a uint32 count and its elements.

`Codec(msgtype)` encodes and decodes one type as its .msg file defines it, the same file the
rosidl generators build the ROS type from (tests check every type of the project against
rclpy's own serialisation). A decoded message is a `record`: a NamedTuple per type with the
fields in order (nested messages as records, arrays as tuples, byte and uint8 arrays as bytes,
and with `numpy=True` numeric sequences as read-only numpy arrays).

Each type is compiled once into Python functions (generated source, as rosbags does): a run of
fixed-size fields, nested ones included, is read and written by one precompiled struct per
alignment, so a message costs a few struct calls. The nodes publish and take serialised bytes
on the hot path (no rclpy message objects) and the bag tools and the analysis read recordings
without rclpy, all through this module.

Every read is bounds-checked, so bytes from the network or a damaged file give a CdrError
naming the message and field, never an IndexError or a wrong value; a value that does not fit
its field gives a CdrError naming the field.
"""

from __future__ import annotations

import struct
from collections import namedtuple
from collections.abc import Mapping
from typing import Any

import numpy as np

from .msgdef import INSTALLED, PRIMITIVES, STRINGS, Definition, Definitions, Field, full_name

__all__ = ['NS_PER_S', 'CdrError', 'Codec', 'codec', 'decode', 'encode']

NS_PER_S = 1_000_000_000
ENCAPSULATION = {b'\x00\x00': 1, b'\x00\x01': 0}      # CDR_BE, CDR_LE: index into ORDERS
ORDERS = ('<', '>')
LITTLE_ENDIAN_HEADER = b'\x00\x01\x00\x00'
_U32 = (struct.Struct('<I'), struct.Struct('>I'))
NUMPY_TYPES = {'d': 'f8', 'f': 'f4', 'q': 'i8', 'Q': 'u8', 'i': 'i4', 'I': 'u4', 'h': 'i2',
               'H': 'u2', 'b': 'i1', 'B': 'u1', '?': '?'}
OCTETS = ('uint8', 'byte')
_new = tuple.__new__


class CdrError(ValueError):
    """Bytes that are not the message they should be, or a value that does not fit."""


def _default(f: Field) -> Any:
    """A field's value when none is given: its default, or zero, empty, False."""
    if f.default is not None:
        return f.default
    if f.sequence:
        return b'' if f.type in OCTETS else ()
    if f.type in STRINGS:
        scalar: Any = ''
    elif f.type == 'bool':
        scalar = False
    elif f.type in PRIMITIVES:
        scalar = 0.0 if f.type.startswith('float') else 0
    else:
        return None                      # a nested message: its own record's defaults
    if f.length is not None:
        return bytes(f.length) if f.type in OCTETS else (scalar,) * f.length
    return scalar


# -- helpers the generated functions call ---------------------------------------------------
def _short(what: str, data: Any, end: int) -> CdrError:
    return CdrError(f'{what}: cut short ({len(data)} bytes, a field needs {end})')


def _count(data: Any, pos: int, o: int, item_size: int, bound: int | None, what: str,
           name: str) -> tuple[int, int]:
    pos += -(pos - 4) & 3
    if pos + 4 > len(data):
        raise _short(what, data, pos + 4)
    n = _U32[o].unpack_from(data, pos)[0]
    pos += 4
    if n * item_size > len(data) - pos:
        raise CdrError(f'{what}: {name}: a sequence of {n} items does not fit in {len(data)} '
                       f'bytes')
    if bound is not None and n > bound:
        raise CdrError(f'{what}: {name} holds {n} items, at most {bound}')
    return n, pos


def _string(data: Any, pos: int, o: int, bound: int | None, what: str, name: str
            ) -> tuple[str, int]:
    pos += -(pos - 4) & 3
    if pos + 4 > len(data):
        raise _short(what, data, pos + 4)
    size = _U32[o].unpack_from(data, pos)[0]
    pos += 4
    end = pos + size
    if end > len(data):
        raise CdrError(f'{what}: {name}: a string of {size} bytes does not fit in {len(data)} '
                       f'bytes')
    if not size:
        return '', end
    if data[end - 1] != 0:
        raise CdrError(f'{what}: {name}: a string without its terminating NUL')
    if bound is not None and size - 1 > bound:
        raise CdrError(f'{what}: {name}: a string of {size - 1} bytes, at most {bound}')
    try:
        return str(data[pos:end - 1], 'utf-8'), end
    except UnicodeDecodeError:
        raise CdrError(f'{what}: {name}: a string that is not UTF-8') from None


def _strings(data: Any, pos: int, o: int, n: int, bound: int | None, what: str, name: str
             ) -> tuple[tuple[str, ...], int]:
    out = []
    for _ in range(n):
        text, pos = _string(data, pos, o, bound, what, name)
        out.append(text)
    return tuple(out), pos


def _primitives(data: Any, pos: int, o: int, code: str, size: int, bound: int | None,
                numpy: bool, what: str, name: str) -> tuple[Any, int]:
    n, pos = _count(data, pos, o, size, bound, what, name)
    if n and size > 1:
        pos += -(pos - 4) & (size - 1)
    end = pos + n * size
    if end > len(data):
        raise _short(what, data, end)
    if code == 'B':
        return bytes(data[pos:end]), end
    if numpy and code != '?':
        return np.frombuffer(data, dtype=np.dtype(ORDERS[o] + NUMPY_TYPES[code]), count=n,
                             offset=pos), end
    return (struct.unpack_from(f'{ORDERS[o]}{n}{code}', data, pos) if n else ()), end


def _put_string(buf: bytearray, text: Any, bound: int | None, name: str) -> None:
    if type(text) is not str:
        raise CdrError(f'field {name} must be a string, got {type(text).__name__}')
    try:
        data = text.encode('utf-8')
    except UnicodeEncodeError:
        raise CdrError(f'field {name}: not encodable as UTF-8: {text!r}') from None
    if bound is not None and len(data) > bound:
        raise CdrError(f'field {name}: a string of {len(data)} bytes, at most {bound}')
    buf += bytes(-(len(buf) - 4) & 3)
    buf += _U32[0].pack(len(data) + 1)
    buf += data
    buf += b'\x00'


def _put_count(buf: bytearray, n: int, bound: int | None, name: str) -> None:
    if bound is not None and n > bound:
        raise CdrError(f'field {name} holds {n} items, at most {bound}')
    buf += bytes(-(len(buf) - 4) & 3)
    buf += _U32[0].pack(n)


def _put_primitives(buf: bytearray, value: Any, code: str, size: int, bound: int | None,
                    name: str) -> None:
    if isinstance(value, np.ndarray):
        data = np.ascontiguousarray(value, dtype='<' + NUMPY_TYPES[code]).tobytes()
        n = value.size
    elif code == 'B' and isinstance(value, (bytes, bytearray, memoryview)):
        data, n = bytes(value), len(value)
    else:
        n = len(value)
        try:
            data = struct.pack(f'<{n}{code}', *value)
        except struct.error as exc:
            raise CdrError(f'field {name}: {exc}') from None
    _put_count(buf, n, bound, name)
    if n and size > 1:
        buf += bytes(-(len(buf) - 4) & (size - 1))
    buf += data


def _put_strings(buf: bytearray, value: Any, length: int | None, bound: int | None,
                 string_bound: int | None, name: str) -> None:
    items = list(value)
    if length is not None and len(items) != length:
        raise CdrError(f'field {name} must hold {length} strings, got {len(items)}')
    if length is None:
        _put_count(buf, len(items), bound, name)
    for item in items:
        _put_string(buf, item, string_bound, name)


def _exactly(value: Any, n: int, name: str) -> Any:
    if len(value) != n:
        raise CdrError(f'field {name} must hold {n} values, got {len(value)}')
    return value


def _misfit(layouts: Any, fields: list[Field], values: Any) -> str:
    """Which of a run's fields has the value that does not fit (for the error: the run is
    written in one struct call, so the struct does not say)."""
    for f, value in zip(fields, values, strict=False):
        try:
            if f.type in PRIMITIVES:
                code, _ = PRIMITIVES[f.type]
                items = [value] if f.length is None else list(value)
                struct.pack(f'<{len(items)}{code}', *items)
            else:
                buf = bytearray(LITTLE_ENDIAN_HEADER)
                for item in ([value] if f.length is None else list(value)):
                    layouts.get(f.type).write(buf, item)
        except (struct.error, TypeError, CdrError):
            return f'field {f.name} = {value!r} does not fit {f.type}'
    return 'a field does not fit'


# -- compiling one message type ---------------------------------------------------------------
class _Run:
    """Fixed-size fields in a row: their primitives (struct codes and sizes) in order, with
    one struct per byte order and alignment phase (the offset past an 8-byte boundary)."""

    def __init__(self, leaves: list[tuple[str, int, int]]) -> None:
        self.leaves = leaves               # (code, size, count)
        self.structs = tuple(tuple(self._struct(order, phase) for phase in range(8))
                             for order in ORDERS)

    def _struct(self, order: str, phase: int) -> struct.Struct:
        parts, at = [order], phase
        for code, size, count in self.leaves:
            pad = -at % size
            if pad:
                parts.append(f'{pad}x')
            parts.append(f'{count}{code}' if count > 1 else code)
            at += pad + size * count
        return struct.Struct(''.join(parts))


class _Layout:
    """One message type: its record class, its fixed-size primitives (if it has a fixed
    size), and its generated read and write functions."""

    def __init__(self, definition: Definition, layouts: _Layouts) -> None:
        self.definition = definition
        self.name = definition.name
        self.hidden = not definition.fields    # rosidl gives an empty message one uint8
        self.fields = list(definition.fields) or [
            Field('structure_needs_at_least_one_member', 'uint8')]
        self.record: Any = namedtuple(  # type: ignore[misc]
            definition.name.rsplit('/', 1)[-1], [f.name for f in definition.fields],
            defaults=[_default(f) for f in definition.fields])
        self.layouts = layouts
        self.leaves: list[tuple[str, int, int]] | None = []
        for f in self.fields:
            got = self.fixed_leaves(f)
            self.leaves = None if got is None or self.leaves is None else self.leaves + got
        self.read: Any = None              # (data, pos, o, numpy, what) -> (record, pos)
        self.write: Any = None             # (buf, record) -> None
        self.flat: Any = None              # fixed size: record -> tuple of primitives
        self.build: Any = None             # fixed size: (tuple, at) -> record

    def fixed_leaves(self, f: Field) -> list[tuple[str, int, int]] | None:
        if f.sequence or f.type in STRINGS:
            return None
        if f.type in PRIMITIVES:
            code, size = PRIMITIVES[f.type]
            return [(code, size, f.length or 1)]
        leaves = self.layouts.get(f.type).leaves
        return None if leaves is None else leaves * (f.length or 1)

    def values_of(self, value: Any) -> Any:
        """A record of this type from a record, a tuple in field order, a mapping by field
        name (the others default), None (all default) or any object with the fields as
        attributes (an rclpy message)."""
        record = self.record
        if type(value) is record:
            return value
        if value is None:
            return record()
        if isinstance(value, tuple) and not hasattr(value, '_fields'):
            if len(value) != len(record._fields):
                raise CdrError(f'{self.name} has {len(record._fields)} fields, got a tuple '
                               f'of {len(value)}')
            return _new(record, value)
        if isinstance(value, Mapping):
            unknown = set(value) - set(record._fields)
            if unknown:
                raise CdrError(f'{self.name} has no field {sorted(unknown)[0]!r}')
            return record(**value)
        try:
            return _new(record, [getattr(value, name) for name in record._fields])
        except AttributeError as exc:
            raise CdrError(f'{self.name}: {exc}') from None

    def compile(self) -> None:
        _Compiler(self).compile()


class _Compiler:
    """Writes the Python source of one layout's functions and executes it."""

    def __init__(self, layout: _Layout) -> None:
        self.layout = layout
        self.env: dict[str, Any] = {
            '_new': _new, '_short': _short, '_count': _count, '_string': _string,
            '_strings': _strings, '_primitives': _primitives, '_put_string': _put_string,
            '_put_count': _put_count, '_put_primitives': _put_primitives,
            '_put_strings': _put_strings, '_exactly': _exactly, 'CdrError': CdrError,
            '_misfit': _misfit, 'LAYOUTS': layout.layouts, 'struct': struct,
            'REC': layout.record, 'NAME': layout.name}
        self.names = 0

    def name(self, prefix: str, value: Any) -> str:
        self.names += 1
        key = f'{prefix}{self.names}'
        self.env[key] = value
        return key

    # The primitives of fixed-size fields, as expressions over a flat tuple `t` from `at`.
    def build_expr(self, f: Field, at: int) -> tuple[str, int]:
        if f.type in PRIMITIVES:
            if f.length is None:
                return f't[{at}]', at + 1
            expr = f't[{at}:{at + f.length}]'
            return (f'bytes({expr})' if f.type in OCTETS else expr), at + f.length
        sub = self.layout.layouts.get(f.type)
        items = []
        for _ in range(f.length or 1):
            parts = []
            for g in sub.fields:
                expr, at = self.build_expr(g, at)
                parts.append(expr)
            rec = self.name('R', sub.record)
            items.append(f'{rec}()' if sub.hidden else f'_new({rec}, ({", ".join(parts)},))')
        return (items[0] if f.length is None else f'({", ".join(items)},)'), at

    def flat_expr(self, f: Field, expr: str) -> list[str]:
        """Expressions of the primitives of a fixed-size field whose value is `expr`."""
        if f.type in PRIMITIVES:
            if f.length is None:
                return [expr]
            return [f'*_exactly({expr}, {f.length}, {f.name!r})']
        sub = self.layout.layouts.get(f.type)
        flat = self.name('F', sub)
        if f.length is None:
            return [f'*{flat}.flat({expr})']
        return [f'*[x for item in _exactly({expr}, {f.length}, {f.name!r}) '
                f'for x in {flat}.flat(item)]']

    def compile(self) -> None:
        layout = self.layout
        read = ['def read(data, pos, o, numpy, what):', '    values = []']
        write = ['def write(buf, v):', '    if type(v) is not REC:', '        v = CONV(v)']
        self.env['CONV'] = layout.values_of
        fields = layout.fields
        i = 0
        index = 0                               # of the field in the record
        while i < len(fields):
            run = []
            while i < len(fields) and layout.fixed_leaves(fields[i]) is not None:
                run.append(fields[i])
                i += 1
            if run:
                self.run(run, index, read, write)
                index += len(run)
                continue
            self.field(fields[i], index, read, write)
            i += 1
            index += 1
        if layout.hidden:
            read.append('    return REC(), pos')
        else:
            read.append('    return _new(REC, values), pos')
        source = '\n'.join(read + write) + '\n'
        if layout.leaves is not None:
            source += self.fixed_functions()
        exec(compile(source, f'<cdr {layout.name}>', 'exec'), self.env)
        layout.read = self.env['read']
        layout.write = self.env['write']
        if layout.leaves is not None:
            layout.flat = self.env['flat']
            layout.build = self.env['build']
            layout.whole = _Run(layout.leaves)          # type: ignore[attr-defined]

    def run(self, run: list[Field], index: int, read: list[str], write: list[str]) -> None:
        layout = self.layout
        leaves = [leaf for f in run for leaf in layout.fixed_leaves(f) or ()]
        structs = self.name('S', _Run(leaves).structs)
        read += [f'    s = {structs}[o][(pos - 4) & 7]', '    end = pos + s.size',
                 '    if end > len(data):', '        raise _short(what, data, end)',
                 '    t = s.unpack_from(data, pos)', '    pos = end']
        at = 0
        exprs = []
        for f in run:
            expr, at = self.build_expr(f, at)
            exprs.append(expr)
        if layout.hidden:
            pass
        elif all(f.type in PRIMITIVES and f.length is None for f in run):
            read.append('    values.extend(t)')
        else:
            read.append(f'    values.extend(({", ".join(exprs)},))')
        flat: list[str] = []
        for k, f in enumerate(run):
            flat += self.flat_expr(f, f'v[{index + k}]') if not layout.hidden else ['0']
        fields = self.name('N', run)
        write += ['    try:',
                  f'        buf += {structs}[0][(len(buf) - 4) & 7].pack({", ".join(flat)})',
                  '    except (struct.error, TypeError) as exc:',
                  f'        raise CdrError(f"{{NAME}}: {{_misfit(LAYOUTS, {fields}, '
                  f'v[{index}:{index + len(run)}])}}: {{exc}}") from None']

    def field(self, f: Field, index: int, read: list[str], write: list[str]) -> None:
        value = f'v[{index}]'
        name, bound, sbound = repr(f.name), f.bound, f.string_bound
        if f.type in STRINGS:
            if f.type == 'wstring':
                read.append(f'    raise CdrError(f"{{what}}: {f.name}: wstring is not '
                            f'supported")')
                write.append(f'    raise CdrError("{f.name}: wstring is not supported")')
                return
            if f.sequence or f.length is not None:
                if f.sequence:
                    read.append(f'    n, pos = _count(data, pos, o, 4, {bound}, what, {name})')
                else:
                    read.append(f'    n = {f.length}')
                read += [f'    x, pos = _strings(data, pos, o, n, {sbound}, what, {name})',
                         '    values.append(x)']
                write.append(f'    _put_strings(buf, {value}, {f.length}, {bound}, {sbound}, '
                             f'{name})')
                return
            read += [f'    x, pos = _string(data, pos, o, {sbound}, what, {name})',
                     '    values.append(x)']
            write.append(f'    _put_string(buf, {value}, {sbound}, {name})')
            return
        if f.type in PRIMITIVES:                        # a sequence of primitives
            code, size = PRIMITIVES[f.type]
            read += [f'    x, pos = _primitives(data, pos, o, {code!r}, {size}, {bound}, numpy, '
                     f'what, {name})', '    values.append(x)']
            write.append(f'    _put_primitives(buf, {value}, {code!r}, {size}, {bound}, '
                         f'{name})')
            return
        sub = self.layout.layouts.get(f.type)
        layout = self.name('L', sub)
        if not f.sequence and f.length is None:
            read += [f'    x, pos = {layout}.read(data, pos, o, numpy, what)',
                     '    values.append(x)']
            write.append(f'    {layout}.write(buf, {value})')
            return
        if f.sequence:
            read.append(f'    n, pos = _count(data, pos, o, 1, {bound}, what, {name})')
            write += [f'    items = {value}',
                      f'    _put_count(buf, len(items), {bound}, {name})']
        else:
            read.append(f'    n = {f.length}')
            write.append(f'    items = _exactly({value}, {f.length}, {name})')
        if sub.leaves is not None and not sub.hidden:
            whole = _Run(sub.leaves).structs
            table = self.name('W', whole)
            rec = self.name('R', sub.record)
            flat = all(g.type in PRIMITIVES and g.length is None for g in sub.fields)
            make = f'_new({rec}, t)' if flat else f'{layout}.build(t)'
            # After the first element (which may start off an 8-byte boundary), every element
            # starts at the same alignment when its size is a multiple of 8: the rest are read
            # with one iter_unpack.
            read += ['    items = []', '    if n:',
                     f'        s = {table}[o][(pos - 4) & 7]', '        end = pos + s.size',
                     '        if end > len(data):', '            raise _short(what, data, end)',
                     '        t = s.unpack_from(data, pos)', f'        items.append({make})',
                     '        pos = end', f'        s = {table}[o][(pos - 4) & 7]',
                     '        if n > 1 and not s.size & 7:',
                     '            end = pos + s.size * (n - 1)',
                     '            if end > len(data):',
                     '                raise _short(what, data, end)',
                     f'            items.extend([{make} for t in s.iter_unpack(memoryview(data)'
                     f'[pos:end])])',
                     '            pos = end', '        else:',
                     '            for _ in range(n - 1):',
                     f'                s = {table}[o][(pos - 4) & 7]',
                     '                end = pos + s.size', '                if end > len(data):',
                     '                    raise _short(what, data, end)',
                     '                t = s.unpack_from(data, pos)',
                     f'                items.append({make})', '                pos = end',
                     '    values.append(tuple(items))']
            packed = '*item' if flat else f'*{layout}.flat(item)'
            write += ['    for item in items:', '        try:',
                      f'            if type(item) is not {rec}:',
                      f'                item = {layout}.values_of(item)',
                      f'            buf += {table}[0][(len(buf) - 4) & 7].pack({packed})',
                      '        except (struct.error, TypeError) as exc:',
                      f'            raise CdrError(f"{{NAME}}: {f.name}: {{exc}}") from None']
        else:
            read += ['    items = []', '    for _ in range(n):',
                     f'        x, pos = {layout}.read(data, pos, o, numpy, what)',
                     '        items.append(x)', '    values.append(tuple(items))']
            write += ['    for item in items:', f'        {layout}.write(buf, item)']

    def fixed_functions(self) -> str:
        """flat(record) -> its primitives; build(t) -> the record of a flat tuple."""
        layout = self.layout
        at = 0
        exprs = []
        flat: list[str] = []
        for k, f in enumerate(layout.fields):
            expr, at = self.build_expr(f, at)
            exprs.append(expr)
            flat += self.flat_expr(f, f'v[{k}]') if not layout.hidden else ['0']
        built = 'REC()' if layout.hidden else f'_new(REC, ({", ".join(exprs)},))'
        return ('def flat(v):\n    if type(v) is not REC:\n        v = CONV(v)\n'
                f'    return ({", ".join(flat)},)\n'
                f'def build(t):\n    return {built}\n')


class _Layouts:
    """The compiled layouts of one set of definitions."""

    def __init__(self, definitions: Definitions) -> None:
        self.definitions = definitions
        self._made: dict[str, _Layout] = {}

    def get(self, msgtype: str) -> _Layout:
        found = self._made.get(msgtype)
        if found is None:
            name = full_name(msgtype)
            found = self._made.get(name)
            if found is None:
                found = _Layout(self.definitions(name), self)
                self._made[name] = found
                found.compile()
            self._made[msgtype] = found
        return found


_INSTALLED_LAYOUTS = _Layouts(INSTALLED)


class Codec:
    """Encodes and decodes one message type ('pkg/msg/Type').

    definitions: where the type and those it uses are defined (the installed packages by
    default; a bag's schema with `Definitions.from_schema`). numpy: numeric sequences decode
    as read-only numpy arrays (large batches) instead of tuples.
    """

    def __init__(self, msgtype: str, definitions: Definitions | None = None, *,
                 numpy: bool = False) -> None:
        layouts = _INSTALLED_LAYOUTS if definitions is None else _Layouts(definitions)
        self.layout = layouts.get(msgtype)
        self.name = self.layout.name
        self.record: Any = self.layout.record
        self.numpy = numpy
        self._read = self.layout.read
        self._write = self.layout.write

    def decode(self, data: bytes | memoryview, what: str | None = None) -> Any:
        """The record of a serialised message; CdrError if the bytes are not one."""
        o = ENCAPSULATION.get(bytes(data[:2])) if len(data) >= 4 else None
        if o is None:
            raise CdrError(f'{what or self.name}: not a CDR message (encapsulation '
                           f'{bytes(data[:4])!r})')
        try:
            return self._read(data, 4, o, self.numpy, what or self.name)[0]
        except (struct.error, TypeError) as exc:      # not expected: the checks come first
            raise CdrError(f'{what or self.name}: {exc}') from None

    def encode(self, value: Any = None) -> bytes:
        """The serialised message of a record, a mapping by field name, None (all defaults)
        or an object with the fields as attributes; CdrError naming a field whose value does
        not fit."""
        buf = bytearray(LITTLE_ENDIAN_HEADER)
        self._write(buf, value)
        return bytes(buf)

    def make(self, **fields: Any) -> Any:
        """A record of this type, the fields not given at their defaults."""
        return self.layout.record(**fields)


_codecs: dict[tuple[str, bool], Codec] = {}


def codec(msgtype: str, *, numpy: bool = False) -> Codec:
    """The codec of an installed type (compiled once)."""
    key = (msgtype, numpy)
    found = _codecs.get(key)
    if found is None:
        found = _codecs[key] = Codec(msgtype, numpy=numpy)
    return found


def decode(msgtype: str, data: bytes | memoryview, what: str | None = None) -> Any:
    return codec(msgtype).decode(data, what)


def encode(msgtype: str, value: Any = None) -> bytes:
    return codec(msgtype).encode(value)


# -- whole messages of a known shape in one struct (the hot path) ------------------------------
_shapes: dict[tuple[str, tuple[int, ...]], struct.Struct | None] = {}


def shape_struct(msgtype: str, lengths: tuple[int, ...]) -> struct.Struct | None:
    """The little-endian struct of a whole serialised message (after the 4-byte header) whose
    strings and sequences have the given `lengths`, in the order they come (depth first):
    a string its byte count with the terminating NUL (read as a uint32 and that many bytes), a
    sequence its item count (a uint32, then the items' fields). So a message of a shape seen
    before is read or written with one struct call. None where the message holds something
    else of variable size (a sequence of strings or of variable-size messages, a wstring)."""
    key = (msgtype, lengths)
    if key in _shapes:
        return _shapes[key]
    parts: list[str] = ['<']
    at = 0                                   # offset from the end of the 4-byte header
    queue = list(lengths)

    def align(size: int) -> None:
        nonlocal at
        pad = -at % size
        if pad:
            parts.append(f'{pad}x')
            at += pad

    def prim(code: str, size: int, count: int = 1) -> None:
        nonlocal at
        if count:
            align(size)
            parts.append(f'{count}{code}' if count > 1 else code)
            at += size * count

    def text(n: int) -> None:
        nonlocal at
        parts.append(f'{n}s')
        at += n

    def message(name: str) -> bool:
        layout = _INSTALLED_LAYOUTS.get(name)
        for f in layout.fields:
            if f.type == 'wstring':
                return False
            if f.type == 'string':
                if f.sequence or f.length is not None:
                    return False
                if not queue:
                    return False
                prim('I', 4)
                text(queue.pop(0))
                continue
            if f.sequence:
                if not queue:
                    return False
                n = queue.pop(0)
                prim('I', 4)
                if not n:
                    continue
                if f.type in PRIMITIVES:
                    code, size = PRIMITIVES[f.type]
                    prim(code, size, n)
                    continue
                sub = _INSTALLED_LAYOUTS.get(f.type)
                if sub.leaves is None:
                    return False
                for _ in range(n):
                    for code, size, count in sub.leaves:
                        prim(code, size, count)
                continue
            count = f.length or 1
            if f.type in PRIMITIVES:
                code, size = PRIMITIVES[f.type]
                prim(code, size, count)
                continue
            for _ in range(count):
                if not message(f.type):
                    return False
        return True

    made = struct.Struct(''.join(parts)) if message(msgtype) and not queue else None
    if len(_shapes) < 4096:
        _shapes[key] = made
    return made
