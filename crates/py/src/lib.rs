//! Python bindings of handsynth: the native module `handsynth._native` (pyo3 0.30, abi3 for
//! CPython ≥ 3.9), wrapped by the pure-Python package `handsynth` in `python/handsynth/`.
//!
//! # Layout (maturin "mixed" project)
//! * `src/` — this crate, a `cdylib` named `_native`, one file per wrapped part: `dq.rs`
//!   (handsynth-dualquat), `kin.rs`, `task.rs`, `files.rs` (handsynth-kinematics), `synth.rs`
//!   (LM `solve` and `dims` of handsynth-synth), `noise.rs` (its App. A noise experiments),
//!   `ga.rs` (its hybrid GA, `solve_ga`),
//!   `vision.rs` (handsynth-vision); plus `arrays.rs` (numpy conversions with shape checks),
//!   `choice.rs` (string-valued options: one table per enum) and `error.rs` (the one error
//!   mapping).
//! * `python/handsynth/` — `__init__.py` (re-exports and typed wrappers of the module-level
//!   functions), `_native.pyi` (type stubs) and `py.typed` (PEP 561 marker). The Python
//!   source lives under `python/` so that running pytest from the repository root imports the
//!   *installed* package, never the source folder.
//!
//! # Conventions
//! * numpy arrays throughout: inputs are any array-like (converted to `float64`), outputs
//!   are fresh `float64` arrays. Batches are leading axes: points `(N, 3)`, configurations
//!   `(N, r)`, poses `(N, b, 4, 4)`, lines `(r, 6)` as Plücker rows `[direction, moment]`.
//! * Quaternions are `[w, x, y, z]` (scalar first); dual quaternions `[w, x, y, z, εw, εx,
//!   εy, εz]` (`DualQuat::to_array` of handsynth-dualquat). Units mm and rad.
//! * Errors: see [`error`]. Rust panics are never the answer to bad input: every shape,
//!   length and finiteness precondition of the Rust API is checked here first.
//! * Long calls (batched FK and point transforms, file I/O, data generation, `solve`, each
//!   frame of `track`) copy or borrow owned Rust inputs and release the GIL
//!   (`Python::detach`, pyo3's name since 0.26 for `allow_threads`). `solve` re-attaches once
//!   per LM iteration to call the progress callback and `Python::check_signals`: a
//!   KeyboardInterrupt stops the solver, which returns its best state (`interrupted = True`).
//!   `noise_experiment` does the same once per run (the library observes whole runs).
//!   `solve_ga` runs the GA on a worker thread (inside a rayon pool of `threads`); the
//!   worker attaches once per generation for the progress callback, and the calling thread,
//!   detached, attaches every 20 ms for `Python::check_signals` (Python runs signal handlers
//!   on the main thread only), so Ctrl-C stops the run at the end of the current generation
//!   with the best so far. `tests/test_gil.py` checks the release: another Python thread
//!   keeps running during `solve` and `solve_ga` (and, as a control, not during a C call
//!   that holds the GIL).
//!
//! # Why things are hand-written
//! * **The `.pyi` stubs** of the classes are maintained by hand, as the PyO3 guide ("Typing
//!   and IDE hints") recommends: pyo3's `experimental-inspect` stub generation is "still in
//!   active development" in 0.30, and pyo3-stub-gen would need a generator binary and
//!   attributes on every item; by hand the stubs can say `NDArray[np.float64]` and
//!   `ArrayLike` exactly. The module-level functions are typed once, by their wrappers in
//!   `__init__.py`, which `_native.pyi` re-exports. The test suite checks that every public
//!   name of the native module appears in the stub, that each wrapper has its native
//!   function's parameters (read from the `__text_signature__` pyo3 generates), and runs
//!   `mypy --strict` on the package.
//! * **The typed Python wrappers** of the module-level functions in `__init__.py` exist
//!   because CPython's `inspect` refuses annotations in a builtin's `__text_signature__`
//!   ("Annotations are not currently supported"), so `help()` on a native function can only
//!   show untyped parameters. Each wrapper is one call into `_native` and takes its docstring
//!   from the Rust `///` comment, so the documentation has one home. Where a wrapper shows a
//!   library default (`solve`, `solve_ga`, `random_subject`), a test compares it with the
//!   Rust value (`solve_defaults()`, `solve_ga_defaults()`, `subject_defaults()`). `solve`'s
//!   options are one typed keyword line each in the wrapper, passed on generically to the
//!   native `**options`; what each one is comes from the library's option table
//!   (`solve_option_docs()`, handsynth-synth's `OPTION_KEYS`), so its docstring stays short.
//! * **Observations to task** in `vision.rs` repeats the few lines of `handsynth track`
//!   (branch order, good observations only, frame selection): that code lives in the CLI
//!   binary, and vision may not depend on kinematics, so there is no library to share yet
//!   (a vision function returning the branch-major poses would remove it).
//! * **The GA set-up** in `ga.rs` (topology from the task's branches, design equations,
//!   reference model, prior, seeded individuals, the hybrid defaults: population 20, 60 LM
//!   iterations) repeats `handsynth solve -S ga`, for the same reason: it lives in the
//!   binary, not in handsynth-synth.
//! * **The error mapping** ([`error::Error`]) is a local enum because the orphan rule forbids
//!   `From<handsynth_*::Error> for PyErr` outside pyo3.

mod arrays;
mod choice;
mod dq;
mod error;
mod files;
mod ga;
mod kin;
mod noise;
mod synth;
mod task;
mod vision;
mod watch;

use pyo3::prelude::*;

/// Native part of handsynth. Import `handsynth`, not this module.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("HandsynthError", py.get_type::<error::HandsynthError>())?;
    m.add("UNIT_TOLERANCE", handsynth_dualquat::UNIT_TOLERANCE)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<dq::PyDualQuat>()?;
    m.add_class::<dq::PyLine>()?;
    m.add_class::<dq::PyScrewMotion>()?;
    m.add_function(wrap_pyfunction!(dq::exp_revolute, m)?)?;
    m.add_function(wrap_pyfunction!(dq::sclerp, m)?)?;
    m.add_function(wrap_pyfunction!(dq::pose_distance, m)?)?;
    m.add_function(wrap_pyfunction!(dq::product_of_exponentials, m)?)?;
    m.add_class::<kin::PyTreeModel>()?;
    m.add_function(wrap_pyfunction!(kin::nominal_hand, m)?)?;
    m.add_function(wrap_pyfunction!(kin::fk_all, m)?)?;
    m.add_function(wrap_pyfunction!(kin::axes_at, m)?)?;
    m.add_class::<task::PyTask>()?;
    m.add_function(wrap_pyfunction!(files::load_model, m)?)?;
    m.add_function(wrap_pyfunction!(files::save_model, m)?)?;
    m.add_function(wrap_pyfunction!(files::load_task, m)?)?;
    m.add_function(wrap_pyfunction!(files::save_task, m)?)?;
    m.add_function(wrap_pyfunction!(files::save_task_thesis, m)?)?;
    m.add_function(wrap_pyfunction!(files::generate_angles, m)?)?;
    m.add_function(wrap_pyfunction!(files::generate_task, m)?)?;
    m.add_function(wrap_pyfunction!(files::random_subject, m)?)?;
    m.add_function(wrap_pyfunction!(files::subject_defaults, m)?)?;
    m.add_class::<vision::PyTracking>()?;
    m.add_function(wrap_pyfunction!(vision::track, m)?)?;
    m.add_class::<synth::PySolution>()?;
    m.add_class::<synth::PyDims>()?;
    m.add_function(wrap_pyfunction!(synth::solve, m)?)?;
    m.add_function(wrap_pyfunction!(synth::solve_defaults, m)?)?;
    m.add_function(wrap_pyfunction!(synth::solve_option_docs, m)?)?;
    m.add_function(wrap_pyfunction!(synth::dims, m)?)?;
    m.add_function(wrap_pyfunction!(synth::tree_dims, m)?)?;
    m.add_function(wrap_pyfunction!(noise::noise_experiment, m)?)?;
    m.add_function(wrap_pyfunction!(noise::noise_defaults, m)?)?;
    m.add_class::<ga::PyGaResult>()?;
    m.add_class::<ga::PyGaSolution>()?;
    m.add_class::<ga::PyGaIsland>()?;
    m.add_class::<ga::PyGaIslands>()?;
    m.add_function(wrap_pyfunction!(ga::solve_ga, m)?)?;
    m.add_function(wrap_pyfunction!(ga::solve_ga_defaults, m)?)?;
    Ok(())
}
