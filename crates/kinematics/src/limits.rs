//! The limits this crate enforces on what it reads: file sizes, nesting depth and plausible
//! ranges for poses, axes, joint limits and angles. `docs/LIMITS.md` states them for users;
//! the values here are the ones enforced, and every refusal names the file, the place and the
//! limit ([`crate::Error::Limit`], [`crate::Error::NotAFile`]).
//!
//! Why limits at all: a parser that recurses per nesting level overflows the stack (an abort,
//! not an error) on a few kilobytes of `{{{{…`; a file of gigabytes is read whole before any
//! check; and a translation of 1e300 mm is a finite number that passes every "finite unit
//! dual quaternion" check, then poisons a solve. The bounds are generous for hands and robot
//! hands (a hand is ~200 mm, a camera a few metres away) and far inside `f64`'s range.

use core::f64::consts::PI;

/// Deepest nesting of brace lists in a thesis-format file (App. D.2). The format needs 3
/// (a 4×4 matrix record: the record, its rows, their numbers); deeper input is refused
/// before the reader recurses into it.
pub const MAX_BRACE_DEPTH: usize = 16;

/// Deepest nesting of XML elements in a URDF file. URDF itself needs about 6 (`robot`,
/// `link`, `visual`, `geometry`, `mesh`); vendor extensions (`gazebo` blocks) a few more. A
/// depth pre-scan refuses deeper input before `urdf-rs` (whose XML parsers recurse per
/// element) sees it.
pub const MAX_XML_DEPTH: usize = 64;

/// Deepest nesting of arrays and objects in a model or task JSON file: `serde_json`'s fixed
/// recursion limit (its error reads "recursion limit exceeded" with the line and column).
/// The schemas need 5. Stated here for the documentation; `serde_json` enforces it.
pub const MAX_JSON_DEPTH: usize = 128;

/// Largest model file (`handsynth.model/1` JSON or URDF) read, in bytes: 64 MiB. The 26-joint
/// hand is 20 KB as JSON; robot-hand URDFs are tens of kilobytes (meshes are separate files).
pub const MAX_MODEL_FILE_BYTES: u64 = 64 << 20;

/// Largest task file (`handsynth.task/1` JSON), and largest single file of a thesis-format
/// folder, read, in bytes: 256 MiB (a 5-finger task with truth is about 2.5 KB per frame, so
/// this is some 100,000 frames).
pub const MAX_TASK_FILE_BYTES: u64 = 256 << 20;

/// Largest distance from the model's (or camera's) origin, in mm, of a pose's translation (a
/// tool pose, a task's nail pose, a thesis FK matrix) and of a joint axis (the norm of its
/// Plücker moment, the axis's distance from the origin): 10 m.
pub const MAX_TRANSLATION_MM: f64 = 1e4;

/// Largest magnitude, in rad, of a joint limit: two turns (4π). Continuous joints read from
/// URDF get [−π, π]; anatomical ranges are well inside one turn; a joint limit of 1e308 is a
/// placeholder, not a range.
pub const MAX_ANGLE_RAD: f64 = 4.0 * PI;

/// Largest magnitude, in rad, of a joint angle stored in a task's truth. Angles are periodic,
/// and the angles a solver fits (the thesis files a solve writes carry them as the truth) may
/// run over several turns, so this bound only refuses numbers that cannot be angles.
pub const MAX_TRUTH_ANGLE_RAD: f64 = 1e4;

/// The Euclidean norm of `v` without overflow (`nalgebra`'s squares each entry, so a vector of
/// 1e300 has norm `inf`): the largest magnitude times the norm of the vector scaled by it.
/// For error messages that report the value that broke a limit.
pub(crate) fn norm(v: &nalgebra::Vector3<f64>) -> f64 {
    let m = v.amax();
    if m == 0.0 || !m.is_finite() {
        m
    } else {
        m * (v / m).norm()
    }
}
