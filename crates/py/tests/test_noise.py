"""The noise experiments of thesis App. A from Python."""

import inspect
import signal
import threading

import numpy as np
import pytest

import handsynth as hs

KEYS = {
    "level", "repetition", "sigma_rot", "sigma_trans", "sigma_angle", "initial_cost", "final_cost",
    "initial_error_direction", "initial_error_position", "max_error_direction", "max_error_position",
    "mean_error_direction", "mean_error_position", "iterations", "termination", "converged", "seconds",
    "stopped", "interrupted",
}


@pytest.fixture(scope="module")
def two_fingers():
    """A generic subject's index and middle fingers (11 joints) in 50 exact frames, with truth."""
    truth = hs.random_subject(hs.nominal_hand(), seed=5).select_branches(["index", "middle"])
    return hs.generate_task(truth, poses=50, seed=5)


def test_python_defaults_are_the_library_defaults():
    sig = inspect.signature(hs.noise_experiment)
    lib = hs.noise_defaults()
    assert set(lib) == set(sig.parameters) - {"task", "progress"}
    for name, want in lib.items():
        assert sig.parameters[name].default == want, name
    assert (lib["repetitions"], lib["levels"], lib["inner_iterations"]) == (10, 5, 0)


def test_every_run_returns_to_the_truth(two_fingers):
    seen = []
    out = hs.noise_experiment(
        two_fingers, rot=0.003, trans=0.1, angle=0.003, repetitions=2, levels=2, progress=seen.append
    )
    assert set(out) == KEYS
    assert not out["stopped"] and not out["interrupted"]
    np.testing.assert_array_equal(out["level"], [1, 1, 2, 2])
    np.testing.assert_array_equal(out["repetition"], [0, 1, 0, 1])
    np.testing.assert_allclose(out["sigma_rot"], [0.0015, 0.0015, 0.003, 0.003])
    np.testing.assert_allclose(out["sigma_trans"], [0.05, 0.05, 0.1, 0.1])
    np.testing.assert_allclose(out["sigma_angle"], [0.0015, 0.0015, 0.003, 0.003])
    # the noise did move the start away from the truth, and LM brought every run back
    assert np.all(out["initial_error_position"] > 1e-3) and np.all(out["initial_cost"] > 0)
    assert np.all(out["max_error_direction"] < 1e-6), out
    assert np.all(out["max_error_position"] < 1e-6), out
    assert np.all(out["mean_error_position"] <= out["max_error_position"])
    assert np.all(out["final_cost"] < out["initial_cost"])
    assert all(out["converged"]) and len(out["termination"]) == 4
    assert out["iterations"].dtype.kind == "i" and np.all(out["iterations"] > 0)
    # one progress dict per run, matching the arrays
    assert [p["done"] for p in seen] == [1, 2, 3, 4] and {p["total"] for p in seen} == {4}
    assert [p["final_cost"] for p in seen] == list(out["final_cost"])


def test_same_seed_same_runs_other_seed_other_runs(two_fingers):
    kw = dict(rot=0.003, trans=0.1, repetitions=1, levels=1, max_iterations=3)
    a = hs.noise_experiment(two_fingers, seed=3, **kw)
    b = hs.noise_experiment(two_fingers, seed=3, **kw)
    c = hs.noise_experiment(two_fingers, seed=4, **kw)
    assert a["initial_cost"][0] == b["initial_cost"][0] != c["initial_cost"][0]


def test_progress_can_stop(two_fingers):
    out = hs.noise_experiment(
        two_fingers, rot=0.003, repetitions=3, levels=2, max_iterations=2, progress=lambda p: p["done"] == 2
    )
    assert out["stopped"] and not out["interrupted"]
    assert len(out["final_cost"]) == 2 and len(out["termination"]) == 2


def test_keyboard_interrupt_from_the_callback_returns_the_runs_done(two_fingers):
    def interrupt(p):
        raise KeyboardInterrupt

    out = hs.noise_experiment(two_fingers, rot=0.003, repetitions=3, max_iterations=2, progress=interrupt)
    assert out["stopped"] and out["interrupted"] and len(out["level"]) == 1


@pytest.mark.skipif(not hasattr(signal, "pthread_kill"), reason="needs pthread_kill")
def test_ctrl_c_stops_after_the_current_run(synthetic, sigint_raises):
    """SIGINT arriving while Rust works (what Ctrl-C does) is seen after the current run."""
    _, _, task = synthetic
    main = threading.main_thread().ident
    timer = threading.Timer(0.3, signal.pthread_kill, (main, signal.SIGINT))
    timer.start()
    try:
        out = hs.noise_experiment(task, rot=0.003, repetitions=200, levels=1, max_iterations=5)
    finally:
        timer.cancel()
    assert out["stopped"] and out["interrupted"]
    assert 1 <= len(out["level"]) < 200 and len(out["termination"]) == len(out["level"])


def test_callback_exceptions_propagate(two_fingers):
    def boom(p):
        raise RuntimeError("from the callback")

    with pytest.raises(RuntimeError, match="from the callback"):
        hs.noise_experiment(two_fingers, rot=0.003, repetitions=1, levels=1, progress=boom)


def test_a_task_without_truth_is_refused(two_fingers):
    bare = hs.Task(two_fingers.branches, two_fingers.poses)
    with pytest.raises(hs.HandsynthError, match="start from the truth: the task has none"):
        hs.noise_experiment(bare, rot=0.003)


def test_options_are_checked(two_fingers):
    with pytest.raises(hs.HandsynthError, match="rotation noise must be a finite, non-negative"):
        hs.noise_experiment(two_fingers, rot=-1.0)
    with pytest.raises(hs.HandsynthError, match="repetitions and noise levels must be at least 1"):
        hs.noise_experiment(two_fingers, levels=0)
    with pytest.raises(hs.HandsynthError, match="the iteration limit must be at least 1"):
        hs.noise_experiment(two_fingers, max_iterations=0)
    with pytest.raises(hs.HandsynthError, match="rotation scale must be positive"):
        hs.noise_experiment(two_fingers, rot_scale=0.0)
    with pytest.raises(TypeError):
        hs.noise_experiment(two_fingers, 0.003)  # options are keyword-only
