"""
The paper's post-processing, a zero-phase low-pass filter, and the figures it gives.

Where runs report and draw them too: summary.json's ``experiment``, omp-report, omp-plot.
"""

import json
import math

from helpers import EXPERIMENT, PAPER, PAPER_PLATFORM, run
import numpy as np
from numpy.testing import assert_allclose
from omp_cli.plot import main as plot_main
from omp_cli.report import main as report_main
from omp_cli.sim import main as sim_main
from omp_sim.lowpass import biquad, CUTOFF, lowpass, PADDING
from omp_sim.metrics import (
    experiment_comparison, EXPERIMENT_FIGURES, experiment_figures, paper_experiment_figures)
from omp_sim.trajectory import Trajectory
import pytest

pytestmark = pytest.mark.forks  # omp-sim's figure worker forks

PERIOD = 0.075  # [s] the master's


@pytest.mark.parametrize('cutoff', [0.05, 0.2, CUTOFF, 2.0, 6.0])
@pytest.mark.parametrize('shape', [(400,), (1979, 3), (PADDING + 1, 2)])
def test_the_filter_is_scipys_zero_phase_butterworth(cutoff, shape):
    """Give SciPy's sosfiltfilt of butter(2, fc, fs): the same series, to 1e-12 of its scale."""
    signal = pytest.importorskip('scipy.signal')
    x = np.cumsum(np.random.default_rng(7).normal(size=shape), axis=0)
    sos = signal.butter(2, cutoff, fs=1.0 / PERIOD, output='sos')
    expected = signal.sosfiltfilt(sos, x, axis=0)
    assert_allclose(lowpass(x, PERIOD, cutoff), expected, rtol=0, atol=1e-12 * np.abs(x).max())


@pytest.mark.parametrize('cutoff', [0.1, CUTOFF, 1.0])
@pytest.mark.parametrize('ratio', [0.05, 1.0, 3.0])
def test_a_sine_keeps_its_phase_and_loses_the_butterworths_gain_twice(cutoff, ratio):
    """
    At f the amplitude is |H(f)|^2 = 1 / (1 + (f/fc)^4) (prewarped), the phase unchanged.

    The half power of one pass at the cut-off, run twice: a half there; 1/82 at 3 fc.
    """
    f = ratio * cutoff  # [Hz]
    t = np.arange(int(40 / min(f, cutoff) / PERIOD)) * PERIOD  # [s] 40 slow periods
    x = np.sin(2 * math.pi * f * t)
    y = lowpass(x, PERIOD, cutoff)
    warped = math.tan(math.pi * f * PERIOD) / math.tan(math.pi * cutoff * PERIOD)
    middle = slice(len(t) // 4, 3 * len(t) // 4)  # away from the ends
    assert_allclose(y[middle], x[middle] / (1 + warped**4), atol=2e-3)


def test_a_constant_passes_and_gaps_stay_gaps():
    x = np.full(100, 3.0)
    x[40:45] = np.nan
    y = lowpass(x, PERIOD)
    assert np.isnan(y[40:45]).all()
    assert_allclose(y[np.isfinite(y)], 3.0, rtol=1e-12)


@pytest.mark.parametrize('cutoff', [0.0, -1.0, 1 / (2 * PERIOD), 100.0])
def test_cutoffs_the_sampling_cannot_hold_are_refused(cutoff):
    with pytest.raises(ValueError, match='outside'):
        biquad(cutoff, PERIOD)


def test_too_short_a_series_is_refused():
    with pytest.raises(ValueError, match='too short'):
        lowpass(np.ones(PADDING), PERIOD)


def lap(tmp_path, *extra, duration='14'):
    out = tmp_path / 'run'
    code, printed, err = run(sim_main, [
        '--config', str(PAPER), '--config', str(EXPERIMENT), '--mode', 'components',
        '--duration', duration, '--out', str(out), *extra])
    assert code == 0, err
    (out.parent / 'printed.txt').write_text(printed)
    return out


@pytest.fixture(scope='module')
def camera_run(tmp_path_factory):
    """Run the experiment's camera lap, its first 14 s: summary, data and figures."""
    return lap(tmp_path_factory.mktemp('lowpass'))


def test_a_camera_run_on_the_papers_case_reports_the_five_figures_raw_and_filtered(camera_run):
    summary = json.loads((camera_run / 'summary.json').read_text())
    experiment = summary['experiment']
    assert experiment['lowpass_hz'] == CUTOFF and experiment['from_s'] == 10.0
    figures = experiment['figures']
    assert list(figures) == list(EXPERIMENT_FIGURES)
    paper = paper_experiment_figures()
    for name, p in zip(EXPERIMENT_FIGURES, paper):
        f = figures[name]
        assert f['paper'] == pytest.approx(p)
        assert_allclose([f['ratio']['raw'], f['ratio']['filtered']],
                        [f['raw'] / p, f['filtered'] / p], rtol=1e-12)
    # the filter narrows what it smooths: the angular speed's range the most
    ranges = figures['angular_speed_range_rad_s']
    assert ranges['filtered'] < ranges['raw']
    printed = (camera_run.parent / 'printed.txt').read_text()
    assert f'raw and low-pass filtered at {CUTOFF:g} Hz' in printed
    ratio = f"({ranges['ratio']['raw']:.2f}, {ranges['ratio']['filtered']:.2f})"
    assert 'angular speed range (Fig 17) [rad/s]' in printed and ratio in printed


def test_the_comparison_is_the_figures_with_and_without_the_filter():
    t = np.arange(400) * PERIOD
    rng = np.random.default_rng(3)
    cols = {name: np.zeros_like(t) for name in ('x', 'y', 'w1', 'w2', 'w3')}
    cols.update(t=t, theta=0.1 * t, e_x_meas=1e-3 * rng.normal(size=t.size),
                e_y_meas=np.full_like(t, 1e-3), e_theta_meas=0.01 * np.sin(t))
    cols['e_x_meas'][200:203] = np.nan  # the line lost for three periods
    result = Trajectory(cols, PAPER_PLATFORM)
    comparison = experiment_comparison(result, 0.3)
    raw, filtered = experiment_figures(result), experiment_figures(result, cutoff=0.3)
    assert_allclose([comparison['figures'][n]['raw'] for n in EXPERIMENT_FIGURES], raw)
    assert_allclose([comparison['figures'][n]['filtered'] for n in EXPERIMENT_FIGURES], filtered)
    assert filtered[0] < 0.5 * raw[0]  # white noise: mostly above the cut-off
    assert filtered[1] == pytest.approx(raw[1])  # a constant passes


def test_not_the_papers_case_has_no_experiment(tmp_path):
    faster = tmp_path / 'faster.yaml'
    faster.write_text('/**:\n  ros__parameters:\n    reference.v_R: 0.02\n')
    out = lap(tmp_path, '--config', str(faster), '--no-figures')
    assert json.loads((out / 'summary.json').read_text())['experiment'] is None
    assert "experiment's figures" not in (tmp_path / 'printed.txt').read_text()


def test_omp_report_shows_the_experiment_and_refilters_on_request(camera_run):
    assert report_main([str(camera_run)]) == 0
    text = (camera_run / 'report.md').read_text()
    assert "## The experiment's figures" in text and f'filtered at {CUTOFF:g} Hz' in text
    assert text.count('(Fig 1') == 5
    assert report_main([str(camera_run), '--lowpass', '0.1']) == 0
    again = (camera_run / 'report.md').read_text()
    assert 'filtered at 0.1 Hz' in again and again != text


@pytest.mark.parametrize('value', ['100', '0', 'nan', '-1', '0.05', '1e-9'])
def test_omp_report_refuses_a_cutoff_the_run_cannot_hold(camera_run, value):
    report = camera_run / 'report.md'
    before = report.read_bytes() if report.exists() else b''
    code, _, err = run(report_main, [str(camera_run), '--lowpass', value])
    assert code == 2 and err.startswith('omp-report: error: --lowpass: '), err
    assert (report.read_bytes() if report.exists() else b'') == before


def test_omp_plot_draws_the_filtered_series_on_request(camera_run, tmp_path):
    assert plot_main([str(camera_run), '--out', str(tmp_path / 'raw')]) == 0
    assert plot_main([str(camera_run), '--out', str(tmp_path / 'f'), '--lowpass']) == 0
    for name, changes in (('tracking_errors_bands', True), ('angular_velocity', True),
                          ('wheel_speeds', False)):
        same = (tmp_path / 'raw' / f'{name}.png').read_bytes() == (
            tmp_path / 'f' / f'{name}.png').read_bytes()
        assert same != changes, name
    code, _, err = run(plot_main, [str(camera_run), '--out', str(tmp_path / 'x'),
                                   '--lowpass', '7'])
    assert code == 2 and err.startswith('omp-plot: error: --lowpass: ') and not (
        tmp_path / 'x').exists()
