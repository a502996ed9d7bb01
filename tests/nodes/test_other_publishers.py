"""A second drive on the domain does not go unsaid: a node whose topic another node publishes
too (a second commutator on gates, a second plant on hall and /clock) says so in its log and
on /diagnostics (level warn), and says nothing of the kind alone."""

from __future__ import annotations

from node_harness import COMMUTATOR, PLANT, Listener, Output, Processes


def statuses(diagnostics, name: str) -> list:
    return [s for msg in list(diagnostics) for s in msg.status if s.name == name]


def pairs(status) -> dict[str, str]:
    return {kv.key: kv.value for kv in status.values}


def test_a_second_commutator_and_a_second_plant_are_named(ros):
    from diagnostic_msgs.msg import DiagnosticArray
    listener = Listener('others')
    diagnostics = listener.subscribe(DiagnosticArray, '/diagnostics', 1000)
    try:
        with Processes() as procs:
            args = ['-p', 'diagnostics_period:=0.2']
            first = procs.start(COMMUTATOR + ['--ros-args', *args, '-r', '__node:=first'])
            out = Output(first)
            alone = '/first: commutator'
            listener.wait(lambda: statuses(diagnostics, alone), timeout=60, what='its status')
            assert pairs(statuses(diagnostics, alone)[-1])['other_publishers'] == 'none'
            procs.start(COMMUTATOR + ['--ros-args', *args, '-r', '__node:=second'])
            plants = [procs.start(PLANT + ['--ros-args', '-r', f'__node:={name}',
                                           '-p', 'hall_readers:=0'])
                      for name in ('plant_a', 'plant_b')]

            def named(name: str, words: str) -> bool:
                found = statuses(diagnostics, name)
                return bool(found) and words in pairs(found[-1])['other_publishers']
            listener.wait(lambda: named(alone, '/gates has 1 other publisher(s): another '
                                               'commutator'), timeout=60,
                          what='the first commutator naming the second')
            last = statuses(diagnostics, alone)[-1]
            assert last.level in (b'\x01', 1) and 'other publisher' in last.message
            out.wait_for(r'/gates has 1 other publisher\(s\): another commutator; its '
                         r'messages mix', timeout=30)
            listener.wait(lambda: named('/plant_a: plant', '/hall has 1 other publisher(s): '
                                                           'another plant')
                          and named('/plant_a: plant', '/clock has 1 other publisher'),
                          timeout=60, what='the plant naming the other plant')
            assert all(p.poll() is None for p in plants)
    finally:
        listener.close()
