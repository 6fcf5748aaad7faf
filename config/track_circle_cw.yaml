# The paper's circle driven clockwise: 0.3 m radius about the origin. Give it after
# config/paper_circle.yaml (and config/paper_experiment.yaml for the camera at 75 ms):
#   omp-sim --config config/paper_circle.yaml --config config/track_circle_cw.yaml --out runs/cw
# Its path section replaces the circle's. The platform starts where the paper's does,
# mirrored: 5 cm outside the circle, 3 cm behind its reference, 10.9 deg off its heading.
/**:
  ros__parameters:
    path:
      type: circle
      radius: 0.3          # [m]
      center: [0.0, 0.0]   # [m]
      direction: cw
      start_angle: 0.0     # [rad] polar angle of arc length 0
    reference:
      s0: 0.0              # [m]
    initial:
      pose: [0.35, 0.03, -1.761]  # [m, m, rad]
      velocity: [0.0, 0.0, 0.0]  # [m/s, m/s, rad/s]
    simulation:
      duration: 148.4      # [s] one lap at v_R = 0.0127 m/s
