//! End-to-end tests of handsynth: the `handsynth` binary run as a user runs it (`demo`,
//! `track`, `solve`), its output files read back with the library crates and compared with
//! the ground truth.
//!
//! Why a separate crate that runs the binary: `env!("CARGO_BIN_EXE_handsynth")` exists only
//! in the `handsynth` package's own tests, and the CLI has no library target. [`handsynth`]
//! therefore builds the binary once per test process with the cargo that runs the tests
//! (`cargo build -p handsynth --bin handsynth`, same target folder and profile as the test
//! executable), so `cargo test -p handsynth-e2e` never runs a stale binary. Set
//! `HANDSYNTH_BIN` to test another binary.
//!
//! Conventions: mm and radians in the files; this crate's helpers return degrees and mm.
//! A plain square marker does not fix its in-plane orientation, so a tracked nail pose is
//! compared with the truth modulo quarter turns about the nail normal (the marker's z axis),
//! as the demo does.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

use handsynth_dualquat::{pose_distance, DualQuat};
use handsynth_kinematics::Task;
use nalgebra::{UnitQuaternion, Vector3};

/// The repository root.
pub fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map_or_else(|| PathBuf::from("."), Path::to_path_buf)
}

/// A fixture path (`fixtures/...`).
pub fn fixture(rel: &str) -> PathBuf {
    repo_root().join("fixtures").join(rel)
}

/// The `handsynth` binary, built on first use (see the crate docs).
pub fn handsynth() -> &'static Path {
    static BIN: OnceLock<PathBuf> = OnceLock::new();
    BIN.get_or_init(|| {
        if let Some(p) = std::env::var_os("HANDSYNTH_BIN") {
            return PathBuf::from(p);
        }
        // The test executable is <target>/<profile dir>/deps/<name>-<hash>.
        let exe = std::env::current_exe().expect("the test executable's path");
        let profile_dir = exe
            .parent()
            .and_then(Path::parent)
            .expect("the test executable lies in <target>/<profile>/deps");
        let target = profile_dir.parent().expect("<target>/<profile>");
        let profile = match profile_dir.file_name().and_then(|n| n.to_str()) {
            Some("release") => "release",
            _ => "test",
        };
        let out = Command::new(env!("CARGO"))
            .args([
                "build",
                "-p",
                "handsynth",
                "--bin",
                "handsynth",
                "--profile",
            ])
            .arg(profile)
            .arg("--manifest-path")
            .arg(repo_root().join("Cargo.toml"))
            .env("CARGO_TARGET_DIR", target)
            .output()
            .expect("cargo runs");
        assert!(
            out.status.success(),
            "cargo build -p handsynth failed:\n{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let bin = profile_dir.join(format!("handsynth{}", std::env::consts::EXE_SUFFIX));
        assert!(bin.is_file(), "no binary at {}", bin.display());
        bin
    })
}

/// Runs `handsynth ARGS`.
pub fn run(args: &[&str]) -> Output {
    Command::new(handsynth())
        .args(args)
        .output()
        .expect("the handsynth binary runs")
}

/// Runs `handsynth ARGS`, which must succeed; returns stdout + stderr.
pub fn ok(args: &[&str]) -> String {
    let o = run(args);
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(o.status.success(), "handsynth {args:?} failed:\n{text}");
    text
}

/// A path as a command-line argument.
pub fn arg(p: &Path) -> &str {
    p.to_str().expect("UTF-8 path")
}

/// Reads a task JSON file.
pub fn read_task(p: &Path) -> Task {
    handsynth_kinematics::io::read_task(p)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", p.display()))
}

/// Reads a JSON file.
pub fn read_json(p: &Path) -> serde_json::Value {
    let text =
        std::fs::read_to_string(p).unwrap_or_else(|e| panic!("cannot read {}: {e}", p.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{} is not JSON: {e}", p.display()))
}

/// Rotation (deg) and translation (mm) error of a measured marker pose against the true nail
/// pose, the smallest over the marker's four quarter turns about its normal.
pub fn marker_pose_error(measured: &DualQuat, truth: &DualQuat) -> (f64, f64) {
    (0..4)
        .map(|q| {
            let turn = DualQuat::from_rotation_translation(
                &UnitQuaternion::from_axis_angle(
                    &Vector3::z_axis(),
                    f64::from(q) * std::f64::consts::FRAC_PI_2,
                ),
                &Vector3::zeros(),
            );
            let (a, d) = pose_distance(&(*measured * turn), truth);
            (a.to_degrees(), d)
        })
        .fold((f64::INFINITY, f64::INFINITY), |m, x| {
            if x.0 < m.0 {
                x
            } else {
                m
            }
        })
}

/// Pose errors of every nail `measured` observes, against `truth`; frames are matched by
/// name and branches by name. Panics when a measured frame or branch is not in the truth.
pub struct PoseComparison {
    /// Per observed nail: (deg, mm).
    pub errors: Vec<(f64, f64)>,
    /// Nails the truth has (drawn in the images) over the measured frames.
    pub truth_nails: usize,
}

impl PoseComparison {
    /// Compares the poses of `measured` with those of `truth`.
    pub fn new(measured: &Task, truth: &Task) -> Self {
        let mut errors = Vec::new();
        let mut truth_nails = 0;
        for (f, name) in measured.frame_names.iter().enumerate() {
            let tf = truth
                .frame_names
                .iter()
                .position(|n| n == name)
                .unwrap_or_else(|| panic!("frame {name} is not in the truth"));
            for (k, b) in measured.branches.iter().enumerate() {
                let tk = truth
                    .branches
                    .iter()
                    .position(|x| x == b)
                    .unwrap_or_else(|| panic!("branch {b} is not in the truth"));
                let t = truth.poses[tk][tf];
                truth_nails += usize::from(t.is_some());
                if let Some(m) = measured.poses[k][f] {
                    let t = t.unwrap_or_else(|| {
                        panic!("{b} is tracked in frame {name} but was not drawn")
                    });
                    errors.push(marker_pose_error(&m, &t));
                }
            }
        }
        Self {
            errors,
            truth_nails,
        }
    }

    /// Median rotation error, deg.
    pub fn median_deg(&self) -> f64 {
        median(self.errors.iter().map(|e| e.0).collect())
    }

    /// Median translation error, mm.
    pub fn median_mm(&self) -> f64 {
        median(self.errors.iter().map(|e| e.1).collect())
    }

    /// Poses off by more than `deg` or `mm` (flipped planar minima, swapped identities).
    pub fn outliers(&self, deg: f64, mm: f64) -> usize {
        self.errors.iter().filter(|e| e.0 > deg || e.1 > mm).count()
    }
}

/// The median (upper middle element); NaN when empty.
pub fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quarter_turns_of_a_marker_are_the_same_pose() {
        let truth = DualQuat::from_rotation_translation(
            &UnitQuaternion::from_euler_angles(0.3, -0.2, 1.0),
            &Vector3::new(10.0, -5.0, 300.0),
        );
        let turned = truth
            * DualQuat::from_rotation_translation(
                &UnitQuaternion::from_axis_angle(&Vector3::z_axis(), -std::f64::consts::FRAC_PI_2),
                &Vector3::zeros(),
            );
        let (a, d) = marker_pose_error(&turned, &truth);
        assert!(a < 1e-9 && d < 1e-9, "{a} {d}");
        // A 2 deg tilt about x and a 3 mm shift are measured as such.
        let off = DualQuat::from_rotation_translation(
            &UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 2f64.to_radians()),
            &Vector3::new(0.0, 0.0, 3.0),
        ) * truth;
        let (a, d) = marker_pose_error(&off, &truth);
        assert!((a - 2.0).abs() < 1e-6, "{a}");
        assert!(d > 1.0, "{d}");
    }

    #[test]
    fn median_of_odd_and_even() {
        assert_eq!(median(vec![3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(vec![4.0, 1.0, 2.0, 3.0]), 3.0);
        assert!(median(Vec::new()).is_nan());
    }
}
