"""
composed_graph: nodes of the graph in one process, each its own rclpy node, on one executor.

    composed_graph NODE... --ros-args --params-file a.yaml [--params-file b.yaml]
        [-p bag.folder:=DIR]

NODE is a node of the graph by its name (omp_ros.supervisor.graph_nodes: line_detector,
compass, wheel_servo_1, wheel_servo_2, wheel_servo_3, backstepping_master, bag_recorder,
plant_sim). Each node gets the parameters files and its own arguments (a servo its wheel and
name), as its own process would; they talk through the middleware as between processes, so a
bag records the same. SIGINT or SIGTERM stops them in the graph's stop order (the plant first,
the recorder last), each with its own stop (a servo's 0 V); exit status 0, 2 for a bad
configuration (one line naming the node and the parameter) or an unknown node.
"""

from __future__ import annotations

import sys

from omp_nodes.backstepping_master import MasterNode
from omp_nodes.bag_recorder import BagRecorderNode
from omp_nodes.compass import CompassNode
from omp_nodes.line_detector import LineDetectorNode
from omp_nodes.plant_sim import PlantSimNode
from omp_nodes.wheel_servo import WheelServoNode
from omp_ros.runner import EXIT_CONFIG, run_composed
from omp_ros.supervisor import graph_nodes, STOP_STAGES

CLASSES = {node_class.NAME: node_class for node_class in (
    LineDetectorNode, CompassNode, WheelServoNode, MasterNode, BagRecorderNode, PlantSimNode)}


def main(args=None):
    argv = sys.argv[1:] if args is None else list(args)
    names = argv[:argv.index('--ros-args')] if '--ros-args' in argv else argv
    specs = graph_nodes(record=True)
    unknown = sorted(set(names) - {spec.name for spec in specs})
    if unknown or not names:
        print(f'composed_graph: error: no node {", ".join(unknown) or "given"}: the graph has '
              f'{", ".join(spec.name for spec in specs)}', file=sys.stderr, flush=True)
        return EXIT_CONFIG
    nodes = [(spec.name, CLASSES[spec.executable], {'cli_args': ['--ros-args', *spec.arguments]})
             for spec in specs if spec.name in names]
    return run_composed(nodes, STOP_STAGES, args)


if __name__ == '__main__':
    sys.exit(main())
