"""The hybrid GA from Python: exact solutions, determinism, stopping, checkpoints, options."""

import inspect
import signal
import threading

import numpy as np
import pytest

import handsynth as hs

FINGERS = ["index", "middle"]


@pytest.fixture(scope="module")
def index_middle():
    """A random generic subject's index and middle fingers (r = 11, b = 2) in 45 frames, the
    fewest that determine this sub-problem (thesis Table 5.2), exact poses."""
    truth = hs.random_subject(hs.nominal_hand(), seed=5).select_branches(FINGERS)
    assert hs.dims(truth).min_frames == 45
    return hs.generate_task(truth, poses=45, seed=5)


# Short runs: few LM iterations per individual, no stop at the target, so that every run
# does the same amount of work whatever the machine.
SHORT = dict(population=6, local_iterations=5, stop_at_target=False, checkpoint_seconds=None)


def test_python_defaults_are_the_library_defaults():
    sig = inspect.signature(hs.solve_ga)
    lib = hs.solve_ga_defaults()
    assert set(lib) == set(sig.parameters) - {"task", "progress"}
    for name, want in lib.items():
        got = sig.parameters[name].default
        assert got == want, f"{name}: wrapper default {got!r}, library default {want!r}"


def test_finds_an_exact_solution_from_a_random_start(index_middle):
    seen = []
    res = hs.solve_ga(index_middle, seed=1, time_limit=120, progress=seen.append)
    assert res.solved and res.termination == "target_reached", res
    assert res.fitness >= 1e12 and res.error == pytest.approx(1 / res.fitness, rel=1e-12)
    assert not res.interrupted
    # the mechanism reproduces the data: its forward kinematics through its angles are the
    # measured poses (an exact solution of the design equations, eq. 4.29)
    m = res.model
    assert m.branches == FINGERS and m.dof == 11
    assert res.angles.shape == (45, 11) and not res.angles[0].any()
    pred = hs.fk_all(m, res.angles)
    err = np.linalg.norm(pred[:, :, :3, 3] - index_middle.poses[:, :, :3, 3], axis=-1)
    assert err.max() < 1e-4, err.max()
    # archive: exact, distinct, best first
    assert 1 <= len(res.solutions) <= res.distinct_solutions
    errs = [s.error for s in res.solutions]
    assert errs == sorted(errs) and errs[0] == pytest.approx(res.error)
    assert all(s.fitness >= 1e12 and s.hits >= 1 for s in res.solutions)
    assert res.solutions[0].model.dof == 11 and res.solutions[0].angles.shape == (45, 11)
    # history: one row per generation from 0, as numpy arrays, and one progress call each
    h = res.history
    assert set(h) == {"generation", "best_fitness", "mean_fitness", "best_error", "archived", "seconds"}
    n = res.generations + 1
    assert all(isinstance(v, np.ndarray) and v.shape == (n,) for v in h.values())
    assert list(h["generation"]) == list(range(n))
    assert h["best_fitness"][-1] == pytest.approx(res.fitness)
    assert np.all(np.diff(h["seconds"]) >= 0)
    assert [p["generation"] for p in seen] == list(range(1, n))
    assert seen[-1]["best_fitness"] == h["best_fitness"][-1]
    assert res.options["population"] == 20 and res.options["local_search"] is True
    assert set(res.options) < set(hs.solve_ga_defaults())
    assert "termination=target_reached" in repr(res)
    # axis errors against the subject (an exact solution from a random start need not be
    # the subject, thesis Fig. 5.2, so only their form is checked here)
    truth = hs.axes_at(index_middle.truth_model, index_middle.truth_angles[0])
    for r in (res, res.solutions[0]):
        names, dirs, poss = r.axis_errors(truth)
        assert names == m.joint_names and dirs.shape == poss.shape == (11,)
        assert np.all((dirs >= 0) & (dirs <= np.pi / 2 + 1e-12)) and np.all(poss >= 0)
    with pytest.raises(hs.HandsynthError, match="10 rows for a solution of 11 joints"):
        res.axis_errors(truth[:10])


def test_same_seed_same_result_whatever_the_threads(index_middle):
    runs = [hs.solve_ga(index_middle, seed=7, generations=2, threads=t, **SHORT) for t in (1, 2, 1)]
    a = runs[0]
    for b in runs[1:]:
        assert b.error == a.error
        np.testing.assert_array_equal(b.angles, a.angles)
        np.testing.assert_array_equal(b.model.axes, a.model.axes)
        for k in ("best_fitness", "mean_fitness", "best_error", "archived"):
            np.testing.assert_array_equal(b.history[k], a.history[k])
    other = hs.solve_ga(index_middle, seed=8, generations=2, **SHORT)
    assert other.history["mean_fitness"][0] != a.history["mean_fitness"][0]


def test_keyboard_interrupt_from_the_callback_returns_the_best_so_far(index_middle):
    calls = []

    def interrupt_after_two(p):
        calls.append(p["generation"])
        if len(calls) == 2:
            raise KeyboardInterrupt

    res = hs.solve_ga(index_middle, seed=3, generations=50, progress=interrupt_after_two, **SHORT)
    assert calls == [1, 2]
    assert res.interrupted and res.termination == "interrupted"
    assert res.generations == 2 and len(res.history["best_error"]) == 3
    # the best so far: the best individual of every generation seen
    assert res.error == res.history["best_error"].min()
    assert np.isfinite(res.error) and res.model.dof == 11


@pytest.mark.skipif(not hasattr(signal, "pthread_kill"), reason="needs pthread_kill")
def test_ctrl_c_stops_the_run(index_middle, sigint_raises):
    main = threading.main_thread().ident

    def sigint_once(p):
        if p["generation"] == 1:
            # what Ctrl-C does: SIGINT to the main thread, which polls for it while the GA runs
            signal.pthread_kill(main, signal.SIGINT)

    res = hs.solve_ga(index_middle, seed=3, generations=50, progress=sigint_once, **SHORT)
    assert res.interrupted and res.termination == "interrupted"
    assert 1 <= res.generations <= 3, res.generations


def test_progress_can_stop_and_exceptions_propagate(index_middle):
    res = hs.solve_ga(index_middle, seed=3, generations=50, progress=lambda p: p["generation"] >= 2, **SHORT)
    assert res.termination == "interrupted" and not res.interrupted and res.generations == 2

    def boom(p):
        raise RuntimeError("from the GA callback")

    with pytest.raises(RuntimeError, match="from the GA callback"):
        hs.solve_ga(index_middle, generations=5, progress=boom, **SHORT)


def test_checkpoint_resume_continues_exactly(index_middle, tmp_path):
    ck = tmp_path / "ga.json"
    whole = hs.solve_ga(index_middle, seed=4, generations=4, **SHORT)
    first = hs.solve_ga(index_middle, seed=4, generations=2, checkpoint=ck, **SHORT)
    assert ck.is_file() and first.generations == 2
    rest = hs.solve_ga(index_middle, seed=4, generations=4, checkpoint=ck, resume=True, **SHORT)
    assert rest.generations == 4
    assert rest.error == whole.error
    for k in ("best_fitness", "mean_fitness", "best_error", "archived"):
        np.testing.assert_array_equal(rest.history[k], whole.history[k])
    with pytest.raises(hs.HandsynthError, match="already exists"):
        hs.solve_ga(index_middle, seed=4, generations=2, checkpoint=ck, **SHORT)
    again = hs.solve_ga(index_middle, seed=4, generations=2, checkpoint=ck, overwrite=True, **SHORT)
    assert again.generations == 2 and ck.is_file()
    with pytest.raises(hs.HandsynthError, match="resume: needs checkpoint="):
        hs.solve_ga(index_middle, resume=True)
    with pytest.raises(hs.HandsynthError, match="missing.json"):
        hs.solve_ga(index_middle, checkpoint=tmp_path / "missing.json", resume=True)


@pytest.mark.xfail(
    strict=True,
    reason="the GA's local search (the LM of handsynth-synth, issue 3) does not converge from "
    "the nominal start even on the nominal hand's own data: best error 2.5e-5 after 3 "
    "generations (1.3e-9 after 5 with prior=0). Remove this marker when it does.",
)
def test_nominal_start_on_the_nominal_hand():
    """With init="nominal" and data of the nominal hand itself, the seeded individuals start
    next to the exact solution, which the local search should reach."""
    nominal = hs.nominal_hand().select_branches(FINGERS)
    task = hs.generate_task(nominal, poses=45, seed=2)
    res = hs.solve_ga(task, init="nominal", seed=1, generations=3, time_limit=120)
    assert res.solved, res
    q0 = task.truth_angles[0]
    truth_axes = hs.axes_at(nominal, q0)
    fitted = res.model.axes
    ang = [hs.Line.from_plucker(*t.reshape(2, 3)).angle_to(hs.Line.from_plucker(*f.reshape(2, 3)))
           for t, f in zip(truth_axes, fitted)]
    assert max(min(a, np.pi - a) for a in ang) < 1e-3


def test_options_are_checked(index_middle):
    with pytest.raises(hs.HandsynthError, match="population must be at least 4"):
        hs.solve_ga(index_middle, population=2)
    with pytest.raises(hs.HandsynthError, match='variant: expected "ga" or "de", got "pso"'):
        hs.solve_ga(index_middle, variant="pso")
    with pytest.raises(hs.HandsynthError, match='fitness: expected "inverse" or "linear"'):
        hs.solve_ga(index_middle, fitness="square")
    with pytest.raises(hs.HandsynthError, match='init: expected "random", "nominal" or a TreeModel'):
        hs.solve_ga(index_middle, init="anatomical")
    with pytest.raises(hs.HandsynthError, match="time_limit: expected a non-negative number"):
        hs.solve_ga(index_middle, time_limit=-1.0)
    with pytest.raises(hs.HandsynthError, match="crossover rate must lie in"):
        hs.solve_ga(index_middle, crossover_rate=1.5)
    with pytest.raises(TypeError):
        hs.solve_ga(index_middle, "random")  # options are keyword-only
    short = hs.Task(index_middle.branches, index_middle.poses[:20])
    with pytest.raises(hs.HandsynthError, match="need at least 45 frames"):
        hs.solve_ga(short)


def test_a_sub_problem_of_a_whole_hand_task():
    """The docstring's recipe: the index and middle columns of a five-finger task."""
    full = hs.generate_task(hs.random_subject(hs.nominal_hand(), seed=6), poses=45, seed=6)
    sub = hs.Task(FINGERS, full.poses[:, :2])
    res = hs.solve_ga(sub, seed=1, generations=1, **SHORT)
    assert res.model.branches == FINGERS and res.angles.shape == (45, 11)


def test_other_variants_run(index_middle):
    de = hs.solve_ga(index_middle, seed=2, generations=1, variant="de", islands=2, **SHORT)
    assert de.options["variant"] == "de" and de.options["islands"] == 2 and de.generations == 1
    pure = hs.solve_ga(index_middle, seed=2, generations=1, local_search=False, fitness="linear",
                       population=6, stop_at_target=False, checkpoint_seconds=None)
    assert pure.options["local_search"] is False and pure.options["fitness"] == "linear"


def test_islands_driven_apart_are_solve_ga_bit_for_bit(index_middle):
    """The per-island classes that solve_ga(cluster=...) puts in Ray actors, driven here in
    one process without Ray: the one-machine run to the last bit."""
    # Without the LM seed (a minute on a busy 2-core machine); a low target fitness (error 10)
    # so that the archive fills.
    run = dict(SHORT, islands=3, generations=3, seed=9, migration_rate=0.2, lm_seed=False,
               target_fitness=0.1)
    whole = hs.solve_ga(index_middle, init="nominal", **run)
    options = {**hs.solve_ga_defaults(), **run}
    options.pop("init")
    options.pop("cluster", None)
    workers = [hs._native.GaIsland(index_middle, "nominal", options, i) for i in range(3)]
    driver = hs._native.GaIslands(index_middle, "nominal", options)
    assert driver.islands == 3 and driver.generation is None
    driver.start([w.init() for w in workers])
    while (why := driver.stop()) is None:
        g = driver.generation + 1
        driver.end_generation([w.step(g, driver.population(i)) for i, w in enumerate(workers)])
    res = driver.finish(why)
    assert res.termination == whole.termination == "generation_limit"
    assert res.error == whole.error and res.generations == whole.generations == 3
    np.testing.assert_array_equal(res.angles, whole.angles)
    assert res.distinct_solutions == whole.distinct_solutions >= 1
    for a, b in zip(res.solutions, whole.solutions):
        assert (a.error, a.found_at, a.hits) == (b.error, b.found_at, b.hits)
    for k in ("best_fitness", "mean_fitness", "best_error", "archived"):
        np.testing.assert_array_equal(res.history[k], whole.history[k])
    # Bad input is refused with its place, never run.
    with pytest.raises(hs.HandsynthError, match="island: 3 is not below"):
        hs._native.GaIsland(index_middle, "nominal", options, 3)
    fresh = hs._native.GaIslands(index_middle, "nominal", options)
    with pytest.raises(hs.HandsynthError, match="has not started"):
        fresh.population(0)
    with pytest.raises(hs.HandsynthError, match="islands: 1 population"):
        fresh.start([workers[0].init()])
    pop = workers[1].init()
    with pytest.raises(hs.HandsynthError, match="individual 0: 1 gene"):
        workers[1].step(1, [([0.0], 1.0)] + pop[1:])
    with pytest.raises(hs.HandsynthError, match="finite"):
        workers[1].step(1, [([float("nan")] * len(pop[0][0]), 1.0)] + pop[1:])
    with pytest.raises(hs.HandsynthError, match="has finished"):
        driver.population(0)
    with pytest.raises(hs.HandsynthError, match="handsynth.solve_ga"):
        hs._native.solve_ga(index_middle, cluster="auto")
