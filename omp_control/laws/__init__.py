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

All gains are diagonals, per axis x, y, theta: backstepping's K1, K2 are the table's
(controller.K1, controller.K2), each other law's are its own parameters, controller.<law>.*
(its module's PARAMETERS, with their defaults and ranges). A law of one's
own is one class with ``compute`` and a factory ``make(platform, params)`` (the model's
PlatformParams and the flat parameter table) in one file, shaped like the modules here
(omp_control.laws.common has their helpers), and registered under the entry-point group
ENTRY_POINTS in its package's metadata, e.g. in setup.py::

    entry_points={'omp_backstepping.laws': ['my_law = my_package.my_law:make']}

and selected by ``controller.law: my_law``. Its module may name its own parameters
(``PARAMETERS``) and the gains a tuning may change (``TUNABLE``): omp_control.registry,
which finds every law, says how.
"""

from __future__ import annotations

from typing import Protocol, Sequence

from omp_control.controller import ControlStep
from omp_control.model import PlatformParams
from omp_control.registry import available, BUILT_IN, ENTRY_POINTS, find, tunable

__all__ = ['available', 'BUILT_IN', 'ControlLaw', 'ENTRY_POINTS', 'make_law', 'tunable']


class ControlLaw(Protocol):
    """What the master and the simulators call, once a control period."""

    def compute(self, x1: Sequence[float], x2: Sequence[float], x_r: Sequence[float],
                x_r_dot: Sequence[float], x_r_ddot: Sequence[float]) -> ControlStep:
        """Return the law's step for posture x1, velocity x2 and the reference."""


def make_law(platform: PlatformParams, params: dict) -> ControlLaw:
    """Return the law ``controller.law`` names, its gains from the table (ConfigError if bad)."""
    return find(params['controller.law'])[0](platform, params)
