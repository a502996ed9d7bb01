"""Hostile inputs for the drive, generated, and what the drive does with each (ROS-free).

Each input class has a generator of cases (`random.Random` in, a case out) and a judge that
feeds one case to the part of the drive that takes it from the network or the user, and
returns how it ended:

- 'refused': refused with a message that names what was wrong;
- 'handled': taken (a valid input), the drive in a consistent state;
- 'safe': the drive went to a documented safe state (the bridge off);
- 'crash': anything else (an exception the drive does not expect), with its text.

A shoot-through applied to the plant is a crash whatever else happened. The classes: gates
messages (the plant side), hall messages (the commutator side), commands, parameters
(start-up and run time) and commutator states (what the plant builds its shadow from).
Messages are the bldc_interfaces types with hostile values in every field (any value its
type can carry), sometimes cut or flipped bytes.
`tests/test_fuzz_inputs.py` runs them under Hypothesis in CI; `tests/benchmarks/bench_fuzz.py`
runs at least 10,000 cases of each and prints the counts.
"""

from __future__ import annotations

import math
import random
from collections.abc import Callable
from typing import Any

from bldc_commutator_pkg.control.commutator import Commutator
from bldc_commutator_pkg.control.drive import COMMUTATOR_PARAMETER_SPECS, CommutatorDrive
from bldc_commutator_pkg.interface import cdr, msgdef, wire
from bldc_commutator_pkg.interface.lockstep import PlantSide, ProtocolError
from bldc_commutator_pkg.interface.specs import ParameterError
from bldc_commutator_pkg.interface.wire import WireError
from bldc_sim_pkg.cosim import LockstepPlant
from bldc_sim_pkg.plant import Plant, PlantOptions, load_params
from bldc_sim_pkg.plant.bridge import ShootThroughError

SPECIAL = (math.nan, math.inf, -math.inf, 0.0, -0.0, 1.0, -1.0, 2.0, 0.5, 1e300, -1e300,
           1e-300, 2.0**53, 2.0**63, -(2.0**63), 64.0, 63.0, 99.0, 0.999999999, 1.0000001)


def number(rng: random.Random) -> float:
    """A float a hostile or broken publisher might send."""
    pick = rng.random()
    if pick < 0.5:
        return rng.choice(SPECIAL)
    if pick < 0.75:
        return rng.uniform(-2.0, 2.0)
    return rng.choice((1.0, -1.0)) * 10.0 ** rng.uniform(-12, 308)


def hostile(rng: random.Random, msgtype: str, base: Any = None, rate: float = 0.3) -> Any:
    """A record of `msgtype` (from `base`, or its defaults) with some fields, nested ones
    too, set to values a hostile or broken publisher might send: any value the field's type
    can carry. Sequences get up to their bound in items."""
    definition = msgdef.INSTALLED(msgtype)
    codec = cdr.codec(msgtype)
    record = base if base is not None else codec.make()
    values = {}
    for f in definition.fields:
        value = getattr(record, f.name)
        if rng.random() < rate:
            value = _value(rng, f, value)
        elif f.is_message and not f.sequence and f.length is None:
            value = hostile(rng, f.type, value, rate)
        values[f.name] = value
    return codec.make(**values)


def _scalar(rng: random.Random, kind: str) -> Any:
    if kind in ('float32', 'float64'):
        return number(rng) if kind == 'float64' else rng.choice((0.0, 1.0, math.nan, math.inf))
    if kind == 'bool':
        return rng.random() < 0.5
    if kind in ('string', 'wstring'):
        return rng.choice(('', 'x', 'ä' * 50, 'hall_count', 'kp', '\x00'))
    if kind in msgdef.PRIMITIVES:
        code, size = msgdef.PRIMITIVES[kind]
        low, high = (0, 2 ** (8 * size) - 1) if code.isupper() else (
            -2 ** (8 * size - 1), 2 ** (8 * size - 1) - 1)
        return rng.choice((low, high, 0, 1, -1 if low < 0 else 2, rng.randint(low, high)))
    return hostile(rng, kind, None, 0.5)


def _value(rng: random.Random, f: msgdef.Field, old: Any) -> Any:
    if f.sequence:
        n = min(rng.choice((0, 1, 2, f.bound or 3)), f.bound if f.bound is not None else 3)
        items = [_scalar(rng, f.type) for _ in range(n)]
        return bytes(v & 0xff for v in items) if f.type in ('uint8', 'byte') else items
    if f.length is not None:
        items = list(old)
        items[rng.randrange(f.length)] = _scalar(rng, f.type)
        return bytes(items) if f.type in ('uint8', 'byte') else items
    return _scalar(rng, f.type)


# -- gates: what the plant takes from the network -----------------------------------------------
def gates_case(rng: random.Random) -> bytes:
    base = cdr.codec(wire.GATES_TYPE).make(
        reply=rng.random() < 0.8, seq=rng.choice((0, 0, 1)), wake_ns=rng.choice((100_000, -1)),
        duties=tuple(rng.choice((0.0, 0.5, 1.0)) for _ in range(6)))
    return mangle(rng, cdr.encode(wire.GATES_TYPE, hostile(rng, wire.GATES_TYPE, base)))


def mangle(rng: random.Random, raw: bytes) -> bytes:
    """Sometimes cut or flip the bytes too (a broken serialiser, a hostile sender)."""
    pick = rng.random()
    if pick < 0.1 and raw:
        return raw[:rng.randrange(len(raw))]
    if pick < 0.2 and raw:
        buf = bytearray(raw)
        buf[rng.randrange(len(buf))] ^= 1 << rng.randrange(8)
        return bytes(buf)
    return raw


class PlantJudge:
    """A lock-step plant awaiting its reply, as the plant node holds it."""

    def __init__(self) -> None:
        self.params = load_params()
        self.fresh()

    def fresh(self) -> None:
        """A new plant awaiting the reply to its stop 0."""
        self.lockstep = LockstepPlant(Plant(self.params, PlantOptions(hall_count=6)))
        self.stop = self.lockstep.stop_now()

    def __call__(self, raw: bytes) -> tuple[str, str]:
        try:
            msg = wire.decode_gates(raw)
        except WireError as exc:
            return 'refused', str(exc)
        try:
            applied = self.lockstep.receive_gates(msg)
        except (ShootThroughError, ProtocolError) as exc:
            self.fresh()
            return 'safe', str(exc)        # the node turns the bridge off: 'gate command refused'
        except ValueError as exc:
            self.fresh()
            return 'safe', str(exc)
        if applied:
            try:
                self.lockstep.next_stop(self.lockstep.plant.t + 1e-3)
            except ValueError as exc:
                self.fresh()
                return 'safe', str(exc)
            self.fresh()
        return 'handled', ''


# -- hall: what the commutator takes from the network --------------------------------------------
def hall_case(rng: random.Random) -> bytes:
    base = cdr.codec(wire.HALL_TYPE).make(
        header=cdr.codec('std_msgs/msg/Header').make(stamp=cdr.codec(
            'builtin_interfaces/msg/Time').make(sec=rng.choice((0, 0, 1, 2)))),
        seq=rng.choice((0, 1, 3)), hall_code=rng.choice((0b101001, 0b101, 0)),
        hall_count=rng.choice((3, 6)), state_version=rng.choice((-2, -1, 0)))
    return mangle(rng, cdr.encode(wire.HALL_TYPE, hostile(rng, wire.HALL_TYPE, base)))


class CommutatorJudge:
    """A commutator node's drive, in voltage mode or current mode (alternately)."""

    def __init__(self) -> None:
        self.drives = [make_drive('voltage'), make_drive('current')]
        self.turn = 0

    def __call__(self, raw: bytes) -> tuple[str, str]:
        self.turn += 1
        drive = self.drives[self.turn % 2]
        try:
            stop = wire.decode_stop(raw)
        except WireError as exc:
            return 'refused', str(exc)
        try:
            reply = drive.on_stop(stop)
        except ProtocolError as exc:
            return 'refused', str(exc)
        if reply is not None and any(not 0.0 <= d <= 1.0 for d in reply.duties):
            return 'crash', f'a reply with duties {reply.duties}'
        if reply is not None and shoot_through(reply.duties):
            return 'crash', f'a shoot-through reply {reply.duties}'
        return 'handled', ''


def shoot_through(duties: Any) -> bool:
    from bldc_commutator_pkg.interface.conventions import LEGS
    return any(duties[hi] > 0.0 and duties[lo] > 0.0 and duties[hi] + duties[lo] > 1.0
               for hi, lo in LEGS)


def make_drive(mode: str, **values: Any) -> CommutatorDrive:
    chosen = {name: spec.default for name, spec in COMMUTATOR_PARAMETER_SPECS.items()}
    chosen.update(control_mode=mode, speed_setpoint=100.0)
    chosen.update(values)
    return CommutatorDrive(chosen)


# -- commands ------------------------------------------------------------------------------------
COMMANDS = ('speed', 'duty', 'torque', 'erpm', 'vesc_duty')


def command_case(rng: random.Random) -> tuple[str, str, float]:
    return (rng.choice(('voltage', 'current', 'torque')), rng.choice(COMMANDS), number(rng))


class CommandJudge:
    def __init__(self) -> None:
        self.drives = {mode: make_drive(mode, speed_setpoint=0.0 if mode == 'torque' else 100.0)
                       for mode in ('voltage', 'current', 'torque')}

    def __call__(self, case: tuple[str, str, float]) -> tuple[str, str]:
        mode, command, value = case
        drive = self.drives[mode]
        act: dict[str, Callable[[float], str | None]] = {
            'speed': drive.command_speed, 'duty': drive.command_duty,
            'torque': drive.command_torque, 'erpm': drive.command_erpm,
            'vesc_duty': lambda v: drive.command_duty(v, 'commands/motor/duty_cycle', 1.0)}
        refused = act[command](value)
        if refused:
            return 'refused', refused
        # Taken: it must be a value its spec allows, and the commutator must still answer.
        out = drive.commutator.update(drive.side.last_stamp + 1e-3 if drive.side.updates else
                                      0.0, 0b101001, (0.0, 0.0, 0.0))
        if any(not (0.0 <= d <= 1.0) for d in out.duties) or not math.isfinite(
                drive.commutator.loop.target):
            return 'crash', f'{command} {value!r} taken and broke the commutator'
        return 'handled', ''


# -- parameters ----------------------------------------------------------------------------------
def parameter_case(rng: random.Random) -> tuple[str, str, Any]:
    name = rng.choice(sorted(COMMUTATOR_PARAMETER_SPECS))
    value = rng.choice((number(rng), rng.randrange(-10, 100), 'text', True, None, [1.0, 2.0],
                        COMMUTATOR_PARAMETER_SPECS[name].default))
    return rng.choice(('start-up', 'run time')), name, value


def parameter_judge(case: tuple[str, str, Any]) -> tuple[str, str]:
    when, name, value = case
    try:
        checked = COMMUTATOR_PARAMETER_SPECS[name].check(value, 'ROS parameter')
    except ParameterError as exc:
        return 'refused', str(exc)
    try:
        if when == 'start-up':
            make_drive('voltage', **{name: checked}) if name != 'control_mode' else make_drive(
                checked)
        else:
            if COMMUTATOR_PARAMETER_SPECS[name].read_only:
                return 'refused', f'parameter {name!r} can be set at start-up only'
            make_drive('voltage').retune({name: checked})
    except ParameterError as exc:
        return 'refused', str(exc)
    return 'handled', ''


# -- commutator states: what the plant builds its shadow from ---------------------------------
STATE_TYPE = 'bldc_interfaces/msg/CommutatorState'
_GOOD_STATE = make_drive('current').commutator.state()


def state_case(rng: random.Random) -> bytes:
    """A delegated reply whose state is the good one with hostile fields (its parameters'
    names and values among them)."""
    state = cdr.codec(STATE_TYPE).decode(wire.encode_state(_GOOD_STATE))
    state = hostile(rng, STATE_TYPE, state, rate=0.1)
    reply = cdr.codec(wire.GATES_TYPE).make(reply=True, wake_ns=100_000, delegation=(
        cdr.codec('bldc_interfaces/msg/Delegation').make(state_version=1, state=(state,)),))
    return mangle(rng, cdr.encode(wire.GATES_TYPE, reply))


def state_judge(raw: bytes) -> tuple[str, str]:
    try:
        msg = wire.decode_gates(raw)
    except WireError as exc:
        return 'refused', str(exc)
    side = PlantSide(load_state=Commutator.from_state)
    side.stop(0, 0b101001, (0.0, 0.0, 0.0), hall_edge=True, at_wake=False, at_end=False)
    try:
        side.receive_gates(msg)
    except ProtocolError as exc:
        return 'refused', str(exc)
    shadow = side.shadow
    if shadow is None:
        return 'handled', ''
    if type(shadow) is not Commutator:
        return 'crash', f'a shadow that is a {type(shadow).__name__}'
    try:                       # the shadow runs the ticks: it must answer, safely, or refuse
        out = shadow.update(1e-4, 0b101001, (0.5, -0.5, 0.0))
    except ValueError as exc:
        return 'safe', str(exc)
    if any(not 0.0 <= d <= 1.0 for d in out.duties) or shoot_through(out.duties):
        return 'crash', f'a shadow answering {out.duties}'
    return 'handled', ''


CLASSES: dict[str, tuple[Callable[[random.Random], Any], Callable[[], Callable[[Any], Any]]]] = {
    'gates messages': (gates_case, PlantJudge),
    'hall messages': (hall_case, CommutatorJudge),
    'commands': (command_case, CommandJudge),
    'parameters': (parameter_case, lambda: parameter_judge),
    'commutator states': (state_case, lambda: state_judge),
}


def judged(judge: Callable[[Any], tuple[str, str]], case: Any) -> tuple[str, str]:
    """The judge's verdict, or 'crash' with the exception it let through."""
    try:
        return judge(case)
    except Exception as exc:       # the point: nothing may get here
        return 'crash', f'{type(exc).__name__}: {exc}'
