"""
The project's parameters: one table of every configuration entry, with its default and range.

A configuration file is a ROS 2 parameters file: its ``/**: ros__parameters:`` mapping holds
parameters (nested mappings flatten to dotted names, ``platform.m``), so the same file feeds
``omp-sim``, ``omp-launch`` and each node (``--ros-args --params-file``). The table below
validates a file and gives each node the parameters it reads (``readers``), declared with
their defaults and descriptors.

Each parameter's ``default`` is the paper's platform and simulation (Table 1, Sec. 6) where
the paper gives a value: a file names only what differs, a parameter it leaves out takes the
default. Ranges are inclusive ([low, high]); ``positive`` marks a quantity that must be > 0,
whose ROS range starts just above zero. Arrays are 1-D (ROS parameters cannot nest lists): a
3x3 gain is 9 numbers row by row, way-points are x0, y0, x1, y1, ...; their ``low`` and
``high`` bound each element (one number for all, or one for each).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
import math
import sys

from omp_control.errors import ConfigError
from omp_control.registry import BUILT_IN, LAW, own_parameters, registered_parameters
from omp_control.validation import finite_number

POSITIVE_FLOOR = 1e-12  # ROS range floor standing for "> 0"
#: the nodes (executables of omp_nodes) and the commands that read parameters
MASTER_NODE, PLANT_NODE, SERVO_NODE = 'backstepping_master', 'plant_sim', 'wheel_servo'
DETECTOR_NODE, COMPASS_NODE, RECORDER_NODE = 'line_detector', 'compass', 'bag_recorder'
SIM, LAUNCH = 'omp-sim', 'omp-launch'
NODES = (MASTER_NODE, PLANT_NODE, SERVO_NODE, DETECTOR_NODE, COMPASS_NODE, RECORDER_NODE)


@dataclass(frozen=True)
class Spec:
    """
    One parameter: dotted name, kind, unit.

    The kinds: double, integer, string, bool, double_array, string_array.

    ``default``: its value when a file leaves it out (None: it must be given); ``readers``:
    the nodes and commands that read it; ``old``: the name it had before (still accepted,
    with a warning).
    """

    name: str
    kind: str
    unit: str
    description: str
    low: float | tuple[float, ...] | None = None
    high: float | tuple[float, ...] | None = None
    positive: bool = False
    choices: tuple[str, ...] = ()
    lengths: tuple[int, ...] = ()  # allowed lengths of an array; () = any even/any
    even: bool = False  # a double_array of x, y pairs
    default: object = None
    readers: tuple[str, ...] = ()
    old: str = ''

    def check(self, value):
        """Return the value converted to its Python type, or a ConfigError naming the parameter."""
        name = self.name
        if self.kind == 'double':
            return self._number(value)
        if self.kind == 'integer':
            if isinstance(value, bool) or not isinstance(value, int):
                raise ConfigError(name, f'must be an integer, got {value!r}')
            self._range(value, self.low, self.high)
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
        what = 'names' if self.kind == 'string_array' else 'numbers'
        if not isinstance(value, (list, tuple)):
            raise ConfigError(name, f'must be a list of {what}, got {value!r}')
        if self.lengths and len(value) not in self.lengths:
            raise ConfigError(
                name,
                f'must be a list of {" or ".join(map(str, self.lengths))} {what}, '
                f'got {len(value)}',
            )
        if self.kind == 'string_array':
            return self._names(value)
        if self.even and (len(value) % 2 or not value):
            raise ConfigError(
                name, f'must be a list of x, y pairs (an even count), got {len(value)} numbers')
        numbers = [finite_number(name, v) for v in value]
        for i, v in enumerate(numbers):
            low, high = self.bounds(i)
            if (low is not None and v < low) or (high is not None and v > high):
                raise ConfigError(
                    name, f'element {i} must be {_interval(low, high, False, self.unit_of(i))}, '
                    f'got {value[i]!r}')
        return numbers

    def _names(self, value) -> list[str]:
        """Return a string_array's names: each a non-empty string, none twice."""
        for i, v in enumerate(value):
            if not isinstance(v, str) or not v:
                raise ConfigError(self.name, f'element {i} must be a non-empty string, got {v!r}')
            if v in value[:i]:
                raise ConfigError(self.name, f'element {i} names {v!r} again')
        return list(value)

    def unit_of(self, i: int) -> str:
        """Return the unit of a double_array's element ``i`` ('m, m, rad': one each)."""
        units = self.unit.split(', ')
        return units[i % len(units)]

    def bounds(self, i: int) -> tuple[float | None, float | None]:
        """Return the bounds of a double_array's element ``i``: (low, high), None: unbounded."""
        return tuple(b[i % len(b)] if isinstance(b, tuple) else b for b in (self.low, self.high))

    def _number(self, value) -> float:
        value = finite_number(self.name, value)
        self._range(value, self.low, self.high)
        return value

    def _range(self, value, low, high) -> None:
        if self.positive and value <= 0:
            raise ConfigError(self.name, f'must be > 0, got {value!r}')
        if (low is not None and value < low) or (high is not None and value > high):
            raise ConfigError(self.name, f'must be {self.interval}, got {value!r}')

    @property
    def interval(self) -> str:
        """Return the values allowed, in words: 'in [1, 1000]', 'in (0, 10] s', '<= 60 s'."""
        if self.kind == 'double_array':
            if isinstance(self.low, tuple) or isinstance(self.high, tuple):
                n = max(len(b) for b in (self.low, self.high) if isinstance(b, tuple))
                return '; '.join(
                    _interval(*self.bounds(i), False, self.unit_of(i)) for i in range(n))
            return 'each ' + _interval(self.low, self.high, False, self.unit)
        return _interval(self.low, self.high, self.positive, self.unit)

    @property
    def ros_low(self) -> float | None:
        return (
            POSITIVE_FLOOR if self.positive and (self.low is None or self.low <= 0) else self.low)


def _interval(low, high, positive: bool, unit: str) -> str:
    unit = '' if unit in ('', '1') else f' {unit}'
    open_low = positive and (low is None or low <= 0)
    if high is None:
        if open_low:
            return '> 0'
        return 'finite' if low is None else f'>= {low:g}{unit}'
    if open_low:
        return f'in (0, {high:g}]{unit}'
    if low is None:
        return f'<= {high:g}{unit}'
    return f'in [{low:g}, {high:g}]{unit}'


def _d(name, unit, description, low=None, high=None, positive=False, default=None):
    return Spec(name, 'double', unit, description, low, high, positive, default=default)


def _a(name, unit, description, lengths=(), even=False, low=None, high=None, default=None):
    return Spec(name, 'double_array', unit, description, low, high, lengths=lengths, even=even,
                default=default)


def _s(name, description, choices, default=None):
    return Spec(name, 'string', '', description, choices=tuple(choices), default=default)


def _n(name, description, lengths=(), default=None):
    return Spec(name, 'string_array', '', description, lengths=lengths, default=default)


def _i(name, unit, description, low, high, default=None):
    return Spec(name, 'integer', unit, description, low, high, default=default)


def _b(name, description, default=None):
    return Spec(name, 'bool', '', description, default=default)


def _read_by(readers, specs, **more) -> tuple[Spec, ...]:
    """
    Return the specs with their readers: ``readers`` for each, and ``more[name]`` besides.

    ``more`` maps a parameter's last name part (``u_max`` for plant.u_max) to further readers.
    """
    return tuple(replace(s, readers=tuple(readers) + tuple(more.get(s.name.split('.')[-1], ())))
                 for s in specs)


def own_spec(law: str, key: str, kind: str, unit: str, description: str, old: str = '',
             **fields) -> Spec:
    """
    Return the law ``law``'s own parameter controller.<law>.<key>, read where the law runs.

    ``old``: its name before the laws' parameters had their own sections (controller.<old>);
    ``fields``: Spec's (low, high, positive, lengths, default). A diagonal gain is 3 numbers.
    """
    if kind == 'double_array':
        fields.setdefault('lengths', (3,))
    return Spec(f'controller.{law}.{key}', kind, unit, f'{law}: {description}',
                readers=(MASTER_NODE, SIM), old=f'controller.{old}' if old else '', **fields)


CONTROL_SIDE = (MASTER_NODE, PLANT_NODE, SIM)  # the model, the path: the master's and the plant's
PLATFORM = _read_by(CONTROL_SIDE, (
    _d('platform.L', 'm', 'wheel centre to platform centre (Table 1)', high=10.0, positive=True,
       default=0.18),
    _d('platform.r', 'm', 'wheel radius (inferred: the paper omits it)', high=1.0, positive=True,
       default=0.0364),
    _d('platform.m', 'kg', 'platform mass (Table 1)', high=1e4, positive=True, default=4.5),
    _d('platform.I', 'kg m^2', 'moment of inertia about the centre (Table 1)',
       high=1e4, positive=True, default=0.12),
    _d('platform.delta', 'N/V', 'motor force per volt (Table 1)', high=1e4, positive=True,
       default=0.8),
    _d('platform.beta', 'N s/m', 'motor viscous friction (Table 1)', low=0.0, high=1e4,
       default=0.01),
    _s('platform.b_row3', 'third row of B: eq7 (delta L / I) or eq9b (delta L, as printed)',
       ('eq7', 'eq9b'), default='eq7'),
))
GAIN_LIMIT = 1e4  # [1/s] the largest element of K1, K2
CONTROLLER = _read_by((MASTER_NODE, SIM), (
    _a('controller.K1', '1/s', 'gain K1: 3 numbers (diagonal) or 9 (3x3 row by row), SPD', (3, 9),
       low=-GAIN_LIMIT, high=GAIN_LIMIT, default=(1.2, 1.2, 1.9)),
    _a('controller.K2', '1/s', 'gain K2: 3 numbers (diagonal) or 9 (3x3 row by row), SPD', (3, 9),
       low=-GAIN_LIMIT, high=GAIN_LIMIT, default=(4.3346, 4.3346, 4.9617)),
    _d('controller.period', 's', "control period (zero-order hold; the paper's simulation: 1 ms)",
       high=10.0, positive=True, default=0.001),
    _s('controller.law', 'control law: backstepping (eq 20), computed_torque, sliding_mode, '
       'kinematic_p, mpc, mppi, or one registered as an omp_backstepping.laws entry point; '
       "a law's own parameters are controller.<law>.*", (), default='backstepping'),
), period=(PLANT_NODE, SERVO_NODE, LAUNCH))
REFERENCE = _read_by((MASTER_NODE, SIM), (
    _d('reference.v_R', 'm/s', 'reference speed along the path', high=100.0, positive=True,
       default=0.0127),
    _d('reference.s0', 'm', 'arc length of the reference at t = 0', low=-1e6, high=1e6,
       default=0.0),
))
PLANT = _read_by((PLANT_NODE, SIM), (
    _d('plant.dt', 's', 'plant integration step (RK4)', high=1.0, positive=True, default=0.001),
    _d('plant.u_max', 'V', 'motor voltage limit (supply): the master and the servos saturate to '
       'it', high=1e3, positive=True, default=12.0),
) + tuple(  # the true platform against the controller's model: robustness to a wrong model
    _d(f'plant.scale_{name}', '1',
       f"the plant's {name} over the model's platform.{name} (1: the model is right)",
       high=10.0, positive=True, default=1.0) for name in ('m', 'I', 'delta', 'beta', 'r')) + (
    # a real floor (omp_sim.floor), each off at 0
    _d('plant.dead_zone', 'V', 'motor dead-zone: no force below it (0: none)', low=0.0,
       high=100.0, default=0.0),
    _d('plant.coulomb', 'N', "Coulomb friction against each wheel's rim speed (0: none)",
       low=0.0, high=1e3, default=0.0),
    _d('plant.ripple', '1', "omni rollers: relative change of a wheel's effective radius "
       '(0: none)', low=0.0, high=0.5, default=0.0),
    _i('plant.rollers', '1', 'omni rollers a row round a wheel (the ripple a turn)', 1, 100,
       default=12),
    _d('plant.mu', '1', "traction coefficient: a wheel's force stays within mu m g / 3 "
       '(0: no limit)', low=0.0, high=10.0, default=0.0),
    _d('plant.floor_slope', 'rad', "floor unevenness: the height field's RMS slope (0: flat)",
       low=0.0, high=0.5, default=0.0),
    _d('plant.floor_wavelength', 'm', "floor unevenness: the height field's wavelength",
       high=100.0, positive=True, default=0.5),
    _d('plant.backlash', 'rad', 'gear backlash at the wheel (0: none)', low=0.0, high=1.0,
       default=0.0),
    _d('plant.backlash_speed', 'rad/(s V)', 'backlash: motor speed across the gap a volt',
       high=1e4, positive=True, default=2.0),
), dt=(MASTER_NODE,), u_max=(MASTER_NODE, SERVO_NODE))
INITIAL = _read_by((PLANT_NODE, SIM), (
    # Table 2 of the paper is unreadable but for a heading of about 1.761 rad: at rest, 5 cm
    # outside and 3 cm behind the reference point (0.3, 0), e_p(0) = (0.05, -0.03, 0.190)
    _a('initial.pose', 'm, m, rad', 'initial posture x, y, theta', (3,),
       low=(-1e4, -1e4, -100.0), high=(1e4, 1e4, 100.0), default=(0.35, -0.03, 1.761)),
    _a('initial.velocity', 'm/s, m/s, rad/s', 'initial velocity', (3,),
       low=(-100.0, -100.0, -1e3), high=(100.0, 100.0, 1e3), default=(0.0, 0.0, 0.0)),
))
SIMULATION = _read_by((PLANT_NODE, SIM, LAUNCH), (
    _d('simulation.duration', 's', 'simulated time (the paper: one lap, 2 pi R / v_R)',
       high=1e7, positive=True, default=148.4),))

EXTENT = 1e4  # [m] the largest coordinate of a path
PATH_TYPE = replace(_s('path.type', 'reference path', (
    'circle', 'line', 'sinusoid', 'figure_eight', 'waypoints'), default='circle'),
    readers=CONTROL_SIDE)
PATH_KEYS = {kind: _read_by(CONTROL_SIDE, specs) for kind, specs in {
    'circle': (  # the paper's: R = 0.3 m about (0, 0), counter-clockwise from (0.3, 0)
        _d('path.radius', 'm', 'circle radius', high=EXTENT, positive=True, default=0.3),
        _a('path.center', 'm', 'circle centre x, y', (2,), low=-EXTENT, high=EXTENT,
           default=(0.0, 0.0)),
        _s('path.direction', 'direction of travel', ('ccw', 'cw'), default='ccw'),
        _d('path.start_angle', 'rad', 'polar angle of arc length 0', low=-100.0, high=100.0,
           default=0.0),
    ),
    'line': (
        _a('path.start', 'm', 'start point x, y', (2,), low=-EXTENT, high=EXTENT),
        _a('path.end', 'm', 'end point x, y', (2,), low=-EXTENT, high=EXTENT),
    ),
    'sinusoid': (
        _d('path.amplitude', 'm', 'amplitude', high=EXTENT, positive=True),
        _d('path.wavelength', 'm', 'wavelength', high=EXTENT, positive=True),
        _d('path.length', 'm', 'extent along the axis', high=1e5, positive=True),
        _a('path.origin', 'm', 'start point x, y', (2,), low=-EXTENT, high=EXTENT),
        _d('path.heading', 'rad', 'direction of the axis', low=-100.0, high=100.0),
    ),
    'figure_eight': (
        _d('path.size', 'm', 'half width of the lemniscate', high=EXTENT, positive=True),
        _a('path.center', 'm', 'centre x, y', (2,), low=-EXTENT, high=EXTENT,
           default=(0.0, 0.0)),
    ),
    'waypoints': (
        _a('path.points', 'm', 'way-points x0, y0, x1, y1, ...', even=True, low=-EXTENT,
           high=EXTENT),
        _b('path.closed', 'join the last way-point back to the first'),
    ),
}.items()}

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
    Every spec valid, given or by default, no unknown names; values converted.

    A spec left out takes its default (a ConfigError 'missing value' if it has none). Path
    keys follow path.type. ``allowed``: further specs that may be present (another node's
    parameters in a shared file); they are checked when present and returned too. With
    controller.law, the chosen law's own parameters (omp_control.registry) are taken too, and
    those of the other laws allowed. A law parameter's old name (controller.mppi_samples) is
    read as its new one (controller.mppi.samples), with a warning on stderr.
    """
    flat = renamed(flat)
    optional = {s.name: s for s in allowed}
    specs = {s.name: s for s in specs}
    if PATH_TYPE.name in specs:
        specs.update({s.name: s for s in PATH_KEYS[value_of(PATH_TYPE, flat)]})
    if LAW in specs:
        specs.update({s.name: s for s in own_parameters(value_of(specs[LAW], flat))})
    registered = LAW not in specs  # the other laws' looked up, for a name not known without
    for name in flat:
        if name not in specs and name not in optional and not registered:
            registered = True  # (the entry points' scan: only then)
            optional.update({s.name: s for s in registered_parameters() if s.name not in specs})
        if name not in specs and name not in optional:
            other = law_parameter(name)
            if other is None:
                hint = ' (a key of another path type)' if name in ALL_PATH_KEYS else ''
                raise ConfigError(name, f'unknown parameter{hint}')
            optional[name] = other
    out = {
        name: optional[name].check(value)
        for name, value in flat.items()
        if name in optional and name not in specs
    }
    for name, spec in specs.items():
        out[name] = value_of(spec, flat)
    return out


def value_of(spec: Spec, flat: dict):
    """Return the spec's value in ``flat``, or if left out its default, checked."""
    if spec.name in flat:
        value = flat[spec.name]  # given: a null is no value, not the default
    else:
        value = list(spec.default) if isinstance(spec.default, tuple) else spec.default
    if value is None:
        raise ConfigError(spec.name, 'missing value')
    return spec.check(value)


def law_parameter(name: str) -> Spec | None:
    """Return the Spec of ``name`` if it is a law's own parameter (controller.<law>.*)."""
    parts = name.split('.')
    if len(parts) < 3 or parts[0] != 'controller' or parts[1] not in BUILT_IN:
        return None
    return next((s for s in own_parameters(parts[1]) if s.name == name), None)


def old_names() -> dict[str, Spec]:
    """Return the built-in laws' parameters by their old names (controller.mppi_samples)."""
    return {s.old: s for law in BUILT_IN for s in own_parameters(law) if s.old}


def deprecation(spec: Spec) -> str:
    """Return the warning for a parameter given by its old name."""
    return f'{spec.old} is deprecated, use {spec.name} (the old name is read for one release)'


def renamed(flat: dict) -> dict:
    """
    Return ``flat`` with each old law parameter name replaced by its new one.

    Each old name found is one warning line on stderr; a new name given too wins.
    """
    if not any(name.startswith('controller.') and name.count('.') == 1 and name not in _BY_NAME
               for name in flat):
        return flat
    old = old_names()
    out = {}
    for name, value in flat.items():
        if name in old:
            print(f'warning: {deprecation(old[name])}', file=sys.stderr)
            out.setdefault(old[name].name, value)
        else:
            out[name] = value
    return out


def read_by(reader: str) -> tuple[Spec, ...]:
    """Return the specs of the parameters ``reader`` (a node or a command) reads."""
    return tuple(s for s in ALL if reader in s.readers)


#: Sensor-level components and the node graph (Sec. 4-5 hardware).
CAMERA = _read_by((DETECTOR_NODE, PLANT_NODE, SIM), (  # the calibration
    _i('camera.width', 'px',
       "image width; the centre column is (width - 1) / 2 (the paper's 117)", 8, 4096,
       default=235),
    _i('camera.height', 'px', 'image height', 8, 4096, default=121),
    _d('camera.metres_per_pixel', 'm/px', "floor distance per pixel (the ideal camera's "
       "calibration; with camera.model pinhole the resolution of the line detector's floor "
       'grid)', high=0.1, positive=True, default=0.0005),
    _a('camera.mount_offset', 'm',
       "the ideal camera's floor point under the image centre, in the platform frame x, y",
       (2,), low=-1.0, high=1.0, default=(0.0, 0.0)),
    _d('camera.line_width', 'm', 'width of the dark line on the floor', high=1.0, positive=True,
       default=0.019),
    _s('camera.model', "ideal: the paper's camera straight down (camera.metres_per_pixel, "
       'camera.mount_offset); pinhole: camera.K, camera.D, camera.mount_pose, camera.mirrored '
       '(a CameraInfo on /camera/camera_info replaces K and D)', ('ideal', 'pinhole'),
       default='ideal'),
    _a('camera.K', 'px', 'pinhole intrinsics fx, fy, cx, cy (the default: the ideal camera '
       '1 m above the floor)', (4,), low=0.0, high=1e6, default=(2000.0, 2000.0, 117.0, 60.0)),
    _a('camera.D', '1', 'pinhole plumb_bob distortion k1, k2, p1, p2, k3', (5,), low=-1e3,
       high=1e3, default=(0.0, 0.0, 0.0, 0.0, 0.0)),
    _a('camera.mount_pose', 'm, m, m, rad, rad, rad',
       'pinhole: pose of camera_link (REP 103: x along the optical axis, y left, z up) in '
       'base_link x, y, z, roll, pitch, yaw (pitch pi/2: straight down)', (6,),
       low=(-1.0, -1.0, 0.0, -math.pi, -math.pi, -math.pi),
       high=(1.0, 1.0, 10.0, math.pi, math.pi, math.pi),
       default=(0.0, 0.0, 1.0, 0.0, math.pi / 2, 0.0)),
    _b('camera.mirrored', 'pinhole: the image columns are the sensor columns in reverse (the '
       "ideal camera's are)", default=True),
    _i('camera.floor_level', 'grey', 'grey level of the floor', 0, 255, default=200),
    _i('camera.line_level', 'grey', 'grey level of the line', 0, 255, default=40),
    _d('camera.noise_std', 'grey', 'standard deviation of the pixel noise', low=0.0, high=128.0,
       default=6.0),
)) + _read_by((PLANT_NODE, SIM), (  # the light and the optics
    _d('camera.shadow_depth', '1', "share of the light the platform's own shadow takes "
       '(0: no shadow)', low=0.0, high=1.0, default=0.0),
    _d('camera.shadow_angle', 'rad', 'platform-frame direction from the image centre into the '
       'shadow (0: ahead, pi/2: to the left)', low=-10.0, high=10.0, default=1.5708),
    _d('camera.shadow_offset', 'm', "distance of the shadow's edge from the image centre, that "
       'way', low=-1.0, high=1.0, default=0.01),
    _d('camera.shadow_edge', 'm', "width of the shadow edge's penumbra", high=1.0, positive=True,
       default=0.005),
    _d('camera.glare_level', 'grey', "brightness a lamp's reflection adds at its centre "
       '(0: no glare)', low=0.0, high=1000.0, default=0.0),
    _d('camera.glare_radius', 'm', "standard deviation of the reflection's spot", high=1.0,
       positive=True, default=0.008),
    _a('camera.glare_offset', 'm', "platform-frame floor point of the reflection's centre x, y",
       (2,), low=-1.0, high=1.0, default=(0.0, 0.0)),
    _d('camera.vignetting', '1', "share of the light lost at the image's corners", low=0.0,
       high=1.0, default=0.0),
    _d('camera.exposure', 's', 'shutter time: the motion blur of the floor moving under the '
       'camera (0: none)', low=0.0, high=1.0, default=0.0),
    _d('camera.render_resolution', 'm/px', "pinhole: the floor grid the camera's view is "
       'rendered on before the model maps it into the image', high=0.01, positive=True,
       default=0.0005),
    _d('camera.render_range', 'm', 'pinhole: the floor is rendered up to this distance from '
       "the platform centre (beyond it, and above the horizon, the camera sees the floor's grey)",
       high=10.0, positive=True, default=0.5),
)) + _read_by((PLANT_NODE,), (  # what the simulated camera publishes
    _s('camera.encoding', 'encoding of the sensor_msgs/Image on /camera/image_raw (every '
       'channel the grey; yuv422_yuy2 needs an even camera.width)',
       ('mono8', 'mono16', 'bgr8', 'rgb8', 'bgra8', 'rgba8', 'yuv422_yuy2'), default='mono8'),
    _s('camera.transport', 'raw: the Image only; jpeg, png: also a sensor_msgs/CompressedImage '
       'on /camera/image_raw/compressed (mono8 for the mono encodings, else bgr8)',
       ('raw', 'jpeg', 'png'), default='raw'),
    _i('camera.jpeg_quality', '1', 'JPEG quality of the compressed image', 1, 100, default=90),
))
LINE_DETECTOR = _read_by((DETECTOR_NODE, SIM), (
    _a('line_detector.rows', '1',
       'image rows of points A and B as fractions of the height (0 = top), with camera.model '
       'ideal', (2,), low=0.0, high=1.0, default=(0.1, 0.9)),
    _a('line_detector.ahead', 'm',
       "with camera.model pinhole: rows A and B as floor distances ahead of the platform's "
       'centre (base_link x), on a floor grid camera.metres_per_pixel apart (the default: the '
       "ideal camera's rows)", (2,), low=-10.0, high=10.0, default=(0.024, -0.024)),
    _i('line_detector.band', 'px', 'rows averaged on either side of each detection row', 0, 64,
       default=6),
    _i('line_detector.threshold', 'grey', 'pixels darker than this belong to the line', 1, 255,
       default=120),
    _i('line_detector.min_pixels', 'px', 'dark pixels a band needs to count as seeing the line',
       1, 100000, default=10),
    _d('line_detector.width_tolerance', '1',
       'a dark run is the line if its width is within this factor of camera.line_width '
       '(either way)', low=1.0, high=100.0, default=2.0),
    _i('line_detector.lost_frames', '1',
       'frames without the line before the detector reports it lost', 1, 1000, default=2),
    _d('line_detector.contrast', '1', 'a pixel darker than its row neighbourhood by this share '
       'is dark (shadows, vignetting, glare: the light changes; 0: the fixed threshold)',
       low=0.0, high=1.0, default=0.0),
    _i('line_detector.curvature_rows', '1',
       "rows spread from A to B whose columns are fitted for the line's curvature "
       '(0: none; else 3 or more)', 0, 64, default=7),
)) + _read_by((DETECTOR_NODE, LAUNCH), (
    _s('line_detector.transport', 'the image it subscribes: raw (sensor_msgs/Image on '
       '/camera/image_raw) or compressed (sensor_msgs/CompressedImage, JPEG or PNG, on '
       '/camera/image_raw/compressed)', ('raw', 'compressed'), default='raw'),
))
COMPASS = _read_by((COMPASS_NODE, SIM), (
    _d('compass.noise_std', 'deg', 'standard deviation of the heading noise', low=0.0, high=180.0,
       default=0.3),
    _d('compass.bias', 'deg', 'constant heading bias', low=-180.0, high=180.0, default=0.0),
    _d('compass.resolution', 'deg', 'heading resolution (CMPS03: 0.1 deg)',
       high=90.0, positive=True, default=0.1),
    _d('compass.declination', 'rad', 'magnetic declination, east of true north positive (true '
       'bearing = magnetic bearing + declination; theta, counter-clockwise, loses it)',
       low=-math.pi, high=math.pi, default=0.0),
    _a('compass.hard_iron', 'T', "hard-iron calibration: the platform's own field at the "
       'magnetometer, platform frame x, y, z, subtracted from the field it reads', (3,),
       low=-1e-3, high=1e-3, default=(0.0, 0.0, 0.0)),
)) + _read_by((COMPASS_NODE, LAUNCH), (
    _s('compass.source', 'the heading: magnetometer (sensor_msgs/MagneticField on /imu/mag, '
       "CMPS03-like) or imu (the yaw of an IMU driver's sensor_msgs/Imu orientation on "
       '/imu/data, ENU)', ('magnetometer', 'imu'), default='magnetometer'),
    _b('compass.tilt_compensation', 'magnetometer: de-rotate the field by the roll and pitch '
       'of the gravity in the linear_acceleration of sensor_msgs/Imu on /imu/data '
       '(false: the platform is taken to be level)', default=False),
))
MAGNETOMETER = _read_by((PLANT_NODE, SIM), (
    _d('magnetometer.horizontal', 'T', "horizontal (north) component of the Earth's field",
       high=1e-3, positive=True, default=2e-5),
    _d('magnetometer.vertical', 'T', "vertical (up) component of the Earth's field",
       low=-1e-3, high=1e-3, default=-4e-5),
    _a('magnetometer.hard_iron', 'T', "the platform's own field at the compass (its motors' "
       'magnets), platform frame x, y: a deviation of the heading that turns with it', (2,),
       low=-1e-3, high=1e-3, default=(0.0, 0.0)),
))
IMU = _read_by((PLANT_NODE,), (
    _b('plant.imu', 'publish sensor_msgs/Imu on /imu/data: the true heading as orientation, '
       'gravity in linear_acceleration (level), the turn rate in angular_velocity',
       default=False),
))
ENCODER = _read_by((PLANT_NODE, SIM), (
    _i('encoder.counts_per_rev', 'counts/rev', 'encoder counts per wheel revolution', 1, 10**9,
       default=20000),
))
SENSORS = _read_by((PLANT_NODE, SIM), (
    _i('sensors.delay_periods', '1', 'extra latency of camera, compass and encoders: each frame '
       'holds what they read this many control periods earlier', 0, 100, default=0),
))
SERVO = _read_by((SERVO_NODE, SIM), (
    _s('servo.mode', "voltage: apply eq 20's u_i; velocity: PI loop on the encoder speed",
       ('voltage', 'velocity'), default='voltage'),
    _d('servo.kp', 'V s/rad', 'proportional gain of the velocity loop', low=0.0, high=1e4,
       default=0.5),
    _d('servo.ki', 'V/rad', 'integral gain of the velocity loop', low=0.0, high=1e5, default=2.0),
    _d('servo.max_speed', 'rad/s',
       'velocity mode: the fastest wheel speed setpoint (all three are scaled to it)',
       high=1e4, positive=True, default=20.0),
    _i('servo.stale_periods', '1',
       'watchdog: 0 V once the last valid command is older than this many control periods',
       1, 1000, default=4),
),
   mode=(MASTER_NODE,), max_speed=(MASTER_NODE,), stale_periods=(PLANT_NODE,)) + _read_by(
    (SERVO_NODE,), (  # a robot whose motors ros2_control drives (docs/robot.md)
        _s('servo.interface', 'topics: three wheel servos, each applying its motor voltage on '
           '/wheel_<i>/voltage; ros2_control: one wheel_servo passes the commands to a forward '
           "command controller and reads the wheels' speeds from /joint_states",
           ('topics', 'ros2_control'), default='topics'),
        _n('servo.joints', "ros2_control: the robot's joints of wheels 1, 2 and 3, in the "
           "command controller's joint order", (3,), default=('wheel_1', 'wheel_2', 'wheel_3')),
        _s('servo.command_topic', 'ros2_control: the std_msgs/Float64MultiArray topic of the '
           'forward command controller', (), default='/wheel_velocity_controller/commands'),
        _s('servo.command_interface', "ros2_control: the controller's command interface: "
           'velocity (wheel speeds [rad/s], servo.mode velocity) or effort (motor voltages '
           '[V], servo.mode voltage)', ('velocity', 'effort'), default='velocity'),
    ), interface=(LAUNCH,))
WHEEL = (replace(_i('wheel', '1', 'which wheel this servo drives (1, 2 or 3; given per servo)',
                    1, 3), readers=(SERVO_NODE,)),)
MASTER = _read_by((MASTER_NODE, SIM), (
    _s('master.error_source',
       'camera and compass (the experiment), ground truth (the simulation) or the pose of '
       "nav_msgs/Odometry on /odom (a robot's odometry or localisation)",
       ('camera', 'ground_truth', 'odometry'), default='ground_truth'),
    _i('master.line_lost_frames', '1', 'camera frames without the line before the master stops '
       'the platform (until then it holds the last line seen)', 1, 1000, default=3),
    _i('master.line_resume_frames', '1',
       'frames with the line in a row before it drives again (hysteresis)', 1, 1000, default=3),
    _i('master.stale_periods', '1',
       'realtime: a controlled stop once an input is older than this many periods', 1, 1000,
       default=3),
    _d('master.rest_speed', 'm/s', 'controlled stop: the platform is at rest (0 V) below this '
       'speed (and below master.rest_rate)', high=10.0, positive=True, default=0.0003),
    _d('master.rest_rate', 'rad/s', 'controlled stop: the turn rate below which it is at rest',
       high=100.0, positive=True, default=0.002),
    _d('master.along_track_q', 'm^2/s', "camera: growth rate of the along-track estimate's "
       'variance under odometry', high=1.0, positive=True, default=1e-6),
    _d('master.along_track_heading_std', 'rad', "camera: standard deviation of the line's "
       'measured heading (compass and camera), for the along-track estimate', high=1.0,
       positive=True, default=0.005),
    _d('master.along_track_s0_std', 'm', 'camera: standard deviation of the start arc length '
       '(reference.s0) against where the platform really is', high=100.0, positive=True,
       default=0.05),
    _b('master.plan_crossings', 'a path on /plan may cross itself (a figure-eight); false: '
       'such a path is refused', default=False),
    _d('master.plan_blend', 's', 'a path on /plan takes over from the old one over this long '
       '(smoothly: no jump in the commands)', low=0.0, high=3600.0, default=2.0),
    _s('master.cmd_vel', 'geometry_msgs/TwistStamped on /cmd_vel, body frame, for a base that '
       "turns a twist into wheel speeds: none (off), the law's alpha of eq 12 (alpha), or the "
       'velocity its voltages reach over the period on the model, eq 9 (reached)',
       ('off', 'alpha', 'reached'), default='off'),
    _s('master.curvature_source', "camera: the reference's curvature fed forward: the path's at "
       "the along-track estimate (path), the camera's measurement of the line's (camera), or "
       'the two weighted by their variances (fused)', ('path', 'camera', 'fused'), default='path'),
    _d('master.camera_curvature_std', '1/m', "camera: standard deviation of the camera's "
       'curvature measurement (for fused)', high=1e3, positive=True, default=0.07),
    _d('master.brake_gain', '1', 'controlled stop: share of the speed taken off each period '
       'near rest (1: deadbeat; below 0.62 stays stable with 2 periods of unknown latency)',
       high=1.0, positive=True, default=0.5),
    _i('master.latency_periods', '1', 'camera: sensor latency to compensate, in periods (0: '
       'none); it predicts the platform that far on by the model and the voltages sent', 0, 100,
       default=0),
), error_source=(LAUNCH,)) + _read_by((MASTER_NODE,), (
    _b('master.managed', 'a lifecycle node that drives only once configured and activated, '
       'and makes the controlled stop when deactivated (omp-launch drives it); false: active '
       'from the start', default=False),
))
RUN = _read_by((), (
    _i('run.seed', '1', 'seed of every noise source', 0, 2**31 - 1, default=1),
    _s('run.mode',
       'lockstep: deterministic, as fast as possible; realtime: paced to the wall clock',
       ('lockstep', 'realtime'), default='lockstep'),
    _d('run.rate', '1', 'realtime mode: simulated seconds per wall second',
       high=1000.0, positive=True, default=1.0),
    _d('run.clock_start', 's', 'sim time of t = 0 (ROS time 0 means unset)',
       high=1e6, positive=True, default=1.0),
    _d('run.clock_period', 's', 'realtime: sim time between /clock messages (a multiple of '
       "plant.dt, at most any timer's period)", high=1.0, positive=True, default=0.005),
    _b('run.autostart', 'plant_sim starts at once; false: it waits for its ~/start service',
       default=True),
    _d('run.resend_timeout', 's', 'lockstep: wall time before plant_sim sends a frame again',
       high=60.0, positive=True, default=0.5),
    _i('run.silent_periods', '1', 'omp-launch: a node that publishes nothing for more than '
       'this many periods of sim time fails the run', 1, 10**6, default=5),
    _d('run.connect_timeout', 's', 'omp-launch: wall time the start waits for the whole graph '
       "(every node, here and on the other machines, connected, the master active, the plant's "
       'start answered) before the run fails, naming what is missing', high=3600.0,
       positive=True, default=60.0),
    _d('run.clock_timeout', 's', 'omp-launch: wall time /clock may stand still once the plant '
       'is started (its first frame or the next) before the run fails, naming the nodes gone '
       'from the graph; longer than any link outage the run is to ride out', high=3600.0,
       positive=True, default=30.0),
    _i('run.markers_every', '1', 'plant_sim publishes /markers (the 3D view) with every this '
       'many-th frame (0: never; 1: every frame): by default every 0.3 s at 75 ms, in which the '
       "paper's platform moves 4 mm; each array cost the graph about 0.7 ms of CPU", 0, 10**6,
       default=4),
), seed=(MASTER_NODE, PLANT_NODE, COMPASS_NODE, SIM),
   mode=(MASTER_NODE, PLANT_NODE, SERVO_NODE, LAUNCH), rate=(MASTER_NODE, PLANT_NODE, LAUNCH),
   clock_start=(MASTER_NODE, PLANT_NODE, LAUNCH, SIM), clock_period=(PLANT_NODE,),
   autostart=(PLANT_NODE,), resend_timeout=(PLANT_NODE,), silent_periods=(LAUNCH,),
   connect_timeout=(LAUNCH,), clock_timeout=(LAUNCH,),
   markers_every=(PLANT_NODE,))

BAG = _read_by((RECORDER_NODE,), (
    Spec('bag.folder', 'string', '', 'bag folder to create: given per run (omp-launch names one '
         'in the run folder), so it has no default'),
    _i('bag.chunk_size', 'B', 'MCAP chunk size', 1024, 64 * 1024 * 1024, default=262144),
    _d('bag.flush_period', 's', 'wall time between flushes: what a killed recorder can lose',
       high=60.0, positive=True, default=0.5),
    _d('bag.discovery_period', 's', 'wall time between looks for new topics: a recorded '
       "graph's plant starts once every topic is recorded, so each look the start waits for "
       'costs it this much (at 0.2 s, half a second of a 1 s lockstep run)',
       high=60.0, positive=True, default=0.05),
    _s('bag.compression', "MCAP chunk compression (rosbag2's storage presets: zstd, lz4)",
       ('none', 'lz4', 'zstd'), default='zstd'),
    _i('bag.max_size', 'B', "split to a new file once one holds this much (rosbag2's "
       'max_bagfile_size; 0: never)', 0, 2**62, default=0),
    _d('bag.max_duration', 's', 'split to a new file once one spans this much recorded time '
       "(rosbag2's max_bagfile_duration; 0: never)", low=0.0, high=1e9, default=0.0),
    _i('bag.min_free', 'B', 'stop recording (the bag finalised) when the disk has less free '
       'space than this', 0, 2**62, default=104857600),
))

TRACK = _read_by((PLANT_NODE, SIM), (
    _d('track.dash_length', 'm', 'the line on the floor is dashes this long (0: a solid line)',
       low=0.0, high=100.0, default=0.0),
    _d('track.gap_length', 'm', 'between the dashes, gaps this long', low=0.0, high=100.0,
       default=0.0),
    _d('track.section_width', 'm', 'every other section of the line is tape this wide '
       '(0: one width, camera.line_width)', low=0.0, high=1.0, default=0.0),
    _d('track.section_length', 'm', 'length of those sections along the track', low=0.0,
       high=100.0, default=0.0),
    _d('track.branch_at', 'm', 'arc length where a straight spur leaves the track (a junction)',
       low=0.0, high=1e4, default=0.0),
    _d('track.branch_angle', 'rad', "the spur's heading from the track's (+: to the left)",
       low=-math.pi, high=math.pi, default=0.0),
    _d('track.branch_length', 'm', "the spur's length (0: no spur)", low=0.0, high=100.0,
       default=0.0),
    _d('track.texture_level', 'grey', "standard deviation of the floor's texture (0: a plain "
       'floor)', low=0.0, high=128.0, default=0.0),
    _d('track.texture_scale', 'm', "grain of the floor's texture", high=1.0, positive=True,
       default=0.005),
))
GRAPH = (CAMERA + TRACK + LINE_DETECTOR + COMPASS + MAGNETOMETER + IMU + ENCODER + SENSORS + SERVO
         + MASTER + RUN)

ALL = CORE + GRAPH + WHEEL + BAG  # every parameter but the path type's keys
_BY_NAME = {s.name: s for s in ALL} | ALL_PATH_KEYS


#: the sections of the table: the first part of its dotted names ('servo', 'master', ...)
SECTIONS = frozenset(name.split('.')[0] for name in _BY_NAME if '.' in name)


def check_known(names) -> None:
    """
    Raise ConfigError naming the first of ``names`` in SECTIONS that the table has not.

    A node's parameters (its parameters files' and ``-p``'s): a name of the table, a law's
    own (built in or registered) or an old name is known, whichever node reads it; a name
    outside the sections (ROS's own: use_sim_time, qos_overrides.*; one without a dot, a
    driver's ``controller``) is not the table's to refuse.
    """
    for name in names:
        if '.' not in name or name.split('.')[0] not in SECTIONS or name in _BY_NAME:
            continue
        if law_parameter(name) is None and name not in old_names() and name not in {
                s.name for s in registered_parameters()}:
            raise ConfigError(name, 'unknown parameter')


def spec_of(name: str) -> Spec:
    """Return the spec of parameter ``name``."""
    return _BY_NAME[name]


def default_of(name: str):
    """Return the default of parameter ``name`` (for a dataclass that mirrors a section)."""
    return spec_of(name).default
