"""handsynth: personalised kinematic hand models from camera images.

Python bindings of the handsynth Rust crates, numpy arrays throughout.

* Dual quaternions and Plücker lines: :class:`DualQuat`, :class:`Line`,
  :class:`ScrewMotion`, :func:`exp_revolute`, :func:`sclerp`, :func:`pose_distance`,
  :func:`product_of_exponentials`.
* Models and forward kinematics: :class:`TreeModel`, :func:`nominal_hand`,
  :func:`fk_all`, :func:`axes_at`.
* Tasks (measured nail poses per frame and branch): :class:`Task`; synthetic data
  :func:`generate_angles`, :func:`generate_task`, :func:`random_subject`.
* Files: :func:`load_model`, :func:`save_model` (``handsynth.model/1`` JSON or URDF),
  :func:`load_task`, :func:`save_task` (``handsynth.task/1`` JSON or the thesis's text
  folders), :func:`save_task_thesis`.
* Tracking an image sequence with a camera file: :func:`track` -> :class:`Tracking`
  (its ``task`` goes to :func:`solve`).
* Synthesis: :func:`solve` (Levenberg-Marquardt) -> :class:`Solution`; :func:`solve_ga`
  (the hybrid genetic algorithm) -> :class:`GaResult` with :class:`GaSolution` s; system
  dimensions :func:`dims`, :func:`tree_dims` -> :class:`Dims`.

Conventions: millimetres and radians; quaternions ``[w, x, y, z]``; dual quaternions
``[w, x, y, z, εw, εx, εy, εz]``; displacement ``Q = r + ε ½ t r`` ("rotate by r, then
translate by t"); products compose right to left (in ``a * b``, ``b`` acts first); batches
are leading array axes. Refused input raises :class:`HandsynthError` (a ``ValueError``) or,
for files, an ``OSError``, with the Rust library's message.

The module-level functions below are thin typed wrappers of the native ones (CPython cannot
show annotations on a native function's signature); their docstrings come from the Rust
documentation.
"""

# Annotations stay strings, so help() shows `q: 'ArrayLike'` rather than numpy's expansion.
from __future__ import annotations

import os
import types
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
PathLike = Union[str, "os.PathLike[str]"]


def load_model(path: PathLike) -> TreeModel:
    return _native.load_model(path)


def save_model(model: TreeModel, path: PathLike) -> None:
    _native.save_model(model, path)


def load_task(path: PathLike) -> Task:
    return _native.load_task(path)


def save_task(task: Task, path: PathLike) -> None:
    _native.save_task(task, path)


def save_task_thesis(task: Task, folder: PathLike) -> List[str]:
    return [os.fspath(p) for p in _native.save_task_thesis(task, folder)]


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
        method=method,
        max_reprojection=max_reprojection,
        keep_flagged=keep_flagged,
        select=select,
        progress=progress,
    )


#: A progress callback of :func:`solve`: receives one dict per LM iteration, returns True
#: to stop.
ProgressCallback = Callable[[Dict[str, Any]], Optional[bool]]


def solve(
    task: Task,
    model: TreeModel,
    *,
    tolerance: float = 1e-10,
    max_iterations: int = 200,
    jacobian: str = "analytic",
    linear: str = "schur",
    initial_lambda: float = 1e-3,
    cost_floor: float = 1e-24,
    rot_scale: float = 50.0,
    prior_schedule: Sequence[float] = (1.0, 1e-2, 0.0),
    stages: Optional[Sequence[Sequence[str]]] = None,
    restarts: int = 3,
    restart_sigma: float = 0.05,
    accept_rms: float = 1e-6,
    seed: int = 1,
    rank_tolerance: float = 1e-10,
    progress: Optional[ProgressCallback] = None,
) -> Solution:
    # The defaults above are the Rust library's (tests/test_solve.py checks them against
    # solve_defaults()).
    return _native.solve(
        task,
        model,
        tolerance=tolerance,
        max_iterations=max_iterations,
        jacobian=jacobian,
        linear=linear,
        initial_lambda=initial_lambda,
        cost_floor=cost_floor,
        rot_scale=rot_scale,
        prior_schedule=list(prior_schedule),
        stages=None if stages is None else [list(s) for s in stages],
        restarts=restarts,
        restart_sigma=restart_sigma,
        accept_rms=accept_rms,
        seed=seed,
        rank_tolerance=rank_tolerance,
        progress=progress,
    )


def solve_defaults() -> Dict[str, Any]:
    return _native.solve_defaults()


#: A progress callback of :func:`solve_ga`: receives one dict per generation, returns True
#: to stop.
GaProgressCallback = Callable[[Dict[str, Any]], Optional[bool]]


def solve_ga(
    task: Task,
    *,
    init: Union[str, TreeModel] = "random",
    population: int = 20,
    generations: int = 1000,
    time_limit: Optional[float] = None,
    seed: int = 0,
    threads: Optional[int] = None,
    islands: int = 1,
    migration_rate: float = 0.01,
    variant: str = "ga",
    crossover_rate: float = 0.1,
    mutation_rate: float = 0.5,
    mutation_sigma: float = 0.1,
    elite_fraction: float = 0.05,
    fitness: str = "inverse",
    target_fitness: float = 1e12,
    stop_at_target: bool = True,
    local_search: bool = True,
    local_iterations: int = 60,
    prior: float = 1.0,
    seed_fraction: float = 0.5,
    seed_sigma: float = 0.02,
    rot_scale: float = 50.0,
    distinct_tolerance: float = 1e-3,
    checkpoint: Optional[PathLike] = None,
    checkpoint_every: int = 5,
    checkpoint_seconds: Optional[float] = 60.0,
    resume: bool = False,
    solutions: int = 5,
    progress: Optional[GaProgressCallback] = None,
) -> GaResult:
    # The defaults above are the library's (tests/test_ga.py checks them against
    # solve_ga_defaults()).
    return _native.solve_ga(
        task,
        init=init,
        population=population,
        generations=generations,
        time_limit=time_limit,
        seed=seed,
        threads=threads,
        islands=islands,
        migration_rate=migration_rate,
        variant=variant,
        crossover_rate=crossover_rate,
        mutation_rate=mutation_rate,
        mutation_sigma=mutation_sigma,
        elite_fraction=elite_fraction,
        fitness=fitness,
        target_fitness=target_fitness,
        stop_at_target=stop_at_target,
        local_search=local_search,
        local_iterations=local_iterations,
        prior=prior,
        seed_fraction=seed_fraction,
        seed_sigma=seed_sigma,
        rot_scale=rot_scale,
        distinct_tolerance=distinct_tolerance,
        checkpoint=checkpoint,
        checkpoint_every=checkpoint_every,
        checkpoint_seconds=checkpoint_seconds,
        resume=resume,
        solutions=solutions,
        progress=progress,
    )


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
        if isinstance(f, types.FunctionType):
            f.__doc__ = getattr(_native, name).__doc__


_docs_from_native()
