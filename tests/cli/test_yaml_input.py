"""The one loader of YAML and files a user gives (bldc_commutator_pkg.yaml_input), in process:
values read as ros2 reads them, every hostile kind refused in one line naming where, files
that are no regular file refused without blocking. (tests/cli/test_hostile_input.py runs the
same kinds through every entry point as real processes.)"""

from __future__ import annotations

import datetime
import math
import os
import threading
import time

import pytest

from bldc_commutator_pkg import yaml_input
from bldc_commutator_pkg.yaml_input import InputError, OverflowedFloat, load, load_file, read_file


@pytest.mark.parametrize('text, value', [
    ('120', 120), ('120.0', 120.0), ('-1.5', -1.5), ('1e300', 1e300), ('-2.5E-3', -2.5e-3),
    ('1.0e+3', 1000.0), ('nan', math.nan), ('inf', math.inf), ('-inf', -math.inf),
    ('.inf', math.inf), ("'nan'", 'nan'), ('true', True), ('yes', True), ('off', False),
    ('abc', 'abc'), ("'120'", '120'), ('~', None), ('', None), ('0x1f', 31), ('1:30', 90),
    ('2001-12-14', datetime.date(2001, 12, 14)), ('=', '='), ('!!str 1', '1'),
    ('!!float 1', 1.0), ('!!int "7"', 7), ('[1, 2.0, a]', [1, 2.0, 'a']),
    ('{data: {x: 1}}', {'data': {'x': 1}}),
    ('base: &b {a: 1}\nx: {<<: *b, a: 2}', {'base': {'a': 1}, 'x': {'a': 2}}),
    ('\ufeff{a: 1}', {'a': 1}),
])
def test_values_are_read_as_ros2_reads_them(text, value):
    got = load(text, 'VALUES')
    if isinstance(value, float) and math.isnan(value):
        assert isinstance(got, float) and math.isnan(got)
    else:
        assert got == value and type(got) is type(value)


def test_a_literal_beyond_a_double_is_marked_for_the_caller():
    got = load('1e400', 'VALUES')
    assert isinstance(got, OverflowedFloat) and got.text == '1e400' and math.isinf(got)


def _laughs(levels: int = 9) -> str:
    lines = ['a: &a [lol, lol, lol, lol, lol, lol, lol, lol, lol]']
    for i in range(levels - 1):
        lines.append(f'{chr(98 + i)}: &{chr(98 + i)} [{", ".join([f"*{chr(97 + i)}"] * 9)}]')
    return '\n'.join(lines)


@pytest.mark.parametrize('text, said', [
    ('{data: !!float abc}', "VALUES: !!float 'abc' is not a float at column 8"),
    ('{data: !!int abc}', "VALUES: !!int 'abc' is not an integer at column 8"),
    ('{data: !!bool maybe}', "VALUES: !!bool 'maybe' is not a bool (true or false) at column 8"),
    ('{data: !!timestamp 2001-13-45}', "'2001-13-45' is not a date or time (month must be in "
                                       '1..12; quoted, it is text) at column 8'),
    ('{data: 2001-02-30}', "'2001-02-30' is not a date or time (day is out of range for month"),
    ('{data: ' + '7' * 5000 + '}', 'is not an integer (more than 4300 digits; quoted, it is '
                                   'text)'),
    ('{data: !!binary aGk=}', 'VALUES: tag !!binary is not accepted at column 8 (the tags '
                              'taken: !!str, !!int, !!float, !!bool, !!null, !!timestamp, '
                              '!!seq, !!map)'),
    ('!!python/object/apply:os.system [ls]', 'tag !!python/object/apply:os.system is not '
                                             'accepted'),
    ('{a: !custom 1}', 'tag !custom is not accepted'),
    ('!!set {a: null}', 'tag !!set is not accepted'),
    ('[' * 20_000 + ']' * 20_000, 'VALUES is not YAML: exceeded maximum nesting depth'),
    ('{a: ' * 20_000 + '1' + '}' * 20_000, 'VALUES: YAML nested more than 64 levels deep'),
    ('- ' * 100 + '1', 'VALUES: YAML nested more than 64 levels deep'),
    (_laughs(), 'VALUES: more than 20000 YAML nodes (an alias counts as the node it '
                'repeats); not loaded'),
    ('[' + ', '.join(['1'] * 20_001) + ']', 'more than 20000 YAML nodes'),
    ('&a [*a]', 'VALUES: recursive alias *a at column 5'),
    ('a: &a {b: *a}', 'VALUES: recursive alias *a'),
    ('[*a]', 'VALUES: undefined alias *a at column 2'),
    ('[&a 1, &a 2]', 'VALUES: anchor &a is given twice at column 8'),
    ('{data: 1, data: 2}', "VALUES: key 'data' is given twice (columns 2 and 11)"),
    ('a: 1\nb: 2\na: 3\n', "VALUES: key 'a' is given twice (lines 1 and 3)"),
    ('{data: "\udcff"}', 'VALUES: not UTF-8 text (the byte 0xff at character 9)'),
    ('{data: "\ud800"}', 'VALUES: not UTF-8 text (the lone surrogate U+D800 at character 9)'),
    ('{data: "\x07"}', 'VALUES is not YAML: control characters are not allowed (#x0007) at '
                       'character 9'),
    ('{data: [1', "VALUES is not YAML: did not find expected ',' or ']' at the end (while "
                  'parsing a flow sequence at column 8)'),
    ('a: [1\nb: 2', "is not YAML: did not find expected ',' or ']' at line 2, column 2"),
    ('!!seq {a: 1}', 'VALUES: expected a sequence node, but found mapping at column 1'),
    ('x' * ((1 << 20) + 1), 'VALUES: 1048577 characters of YAML, more than the 1048576 taken'),
])
def test_hostile_text_is_one_error_naming_what_is_wrong(text, said):
    start = time.perf_counter()
    with pytest.raises(InputError) as refused:
        load(text, 'VALUES')
    assert said in str(refused.value), str(refused.value)
    assert '\n' not in str(refused.value)
    assert time.perf_counter() - start < 5.0           # measured: at most 0.2 s


def test_a_document_of_the_largest_size_still_loads():
    text = '[' + ', '.join(['1.5'] * 19_990) + ']'
    assert load(text, 'VALUES') == [1.5] * 19_990


def test_a_file_a_node_reads_with_rcl_has_fewer_nodes():
    text = '/**:\n  ros__parameters:\n' + ''.join(f'    p{i}: {i}\n' for i in range(6000))
    assert len(load(text, 'f')['/**']['ros__parameters']) == 6000
    with pytest.raises(InputError, match='more than 10000 YAML nodes'):
        load(text, 'f', max_nodes=yaml_input.MAX_RCL_NODES)


def test_regular_files_are_read_and_the_rest_refused_without_blocking(tmp_path):
    good = tmp_path / 'good.yaml'
    good.write_text('a: 1\n')
    assert load_file(good) == {'a': 1}
    fifo = tmp_path / 'fifo.yaml'
    os.mkfifo(fifo)
    (tmp_path / 'dir.yaml').mkdir()
    huge = tmp_path / 'huge.yaml'
    with open(huge, 'wb') as f:
        f.truncate(3 << 30)
    over = tmp_path / 'over.yaml'
    over.write_bytes(b'#' * ((1 << 20) + 1))
    bad = tmp_path / 'bad.yaml'
    bad.write_bytes(b'a: "\xc3\x28"\n')
    cases = [(fifo, 'a FIFO (named pipe), not a regular file'),
             ('/dev/zero', 'a character device, not a regular file'),
             (tmp_path / 'dir.yaml', 'a directory, not a regular file'),
             (huge, '3221225472 bytes, more than the 1048576 taken'),
             (over, '1048577 bytes, more than the 1048576 taken'),
             (bad, 'not UTF-8 text (the byte 0xc3 at offset 4)'),
             (tmp_path / 'missing.yaml', 'no such file or directory'),
             ('a\x00b', 'not a file name')]
    for path, said in cases:
        done = threading.Event()
        errors: list[str] = []

        def read(p=path, done=done, errors=errors) -> None:
            try:
                read_file(p, f'config {p}')
            except InputError as exc:
                errors.append(str(exc))
            done.set()
        threading.Thread(target=read, daemon=True).start()
        assert done.wait(10.0), f'{path}: the read blocked'
        assert errors == [f'config {path}: {said}'], errors


def test_a_file_that_says_it_is_empty_is_read_within_the_cap():
    # /proc files report a size of 0: the read is bounded all the same.
    assert 'Name:' in read_file('/proc/self/status', 'status')
