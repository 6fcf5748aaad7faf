# Every track feature the camera model renders, at the levels of a real floor, on the paper's
# circle, and the detector that copes with them (a threshold that follows the light). Give it
# after config/paper_circle.yaml and config/paper_experiment.yaml (and a track file, if any):
#   omp-sim --mode components --config config/paper_circle.yaml \
#       --config config/paper_experiment.yaml --config config/camera_features.yaml
/**:
  ros__parameters:
    camera:
      shadow_depth: 0.35   # [1] the platform's shadow takes a third of the light, on its left ...
      shadow_offset: 0.03  # [m] ... from 3 cm beside the image centre
      glare_level: 60.0    # [grey] a lamp's reflection ...
      glare_radius: 0.006  # [m] ...
      glare_offset: [0.015, -0.035]  # [m] ... ahead on the right
      vignetting: 0.2      # [1] 20 % of the light lost at the corners
      exposure: 0.01       # [s] 10 ms shutter: motion blur
    track:
      section_width: 0.025 # [m] every other 30 cm of the line is 25 mm tape ...
      section_length: 0.3  # [m]
      branch_at: 0.7       # [m] a spur could leave the track 70 cm on ...
      branch_angle: 0.4    # [rad] ... 23 deg to the left ...
      texture_level: 10.0  # [grey] a grained floor ...
      texture_scale: 0.004 # [m] ... of 4 mm grains
    line_detector:
      contrast: 0.6        # [1] dark: 60 % darker than the floor beside it (the line: 80 %; the
                           #     shadow and the vignetting together: 48 %)
