"""
The project's parameters: one table of every configuration entry, with type, unit and range.

A configuration file is a ROS 2 parameters file: its ``/**: ros__parameters:`` mapping holds
every parameter (nested mappings flatten to dotted names, ``platform.m``), so the same file
feeds ``omp-sim``, ``omp-launch`` and each node (``--ros-args --params-file``). The table below
validates a file and gives each node the descriptors it declares its parameters with.

Ranges are inclusive ([low, high]); ``positive`` marks a quantity that must be > 0, whose ROS
range starts just above zero. Arrays are 1-D (ROS parameters cannot nest lists): a 3x3 gain is
9 numbers row by row, way-points are x0, y0, x1, y1, ...
"""

from __future__ import annotations

from dataclasses import dataclass
import math

from omp_control.errors import ConfigError
from omp_control.registry import LAW, own_parameters, registered_parameters
from omp_control.validation import finite_number

POSITIVE_FLOOR = 1e-12  # ROS range floor standing for "> 0"


@dataclass(frozen=True)
class Spec:
    """One parameter: dotted name, kind (double, integer, string, bool, double_array), unit."""

    name: str
    kind: str
    unit: str
    description: str
    low: float | None = None
    high: float | None = None
    positive: bool = False
    choices: tuple[str, ...] = ()
    lengths: tuple[int, ...] = ()  # allowed lengths of a double_array; () = any even/any
    even: bool = False  # a double_array of x, y pairs

    def check(self, value):
        """Return the value converted to its Python type, or a ConfigError naming the parameter."""
        name = self.name
        if self.kind == 'double':
            return self._number(value)
        if self.kind == 'integer':
            if isinstance(value, bool) or not isinstance(value, int):
                raise ConfigError(name, f'must be an integer, got {value!r}')
            self._range(value)
            return value
        if self.kind == 'string':
            if not isinstance(value, str):
                raise ConfigError(name, f'must be a string, got {value!r}')
            if self.choices and value not in self.choices:
                raise ConfigError(name, f"must be one of {', '.join(self.choices)}, got {value!r}")
            return value
        if self.kind == 'bool':
            if not isinstance(value, bool):
                raise ConfigError(name, f'must be true or false, got {value!r}')
            return value
        if not isinstance(value, (list, tuple)):
            raise ConfigError(name, f'must be a list of numbers, got {value!r}')
        if self.lengths and len(value) not in self.lengths:
            raise ConfigError(
                name,
                f'must be a list of {" or ".join(map(str, self.lengths))} numbers, '
                f'got {len(value)}',
            )
        if self.even and (len(value) % 2 or not value):
            raise ConfigError(
                name, f'must be a list of x, y pairs (an even count), got {len(value)} numbers')
        return [self._number(v) for v in value]

    def _number(self, value) -> float:
        value = finite_number(self.name, value)
        self._range(value)
        return value

    def _range(self, value) -> None:
        if self.positive and value <= 0:
            raise ConfigError(self.name, f'must be > 0, got {value!r}')
        if (self.low is not None and value < self.low) or (
                self.high is not None and value > self.high):
            raise ConfigError(self.name, f'must be {self.interval}, got {value!r}')

    @property
    def interval(self) -> str:
        """Return the values allowed, in words: 'in [1, 1000]', 'in (0, 10] s', '<= 60 s'."""
        unit = '' if self.unit in ('', '1') else f' {self.unit}'
        open_low = self.positive and (self.low is None or self.low <= 0)
        if self.high is None:
            if open_low:
                return '> 0'
            return 'finite' if self.low is None else f'>= {self.low:g}{unit}'
        if open_low:
            return f'in (0, {self.high:g}]{unit}'
        if self.low is None:
            return f'<= {self.high:g}{unit}'
        return f'in [{self.low:g}, {self.high:g}]{unit}'

    @property
    def ros_low(self) -> float | None:
        return (
            POSITIVE_FLOOR if self.positive and (self.low is None or self.low <= 0) else self.low)


def _d(name, unit, description, low=None, high=None, positive=False):
    return Spec(name, 'double', unit, description, low, high, positive)


def _a(name, unit, description, lengths=(), even=False):
    return Spec(name, 'double_array', unit, description, lengths=lengths, even=even)


def _s(name, description, choices):
    return Spec(name, 'string', '', description, choices=tuple(choices))


def _i(name, unit, description, low, high):
    return Spec(name, 'integer', unit, description, low, high)


PLATFORM = (
    _d('platform.L', 'm', 'wheel centre to platform centre (Table 1)', high=10.0, positive=True),
    _d('platform.r', 'm', 'wheel radius (inferred: the paper omits it)', high=1.0, positive=True),
    _d('platform.m', 'kg', 'platform mass (Table 1)', high=1e4, positive=True),
    _d('platform.I', 'kg m^2', 'moment of inertia about the centre (Table 1)',
       high=1e4, positive=True),
    _d('platform.delta', 'N/V', 'motor force per volt (Table 1)', high=1e4, positive=True),
    _d('platform.beta', 'N s/m', 'motor viscous friction (Table 1)', low=0.0, high=1e4),
    _s('platform.b_row3', 'third row of B: eq7 (delta L / I) or eq9b (delta L, as printed)',
       ('eq7', 'eq9b')),
)
CONTROLLER = (
    _a('controller.K1', '1/s', 'gain K1: 3 numbers (diagonal) or 9 (3x3 row by row), SPD', (3, 9)),
    _a('controller.K2', '1/s', 'gain K2: 3 numbers (diagonal) or 9 (3x3 row by row), SPD', (3, 9)),
    _d('controller.period', 's', 'control period (zero-order hold)', high=10.0, positive=True),
    Spec('controller.law', 'string', '', 'control law: backstepping (eq 20), computed_torque, '
         'sliding_mode, kinematic_p, mpc, mppi, or one registered as an omp_backstepping.laws '
         'entry point'),
    _a('controller.kin_kp', '1/s', 'kinematic_p: P gain on e_p, diagonal', (3,)),
    _i('controller.mppi_samples', '1', 'mppi: voltage sequences rolled out each period', 1,
       100000),
    _i('controller.mppi_horizon', '1', 'mppi: steps of mppi_dt rolled out', 1, 1000),
    _d('controller.mppi_dt', 's', 'mppi: step of the rollouts', high=10.0, positive=True),
    _d('controller.mppi_noise', 'V', "mppi: standard deviation of the samples' voltage noise",
       high=1000.0, positive=True),
    _d('controller.mppi_temperature', '1', 'mppi: temperature of the softmax over the costs',
       high=1e12, positive=True),
    _a('controller.mppi_q', '1/m^2, 1/m^2, 1/rad^2', 'mppi: weight of e_p in the cost, '
       'diagonal', (3,)),
    _a('controller.mppi_r', 's^2/m^2, s^2/m^2, s^2/rad^2', 'mppi: weight of the velocity error '
       'in the cost, diagonal', (3,)),
    _i('controller.mpc_horizon', '1', 'mpc: steps of mpc_dt in the horizon', 1, 200),
    _d('controller.mpc_dt', 's', 'mpc: step of the horizon', high=10.0, positive=True),
    _a('controller.mpc_q', '1/m^2, 1/m^2, 1/rad^2', 'mpc: weight of e_p in the cost, diagonal',
       (3,)),
    _a('controller.mpc_qv', 's^2/m^2, s^2/m^2, s^2/rad^2', 'mpc: weight of the velocity error '
       'in the cost, diagonal', (3,)),
    _a('controller.mpc_r', '1/V^2', 'mpc: weight of the voltages off the feed-forward, '
       'diagonal', (3,)),
    _i('controller.mpc_max_iter', '1', "mpc: the solver's iterations a period, at most", 1,
       100000),
    _a('controller.kin_kv', '1/s', 'kinematic_p: voltage mode, rate at which the velocity is '
       'brought to the commanded one, diagonal', (3,)),
    _a('controller.kp', '1/s^2', 'computed_torque: proportional gain on e_p, diagonal', (3,)),
    _a('controller.kd', '1/s', 'computed_torque: derivative gain on e_p, diagonal', (3,)),
    _a('controller.smc_lambda', '1/s', 'sliding_mode: surface slope Lambda, diagonal', (3,)),
    _a('controller.smc_gain', 'm/s^2, m/s^2, rad/s^2', 'sliding_mode: reaching gain K, '
       'diagonal', (3,)),
    _a('controller.smc_boundary', 'm/s, m/s, rad/s', 'sliding_mode: boundary layer phi '
       '(against chattering), diagonal', (3,)),
)
REFERENCE = (
    _d('reference.v_R', 'm/s', 'reference speed along the path', high=100.0, positive=True),
    _d('reference.s0', 'm', 'arc length of the reference at t = 0', low=-1e6, high=1e6),
)
PLANT = (
    _d('plant.dt', 's', 'plant integration step (RK4)', high=1.0, positive=True),
    _d('plant.u_max', 'V', 'motor voltage limit (supply)', high=1e3, positive=True),
) + tuple(  # the true platform against the controller's model: robustness to a wrong model
    _d(f'plant.scale_{name}', '1',
       f"the plant's {name} over the model's platform.{name} (1: the model is right)",
       high=10.0, positive=True) for name in ('m', 'I', 'delta', 'beta', 'r')) + (
    # a real floor (omp_sim.floor), each off at 0
    _d('plant.dead_zone', 'V', 'motor dead-zone: no force below it (0: none)', low=0.0,
       high=100.0),
    _d('plant.coulomb', 'N', "Coulomb friction against each wheel's rim speed (0: none)",
       low=0.0, high=1e3),
    _d('plant.ripple', '1', "omni rollers: relative change of a wheel's effective radius "
       '(0: none)', low=0.0, high=0.5),
    _i('plant.rollers', '1', 'omni rollers a row round a wheel (the ripple a turn)', 1, 100),
    _d('plant.mu', '1', "traction coefficient: a wheel's force stays within mu m g / 3 "
       '(0: no limit)', low=0.0, high=10.0),
    _d('plant.floor_slope', 'rad', "floor unevenness: the height field's RMS slope (0: flat)",
       low=0.0, high=0.5),
    _d('plant.floor_wavelength', 'm', "floor unevenness: the height field's wavelength",
       high=100.0, positive=True),
    _d('plant.backlash', 'rad', 'gear backlash at the wheel (0: none)', low=0.0, high=1.0),
    _d('plant.backlash_speed', 'rad/(s V)', 'backlash: motor speed across the gap a volt',
       high=1e4, positive=True),
)
INITIAL = (
    _a('initial.pose', 'm, m, rad', 'initial posture x, y, theta', (3,)),
    _a('initial.velocity', 'm/s, m/s, rad/s', 'initial velocity', (3,)),
)
SIMULATION = (_d('simulation.duration', 's', 'simulated time', high=1e7, positive=True),)

PATH_TYPE = _s('path.type', 'reference path',
               ('circle', 'line', 'sinusoid', 'figure_eight', 'waypoints'))
PATH_KEYS = {
    'circle': (
        _d('path.radius', 'm', 'circle radius', high=1e4, positive=True),
        _a('path.center', 'm', 'circle centre x, y', (2,)),
        _s('path.direction', 'direction of travel', ('ccw', 'cw')),
        _d('path.start_angle', 'rad', 'polar angle of arc length 0', low=-100.0, high=100.0),
    ),
    'line': (
        _a('path.start', 'm', 'start point x, y', (2,)),
        _a('path.end', 'm', 'end point x, y', (2,)),
    ),
    'sinusoid': (
        _d('path.amplitude', 'm', 'amplitude', high=1e4, positive=True),
        _d('path.wavelength', 'm', 'wavelength', high=1e4, positive=True),
        _d('path.length', 'm', 'extent along the axis', high=1e5, positive=True),
        _a('path.origin', 'm', 'start point x, y', (2,)),
        _d('path.heading', 'rad', 'direction of the axis', low=-100.0, high=100.0),
    ),
    'figure_eight': (
        _d('path.size', 'm', 'half width of the lemniscate', high=1e4, positive=True),
        _a('path.center', 'm', 'centre x, y', (2,)),
    ),
    'waypoints': (
        _a('path.points', 'm', 'way-points x0, y0, x1, y1, ...', even=True),
        Spec('path.closed', 'bool', '', 'join the last way-point back to the first'),
    ),
}

#: Parameters every configuration has (the path adds PATH_KEYS[type]).
CORE = PLATFORM + CONTROLLER + (PATH_TYPE,) + REFERENCE + PLANT + INITIAL + SIMULATION

ALL_PATH_KEYS = {spec.name: spec for specs in PATH_KEYS.values() for spec in specs}


def flatten(mapping: dict, prefix: str = '') -> dict:
    """Nested mappings to dotted names: {"platform": {"m": 4.5}} -> {"platform.m": 4.5}."""
    flat = {}
    for key, value in mapping.items():
        name = f'{prefix}{key}'
        if isinstance(value, dict):
            flat.update(flatten(value, name + '.'))
        else:
            flat[name] = value
    return flat


def ros_parameters(document) -> dict:
    """Return the flat parameters of a parameters-file document (its ``/**: ros__parameters:``)."""
    if not isinstance(document, dict) or '/**' not in document:
        raise ConfigError(
            'config', "must be a ROS 2 parameters file with a '/**: ros__parameters:' section")
    extra = [k for k in document if k != '/**']
    if extra:
        raise ConfigError(extra[0], "unknown section (only '/**' is read)")
    section = document['/**']
    if not isinstance(section, dict) or set(section) != {'ros__parameters'} or not isinstance(
            section['ros__parameters'], dict):
        raise ConfigError('/**', "must hold exactly one mapping, 'ros__parameters'")
    return flatten(section['ros__parameters'])


def validate(flat: dict, specs, allowed=()) -> dict:
    """
    Every spec present and valid, no unknown names; values converted. Path keys follow path.type.

    ``allowed``: further specs that may be present (another node's parameters in a shared
    file); they are checked when present and returned too. With controller.law, the chosen
    law's own parameters (omp_control.registry) are required too, and those of the other
    registered laws allowed.
    """
    optional = {s.name: s for s in allowed}
    specs = {s.name: s for s in specs}
    if PATH_TYPE.name in specs:
        kind = PATH_TYPE.check(flat[PATH_TYPE.name]) if PATH_TYPE.name in flat else None
        if kind is None:
            raise ConfigError(PATH_TYPE.name, 'missing value')
        specs.update({s.name: s for s in PATH_KEYS[kind]})
    if LAW in specs and isinstance(flat.get(LAW), str):
        specs.update({s.name: s for s in own_parameters(flat[LAW])})
        optional.update({s.name: s for s in registered_parameters() if s.name not in specs})
    for name in flat:
        if name not in specs and name not in optional:
            hint = ' (a key of another path type)' if name in ALL_PATH_KEYS else ''
            raise ConfigError(name, f'unknown parameter{hint}')
    out = {
        name: optional[name].check(value)
        for name, value in flat.items()
        if name in optional and name not in specs
    }
    for name, spec in specs.items():
        if flat.get(name) is None:
            raise ConfigError(name, 'missing value')
        out[name] = spec.check(flat[name])
    return out


def _b(name, description):
    return Spec(name, 'bool', '', description)


#: Sensor-level components and the node graph (Sec. 4-5 hardware).
CAMERA = (
    _i('camera.width', 'px',
       "image width; the centre column is (width - 1) / 2 (the paper's 117)", 8, 4096),
    _i('camera.height', 'px', 'image height', 8, 4096),
    _d('camera.metres_per_pixel', 'm/px', 'floor distance per pixel (calibration)',
       high=0.1, positive=True),
    _a('camera.mount_offset', 'm',
       'floor point under the image centre, in the platform frame x, y', (2,)),
    _d('camera.line_width', 'm', 'width of the dark line on the floor', high=1.0, positive=True),
    _i('camera.floor_level', 'grey', 'grey level of the floor', 0, 255),
    _i('camera.line_level', 'grey', 'grey level of the line', 0, 255),
    _d('camera.noise_std', 'grey', 'standard deviation of the pixel noise', low=0.0, high=128.0),
    _d('camera.shadow_depth', '1', "share of the light the platform's own shadow takes "
       '(0: no shadow)', low=0.0, high=1.0),
    _d('camera.shadow_angle', 'rad', 'platform-frame direction from the image centre into the '
       'shadow (0: ahead, pi/2: to the left)', low=-10.0, high=10.0),
    _d('camera.shadow_offset', 'm', "distance of the shadow's edge from the image centre, that "
       'way', low=-1.0, high=1.0),
    _d('camera.shadow_edge', 'm', "width of the shadow edge's penumbra", high=1.0, positive=True),
    _d('camera.glare_level', 'grey', "brightness a lamp's reflection adds at its centre "
       '(0: no glare)', low=0.0, high=1000.0),
    _d('camera.glare_radius', 'm', "standard deviation of the reflection's spot", high=1.0,
       positive=True),
    _a('camera.glare_offset', 'm', "platform-frame floor point of the reflection's centre x, y",
       (2,)),
    _d('camera.vignetting', '1', "share of the light lost at the image's corners", low=0.0,
       high=1.0),
    _d('camera.exposure', 's', 'shutter time: the motion blur of the floor moving under the '
       'camera (0: none)', low=0.0, high=1.0),
)
LINE_DETECTOR = (
    _a('line_detector.rows', '1',
       'image rows of points A and B as fractions of the height (0 = top)', (2,)),
    _i('line_detector.band', 'px', 'rows averaged on either side of each detection row', 0, 64),
    _i('line_detector.threshold', 'grey', 'pixels darker than this belong to the line', 1, 255),
    _i('line_detector.min_pixels', 'px', 'dark pixels a band needs to count as seeing the line',
       1, 100000),
    _d('line_detector.width_tolerance', '1',
       'a dark run is the line if its width is within this factor of camera.line_width '
       '(either way)', low=1.0, high=100.0),
    _i('line_detector.lost_frames', '1',
       'frames without the line before the detector reports it lost', 1, 1000),
    _d('line_detector.contrast', '1', 'a pixel darker than its row neighbourhood by this share '
       'is dark (shadows, vignetting, glare: the light changes; 0: the fixed threshold)',
       low=0.0, high=1.0),
    _i('line_detector.curvature_rows', '1',
       "rows spread from A to B whose columns are fitted for the line's curvature "
       '(0: none; else 3 or more)', 0, 64),
)
COMPASS = (
    _d('compass.noise_std', 'deg', 'standard deviation of the heading noise', low=0.0, high=180.0),
    _d('compass.bias', 'deg', 'constant heading bias', low=-180.0, high=180.0),
    _d('compass.resolution', 'deg', 'heading resolution (CMPS03: 0.1 deg)',
       high=90.0, positive=True),
)
MAGNETOMETER = (
    _d('magnetometer.horizontal', 'T', "horizontal (north) component of the Earth's field",
       high=1e-3, positive=True),
    _d('magnetometer.vertical', 'T', "vertical (up) component of the Earth's field",
       low=-1e-3, high=1e-3),
    _a('magnetometer.hard_iron', 'T', "the platform's own field at the compass (its motors' "
       'magnets), platform frame x, y: a deviation of the heading that turns with it', (2,)),
)
ENCODER = (
    _i('encoder.counts_per_rev', 'counts/rev', 'encoder counts per wheel revolution', 1, 10**9),
)
SENSORS = (
    _i('sensors.delay_periods', '1', 'extra latency of camera, compass and encoders: each frame '
       'holds what they read this many control periods earlier', 0, 100),
)
SERVO = (
    _s('servo.mode', "voltage: apply eq 20's u_i; velocity: PI loop on the encoder speed",
       ('voltage', 'velocity')),
    _d('servo.kp', 'V s/rad', 'proportional gain of the velocity loop', low=0.0, high=1e4),
    _d('servo.ki', 'V/rad', 'integral gain of the velocity loop', low=0.0, high=1e5),
    _d('servo.max_speed', 'rad/s',
       'velocity mode: the fastest wheel speed setpoint (all three are scaled to it)',
       high=1e4, positive=True),
    _i('servo.stale_periods', '1',
       'watchdog: 0 V once the last valid command is older than this many control periods',
       1, 1000),
)
WHEEL = (_i('wheel', '1', 'which wheel this servo drives (1, 2 or 3)', 1, 3),)
MASTER = (
    _s('master.error_source',
       'camera and compass (the experiment), ground truth (the simulation) or the pose of '
       "nav_msgs/Odometry on /odom (a robot's odometry or localisation)",
       ('camera', 'ground_truth', 'odometry')),
    _i('master.line_lost_frames', '1', 'camera frames without the line before the master stops '
       'the platform (until then it holds the last line seen)', 1, 1000),
    _i('master.line_resume_frames', '1',
       'frames with the line in a row before it drives again (hysteresis)', 1, 1000),
    _i('master.stale_periods', '1',
       'realtime: a controlled stop once an input is older than this many periods', 1, 1000),
    _d('master.rest_speed', 'm/s', 'controlled stop: the platform is at rest (0 V) below this '
       'speed (and below master.rest_rate)', high=10.0, positive=True),
    _d('master.rest_rate', 'rad/s', 'controlled stop: the turn rate below which it is at rest',
       high=100.0, positive=True),
    _d('master.along_track_q', 'm^2/s', "camera: growth rate of the along-track estimate's "
       'variance under odometry', high=1.0, positive=True),
    _d('master.along_track_heading_std', 'rad', "camera: standard deviation of the line's "
       'measured heading (compass and camera), for the along-track estimate', high=1.0,
       positive=True),
    _d('master.along_track_s0_std', 'm', 'camera: standard deviation of the start arc length '
       '(reference.s0) against where the platform really is', high=100.0, positive=True),
    _b('master.plan_crossings', 'a path on /plan may cross itself (a figure-eight); false: '
       'such a path is refused'),
    _d('master.plan_blend', 's', 'a path on /plan takes over from the old one over this long '
       '(smoothly: no jump in the commands)', high=3600.0),
    _s('master.cmd_vel', 'geometry_msgs/TwistStamped on /cmd_vel, body frame, for a base that '
       "turns a twist into wheel speeds: none (off), the law's alpha of eq 12 (alpha), or the "
       'velocity its voltages reach over the period on the model, eq 9 (reached)',
       ('off', 'alpha', 'reached')),
    _s('master.curvature_source', "camera: the reference's curvature fed forward: the path's at "
       "the along-track estimate (path), the camera's measurement of the line's (camera), or "
       'the two weighted by their variances (fused)', ('path', 'camera', 'fused')),
    _d('master.camera_curvature_std', '1/m', "camera: standard deviation of the camera's "
       'curvature measurement (for fused)', high=1e3, positive=True),
    _d('master.brake_gain', '1', 'controlled stop: share of the speed taken off each period '
       'near rest (1: deadbeat; below 0.62 stays stable with 2 periods of unknown latency)',
       high=1.0, positive=True),
    _i('master.latency_periods', '1', 'camera: sensor latency to compensate, in periods (0: '
       'none); it predicts the platform that far on by the model and the voltages sent', 0, 100),
)
RUN = (
    _i('run.seed', '1', 'seed of every noise source', 0, 2**31 - 1),
    _s('run.mode',
       'lockstep: deterministic, as fast as possible; realtime: paced to the wall clock',
       ('lockstep', 'realtime')),
    _d('run.rate', '1', 'realtime mode: simulated seconds per wall second',
       high=1000.0, positive=True),
    _d('run.clock_start', 's', 'sim time of t = 0 (ROS time 0 means unset)',
       high=1e6, positive=True),
    _d('run.clock_period', 's', 'realtime: sim time between /clock messages (a multiple of '
       "plant.dt, at most any timer's period)", high=1.0, positive=True),
    _b('run.autostart', 'plant_sim starts at once; false: it waits for its ~/start service'),
    _d('run.resend_timeout', 's', 'lockstep: wall time before plant_sim sends a frame again',
       high=60.0, positive=True),
    _i('run.silent_periods', '1', 'omp-launch: a node that publishes nothing for more than '
       'this many periods of sim time fails the run', 1, 10**6),
)

BAG = (
    Spec('bag.folder', 'string', '', 'bag folder to create (given per run, no default)'),
    _i('bag.chunk_size', 'B', 'MCAP chunk size', 1024, 64 * 1024 * 1024),
    _d('bag.flush_period', 's', 'wall time between flushes: what a killed recorder can lose',
       high=60.0, positive=True),
    _d('bag.discovery_period', 's', 'wall time between looks for new topics',
       high=60.0, positive=True),
    _s('bag.compression', "MCAP chunk compression (rosbag2's storage presets: zstd, lz4)",
       ('none', 'lz4', 'zstd')),
    _i('bag.max_size', 'B', "split to a new file once one holds this much (rosbag2's "
       'max_bagfile_size; 0: never)', 0, 2**62),
    _d('bag.max_duration', 's', 'split to a new file once one spans this much recorded time '
       "(rosbag2's max_bagfile_duration; 0: never)", low=0.0, high=1e9),
    _i('bag.min_free', 'B', 'stop recording (the bag finalised) when the disk has less free '
       'space than this', 0, 2**62),
)

TRACK = (
    _d('track.dash_length', 'm', 'the line on the floor is dashes this long (0: a solid line)',
       low=0.0, high=100.0),
    _d('track.gap_length', 'm', 'between the dashes, gaps this long', low=0.0, high=100.0),
    _d('track.section_width', 'm', 'every other section of the line is tape this wide '
       '(0: one width, camera.line_width)', low=0.0, high=1.0),
    _d('track.section_length', 'm', 'length of those sections along the track', low=0.0,
       high=100.0),
    _d('track.branch_at', 'm', 'arc length where a straight spur leaves the track (a junction)',
       low=0.0, high=1e4),
    _d('track.branch_angle', 'rad', "the spur's heading from the track's (+: to the left)",
       low=-math.pi, high=math.pi),
    _d('track.branch_length', 'm', "the spur's length (0: no spur)", low=0.0, high=100.0),
    _d('track.texture_level', 'grey', "standard deviation of the floor's texture (0: a plain "
       'floor)', low=0.0, high=128.0),
    _d('track.texture_scale', 'm', "grain of the floor's texture", high=1.0, positive=True),
)
GRAPH = (CAMERA + TRACK + LINE_DETECTOR + COMPASS + MAGNETOMETER + ENCODER + SENSORS + SERVO
         + MASTER + RUN)

ALL = CORE + GRAPH + WHEEL + BAG  # every parameter but the path type's keys
_BY_NAME = {s.name: s for s in ALL} | ALL_PATH_KEYS


def pick(*names: str) -> tuple[Spec, ...]:
    """Return the specs of these parameters, for a node that needs a few of a group."""
    return tuple(_BY_NAME[n] for n in names)
