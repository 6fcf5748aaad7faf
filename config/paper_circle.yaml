# The paper's simulation (Sec. 6, Table 1): a circle of R = 0.3 m about (0, 0), counter-clockwise,
# at v_R = 0.0127 m/s, controller and plant at 1 ms, for one lap (2 pi R / v_R = 148.4 s).
#
# Every parameter's default is the paper's (docs/parameters.md lists them, with their units and
# ranges), so this file, the named paper case, sets only what the defaults cannot: the nodes'
# clock. A file of one's own names only what differs from the defaults.
#
# A ROS 2 parameters file: omp-sim and omp-launch read it, and every node takes it with
#   ros2 run omp_backstepping <node> --ros-args --params-file config/paper_circle.yaml
# Each node declares the parameters it reads, with their defaults. Doubles carry a decimal
# point (ROS types them). config/paper_experiment.yaml, given after this file, turns it into
# the paper's experiment.
/**:
  ros__parameters:
    use_sim_time: true     # every node but plant_sim (the clock's source) runs on /clock
