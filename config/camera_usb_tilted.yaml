# A USB camera instead of the paper's straight-down one: 640x480, tilted 30 deg from the
# vertical, its wide lens' barrel distortion, bgr8 with a JPEG beside it. Give it after
# config/paper_circle.yaml and config/paper_experiment.yaml (and a track file, if any):
#   omp-sim --mode components --config config/paper_circle.yaml \
#       --config config/paper_experiment.yaml --config config/camera_usb_tilted.yaml --out runs/usb
# The simulated camera renders the floor through this model, the line detector rectifies
# its rows to the floor (docs/simulation.md); the paper's bands hold on the circle and the
# figure-eight.
/**:
  ros__parameters:
    camera:
      model: pinhole
      width: 640           # [px]
      height: 480          # [px]
      K: [550.0, 550.0, 322.4, 238.7]  # [px] fx, fy, cx, cy: 60 deg across
      D: [-0.28, 0.08, 0.0005, -0.0003, -0.01]  # [1] k1, k2, p1, p2, k3: barrel
      # [m, m, m, rad, rad, rad] 6 cm behind the centre, 12 cm up, pitched 60 deg down (30 deg
      # from the vertical): it sees the floor from 5 cm behind the centre to 13 cm ahead
      mount_pose: [-0.06, 0.0, 0.12, 0.0, 1.0471976, 0.0]
      mirrored: false      # the sensor's columns as they are: they grow to the right
      encoding: bgr8
      transport: jpeg
    line_detector:
      ahead: [0.015, -0.015] # [m] rows A and B on the floor, 15 mm ahead of and behind the centre
