"""
Configuration: ROS 2 parameters files read into a validated ``SimConfig`` or ``ControlConfig``.

The file's ``/**: ros__parameters:`` mapping holds parameters of omp_control.parameters
(sections platform, controller, path, reference, plant, initial, simulation, and for the
sensor-level components and the node graph camera, line_detector, compass, magnetometer,
encoder, servo, master, run); each it leaves out takes the table's default (the paper's).
Several files may be given; later ones override earlier ones, as repeated ``--params-file``
options do in ROS. Every error is a ConfigError naming the dotted parameter (``platform.m``)
at fault. ``ControlConfig`` is the controller's side (the master's), ``PlantConfig`` the
simulator's (plant_sim's: the plant, the initial state, the duration), ``SimConfig`` both.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from pathlib import Path
from typing import Sequence

import numpy as np
from omp_control.controller import gain_matrix
from omp_control.errors import ConfigError
from omp_control.laws import make_law
from omp_control.model import PlatformParams, scaled_plant
from omp_control.parameters import (
    ALL, MASTER_NODE, PLANT_NODE, read_by, ros_parameters, validate)
from omp_control.parameters_file import ParametersLoader, read_yaml
from omp_control.paths import PATH_TYPES, ReferencePath
import yaml

PATH_SECTION = 'path.'  # the reference path's parameters: path.type and that type's keys
# [B] memory a run's trajectory takes a period: 27 float64 columns, held about four times over
# (the rows as recorded, the columns, the CSV being written, the summary's slices)
BYTES_PER_PERIOD = 27 * 8 * 4
MAX_RUN_BYTES = 4 * 2**30  # [B] the largest trajectory a run may hold (4 GiB)


@dataclass(frozen=True)
class ModelConfig:
    """
    What the controller and the plant share, validated (``params``: the flat parameters read).

    The platform model, the control period, the path, the plant step and the supply's limit.
    """

    params: dict
    platform: PlatformParams  # the controller's model (Table 1)
    period: float  # [s] control period (zero-order hold)
    path: ReferencePath
    dt: float  # [s] plant integration step (and the controller model's prediction)
    u_max: float  # [V] motor voltage limit

    @property
    def substeps(self) -> int:
        """Plant steps per control period."""
        return round(self.period / self.dt)


@dataclass(frozen=True)
class ControlConfig(ModelConfig):
    """The controller's side: what the master reads, besides the model the gains and reference."""

    K1: np.ndarray  # [1/s] 3x3 symmetric positive definite
    K2: np.ndarray  # [1/s] 3x3 symmetric positive definite
    v_R: float  # [m/s] reference speed
    s0: float  # [m] reference arc length at t = 0


@dataclass(frozen=True)
class PlantConfig(ModelConfig):
    """The simulator's side: what plant_sim reads, the true platform, its start, the duration."""

    plant_platform: PlatformParams  # the plant's: the model with plant.scale_* applied
    pose0: tuple[float, float, float]  # [m, m, rad] initial posture x1(0)
    velocity0: tuple[float, float, float]  # [m/s, m/s, rad/s] initial velocity x2(0)
    duration: float  # [s]

    @property
    def periods(self) -> int:
        """Control periods of a run: t = 0, period, ... up to the duration, both ends included."""
        return int(np.floor(self.duration / self.period + 1e-9)) + 1


@dataclass(frozen=True)
class SimConfig(ControlConfig, PlantConfig):
    """Everything one closed-loop run needs: the controller's side and the simulator's."""

    def with_overrides(self, duration: float | None = None,
                       period: float | None = None) -> 'SimConfig':
        """
        Return a copy with the simulated duration and/or control period replaced.

        The new values pass the parameter table as a file's would (range, a whole number of
        plant steps, the run's size).
        """
        changes = {name: value for name, value in (('simulation.duration', duration),
                                                   ('controller.period', period))
                   if value is not None}
        return config_from_parameters({**self.params, **changes})


def read_parameters(paths: str | Path | Sequence[str | Path]) -> dict:
    """
    Return the merged flat parameters of one or more parameters files (later files win).

    A file with a ``path`` section replaces the path of the files before it as a whole: its
    path.type may be another, whose keys the earlier path's would not fit.
    """
    merged = {}
    for path in [paths] if isinstance(paths, (str, Path)) else paths:
        flat = ros_parameters(read_yaml(path, 'config', ParametersLoader))
        if any(name.startswith(PATH_SECTION) for name in flat):
            merged = {
                name: value for name, value in merged.items() if not name.startswith(PATH_SECTION)}
        merged.update(flat)
    return merged


def write_parameters(path: str | Path, flat: dict, header: str = '') -> None:
    """
    Write a ROS 2 parameters file setting these dotted names for every node ('/**').

    ``header``: comment lines to open it with (each written with a leading '# ').
    """
    nested: dict = {}
    for name, value in flat.items():
        *sections, key = name.split('.')
        level = nested
        for section in sections:
            level = level.setdefault(section, {})
        level[key] = value
    comments = ''.join(f'# {line}'.rstrip() + '\n' for line in header.splitlines())
    Path(path).write_text(
        comments + yaml.safe_dump({'/**': {'ros__parameters': nested}}, sort_keys=False,
                                  default_flow_style=None),
        encoding='utf-8')


def load_config(paths: str | Path | Sequence[str | Path]) -> SimConfig:
    """Read and validate one or more parameters files."""
    return config_from_parameters(read_parameters(paths))


def control_config(flat: dict) -> ControlConfig:
    """Validate the master's parameters (read_by(MASTER_NODE): no plant, no simulation)."""
    p = validate(_without_clock(flat), read_by(MASTER_NODE))
    return ControlConfig(**_model_side(p), **_control_side(p))


def plant_config(flat: dict) -> PlantConfig:
    """Validate plant_sim's parameters (read_by(PLANT_NODE): no gains, no reference)."""
    p = validate(_without_clock(flat), read_by(PLANT_NODE))
    return PlantConfig(**_model_side(p), **_plant_side(p))


def config_from_parameters(flat: dict) -> SimConfig:
    """
    Validate flat parameters (names as in omp_control.parameters) into a SimConfig.

    Each parameter left out takes its default; ``params`` holds them all (and the chosen law's
    own), but for those given per node or per run (wheel, bag.folder), checked when present.
    """
    p = validate(_without_clock(flat), [s for s in ALL if s.default is not None],
                 [s for s in ALL if s.default is None])
    return SimConfig(**_model_side(p), **_control_side(p), **_plant_side(p))


def _without_clock(flat: dict) -> dict:
    """Return the parameters but use_sim_time (every node's, ROS's own)."""
    return {k: v for k, v in flat.items() if k != 'use_sim_time'}


def _model_side(p: dict) -> dict:
    """Return the ModelConfig fields of validated parameters."""
    dt, period = p['plant.dt'], p['controller.period']
    check_period(period, dt)
    return {'params': p, 'platform': _platform(p), 'period': period, 'path': build_path(p),
            'dt': dt, 'u_max': p['plant.u_max']}


def _control_side(p: dict) -> dict:
    """Return the fields ControlConfig adds (the law built once: known, its gains valid)."""
    K1 = gain_matrix(p['controller.K1'], 'controller.K1')
    K2 = gain_matrix(p['controller.K2'], 'controller.K2')
    make_law(_platform(p), p)
    return {'K1': K1, 'K2': K2, 'v_R': p['reference.v_R'], 's0': p['reference.s0']}


def _plant_side(p: dict) -> dict:
    """Return the fields PlantConfig adds; the run must fit in memory."""
    platform = _platform(p)
    check_size(p['simulation.duration'], p['controller.period'])
    return {'plant_platform': scaled_plant(platform, p),  # the model's times plant.scale_*
            'pose0': tuple(p['initial.pose']), 'velocity0': tuple(p['initial.velocity']),
            'duration': p['simulation.duration']}


def _platform(p: dict) -> PlatformParams:
    return _prefixed('platform.', lambda: PlatformParams(**_section(p, 'platform')))


def build_path(p: dict) -> ReferencePath:
    """
    Return the reference path of validated parameters (path.type and that type's keys).

    The last one built again for the same parameters (a path does not change): a run's
    configuration, its summary and its stops ask for one path, and it remembers what it
    found (omp_control.paths.closest_along).
    """
    global _LAST_PATH
    args = {k: v for k, v in _section(p, 'path').items() if k != 'type'}
    key = repr((p['path.type'], sorted(args.items())))  # floats' repr: their exact value
    if _LAST_PATH is None or _LAST_PATH[0] != key:
        _LAST_PATH = key, _prefixed('path.', lambda: PATH_TYPES[p['path.type']](**args))
    return _LAST_PATH[1]


#: build_path's last path and the key of its parameters
_LAST_PATH: tuple[str, ReferencePath] | None = None


def check_size(duration: float, period: float) -> None:
    """Refuse a run whose trajectory would not fit in MAX_RUN_BYTES of memory."""
    periods = math.floor(duration / period + 1e-9) + 1
    size = periods * BYTES_PER_PERIOD
    if size > MAX_RUN_BYTES:
        raise ConfigError(
            'simulation.duration',
            f'{duration:g} s at {period:g} s a period is {periods} periods, a trajectory of '
            f'about {size / 2**30:.3g} GiB in memory (at most {MAX_RUN_BYTES / 2**30:g} GiB): '
            'shorten the run or lengthen controller.period')


def check_period(period: float, dt: float) -> None:
    n = round(period / dt)
    if n < 1 or abs(n * dt - period) > 1e-9 * period:
        raise ConfigError(
            'controller.period', f'must be a whole multiple of plant.dt = {dt} s, got {period} s')


def _section(p: dict, name: str) -> dict:
    prefix = name + '.'
    return {k[len(prefix):]: v for k, v in p.items() if k.startswith(prefix)}


def _prefixed(prefix: str, build):
    """Run ``build`` and put ``prefix`` in front of the field of any ConfigError it raises."""
    try:
        return build()
    except ConfigError as err:
        raise ConfigError(
            err.field if err.field.startswith(prefix) else prefix + err.field, err.message
        ) from None
