"""Long calls release the GIL: another Python thread keeps running while they work."""

import random
import threading
import time

import handsynth as hs

BIN = 0.01  # s
WINDOW = 0.5  # s: the call is repeated until it has run this long (a fast machine, a short call)
MAX_CALLS = 20


def python_activity_during(call):
    """Runs `call()` (repeated until WINDOW seconds have passed, at most MAX_CALLS times) while
    a second thread executes Python bytecode in a loop; returns the calls' total duration and
    the fraction of its 10 ms intervals in which that thread ran.

    A call that held the GIL throughout would leave the thread at most a switch interval
    (5 ms) at its start and end, i.e. a fraction near 0; one that releases it leaves the
    thread running nearly all the time (less on a loaded machine)."""
    stamps = []
    done = threading.Event()

    def tick():
        while not done.is_set():
            stamps.append(time.perf_counter())
            sum(range(100))  # bytecode: needs the GIL

    t = threading.Thread(target=tick)
    t.start()
    time.sleep(0.02)
    t0 = time.perf_counter()
    calls = 0
    while calls < MAX_CALLS and (calls == 0 or time.perf_counter() - t0 < WINDOW):
        call()
        calls += 1
    t1 = time.perf_counter()
    done.set()
    t.join()
    n_bins = int((t1 - t0) / BIN)
    seen = {int((s - t0) / BIN) for s in stamps if t0 <= s < t0 + n_bins * BIN}
    return t1 - t0, len(seen) / max(n_bins, 1)


def test_solve_releases_the_gil(synthetic):
    _, _, task = synthetic
    hand = hs.nominal_hand()
    seconds, share = python_activity_during(lambda: hs.solve(task, hand, restarts=0, max_iterations=15))
    assert seconds > 0.2, f"solve too short ({seconds:.3f} s) to tell"
    assert share > 0.3, f"another thread ran in only {share:.0%} of {seconds:.2f} s"


def test_solve_ga_releases_the_gil():
    truth = hs.random_subject(hs.nominal_hand(), seed=5).select_branches(["index", "middle"])
    task = hs.generate_task(truth, poses=45, seed=5)
    seconds, share = python_activity_during(
        lambda: hs.solve_ga(task, seed=1, generations=10, population=8, local_iterations=10,
                            stop_at_target=False, threads=1, checkpoint_seconds=None)
    )
    assert seconds > 0.2, f"solve_ga too short ({seconds:.3f} s) to tell"
    assert share > 0.3, f"another thread ran in only {share:.0%} of {seconds:.2f} s"


def test_the_probe_sees_a_held_gil():
    """The probe can fail: a native call that keeps the GIL (sorting a long list of floats
    in C) leaves the other thread almost no interval."""
    rng = random.Random(1)
    data = [rng.random() for _ in range(1_500_000)]
    seconds, share = python_activity_during(lambda: sorted(data))
    assert seconds > 0.1, f"sort too short ({seconds:.3f} s) to tell"
    assert share < 0.2, f"{share:.0%}"


def test_noise_experiment_releases_the_gil(synthetic):
    _, _, task = synthetic
    seconds, share = python_activity_during(
        lambda: hs.noise_experiment(task, rot=0.003, trans=0.1, repetitions=3, levels=1, max_iterations=20)
    )
    assert seconds > 0.2, f"noise_experiment too short ({seconds:.3f} s) to tell"
    assert share > 0.3, f"another thread ran in only {share:.0%} of {seconds:.2f} s"
