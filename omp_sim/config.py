"""Simulation configuration: a YAML file read into a validated ``SimConfig``.

Sections and keys (units in brackets; * marks a required key):

    platform:   L* [m], r* [m], m* [kg], I* [kg m^2], delta* [N/V], beta* [N s/m],
                b_row3 ("eq7" | "eq9b", default eq7)
    controller: K1*, K2* (3 numbers = diagonal, or a 3x3 matrix) [1/s], period* [s]
    path:       type* (circle | line | sinusoid | figure_eight | waypoints) and that type's
                keys (see omp_control.paths)
    reference:  v_R* [m/s], s0 [m] (default 0)
    plant:      dt* [s], u_max* [V]
    initial:    pose* [x m, y m, theta rad], velocity [m/s, m/s, rad/s] (default at rest)
    simulation: duration* [s]

Every error is a ConfigError naming the dotted field (``platform.m``) at fault.
"""

from __future__ import annotations

import inspect
from dataclasses import dataclass
from pathlib import Path as FsPath

import numpy as np
import yaml

from omp_control.controller import gain_matrix
from omp_control.errors import ConfigError
from omp_control.model import PlatformParams
from omp_control.paths import PATH_TYPES, Path
from omp_control.validation import finite, positive, vector

_SCHEMA: dict[str, dict[str, bool]] = {  # section -> key -> required
    "platform": {"L": True, "r": True, "m": True, "I": True, "delta": True, "beta": True, "b_row3": False},
    "controller": {"K1": True, "K2": True, "period": True},
    "path": {"type": True},  # plus the keys of the chosen type
    "reference": {"v_R": True, "s0": False},
    "plant": {"dt": True, "u_max": True},
    "initial": {"pose": True, "velocity": False},
    "simulation": {"duration": True},
}


@dataclass(frozen=True)
class SimConfig:
    """Everything one closed-loop run needs, validated."""

    platform: PlatformParams
    K1: np.ndarray  # [1/s] 3x3 symmetric positive definite
    K2: np.ndarray  # [1/s] 3x3 symmetric positive definite
    period: float  # [s] control period (zero-order hold)
    path: Path
    v_R: float  # [m/s] reference speed
    s0: float  # [m] reference arc length at t = 0
    dt: float  # [s] plant integration step
    u_max: float  # [V] motor voltage limit
    pose0: tuple[float, float, float]  # [m, m, rad] initial posture x1(0)
    velocity0: tuple[float, float, float]  # [m/s, m/s, rad/s] initial velocity x2(0)
    duration: float  # [s]

    def with_overrides(self, duration: float | None = None, period: float | None = None) -> "SimConfig":
        """A copy with the simulated duration and/or control period replaced (validated)."""
        fields = dict(self.__dict__)
        if duration is not None:
            fields["duration"] = positive("simulation.duration", duration)
        if period is not None:
            fields["period"] = positive("controller.period", period)
        _check_period(fields["period"], fields["dt"], "controller.period")
        return SimConfig(**fields)

    @property
    def substeps(self) -> int:
        """Plant steps per control period."""
        return round(self.period / self.dt)


def load_config(path: str | FsPath) -> SimConfig:
    """Read and validate a YAML configuration file."""
    try:
        text = FsPath(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        raise ConfigError("config", f"cannot read {path}: {getattr(err, 'strerror', None) or err}") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise ConfigError("config", f"{path} is not valid YAML: {str(err).splitlines()[0]}") from None
    return config_from_dict(data)


def config_from_dict(data) -> SimConfig:
    """Validate a configuration already parsed into dicts and lists."""
    if not isinstance(data, dict):
        raise ConfigError("config", "must be a mapping of sections")
    _reject_unknown("", data, _SCHEMA)
    sec = {name: _section(data, name) for name in _SCHEMA}
    path_keys = _path_keys(sec["path"])
    for name, keys in _SCHEMA.items():
        allowed = path_keys if name == "path" else keys
        _reject_unknown(f"{name}.", sec[name], allowed)
        for key, required in keys.items():
            if required and sec[name].get(key) is None:
                raise ConfigError(f"{name}.{key}", "missing value")

    platform = _prefixed("platform.", lambda: PlatformParams(**sec["platform"]))
    K1 = _prefixed("controller.", lambda: gain_matrix(sec["controller"]["K1"], "K1"))
    K2 = _prefixed("controller.", lambda: gain_matrix(sec["controller"]["K2"], "K2"))
    path_args = {k: v for k, v in sec["path"].items() if k != "type"}
    path = _prefixed("path.", lambda: PATH_TYPES[sec["path"]["type"]](**path_args))
    dt = positive("plant.dt", sec["plant"]["dt"])
    period = positive("controller.period", sec["controller"]["period"])
    _check_period(period, dt, "controller.period")
    return SimConfig(
        platform=platform,
        K1=K1,
        K2=K2,
        period=period,
        path=path,
        v_R=positive("reference.v_R", sec["reference"]["v_R"]),
        s0=finite("reference.s0", sec["reference"].get("s0", 0.0)),
        dt=dt,
        u_max=positive("plant.u_max", sec["plant"]["u_max"]),
        pose0=vector("initial.pose", sec["initial"]["pose"], 3),
        velocity0=vector("initial.velocity", sec["initial"].get("velocity", [0.0, 0.0, 0.0]), 3),
        duration=positive("simulation.duration", sec["simulation"]["duration"]),
    )


def _check_period(period: float, dt: float, field: str) -> None:
    n = round(period / dt)
    if n < 1 or abs(n * dt - period) > 1e-9 * period:
        raise ConfigError(field, f"must be a whole multiple of plant.dt = {dt} s, got {period} s")


def _section(data: dict, name: str) -> dict:
    value = data.get(name)
    if value is None:
        raise ConfigError(name, "missing section")
    if not isinstance(value, dict):
        raise ConfigError(name, "must be a mapping")
    return value


def _reject_unknown(prefix: str, mapping: dict, allowed) -> None:
    for key in mapping:
        if key not in allowed:
            raise ConfigError(f"{prefix}{key}", f"unknown key (expected one of: {', '.join(allowed)})")


def _path_keys(section: dict) -> list[str]:
    kind = section.get("type")
    if kind is None:
        raise ConfigError("path.type", "missing value")
    if kind not in PATH_TYPES:
        raise ConfigError("path.type", f"unknown path type {kind!r} (expected one of: {', '.join(PATH_TYPES)})")
    return ["type", *inspect.signature(PATH_TYPES[kind]).parameters]


def _prefixed(prefix: str, build):
    """Run ``build`` and put ``prefix`` in front of the field of any ConfigError it raises."""
    try:
        return build()
    except ConfigError as err:
        raise ConfigError(prefix + err.field, err.message) from None
