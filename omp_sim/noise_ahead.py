"""
A run's sensor noise drawn ahead of its loop, in a process of its own.

The noise of a reading is a function of its stamp (omp_perception.noise), and the stamps of
a run's periods are known before it runs (omp_sim.plant.stamp_at): a worker process draws each
period's camera pixel noise (omp_sim.sensors.pixel_noise: OpenCV's generator seeded by the
stamp) and compass noise (omp_perception.compass.heading_noise), in the order of the periods,
into a ring of SLOTS periods (fewer for frames too large for RING_BYTES) in memory shared
with the loop, which only adds them: the same numbers, the same frames, without the draws
(the seeding and the normals, a seventh of the paper's camera loop) on the loop's core.

``NoiseAhead.take(stamp)`` hands the loop the next period's noise once the worker has drawn
it, if that is the stamp's (else None: the loop draws its own, as without a worker); the
slots used go back to the worker half the ring at a time. The worker is forked (Linux's start
method; without it, none) and ends with ``stop``, or with the command however it ends
(omp_control.parent_death); an error in it is raised by the take that waits for it, as is
its end before it was done.
"""

from __future__ import annotations

import mmap
import multiprocessing
import os
import time
import traceback
from typing import NamedTuple

import numpy as np
from omp_control.config import SimConfig
from omp_control.parent_death import held_signals, worker_start
from omp_perception.camera import CameraParams
from omp_perception.compass import CompassParams, heading_noise
from omp_perception.noise import CAMERA_STREAM, COMPASS_STREAM, rng_for, seed_for
from omp_sim.plant import clock_start, stamp_at
from omp_sim.sensors import pixel_noise

SLOTS = 32  # [periods] the ring: how far the worker may draw ahead of the loop
RING_BYTES = 64 << 20  # [B] the most the ring's frames take (2 at least): 32 of 1 Mpx
#: [s] wall: how long the worker sleeps while the ring is full: it looks for free slots
#: rather than wait on them, since the loop's handing them back would wake it and so give it
#: the loop's core (every time, on a busy machine)
NAP = 0.004
POLL = 0.1  # [s] wall: how often a take waiting for the worker looks whether it is still there


class Drawn(NamedTuple):
    """One period's noise: the camera's pixels [grey] (float32) and the compass's [deg]."""

    camera: np.ndarray | None  # None: no pixel noise (camera.noise_std 0)
    compass: float | None  # None: no compass noise (compass.noise_std 0)


def noise_ahead(cfg: SimConfig) -> NoiseAhead | None:
    """Return a NoiseAhead of ``cfg``'s run started, or None where processes are not forked."""
    if 'fork' not in multiprocessing.get_all_start_methods():
        return None
    return NoiseAhead(cfg)


class NoiseAhead:
    """The worker process drawing the noise of ``cfg``'s periods ahead, and the ring it fills."""

    def __init__(self, cfg: SimConfig):
        p = cfg.params
        camera = CameraParams.from_params(p)
        start = clock_start(p)
        self._stamps = [stamp_at(start, k * cfg.substeps, cfg.dt) for k in range(cfg.periods)]
        self._index = {stamp: k for k, stamp in enumerate(self._stamps)}
        pixels = camera.height * camera.width
        self.slots = slots = max(2, min(SLOTS, RING_BYTES // (pixels * 4)))  # [periods]
        self._batch = slots // 2  # [periods] the slots the loop hands back at once
        self._pixels = mmap.mmap(-1, slots * pixels * 4)  # shared with the forked worker
        self._compass = mmap.mmap(-1, slots * 8)
        shape = (camera.height, camera.width)
        self._slots = [np.frombuffer(self._pixels, np.float32, pixels, i * pixels * 4).reshape(
            shape) for i in range(slots)]
        self._compass_at = np.frombuffer(self._compass, np.float64)  # [deg] a slot's
        # whether there is pixel noise, compass noise
        self._has = (p['camera.noise_std'] > 0, CompassParams.from_params(p).noise_std > 0)
        context = multiprocessing.get_context('fork')
        self._free, self._filled = context.Semaphore(slots), context.Semaphore(0)
        self._next = 0  # the period taken next
        self._used = 0  # the slots used since the last were handed back, and the one in use
        ours, theirs = context.Pipe(duplex=False)
        with held_signals():  # Ctrl-C meanwhile: once the worker is ours to end
            self._process = context.Process(
                target=self._draw, args=(os.getpid(), theirs, p), name='omp-noise', daemon=True)
            self._process.start()
        theirs.close()
        self._errors = ours

    def _draw(self, parent: int, errors, p: dict) -> None:
        """In the worker: draw every period's noise into the ring, each once its slot is free."""
        worker_start(parent)
        try:
            seed, std = p['run.seed'], p['camera.noise_std']
            compass = CompassParams.from_params(p)
            for k, stamp in enumerate(self._stamps):
                while not self._free.acquire(False):
                    time.sleep(NAP)
                slot = k % self.slots
                if self._has[0]:
                    pixel_noise(self._slots[slot], seed_for(seed, CAMERA_STREAM, stamp), std)
                if self._has[1]:
                    self._compass_at[slot] = heading_noise(
                        compass, rng_for(seed, COMPASS_STREAM, stamp))
                self._filled.release()
        except Exception:  # noqa: B902  (all of it goes to the loop)
            errors.send(traceback.format_exc())
        errors.close()

    def take(self, stamp: int) -> Drawn | None:
        """
        Return the noise of the period stamped ``stamp`` [ns], if it is the next one drawn.

        Else None, and nothing taken. Waits for the worker; RuntimeError if it failed or ended.
        """
        if self._used > self._batch:  # all but the last period's: the worker's again
            for _ in range(self._batch):
                self._free.release()
            self._used -= self._batch
        if self._index.get(stamp) != self._next:
            return None
        while not self._filled.acquire(timeout=POLL):
            if not self._process.is_alive():
                raise self._failure()
        slot = self._next % self.slots
        self._next += 1
        self._used += 1
        return Drawn(self._slots[slot] if self._has[0] else None,
                     float(self._compass_at[slot]) if self._has[1] else None)

    def _failure(self) -> RuntimeError:
        """Return the error of a worker gone before it was done: its traceback, or its status."""
        try:
            trace = self._errors.recv() if self._errors.poll() else None
        except (EOFError, OSError):
            trace = None
        self._process.join()
        if trace is not None:
            return RuntimeError(f"in the noise's worker:\n{trace}")
        return RuntimeError(f"the noise's worker ended with status {self._process.exitcode}")

    def stop(self) -> None:
        """End the worker at once (drawing or not) and wait until it is gone."""
        if self._process.is_alive():
            self._process.kill()
        self._process.join()
        self._errors.close()
