"""The seed's Figures 3 and 4 as PNG files, from :class:`~qpik.record.results.Results`.

Legends sit beside the panels (never over a curve); the joint panels draw each joint's
limits as dashed lines of its colour, so a command over a velocity limit can be seen;
cond(J) is on a log axis with decade ticks; a switching run shades its controllers'
phases; a QP run adds a row with the QP's status and active bounds per step.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib import ticker

from qpik.record.results import Results

__all__ = ["figure3", "figure4", "write_figures"]

_XYZ = ("x", "y", "z")
_WXYZ = ("w", "x", "y", "z")
_PHASE_COLOURS = ("#4c72b0", "#dd8452", "#55a868", "#c44e52", "#8172b3", "#937860")


def _title(results: Results) -> str:
    m = results.meta
    return (
        f"{m.get('task', '')}: {results.robot.name}, law {m.get('law', '?')}, "
        f"resolver {m.get('resolver', '?')}"
    )


def _phases(results: Results, axes) -> None:
    """Shade the active controller's phases of a switching run on every panel."""
    ph = results.physics
    if ph is None or ph.controllers is None or ph.active is None or not len(ph.active):
        return
    t, active = results.t, np.asarray(ph.active)
    edges = np.flatnonzero(np.diff(active)) + 1
    starts = np.concatenate([[0], edges])
    ends = np.concatenate([edges, [len(active)]])
    shown = set()
    for a, b in zip(starts, ends, strict=True):
        index = int(active[a])
        if index < 0:
            continue
        colour = _PHASE_COLOURS[index % len(_PHASE_COLOURS)]
        name = ph.controllers[index]
        for ax in axes:
            label = name if (ax is axes[0] and name not in shown) else None
            ax.axvspan(t[a], t[min(b, len(t) - 1)], color=colour, alpha=0.08, label=label)
        shown.add(name)


def _finish(fig, ax, results: Results, path: Path) -> Path:
    """Grid, legends beside the panels, time axis, title; save and close."""
    _phases(results, list(ax.flat))
    for a in ax.flat:
        a.grid(alpha=0.3)
        if a.get_legend_handles_labels()[0]:
            a.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0)
    for a in ax[-1]:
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
    fig, ax = plt.subplots(2, 2, figsize=(14, 7), sharex=True)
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
    ax[1, 1].plot(t, np.degrees(results.e_ori), "k", label="angle")
    ax[1, 1].set_ylabel("orientation error angle [deg]")
    return _finish(fig, ax, results, path)


def _limit_lines(ax, t, lo: np.ndarray, hi: np.ndarray, colours, data: np.ndarray) -> None:
    """Each joint's limits, dashed in its colour, where they lie near the data (limits
    far outside the motion would only flatten the curves)."""
    span = np.nanmax(data) - np.nanmin(data) if data.size else 1.0
    near_lo, near_hi = np.nanmin(data) - span, np.nanmax(data) + span
    for i, colour in enumerate(colours):
        for value in (lo[i], hi[i]):
            if np.isfinite(value) and near_lo <= value <= near_hi:
                ax.axhline(value, color=colour, ls="--", lw=0.8, alpha=0.8)


def figure4(results: Results, path: Path) -> Path:
    """Figure 4: joint motion with the joints' limits, manipulability, condition number
    of J (log); for a QP run also its status and active bounds per step."""
    t, robot = results.t, results.robot
    rows = 3 if results.qp is not None else 2
    fig, ax = plt.subplots(rows, 2, figsize=(14, 3.5 * rows), sharex=True)
    colours = []
    for i, name in enumerate(robot.joint_names):
        (line,) = ax[0, 0].plot(t, results.q[:, i], label=name)
        ax[0, 1].plot(t, results.qd[:, i], color=line.get_color(), label=name)
        colours.append(line.get_color())
    _limit_lines(ax[0, 0], t, robot.q_min, robot.q_max, colours, results.q)
    _limit_lines(ax[0, 1], t, -robot.v_max, robot.v_max, colours, results.qd)
    over = results.limit_violations()["velocity_steps"]
    ax[0, 0].set_ylabel("joint position [rad]")
    ax[0, 0].set_title("joint positions (dashed: limits)")
    ax[0, 1].set_ylabel("joint velocity [rad/s]")
    ax[0, 1].set_title(f"joint velocity commands (dashed: limits; {over} steps over)")
    ax[1, 0].plot(t, results.manipulability, "k", label="w")
    ax[1, 0].set_ylabel("manipulability sqrt(det(J J^T))")
    cond = np.where(np.isfinite(results.cond), results.cond, np.nan)
    ax[1, 1].semilogy(t, cond, "k", label="cond(J)")
    # Ticks at 1, 2 and 5 of each decade, written as plain numbers (a narrow range would
    # otherwise show a single decade label).
    ax[1, 1].yaxis.set_major_locator(ticker.LogLocator(base=10.0, subs=(1.0, 2.0, 5.0)))
    ax[1, 1].yaxis.set_major_formatter(ticker.FuncFormatter(lambda v, _: f"{v:g}"))
    ax[1, 1].yaxis.set_minor_formatter(ticker.NullFormatter())
    ax[1, 1].set_ylabel("cond(J) = sigma_max / sigma_min")
    if results.qp is not None:
        from qpik.resolvers.qp.status import STATUS_NAMES

        ax[2, 0].step(t, results.qp.status, "k", where="post", label="status")
        ax[2, 0].set_yticks(list(STATUS_NAMES), list(STATUS_NAMES.values()))
        ax[2, 0].set_ylabel("QP status")
        ax[2, 1].step(t, results.qp.n_active, "k", where="post", label="active bounds")
        ax[2, 1].set_ylabel("active bounds")
    return _finish(fig, ax, results, path)


def write_figures(results: Results, out: Path) -> list[Path]:
    """Write ``figure3.png`` and ``figure4.png`` into ``out``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    return [figure3(results, out / "figure3.png"), figure4(results, out / "figure4.png")]
