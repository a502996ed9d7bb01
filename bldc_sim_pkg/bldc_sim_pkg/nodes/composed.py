"""composed: the plant and commutator nodes in one process, on rclpy's EventsExecutor.

Same parameters (`--ros-args --params-file`, node names bldc_plant and bldc_commutator) and
topics as the two processes; the process ends when the plant's run ends. In lock-step the plant
hands each stop to the commutator object directly (no DDS wait) and both still publish hall
and gates, so a recorder sees the same messages.
"""

from __future__ import annotations

import sys

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from bldc_commutator_pkg.commutator_node import CommutatorNode, make_executor, spin_until_done
from bldc_commutator_pkg.specs import ParameterError

from .plant_node import PlantNode


def main(args=None) -> int:
    try:
        rclpy.init(args=args)
    except Exception as exc:       # a malformed --ros-args
        print(f'composed: {exc}', file=sys.stderr)
        return 2
    nodes: list[Node] = []
    plant = None
    try:
        commutator = CommutatorNode(local=True)
        nodes.append(commutator)
        plant = PlantNode(local_answer=commutator.answer_local)
        nodes.append(plant)
        executor = make_executor()
        for node in nodes:
            executor.add_node(node)
        spin_until_done(executor, nodes)
        plant.flush()
        commutator.flush()
        if commutator.summary():
            print(f'composed: {commutator.summary()}', flush=True)
    except ParameterError as exc:
        print(f'composed: {exc}', file=sys.stderr)
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
    return 1 if plant is not None and plant.state == 'fault' else 0


if __name__ == '__main__':
    sys.exit(main())
