//! The thesis's text format (thesis App. D.2): a folder with `anglesTest.txt`, `axes.txt` and
//! one `<finger>FK.txt` per finger (`indexFK.txt`, `middleFK.txt`, `thirdFK.txt`,
//! `fourthFK.txt`, `thumbFK.txt`).
//!
//! * `anglesTest.txt`: one line per joint (global joint order: wrist FE, AA, PS, then index,
//!   middle, third, fourth, thumb, proximal to distal), `{angle frame 0, angle frame 1, ...}`,
//!   radians, absolute (relative to the generating model's reference configuration).
//! * `axes.txt`: one line per joint, `{{direction}, {moment}}`, Plücker coordinates (mm) in the
//!   configuration of the **first** pose.
//! * `<finger>FK.txt`: 4×4 homogeneous matrices `{{r, r, r, t}, {..}, {..}, {0, 0, 0, 1}}`, one
//!   per line. **We write the nail pose alone** (`m` lines). The reader also accepts the form
//!   with every joint frame (thesis D.2.3): `k` blocks of `m` lines, joint by joint, the last
//!   block the nail, with `k` = the finger's joints + 1 or the whole chain's joints + 1
//!   ([`crate::joint_frames`]); the joint frames are checked but not kept.
//!
//! A folder with only some FK files is a task with only those fingers. The truth (model and
//! angles) is read when both `anglesTest.txt` and `axes.txt` are present; the format carries no
//! joint names, limits or tool poses, so the reader takes names from the nominal hand, its
//! limits shifted to the first pose, and each nail's tool pose from its first frame: the truth
//! model's reference configuration is the first pose, and its angles are the file's minus the
//! first frame's. (Tasks whose first pose is zero, `gen-data --zero`, read back exactly.)
//! `anglesTest.txt` may hold all 26 joints or only those of the fingers present.
//! The format does not record the frame the poses are in; a task read from it is in the model
//! frame.

use std::path::{Path, PathBuf};

use handsynth_dualquat::{DualQuat, Line};
use nalgebra::{Matrix4, Vector3};

use super::braces::{fmt_num, parse_records, Ctx, Node};
use crate::limits::{MAX_TASK_FILE_BYTES, MAX_TRANSLATION_MM};
use crate::{axes_at, nominal_hand, Error, Finger, Task, TreeModel, Truth};

/// The angles file name.
pub const ANGLES_FILE: &str = "anglesTest.txt";
/// The axes file name.
pub const AXES_FILE: &str = "axes.txt";

fn io_err(path: &Path, source: std::io::Error) -> Error {
    Error::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// One file of the folder: its size, type and encoding checked ([`super::read_text_limited`]).
fn read_text(path: &Path) -> Result<String, Error> {
    super::read_text_limited(path, MAX_TASK_FILE_BYTES, "a thesis-format file")
}

/// Parses one 4×4 homogeneous matrix record into a pose.
fn parse_matrix(ctx: &Ctx, node: &Node) -> Result<DualQuat, Error> {
    let rows = ctx.lists(node, 4, "a 4×4 matrix {{..},{..},{..},{..}}")?;
    let mut m = Matrix4::zeros();
    for (i, r) in rows.iter().enumerate() {
        let v = ctx.numbers(r, Some(4), &format!("matrix row {}", i + 1))?;
        for (j, x) in v.into_iter().enumerate() {
            m[(i, j)] = x;
        }
    }
    let t = crate::limits::norm(&Vector3::new(m[(0, 3)], m[(1, 3)], m[(2, 3)]));
    if t > MAX_TRANSLATION_MM {
        return Err(Error::Limit {
            context: format!("{}:{}", ctx.path.display(), node.line()),
            what: "the matrix's translation |t|".into(),
            value: format!("{} mm", crate::io::braces::fmt_num(t)),
            limit: format!("{MAX_TRANSLATION_MM} mm"),
        });
    }
    DualQuat::try_from_matrix4(&m).map_err(|e| {
        ctx.err(
            node.line(),
            "a rigid transform (orthonormal rotation, last row 0 0 0 1)",
            e.to_string(),
        )
    })
}

fn matrix_line(q: &DualQuat) -> String {
    let m = q.to_matrix4();
    let rows: Vec<String> = (0..4)
        .map(|i| {
            let r: Vec<String> = (0..4).map(|j| fmt_num(m[(i, j)])).collect();
            format!("{{{}}}", r.join(", "))
        })
        .collect();
    format!("{{{}}}", rows.join(", "))
}

/// Writes `task` as a thesis folder: `<finger>FK.txt` for every branch (nail pose alone, one
/// matrix per line) and, when the task has a truth, `anglesTest.txt` and `axes.txt` (axes at
/// the first pose). Returns the files written. Refuses branch names that are not fingers,
/// unobserved poses (the format cannot mark them), and empty tasks.
pub fn write_thesis_dir(dir: &Path, task: &Task) -> Result<Vec<PathBuf>, Error> {
    task.validate(&dir.display().to_string())?;
    let ctx = |m: String| Error::Data {
        context: dir.display().to_string(),
        message: m,
    };
    if task.n_frames() == 0 {
        return Err(ctx("the task has no frames".into()));
    }
    let mut fingers = Vec::new();
    for b in &task.branches {
        fingers.push(Finger::from_name(b).ok_or_else(|| {
            ctx(format!(
                "branch `{b}` is not a finger; the thesis format knows index, middle, third, fourth, thumb"
            ))
        })?);
    }
    std::fs::create_dir_all(dir).map_err(|e| io_err(dir, e))?;
    let mut written = Vec::new();
    let mut put = |name: &str, text: String| -> Result<(), Error> {
        let p = dir.join(name);
        std::fs::write(&p, text).map_err(|e| io_err(&p, e))?;
        written.push(p);
        Ok(())
    };
    if let Some(t) = &task.truth {
        for (name, text) in truth_files(t) {
            put(name, text)?;
        }
    }
    for ((f, b), poses) in fingers.iter().zip(&task.branches).zip(&task.poses) {
        let mut s = String::new();
        for (k, p) in poses.iter().enumerate() {
            let p = p.as_ref().ok_or_else(|| {
                ctx(format!(
                    "branch `{b}`, frame {k} is not observed; the thesis format cannot store missing poses"
                ))
            })?;
            s.push_str(&matrix_line(p));
            s.push('\n');
        }
        put(f.fk_file_name(), s)?;
    }
    Ok(written)
}

/// The texts of `anglesTest.txt` (one line per joint, one angle per frame) and `axes.txt`
/// (the axes at the first frame) of a truth.
fn truth_files(t: &Truth) -> [(&'static str, String); 2] {
    let r = t.model.dof();
    let mut s = String::new();
    for j in 0..r {
        let v: Vec<String> = t.angles.iter().map(|a| fmt_num(a[j])).collect();
        s.push_str(&format!("{{{}}}\n", v.join(", ")));
    }
    let angles = s;
    let mut s = String::new();
    for l in axes_at(&t.model, &t.angles[0]) {
        let d = l.direction();
        let m = l.moment();
        s.push_str(&format!(
            "{{{{{}, {}, {}}}, {{{}, {}, {}}}}}\n",
            fmt_num(d.x),
            fmt_num(d.y),
            fmt_num(d.z),
            fmt_num(m.x),
            fmt_num(m.y),
            fmt_num(m.z)
        ));
    }
    [(ANGLES_FILE, angles), (AXES_FILE, s)]
}

/// Writes a fitted task (its `truth` holds the fitted model and angles) as a solve's thesis
/// files: always `anglesTest.txt` and `axes.txt`, and the `<finger>FK.txt` files of the
/// measured poses too when every pose is observed (the format cannot mark a missing one).
/// Returns the files written and, when the finger files were left out, the first unobserved
/// pose, so that the caller can say so.
pub fn write_thesis_fit(dir: &Path, task: &Task) -> Result<ThesisFit, Error> {
    let missing = task
        .branches
        .iter()
        .zip(&task.poses)
        .find_map(|(b, poses)| {
            poses
                .iter()
                .position(Option::is_none)
                .map(|k| (b.clone(), k))
        });
    let Some(m) = missing else {
        return Ok(ThesisFit {
            written: write_thesis_dir(dir, task)?,
            unobserved: None,
        });
    };
    task.validate(&dir.display().to_string())?;
    std::fs::create_dir_all(dir).map_err(|e| io_err(dir, e))?;
    let mut written = Vec::new();
    if let Some(t) = &task.truth {
        for (name, text) in truth_files(t) {
            let p = dir.join(name);
            std::fs::write(&p, text).map_err(|e| io_err(&p, e))?;
            written.push(p);
        }
    }
    Ok(ThesisFit {
        written,
        unobserved: Some(m),
    })
}

/// What [`write_thesis_fit`] wrote.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ThesisFit {
    /// The files written.
    pub written: Vec<PathBuf>,
    /// The first unobserved pose, `(branch, frame)`, when the finger files were left out.
    pub unobserved: Option<(String, usize)>,
}

/// Reads a thesis folder (see the module docs).
pub fn read_thesis_dir(dir: &Path) -> Result<Task, Error> {
    let hand = nominal_hand();
    let mut unknown = Vec::new();
    let entries = std::fs::read_dir(dir).map_err(|e| io_err(dir, e))?;
    for e in entries {
        let e = e.map_err(|e| io_err(dir, e))?;
        let name = e.file_name().to_string_lossy().into_owned();
        if let Some(stem) = name.strip_suffix("FK.txt") {
            if Finger::ALL.iter().all(|f| f.fk_file_name() != name) {
                unknown.push(stem.to_string());
            }
        }
    }
    if let Some(u) = unknown.first() {
        return Err(Error::Parse {
            path: dir.join(format!("{u}FK.txt")),
            line: 0,
            expected:
                "a finger file: indexFK.txt, middleFK.txt, thirdFK.txt, fourthFK.txt or thumbFK.txt"
                    .into(),
            found: format!("unknown finger name `{u}`"),
        });
    }
    // Every expected name is looked at: one that is there but unusable (a folder, a FIFO, a
    // dangling link) is an error, never skipped.
    let mut fingers: Vec<Finger> = Vec::new();
    for f in Finger::ALL {
        if super::probe_file(&dir.join(f.fk_file_name()))? {
            fingers.push(f);
        }
    }
    if fingers.is_empty() {
        return Err(Error::Data {
            context: dir.display().to_string(),
            message: "no finger file (indexFK.txt, middleFK.txt, thirdFK.txt, fourthFK.txt, thumbFK.txt) in this folder".into(),
        });
    }
    let names: Vec<&str> = fingers.iter().map(|f| f.name()).collect();
    let model = hand.select_branches(&names)?;

    // Angles, if present: rows are joints, columns frames.
    let angles_path = dir.join(ANGLES_FILE);
    let angles = if super::probe_file(&angles_path)? {
        Some(read_angles(&angles_path, &hand, &model)?)
    } else {
        None
    };

    // FK files.
    let mut records = Vec::new();
    for f in &fingers {
        let p = dir.join(f.fk_file_name());
        let text = read_text(&p)?;
        let recs = parse_records(&p, &text)?;
        records.push((p, recs));
    }
    let m = match &angles {
        Some(a) => a.len(),
        None => records.iter().map(|(_, r)| r.len()).min().unwrap_or(0),
    };
    if m == 0 {
        return Err(Error::Data {
            context: dir.display().to_string(),
            message: "no frames".into(),
        });
    }
    let mut poses = Vec::new();
    for ((p, recs), (k, _)) in records.iter().zip(fingers.iter().enumerate()) {
        let ctx = Ctx { path: p };
        let own = model.branches[k].joints.len();
        let allowed = [1, own + 1, model.common.len() + own + 1];
        let n = recs.len();
        if n % m != 0 || !allowed.contains(&(n / m)) {
            let line = recs.last().map_or(0, |r| r.line() + 1);
            return Err(ctx.err(
                line,
                format!(
                    "{m} matrices (the nail pose per frame), or {} or {} ({} or {} blocks of {m})",
                    allowed[1] * m,
                    allowed[2] * m,
                    allowed[1],
                    allowed[2]
                ),
                format!("{n} matrices"),
            ));
        }
        let mut nail = Vec::with_capacity(m);
        for (i, r) in recs.iter().enumerate() {
            let q = parse_matrix(&ctx, r)?;
            if i >= n - m {
                nail.push(Some(q));
            }
        }
        poses.push(nail);
    }

    // Axes, if present.
    let axes_path = dir.join(AXES_FILE);
    let axes = if super::probe_file(&axes_path)? {
        Some(read_axes(&axes_path, &hand, &model)?)
    } else {
        None
    };

    let mut task = Task::from_poses(names.iter().map(|s| s.to_string()).collect(), Vec::new());
    task.poses = poses;
    if let (Some(angles), Some(axes)) = (angles, axes) {
        let q0 = angles[0].clone();
        let mut truth = model.with_axes(&axes).ok_or_else(|| Error::Data {
            context: axes_path.display().to_string(),
            message: "axis count does not match the joints".into(),
        })?;
        truth.name = format!("read from {}", dir.display());
        for (j, &a) in truth.joints_mut().zip(&q0) {
            j.lower -= a;
            j.upper -= a;
        }
        for (b, p) in truth.branches.iter_mut().zip(&task.poses) {
            if let Some(Some(q)) = p.first() {
                b.tool = *q;
            }
        }
        let rel = angles
            .iter()
            .map(|a| a.iter().zip(&q0).map(|(x, y)| x - y).collect())
            .collect();
        task.truth = Some(Truth {
            model: truth,
            angles: rel,
        });
    }
    task.validate(&dir.display().to_string())?;
    Ok(task)
}

/// Picks the rows of the model's joints out of `n` rows given for either the full hand or
/// only the model's joints; `None` when `n` is neither.
fn joint_rows(hand: &TreeModel, model: &TreeModel, n: usize) -> Option<Vec<usize>> {
    if n == model.dof() {
        return Some((0..n).collect());
    }
    if n != hand.dof() {
        return None;
    }
    let mut rows: Vec<usize> = (0..hand.common.len()).collect();
    for b in &model.branches {
        let k = hand.branch_index(&b.name)?;
        let off = hand.branch_offset(k);
        rows.extend(off..off + hand.branches[k].joints.len());
    }
    Some(rows)
}

fn count_error(ctx: &Ctx, recs: &[Node], hand: &TreeModel, model: &TreeModel, what: &str) -> Error {
    let line = recs.last().map_or(1, |r| r.line() + 1);
    ctx.err(
        line,
        format!(
            "{} lines ({what} of the fingers present) or {} (the whole hand)",
            model.dof(),
            hand.dof()
        ),
        format!("{} lines", recs.len()),
    )
}

/// `angles[frame][joint]` for the model's joints.
fn read_angles(path: &Path, hand: &TreeModel, model: &TreeModel) -> Result<Vec<Vec<f64>>, Error> {
    let ctx = Ctx { path };
    let recs = parse_records(path, &read_text(path)?)?;
    let rows = joint_rows(hand, model, recs.len())
        .ok_or_else(|| count_error(&ctx, &recs, hand, model, "one per joint"))?;
    let mut cols: Vec<Vec<f64>> = Vec::new();
    let mut m = None;
    for &r in &rows {
        let v = ctx.numbers(
            &recs[r],
            m,
            &format!("joint {}'s angles (one per frame)", r + 1),
        )?;
        if v.is_empty() {
            return Err(ctx.err(recs[r].line(), "at least one angle", "an empty list"));
        }
        m = Some(v.len());
        cols.push(v);
    }
    let m = m.unwrap_or(0);
    Ok((0..m)
        .map(|f| cols.iter().map(|c| c[f]).collect())
        .collect())
}

fn read_axes(path: &Path, hand: &TreeModel, model: &TreeModel) -> Result<Vec<Line>, Error> {
    let ctx = Ctx { path };
    let recs = parse_records(path, &read_text(path)?)?;
    let rows = joint_rows(hand, model, recs.len())
        .ok_or_else(|| count_error(&ctx, &recs, hand, model, "one axis per joint"))?;
    let mut out = Vec::with_capacity(rows.len());
    for &r in &rows {
        let node = &recs[r];
        let parts = ctx.lists(node, 2, "an axis {{direction}, {moment}}")?;
        let d = ctx.numbers(&parts[0], Some(3), "the axis direction")?;
        let mo = ctx.numbers(&parts[1], Some(3), "the axis moment")?;
        let d = Vector3::new(d[0], d[1], d[2]);
        let mo = Vector3::new(mo[0], mo[1], mo[2]);
        let n = d.norm();
        if (n - 1.0).abs() > 1e-6 || (d.dot(&mo)).abs() > 1e-6 * (1.0 + mo.norm()) {
            return Err(ctx.err(
                node.line(),
                "Plücker coordinates with a unit direction and a moment perpendicular to it",
                format!("|s| = {n}, s·s0 = {:e}", d.dot(&mo)),
            ));
        }
        // Keep the file's numbers exactly when they already satisfy eq. (4.8) to rounding.
        let l = if (n - 1.0).abs() < 1e-14 && d.dot(&mo).abs() < 1e-13 * (1.0 + mo.norm()) {
            Line::from_plucker_unchecked(d, mo)
        } else {
            Line::try_from_plucker(&d, &mo)
                .ok_or_else(|| ctx.err(node.line(), "a non-zero direction", "zero"))?
        };
        out.push(l);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{generate_task, random_subject, rng_for, GenOptions, SubjectOptions};
    use handsynth_dualquat::pose_distance;

    fn task(zero: bool, poses: usize) -> Task {
        let s = random_subject(
            &nominal_hand(),
            &SubjectOptions::default(),
            &mut rng_for(9, 1),
        )
        .expect("subject");
        generate_task(
            &s,
            &GenOptions {
                poses,
                zero,
                ..Default::default()
            },
            &mut rng_for(9, 0),
        )
    }

    fn assert_same(a: &Task, b: &Task) {
        assert_eq!(a.branches, b.branches);
        assert_eq!(a.n_frames(), b.n_frames());
        for (pa, pb) in a.poses.iter().flatten().zip(b.poses.iter().flatten()) {
            let (x, y) = (pa.expect("pose"), pb.expect("pose"));
            let (ang, d) = pose_distance(&x, &y);
            assert!(ang < 1e-12 && d < 1e-10, "{ang} {d}");
        }
        let (ta, tb) = (
            a.truth.as_ref().expect("truth"),
            b.truth.as_ref().expect("truth"),
        );
        assert_eq!(ta.angles, tb.angles);
        for (ja, jb) in ta.model.joints().zip(tb.model.joints()) {
            assert!(ja.axis.angle_to(&jb.axis) < 1e-14 && ja.axis.distance_to(&jb.axis) < 1e-12);
            assert!(ja.axis.direction().dot(jb.axis.direction()) > 0.0);
            assert_eq!(
                (&ja.name, ja.lower, ja.upper),
                (&jb.name, jb.lower, jb.upper)
            );
        }
    }

    #[test]
    fn a_fit_with_unobserved_poses_writes_its_angles_and_axes_but_no_finger_file() {
        let dir = tempfile::tempdir().expect("tempdir");
        let full = task(false, 6);
        let fit = write_thesis_fit(dir.path(), &full).expect("complete fit");
        assert_eq!(fit.unobserved, None);
        assert_eq!(fit.written.len(), 2 + full.branches.len());
        let mut gappy = full.clone();
        gappy.poses[1][3] = None;
        let d2 = dir.path().join("gappy");
        let fit = write_thesis_fit(&d2, &gappy).expect("fit with a gap");
        assert_eq!(fit.unobserved, Some((gappy.branches[1].clone(), 3)));
        let names: Vec<_> = fit
            .written
            .iter()
            .map(|p| p.file_name().expect("name").to_string_lossy().into_owned())
            .collect();
        assert_eq!(names, [ANGLES_FILE, AXES_FILE]);
        assert_eq!(
            std::fs::read_to_string(d2.join(ANGLES_FILE)).expect("angles"),
            std::fs::read_to_string(dir.path().join(ANGLES_FILE)).expect("angles")
        );
        assert!(write_thesis_dir(&dir.path().join("refused"), &gappy).is_err());
    }

    #[test]
    fn round_trip_zero_first_pose() {
        let dir = tempfile::tempdir().expect("tmp");
        let t = task(true, 40);
        let files = write_thesis_dir(dir.path(), &t).expect("write");
        assert_eq!(files.len(), 7);
        let back = read_thesis_dir(dir.path()).expect("read");
        assert_same(&t, &back);
        // And the files themselves round-trip: write what we read, same bytes.
        let dir2 = tempfile::tempdir().expect("tmp");
        write_thesis_dir(dir2.path(), &back).expect("write");
        for f in &files {
            let name = f.file_name().expect("name");
            let a = std::fs::read_to_string(f).expect("a");
            let b = std::fs::read_to_string(dir2.path().join(name)).expect("b");
            if name == AXES_FILE || name == ANGLES_FILE {
                assert_eq!(a, b, "{name:?}");
            }
        }
    }

    #[test]
    fn non_zero_first_pose_reads_back_rereferenced() {
        let dir = tempfile::tempdir().expect("tmp");
        let t = task(false, 20);
        write_thesis_dir(dir.path(), &t).expect("write");
        let back = read_thesis_dir(dir.path()).expect("read");
        let tb = back.truth.as_ref().expect("truth");
        assert!(tb.angles[0].iter().all(|&x| x == 0.0));
        // The truth model reproduces the poses.
        for f in 0..back.n_frames() {
            for (k, p) in crate::fk_all(&tb.model, &tb.angles[f]).iter().enumerate() {
                let (ang, d) = pose_distance(p, &back.poses[k][f].expect("pose"));
                assert!(ang < 1e-9 && d < 1e-8, "frame {f} branch {k}: {ang} {d}");
            }
        }
    }

    #[test]
    fn some_fingers_only_and_no_truth() {
        let dir = tempfile::tempdir().expect("tmp");
        let t = task(true, 10);
        write_thesis_dir(dir.path(), &t).expect("write");
        std::fs::remove_file(dir.path().join("middleFK.txt")).expect("rm");
        std::fs::remove_file(dir.path().join("thumbFK.txt")).expect("rm");
        let back = read_thesis_dir(dir.path()).expect("read");
        assert_eq!(back.branches, ["index", "third", "fourth"]);
        assert_eq!(
            back.truth.as_ref().expect("truth").model.dof(),
            3 + 4 + 5 + 5
        );
        std::fs::remove_file(dir.path().join(AXES_FILE)).expect("rm");
        let back = read_thesis_dir(dir.path()).expect("read");
        assert!(back.truth.is_none());
        std::fs::remove_file(dir.path().join(ANGLES_FILE)).expect("rm");
        let back = read_thesis_dir(dir.path()).expect("read");
        assert_eq!(back.n_frames(), 10);
    }

    #[test]
    fn all_joint_frames_form_is_accepted() {
        let dir = tempfile::tempdir().expect("tmp");
        let t = task(true, 6);
        write_thesis_dir(dir.path(), &t).expect("write");
        let tr = t.truth.as_ref().expect("truth");
        // Rewrite indexFK.txt with every joint frame, joint by joint.
        let frames: Vec<Vec<DualQuat>> = tr
            .angles
            .iter()
            .map(|q| crate::joint_frames(&tr.model, 0, q))
            .collect();
        let mut s = String::new();
        for j in 0..frames[0].len() {
            for f in &frames {
                s.push_str(&matrix_line(&f[j]));
                s.push('\n');
            }
        }
        std::fs::write(dir.path().join("indexFK.txt"), s).expect("write");
        let back = read_thesis_dir(dir.path()).expect("read");
        assert_same(&t, &back);
    }

    fn expect_error(mutate: impl FnOnce(&Path), needles: &[&str]) {
        let dir = tempfile::tempdir().expect("tmp");
        write_thesis_dir(dir.path(), &task(true, 5)).expect("write");
        mutate(dir.path());
        let e = read_thesis_dir(dir.path())
            .expect_err("must fail")
            .to_string();
        for n in needles {
            assert!(e.contains(n), "`{n}` not in: {e}");
        }
    }

    fn edit(p: &Path, f: impl FnOnce(String) -> String) {
        let s = std::fs::read_to_string(p).expect("read");
        std::fs::write(p, f(s)).expect("write");
    }

    #[test]
    fn truncated_file_is_refused_with_its_line() {
        expect_error(
            |d| {
                edit(&d.join("thirdFK.txt"), |s| s[..s.len() - 30].to_string());
            },
            &["thirdFK.txt:5", "end of file"],
        );
        expect_error(
            |d| {
                edit(&d.join("thumbFK.txt"), |s| {
                    s.lines().take(3).map(|l| format!("{l}\n")).collect()
                });
            },
            &["thumbFK.txt:4", "expected 5 matrices", "found 3 matrices"],
        );
    }

    #[test]
    fn wrong_counts_are_refused() {
        expect_error(
            |d| {
                edit(&d.join(ANGLES_FILE), |s| {
                    s.lines().skip(1).map(|l| format!("{l}\n")).collect()
                });
            },
            &["anglesTest.txt:26", "26 lines", "found 25 lines"],
        );
        expect_error(
            |d| {
                edit(&d.join(ANGLES_FILE), |s| {
                    s.replacen("}", ", 0.5}", 2).replacen(", 0.5}", "}", 1)
                });
            },
            &["anglesTest.txt:2", "5 numbers", "found 6 entries"],
        );
        expect_error(
            |d| {
                edit(&d.join(AXES_FILE), |s| s.replacen("}, {", ", 0}, {", 1));
            },
            &["axes.txt:1", "direction with 3 numbers"],
        );
    }

    #[test]
    fn nan_is_refused() {
        expect_error(
            |d| edit(&d.join("indexFK.txt"), |s| s.replacen("{{", "{{NaN, ", 1)),
            &["indexFK.txt:1", "finite number", "NaN"],
        );
    }

    #[test]
    fn non_orthonormal_rotation_is_refused() {
        expect_error(
            |d| {
                edit(&d.join("middleFK.txt"), |s| {
                    let mut lines: Vec<String> = s.lines().map(String::from).collect();
                    lines[2] = "{{1, 0, 0, 0}, {0, 1.1, 0, 0}, {0, 0, 1, 0}, {0, 0, 0, 1}}".into();
                    lines.join("\n") + "\n"
                });
            },
            &["middleFK.txt:3", "orthonormal"],
        );
    }

    #[test]
    fn unknown_finger_is_refused() {
        expect_error(
            |d| {
                std::fs::copy(d.join("indexFK.txt"), d.join("toeFK.txt")).expect("copy");
            },
            &["toeFK.txt", "unknown finger name `toe`"],
        );
        let mut t = task(true, 3);
        t.branches[0] = "toe".into();
        t.truth = None;
        let dir = tempfile::tempdir().expect("tmp");
        let e = write_thesis_dir(dir.path(), &t)
            .expect_err("refused")
            .to_string();
        assert!(e.contains("`toe` is not a finger"), "{e}");
    }
}
