"""PNG figures of a run like the paper's Figs 9-12 and 16-17, from trajectory columns.

Works on the column dictionary of a SimResult or of a trajectory.csv read back, so the same
figures can be drawn for any run that has those columns (see simulator.CSV_COLUMNS).
"""

from __future__ import annotations

from pathlib import Path as FsPath

import matplotlib

matplotlib.use("Agg")  # files only, no display
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

FIGURES = ("path", "posture_error", "backstepping_error", "wheel_speeds", "linear_velocity", "angular_velocity")


def write_figures(cols: dict[str, np.ndarray], velocity: np.ndarray, out_dir: str | FsPath) -> list[FsPath]:
    """Write the six figures into ``out_dir``; velocity is q_C' (N, 3). Returns the paths."""
    out_dir = FsPath(out_dir)
    t = cols["t"]
    written = []

    def save(fig, name):
        fig.tight_layout()
        path = out_dir / f"{name}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)

    fig, ax = plt.subplots(figsize=(5.5, 5.5))  # Fig 9
    ax.plot(cols["x_r"], cols["y_r"], "k--", lw=1, label="reference")
    ax.plot(cols["x"], cols["y"], "C0", lw=1.2, label="platform")
    ax.plot(cols["x"][0], cols["y"][0], "C0o", ms=4, label="start")
    ax.set(xlabel="x [m]", ylabel="y [m]", title="Path following", aspect="equal")
    ax.legend(loc="best", fontsize=8)
    save(fig, "path")

    fig, axes = plt.subplots(3, 1, sharex=True, figsize=(7, 6))  # Fig 10
    for ax, (name, scale, label) in zip(
        axes, [("e_x", 1e3, "e_x [mm]"), ("e_y", 1e3, "e_y [mm]"), ("e_theta", 180 / np.pi, "e_theta [deg]")]
    ):
        ax.plot(t, cols[name] * scale, lw=1)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].set_title("Posture tracking error e_p")
    axes[-1].set_xlabel("t [s]")
    save(fig, "posture_error")

    fig, ax = plt.subplots(figsize=(7, 4))  # Fig 11
    for name, label in [("e_b1", "e_b1 [m/s]"), ("e_b2", "e_b2 [m/s]"), ("e_b3", "e_b3 [rad/s]")]:
        ax.plot(t, cols[name], lw=1, label=label)
    ax.set(xlabel="t [s]", ylabel="e_b [m/s, rad/s]", title="Backstepping error e_b")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    save(fig, "backstepping_error")

    fig, ax = plt.subplots(figsize=(7, 4))  # Fig 12
    for name in ("w1", "w2", "w3"):
        ax.plot(t, cols[name], lw=1, label=name)
    ax.set(xlabel="t [s]", ylabel="wheel speed [rad/s]", title="Angular velocities of the wheels")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    save(fig, "wheel_speeds")

    fig, ax = plt.subplots(figsize=(7, 4))  # Fig 16
    ax.plot(t, np.hypot(velocity[:, 0], velocity[:, 1]), lw=1)
    ax.set(xlabel="t [s]", ylabel="v_C [m/s]", title="Linear velocity of the platform")
    ax.grid(alpha=0.3)
    save(fig, "linear_velocity")

    fig, ax = plt.subplots(figsize=(7, 4))  # Fig 17
    ax.plot(t, velocity[:, 2], lw=1)
    ax.set(xlabel="t [s]", ylabel="w_C [rad/s]", title="Angular velocity of the platform")
    ax.grid(alpha=0.3)
    save(fig, "angular_velocity")
    return written
