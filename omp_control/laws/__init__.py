"""
Control laws: the paper's backstepping and the laws people would pick instead, one interface.

Every law maps the posture x1 [m, m, rad], the velocity x2 [m/s, m/s, rad/s] and the
reference x_r with its first two time derivatives to a ControlStep (omp_control.controller):
the motor voltages u [V] before saturation, the posture error e_p, the law's velocity error
``e_b`` [m/s, m/s, rad/s], the velocity ``alpha`` it asks for (what a servo in velocity mode
tracks), and V1 = |e_p|^2 / 2, V2 = V1 + |e_b|^2 / 2 (for backstepping the Lyapunov functions
of eqs 14 and 16; for the others a measure of the errors). ``controller.law`` picks one, each
a module of this package with its equations and source:

* ``backstepping``: eq 20 with K1, K2 (the default, Table 1);
* ``computed_torque``: feedback linearisation of eq 9 with PD on e_p;
* ``sliding_mode``: a sliding surface on e_p with a boundary layer;
* ``kinematic_p``: feed-forward of the reference velocity plus P on the posture (WPILib's
  HolonomicDriveController);
* ``mpc``: linear MPC on the model linearised along the reference, solved with OSQP;
* ``mppi``: sampling-based MPC in the manner of Nav2's MPPI.

All gains are diagonals, per axis x, y, theta, taken from the parameter table. A law of one's
own is one class with ``compute`` and a factory ``make(platform, params)`` (the model's
PlatformParams and the flat parameter table) in one file, shaped like the modules here
(omp_control.laws.common has their helpers), and registered under the entry-point group
ENTRY_POINTS in its package's metadata, e.g. in setup.py::

    entry_points={'omp_backstepping.laws': ['my_law = my_package.my_law:make']}

and selected by ``controller.law: my_law``. A module-level ``TUNABLE``, the names of the
gains that a tuning may change, lets omp-tune tune it like the others. A law's module is
imported only when it is chosen (mpc's solver is not loaded by a run of another law).
"""

from __future__ import annotations

from importlib import import_module
from importlib.metadata import entry_points
from typing import Protocol, Sequence

from omp_control.controller import ControlStep
from omp_control.errors import ConfigError
from omp_control.model import PlatformParams

ENTRY_POINTS = 'omp_backstepping.laws'
#: the built-in laws: name -> the module whose ``make(platform, params)`` builds it
BUILT_IN = {name: f'omp_control.laws.{name}' for name in (
    'backstepping', 'computed_torque', 'sliding_mode', 'kinematic_p', 'mpc', 'mppi')}


class ControlLaw(Protocol):
    """What the master and the simulators call, once a control period."""

    def compute(self, x1: Sequence[float], x2: Sequence[float], x_r: Sequence[float],
                x_r_dot: Sequence[float], x_r_ddot: Sequence[float]) -> ControlStep:
        """Return the law's step for posture x1, velocity x2 and the reference."""


def available() -> list[str]:
    """Return the names of every law: the built-in ones and those registered as entry points."""
    return sorted(set(BUILT_IN) | {ep.name for ep in entry_points(group=ENTRY_POINTS)})


def _factory(name: str):
    """Return the factory of the law ``name`` and its module (ConfigError if there is none)."""
    if name in BUILT_IN:
        module = import_module(BUILT_IN[name])
        return module.make, module
    found = [ep for ep in entry_points(group=ENTRY_POINTS) if ep.name == name]
    if not found:
        raise ConfigError('controller.law', f'no law {name!r} (known: {", ".join(available())})')
    factory = found[0].load()
    return factory, import_module(factory.__module__)


def make_law(platform: PlatformParams, params: dict) -> ControlLaw:
    """Return the law ``controller.law`` names, its gains from the table (ConfigError if bad)."""
    return _factory(params['controller.law'])[0](platform, params)


def tunable(name: str) -> tuple[str, ...]:
    """Return the parameters a tuning of law ``name`` may change: its module's ``TUNABLE``."""
    return tuple(getattr(_factory(name)[1], 'TUNABLE', ()))
