"""A process's messages get their type support without rosidl's message generator imported."""

import subprocess
import sys

from helpers import EXPERIMENT, PAPER, REPO
from omp_ros.processes import node_env

#: a fresh interpreter: a compass node built, its messages published, then the generator asked for
NODE = """
import sys
import rclpy
from omp_nodes.compass import CompassNode
from sensor_msgs.msg import Imu
rclpy.init(args=sys.argv[1:])
node = CompassNode()
node.create_publisher(Imu, '/type_support_check', 1).publish(Imu())
print('lark' in sys.modules, 'generate_py' in vars(sys.modules['rosidl_generator_py']))
from rosidl_generator_py import generate_py, import_type_support
print('lark' in sys.modules, generate_py.__module__, import_type_support.__module__)
node.destroy_node()
rclpy.shutdown()
"""

#: a fresh interpreter that imported the whole package first: it is left as it was
IMPORTED = """
import sys
import rosidl_generator_py
from omp_ros.type_support import defer_generator
package = rosidl_generator_py
defer_generator()
print(sys.modules['rosidl_generator_py'] is package, 'generate_py' in vars(package))
"""


def test_a_node_builds_and_publishes_without_the_generator_which_comes_when_asked_for(domain):
    argv = ['--ros-args', '--params-file', str(PAPER), '--params-file', str(EXPERIMENT)]
    out = subprocess.run([sys.executable, '-c', NODE, *argv], cwd=REPO, env=node_env(domain),
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == [
        'False', 'False',
        'True', 'rosidl_generator_py.generate_py_impl',
        'rosidl_generator_py.import_type_support_impl']


def test_a_package_imported_before_is_left_as_it_is():
    out = subprocess.run([sys.executable, '-c', IMPORTED], cwd=REPO, capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ['True', 'True']
