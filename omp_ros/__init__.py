"""ROS 2 plumbing shared by the nodes: parameters, QoS, message conversion, the main() runner.

Nothing numeric lives here: nodes turn messages into arrays with these helpers, call the pure
core (omp_control, omp_perception, omp_sim) and turn the results back into messages.
"""
