# An open course through five way-points, 1.2 m long (a cubic spline, natural at both ends),
# instead of the paper's circle; written by omp-track from the CSV of x, y [m]:
#   0.0,0.0  0.3,0.1  0.6,0.0  0.9,-0.1  1.2,0.0
# Give it after config/paper_circle.yaml (and config/paper_experiment.yaml for the camera):
#   omp-sim --config config/paper_circle.yaml --config config/track_waypoints_open.yaml --out runs/open
# The platform starts 5 cm along the course, 5 mm to its left, heading along it.
/**:
  ros__parameters:
    path:
      type: waypoints
      points:
      - 0.0
      - 0.0
      - 0.3
      - 0.1
      - 0.6
      - 0.0
      - 0.9
      - -0.1
      - 1.2
      - 0.0
      closed: false
    reference:
      v_R: 0.0127
      s0: 0.05
    initial:
      pose:
      - 0.042591619657325275
      - 0.026719384420921866
      - 0.4546927088578823
      velocity:
      - 0.0
      - 0.0
      - 0.0
    simulation:
      duration: 92.6
