"""Topic names of the graph, in one place."""

from omp_control.parameters import default_of

CLOCK = '/clock'
ODOM = '/ground_truth/odom'  # nav_msgs/Odometry: the true pose and twist (evaluation only)
# nav_msgs/Odometry: the platform's wheel odometry (dead reckoning on its encoders, eqs 4-6),
# or a robot's own odometry or localisation for the master's error_source odometry
WHEEL_ODOM = '/odom'
PATH = '/path'  # nav_msgs/Path: the reference path (visualisation)
# visualization_msgs/MarkerArray in odom: the platform, its wheels, the camera's footprint, the
# track (omp_ros.markers)
MARKERS = '/markers'
PLAN = '/plan'  # nav_msgs/Path: a path to follow from now on (error_source ground_truth, odometry)
# sensor_msgs/Image: mono8, mono16, bgr8, rgb8, bgra8, rgba8 or yuv422_yuy2 (camera.encoding)
IMAGE = '/camera/image_raw'
# sensor_msgs/CompressedImage: the same frames, JPEG or PNG (image_transport's compressed)
COMPRESSED = IMAGE + '/compressed'
# sensor_msgs/CameraInfo beside the image: its size and intrinsics K, D
CAMERA_INFO = '/camera/camera_info'
MAG = '/imu/mag'  # sensor_msgs/MagneticField [T], platform frame
# sensor_msgs/Imu of an IMU (REP 145), base_link: orientation in ENU, angular velocity,
# linear acceleration (gravity)
IMU = '/imu/data'
# sensor_msgs/JointState: a ros2_control robot's joint_state_broadcaster, by joint name:
# position [rad], velocity [rad/s] (servo.interface ros2_control)
JOINT_STATES = '/joint_states'
ENCODERS = '/wheel_encoders'  # sensor_msgs/JointState: wheel_1..3 position [rad], whole counts
LINE = '/camera/line'  # geometry_msgs/Vector3Stamped: e1 [m], e2 [m], e3 [rad]; all +inf: no line
# geometry_msgs/Vector3Stamped: the line's curvature kappa [1/m] under the platform, the rows
# fitted for it [1], 0; all +inf: no curvature (no line, or too few rows saw it)
LINE_CURVATURE = '/camera/line_curvature'
LINE_POINTS = '/camera/line_points'  # geometry_msgs/PolygonStamped: A, M, B [px]; empty: no line
# visualization_msgs/ImageMarker: A, M, B as points over /camera/image_raw (an image view)
LINE_MARKER = '/camera/line_marker'
HEADING = '/compass/heading'  # sensor_msgs/Imu: orientation (yaw = heading)
# geometry_msgs/TwistStamped, base_link: the body velocity for a base that takes a twist
# (master.cmd_vel alpha or reached; zero while stopped)
CMD_VEL = '/cmd_vel'
COMMANDS = '/wheel_commands'  # sensor_msgs/JointState: effort [V] or velocity [rad/s] per wheel
E_P = '/master/e_p'  # geometry_msgs/Vector3Stamped: e_x [m], e_y [m], e_theta [rad]
E_B = '/master/e_b'  # geometry_msgs/Vector3Stamped: e_b1 [m/s], e_b2 [m/s], e_b3 [rad/s]
LYAPUNOV = '/master/lyapunov'  # geometry_msgs/Vector3Stamped: V1, V2
# geometry_msgs/Vector3Stamped (camera mode): the arc length s [m] of the line's point nearest
# the platform as the master estimates it, its standard deviation [m], the path's curvature
# there [1/m]
ARC_LENGTH = '/master/arc_length'
# sensor_msgs/JointState: effort [V] the motors get over the period
APPLIED = '/plant/applied_voltages'
# diagnostic_msgs/DiagnosticArray: line lost, stale inputs (on change)
DIAGNOSTICS = '/diagnostics'
UNRECORDED = frozenset({'/rosout', '/parameter_events'})  # ROS's own: bag_recorder leaves them
PLAN_STATUS = 'backstepping_master: plan'  # its status there: a path on /plan taken or refused
BAG_STATUS = 'bag_recorder: bag'  # its status there: recording stopped (a full disk), and why
# the joint names of wheels 1, 2, 3 on the graph's own topics (and a robot's, by default)
WHEEL_NAMES = tuple(default_of('servo.joints'))

# frames (REP 105), carried by frame_id: the world, the platform, the camera
ODOM_FRAME = 'odom'
BASE_FRAME = 'base_link'
CAMERA_FRAME = 'camera'


def pose_input(error_source: str) -> str:
    """Return the nav_msgs/Odometry topic the master acts on under master.error_source."""
    return WHEEL_ODOM if error_source == 'odometry' else ODOM


def image_input(transport: str) -> str:
    """Return the image topic the line detector takes under line_detector.transport."""
    return COMPRESSED if transport == 'compressed' else IMAGE


def compass_inputs(source: str, tilt_compensation: bool) -> tuple[str, ...]:
    """Return the topics the compass takes under compass.source and compass.tilt_compensation."""
    if source == 'imu':
        return (IMU,)
    return (MAG, IMU) if tilt_compensation else (MAG,)


def wheel_speed(i: int) -> str:
    """sensor_msgs/JointState of wheel i (1..3): velocity [rad/s] measured, position [rad]."""
    return f'/wheel_{i}/speed'


def wheel_voltage(i: int) -> str:
    """sensor_msgs/JointState of wheel i (1..3): effort [V] applied to the motor."""
    return f'/wheel_{i}/voltage'
