# What each run of omp-montecarlo draws (omp_studies.montecarlo): the platform starts at rest
# within 10 cm and 30 deg of the reference, on a plant within 10 % of the controller's model.
draws:
  start.e_x: {uniform: [-0.1, 0.1]}        # [m]
  start.e_y: {uniform: [-0.1, 0.1]}        # [m]
  start.e_theta: {uniform: [-0.52, 0.52]}  # [rad]
  plant.scale_m: {normal: [1.0, 0.1]}      # [1]
  plant.scale_I: {normal: [1.0, 0.1]}      # [1]
  plant.scale_delta: {normal: [1.0, 0.1]}  # [1]
