# Tuned gains of the control laws: omp-tune, one procedure for every law (omp_studies.tuning):
# Nelder-Mead on the gains' logarithms, 80 closed-loop runs a law, on the
# 'circle' scenario (20 s) of paper_circle.yaml, paper_experiment.yaml,
# against the arena's score J [s] (omp_studies.arena.score). Give this file after those.
#
# law                J, table   J, tuned  runs
# backstepping          57.61      30.00    80
# computed_torque       57.59      23.54    80
# kinematic_p           54.61      24.02    80
# mpc                  167.50      28.61    80
# mppi                  66.13      47.44    80
# sliding_mode         105.98      54.56    80
/**:
  ros__parameters:
    controller:
      K1: [5.071, 5.071, 5.323]
      K2: [5.225, 5.225, 6.064]
      computed_torque:
        kp: [23.58, 23.58, 23.1]
        kd: [6.627, 6.627, 6.572]
      kinematic_p:
        kp: [3.752, 3.752, 3.317]
        kv: [6.884, 6.884, 6.216]
      mpc:
        q: [50400.0, 50400.0, 275100.0]
        qv: [539.0, 539.0, 20000.0]
      mppi:
        q: [1196000.0, 1196000.0, 13570.0]
        noise: 0.3035
        temperature: 36.76
      sliding_mode:
        lambda: [3.09, 3.09, 1.391]
        gain: [0.2014, 0.2014, 0.4822]
        boundary: [0.0196, 0.0196, 0.04529]
