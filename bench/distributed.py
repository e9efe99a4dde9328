"""8 solves serial vs. on a two-node Ray cluster on this machine (bench/distributed.sh).

Prints the serial time (one process, one solve after another, one solver thread), the
cluster time of the same solves through handsynth.distributed.solve_many, their ratio, the
per-task overhead (cluster wall time x nodes / tasks minus the mean solve time measured in
the workers), and whether every model is identical to the serial one.
"""

from __future__ import annotations

import argparse
import os
import secrets
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import handsynth as hs
from handsynth import distributed


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--tasks", type=int, default=8)
    ap.add_argument("--frames", type=int, default=50)
    ap.add_argument("--fingers", default="index,middle,third,fourth,thumb")
    a = ap.parse_args()
    ray_cli = str(Path(sys.executable).parent / "ray")
    work = Path(tempfile.mkdtemp(prefix="hs-dist-bench-"))
    fingers = a.fingers.split(",")
    nominal = hs.nominal_hand()
    tasks = []
    for i in range(a.tasks):
        subject = hs.random_subject(nominal, seed=1000 + i).select_branches(fingers)
        p = work / f"subject{i}.json"
        hs.save_task(hs.generate_task(subject, poses=a.frames, seed=2000 + i), p)
        tasks.append(p)

    t0 = time.perf_counter()
    code = (
        "import sys, time; from handsynth import distributed as d\n"
        "for t in sys.argv[2:]:\n"
        "    d.solve_one(t, d.Path(sys.argv[1]) / d.Path(t).stem)\n"
    )
    subprocess.run([sys.executable, "-c", code, str(work / "serial"), *map(str, tasks)],
                   check=True, env=dict(os.environ, RAYON_NUM_THREADS="1"))
    serial = time.perf_counter() - t0

    port = free_port()
    temp = f"/tmp/hsrayb{os.getpid()}"
    common = ["--num-cpus", "1", "--disable-usage-stats", "--node-ip-address", "127.0.0.1"]
    os.environ["RAY_AUTH_MODE"] = "token"
    os.environ.setdefault("RAY_AUTH_TOKEN", secrets.token_hex(32))
    env = {k: v for k, v in os.environ.items() if k != "RAY_ADDRESS"}
    try:
        t_up = time.perf_counter()
        subprocess.run([ray_cli, "start", "--head", "--port", str(port), "--include-dashboard",
                        "false", "--temp-dir", temp, *common], check=True, env=env,
                       capture_output=True)
        subprocess.run([ray_cli, "start", "--address", f"127.0.0.1:{port}", *common],
                       check=True, env=env, capture_output=True)
        import ray

        ray.init(address=f"127.0.0.1:{port}", log_to_driver=False)
        while len([n for n in ray.nodes() if n["Alive"]]) < 2:
            time.sleep(0.2)
        startup = time.perf_counter() - t_up
        t1 = time.perf_counter()
        outs = list(distributed.solve_many(tasks, work / "cluster", progress=False))
        cluster = time.perf_counter() - t1
    finally:
        try:
            import ray

            ray.shutdown()
        except Exception:
            pass
        subprocess.run([ray_cli, "stop", "--force"], env=env, capture_output=True)
        subprocess.run(["rm", "-rf", temp])
    bad = [o for o in outs if not o.ok]
    same = all(
        (work / "cluster" / t.stem / "model.json").read_bytes()
        == (work / "serial" / t.stem / "model.json").read_bytes()
        for t in tasks
    )
    mean_solve = sum(o.summary["seconds"] for o in outs if o.ok) / max(1, len(outs) - len(bad))
    overhead = cluster * 2 / len(tasks) - mean_solve
    print(f"tasks {len(tasks)} ({a.frames} frames, {len(fingers)} fingers), cores {os.cpu_count()}")
    print(f"serial: {serial:.1f} s; two-node cluster: {cluster:.1f} s (startup {startup:.1f} s, not counted)")
    print(f"speed-up {serial / cluster:.2f}x; mean solve in a worker {mean_solve:.2f} s; "
          f"overhead per task {overhead:.2f} s")
    print(f"failed {len(bad)}; models identical to serial: {same}")
    return 0 if same and not bad else 1


if __name__ == "__main__":
    sys.exit(main())
