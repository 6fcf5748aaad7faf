# A real floor, calibrated to the paper's experiment (Sec. 6, Figs 13-17): the backstepping
# camera lap on it reproduces the experiment's band widths, not only stays inside them.
# Give it last, after the experiment and its taped, grained track:
#   omp-sim --mode components --config config/paper_circle.yaml \
#       --config config/paper_experiment.yaml --config config/camera_features.yaml \
#       --config config/paper_floor.yaml
# The study behind it is bench/calibrate_floor.py, fitting the figures filtered as the paper's
# were (docs/floor.md has its figures and how each disturbance weighs). The tape sections of camera_features.yaml are the camera's share of
# the heading band: at each joint the line's width changes and e3 jumps.
/**:
  ros__parameters:
    plant:
      dead_zone: 0.0214    # [V] motor dead-zone (calibrated)
      coulomb: 0.0171      # [N] Coulomb friction a wheel (calibrated, the filtered figures)
      floor_slope: 0.000845  # [rad] RMS slope of the uneven floor (calibrated), waves of 0.5 m
      ripple: 0.04         # [1] omni rollers: 4 % change of the effective radius, 12 rollers a row
      backlash: 0.02       # [rad] gear backlash at the wheel
      mu: 0.6              # [1] rubber rollers on a hard floor
    track:
      section_width: 0.0259  # [m] every other 30 cm of the line is tape 25.9 mm wide (calibrated)
