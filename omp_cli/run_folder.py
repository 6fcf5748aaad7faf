"""A run folder: its summary against the paper's figures, and the files every run writes.

``summary_of`` gives summary.json's figures of merit for a trajectory, ``format_summary`` the
one-screen table of them beside the paper's, ``write_run`` the run's files (trajectory.csv,
params.yaml, summary.json, the PNG figures), for omp-sim and omp-launch alike.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import tempfile
from pathlib import Path

from omp_cli.figures import write_figures
from omp_control.config import SimConfig, write_parameters
from omp_sim.metrics import PAPER, trajectory_summary
from omp_sim.trajectory import Trajectory


def summary_of(result: Trajectory, run: dict | None = None) -> dict:
    """summary.json: the figures of merit of ``result`` (omp_sim.metrics) and, if given, ``run``
    (what was run)."""
    summary = trajectory_summary(result)
    if run is not None:
        summary["run"] = run
    return summary


def write_run(out: Path, result: Trajectory, summary: dict, params: dict, figures: bool = True) -> None:
    """trajectory.csv, params.yaml, summary.json and the figures, written into a temporary
    sibling folder and then moved into ``out`` (created, or added to): a run folder shows no
    half-written file."""
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    try:
        result.write_csv(tmp / "trajectory.csv")
        write_parameters(tmp / "params.yaml", params)
        (tmp / "summary.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
        if figures:
            write_figures(result.columns, result.velocity(), tmp)
        if not out.exists():
            os.replace(tmp, out)
            return
        for item in tmp.iterdir():
            os.replace(item, out / item.name)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def format_summary(summary: dict, cfg: SimConfig) -> str:
    """A one-screen table of our figures beside the paper's."""

    def num(value, fmt):
        return "never" if value is None else format(value, fmt)

    ws, pws = summary["steady_wheel_speeds_rad_s"], PAPER["steady_wheel_speeds_rad_s"]
    lines = [
        f"run: {cfg.duration:g} s simulated, control period {cfg.period * 1e3:g} ms, plant step {cfg.dt * 1e3:g} ms",
        f"{'':34}{'ours':>12}{'paper':>12}",
        f"{'convergence time [s]':34}{num(summary['convergence_time_s'], '12.3f')}{'~4':>12}",
    ]
    for i in range(3):
        lines.append(f"{f'steady w{i + 1} [rad/s]':34}{ws[i]:12.4f}{pws[i]:12.4f}")
    lines.append(f"{'steady linear speed [m/s]':34}{summary['steady_linear_velocity_m_s']:12.5f}"
                 f"{PAPER['steady_linear_velocity_m_s']:12.5f}")
    lines.append(f"{'steady angular speed [rad/s]':34}{summary['steady_angular_velocity_rad_s']:12.5f}"
                 f"{PAPER['steady_angular_velocity_rad_s']:12.5f}")
    err = summary["max_abs_error_after_convergence"]
    if err is not None:
        band = PAPER["error_band"]
        lines.append(f"{'max |e_x| after convergence [mm]':34}{err['x_m'] * 1e3:12.3f}{'(' + format(band['x_m'] * 1e3, '.2f') + ')':>12}")
        lines.append(f"{'max |e_y| after convergence [mm]':34}{err['y_m'] * 1e3:12.3f}{'(' + format(band['y_m'] * 1e3, '.2f') + ')':>12}")
        lines.append(f"{'max |e_theta| after conv. [deg]':34}{math.degrees(err['theta_rad']):12.3f}"
                     f"{'(' + format(math.degrees(band['theta_rad']), '.2f') + ')':>12}")
    if summary["convergence_time_s"] is None:
        lines.append(f"(the 1 mm / 1 deg band never held to the end: figures from {summary['after_convergence_from']})")
    for key, unit, paper_key, digits in (("linear_velocity_range_after_convergence_m_s", "m/s",
                                          "linear_velocity_band_m_s", 4),
                                         ("angular_velocity_range_after_convergence_rad_s", "rad/s",
                                          "angular_velocity_band_rad_s", 4)):
        span = summary.get(key)
        if span is not None:
            ours = f"{span[0]:.{digits}f}-{span[1]:.{digits}f}"
            band = PAPER[paper_key]
            label = f"{'speed' if unit == 'm/s' else 'angular speed'} from {summary['velocity_ranges_from_s']:g} s [{unit}]"
            lines.append(f"{label:34}{ours:>14}{'(' + f'{band[0]:.4f}-{band[1]:.4f}' + ')':>17}")
    if err is not None:
        lines.append("(bracketed: the paper's experimental bands, camera and compass at 75 ms)")
    return "\n".join(lines)
