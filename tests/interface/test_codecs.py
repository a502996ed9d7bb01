"""The drive's messages and the one CDR codec against independent implementations: the ROS
types the rosidl tool chain generated from the same .msg files (rclpy's serialisation, the one
the nodes' peers use), `rosidl hash` and the rosbags typestore (no ROS code)."""

from __future__ import annotations

import array
import importlib
import json
import math
import os
import random
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from bldc_commutator_pkg.interface import cdr, msgdef, wire
from bldc_commutator_pkg.interface.cdr import CdrError
from bldc_commutator_pkg.interface.wire import Delegation, Reply, StopMessage, WireError

ROOT = Path(__file__).resolve().parents[2]
OURS = sorted(f'bldc_interfaces/msg/{p.stem}' for p in (ROOT / 'bldc_interfaces' / 'msg')
              .glob('*.msg'))
# The standard types the drive speaks besides its own, through the same codec.
STANDARD = ['tf2_msgs/msg/TFMessage', 'sensor_msgs/msg/JointState', 'rosgraph_msgs/msg/Clock',
            'diagnostic_msgs/msg/DiagnosticArray', 'std_msgs/msg/String',
            'geometry_msgs/msg/TwistStamped', 'nav_msgs/msg/Odometry', 'std_msgs/msg/Empty',
            'std_msgs/msg/Float64MultiArray', 'std_msgs/msg/UInt8MultiArray']
JAZZY_TF_MESSAGE = 'RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087'
TYPESTORE = get_typestore(Stores.ROS2_JAZZY)


def ros_class(msgtype: str):
    pkg, _, name = msgtype.split('/')
    return getattr(importlib.import_module(f'{pkg}.msg'), name)


def random_message(msgtype: str, rnd: random.Random):
    """An rclpy message of `msgtype` with every field random within its type."""
    msg = ros_class(msgtype)()
    for f in msgdef.INSTALLED(msgtype).fields:
        def one(kind: str):
            if kind == 'bool':
                return rnd.random() < 0.5
            if kind in ('float32', 'float64'):
                value = rnd.choice([0.0, -1.5, 1e-300, 1e300, math.inf, -math.inf,
                                    rnd.uniform(-1e3, 1e3)])
                return float(np.float32(value)) if kind == 'float32' and math.isfinite(
                    value) and abs(value) < 1e38 else (value if kind == 'float64' else 0.25)
            if kind in ('string', 'wstring'):
                return ''.join(rnd.choice('ab/_ äÖ€𝄞') for _ in range(rnd.randrange(6)))
            if kind in msgdef.PRIMITIVES:
                code, size = msgdef.PRIMITIVES[kind]
                bits = 8 * size
                low, high = ((0, 2 ** bits - 1) if code.isupper() or kind in ('byte', 'char')
                             else (-2 ** (bits - 1), 2 ** (bits - 1) - 1))
                return rnd.choice([low, high, 0, rnd.randint(low, high)])
            return random_message(kind, rnd)
        if f.sequence or f.length is not None:
            n = f.length if f.length is not None else rnd.randrange(min(f.bound or 4, 4) + 1)
            values = [one(f.type) for _ in range(n)]
            if f.type == 'byte':
                values = [bytes([v]) for v in values]
            elif f.type == 'char' and not f.sequence:
                values = [v for v in values]
            setattr(msg, f.name, values)
        else:
            value = one(f.type)
            if f.type == 'byte':
                value = bytes([value])
            setattr(msg, f.name, value)
    return msg


def same(record, msg) -> bool:
    """A record of our codec holds exactly the rclpy message's values."""
    if hasattr(msg, 'get_fields_and_field_types'):
        return all(same(getattr(record, name), getattr(msg, name))
                   for name in msg.get_fields_and_field_types())
    if isinstance(msg, (bytes, bytearray)) and isinstance(record, (bytes, bytearray)):
        return bytes(record) == bytes(msg)
    if isinstance(msg, (list, tuple, array.array, np.ndarray)):
        a, b = list(record), list(msg)
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(msg, bytes):
        return record == msg[0]
    if isinstance(msg, float) or isinstance(record, float):
        return (math.isnan(msg) and math.isnan(record)) or float(record) == float(msg)
    return record == msg


@pytest.mark.parametrize('msgtype', OURS + STANDARD)
def test_every_type_round_trips_through_rclpys_serialisation(msgtype):
    rnd = random.Random(msgtype)
    codec = cdr.Codec(msgtype)
    for _ in range(20):
        msg = random_message(msgtype, rnd)
        raw = serialize_message(msg)
        record = codec.decode(raw)
        assert same(record, msg)
        back = deserialize_message(codec.encode(record), ros_class(msgtype))
        assert back == msg or same(codec.decode(serialize_message(back)), msg)


@pytest.mark.ros
@pytest.mark.parametrize('msgtype', OURS + ['tf2_msgs/msg/TFMessage'])
def test_every_type_hash_is_what_rosidl_hash_and_rosbags_compute(msgtype, tmp_path):
    pkg, _, name = msgtype.split('/')
    installed = msgdef.type_hash(msgtype)
    assert installed.startswith('RIHS01_')
    share = Path(sys.prefix) / 'share'
    done = subprocess.run(
        [str(Path(sys.prefix) / 'bin' / 'rosidl'), 'hash', '-o', str(tmp_path), '-I',
         str(share), pkg, f'{share / pkg}:msg/{name}.idl'],
        capture_output=True, text=True, env={**os.environ, 'AMENT_PREFIX_PATH': sys.prefix})
    assert done.returncode == 0, done.stderr
    computed = json.loads((tmp_path / 'msg' / f'{name}.json').read_text())
    assert computed['type_hashes'][0]['hash_string'] == installed
    store = get_typestore(Stores.ROS2_JAZZY)
    for dep in [msgtype, *msgdef.nested_types(msgtype)]:
        store.register(get_types_from_msg(msgdef.installed_text(dep), dep))
    assert store.hash_rihs01(msgtype) == installed


def test_the_built_tf_message_is_jazzys():
    assert msgdef.type_hash('tf2_msgs/msg/TFMessage') == JAZZY_TF_MESSAGE
    assert ros_class('tf2_msgs/msg/TFMessage').__module__.startswith('tf2_msgs.msg')


def test_rosbags_decodes_our_bytes_as_we_do():
    store = get_typestore(Stores.ROS2_JAZZY)
    for dep in [wire.GATES_TYPE, *msgdef.nested_types(wire.GATES_TYPE)]:
        store.register(get_types_from_msg(msgdef.installed_text(dep), dep))
    reply = Reply((0.25, 0.0, 1.0, 0.0, 0.0, 1.0), 5_000, [((0.5,) * 6, 6_000),
                                                             ((0.0,) * 6, -1)])
    got = store.deserialize_cdr(wire.encode_reply(reply, 12, 4_000), wire.GATES_TYPE)
    assert (got.reply, got.seq, got.wake_ns, got.header.stamp.nanosec) == (True, 12, 5_000,
                                                                             4_000)
    assert [tuple(p.duties) for p in got.predictions] == [(0.5,) * 6, (0.0,) * 6]


@pytest.mark.parametrize('halls', [3, 6])
@pytest.mark.parametrize('stamp', [0, 1, 999_999_999, 1_000_000_000, 123_456_789_012])
def test_a_stop_reads_the_same_in_rclpy(halls, stamp):
    from bldc_interfaces.msg import HallStop
    code = 0b101 if halls == 3 else 0b101100
    predicted = ((40, max(stamp - 1, 0), code, (0.5, 0.0, -0.5)),)
    raw = wire.encode_stop(stamp, code, 42, halls, (1.5, -2.25, 0.75), wire.NO_STATE,
                           predicted)
    msg = deserialize_message(raw, HallStop)
    assert msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec == stamp
    assert (msg.header.frame_id, msg.seq, msg.hall_code, msg.hall_count) == ('hall', 42, code,
                                                                            halls)
    assert sum(b << (halls - 1 - k) for k, b in enumerate(msg.hall_levels[:halls])) == code
    assert not any(msg.hall_levels[halls:])
    assert (msg.ia, msg.ib, msg.ic, msg.state_version) == (1.5, -2.25, 0.75, -1)
    assert [(p.seq, p.stamp_ns) for p in msg.predicted_stops] == [(40, max(stamp - 1, 0))]
    assert wire.decode_stop(serialize_message(msg)) == StopMessage(
        stamp, code, 42, (1.5, -2.25, 0.75), wire.NO_STATE, predicted)


@pytest.mark.parametrize('rows', [0, 1, 7])
def test_a_telemetry_batch_round_trips_through_rclpy_column_by_column(rows):
    from bldc_interfaces.msg import Telemetry
    table = np.arange(rows * 12, dtype=float).reshape(rows, 12) * 0.25
    table[:, -1] = np.arange(rows) % 64
    raw = wire.encode_telemetry(table)
    msg = deserialize_message(raw, Telemetry)
    for k, name in enumerate(wire.TELEMETRY_COLUMNS):
        assert np.array_equal(np.asarray(getattr(msg, name), dtype=float), table[:, k]), name
    columns, decoded = wire.decode_telemetry(serialize_message(msg))
    assert columns == wire.TELEMETRY_COLUMNS and np.array_equal(decoded, table)


def test_a_telemetry_batch_whose_columns_differ_in_length_is_refused_by_name():
    from bldc_interfaces.msg import Telemetry
    msg = Telemetry(t=[0.0, 1.0], ia=[1.0])
    with pytest.raises(WireError, match=r'columns differ in length \(t 2, ia 1'):
        wire.decode_telemetry(serialize_message(msg))


@pytest.mark.parametrize('kind', ['plain', 'predictions', 'delegation'])
def test_a_reply_reads_the_same_in_rclpy_and_back(kind):
    from bldc_commutator_pkg import Commutator
    from bldc_interfaces.msg import GateCommand
    duties = (0.25, 0.0, 1.0, 0.0, 0.0, 1.0)
    state = Commutator().state()
    reply = {'plain': Reply(duties, 5_000),
             'predictions': Reply(duties, 5_000, [((0.5,) * 6, 6_000), ((0.0,) * 6, -1)]),
             'delegation': Reply(duties, 5_000, (), Delegation(7, state))}[kind]
    msg = deserialize_message(wire.encode_reply(reply, 12, 4_000), GateCommand)
    assert (tuple(msg.duties), msg.reply, msg.seq, msg.wake_ns) == (duties, True, 12, 5_000)
    got = wire.decode_gates(serialize_message(msg))
    assert (got.duties, got.seq, got.wake, got.stamp_ns) == (duties, 12, 5_000, 4_000)
    assert list(got.predictions) == [tuple(p) for p in reply.predictions]
    if kind == 'delegation':
        assert got.delegation.version == 7
        assert got.delegation.state.parameters == state.parameters
        assert Commutator.from_state(got.delegation.state).state() == state
    else:
        assert got.delegation is None
    plain = wire.decode_gates(wire.encode_gates(duties))
    assert (plain.duties, plain.seq) == (duties, None)


def test_strings_and_diagnostics_as_rclpy_wrote_them():
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from std_msgs.msg import String
    assert cdr.decode('std_msgs/msg/String', serialize_message(String(data='motor: {ke: 1}'))
                      ).data == 'motor: {ke: 1}'
    assert deserialize_message(cdr.encode('std_msgs/msg/String', {'data': 'ä b'}),
                               String).data == 'ä b'
    msg = DiagnosticArray(status=[DiagnosticStatus(
        level=DiagnosticStatus.WARN, name='/ns/bldc_plant: plant', message='waiting',
        hardware_id='bldc_plant', values=[KeyValue(key='stops', value='12')])])
    msg.header.stamp.sec = 3
    got = cdr.decode('diagnostic_msgs/msg/DiagnosticArray', serialize_message(msg))
    assert got.header.stamp.sec == 3 and got.status[0].level == 1
    assert got.status[0].values[0] == ('stops', '12')


def test_bad_bytes_say_what_is_wrong_and_never_index_out_of_range():
    from std_msgs.msg import Float64MultiArray, String
    string = cdr.codec('std_msgs/msg/String')
    with pytest.raises(CdrError, match='not a CDR message'):
        string.decode(b'\x07\x07')
    good = serialize_message(String(data='abcdef'))
    for cut in range(len(good)):
        with pytest.raises(CdrError):
            string.decode(good[:cut])
    huge = bytearray(serialize_message(Float64MultiArray(data=[1.0])))
    struct.pack_into('<I', huge, 12, 2**31)             # the data count
    with pytest.raises(CdrError, match='does not fit'):
        cdr.decode('std_msgs/msg/Float64MultiArray', bytes(huge))
    raw = bytearray(good)
    raw[-2] = 0xff                                      # not UTF-8
    with pytest.raises(CdrError, match='not UTF-8'):
        string.decode(bytes(raw))
    stop = wire.encode_stop(5, 0b101, 1, 3)
    for cut in range(len(stop)):
        with pytest.raises(WireError):
            wire.decode_stop(stop[:cut])


def test_a_value_that_does_not_fit_its_field_is_named():
    with pytest.raises(CdrError, match='hall_code'):
        cdr.encode(wire.HALL_TYPE, {'hall_code': 300})
    with pytest.raises(CdrError, match='duties must hold 6'):
        cdr.encode(wire.GATES_TYPE, {'duties': (0.0,) * 5})
    with pytest.raises(CdrError, match='predictions holds 65 items, at most 64'):
        cdr.encode(wire.GATES_TYPE, {'predictions': [{}] * 65})
    with pytest.raises(CdrError, match='has no field'):
        cdr.encode(wire.GATES_TYPE, {'duty': 1.0})


def _stop_bytes(**change) -> bytes:
    values = {'header': {'stamp': {'sec': 1}}, 'seq': 2, 'hall_code': 0b101001,
              'hall_count': 6, 'state_version': -1, **change}
    return cdr.encode(wire.HALL_TYPE, values)


@pytest.mark.parametrize(('change', 'field'), [
    ({'hall_code': 99}, 'hall_code'), ({'ia': math.nan}, 'ia'), ({'ic': math.inf}, 'ic'),
    ({'state_version': -5}, 'state_version'), ({'header': {'stamp': {'sec': -1}}}, 'stamp'),
    ({'seq': 2 ** 64 - 1}, 'seq'),
    ({'current_ticks': [{'duties': (2.0, 0, 0, 0, 0, 0)}]}, 'duty tick 0 Q1'),
    ({'current_ticks': [{'ia': math.nan}]}, 'tick 0 ia'),
    ({'current_ticks': [{'wake_ns': -7}]}, 'tick 0 wake_ns'),
    ({'predicted_stops': [{'hall_code': 70}]}, 'predicted stop 0'),
    ({'predicted_stops': [{'ib': math.nan}]}, 'predicted stop 0 ib'),
])
def test_the_stop_decoder_refuses_bad_values_naming_the_field(change, field):
    with pytest.raises(WireError, match=f'hall message refused: {field}'):
        wire.decode_stop(_stop_bytes(**change))


@pytest.mark.parametrize(('change', 'field'), [
    ({'duties': (math.nan, 0, 0, 0, 0, 0)}, 'duty Q1'),
    ({'duties': (0, 0, 0, 0, 0, 1.5)}, 'duty Q6'),
    ({'reply': True, 'wake_ns': -3}, 'wake_ns'),
    ({'reply': True, 'predictions': [{'duties': (0, 0, -1, 0, 0, 0)}]}, 'duty prediction 1 Q3'),
    ({'reply': True, 'predictions': [{'wake_ns': -9}]}, 'prediction 1 wake_ns'),
    ({'reply': True, 'delegation': [{'state_version': -1}]}, 'delegation state_version'),
    ({'reply': True, 'predictions': [{}], 'delegation': [{}]}, 'a reply holds predictions'),
])
def test_the_gates_decoder_refuses_bad_values_naming_the_field(change, field):
    with pytest.raises(WireError, match=f'gates message refused: {field}'):
        wire.decode_gates(cdr.encode(wire.GATES_TYPE, change))


@pytest.mark.parametrize('t', [0.0, 1e-9, 0.1, 0.3, 1 / 3, 1.0000000005, 123.456789012345,
                               math.pi])
def test_wake_times_round_up_and_stop_times_to_the_nearest_ns(t):
    ns = wire.wake_ns(t)
    assert wire.ns_to_s(ns) >= t and wire.ns_to_s(ns - 1) < t
    assert abs(wire.stop_ns(t) - t * 1e9) <= 0.5 + 1e-6 * t * 1e9 * 1e-9
    assert wire.wake_ns(math.inf) == wire.NO_WAKE


def test_the_protocol_constants_are_the_messages():
    assert (wire.NO_WAKE, wire.NO_STATE, wire.NOT_DELEGATING) == (-1, -1, -2)
    assert (wire.MAX_PREDICTIONS, wire.MAX_BATCHED_TICKS) == (64, 512)
    assert wire.TELEMETRY_COLUMNS == ('t', 'ia', 'ib', 'ic', 'va', 'vb', 'vc', 'vn', 'torque',
                                      'omega_m', 'theta_e', 'hall_code')


def test_the_state_message_has_the_fields_of_the_state_dataclasses():
    import dataclasses

    from bldc_commutator_pkg.control import (
        commutator_state,
        hall_tracker,
        interlock,
        speed_estimator,
        speed_loop,
    )
    pairs = {'CommutatorState': commutator_state.CommutatorState,
             'CurrentRegulationState': commutator_state.CurrentRegulationState,
             'HallTrackerState': hall_tracker.HallTrackerState,
             'HallFault': hall_tracker.HallFaultState,
             'InterlockState': interlock.InterlockState,
             'SpeedEstimatorState': speed_estimator.SpeedEstimatorState,
             'SpeedLoopState': speed_loop.SpeedLoopState}
    for name, cls in pairs.items():
        message = [f.name for f in msgdef.INSTALLED(f'bldc_interfaces/msg/{name}').fields]
        assert message == [f.name for f in dataclasses.fields(cls)], name


def test_the_hot_paths_read_and_write_what_the_codec_does():
    """The plant's stops and the commutator's replies go through one struct call of their
    shape (wire._plant_stop, _commutator_reply and the encoders' packers): every such message
    must be the codec's, byte for byte and value for value; rclpy reads it (above) as the codec
    does."""
    rnd = random.Random(7)
    for _ in range(300):
        predicted = tuple((rnd.randrange(2**40), rnd.randrange(2**50), rnd.randrange(64),
                           (rnd.uniform(-50, 50), 0.0, -1.5)) for _ in range(rnd.choice(
                               (0, 1, 4, 64))))
        ticks = tuple((float(rnd.randrange(2**40)), float(rnd.randrange(64)), 1.0, -2.0, 0.5,
                       *(rnd.random() for _ in range(6)), float(rnd.choice((-1, 5000))))
                      for _ in range(rnd.choice((0, 0, 3, 512))))
        args = (rnd.randrange(2**60), rnd.randrange(64), rnd.randrange(2**62), rnd.choice((3, 6)),
                (rnd.uniform(-9, 9), rnd.uniform(-9, 9), 0.25), rnd.choice((-2, -1, 0, 9)),
                predicted, ticks)
        raw = wire.encode_stop(*args)
        record = wire.decode_stop_message(raw)
        assert raw == cdr.encode(wire.HALL_TYPE, record)
        assert wire._plant_stop(raw, 'hall') == wire.stop_of(record) == wire.decode_stop(raw)
        duties = tuple(rnd.random() for _ in range(6))
        reply = Reply(duties, rnd.choice((-1, 10**9)), [(tuple(rnd.random() for _ in range(6)),
                                                         rnd.randrange(2**40))
                                                        for _ in range(rnd.choice((0, 4, 64)))])
        raw = wire.encode_reply(reply, rnd.randrange(2**62), rnd.randrange(2**60))
        record = cdr.decode(wire.GATES_TYPE, raw)
        assert raw == cdr.encode(wire.GATES_TYPE, record)
        assert wire._commutator_reply(raw) == wire.gates_of(record) == wire.decode_gates(raw)


def test_a_message_the_hot_path_cannot_take_goes_the_general_way():
    other_frame = cdr.encode(wire.HALL_TYPE, {'header': {'frame_id': 'x'}, 'hall_code': 5,
                                              'seq': 3, 'hall_count': 3})
    assert wire._plant_stop(other_frame, 'hall') is None
    assert wire.decode_stop(other_frame).seq == 3
    nan = cdr.encode(wire.HALL_TYPE, {'header': {'frame_id': 'hall'}, 'hall_code': 5,
                                      'hall_count': 3, 'ia': math.nan})
    assert wire._plant_stop(nan, 'hall') is None
    with pytest.raises(WireError, match='ia must be finite'):
        wire.decode_stop(nan)
    with pytest.raises(CdrError, match='field hall_code = 300 does not fit uint8'):
        wire.encode_stop(5, 300, 1, 6)
    with pytest.raises(CdrError, match='duties = .* does not fit float64'):
        wire.encode_reply(Reply(('x',) * 6, 5), 1, 0)
