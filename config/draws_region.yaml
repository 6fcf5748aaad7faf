# A region of attraction for omp-montecarlo (omp_studies.montecarlo): a grid of starts at rest,
# from 0.5 m off the reference either way on x and y, with three headings, the model right.
grid:
  start.e_x: [-0.5, -0.375, -0.25, -0.125, 0.0, 0.125, 0.25, 0.375, 0.5]  # [m]
  start.e_y: [-0.5, -0.375, -0.25, -0.125, 0.0, 0.125, 0.25, 0.375, 0.5]  # [m]
  start.e_theta: [-1.5, 0.0, 1.5]  # [rad]
