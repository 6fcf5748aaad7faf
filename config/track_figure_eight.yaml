# A figure-eight (lemniscate of Gerono, 0.4 m half width, centred on (0, 0)) instead of the
# paper's circle: one lap crosses itself at the centre. Give it after config/paper_circle.yaml
# (and config/paper_experiment.yaml for the camera at 75 ms):
#   omp-sim --config config/paper_circle.yaml --config config/track_figure_eight.yaml --out runs/eight
# Its path section replaces the circle's. The platform starts 2 cm behind and 3 cm to the
# left of the reference, 10.9 deg off its heading (as in the paper), on the first lobe, with
# the line under its camera and the crossing out of view.
/**:
  ros__parameters:
    path:
      type: figure_eight
      size: 0.4            # [m] half width
      center: [0.0, 0.0]   # [m]
    reference:
      s0: 0.3              # [m] the reference starts 30 cm along the path
    initial:
      pose: [0.2013, 0.2089, 0.577]  # [m, m, rad]
    simulation:
      duration: 120.0      # [s] 1.52 m of its 2.44 m lap at v_R = 0.0127 m/s
