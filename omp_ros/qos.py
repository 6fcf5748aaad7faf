"""
QoS profiles of the graph's topics.

Camera and compass data use the sensor-data profile (best effort: a late frame is worth
nothing); commands, encoder readings, wheel states and ground truth are reliable with a depth
of 10; the path is latched (transient local) so that a late subscriber still gets it.
"""

from rclpy.qos import (
                      DurabilityPolicy,
                      HistoryPolicy,
                      qos_profile_sensor_data,
                      QoSProfile,
                      ReliabilityPolicy,
)

SENSOR = qos_profile_sensor_data  # best effort, keep last 5, volatile
RELIABLE = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE)
LATCHED = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL)
