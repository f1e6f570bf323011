"""How a run's recording is shown: the viewer's layout (the blueprint) and the viewer's
own process."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from qpik.record.results import Results

__all__ = ["blueprint", "open_viewer"]


def blueprint(labels: list[str], first: Results) -> Any:
    """3D view beside tabs: Figure 3, Figure 4 (joint positions and velocity commands,
    manipulability, cond), the QP's diagnostics for a QP run, the switch log of a
    scripted run."""
    import rerun.blueprint as rrb

    def plots(title: str, key: str) -> rrb.TimeSeriesView:
        return rrb.TimeSeriesView(
            name=title, origin="/", contents=[f"/{lb}/plots/{key}" for lb in labels]
        )

    head = labels[0]
    tabs = [
        rrb.Vertical(
            plots("position error [m] (Fig. 3)", "e_pos"),
            plots("orientation error [rad] (Fig. 3)", "e_ori"),
            name="Figure 3",
        ),
        rrb.Vertical(
            rrb.TimeSeriesView(name=f"joints [rad] ({head}, Fig. 4)", origin=f"/{head}/plots/q"),
            rrb.TimeSeriesView(
                name=f"joint velocity commands [rad/s] ({head}, Fig. 4)",
                origin=f"/{head}/plots/qd",
            ),
            plots("manipulability (Fig. 4)", "manipulability"),
            plots("cond(J) (Fig. 4)", "cond"),
            name="Figure 4",
        ),
    ]
    if first.qp is not None:
        tabs.append(
            rrb.Vertical(
                plots(
                    "QP status (0 ok, 1 limited, 2 fallback, 3 failed, 4 recovering, 5 collision)",
                    "qp/status",
                ),
                plots("active bounds", "qp/n_active"),
                plots("QP vs closed form, relative difference", "qp/qd_diff_rel"),
                name="QP",
            )
        )
    if first.collision is not None:
        tabs.append(
            rrb.Vertical(
                plots("closest geom pair distance [m]", "collision/min_distance"),
                plots("minimum distance kept [m]", "collision/minimum"),
                name="collision",
            )
        )
    if first.safety is not None:
        tabs.append(
            rrb.Vertical(
                plots("safety status (safety column of steps.csv)", "safety/status"),
                plots("safety scale", "safety/scale"),
                name="safety",
            )
        )
    ph = first.physics
    if ph is not None and ph.controllers is not None:
        tabs.append(
            rrb.Vertical(
                rrb.TextLogView(name="controller switches", origin=f"/{head}/switches"),
                plots("active controller (index)", "physics/active_controller"),
                name="switching",
            )
        )
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(name="arm", origin="/"),
            rrb.Tabs(*tabs),
            column_shares=[3, 2],
        ),
        collapse_panels=False,
    )


def open_viewer(path: Path, wait: float = 2.0) -> str | None:
    """Start the Rerun viewer that rerun-sdk installs on the recording ``path``, in its
    own process. Returns None when it runs, else why it could not start (no display, no
    viewer, or the viewer exiting within ``wait`` seconds)."""
    import os
    import subprocess
    import sys

    if sys.platform.startswith("linux") and not (
        os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    ):
        return "no display: DISPLAY and WAYLAND_DISPLAY are not set"
    try:
        proc = subprocess.Popen(
            [sys.executable, "-m", "rerun", str(path)],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            start_new_session=True,
        )
    except OSError as exc:
        return f"cannot run the viewer: {exc.strerror}"
    try:
        code = proc.wait(timeout=wait)
    except subprocess.TimeoutExpired:
        return None  # still running: the viewer is up
    return f"the viewer exited with code {code}"
