# The paper's simulation (Sec. 6, Table 1): a circle of R = 0.3 m about (0, 0), counter-clockwise,
# at v_R = 0.0127 m/s, controller and plant at 1 ms, for one lap (2 pi R / v_R = 148.4 s).
#
# A ROS 2 parameters file: omp-sim and omp-launch read it, and every node takes it with
#   ros2 run omp_backstepping <node> --ros-args --params-file config/paper_circle.yaml
# Each node declares the parameters it uses. Doubles carry a decimal point (ROS types them).
# config/paper_experiment.yaml, given after this file, turns it into the paper's experiment.
/**:
  ros__parameters:
    use_sim_time: true     # every node but plant_sim (the clock's source) runs on /clock
    platform:
      L: 0.18          # [m] wheel centre to platform centre (Table 1)
      r: 0.0364        # [m] wheel radius: NOT in the paper, inferred from its steady wheel speeds
      m: 4.5           # [kg] (Table 1)
      I: 0.12          # [kg m^2] (Table 1)
      delta: 0.8       # [N/V] motor coefficient (Table 1)
      beta: 0.01       # [N s/m] motor friction coefficient (Table 1)
      b_row3: eq7      # third row of B: eq7 = delta*L/I, eq9b = delta*L as printed
    controller:
      K1: [1.2, 1.2, 1.9]             # [1/s] diagonal (Table 1)
      K2: [4.3346, 4.3346, 4.9617]    # [1/s] diagonal (Table 1)
      period: 0.001                   # [s] the paper's simulation step
      law: backstepping               # eq 20 (the others: omp_control.laws)
      # the other laws' gains, with the error poles of eq 23 for Table 1's K1, K2
      # (-1.56 and -3.97 /s on x, y; -2.27 and -4.59 /s on theta)
      kp: [6.2, 6.2, 10.43]           # [1/s^2] computed_torque
      kd: [5.53, 5.53, 6.86]          # [1/s] computed_torque
      smc_lambda: [1.56, 1.56, 2.27]  # [1/s] sliding_mode: the surface's slow pole
      smc_gain: [0.05, 0.05, 0.2]     # [m/s^2, m/s^2, rad/s^2] sliding_mode: reaching gain
      smc_boundary: [0.0125, 0.0125, 0.05]  # [m/s, m/s, rad/s] sliding_mode: K / phi = 4 /s
      kin_kp: [1.2, 1.2, 1.9]         # [1/s] kinematic_p: K1's P on the posture
      mppi_samples: 1000              # [1] mppi: sequences a period
      mppi_horizon: 10                # [1] mppi: steps of mppi_dt ...
      mppi_dt: 0.075                  # [s] ... 0.75 s ahead
      mppi_noise: 0.1                 # [V] mppi: the samples' voltage noise
      mppi_temperature: 30.0          # [1] mppi: softmax temperature
      mppi_q: [1.0e+6, 1.0e+6, 3.0e+4]  # [1/m^2, 1/m^2, 1/rad^2] mppi: 1 mm costs 1, 1 deg 9
      mppi_r: [1.0e+4, 1.0e+4, 1.0e+3]  # [s^2/m^2, .., s^2/rad^2] mppi: 1 cm/s costs 1, 0.1 rad/s 10
      kin_kv: [4.3346, 4.3346, 4.9617]  # [1/s] kinematic_p: K2's rate for the velocity (volts)
      mpc_horizon: 10                 # [1] mpc: steps of mpc_dt ...
      mpc_dt: 0.075                   # [s] ... 0.75 s ahead
      mpc_q: [1.0e+6, 1.0e+6, 3.0e+4]   # [1/m^2, 1/m^2, 1/rad^2] mpc: 1 mm costs 1, 1 deg 9
      mpc_qv: [1.0e+4, 1.0e+4, 1.0e+3]  # [s^2/m^2, .., s^2/rad^2] mpc: 1 cm/s costs 1
      mpc_r: [1.0, 1.0, 1.0]          # [1/V^2] mpc: 1 V off the feed-forward costs 1
      mpc_max_iter: 200               # [1] mpc: solver iterations a period, at most
    path:
      type: circle
      radius: 0.3          # [m]
      center: [0.0, 0.0]   # [m]
      direction: ccw
      start_angle: 0.0     # [rad] polar angle where the reference starts: (0.3, 0) heading +y
    reference:
      v_R: 0.0127          # [m/s]
      s0: 0.0              # [m]
    plant:
      dt: 0.001            # [s] RK4 step
      u_max: 12.0          # [V] supply of the motor drivers
      # the true platform over the controller's model (platform above): 1 = the model is right
      scale_m: 1.0
      scale_I: 1.0
      scale_delta: 1.0
      scale_beta: 1.0
      scale_r: 1.0
      # a real floor (omp_sim.floor), all off: config/paper_floor.yaml turns them on
      dead_zone: 0.0       # [V] motor dead-zone
      coulomb: 0.0         # [N] Coulomb friction a wheel
      ripple: 0.0          # [1] omni rollers: relative change of the effective radius ...
      rollers: 12          # [1] ... with this many rollers a row
      mu: 0.0              # [1] traction coefficient (0: no limit)
      floor_slope: 0.0     # [rad] floor unevenness: RMS slope ...
      floor_wavelength: 0.5  # [m] ... of waves this long
      backlash: 0.0        # [rad] gear backlash at the wheel ...
      backlash_speed: 2.0  # [rad/(s V)] ... crossed at this speed a volt
    initial:
      # Table 2 of the paper is unreadable apart from one heading of about 1.761 rad. We start
      # the platform at rest, 5 cm outside and 3 cm behind the reference point (0.3, 0) with
      # that heading: e_p(0) = (0.05 m, -0.03 m, 1.761 - pi/2 = 0.190 rad = 10.9 deg).
      pose: [0.35, -0.03, 1.761]   # [m, m, rad]
      velocity: [0.0, 0.0, 0.0]    # [m/s, m/s, rad/s]
    simulation:
      duration: 148.4      # [s] one lap
    # --- sensors and the node graph (Sec. 4-5) ---------------------------------------------
    camera:                # OV7620 looking straight down at the line under the platform
      width: 235           # [px] centre column (235 - 1) / 2 = 117, the paper's eq 24
      height: 121          # [px]
      metres_per_pixel: 0.0005     # [m/px] 11.7 cm x 6 cm of floor
      mount_offset: [0.0, 0.0]     # [m] floor point under the image centre, platform frame
      line_width: 0.019    # [m] black tape
      floor_level: 200     # [grey]
      line_level: 40       # [grey]
      noise_std: 6.0       # [grey]
      shadow_depth: 0.0    # [1] share of the light the platform's shadow takes (0: none)
      shadow_angle: 1.5708 # [rad] from the image centre into the shadow (pi/2: to the left)
      shadow_offset: 0.01  # [m] its edge this far from the image centre
      shadow_edge: 0.005   # [m] penumbra
      glare_level: 0.0     # [grey] a lamp's reflection adds this at its centre (0: none)
      glare_radius: 0.008  # [m] its spot's standard deviation
      glare_offset: [0.0, 0.0]  # [m] platform-frame floor point of its centre
      vignetting: 0.0      # [1] light lost at the image's corners
      exposure: 0.0        # [s] shutter time: motion blur (0: none)
    track:                 # the line on the floor
      dash_length: 0.0     # [m] 0: a solid line (else dashes this long ...)
      gap_length: 0.0      # [m] ... this far apart)
      section_width: 0.0   # [m] every other section of tape this wide (0: one width) ...
      section_length: 0.0  # [m] ... sections this long
      branch_at: 0.0       # [m] a straight spur leaves the track here ...
      branch_angle: 0.0    # [rad] ... at this angle to it ...
      branch_length: 0.0   # [m] ... this long (0: no spur)
      texture_level: 0.0   # [grey] floor texture's standard deviation (0: plain) ...
      texture_scale: 0.005 # [m] ... its grain
    line_detector:
      rows: [0.1, 0.9]     # [1] rows of A (far) and B (near), fractions of the height
      band: 6              # [px] rows averaged either side (13 rows: e3 noise -> angular speed noise)
      threshold: 120       # [grey]
      min_pixels: 10       # [px]
      width_tolerance: 2.0 # [1] a dark run 0.5x to 2x the line's width is the line (not a shadow)
      lost_frames: 2       # [1] frames without the line before it reports the line lost
      contrast: 0.0        # [1] dark: below the row neighbourhood by this share (0: threshold)
      curvature_rows: 7    # [1] rows from A to B fitted for the line's curvature (0: none)
    compass:               # CMPS03
      noise_std: 0.3       # [deg]
      bias: 0.0            # [deg]
      resolution: 0.1      # [deg]
    magnetometer:
      horizontal: 2.0e-5   # [T] north component
      vertical: -4.0e-5    # [T] up component
      hard_iron: [0.0, 0.0]  # [T] the platform's own field at the compass, platform frame
    encoder:
      counts_per_rev: 20000  # [counts/rev] 500 lines x 4 (quadrature) x 10:1 gear
    sensors:
      delay_periods: 0     # [1] extra latency: frames hold what the sensors read this many periods before
    servo:
      mode: voltage        # voltage (eq 20's u_i) or velocity (PI on the encoder speed)
      # 1 V accelerates the wheels by up to ~18 rad/s^2 (H^-1 B / r, coupled mode), so at a
      # 75 ms loop kp must stay below 2 / (18 * 0.075) = 1.5 V s/rad; 0.5 leaves a margin
      kp: 0.5              # [V s/rad]
      ki: 2.0              # [V/rad]
      max_speed: 20.0      # [rad/s] velocity mode: fastest setpoint (0.73 m/s at the rim); the run needs 0.6
      stale_periods: 4     # [1] watchdog: 0 V once the last valid command is 4 periods old
    master:
      error_source: ground_truth   # the paper's simulation; camera for its experiment
      line_lost_frames: 3  # [1] frames without the line before it stops (holding the last line till then)
      line_resume_frames: 3  # [1] frames with the line in a row before it drives again
      stale_periods: 3     # [1] realtime: a controlled stop once camera, compass or wheel speeds are 3 periods old
      rest_speed: 0.0003   # [m/s] controlled stop: at rest (0 V) below 0.3 mm/s ...
      rest_rate: 0.002     # [rad/s] ... and 0.002 rad/s (the encoders resolve 0.15 mm/s, 0.0003 rad/s)
      along_track_q: 1.0e-6         # [m^2/s] camera: odometry's along-track error grows 1 mm/sqrt(s)
      along_track_heading_std: 0.005  # [rad] camera: 0.3 deg, the compass's noise
      along_track_s0_std: 0.05      # [m] camera: the platform starts within some 5 cm of reference.s0
      curvature_source: path  # camera: the curvature fed forward (path, camera or fused)
      cmd_vel: 'off'       # /cmd_vel (body twist): off, alpha (eq 12) or reached (by u over the period)
      plan_crossings: false  # a path on /plan that crosses itself is refused
      plan_blend: 2.0      # [s] a path on /plan takes over in 2 s, smoothly
      camera_curvature_std: 0.07  # [1/m] camera: the curvature measured on the 0.3 m circle
      brake_gain: 0.5      # [1] controlled stop: half the speed off each period near rest (stable with 2 periods of unknown latency)
      latency_periods: 0   # [1] camera: sensor latency it compensates (predicts on by the model); the paper: 0
    bag:                   # bag_recorder (bag.folder is given per run)
      chunk_size: 262144   # [B]
      flush_period: 0.5    # [s] wall: a killed recorder loses at most this
      discovery_period: 0.2  # [s] wall
      compression: zstd    # MCAP chunks: none, lz4 or zstd (README, "Bags": the measurements)
      max_size: 0          # [B] a new file every this much (0: one file)
      max_duration: 0.0    # [s] a new file every this much recorded time (0: one file)
      min_free: 104857600  # [B] stop recording, the bag finalised, below 100 MiB free
    run:
      seed: 1
      mode: lockstep       # lockstep or realtime
      rate: 1.0            # [1] realtime: simulated seconds per wall second
      clock_start: 1.0     # [s] sim time of t = 0
      clock_period: 0.005  # [s] realtime: /clock every 5 ms (every node wakes for each one)
      autostart: true      # plant_sim starts at once (omp-launch sets false and starts it)
      resend_timeout: 0.5  # [s] lockstep: wall time before a lost frame is sent again
      silent_periods: 5    # [1] omp-launch: a node silent for more than 5 periods fails the run
