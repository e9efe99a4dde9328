"""handsynth: personalised kinematic hand models from camera images.

Fits a hand's joint axes to measured nail poses (dimensional kinematic synthesis), with
numpy arrays throughout. Main functions:

* ``nominal_hand()``, ``random_subject()``: models (:class:`TreeModel`).
* ``generate_task()``: synthetic nail poses; ``load_task()`` / ``save_task()``: task files.
* ``track()``: nail poses from an image sequence and a camera file.
* ``solve()`` (Levenberg-Marquardt) and ``solve_ga()`` (genetic algorithm): the fitted model.
* ``load_model()`` / ``save_model()``: model JSON, URDF or MJCF.

Millimetres and radians; quaternions ``[w, x, y, z]`` (see :class:`DualQuat`); bad input
raises :class:`HandsynthError` (a ``ValueError``), a bad file ``OSError``. Each class and
function below has its own help (``help(handsynth.solve)``); more in the README's "Python"
section, docs/FORMATS.md and crates/py/examples/pipeline.py.
"""

# Annotations stay strings, so help() shows `q: 'ArrayLike'` rather than numpy's expansion.
# The names they use (numpy as np, typing's) stay module globals, so that
# typing.get_type_hints resolves them; __dir__ below keeps them out of dir(handsynth).
from __future__ import annotations

import inspect as _inspect
import os as _os
import types as _types
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple, Union

from numpy.typing import ArrayLike, NDArray
import numpy as np

from . import _native
from ._native import (
    UNIT_TOLERANCE,
    Dims,
    DualQuat,
    GaResult,
    GaSolution,
    HandsynthError,
    Line,
    ScrewMotion,
    Solution,
    Task,
    Tracking,
    TreeModel,
    __version__,
)

__all__ = [
    "UNIT_TOLERANCE",
    "Dims",
    "DualQuat",
    "GaResult",
    "GaSolution",
    "HandsynthError",
    "Line",
    "ScrewMotion",
    "Solution",
    "Task",
    "Tracking",
    "TreeModel",
    "__version__",
    "axes_at",
    "dims",
    "exp_revolute",
    "fk_all",
    "generate_angles",
    "generate_task",
    "load_model",
    "load_task",
    "noise_defaults",
    "noise_experiment",
    "nominal_hand",
    "pose_distance",
    "product_of_exponentials",
    "random_subject",
    "save_model",
    "save_task",
    "save_task_thesis",
    "sclerp",
    "track",
    "solve",
    "solve_defaults",
    "solve_option_docs",
    "solve_ga",
    "solve_ga_defaults",
    "subject_defaults",
    "tree_dims",
]

def exp_revolute(axis: Line, angle: float) -> DualQuat:
    return _native.exp_revolute(axis, angle)


def sclerp(a: DualQuat, b: DualQuat, t: float) -> DualQuat:
    return _native.sclerp(a, b, t)


def pose_distance(a: DualQuat, b: DualQuat) -> Tuple[float, float]:
    return _native.pose_distance(a, b)


def product_of_exponentials(axes: ArrayLike, angles: ArrayLike) -> DualQuat:
    return _native.product_of_exponentials(axes, angles)


def nominal_hand() -> TreeModel:
    return _native.nominal_hand()


def fk_all(model: TreeModel, q: ArrayLike) -> NDArray[np.float64]:
    return _native.fk_all(model, q)


def axes_at(model: TreeModel, q: ArrayLike) -> NDArray[np.float64]:
    return _native.axes_at(model, q)


#: A file system path.
PathLike = Union[str, "_os.PathLike[str]"]


def load_model(path: PathLike) -> TreeModel:
    return _native.load_model(path)


def save_model(model: TreeModel, path: PathLike) -> None:
    _native.save_model(model, path)


def load_task(path: PathLike) -> Task:
    return _native.load_task(path)


def save_task(task: Task, path: PathLike) -> None:
    _native.save_task(task, path)


def save_task_thesis(task: Task, folder: PathLike) -> List[str]:
    return [_os.fspath(p) for p in _native.save_task_thesis(task, folder)]


def generate_angles(
    model: TreeModel,
    *,
    poses: int = 501,
    zero: bool = False,
    nolimits: bool = False,
    smooth: bool = False,
    seed: int = 1,
) -> NDArray[np.float64]:
    return _native.generate_angles(
        model, poses=poses, zero=zero, nolimits=nolimits, smooth=smooth, seed=seed
    )


def generate_task(
    model: TreeModel,
    *,
    poses: int = 501,
    zero: bool = False,
    nolimits: bool = False,
    smooth: bool = False,
    seed: int = 1,
) -> Task:
    return _native.generate_task(
        model, poses=poses, zero=zero, nolimits=nolimits, smooth=smooth, seed=seed
    )


def random_subject(
    nominal: TreeModel,
    *,
    scale_min: float = 0.85,
    scale_max: float = 1.15,
    tilt_deg: float = 5.0,
    offset_mm: float = 2.0,
    seed: int = 1,
) -> TreeModel:
    # defaults: the Rust library's (tests/test_files.py checks them against subject_defaults())
    return _native.random_subject(
        nominal,
        scale_min=scale_min,
        scale_max=scale_max,
        tilt_deg=tilt_deg,
        offset_mm=offset_mm,
        seed=seed,
    )


def subject_defaults() -> Tuple[float, float, float, float]:
    return _native.subject_defaults()


def track(
    images: PathLike,
    camera: PathLike,
    *,
    marker_size: float,
    labels: Optional[PathLike] = None,
    mode: str = "contour",
    thesis_area: Optional[Tuple[float, float]] = None,
    method: str = "ippe",
    max_reprojection: float = 1.0,
    keep_flagged: bool = False,
    select: Optional[int] = None,
    progress: Optional[Callable[[int, int], Any]] = None,
) -> Tracking:
    return _native.track(
        images,
        camera,
        marker_size=marker_size,
        labels=labels,
        mode=mode,
        thesis_area=thesis_area,
        method=method,
        max_reprojection=max_reprojection,
        keep_flagged=keep_flagged,
        select=select,
        progress=progress,
    )


# The defaults of solve() and solve_ga() have one home, the Rust library: the wrappers'
# signatures read them (help() shows the values).
_LM: Dict[str, Any] = _native.solve_defaults()
_GA: Dict[str, Any] = _native.solve_ga_defaults()

#: A progress callback of :func:`solve`: receives one dict per LM iteration, returns True
#: to stop.
ProgressCallback = Callable[[Dict[str, Any]], Optional[bool]]


def solve(
    task: Task,
    model: TreeModel,
    *,
    tolerance: float = _LM["tolerance"],
    max_iterations: int = _LM["max_iterations"],
    jacobian: str = _LM["jacobian"],
    linear: str = _LM["linear"],
    initial_lambda: float = _LM["initial_lambda"],
    lambda_decrease: float = _LM["lambda_decrease"],
    lambda_increase: float = _LM["lambda_increase"],
    cost_floor: float = _LM["cost_floor"],
    inner_iterations: int = _LM["inner_iterations"],
    geodesic: bool = _LM["geodesic"],
    rot_scale: float = _LM["rot_scale"],
    prior_schedule: Sequence[float] = tuple(_LM["prior_schedule"]),
    stages: Optional[Sequence[Sequence[str]]] = None,
    restarts: int = _LM["restarts"],
    restart_scales: Sequence[float] = tuple(_LM["restart_scales"]),
    restart_sigma: float = _LM["restart_sigma"],
    accept_rms: float = _LM["accept_rms"],
    seed: int = _LM["seed"],
    rank_tolerance: float = _LM["rank_tolerance"],
    range_weight: float = _LM["range_weight"],
    range_slack: float = _LM["range_slack"],
    angle_starts: int = _LM["angle_starts"],
    axis_hops: int = _LM["axis_hops"],
    hop_sizes: Sequence[float] = tuple(_LM["hop_sizes"]),
    plateau_window: int = _LM["plateau_window"],
    plateau_reduction: float = _LM["plateau_reduction"],
    prior_plateau_window: int = _LM["prior_plateau_window"],
    prior_plateau_reduction: float = _LM["prior_plateau_reduction"],
    per_branch_starts: bool = _LM["per_branch_starts"],
    nearest_exact: bool = _LM["nearest_exact"],
    square_plain_pull: bool = _LM["square_plain_pull"],
    plain_prior: bool = _LM["plain_prior"],
    prior_sigma: float = _LM["prior_sigma"],
    posterior: bool = _LM["posterior"],
    variability: Optional[Sequence[float]] = _LM["variability"],
    pose_noise: Optional[float] = _LM["pose_noise"],
    max_seconds: Optional[float] = _LM["max_seconds"],
    pose_frame: str = _LM["pose_frame"],
    holdout_folds: int = _LM["holdout_folds"],
    robust_loss: str = _LM["robust_loss"],
    robust_scale: float = _LM["robust_scale"],
    outlier_level: float = _LM["outlier_level"],
    progress: Optional[ProgressCallback] = None,
) -> Solution:
    # One keyword line above per library option (OPTION_KEYS), and nothing else: they all
    # go on as they are, the Sequence ones as lists (test_stubs.py keeps the keywords equal
    # to solve_option_docs()).
    options = dict(locals())
    for name in ("task", "model", "progress"):
        del options[name]
    return _native.solve(
        task,
        model,
        progress=progress,
        **{k: _listed(v, _SOLVE_SEQUENCES.get(k, 0)) for k, v in options.items()},
    )


def _sequence_depths(f: Callable[..., Any]) -> Dict[str, int]:
    """The keywords of `f` annotated as sequences, with their nesting (`Sequence[float]`: 1,
    `Optional[Sequence[Sequence[str]]]`: 2)."""
    params = _inspect.signature(f).parameters.values()
    return {p.name: str(p.annotation).count("Sequence[") for p in params if "Sequence[" in str(p.annotation)}


def _listed(x: Any, depth: int) -> Any:
    """`x` with its outer `depth` levels of sequence (tuples, numpy arrays, any iterable) as
    lists, as the native options take them; None as it is."""
    if x is None or depth == 0:
        return x
    return [_listed(e, depth - 1) for e in x]


_SOLVE_SEQUENCES = _sequence_depths(solve)


def solve_defaults() -> Dict[str, Any]:
    return _native.solve_defaults()


def solve_option_docs() -> Dict[str, str]:
    return _native.solve_option_docs()


_NOISE: Dict[str, Any] = _native.noise_defaults()

#: A progress callback of :func:`noise_experiment`: receives one dict per finished run,
#: returns True to stop.
NoiseProgressCallback = Callable[[Dict[str, Any]], Optional[bool]]


def noise_experiment(
    task: Task,
    *,
    rot: float = _NOISE["rot"],
    trans: float = _NOISE["trans"],
    angle: float = _NOISE["angle"],
    repetitions: int = _NOISE["repetitions"],
    levels: int = _NOISE["levels"],
    seed: int = _NOISE["seed"],
    rot_scale: float = _NOISE["rot_scale"],
    tolerance: float = _NOISE["tolerance"],
    max_iterations: int = _NOISE["max_iterations"],
    inner_iterations: int = _NOISE["inner_iterations"],
    progress: Optional[NoiseProgressCallback] = None,
) -> Dict[str, Any]:
    return _native.noise_experiment(
        task,
        rot=rot,
        trans=trans,
        angle=angle,
        repetitions=repetitions,
        levels=levels,
        seed=seed,
        rot_scale=rot_scale,
        tolerance=tolerance,
        max_iterations=max_iterations,
        inner_iterations=inner_iterations,
        progress=progress,
    )


def noise_defaults() -> Dict[str, Any]:
    return _native.noise_defaults()


#: A progress callback of :func:`solve_ga`: receives one dict per generation, returns True
#: to stop.
GaProgressCallback = Callable[[Dict[str, Any]], Optional[bool]]


def solve_ga(
    task: Task,
    *,
    init: Union[str, TreeModel] = _GA["init"],
    population: int = _GA["population"],
    generations: int = _GA["generations"],
    time_limit: Optional[float] = _GA["time_limit"],
    seed: int = _GA["seed"],
    threads: Optional[int] = _GA["threads"],
    islands: int = _GA["islands"],
    migration_rate: float = _GA["migration_rate"],
    variant: str = _GA["variant"],
    crossover_rate: float = _GA["crossover_rate"],
    mutation_rate: float = _GA["mutation_rate"],
    mutation_sigma: float = _GA["mutation_sigma"],
    elite_fraction: float = _GA["elite_fraction"],
    fitness: str = _GA["fitness"],
    target_fitness: float = _GA["target_fitness"],
    stop_at_target: bool = _GA["stop_at_target"],
    local_search: bool = _GA["local_search"],
    local_iterations: int = _GA["local_iterations"],
    prior: float = _GA["prior"],
    seed_fraction: float = _GA["seed_fraction"],
    seed_sigma: float = _GA["seed_sigma"],
    rot_scale: float = _GA["rot_scale"],
    distinct_tolerance: float = _GA["distinct_tolerance"],
    checkpoint: Optional[PathLike] = _GA["checkpoint"],
    checkpoint_every: int = _GA["checkpoint_every"],
    checkpoint_seconds: Optional[float] = _GA["checkpoint_seconds"],
    resume: bool = _GA["resume"],
    overwrite: bool = _GA["overwrite"],
    solutions: int = _GA["solutions"],
    lm_seed: bool = _GA["lm_seed"],
    cluster: Union[None, bool, str] = _GA["cluster"],
    progress: Optional[GaProgressCallback] = None,
) -> GaResult:
    # Every keyword but the task, the start, the cluster and the callback goes on as it is.
    options: Dict[str, Any] = dict(locals())
    for name in ("task", "init", "cluster", "progress"):
        del options[name]
    if cluster is not None and cluster is not False:
        from .distributed import solve_ga_on_cluster

        result: GaResult = solve_ga_on_cluster(
            task, init, options, cluster=cluster, progress=progress
        )
        return result
    return _native.solve_ga(task, init=init, cluster=None, progress=progress, **options)


def solve_ga_defaults() -> Dict[str, Any]:
    return _native.solve_ga_defaults()


def dims(model: TreeModel, *, frames: Optional[int] = None, common_solved: bool = False) -> Dims:
    return _native.dims(model, frames=frames, common_solved=common_solved)


def tree_dims(
    common: int,
    branch_joints: Sequence[int],
    *,
    frames: Optional[int] = None,
    common_solved: bool = False,
) -> Dims:
    return _native.tree_dims(common, list(branch_joints), frames=frames, common_solved=common_solved)


def _docs_from_native() -> None:
    """Gives each wrapper the native function's docstring (one home for the docs: Rust)."""
    for name in __all__:
        f = globals()[name]
        if isinstance(f, _types.FunctionType):
            f.__doc__ = getattr(_native, name).__doc__


_docs_from_native()


def __dir__() -> List[str]:
    """dir(handsynth): the public names (__all__), the loaded submodules and the module's
    own underscored names, not the names imported for the annotations (np, typing's)."""
    g = globals()
    subs = {n for n, v in g.items() if isinstance(v, _types.ModuleType) and v.__name__ == f"{__name__}.{n}"}
    return sorted(set(__all__) | subs | {n for n in g if n.startswith("_")})
