"""Checks shared by every configuration entry point; each raises ConfigError naming the field."""

from __future__ import annotations

import math

import numpy as np
from omp_control.errors import ConfigError


def finite_number(field: str, value) -> float:
    """Return a finite real number (bool rejected), or a ConfigError naming ``field``."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
            or not math.isfinite(value):
        raise ConfigError(field, f'must be a finite number, got {value!r}')
    return float(value)


def positive(field: str, value) -> float:
    """Return a finite number > 0."""
    if finite_number(field, value) <= 0.0:
        raise ConfigError(field, f'must be a finite number > 0, got {value!r}')
    return float(value)


def non_negative(field: str, value) -> float:
    """Return a finite number >= 0."""
    if finite_number(field, value) < 0.0:
        raise ConfigError(field, f'must be a finite number >= 0, got {value!r}')
    return float(value)


def vector(field: str, value, n: int) -> tuple[float, ...]:
    """Return a list of n finite numbers."""
    if not isinstance(value, (list, tuple, np.ndarray)) or len(value) != n:
        raise ConfigError(field, f'must be a list of {n} numbers, got {value!r}')
    return tuple(finite_number(field, v) for v in value)


def choice(field: str, value, options) -> str:
    """One of a fixed set of strings."""
    if value not in options:
        raise ConfigError(field, f"must be one of {', '.join(options)}, got {value!r}")
    return value
