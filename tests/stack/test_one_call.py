"""A stack's step in one compiled call (qpik.stack.one_call, qpik.stack._step): the same
commands as the separate calls to the last bit, bounds active or not, QP or closed form,
with acceleration limits; the stacks with a piece in Python take the separate calls; a
failure is named the same either way."""

from __future__ import annotations

import numpy as np
import pytest

from qpik.config import read_task_dict
from qpik.errors import NonFiniteCommand, SingularConfiguration
from qpik.paths import data_dir
from qpik.task import load_task


def _task(name: str, **changes) -> dict:
    data = read_task_dict(data_dir("tasks") / f"{name}.yaml")
    data.update(changes)
    return data


ONE_FRAME = [{"name": "tool", "type": "frame", "target": "path"}]
LIMITS = {"position": True, "velocity": True, "margin": 0.0}
CASES = {
    # Three strict levels (tool position, elbow height, posture), DAQP.
    "sawyer_stack_qp": _task("sawyer_stack_qp"),
    # The same tasks, the closed form alone.
    "sawyer_stack_pinv": _task("sawyer_stack_qp", resolver={"name": "pinv"}, constraints=None),
    # One frame task driven into the elbow's limit: bounds active for hundreds of steps.
    "ur10_elbow_limit": _task(
        "ur10_elbow_limit_qp", tasks=ONE_FRAME, resolver={"name": "qp", "limits": LIMITS}
    ),
    # The Euler law (Eq. 3-5) through the seed's representation singularities, closed form
    # (the square A's LU, Eq. 4, in one call as in the set-up).
    "ur10_euler": _task("ur10_euler", tasks=ONE_FRAME, resolver={"name": "pinv"}),
    # One frame task on the redundant Sawyer, closed form (Eq. 7): the lone level's own
    # closed form in one call (A^T (A A^T)^-1 b), the whole set-up in separate calls.
    "sawyer_pinv": _task("sawyer_seed", tasks=ONE_FRAME, resolver={"name": "pinv"}),
    # The seed's J^-1 on the UR10 (Eq. 4), its rank proved in the kernel.
    "ur10_inverse": _task("ur10_seed", tasks=ONE_FRAME),
    # Eq. 6 as a stack: the tool, and the manipulability gradient (Eq. 10) a level below.
    "sawyer_seed": _task(
        "sawyer_seed",
        tasks=[*ONE_FRAME, {"name": "w", "type": "objective", "objective": "manipulability"}],
        resolver={"name": "pinv"},
    ),
    # With acceleration limits low enough to bind: the box after the previous command.
    "fr3_square": _task(
        "fr3_square",
        tasks=ONE_FRAME,
        resolver={
            "name": "qp",
            "limits": {"position": True, "velocity": True, "acceleration": 0.5},
        },
    ),
}


def _run(data: dict, one_call: bool):
    task = load_task(data)
    resolver = task.controller.resolver
    if not one_call:
        resolver.one_call = None
    statuses = []
    solve = resolver.solve

    def solve_and_keep(q, sample):
        out = solve(q, sample)
        statuses.append(resolver.level_status.copy())
        return out

    resolver.solve = solve_and_keep
    return task.run(), np.array(statuses)


@pytest.mark.parametrize("name", CASES)
def test_one_call_gives_the_separate_calls_commands_to_the_bit(name):
    """The run in one call and in separate calls: every command equal to the bit, every
    level's status equal at every step (bounds active in some steps of the QP cases: on
    the Sawyer's levels with free directions left, so that their second solve, with the
    small mu, runs too)."""
    data = CASES[name]
    assert load_task(data).controller.resolver.one_call is not None
    fast, fast_status = _run(data, True)
    slow, slow_status = _run(data, False)
    assert np.array_equal(fast.qd, slow.qd)
    assert np.array_equal(fast_status, slow_status)
    limited = np.count_nonzero(fast_status == 1, axis=0)  # (STATUS_LIMITED: a bound active)
    assert np.all(
        limited >= {"sawyer_stack_qp": 5, "ur10_elbow_limit": 20, "fr3_square": 20}.get(name, 0)
    )


@pytest.mark.parametrize(
    "changes",
    [
        {"compiled": False},  # each task's own rows
        {"resolver": {"name": "qp", "backend": "qpsolvers"}},  # another solver's call
        {
            "tasks": [
                *ONE_FRAME,
                {"name": "m", "type": "objective", "objective": "condition"},
            ]
        },  # a task with no compiled rows
    ],
)
def test_a_stack_with_a_piece_in_python_takes_the_separate_calls(changes):
    """A stack with a task computed in Python, or a solver other than DAQP's C path, runs
    the separate calls (and still runs)."""
    task = load_task(_task("ur10_seed_qp", **{"tasks": ONE_FRAME, **changes}))
    assert task.controller.resolver.one_call is None
    assert task.run().summary()["steps"] > 0


@pytest.mark.parametrize("one_call", [True, False])
def test_a_failure_is_named_the_same_in_one_call(one_call):
    """Joints that are not finite: the task named, no command; an angle-axis task whose
    goal is half a turn away: the singular L named (Eq. 18) - both either way."""
    task = load_task(_task("ur10_seed_qp", tasks=ONE_FRAME))
    c = task.controller
    if not one_call:
        c.resolver.one_call = None
    sample = task.reference.sample(0)
    q = task.q0.copy()
    c.step(q, sample)
    q[2] = np.nan
    with pytest.raises(NonFiniteCommand, match="task 'tool' has non-finite rows"):
        c.step(q, sample)
    law = {"name": "angle_axis", "gain": 5.0}
    task = load_task(_task("ur10_seed_qp", tasks=ONE_FRAME, law=law))
    c = task.controller
    assert (c.resolver.one_call is not None) is True
    if not one_call:
        c.resolver.one_call = None
    c.robot.update(task.q0)
    far = sample.__class__.from_pose(c.robot.position, -np.roll(c.robot.quat(), 1))
    with pytest.raises(SingularConfiguration, match="L matrix"):
        c.step(task.q0, far)


@pytest.mark.parametrize("name", ["ur10_elbow_limit_qp", "ur10_seed_qp"])
def test_a_lone_strict_level_skips_the_set_up_and_gives_the_whole_paths_figures(name):
    """One strict level with every joint free (the single task as a stack of one) is
    solved by its equality form alone, without the set-up of the closed form
    (``SOLVED_ALONE``), and its twin computed when asked: command, level status and
    closed-form twin are those of the whole path to the last bit; where the box makes the
    equality infeasible (the elbow driven into its limit) the whole path runs. (On a bound
    with the equality feasible, the redundant Sawyer's, test_resolver's
    test_a_strict_level_meets_its_rows_exactly_where_a_bound_binds.) The whole path is taken here by a posture level below the UR10's six-row tool: it
    leaves no free direction, so it adds nothing, but the one-level shortcut does not
    apply to two levels."""
    from qpik.stack._levels import SOLVED_ALONE

    posture = {"name": "rest", "type": "posture", "gain": 1.0, "priority": 1}
    data = _task(name, tasks=ONE_FRAME, resolver={"name": "qp", "limits": LIMITS})
    alone = load_task(data)
    whole = load_task({**data, "tasks": [*ONE_FRAME, posture]})
    codes: dict[str, list[int]] = {"alone": [], "whole": []}
    for label, task in (("alone", alone), ("whole", whole)):
        one = task.controller.resolver.one_call
        run = one.run

        def counted(*args, run=run, label=label):
            code = run(*args)
            codes[label].append(code)
            return code

        one.run = counted
    cfs = {"alone": [], "whole": []}
    for label, task in (("alone", alone), ("whole", whole)):
        resolver = task.controller.resolver
        solve = resolver.solve

        def twinned(*args, solve=solve, resolver=resolver, label=label):
            qd = solve(*args)
            cfs[label].append(
                (qd.copy(), resolver.level_status[0], resolver.last_closed_form.copy())
            )
            return qd

        resolver.solve = twinned
        task.run()
    # (the rest, where the equality is infeasible in the box, take the whole path)
    alone_share = codes["alone"].count(SOLVED_ALONE) / len(codes["alone"])
    assert alone_share > 0.5 and set(codes["alone"]) <= {SOLVED_ALONE, -1}, alone_share
    assert SOLVED_ALONE not in codes["whole"]
    a, w = cfs["alone"], cfs["whole"]
    assert len(a) == len(w) > 100
    for (qa, sa, ca), (qw, sw, cw) in zip(a, w, strict=True):
        np.testing.assert_array_equal(qa, qw)
        np.testing.assert_array_equal(ca, cw)
        assert sa == sw
    if name == "ur10_elbow_limit_qp":  # the elbow held at its limit: relaxed, the whole path
        assert codes["alone"].count(-1) > 10


@pytest.mark.parametrize("name", ["ur10_inverse", "sawyer_pinv"])
def test_a_lone_closed_form_of_full_rank_ends_in_the_kernel(name):
    """A single task's ``inverse`` or ``pinv`` (Eq. 4, 7), its rows proved of full rank in
    the kernel, ends there (``SOLVED_ALONE``: no rank left to check in Python) at every
    step of the seed path, which stays clear of the singularities; the closed-form twin
    is the command itself, and each level's status the closed form's."""
    from qpik.stack._levels import SOLVED_ALONE
    from qpik.stack.level import STATUS_CLOSED_FORM

    task = load_task(CASES[name])
    resolver = task.controller.resolver
    seen: list[bool] = []

    def check(code: int, qd: np.ndarray) -> None:
        seen.append(
            bool(np.array_equal(resolver.last_closed_form, qd))
            and bool(np.all(resolver.level_status == STATUS_CLOSED_FORM))
        )

    codes = _run_watched(task, check)
    assert len(codes) > 100 and set(codes) == {SOLVED_ALONE}
    assert all(seen)


def test_the_one_call_keeps_alive_all_its_table_points_at(tmp_path):
    """The one call's address table points at buffers, MuJoCo's data and DAQP's C
    workspaces: a OneCall kept alone, its task, controller and resolver collected, still
    steps to the same commands as a live task's, bounds active (DAQP called). In a child
    process, since memory freed under the table would end it with a signal."""
    import subprocess
    import sys
    import textwrap

    script = textwrap.dedent(
        """
        import gc, json, sys
        import numpy as np
        from qpik.task import load_task

        data = json.loads(sys.argv[1])
        def states(task):
            ref, c, q = task.reference, task.controller, task.q0.copy()
            out = []
            for k in range(len(ref)):
                c.at_step(k)
                qd = c.step(q, ref.sample(k)).copy()
                out.append((q.copy(), ref.sample(k), qd))
                q = q + qd * ref.dt
            return out
        live = states(load_task(data))
        task = load_task(data)
        resolver = task.controller.resolver
        one, qd = resolver.one_call, resolver._qd  # (the buffer the step writes)
        del task, resolver
        gc.collect()
        for k, (q, sample, expected) in enumerate(live):
            one.run(q, sample, k > 0)
            assert np.array_equal(qd, expected), f"step {k}: a command differs"
        print("ok", len(live))
        """
    )
    import json

    data = CASES["ur10_elbow_limit"]
    proc = subprocess.run(
        [sys.executable, "-c", script, json.dumps(data)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, (proc.returncode, proc.stderr[-2000:])
    assert proc.stdout.startswith("ok"), proc.stdout


def test_a_redundant_arms_lone_strict_level_is_its_closed_form_where_no_bound_binds():
    """The Sawyer's single task as a QP (6 rows, 7 joints): its lone strict level reuses
    the rank proof's Cholesky factor of A A^T for the equality form's A^T (A A^T)^-1 b
    (Eq. 7), so on every step solved so with no bound active the command is the closed
    form the whole set-up computes (the twin), to the last bit."""
    from qpik.stack._levels import SOLVED_ALONE
    from qpik.stack.level import STATUS_OK

    task = load_task(
        _task("sawyer_seed_qp", tasks=ONE_FRAME, resolver={"name": "qp", "limits": LIMITS})
    )
    resolver = task.controller.resolver
    free_steps: list[bool] = []

    def check(code: int, qd: np.ndarray) -> None:
        if code == SOLVED_ALONE and resolver.level_status[0] == STATUS_OK:
            free_steps.append(bool(np.array_equal(qd, resolver.last_closed_form)))

    _run_watched(task, check)
    assert len(free_steps) > 100 and all(free_steps)


def _run_watched(task, check) -> list[int]:
    """Run ``task``, calling ``check(code, qd)`` after each step's solve with the one-call
    step's return code and the command; the codes of every step."""
    resolver = task.controller.resolver
    one, codes = resolver.one_call, []
    run, solve = one.run, resolver.solve

    def counted(*args):
        codes.append(run(*args))
        return codes[-1]

    def checked(*args):
        qd = solve(*args)
        check(codes[-1], qd)
        return qd

    one.run, resolver.solve = counted, checked
    task.run()
    return codes
