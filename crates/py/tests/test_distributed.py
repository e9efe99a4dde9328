"""handsynth.distributed on a real two-node Ray cluster on this machine (loopback only).

The cluster is started with the ``ray`` command line as a user would (``ray start --head``,
then ``ray start --address`` for a second node) and stopped at the end. Without Ray the
tests are skipped, unless HANDSYNTH_REQUIRE_RAY=1 (as in CI), where a missing Ray fails.
"""

from __future__ import annotations

import json
import os
import secrets
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Dict, Iterator, List

import numpy as np
import pytest

import handsynth as hs

if os.environ.get("HANDSYNTH_REQUIRE_RAY") == "1":
    import ray  # noqa: F401  (a missing Ray fails here in CI)
else:
    ray = pytest.importorskip("ray")

from handsynth import distributed  # noqa: E402

FINGERS = ["index", "middle", "thumb"]
N_TASKS = 8


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _ray_cli() -> str:
    exe = Path(sys.executable).parent / "ray"
    return str(exe) if exe.exists() else "ray"


@pytest.fixture(scope="module")
def cluster() -> Iterator[str]:
    port = _free_port()
    # Short: Ray's socket paths under it must stay below the 107-byte limit of AF_UNIX.
    temp = f"/tmp/hsray{os.getpid()}"
    common = ["--num-cpus", "1", "--disable-usage-stats"]
    # Ray's token authentication (the default from Ray 2.61): one token for the nodes, this
    # driver and the command-line drivers below, through the environment.
    os.environ["RAY_AUTH_MODE"] = "token"
    os.environ["RAY_AUTH_TOKEN"] = secrets.token_hex(32)
    env = {k: v for k, v in os.environ.items() if k != "RAY_ADDRESS"}
    subprocess.run(
        [_ray_cli(), "start", "--head", "--port", str(port), "--node-ip-address", "127.0.0.1",
         "--include-dashboard", "false", "--temp-dir", temp, *common],
        check=True, env=env, capture_output=True, timeout=180,
    )
    address = f"127.0.0.1:{port}"
    try:
        subprocess.run(
            [_ray_cli(), "start", "--address", address, "--node-ip-address", "127.0.0.1", *common],
            check=True, env=env, capture_output=True, timeout=180,
        )
        ray.init(address=address, log_to_driver=False)
        deadline = time.time() + 120
        while len([n for n in ray.nodes() if n["Alive"]]) < 2:
            assert time.time() < deadline, f"second node did not join: {ray.nodes()}"
            time.sleep(0.5)
        yield address
    finally:
        if ray.is_initialized():
            ray.shutdown()
        subprocess.run([_ray_cli(), "stop", "--force"], env=env, capture_output=True, timeout=120)
        subprocess.run(["rm", "-rf", temp], check=False)


@pytest.fixture(scope="module")
def tasks(tmp_path_factory: pytest.TempPathFactory) -> List[Path]:
    d = tmp_path_factory.mktemp("tasks")
    nominal = hs.nominal_hand()
    out = []
    for i in range(N_TASKS):
        subject = hs.random_subject(nominal, seed=100 + i).select_branches(FINGERS)
        t = hs.generate_task(subject, poses=40, seed=200 + i)
        p = d / f"subject{i}.json"
        hs.save_task(t, p)
        out.append(p)
    return out


@pytest.fixture(scope="module")
def serial(tasks: List[Path], tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Each task solved by solve_one in a fresh process with one solver thread, as a Ray
    worker with threads=1 does."""
    d = tmp_path_factory.mktemp("serial")
    code = (
        "import sys; from handsynth import distributed as d\n"
        "for t in sys.argv[2:]:\n"
        "    d.solve_one(t, d.Path(sys.argv[1]) / d.Path(t).stem)\n"
    )
    subprocess.run(
        [sys.executable, "-c", code, str(d), *map(str, tasks)],
        check=True, env=dict(os.environ, RAYON_NUM_THREADS="1"), timeout=600,
    )
    return d


def _whole(folder: Path) -> None:
    for f in ("model.json", "model.urdf", "model.mjcf.xml", "angles.csv", "angles.npz", "summary.json"):
        assert (folder / f).is_file(), f"{folder / f} missing"
    hs.load_model(folder / "model.json")
    json.loads((folder / "summary.json").read_text())


def test_cluster_matches_serial_and_survives_a_killed_worker(
    cluster: str, tasks: List[Path], serial: Path, tmp_path: Path
) -> None:
    assert len([n for n in ray.nodes() if n["Alive"]]) == 2
    bad = tmp_path / "broken.json"
    bad.write_text('{"schema": "handsynth.task/1", "branches": [')
    out = tmp_path / "out"
    pids = tmp_path / "pids"
    outcomes: Dict[str, distributed.TaskOutcome] = {}
    errors: List[BaseException] = []

    def drive() -> None:
        try:
            for o in distributed.solve_many(
                [*tasks, bad], out, address=cluster, progress=False, pid_dir=pids
            ):
                outcomes[Path(o.task).name] = o
        except BaseException as e:  # reported to the test thread
            errors.append(e)

    th = threading.Thread(target=drive)
    th.start()
    # Kill the first worker that starts a good task, mid-solve.
    killed = None
    deadline = time.time() + 300
    while killed is None and time.time() < deadline and th.is_alive():
        for f in sorted(pids.glob("subject*")) if pids.exists() else []:
            pid = int(f.read_text() or 0)
            if pid:
                os.kill(pid, signal.SIGKILL)
                killed = f.name.split(".")[0]
                break
        time.sleep(0.05)
    th.join(timeout=900)
    assert not th.is_alive(), "solve_many did not finish"
    assert not errors, errors
    assert killed is not None, "no worker was seen starting a task"

    assert len(outcomes) == N_TASKS + 1
    b = outcomes["broken.json"]
    assert not b.ok and b.error and "broken.json" in b.error, b.error
    assert not (out / "broken").exists()
    # The killed task ran again (its worker's pid file, then another's).
    assert len(list(pids.glob(f"{killed}.*"))) >= 2, sorted(p.name for p in pids.iterdir())
    nodes = set()
    for t in tasks:
        o = outcomes[t.name]
        assert o.ok, o.error
        folder = out / t.stem
        _whole(folder)
        nodes.add(o.summary["ray_node"])
        # Identical to the serial solve, to the last digit.
        assert (folder / "model.json").read_bytes() == (serial / t.stem / "model.json").read_bytes(), t
        a = np.load(folder / "angles.npz")
        s = np.load(serial / t.stem / "angles.npz")
        np.testing.assert_array_equal(a["angles"], s["angles"])
        assert list(a["joint_names"]) == list(s["joint_names"])
    assert len(nodes) == 2, f"the solves ran on {len(nodes)} node(s)"
    # No staging folder is left next to the outputs, whatever was killed.
    leftovers = [p.name for p in out.iterdir() if p.name.startswith(".")]
    assert leftovers == [], leftovers


def test_command_line_on_the_cluster(cluster: str, tasks: List[Path], serial: Path, tmp_path: Path) -> None:
    out = tmp_path / "cli"
    r = subprocess.run(
        [sys.executable, "-m", "handsynth.distributed", "solve", *map(str, tasks[:2]),
         "-o", str(out), "--address", cluster, "--no-progress"],
        capture_output=True, text=True, timeout=600,
    )
    assert r.returncode == 0, r.stderr
    for t in tasks[:2]:
        assert t.name in r.stdout
        assert (out / t.stem / "model.json").read_bytes() == (serial / t.stem / "model.json").read_bytes()
    r = subprocess.run(
        [sys.executable, "-m", "handsynth.distributed", "solve", str(tmp_path / "missing.json"),
         "-o", str(out), "--address", cluster, "--no-progress"],
        capture_output=True, text=True, timeout=600,
    )
    assert r.returncode != 0 and "missing.json" in r.stderr, r.stderr
    r = subprocess.run(
        [sys.executable, "-m", "handsynth.distributed", "solve", str(tasks[0]), "-o", str(out),
         "--address", cluster, "--option", "no_such_option=1"],
        capture_output=True, text=True, timeout=600,
    )
    assert r.returncode == 2 and "no_such_option" in r.stderr, r.stderr


def test_output_names_refuse_collisions(tmp_path: Path) -> None:
    assert distributed.output_names(["a/x.json", "b/y"]) == ["x", "y"]
    with pytest.raises(ValueError, match="would both write"):
        distributed.output_names(["a/x.json", "b/x.json"])


# --- solve_ga(cluster=...): the GA's islands as Ray actors ---------------------------------

GA_FINGERS = ["index", "middle"]
# 4 islands of 6, 6 generations, a short local search, from the nominal hand (without the LM
# seed: a minute on a busy 2-core machine), migration on, no stop at the target: every run
# does the same work. A low target fitness (error 10) puts tens of solutions in the archive.
GA = dict(
    islands=4, population=6, generations=6, local_iterations=5, migration_rate=0.2, seed=21,
    init="nominal", lm_seed=False, target_fitness=0.1, stop_at_target=False,
    checkpoint_seconds=None, solutions=1000,
)


@pytest.fixture(scope="module")
def ga_task() -> "hs.Task":
    truth = hs.random_subject(hs.nominal_hand(), seed=5).select_branches(GA_FINGERS)
    return hs.generate_task(truth, poses=45, seed=5)


def _state(checkpoint: Path) -> Dict[str, object]:
    """A checkpoint without its clock: islands, best, archive, history, options."""
    s = json.loads(checkpoint.read_text())
    s.pop("elapsed_secs")
    for h in s["history"]:
        h.pop("elapsed_secs")
    return s


def _assert_same_run(a: "hs.GaResult", b: "hs.GaResult") -> None:
    assert np.float64(a.error).tobytes() == np.float64(b.error).tobytes()
    assert a.fitness == b.fitness and a.termination == b.termination
    assert a.generations == b.generations and a.distinct_solutions == b.distinct_solutions
    assert a.model.to_json() == b.model.to_json()
    np.testing.assert_array_equal(a.angles, b.angles)
    assert len(a.solutions) == len(b.solutions) == a.distinct_solutions
    for sa, sb in zip(a.solutions, b.solutions):
        assert (sa.error, sa.found_at, sa.hits) == (sb.error, sb.found_at, sb.hits)
        assert sa.model.to_json() == sb.model.to_json()
        np.testing.assert_array_equal(sa.angles, sb.angles)
    for k in ("best_fitness", "mean_fitness", "best_error", "archived"):
        np.testing.assert_array_equal(a.history[k], b.history[k])


def test_ga_islands_on_the_cluster_match_one_machine(
    cluster: str, ga_task: "hs.Task", tmp_path: Path
) -> None:
    t0 = time.time()
    local = hs.solve_ga(ga_task, checkpoint=tmp_path / "local.json", **GA)  # type: ignore[arg-type]
    t1 = time.time()
    seen: List[Dict[str, object]] = []
    remote = hs.solve_ga(
        ga_task, checkpoint=tmp_path / "cluster.json", cluster=cluster,
        progress=seen.append, **GA,  # type: ignore[arg-type]
    )
    t2 = time.time()
    print(f"GA 4 islands x 6 generations: one machine {t1 - t0:.1f} s, cluster {t2 - t1:.1f} s")
    assert [d["generation"] for d in seen] == [1, 2, 3, 4, 5, 6]
    assert remote.termination == "generation_limit" and not remote.interrupted
    _assert_same_run(local, remote)
    # The whole state, archive and every island's population included, to the last bit.
    assert _state(tmp_path / "cluster.json") == _state(tmp_path / "local.json")
    assert local.distinct_solutions >= 10


def test_ga_on_the_cluster_resumes_from_its_checkpoint(
    cluster: str, ga_task: "hs.Task", tmp_path: Path
) -> None:
    whole = hs.solve_ga(ga_task, **GA)  # type: ignore[arg-type]
    options = {**hs.solve_ga_defaults(), **GA}
    init = options.pop("init")
    options.pop("cluster")
    ck = tmp_path / "ga.json"
    nodes: List[str] = []
    first = distributed.solve_ga_on_cluster(
        ga_task, init, {**options, "generations": 2, "checkpoint": ck}, cluster=cluster,
        nodes=nodes,
    )
    assert first.generations == 2 and ck.is_file()
    assert len(nodes) == 4 and len(set(nodes)) == 2, nodes  # the islands spread over both nodes
    with pytest.raises(hs.HandsynthError, match="already exists"):
        hs.solve_ga(ga_task, checkpoint=ck, cluster=cluster, **GA)  # type: ignore[arg-type]
    rest = hs.solve_ga(ga_task, checkpoint=ck, resume=True, cluster=cluster, **GA)  # type: ignore[arg-type]
    assert rest.generations == 6
    _assert_same_run(whole, rest)
    # Ctrl-C from the progress callback: the best so far, the checkpoint written.
    def interrupt(d: Dict[str, object]) -> bool:
        if d["generation"] == 2:
            raise KeyboardInterrupt
        return False

    cut = hs.solve_ga(
        ga_task, checkpoint=ck, overwrite=True, cluster=cluster, progress=interrupt,
        **GA,  # type: ignore[arg-type]
    )
    assert cut.interrupted and cut.termination == "interrupted" and cut.generations == 2
    assert json.loads(ck.read_text())["generation"] == 2
