"""Synthesis from Python: solve, its options, progress, stopping, and system dimensions."""

import inspect
import os
import signal
import threading

import numpy as np
import pytest

import handsynth as hs


def test_python_defaults_are_the_library_defaults():
    sig = inspect.signature(hs.solve)
    lib = hs.solve_defaults()
    assert set(lib) == set(sig.parameters) - {"task", "model", "progress"}
    for name, want in lib.items():
        got = sig.parameters[name].default
        if isinstance(want, list):
            got = list(got) if got is not None else []
        assert got == want, f"{name}: wrapper default {got!r}, library default {want!r}"


def test_solution_is_consistent_with_the_data(synthetic):
    """Checks the binding, not the solver's basin: a short solve, its outputs recomputed."""
    truth, q, task = synthetic
    seen = []
    sol = hs.solve(task, hs.nominal_hand(), restarts=0, restart_scales=[], max_iterations=10,
                   progress=seen.append)
    assert not sol.stopped and not sol.interrupted and sol.attempts == 1
    assert sol.angles.shape == (30, 26) and not sol.angles[0].any()
    assert sol.model.dof == 26 and sol.model.branches == task.branches
    # the reported RMS errors are those of the fitted model moved through the fitted angles
    pred = hs.fk_all(sol.model, sol.angles)
    d = np.linalg.norm(pred[1:, :, :3, 3] - task.poses[1:, :, :3, 3], axis=-1)
    assert sol.rms_position == pytest.approx(np.sqrt((d**2).mean()), rel=1e-9)
    ang = [
        hs.pose_distance(hs.DualQuat.from_matrix(pred[f, k]), hs.DualQuat.from_matrix(task.poses[f, k]))[0]
        for f in range(1, 30)
        for k in range(5)
    ]
    assert sol.rms_rotation == pytest.approx(np.sqrt(np.mean(np.square(ang))), rel=1e-4)
    assert sol.cost >= 0 and sol.seconds > 0
    assert sol.initial_rms_position > 0
    # one progress dict per LM iteration of every run
    assert len(seen) == sum(r["iterations"] for r in sol.runs) > 0
    assert set(seen[0]) == {"attempt", "run", "iteration", "cost", "lambda", "step_norm", "accepted", "seconds"}
    assert [p["cost"] for p in seen][-1] == pytest.approx(sol.runs[-1]["costs"][-1])
    r = sol.runs[0]
    assert r["costs"].shape == (r["iterations"],)
    assert r["termination"] in {"small_cost", "small_reduction", "small_step", "max_iterations", "stalled"}
    ident = sol.identifiability
    assert ident["parameters"] == 104 and 0 < ident["rank"] <= 104
    assert len(ident["std_devs"]) == 26
    names, dirs, poss = sol.axis_errors(hs.axes_at(truth, q[0]))
    assert names == sol.model.joint_names and dirs.shape == poss.shape == (26,)
    assert np.all(dirs >= 0) and np.all(dirs <= np.pi / 2 + 1e-12)
    with pytest.raises(hs.HandsynthError, match="25 rows for a solution of 26 joints"):
        sol.axis_errors(hs.axes_at(truth, q[0])[:25])
    assert "dof=26" in repr(sol)


def test_solve_recovers_a_generic_subject(synthetic):
    """30 frames, close to the minimal 27: the default strategy's first attempt ends at
    3.5e-3 mm (axes 0.43 rad off); an attempt from a scaled nominal hand recovers it."""
    truth, q, task = synthetic
    sol = hs.solve(task, hs.nominal_hand(), restarts=0)
    assert sol.rms_position < 1e-6, sol
    # 30 frames are more than the minimal 27: not square, the first exact fit ends the solve
    assert sol.exact_fits == (1 if sol.rms_position <= 1e-12 else 0), sol
    # the other exact fits: none off the minimal number of frames
    assert sol.alternatives == []
    names, dirs, poss = sol.axis_errors(hs.axes_at(truth, q[0]))
    assert dirs.max() < 1e-6 and poss.max() < 1e-5, sol


def test_progress_can_stop(synthetic):
    _, _, task = synthetic
    calls = []

    def stop_at_third(p):
        calls.append(p["iteration"])
        return len(calls) >= 3

    sol = hs.solve(task, hs.nominal_hand(), progress=stop_at_third, restarts=0)
    assert sol.stopped and not sol.interrupted
    assert len(calls) == 3
    assert sol.runs[-1]["termination"] == "stopped"
    assert np.isfinite(sol.rms_position)


def test_callback_exceptions_propagate(synthetic):
    _, _, task = synthetic

    def boom(p):
        raise RuntimeError("from the callback")

    with pytest.raises(RuntimeError, match="from the callback"):
        hs.solve(task, hs.nominal_hand(), progress=boom)


@pytest.mark.skipif(not hasattr(signal, "pthread_kill"), reason="needs pthread_kill")
def test_keyboard_interrupt_returns_the_best_so_far(synthetic, sigint_raises):
    _, _, task = synthetic
    main = threading.main_thread().ident
    sent = []

    def interrupt_once(p):
        if not sent:
            sent.append(p["iteration"])
            # what Ctrl-C does: SIGINT to the main thread, seen by the next signal check
            signal.pthread_kill(main, signal.SIGINT)

    sol = hs.solve(task, hs.nominal_hand(), progress=interrupt_once, restarts=0)
    assert sol.interrupted and sol.stopped
    assert np.isfinite(sol.cost)
    assert sum(r["iterations"] for r in sol.runs) <= 2


def test_keyboard_interrupt_from_the_callback_returns_the_best_so_far(synthetic):
    _, _, task = synthetic
    calls = []

    def interrupt_at_third(p):
        calls.append(p["cost"])
        if len(calls) == 3:
            raise KeyboardInterrupt

    sol = hs.solve(task, hs.nominal_hand(), progress=interrupt_at_third, restarts=0)
    assert sol.interrupted and sol.stopped and len(calls) == 3
    assert sum(r["iterations"] for r in sol.runs) == 3
    # the best so far: the cost after the last iteration the solver accepted
    assert sol.cost <= min(calls) * (1 + 1e-12)
    assert np.isfinite(sol.rms_position)


def test_options_are_checked(synthetic):
    _, _, task = synthetic
    hand = hs.nominal_hand()
    with pytest.raises(hs.HandsynthError, match="tolerance must be in"):
        hs.solve(task, hand, tolerance=2.0)
    with pytest.raises(hs.HandsynthError, match="jacobian: unknown variant `exact`, expected `analytic` or `fd`"):
        hs.solve(task, hand, jacobian="exact")
    # Every rule between options is the library's (SolveOptions::validate), checked before
    # the solve starts.
    with pytest.raises(hs.HandsynthError, match="only available with the dense solver"):
        hs.solve(task, hand, jacobian="fd")
    # The native function takes the options as they are: an unknown one is named.
    with pytest.raises(hs.HandsynthError, match='unknown option "tolerence"'):
        hs._native.solve(task, hand, tolerence=1e-3)
    with pytest.raises(hs.HandsynthError, match="max_iterations: invalid type"):
        hs.solve(task, hand, max_iterations="ten")
    with pytest.raises(hs.HandsynthError, match="prior schedule"):
        hs.solve(task, hand, prior_schedule=[])
    with pytest.raises(hs.HandsynthError, match=r"plateau reduction must be in \[0, 1\)"):
        hs.solve(task, hand, plateau_reduction=1.0)
    with pytest.raises(hs.HandsynthError, match=r"prior runs' plateau reduction must be in"):
        hs.solve(task, hand, prior_plateau_reduction=1.0)
    with pytest.raises(hs.HandsynthError, match=r"damping decrease factor must be in \(0, 1\)"):
        hs.solve(task, hand, lambda_decrease=1.0)
    d = hs.solve_defaults()
    assert d["lambda_decrease"] == pytest.approx(1.0 / 3.0)
    assert d["per_branch_starts"] is True and d["nearest_exact"] is True
    assert d["square_plain_pull"] is True
    assert d["plain_prior"] is False and d["prior_sigma"] == 1.0
    assert (d["prior_plateau_window"], d["prior_plateau_reduction"]) == (10, 1e-3)
    with pytest.raises(TypeError):
        hs.solve(task, hand, 1e-3)  # options are keyword-only


def test_too_few_frames_is_an_error(synthetic):
    truth, q, _ = synthetic
    short = hs.Task(truth.branches, hs.fk_all(truth, q[:10]))
    with pytest.raises(hs.HandsynthError, match="need at least 27 frames"):
        hs.solve(short, hs.nominal_hand())


def test_dims_reproduce_table_5_2():
    d = hs.dims(hs.nominal_hand())
    assert (d.branches, d.dof, d.min_frames, d.frames) == (5, 26, 27, 27)
    assert (d.nx0, d.nf0, d.nx, d.nf) == (780, 780, 832, 1092)
    assert abs(d.log10_bezout - 1058) < 1
    t = hs.tree_dims(3, [4, 4])
    assert (t.dof, t.min_frames, t.nx, t.nf) == (11, 45, 550, 726)
    s = hs.tree_dims(3, [5], common_solved=True)
    assert (s.dof, s.min_frames) == (5, 21)
    assert hs.tree_dims(3, [4]).min_frames is None  # 6 b <= r: never determined
    assert hs.dims(hs.nominal_hand(), frames=40).frames == 40
    assert "min_frames=Some(27)" not in repr(d) and "min_frames=27" in repr(d)


def test_range_penalty_and_inner_iterations_change_the_solve(synthetic):
    """The three options reach the library: switching the range penalty and the inner
    iterations off gives another path; inner iterations can only lower the starting cost
    (of the same attempt: no attempts from a scaled hand, whose lowest-cost one is kept)."""
    _, _, task = synthetic
    hand = hs.nominal_hand()
    kw = dict(max_iterations=3, prior_schedule=[1e-2, 0.0], restart_scales=[])
    default = hs.solve(task, hand, **kw)
    plain = hs.solve(task, hand, range_weight=0.0, inner_iterations=0, **kw)
    inner = hs.solve(task, hand, range_weight=0.0, inner_iterations=10, **kw)
    path = lambda s: [list(r["costs"]) for r in s.runs]
    assert path(default) != path(plain) != path(inner)
    assert inner.runs[0]["initial_cost"] <= plain.runs[0]["initial_cost"]
    assert hs.solve_defaults()["range_weight"] > 0 and hs.solve_defaults()["inner_iterations"] > 0


def test_range_and_inner_options_are_checked(synthetic):
    _, _, task = synthetic
    hand = hs.nominal_hand()
    for name, bad in [("range_weight", -1.0), ("range_weight", float("nan")), ("range_slack", -0.1)]:
        # The library's own message (SolveOptions::validate), e.g. "joint-range weight must
        # be finite and non-negative, got -1".
        with pytest.raises(ValueError, match=f"must be (finite and non-negative, got .*{name}|a finite number)"):
            hs.solve(task, hand, **{name: bad})
    with pytest.raises(hs.HandsynthError, match="the iteration limit must be at least 1"):
        hs.solve(task, hand, max_iterations=0, inner_iterations=0)
    with pytest.raises(hs.HandsynthError, match="inner_iterations: invalid value"):
        hs.solve(task, hand, inner_iterations=-1)


def test_posterior_fit_and_its_options(synthetic):
    """posterior=True adds the maximum a posteriori fit under the variability prior (here
    after a short least-squares run, whose residual gives the noise estimate)."""
    _, _, task = synthetic
    short = dict(restarts=0, restart_scales=[], axis_hops=0, angle_starts=0, max_iterations=30)
    sol = hs.solve(task, hs.nominal_hand(), **short)
    assert sol.posterior is None
    sol = hs.solve(task, hs.nominal_hand(), posterior=True, **short)
    p = sol.posterior
    assert isinstance(p, dict), p
    assert p["fitted"] is True and p["reason"] is None
    assert p["pose_noise"] > 0 and not p["noise_given"]
    assert p["angles"].shape == sol.angles.shape
    assert p["model"].dof == 26
    stds = p["identifiability"]["std_devs"]
    assert len(stds) == 26 and all(s[2] is None or s[2] > 0 for s in stds)
    # Not fitted (here: the solve is stopped at once): the same dict, with the reason.
    stopped = hs.solve(task, hs.nominal_hand(), posterior=True, progress=lambda p: True, **short)
    q = stopped.posterior
    assert isinstance(q, dict) and set(q) == set(p), q
    assert q["fitted"] is False and "stopped" in q["reason"] and q["model"] is None
    given = hs.solve(task, hs.nominal_hand(), posterior=True, pose_noise=0.3, **short)
    assert given.posterior["noise_given"] and given.posterior["pose_noise"] == 0.3
    with pytest.raises(ValueError, match="give posterior=true too"):
        hs.solve(task, hs.nominal_hand(), plain_prior=True, variability=[0.1, 0.03, 1.0], **short)
    with pytest.raises(hs.HandsynthError, match="sigma"):
        hs.solve(task, hs.nominal_hand(), prior_sigma=0.0, **short)
    with pytest.raises(ValueError, match="expected 3"):
        hs.solve(task, hs.nominal_hand(), posterior=True, variability=[0.1, 0.03], **short)
    with pytest.raises(ValueError, match="pose noise"):
        hs.solve(task, hs.nominal_hand(), pose_noise=-1.0, **short)


def test_solve_keywords_are_the_library_options(synthetic):
    """The keywords of solve() are the library's option names (OPTION_KEYS, whose defaults
    solve_defaults() gives), so neither can gain or lose one alone; every linear solver the
    option's doc names is accepted."""
    params = set(inspect.signature(hs.solve).parameters) - {"task", "model", "progress"}
    assert params == set(hs.solve_defaults()), params ^ set(hs.solve_defaults())
    assert params == set(hs.solve_option_docs())
    _, _, task = synthetic
    for linear in ("schur", "schur-qr", "dense"):
        assert f'"{linear}"' in hs.solve_option_docs()["linear"]
    sol = hs.solve(task, hs.nominal_hand(), linear="schur-qr", max_iterations=2,
                   prior_schedule=[0.0], restart_scales=[], angle_starts=0, axis_hops=0)
    assert np.isfinite(sol.cost)


def test_solve_passes_every_keyword_on_as_before(synthetic):
    """The wrapper passes its keywords on generically: sequences of any kind (tuples, numpy
    arrays, generators) as lists, an unknown keyword a TypeError, a wrong type an error
    naming the option."""
    _, _, task = synthetic
    hand = hs.nominal_hand()
    short = dict(max_iterations=2, restart_scales=(), angle_starts=0, axis_hops=0, holdout_folds=0)
    sol = hs.solve(task, hand, prior_schedule=np.array([0.0]), hop_sizes=(x for x in [1.0]),
                   stages=(("index",),), **short)
    assert np.isfinite(sol.cost)
    with pytest.raises(TypeError, match="tolerence"):
        hs.solve(task, hand, tolerence=1e-3)
    with pytest.raises(ValueError, match="max_iterations"):
        hs.solve(task, hand, max_iterations="ten")
    # as before the wrapper was generic: a stage given as a string is its letters
    with pytest.raises(ValueError, match="unknown branch `m`"):
        hs.solve(task, hand, stages=[["index"], "middle"])
