# The paper's circle driven clockwise: 0.3 m radius about the origin. Give it after
# config/paper_circle.yaml (and config/paper_experiment.yaml for the camera at 75 ms):
#   omp-sim --config config/paper_circle.yaml --config config/track_circle_cw.yaml --out runs/cw
# Its path section replaces the circle's. The platform starts where the paper's does,
# mirrored: 5 cm outside the circle, 3 cm behind its reference, 10.9 deg off its heading.
/**:
  ros__parameters:
    path:
      type: circle
      direction: cw
    initial:
      pose: [0.35, 0.03, -1.761]  # [m, m, rad]
