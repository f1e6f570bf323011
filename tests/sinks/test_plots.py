"""The seed's Figures 3 and 4: written, and a QP run gets its diagnostics row."""

from __future__ import annotations

import matplotlib.image as mpimg

from qpik import load_task
from qpik.sinks.plots import write_figures


def test_figures_are_written_and_a_qp_run_adds_a_row(tmp_path):
    """figure3.png and figure4.png for a closed-form and a QP run; the QP run's Figure 4
    is a row taller (status and active bounds)."""
    closed = write_figures(load_task("ur10_seed").run(), tmp_path / "cf")
    qp = write_figures(load_task("ur10_seed_qp").run(), tmp_path / "qp")
    assert [p.name for p in closed] == ["figure3.png", "figure4.png"]
    h_closed = mpimg.imread(closed[1]).shape[0]
    h_qp = mpimg.imread(qp[1]).shape[0]
    assert h_qp > 1.4 * h_closed


def test_a_switching_run_plots_its_phases(tmp_path):
    """The scripted physics run writes its figures (with the controller phases shaded)."""
    paths = write_figures(load_task("ur10_physics_switching").run(), tmp_path)
    assert all(p.stat().st_size > 10_000 for p in paths)
