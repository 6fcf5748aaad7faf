"""
Bag I/O beside the ROS plumbing.

Rosbag2-compatible MCAP bags written, read back (also bags cut short), described and repaired. The
only layer that imports mcap; no rclpy.
"""
