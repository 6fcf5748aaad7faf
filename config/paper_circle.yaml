# The paper's simulation (Sec. 6, Table 1): a circle of R = 0.3 m about (0, 0), counter-clockwise,
# at v_R = 0.0127 m/s, controller and plant at 1 ms, for one lap (2 pi R / v_R = 148.4 s).
platform:
  L: 0.18          # [m] wheel centre to platform centre (Table 1)
  r: 0.0364        # [m] wheel radius: NOT in the paper, inferred from its steady wheel speeds (NOTES.md)
  m: 4.5           # [kg] (Table 1)
  I: 0.12          # [kg m^2] (Table 1)
  delta: 0.8       # [N/V] motor coefficient (Table 1)
  beta: 0.01       # [N s/m] motor friction coefficient (Table 1)
  b_row3: eq7      # third row of B: eq7 = delta*L/I, eq9b = delta*L as printed
controller:
  K1: [1.2, 1.2, 1.9]             # [1/s] diagonal (Table 1)
  K2: [4.3346, 4.3346, 4.9617]    # [1/s] diagonal (Table 1)
  period: 0.001                   # [s] the paper's simulation step
path:
  type: circle
  radius: 0.3        # [m]
  center: [0.0, 0.0] # [m]
  direction: ccw
  start_angle: 0.0   # [rad] polar angle where the reference starts: (0.3, 0) heading +y
reference:
  v_R: 0.0127        # [m/s]
  s0: 0.0            # [m]
plant:
  dt: 0.001          # [s] RK4 step
  u_max: 12.0        # [V] supply of the motor drivers
initial:
  # Table 2 of the paper is unreadable apart from one heading of about 1.761 rad. We start the
  # platform at rest, 5 cm outside and 3 cm behind the reference point (0.3, 0) with that
  # heading: e_p(0) = (0.05 m, -0.03 m, 1.761 - pi/2 = 0.190 rad = 10.9 deg).
  pose: [0.35, -0.03, 1.761]   # [m, m, rad]
  velocity: [0.0, 0.0, 0.0]    # [m/s, m/s, rad/s]
simulation:
  duration: 148.4    # [s] one lap
