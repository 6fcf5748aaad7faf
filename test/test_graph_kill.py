"""
A node of the realtime graph killed mid-run: every wheel at 0 V within 4 periods, the run stopped.

Each node in turn (the master, the camera, the compass, a servo, the plant), the launcher
noticing within 1 s of sim time and stopping the others in order.
"""

from pathlib import Path

from helpers import EXPERIMENT, PAPER
from omp_bag.reader import BagReader
from omp_control.config import config_from_parameters, read_parameters
from omp_ros import topics
from omp_ros.msgs import decode, stamp_ns
from omp_ros.supervisor import GraphRun
import pytest

pytestmark = pytest.mark.nodes  # node processes over DDS


def kill_mid_run(folder: Path, victim: str):
    """
    Kill ``victim`` (SIGKILL) at 3 s of a realtime run, the launcher watching.

    Once it has noticed, the plant, if alive, runs on for 4 periods past the watchdogs' and the
    driver's timeout (servo.stale_periods) before the shutdown, so that the bag shows the wheels
    stopped by them and not by the shutdown. (cfg, the NodeFailed, the periods of sim time the
    launcher took to notice, the exit codes, the bag's folder.)
    """
    import signal
    import time as wall

    from omp_ros.supervisor import NodeFailed

    overrides = {'simulation.duration': 30.0, 'run.mode': 'realtime', 'run.rate': 1.0}
    cfg = config_from_parameters({**read_parameters([PAPER, EXPERIMENT]), **overrides})
    (folder / 'logs').mkdir()
    run = GraphRun(
        cfg, [PAPER, EXPERIMENT], overrides, bag_folder=folder / 'bag', log_dir=folder / 'logs')
    T = round(cfg.period * 1e9)
    try:
        run.start()
        deadline = wall.monotonic() + 30
        while run.sim_time < 3.0 and wall.monotonic() < deadline:
            run.executor.spin_once(timeout_sec=0.05)
        run.processes[victim].proc.send_signal(signal.SIGKILL)
        signalled = run.clock_ns  # [ns] of sim time: this process's /clock at the kill
        with pytest.raises(NodeFailed) as failed:
            run.run_to_end(60.0)
        noticed = run.clock_ns  # [ns] of sim time: this process's /clock when it noticed
        # the sim time at the kill: later than this process's /clock showed if the victim's
        # last output, which it sent before it died, shows that this process lagged
        killed = max(signalled, run.last_output[victim] or 0)
        if victim != 'plant_sim':
            hold = killed + (cfg.params['servo.stale_periods'] + 4) * T
            while run.clock_ns < hold and wall.monotonic() < deadline + 30:
                run.executor.spin_once(timeout_sec=0.05)
    finally:
        codes = run.shutdown()
    return cfg, failed.value, (noticed - killed) / T, codes, folder / 'bag'


def voltages(reader: BagReader, i: int) -> list[tuple[int, float]]:
    """Return (stamp [ns], voltage [V]) of every /wheel_<i>/voltage the bag holds."""
    return [(stamp_ns(msg.header.stamp), msg.effort[0])
            for msg in (decode(m) for m in reader.messages([topics.wheel_voltage(i)]))]


def applied_after(reader: BagReader, since: int) -> list[list[float]]:
    """Return each period's three voltages [V] the plant applied stamped after ``since`` [ns]."""
    return [list(msg.effort) for msg in (decode(m) for m in reader.messages([topics.APPLIED]))
            if stamp_ns(msg.header.stamp) > since]


def applied_after_the_timeout(cfg, reader: BagReader, servo: int) -> list[list[float]]:
    """
    Return what the plant applied [V] once the servo's last voltage was past the driver's timeout.

    Each period's three voltages, from servo.stale_periods periods after that last voltage to
    the end of the bag.
    """
    T = round(cfg.period * 1e9)
    dead_last = max(s for s, _ in voltages(reader, servo))
    return applied_after(reader, dead_last + cfg.params['servo.stale_periods'] * T)


@pytest.fixture(scope='module')
def dead_servo(tmp_path_factory):
    """wheel_servo_2 killed mid-run."""
    return kill_mid_run(tmp_path_factory.mktemp('dead_servo'), 'wheel_servo_2')


@pytest.mark.slow
@pytest.mark.parametrize(
    'victim', ['backstepping_master', 'line_detector', 'compass', 'wheel_servo_2', 'plant_sim'])
def test_a_node_killed_mid_run_stops_the_wheels_and_the_run(request, tmp_path, victim):
    """
    Kill a node in realtime: 0 V on every wheel within 4 periods, and the run stops in order.

    Who stops the wheels: the master dead, the servos' watchdogs; its camera or compass dead, the
    master's stale-input stop; a servo dead, the plant's driver timeout on its wheel (the
    master's stale wheel speeds on the others: the next test); the plant dead, each servo's last
    word is 0 V. The launcher notices within 1 s of sim time, stops the rest in order and
    finalises the bag.
    """
    from omp_ros.supervisor import STOP_ORDER

    cfg, failed, notice, codes, bag = (
        request.getfixturevalue('dead_servo') if victim == 'wheel_servo_2'
        else kill_mid_run(tmp_path, victim))
    T = round(cfg.period * 1e9)
    # noticed as dead (not the run's wall-time limit), within 1 s of sim time (13.3 periods)
    assert failed.node == victim and 'exited with status -9 during the run' in str(failed)
    assert notice <= 1.0 / cfg.period, notice
    others = {name: code for name, code in codes.items() if name != victim}
    assert others == dict.fromkeys(set(STOP_ORDER) - {victim}, 0), codes
    assert (bag / 'metadata.yaml').is_file()
    reader = BagReader(bag)
    if victim == 'plant_sim':  # nothing left to drive; the servos stop safe on shutdown
        assert all(voltages(reader, i)[-1][1] == 0.0 for i in (1, 2, 3))
        return
    if victim.startswith('wheel_servo'):
        servo = int(victim[-1])
        # what the plant applied, period by period: the dead servo's motor cut by the driver's
        # timeout (test_nodes: the timeout), after it had been driven
        after = applied_after_the_timeout(cfg, reader, servo)
        assert after and all(u[servo - 1] == 0.0 for u in after), after
        dead_last = max(s for s, _ in voltages(reader, servo))
        assert any(
            msg.effort[servo - 1] != 0.0
            for msg in (decode(m) for m in reader.messages([topics.APPLIED]))
            if stamp_ns(msg.header.stamp) <= dead_last)
        return
    driving = [
        stamp_ns(msg.header.stamp)
        for msg in (decode(m) for m in reader.messages([topics.COMMANDS]))
        if any(e != 0.0 for e in msg.effort)
    ]
    last_command = max(driving)
    for i in (1, 2, 3):
        cut = [s for s, v in voltages(reader, i) if v == 0.0 and s > last_command]
        assert cut, f'wheel {i} never got 0 V'
        assert cut[0] - last_command <= 5 * T  # within 4 periods of going stale


@pytest.mark.slow
def test_a_dead_servo_stops_the_other_wheels_within_4_periods(dead_servo):
    """
    The master's stale wheel speeds: 0 V on every wheel 4 periods after the servo's last speed.

    master.stale_periods periods after it the controlled stop begins, braking for one period
    (deadbeat, well within the supply at the paper's speeds), then 0 V. Counted from its last
    speed, the last the master heard of it, not from its last voltage: a servo killed between
    answering an encoder reading and the command for it has its last speed a period after its
    last voltage.
    """
    cfg, _, _, _, bag = dead_servo
    T = round(cfg.period * 1e9)
    reader = BagReader(bag)
    last_speed = max(stamp_ns(decode(m).header.stamp)
                     for m in reader.messages([topics.wheel_speed(2)]))
    after = applied_after(reader, last_speed + (cfg.params['master.stale_periods'] + 1) * T)
    assert after and all(v == 0.0 for u in after for v in u), after
