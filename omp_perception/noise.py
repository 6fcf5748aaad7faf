"""
Sensor noise as a pure function of the reading's stamp.

Every noise draw of a sensor stream comes from ``rng_for(seed, stream, stamp)`` (or, for the
camera's pixels, OpenCV's generator seeded with ``seed_for(...)``): a frame sent twice is the
same frame, and a node needs nothing but the message to draw the noise of its reading, so the
graph and the offline components draw the same numbers.
"""

from __future__ import annotations

import numpy as np

CAMERA_STREAM, COMPASS_STREAM = 1, 2  # noise stream ids


def rng_for(seed: int, stream: int, stamp: int) -> np.random.Generator:
    """Return the noise generator of one sensor stream for the reading stamped ``stamp`` [ns]."""
    return np.random.default_rng((seed, stream, stamp))


def seed_for(seed: int, stream: int, stamp: int) -> int:
    """Return a 31-bit seed for one sensor stream and stamp (for OpenCV's generator)."""
    return int(np.random.SeedSequence((seed, stream, stamp)).generate_state(1)[0] & 0x7FFFFFFF)
