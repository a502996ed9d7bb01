"""composed: the plant and commutator nodes in one process.

Same parameters (`--ros-args --params-file`, node names bldc_plant and bldc_commutator) and
topics as the two processes; the process ends when the plant's run ends. In lock-step the plant
hands each stop to the commutator directly (no DDS between them, no serialisation); `hall` and
`gates` are published only while something else (a recorder) subscribes to them, and a
recorder counted in the plant's `hall_readers` is waited for on both.

With the plant's parameter `storage.uri` (a new bag directory, as rosbag2's composable
recorder names it) the run is recorded from inside the process (nodes/inprocess_recorder.py):
every message of both nodes, hall and gates included, written as it is published.
"""

from __future__ import annotations

import sys

from bldc_commutator_pkg.interface.wire import Reply, StopMessage
from bldc_commutator_pkg.node import ros_params
from bldc_commutator_pkg.node.commutator_node import CommutatorNode
from bldc_commutator_pkg.node.spin import DriveNode
from bldc_commutator_pkg.node.spin import main as run_main

from .inprocess_recorder import STORAGE_URI, InProcessRecorder
from .plant_node import PlantNode


def build() -> list[DriveNode]:
    commutator = CommutatorNode(local=True)

    def reply(stop: StopMessage) -> Reply | None:
        got = commutator.reply_local(stop)
        if got is not None and commutator.gates_watched:
            commutator.publish_reply(stop, got)
        return got
    plant = PlantNode(local=reply, local_gates_readers=commutator.watch_gates)
    nodes: list[DriveNode] = [commutator, plant]
    bag = ros_params.declare(plant, [STORAGE_URI])[STORAGE_URI.name]
    if bag:
        # Last in the list: its finish() closes the bag after the nodes said their last.
        nodes.append(InProcessRecorder(bag, nodes))
        commutator.recorded = plant.recorded = True
        commutator.watch_gates()
        # What they published before it was there: the descriptions, which a recorder over
        # DDS gets from their transient-local history.
        commutator.publish_description(again=True)
        plant.publish_description()
    return nodes


def main(args: list[str] | None = None) -> int:
    return run_main('composed', build, args)


if __name__ == '__main__':
    sys.exit(main())
