# A straight line 1 m long, from (0, 0) along +x, instead of the paper's circle. Give it after
# config/paper_circle.yaml (and config/paper_experiment.yaml for the camera at 75 ms):
#   omp-sim --config config/paper_circle.yaml --config config/track_line.yaml --out runs/line
# Its path section replaces the circle's. The platform starts 2 cm behind and 3 cm to the
# left of the reference, 10.9 deg off its heading (as in the paper), the line under its camera.
/**:
  ros__parameters:
    path:
      type: line
      start: [0.0, 0.0]    # [m]
      end: [1.0, 0.0]      # [m]
    reference:
      s0: 0.1              # [m] the reference starts 10 cm along the path
    initial:
      pose: [0.08, 0.03, 0.19]  # [m, m, rad]
    simulation:
      duration: 65.0      # [s] to 0.93 m along the line at v_R = 0.0127 m/s
