"""Every shipped task still gives the figures checked in at tests/data/shipped_figures.json
(errors, manipulability, cond, joint speeds, limit-violation and QP status counts): a
refactoring that changes behaviour fails here, a change of processor does not.

The rule, written once (:func:`tolerance`): a figure may differ from its stored value by
an absolute tolerance in its own unit plus 1e-9 of its value; counts, statuses and names
compare exactly. The last digits of these figures depend on the floating-point path: numba
compiles the kernels for the host processor (vector width, fused multiply-add), numpy and
OpenBLAS pick their SIMD kernels at run time. So a tolerance relative to a micro-radian
would hold only on processors like the one the table was made on.

The tolerances come from the measured spread (``python tests/golden.py --spread`` writes
tests/data/golden_spread.json): every shipped task recomputed in fresh processes under
numba's generic target and numba off, AMD Zen's and Haswell's targets (numba, numpy
without AVX-512, OpenBLAS), numpy's SSE baseline and OpenBLAS's Sandy Bridge and Nehalem
kernels. The largest deviations from the stored table, measured on an AMD EPYC on
2026-12-25 (the table made there, after orientation errors became accurate near zero;
on an AVX-512 Xeon before, with the same bounds but the angles' 3.4e-9):

- positions: 1.5e-10 m (``sawyer_singular_start``), 4.5e-11 m (``ur10_open_loop``),
  otherwise under 1e-11 m: tolerance 1e-9 m;
- angles: 7.4e-9 rad (``sawyer_singular_start.max_e_ori``, OpenBLAS's Sandy Bridge
  kernels; 5.5e-9 before that task ran as a stack of one, 2026-12-25), 1.1e-9 rad
  (``ur10_open_loop`` position_worst, an open-loop drift), 7e-11 rad otherwise: tolerance
  1.5e-8 rad (1.2e-8 before; 1e-8 while the Xeon's 3.4e-9 was the largest);
- joint speeds: 9.7e-12 rad/s (1.5e-11 on the Xeon): tolerance 1e-9 rad/s;
- manipulability: 3.2e-15 absolute (``fr3_square``): tolerance 1e-12; cond(J): within
  the 1e-9 relative part;
- counts (steps, limit-violation steps, QP statuses, collision steps): never moved.

One figure is a finding, not noise: ``sawyer_singular_start.max_cond`` is 1.07e17 and moved
by 2.1e14. That start is exactly singular, so sigma_min is rounding (about 1e-16 of
sigma_max) and cond(J) = sigma_max / sigma_min is the inverse of a rounding error. A cond
above :data:`SINGULAR_COND` is compared for what is stable about it: both are singular.
The singular start is also why that task's angles move most: its first commands
amplify rounding by the same conditioning before the feedback damps it out.
"""

from __future__ import annotations

import json
import math

import pytest
from golden import SPREAD, TABLE, compute_one, figures, shipped_tasks

EXPECTED = json.loads(TABLE.read_text())
MEASURED = json.loads(SPREAD.read_text())

#: The absolute tolerance of each figure, by its last name, in the figure's own unit.
ABSOLUTE = {
    # [m]
    "max_e_pos": 1e-9,
    "rms_e_pos": 1e-9,
    "final_e_pos": 1e-9,
    "min_distance": 1e-9,
    "minimum_distance": 1e-9,
    # [rad]
    "max_e_ori": 1.5e-8,
    "rms_e_ori": 1.5e-8,
    "final_e_ori": 1.5e-8,
    "position_worst": 1e-8,
    # [rad/s]
    "max_joint_speed": 1e-9,
    "velocity_worst": 1e-9,
    # [1] (m^k, the product of the singular values)
    "min_manipulability": 1e-12,
    # [1] cond(J): the relative part only
    "max_cond": 0.0,
}
#: Relative part of every tolerance.
RELATIVE = 1e-9
#: cond(J) above this is singular: sigma_min is at the rounding floor (1e-16 sigma_max
#: times a few thousand), and its digits are noise.
SINGULAR_COND = 1e12


def tolerance(figure: str, want: float) -> float:
    """How far ``figure`` (a dotted name whose last part is in :data:`ABSOLUTE`) may move
    from its stored value ``want``, in the figure's unit."""
    return ABSOLUTE[figure.rsplit(".", 1)[-1]] + RELATIVE * abs(want)


def _compare(got, want, where: str) -> None:
    if isinstance(want, dict):
        assert set(got) == set(want), f"{where}: keys {sorted(got)} != {sorted(want)}"
        for key in want:
            _compare(got[key], want[key], f"{where}.{key}")
    elif isinstance(want, float) and isinstance(got, float):
        if where.endswith(".max_cond") and want > SINGULAR_COND:
            assert got > SINGULAR_COND, f"{where}: {got} is not singular, as {want} was"
            return
        tol = tolerance(where, want)
        assert math.isfinite(got) and abs(got - want) <= tol, (
            f"{where}: {got} != {want} (off by {abs(got - want):.3g}, tolerance {tol:.3g})"
        )
    else:
        assert got == want, f"{where}: {got} != {want}"


def test_every_shipped_task_has_figures():
    """The table covers exactly the shipped tasks."""
    assert sorted(p.stem for p in shipped_tasks()) == sorted(EXPECTED)


@pytest.mark.parametrize("task", sorted(EXPECTED))
def test_shipped_task_figures_are_unchanged(task, shipped_run):
    """The task's accuracy figures, from the summary.json that ``qpik run`` wrote (the run
    the CLI's tests check too), equal the checked-in ones within their tolerances."""
    out, _ = shipped_run(task)
    _compare(figures(json.loads((out / "summary.json").read_text())), EXPECTED[task], task)


def test_the_tolerances_hold_the_measured_spread_twice_over():
    """Every figure's measured spread across processors' floating-point paths is at most
    half its tolerance (a singular cond aside), and every count stayed exact: a spread
    measured again after a change of code or dependencies must still fit with margin."""
    assert set(MEASURED) >= {
        f"{task}.{key}" for task, figs in EXPECTED.items() for key in figs if key == "steps"
    }
    for figure, row in MEASURED.items():
        task, rest = figure.split(".", 1)
        want = EXPECTED[task]
        for part in rest.split("."):
            want = want[part]
        if isinstance(want, float):
            if figure.endswith(".max_cond") and want > SINGULAR_COND:
                continue
            assert row["deviation"] <= tolerance(figure, want) / 2, (figure, row)
        else:
            assert row["deviation"] == 0.0, (figure, row)


@pytest.mark.parametrize(
    ("task", "field", "value"),
    [
        ("ur10_seed", "law.gain.position", 10.0 * (1 + 1e-6)),  # one part in a million
        ("ur10_seed_qp", "law.gain", 10.0 * (1 + 1e-6)),
        ("sawyer_singular_start", "safety.lower_singularity_threshold", 17.0 * (1 + 1e-6)),
        ("ur10_obstacle", "collision.minimum_distance", 0.02 * (1 + 1e-6)),
    ],
)
def test_a_change_of_one_part_in_a_million_fails_the_comparison(task, field, value):
    """The tolerances are not so wide that a real change passes: a gain, or a safety
    threshold, changed by one part in 1e6 moves some figure past its tolerance (the gains
    move final_e_pos by 1.26e-9 m, against 1e-9 m allowed and a spread of 1e-11 m)."""
    got = compute_one(task, {field: value})
    with pytest.raises(AssertionError):
        _compare(got, EXPECTED[task], task)
