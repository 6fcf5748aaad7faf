"""
ROS 2 plumbing, above the simulation and bag I/O.

The nodes' base and runner, parameter declaration, QoS, topic names, message builders and checks,
the graph supervisor, bag replay and re-running a node on a bag. With omp_nodes, the only layer
that imports rclpy.

Nothing numeric lives here: nodes turn messages into numbers with these helpers, call the pure
core and turn the results back into messages.
"""
