# A sinusoid, 5 cm amplitude and 0.5 m wavelength over 1 m along +x, instead of the paper's
# circle (curvature up to 7.9 1/m, changing sign twice a wavelength). Give it after
# config/paper_circle.yaml (and config/paper_experiment.yaml for the camera at 75 ms):
#   omp-sim --config config/paper_circle.yaml --config config/track_sinusoid.yaml --out runs/sinusoid
# Its path section replaces the circle's. The platform starts 2 cm behind and 3 cm to the
# left of the reference, 10.9 deg off its heading (as in the paper), the line under its camera.
/**:
  ros__parameters:
    path:
      type: sinusoid
      amplitude: 0.05      # [m]
      wavelength: 0.5      # [m]
      length: 1.0          # [m] along the axis
      origin: [0.0, 0.0]   # [m]
      heading: 0.0         # [rad] the axis points along +x
    reference:
      s0: 0.1              # [m] the reference starts 10 cm along the path
    initial:
      pose: [0.0617, 0.0686, 0.459]  # [m, m, rad]
      velocity: [0.0, 0.0, 0.0]  # [m/s, m/s, rad/s]
    simulation:
      duration: 70.0      # [s] to 0.99 m along the curve (of 1.09 m) at v_R = 0.0127 m/s
