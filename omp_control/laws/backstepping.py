"""
``backstepping``: the paper's law, eq 20 with the gains K1, K2 of Table 1 (the default).

The law itself is omp_control.controller.BacksteppingController.
"""

from __future__ import annotations

from omp_control.controller import BacksteppingController
from omp_control.model import PlatformParams

#: the gains a tuning may change (omp_studies.tuning)
TUNABLE = ('controller.K1', 'controller.K2')


def make(platform: PlatformParams, params: dict) -> BacksteppingController:
    """Return eq 20 with controller.K1 and controller.K2 [1/s]."""
    return BacksteppingController(platform, params['controller.K1'], params['controller.K2'])
