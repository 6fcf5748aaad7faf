"""
Where control laws are found: the built-in ones by module, the others by entry point.

A law is a module (or any object's module) with a factory ``make(platform, params)``; the
built-in ones are the modules of omp_control.laws, the others are registered under the
entry-point group ENTRY_POINTS by the package that holds them. Besides its factory, a law's
module may name

* ``PARAMETERS``: the law's own parameters, omp_control.parameters.Spec each (names under
  ``controller.<law>.``, as omp_control.parameters.own_spec makes them, with a unit, a range
  and a default), taken and checked like the table's whenever the law is chosen, and
  declared by the nodes that run it; while another law is chosen they may stay in a
  parameters file (checked when present);
* ``TUNABLE``: the names of the gains a tuning may change (omp_studies.tuning).

Modules are imported by name only when a law is asked for, so that choosing one law loads
nothing of the others (mpc's solver, say). What only some laws and tools need (OSQP, numba,
Dask, matplotlib) is the optional extra ``studies`` (setup.py): without it, such a law or tool
is refused with MissingExtra, a ConfigError whose one line says what to install.
"""

from __future__ import annotations

from functools import lru_cache
from importlib import import_module
import sys
from types import ModuleType
from typing import Callable

from omp_control.errors import ConfigError

ENTRY_POINTS = 'omp_backstepping.laws'
LAW = 'controller.law'  # the parameter that picks the law
INSTALL_EXTRA = "pip install 'omp_backstepping[studies]'"  # what brings the optional extra
#: the built-in laws: name -> the module whose ``make(platform, params)`` builds it
BUILT_IN = {name: f'omp_control.laws.{name}' for name in (
    'backstepping', 'computed_torque', 'sliding_mode', 'kinematic_p', 'mpc', 'mppi')}


class MissingExtra(ConfigError):
    """``field`` asks for what ``needs`` says, of the extra [studies], which is not installed."""

    def __init__(self, field: str, needs: str):
        super().__init__(field, f'{needs}: {INSTALL_EXTRA}')


@lru_cache(maxsize=8)
def _registered(search_path: tuple[str, ...]) -> tuple:
    """Return the laws' entry points on ``search_path`` (sys.path: scanned once for each)."""
    # imported here: a node that picks no law (a servo, the compass) never pays for it
    from importlib.metadata import entry_points
    return tuple(entry_points(group=ENTRY_POINTS))


def _entry_points() -> tuple:
    return _registered(tuple(sys.path))


def available() -> list[str]:
    """Return the names of every law: the built-in ones and those registered as entry points."""
    return sorted(set(BUILT_IN) | {ep.name for ep in _entry_points()})


def find(name: str) -> tuple[Callable, ModuleType]:
    """Return the factory of the law ``name`` and its module (ConfigError if there is none)."""
    if name in BUILT_IN:
        module = import_module(BUILT_IN[name])
        return module.make, module
    found = [ep for ep in _entry_points() if ep.name == name]
    if not found:
        raise ConfigError(LAW, f'no law {name!r} (known: {", ".join(available())})')
    factory = found[0].load()
    return factory, import_module(factory.__module__)


def own_parameters(name: str) -> tuple:
    """Return the Specs of the law ``name``'s own parameters (its module's PARAMETERS)."""
    return tuple(getattr(find(name)[1], 'PARAMETERS', ()))


def registered_parameters() -> tuple:
    """Return the own parameters of every law registered by entry point (see above)."""
    return tuple(spec for name in available() if name not in BUILT_IN
                 for spec in own_parameters(name))


def tunable(name: str) -> tuple[str, ...]:
    """Return the parameters a tuning of law ``name`` may change: its module's ``TUNABLE``."""
    return tuple(getattr(find(name)[1], 'TUNABLE', ()))
