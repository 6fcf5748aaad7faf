"""
The simulation, above perception.

The platform with its sensors (camera rendering, magnetometer, encoders), the two offline loops
(the paper's ideal simulation and the graph's components in one process), the trajectory they
yield, and its figures of merit.
"""
