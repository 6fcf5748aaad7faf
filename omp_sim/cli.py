"""``omp-sim``: the offline closed-loop simulation, from a YAML configuration to a run folder.

    omp-sim --config config/paper_circle.yaml --out runs/paper [--duration S] [--period S]
            [--mode ideal|components]

(``--config`` may be repeated: later parameters files override earlier ones, as in ROS.)

writes DIR/trajectory.csv, DIR/summary.json and DIR/*.png. A bad configuration or option
prints one line, ``omp-sim: error: <field>: <what is wrong>``, and exits with status 2
before anything is written; the run folder appears only once every file in it is complete.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import sys
import tempfile
from pathlib import Path as FsPath

from omp_control.errors import ConfigError
from omp_control.config import SimConfig, load_config, write_parameters
from omp_sim.figures import write_figures
from omp_sim.metrics import PAPER, summarize
from omp_sim.progress import ProgressBar
from omp_sim.components import simulate_components
from omp_sim.simulator import SimResult, simulate

EXIT_USAGE = 2


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="omp-sim", description=__doc__.split("\n\n")[0])
    parser.add_argument("--config", required=True, action="append", metavar="FILE",
                        help="ROS 2 parameters file; repeat to override (later wins)")
    parser.add_argument("--out", required=True, metavar="DIR", help="run folder to write")
    parser.add_argument("--duration", type=float, metavar="S", help="simulated time [s] (default: the config's)")
    parser.add_argument("--period", type=float, metavar="S", help="control period [s] (default: the config's)")
    parser.add_argument("--mode", choices=("ideal", "components"), default="ideal",
                        help="ideal: controller on the true state (the paper's simulation); components: the "
                             "node graph's sensors, servos and master in one process (what the lockstep graph "
                             "reproduces)")
    parser.add_argument("--no-figures", action="store_true", help="write the CSV and summary only")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    out = FsPath(args.out)
    try:
        cfg = load_config(args.config).with_overrides(duration=args.duration, period=args.period)
        if out.exists() and not out.is_dir():
            raise ConfigError("--out", f"{out} exists and is not a folder")
    except ConfigError as err:
        print(f"omp-sim: error: {err}", file=sys.stderr)
        return EXIT_USAGE
    try:
        run = simulate_components if args.mode == "components" else simulate
        result = run(cfg, progress=ProgressBar("omp-sim"))
    except KeyboardInterrupt:
        print("omp-sim: interrupted, nothing written", file=sys.stderr)
        return 130
    summary = summarize(result.t, result.array("e_x", "e_y", "e_theta"), result.array("w1", "w2", "w3"),
                        result.velocity())
    summary["run"] = {"config": [str(c) for c in args.config], "mode": args.mode, "duration_s": cfg.duration, "period_s": cfg.period,
                      "plant_dt_s": cfg.dt}
    _write_run(out, result, summary, cfg.params, figures=not args.no_figures)
    print(format_summary(summary, cfg))
    print(f"wrote {out}/")
    return 0


def _write_run(out: FsPath, result: SimResult, summary: dict, params: dict, figures: bool) -> None:
    """Write every file into a temporary sibling folder, then move them into ``out``."""
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = FsPath(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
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


if __name__ == "__main__":
    sys.exit(main())
