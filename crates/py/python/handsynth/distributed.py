"""Many solves on a Ray cluster: one :func:`handsynth.solve` per task, as Ray tasks.

Install the optional extra (``pip install "./crates/py[ray]"``: Ray and tqdm); the rest of
the package works without it. On the command line::

    python -m handsynth.distributed solve TASKS... -o OUTDIR [--address ADDR]

runs on the cluster at ``ADDR`` (``ray start --head`` prints it), or on a local Ray started
for the run when no address is given.

Each task (a ``handsynth.task/1`` JSON file or a thesis folder) gets its own output folder
``OUTDIR/<task name>`` with ``model.json``, ``model.urdf``, ``model.mjcf.xml``,
``angles.csv``, ``angles.npz`` and ``summary.json``. A folder is written whole: into a
hidden staging folder beside it, then renamed into place, so a worker that dies mid-solve
leaves no half-written output (Ray retries its task on another worker, ``max_retries``
times). A task that fails (bad input, a solver error) is reported with its error and does
not stop the others; such errors are not retried, since a retry would fail the same way.

The solve in a Ray worker is the same computation as :func:`solve_one` on this machine:
with the same options and the same number of threads per solve (``threads``, default 1)
the models are identical to the last digit.

:func:`solve_ga_on_cluster` (what ``handsynth.solve_ga(..., cluster=...)`` calls) runs the
hybrid GA with one Ray actor per island; the driver migrates, archives and checkpoints, and
the result is the one-machine run's bit for bit.
"""

from __future__ import annotations

import argparse
import csv
import importlib
import json
import os
import shutil
import socket
import sys
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, Iterator, List, Optional, Sequence, Tuple, Union

import numpy as np

__all__ = ["TaskOutcome", "output_names", "solve_ga_on_cluster", "solve_many", "solve_one", "main"]

PathLike = Union[str, "os.PathLike[str]"]

#: The exit status of the command line when some task failed (2 is a bad command line).
EXIT_SOME_FAILED = 1


@dataclass
class TaskOutcome:
    """What became of one task of :func:`solve_many`."""

    #: The task file or folder, as given.
    task: str
    #: Its output folder (whole when ``ok``; absent otherwise).
    out: str
    #: True when the solve finished and its folder was written.
    ok: bool
    #: The error's type and message when not ``ok``.
    error: Optional[str] = None
    #: The solve's summary (the contents of ``summary.json``) when ``ok``.
    summary: Dict[str, Any] = field(default_factory=dict)


def output_names(tasks: Sequence[PathLike]) -> List[str]:
    """The output folder name of each task: its file name without ``.json``, or its folder
    name. Two tasks with the same name are an error (their outputs would collide)."""
    names: List[str] = []
    seen: Dict[str, str] = {}
    for t in tasks:
        p = Path(os.fspath(t))
        name = p.stem if p.suffix.lower() == ".json" else p.name
        if not name or name in (".", ".."):
            raise ValueError(f"{p}: cannot name an output folder after this task path")
        if name in seen:
            raise ValueError(
                f"tasks {seen[name]} and {p} would both write OUTDIR/{name}: "
                "rename one of them"
            )
        seen[name] = str(p)
        names.append(name)
    return names


def _write_angles(folder: Path, joint_names: List[str], angles: np.ndarray) -> None:
    with open(folder / "angles.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["frame", *joint_names])
        for i, row in enumerate(angles):
            w.writerow([i, *(repr(float(a)) for a in row)])
    np.savez(
        folder / "angles.npz",
        angles=np.asarray(angles, dtype=np.float64),
        joint_names=np.asarray(joint_names, dtype=np.str_),
        frame=np.arange(len(angles), dtype=np.int64),
    )


def _json_ready(v: Any) -> Any:
    if isinstance(v, dict):
        return {str(k): _json_ready(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_json_ready(x) for x in v]
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, (np.floating, np.integer, np.bool_)):
        return v.item()
    if isinstance(v, (str, int, float, bool)) or v is None:
        return v
    return repr(v)


def _replace_folder(staging: Path, out: Path) -> None:
    """Moves the whole ``staging`` folder to ``out``. An existing ``out`` is first renamed
    aside and removed after, so ``out`` is at every moment absent, the old whole folder or
    the new whole one."""
    if out.exists() or out.is_symlink():
        old = out.with_name(f".{out.name}.old-{uuid.uuid4().hex[:12]}")
        os.rename(out, old)
        os.rename(staging, out)
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.rename(staging, out)


def _staging_prefix(out: Path) -> str:
    return f".{out.name}.partial-{socket.gethostname()}-"


def _remove_stale_staging(out: Path) -> None:
    """Removes the staging folders that a killed solve of ``out`` on this host left (their
    process no longer runs); those of other hosts and of live processes are kept."""
    prefix = _staging_prefix(out)
    parent = out.parent if str(out.parent) else Path(".")
    if not parent.is_dir():
        return
    for p in parent.iterdir():
        if not p.name.startswith(prefix):
            continue
        pid_text = p.name[len(prefix) :].split("-", 1)[0]
        if not pid_text.isdigit():
            continue
        try:
            os.kill(int(pid_text), 0)
        except ProcessLookupError:
            shutil.rmtree(p, ignore_errors=True)
        except PermissionError:
            pass


def solve_one(
    task: PathLike,
    out: PathLike,
    *,
    init: Optional[PathLike] = None,
    options: Optional[Dict[str, Any]] = None,
    extra: Optional[Dict[str, Any]] = None,
) -> Dict[str, Any]:
    """Solves one task from ``init`` (a model file; the nominal hand when None) with
    :func:`handsynth.solve`'s keyword ``options``, and writes its output folder ``out``
    whole (see the module's text). ``extra`` entries are added to the summary. Returns the
    summary written to ``summary.json``."""
    import handsynth as hs

    task_path = Path(os.fspath(task))
    out = Path(os.fspath(out))
    _remove_stale_staging(out)
    t = hs.load_task(task_path)
    model = hs.nominal_hand() if init is None else hs.load_model(init)
    if set(model.branches) != set(t.branches):
        model = model.select_branches(t.branches)
    opts = dict(options or {})
    start = time.perf_counter()
    sol = hs.solve(t, model, **opts)
    seconds = time.perf_counter() - start
    summary: Dict[str, Any] = {
        "schema": "handsynth.distributed-summary/1",
        "task": str(task_path),
        "init": "nominal" if init is None else os.fspath(init),
        "options": _json_ready(opts),
        "frames": t.n_frames,
        "branches": list(t.branches),
        "cost": sol.cost,
        "rms_position_mm": sol.rms_position,
        "rms_rotation_rad": sol.rms_rotation,
        "initial_rms_position_mm": sol.initial_rms_position,
        "attempts": sol.attempts,
        "exact_fits": sol.exact_fits,
        "stopped": sol.stopped,
        "interrupted": sol.interrupted,
        "seconds": seconds,
        "identifiability": _json_ready(sol.identifiability),
        "runs": _json_ready(sol.runs),
        "host": socket.gethostname(),
        "pid": os.getpid(),
    }
    if sol.posterior is not None:
        summary["posterior"] = _json_ready(sol.posterior)
    summary.update(_json_ready(extra or {}))
    out.parent.mkdir(parents=True, exist_ok=True)
    staging = out.with_name(f"{_staging_prefix(out)}{os.getpid()}-{uuid.uuid4().hex[:12]}")
    staging.mkdir()
    try:
        hs.save_model(sol.model, staging / "model.json")
        hs.save_model(sol.model, staging / "model.urdf")
        hs.save_model(sol.model, staging / "model.mjcf.xml")
        _write_angles(staging, list(sol.model.joint_names), np.asarray(sol.angles))
        with open(staging / "summary.json", "w") as f:
            json.dump(summary, f, indent=2)
            f.write("\n")
        _replace_folder(staging, out)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    return summary


def _remote_solve(
    task: str,
    out: str,
    init: Optional[str],
    options: Dict[str, Any],
    pid_dir: Optional[str],
) -> Dict[str, Any]:
    if pid_dir is not None:
        # Lets a caller (the tests) find the worker running this task.
        Path(pid_dir).mkdir(parents=True, exist_ok=True)
        (Path(pid_dir) / f"{Path(out).name}.{os.getpid()}").write_text(str(os.getpid()))
    ray: Any = importlib.import_module("ray")
    node = ray.get_runtime_context().get_node_id()
    return solve_one(task, out, init=init, options=options, extra={"ray_node": node})


def solve_many(
    tasks: Sequence[PathLike],
    out_dir: PathLike,
    *,
    init: Optional[PathLike] = None,
    options: Optional[Dict[str, Any]] = None,
    address: Optional[str] = None,
    threads: int = 1,
    max_retries: int = 3,
    progress: bool = True,
    pid_dir: Optional[PathLike] = None,
) -> Iterator[TaskOutcome]:
    """Solves every task as a Ray task; the returned iterator yields a :class:`TaskOutcome`
    per task as each finishes (not in the given order). Bad arguments (a missing task, two
    tasks with one name) raise here, before anything is submitted.

    ``address``: the Ray cluster (``"auto"``, ``"HOST:PORT"``, ``"ray://..."``); None
    starts a local Ray for the run (or uses the one ``ray.init`` already connected).
    ``threads``: CPUs (and solver threads) per solve; the same value gives the same models
    whatever the cluster. ``max_retries``: how often a task whose worker died is run
    again. ``progress``: a tqdm bar on stderr. ``pid_dir``: each worker writes a file
    ``<task name>.<pid>`` there when it starts a task (for tests and monitoring).

    Outputs go to ``out_dir/<task name>`` (:func:`output_names`), each written whole.
    Input paths are resolved to absolute paths here: on a multi-node cluster they must be
    on a file system every node sees, and so must ``out_dir``.
    """
    try:
        # Imported by name: Ray is optional, and its typing is not part of this package's.
        ray: Any = importlib.import_module("ray")
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ImportError(
            'handsynth.distributed needs Ray: pip install "handsynth[ray]" '
            "(or pip install ray tqdm)"
        ) from e
    if threads < 1:
        raise ValueError(f"threads: expected at least 1, got {threads}")
    if max_retries < 0:
        raise ValueError(f"max_retries: expected 0 or more, got {max_retries}")
    task_list = [Path(os.fspath(t)).absolute() for t in tasks]
    for t in task_list:
        if not t.exists():
            raise FileNotFoundError(f"{t}: no such task file or folder")
    names = output_names(task_list)
    out_root = Path(os.fspath(out_dir)).absolute()
    out_root.mkdir(parents=True, exist_ok=True)
    init_s = None if init is None else str(Path(os.fspath(init)).absolute())
    opts = dict(options or {})
    pid_s = None if pid_dir is None else str(Path(os.fspath(pid_dir)).absolute())

    if not ray.is_initialized():
        ray.init(address=address, log_to_driver=False, include_dashboard=False)
    remote = ray.remote(
        num_cpus=threads,
        max_retries=max_retries,
        retry_exceptions=False,
        runtime_env={"env_vars": {"RAYON_NUM_THREADS": str(threads)}},
    )(_remote_solve)
    pending: Dict[Any, Tuple[str, str]] = {}
    for t, name in zip(task_list, names):
        ref = remote.remote(str(t), str(out_root / name), init_s, opts, pid_s)
        pending[ref] = (str(t), str(out_root / name))

    return _collect(ray, pending, progress)


def _collect(ray: Any, pending: Dict[Any, Tuple[str, str]], progress: bool) -> Iterator[TaskOutcome]:
    bar: Any = None
    if progress:
        try:
            tqdm: Any = importlib.import_module("tqdm").tqdm
            bar = tqdm(total=len(pending), desc="solves", unit="task", file=sys.stderr)
        except ImportError:  # pragma: no cover
            bar = None
    try:
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            for ref in done:
                task_s, out_s = pending.pop(ref)
                try:
                    summary = ray.get(ref)
                    outcome = TaskOutcome(task_s, out_s, True, summary=summary)
                except Exception as e:  # a task's error, reported, never raised
                    cause = getattr(e, "cause", None) or e
                    msg = f"{type(cause).__name__}: {cause}"
                    outcome = TaskOutcome(task_s, out_s, False, error=msg)
                if bar is not None:
                    bar.update(1)
                    if not outcome.ok:
                        bar.write(f"failed: {task_s}: {outcome.error}", file=sys.stderr)
                yield outcome
    finally:
        if bar is not None:
            bar.close()
        for ref in pending:
            ray.cancel(ref, force=True)


# --- The hybrid GA's islands as Ray actors ------------------------------------------------


def _init_to_wire(init: Any) -> Any:
    """``init`` of solve_ga as plain data for a Ray actor (a model as its JSON)."""
    from . import _native

    if isinstance(init, _native.TreeModel):
        return ("model", init.to_json())
    return init


def _init_from_wire(init: Any) -> Any:
    from . import _native

    if isinstance(init, tuple) and len(init) == 2 and init[0] == "model":
        return _native.TreeModel.from_json(init[1])
    return init


class _IslandActor:
    """One island of a GA run (a Ray actor): its problem set up once, then init and steps."""

    def __init__(self, task_json: str, init: Any, options: Dict[str, Any], island: int) -> None:
        from . import _native

        task = _native.Task.from_json(task_json)
        self._island = _native.GaIsland(task, _init_from_wire(init), options, island)

    def init(self) -> List[Tuple[List[float], float]]:
        return self._island.init()

    def step(
        self, generation: int, population: List[Tuple[List[float], float]]
    ) -> List[Tuple[List[float], float]]:
        return self._island.step(generation, population)

    def node(self) -> str:
        ray: Any = importlib.import_module("ray")
        return str(ray.get_runtime_context().get_node_id())


def solve_ga_on_cluster(
    task: Any,
    init: Any,
    options: Dict[str, Any],
    *,
    cluster: Union[bool, str] = True,
    progress: Optional[Any] = None,
    nodes: Optional[List[str]] = None,
) -> Any:
    """:func:`handsynth.solve_ga` with one Ray actor per island; what
    ``solve_ga(..., cluster=...)`` calls. ``options``: every keyword of ``solve_ga`` but
    ``task``, ``init``, ``cluster`` and ``progress``. ``cluster``: a Ray address, or
    True / ``"local"`` for a local Ray started for the run (and stopped after); an existing
    ``ray.init`` connection is used as it is. ``nodes``, when given, receives the Ray node of
    each island's actor.

    Every generation the driver (this process) hands each island its population, the actors
    breed and score them in parallel (actors are spread over the nodes, reserving no CPU:
    each evaluates on ``threads`` threads, all its node's cores by default), and the driver
    migrates, archives and checkpoints, in the order of the one-machine loop: the same seed
    and island count give the one-machine result bit for bit. Only the driver reads and
    writes the checkpoint. Ctrl-C (or KeyboardInterrupt from ``progress``) stops at the
    generation under way and returns the best so far (``interrupted``); a progress callback
    that returns True stops the run likewise; any other exception is raised after the last
    checkpoint is written.
    """
    from . import _native

    # The set-up, the options and the checkpoint are checked here, before any Ray work.
    driver = _native.GaIslands(task, init, options)
    try:
        ray: Any = importlib.import_module("ray")
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ImportError(
            'solve_ga(cluster=...) needs Ray: pip install "handsynth[ray]" (or pip install ray)'
        ) from e
    started = False
    if not ray.is_initialized():
        address = None if cluster is True or cluster == "local" else str(cluster)
        ray.init(address=address, log_to_driver=False, include_dashboard=False)
        started = True
    actor_cls = ray.remote(_IslandActor).options(num_cpus=0, scheduling_strategy="SPREAD")
    task_json = task.to_json()
    wire = _init_to_wire(init)
    actors = [actor_cls.remote(task_json, wire, options, i) for i in range(driver.islands)]
    termination: Optional[str] = None
    interrupted = False
    try:
        if nodes is not None:
            nodes.extend(ray.get([a.node.remote() for a in actors]))
        if driver.generation is None:
            driver.start(ray.get([a.init.remote() for a in actors]))
        while True:
            termination = driver.stop(False)
            if termination is not None:
                break
            done = driver.generation
            assert done is not None  # started or resumed
            g = done + 1
            bred = ray.get(
                [a.step.remote(g, driver.population(i)) for i, a in enumerate(actors)]
            )
            stats = driver.end_generation(bred)
            if progress is not None and progress(stats):
                termination = "interrupted"
                break
    except KeyboardInterrupt:
        if driver.generation is None:
            raise
        termination, interrupted = "interrupted", True
    except BaseException:
        if driver.generation is not None:
            driver.finish("interrupted")
        raise
    finally:
        for a in actors:
            ray.kill(a)
        if started:
            ray.shutdown()
    return driver.finish(termination, interrupted)


def _parse_option(text: str) -> Tuple[str, Any]:
    key, sep, value = text.partition("=")
    if not sep or not key:
        raise argparse.ArgumentTypeError(f"--option {text!r}: expected KEY=VALUE")
    try:
        return key, json.loads(value)
    except json.JSONDecodeError:
        return key, value


def main(argv: Optional[Sequence[str]] = None) -> int:
    """The command line: ``python -m handsynth.distributed solve TASKS... -o OUTDIR``."""
    ap = argparse.ArgumentParser(
        prog="python -m handsynth.distributed",
        description="Solve many handsynth tasks on a Ray cluster (one solve per task).",
    )
    sub = ap.add_subparsers(dest="command", required=True)
    sp = sub.add_parser(
        "solve",
        help="one LM solve per task, each writing OUTDIR/<task name>",
        description="One handsynth.solve per task (task JSON files or thesis folders), "
        "as Ray tasks; each writes OUTDIR/<task name> whole (model.json, model.urdf, "
        "model.mjcf.xml, angles.csv, angles.npz, summary.json). Exit status 0 when every "
        "task was solved, 1 when some failed (each is named with its error).",
    )
    sp.add_argument("tasks", nargs="+", metavar="TASK", help="task JSON file or thesis folder")
    sp.add_argument("-o", "--output", required=True, metavar="OUTDIR")
    sp.add_argument(
        "--address",
        default=None,
        help="Ray cluster address (HOST:PORT, auto, ray://...); default: a local Ray",
    )
    sp.add_argument("--init", default=None, metavar="MODEL", help="initial model file (default: nominal hand)")
    sp.add_argument("--threads", type=int, default=1, help="CPUs and solver threads per solve (default 1)")
    sp.add_argument("--max-retries", type=int, default=3, help="reruns of a task whose worker died (default 3)")
    sp.add_argument(
        "--option",
        action="append",
        default=[],
        type=_parse_option,
        metavar="KEY=VALUE",
        help="a handsynth.solve keyword (VALUE as JSON, e.g. tolerance=1e-12, restarts=2)",
    )
    sp.add_argument("--no-progress", action="store_true", help="no progress bar")
    a = ap.parse_args(argv)
    import handsynth as hs

    defaults = hs.solve_defaults()
    options = dict(a.option)
    unknown = sorted(k for k in options if k not in defaults)
    if unknown:
        ap.error(f"--option: unknown solve keyword(s) {', '.join(unknown)}")
    failed = 0
    try:
        runs = solve_many(
            a.tasks,
            a.output,
            init=a.init,
            options=options,
            address=a.address,
            threads=a.threads,
            max_retries=a.max_retries,
            progress=not a.no_progress,
        )
    except (OSError, ValueError, ImportError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    for o in runs:
        if o.ok:
            s = o.summary
            print(
                f"{o.task}: RMS nail error {s['rms_position_mm']:.3e} mm in {s['seconds']:.1f} s "
                f"on {s['host']} -> {o.out}",
                flush=True,
            )
        else:
            failed += 1
            print(f"{o.task}: FAILED: {o.error}", file=sys.stderr, flush=True)
    if failed:
        print(f"{failed} of {len(a.tasks)} tasks failed", file=sys.stderr)
        return EXIT_SOME_FAILED
    return 0


if __name__ == "__main__":
    sys.exit(main())
