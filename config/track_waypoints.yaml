# A closed loop through eight way-points (a rounded 0.8 m x 0.5 m oval, a cubic spline with
# continuous curvature) instead of the paper's circle. Give it after config/paper_circle.yaml
# (and config/paper_experiment.yaml for the camera at 75 ms):
#   omp-sim --config config/paper_circle.yaml --config config/track_waypoints.yaml --out runs/oval
# Its path section replaces the circle's. The reference starts at (0.4, 0) heading +y; the
# platform starts as in the paper, 5 cm outside and 3 cm behind, 10.9 deg off the heading.
/**:
  ros__parameters:
    path:
      type: waypoints
      points: [0.4, 0.0, 0.3, 0.2, 0.0, 0.25, -0.3, 0.2, -0.4, 0.0, -0.3, -0.2, 0.0, -0.25, 0.3, -0.2]  # [m]
      closed: true
    reference:
      s0: 0.0              # [m]
    initial:
      pose: [0.45, -0.03, 1.761]  # [m, m, rad]
    simulation:
      duration: 170.0      # [s] one lap (2.16 m) at v_R = 0.0127 m/s
