"""The seed's Figures 3 and 4 as PNG files, from :class:`~qpik.record.results.Results`."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from qpik.record.results import Results

__all__ = ["figure3", "figure4", "write_figures"]

_XYZ = ("x", "y", "z")
_WXYZ = ("w", "x", "y", "z")


def _title(results: Results) -> str:
    m = results.meta
    return f"{m.get('task', '')}: {results.robot.name}, law {m.get('law', '?')}, resolver {m.get('resolver', '?')}"


def _finish(fig, ax, results: Results, path: Path) -> Path:
    """Grid, legends where there are labels, time axis, title; save and close."""
    for a in ax.flat:
        a.grid(alpha=0.3)
        if a.get_legend_handles_labels()[0] and a.get_legend() is None:
            a.legend(fontsize=7, ncol=2)
    for a in ax[1]:
        a.set_xlabel("t [s]")
    fig.suptitle(_title(results))
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def figure3(results: Results, path: Path) -> Path:
    """Figure 3: reference and actual position and orientation; position and
    orientation error."""
    t, ref = results.t, results.reference
    fig, ax = plt.subplots(2, 2, figsize=(12, 7), sharex=True)
    for i, c in enumerate(_XYZ):
        (line,) = ax[0, 0].plot(t, ref.position[:, i], "--", label=f"{c} ref")
        ax[0, 0].plot(t, results.position[:, i], color=line.get_color(), label=c)
    ax[0, 0].set_ylabel("position [m]")
    ax[0, 0].set_title("reference (dashed) and end-effector position")
    quat = results.quat * np.where(np.sum(results.quat * ref.quat, axis=1) < 0, -1.0, 1.0)[:, None]
    for i, c in enumerate(_WXYZ):
        (line,) = ax[0, 1].plot(t, ref.quat[:, i], "--", label=f"q{c} ref")
        ax[0, 1].plot(t, quat[:, i], color=line.get_color(), label=f"q{c}")
    ax[0, 1].set_ylabel("orientation quaternion")
    ax[0, 1].set_title("reference (dashed) and end-effector orientation")
    err = ref.position - results.position
    for i, c in enumerate(_XYZ):
        ax[1, 0].plot(t, 1e3 * err[:, i], label=f"e_{c}")
    ax[1, 0].plot(t, 1e3 * results.e_pos, "k", lw=1, label="|e_p|")
    ax[1, 0].set_ylabel("position error [mm]")
    ax[1, 1].plot(t, np.degrees(results.e_ori), "k")
    ax[1, 1].set_ylabel("orientation error angle [deg]")
    return _finish(fig, ax, results, path)


def figure4(results: Results, path: Path) -> Path:
    """Figure 4: joint motion, manipulability, condition number of J."""
    t, robot = results.t, results.robot
    fig, ax = plt.subplots(2, 2, figsize=(12, 7), sharex=True)
    for i, name in enumerate(robot.joint_names):
        ax[0, 0].plot(t, results.q[:, i], label=name)
        ax[0, 1].plot(t, results.qd[:, i], label=name)
    ax[0, 0].set_ylabel("joint position [rad]")
    ax[0, 1].set_ylabel("joint velocity [rad/s]")
    ax[1, 0].plot(t, results.manipulability, "k")
    ax[1, 0].set_ylabel("manipulability sqrt(det(J J^T))")
    ax[1, 1].semilogy(t, results.cond, "k")
    ax[1, 1].set_ylabel("cond(J)")
    return _finish(fig, ax, results, path)


def write_figures(results: Results, out: Path) -> list[Path]:
    """Write ``figure3.png`` and ``figure4.png`` into ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    return [figure3(results, out / "figure3.png"), figure4(results, out / "figure4.png")]
