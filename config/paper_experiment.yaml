# The paper's experiment (Sec. 5-6): the master samples camera and compass about every 75 ms.
# Give it after config/paper_circle.yaml, whose parameters it overrides:
#   omp-launch --config config/paper_circle.yaml --config config/paper_experiment.yaml
#   ros2 run omp_backstepping <node> --ros-args --params-file config/paper_circle.yaml \
#       --params-file config/paper_experiment.yaml
/**:
  ros__parameters:
    controller:
      period: 0.075        # [s] sampling time of the experiment
    master:
      error_source: camera # e_p from camera (eq 24) and compass (eq 25)
