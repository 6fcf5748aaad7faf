"""
The sensor noise drawn ahead by a worker process: the same numbers, and no process left.

omp_sim.noise_ahead's worker draws every period's camera pixel noise and compass noise from
its stamp; each must be the draw of the loop's own (OpenCV's generator, numpy's), the run it
serves the run without it, to the bit; an error in the worker is raised by the loop, and the
worker ends with its run and with its parent, however that ends.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

from helpers import EXPERIMENT, PAPER, REPO
import numpy as np
from numpy.testing import assert_array_equal
from omp_control.config import config_from_parameters, load_config
from omp_perception.compass import CompassParams, heading_noise
from omp_perception.noise import CAMERA_STREAM, COMPASS_STREAM, rng_for, seed_for
import omp_sim.components as components
import omp_sim.noise_ahead as noise_ahead
from omp_sim.noise_ahead import NoiseAhead, RING_BYTES, SLOTS
from omp_sim.plant import clock_start, stamp_at
from omp_sim.sensors import pixel_noise
import psutil
import pytest

pytestmark = pytest.mark.forks  # the noise's worker forks

WAIT = 30.0  # [s] wall: the longest a worker may take to end


def config(duration: float = 6.0, **overrides):
    """Return the paper's camera run of ``duration`` [s], with parameters ``overrides``."""
    params = dict(load_config([PAPER, EXPERIMENT]).params)
    params.update({'simulation.duration': duration, **overrides})
    return config_from_parameters(params)


def stamps(cfg) -> list[int]:
    """Return the stamps [ns] of the run's periods, as the plant stamps its frames."""
    return [stamp_at(clock_start(cfg.params), k * cfg.substeps, cfg.dt)
            for k in range(cfg.periods)]


def plain(cfg, stamp: int):
    """Return a period's noise drawn here, as the loop draws it without a worker."""
    p = cfg.params
    noise = np.empty((p['camera.height'], p['camera.width']), dtype=np.float32)
    camera = (pixel_noise(noise, seed_for(p['run.seed'], CAMERA_STREAM, stamp),
                          p['camera.noise_std']) if p['camera.noise_std'] > 0 else None)
    return camera, heading_noise(CompassParams.from_params(p),
                                 rng_for(p['run.seed'], COMPASS_STREAM, stamp))


@pytest.mark.parametrize('overrides, slots', [
    ({}, SLOTS), ({'run.seed': 7, 'camera.width': 64, 'camera.height': 33}, SLOTS),
    ({'camera.noise_std': 0.0}, SLOTS), ({'compass.noise_std': 0.0}, SLOTS),
    ({'run.clock_start': 12.5}, SLOTS),
    ({'camera.noise_std': 0.0, 'compass.noise_std': 0.0}, SLOTS),
    ({'camera.width': 2048, 'camera.height': 1536, 'simulation.duration': 0.9},
     RING_BYTES // (2048 * 1536 * 4)),
    ({'camera.width': 4096, 'camera.height': 4096, 'simulation.duration': 0.45},
     2)])  # a frame of the ring's bytes: 2 slots
def test_every_period_drawn_ahead_is_the_draw_of_its_stamp(overrides, slots):
    cfg = config(**overrides)
    ahead = NoiseAhead(cfg)
    assert ahead.slots == slots
    try:
        for stamp in stamps(cfg):  # more periods than the ring holds: it goes round
            drawn = ahead.take(stamp)
            camera, compass = plain(cfg, stamp)
            assert drawn.compass == compass
            if camera is None:
                assert drawn.camera is None
            else:
                assert_array_equal(drawn.camera, camera)
    finally:
        ahead.stop()
    assert cfg.periods > 2 * slots


def test_a_stamp_out_of_turn_is_not_taken():
    cfg = config()
    first, second = stamps(cfg)[:2]
    ahead = NoiseAhead(cfg)
    try:
        assert ahead.take(second) is None  # not the next one: the loop draws its own
        assert ahead.take(first + 1) is None
        assert_array_equal(ahead.take(first).camera, plain(cfg, first)[0])
        assert ahead.take(first) is None  # taken already
        assert_array_equal(ahead.take(second).camera, plain(cfg, second)[0])
    finally:
        ahead.stop()


@pytest.mark.parametrize('extra', [
    [], ['camera_features.yaml'], ['camera_usb_tilted.yaml'], ['track_figure_eight.yaml']])
def test_a_run_with_the_noise_drawn_ahead_is_the_run_without(extra):
    cfg = load_config([PAPER, EXPERIMENT, *(REPO / 'config' / name for name in extra)])
    cfg = cfg.with_overrides(duration=4.0)
    ahead = components.simulate_components(cfg, ahead=True)
    here = components.simulate_components(cfg)
    assert ahead.columns.keys() == here.columns.keys()
    for name, column in here.columns.items():
        assert_array_equal(ahead.columns[name], column, err_msg=name)


def test_an_error_in_the_worker_is_raised_by_the_take_that_waits_for_it(monkeypatch):
    def broken(noise, noise_seed, noise_std):
        raise ValueError('no noise today')

    monkeypatch.setattr(noise_ahead, 'pixel_noise', broken)  # the forked worker has it too
    cfg = config()
    ahead = NoiseAhead(cfg)
    try:
        with pytest.raises(RuntimeError, match='no noise today'):
            ahead.take(stamps(cfg)[0])
    finally:
        ahead.stop()


def test_a_worker_killed_is_an_error_not_a_hang():
    cfg = config()
    ahead = NoiseAhead(cfg)
    try:
        every = stamps(cfg)
        for stamp in every[:SLOTS]:  # the ring drawn whole, the worker waiting
            ahead.take(stamp)
        os.kill(ahead._process.pid, signal.SIGKILL)
        with pytest.raises(RuntimeError, match=f'status {-signal.SIGKILL}'):
            for stamp in every[SLOTS:]:
                ahead.take(stamp)
    finally:
        ahead.stop()


def test_the_worker_ends_with_the_run():
    cfg = config()
    before = {p.pid for p in psutil.Process().children()}
    components.simulate_components(cfg, ahead=True)
    assert {p.pid for p in psutil.Process().children()} == before


PARENT = """
import sys, time
from omp_control.config import load_config
from omp_sim.noise_ahead import NoiseAhead
cfg = load_config(sys.argv[1:])
ahead = NoiseAhead(cfg)
print(ahead._process.pid, flush=True)
time.sleep(60)
"""


@pytest.mark.parametrize('how', [signal.SIGKILL, signal.SIGTERM, signal.SIGINT])
def test_the_worker_ends_with_its_parent_however_it_ends(how):
    env = {**os.environ, 'PYTHONPATH': os.pathsep.join(
        [str(REPO), *filter(None, [os.environ.get('PYTHONPATH')])])}
    parent = subprocess.Popen([sys.executable, '-c', PARENT, str(PAPER), str(EXPERIMENT)],
                              env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        worker = psutil.Process(int(parent.stdout.readline()))
        parent.send_signal(how)
        parent.wait(timeout=WAIT)
        deadline = time.monotonic() + WAIT
        while worker.is_running() and worker.status() != psutil.STATUS_ZOMBIE:
            assert time.monotonic() < deadline, 'the worker outlived its parent'
            time.sleep(0.05)
    finally:
        parent.kill()
        parent.communicate()


@pytest.mark.parametrize('how', [signal.SIGINT, signal.SIGTERM, signal.SIGKILL])
def test_omp_sim_ended_mid_lap_leaves_no_worker(tmp_path, how):
    env = {**os.environ, 'PYTHONPATH': os.pathsep.join(
        [str(REPO), *filter(None, [os.environ.get('PYTHONPATH')])])}
    proc = subprocess.Popen(
        [sys.executable, '-m', 'omp_cli.sim', '--config', str(PAPER), '--config',
         str(EXPERIMENT), '--mode', 'components', '--duration', '600', '--no-figures', '--out',
         str(tmp_path / 'run')], env=env, cwd=tmp_path, stdout=subprocess.PIPE,
        stderr=subprocess.PIPE, text=True)
    parent = psutil.Process(proc.pid)
    deadline = time.monotonic() + WAIT
    while not (workers := parent.children()):  # the noise's worker, once the loop runs
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, 'no worker started'
        time.sleep(0.01)
    proc.send_signal(how)
    _, err = proc.communicate(timeout=WAIT)
    assert proc.returncode == {signal.SIGINT: 130, signal.SIGTERM: 143}.get(how, -how), err
    assert 'Traceback' not in err
    _, alive = psutil.wait_procs(workers, timeout=WAIT)
    assert alive == []  # SIGKILL: the worker ends of the parent-death signal
