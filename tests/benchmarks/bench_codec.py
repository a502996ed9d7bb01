"""What the drive's messages cost per stop: the project's codec, rclpy's own messages, and the
layouts on standard messages the drive used before bldc_interfaces, on one run's traffic.

The traffic is the rated-point run (default motor, 6 Halls, prediction_depth 4, 0.2 s of sim
time) as the lock-step loop makes it in process: every stop the plant waits at (with the stops
predictions answered before it) and every reply. Each way encodes and decodes all of it, the
plant's side and the commutator's, and is timed by CPU time (best of --repeats), per stop of
the run:

- `codec`: interface/wire.py over interface/cdr.py, what the nodes run (bytes in, checked
  objects out);
- `rclpy messages`: the generated bldc_interfaces classes built field by field and serialised
  with rclpy.serialization, and back (the values read out of the message objects);
- `before`: the old layouts (a JointState per stop, predicted ones included, a
  Float64MultiArray per reply), from the old wire module of git revision --before (default: the
  last revision that has it), if this is a git checkout.

    .venv/bin/python tests/benchmarks/bench_codec.py [--repeats N] [--before REV]
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bldc_commutator_pkg import Commutator, CommutatorParams, SpeedLoopParams
from bldc_commutator_pkg.interface import wire
from bldc_commutator_pkg.interface.lockstep import CommutatorSide
from bldc_sim_pkg.cosim import LockstepPlant, run_in_process
from bldc_sim_pkg.plant import Plant, PlantOptions, load_params

ROOT = Path(__file__).resolve().parents[2]
OLD_WIRE = 'bldc_commutator_pkg/bldc_commutator_pkg/interface/wire.py'
BEFORE = '389a781'          # the last revision with the old layouts


def traffic(seconds: float = 0.2) -> tuple[list, list, int]:
    """(the stops sent, the replies, the stops in all) of the rated-point run."""
    params = load_params()
    commutator = Commutator(CommutatorParams(hall_count=6, pole_pairs=params.pole_pairs),
                            SpeedLoopParams())
    commutator.set_speed(params.rated_speed)
    lockstep = LockstepPlant(Plant(params, PlantOptions(hall_count=6)))
    sent: list = []
    replies: list = []
    stops = run_in_process(lockstep, CommutatorSide(commutator, depth=4), seconds,
                           on_stop=sent.append,
                           on_reply=lambda stop, reply: replies.append((stop, reply)))
    return sent, replies, stops


def best(repeats: int, work) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.process_time()
        work()
        times.append(time.process_time() - t0)
    return min(times)


def with_codec(sent, replies) -> None:
    for stop in sent:
        wire.decode_stop(wire.encode_stop(stop.stamp, stop.code, stop.seq, 6, stop.currents,
                                          stop.state_version, stop.predicted_stops, stop.ticks))
    for stop, reply in replies:
        wire.decode_gates(wire.encode_reply(reply, stop.seq, stop.stamp))


def with_rclpy(sent, replies) -> None:
    from rclpy.serialization import deserialize_message, serialize_message

    from bldc_interfaces.msg import GateCommand, GatePrediction, HallStop, PredictedStop
    for stop in sent:
        msg = HallStop(seq=stop.seq, hall_code=stop.code, hall_count=6,
                       ia=stop.currents[0], ib=stop.currents[1], ic=stop.currents[2],
                       state_version=stop.state_version)
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stop.stamp, 1_000_000_000)
        msg.header.frame_id = 'hall'
        msg.hall_levels = [bool(stop.code >> (5 - k) & 1) for k in range(6)]
        msg.predicted_stops = [PredictedStop(seq=s, stamp_ns=t, hall_code=c, ia=i[0], ib=i[1],
                                             ic=i[2]) for s, t, c, i in stop.predicted_stops]
        got = deserialize_message(serialize_message(msg), HallStop)
        (got.seq, got.hall_code, got.ia, got.ib, got.ic, got.state_version,
         [(p.seq, p.stamp_ns, p.hall_code, p.ia, p.ib, p.ic) for p in got.predicted_stops])
    for stop, reply in replies:
        msg = GateCommand(duties=list(reply.duties), reply=True, seq=stop.seq,
                          wake_ns=int(reply.wake),
                          predictions=[GatePrediction(duties=list(d), wake_ns=int(w))
                                       for d, w in reply.predictions])
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stop.stamp, 1_000_000_000)
        got = deserialize_message(serialize_message(msg), GateCommand)
        (tuple(got.duties), got.seq, got.wake_ns,
         [(tuple(p.duties), p.wake_ns) for p in got.predictions])


def old_wire(revision: str):
    """The wire module of `revision` (with its cdr), imported from git, or None."""
    folder = Path(tempfile.mkdtemp(prefix='bench-codec-'))
    package = folder / 'old_interface'
    package.mkdir()
    for name in ('wire.py', 'cdr.py', 'conventions.py', '__init__.py'):
        path = f'{OLD_WIRE.rsplit("/", 1)[0]}/{name}'
        done = subprocess.run(['git', '-C', str(ROOT), 'show', f'{revision}:{path}'],
                              capture_output=True, text=True)
        if done.returncode:
            return None
        text = done.stdout if name != '__init__.py' else ''
        (package / name).write_text(text)
    spec = importlib.util.spec_from_file_location('old_interface', package / '__init__.py',
                                                  submodule_search_locations=[str(package)])
    module = importlib.util.module_from_spec(spec)
    sys.modules['old_interface'] = module
    spec.loader.exec_module(module)
    return importlib.import_module('old_interface.wire')


def with_old(old, sent, replies) -> None:
    hall, hall_in = old.HallEncoder(6), old.HallDecoder()
    gates, gates_in = old.GatesEncoder(), old.GatesDecoder()
    for stop in sent:
        for seq, stamp, code, currents in stop.predicted_stops:   # each sent on its own
            hall_in.decode(hall.encode(stamp, code, seq, currents, stop.state_version, True))
        hall_in.decode(hall.encode(stop.stamp, stop.code, stop.seq, stop.currents,
                                   stop.state_version))
    for stop, reply in replies:
        gates_in.decode(gates.encode(old.Reply(reply.duties, reply.wake, reply.predictions),
                                     stop.seq, stop.stamp))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--repeats', type=int, default=5)
    ap.add_argument('--before', default=BEFORE, help='git revision of the old layouts')
    args = ap.parse_args()
    sent, replies, stops = traffic()
    print(f'load average at the start: {" ".join(f"{v:.2f}" for v in os.getloadavg())}')
    print(f'traffic: {stops} stops, {len(sent)} sent (the others answered by predictions), '
          f'{len(replies)} replies')
    ways = [('codec', lambda: with_codec(sent, replies)),
            ('rclpy messages', lambda: with_rclpy(sent, replies))]
    old = old_wire(args.before)
    if old is not None:
        ways.append((f'before ({args.before})', lambda: with_old(old, sent, replies)))
    else:
        print(f'before: no revision {args.before} in this checkout, left out')
    for name, work in ways:
        seconds = best(args.repeats, work)
        print(f'{name}: {1e6 * seconds / stops:.2f} us per stop of the run (encode and decode, '
              f'both sides; {1e6 * seconds / len(sent):.1f} us per message pair sent)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
