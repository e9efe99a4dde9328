//! Joint angles as `angles.csv` and `angles.npz`, written beside the thesis-format
//! `anglesTest.txt` by `solve` (LM and GA) and `demo`, for spreadsheets, pandas and NumPy.
//!
//! * Columns: one per joint in the global joint order, named like the URDF/MJCF joints
//!   (ROS-safe: `common_FE`, `index_MCP_FE`; [`joint_names`]).
//! * Rows: one per frame of the task, in order, the frame's 0-based index first. Angles in rad,
//!   absolute (relative to the written model's reference configuration), the same numbers as
//!   `anglesTest.txt`.
//! * A joint's angle in a frame is unknown when none of the branches whose chain holds the
//!   joint is observed there (a common joint: no branch at all), or when it is not finite:
//!   an empty CSV cell and NaN in the `.npz`. Such frames are kept, never dropped.
//! * `angles.npz` holds `angles` (float64, `[frames, joints]`), `joint_names` (unicode,
//!   `[joints]`) and `frame` (int64, `[frames]`), readable by `numpy.load`.

use std::fmt::Write as _;
use std::io::Cursor;
use std::path::Path;

use anyhow::{bail, Context};
use handsynth_kinematics::io::geometry::{model_bodies, ros_safe, GeometryOptions};
use handsynth_kinematics::{Task, TreeModel};
use npyz::WriterBuilder;

/// The CSV file name.
pub const CSV_FILE: &str = "angles.csv";
/// The NumPy archive file name.
pub const NPZ_FILE: &str = "angles.npz";

/// The model's joint names as the URDF and MJCF exports spell them, in the global joint
/// order: the names of the dressed model's hinge bodies ([`model_bodies`]). For a model that
/// cannot be dressed (the exports then fail too) the qualified names made ROS safe.
pub fn joint_names(model: &TreeModel) -> Vec<String> {
    let fallback = || {
        model
            .qualified_joint_names()
            .iter()
            .map(|n| ros_safe(n))
            .collect()
    };
    let Ok(bodies) = model_bodies(model, &GeometryOptions::default()) else {
        return fallback();
    };
    let mut names = vec![None; model.dof()];
    for b in &bodies {
        if let Some(h) = &b.hinge {
            if let Some(slot) = names.get_mut(h.index) {
                *slot = Some(b.name.clone());
            }
        }
    }
    names
        .into_iter()
        .collect::<Option<Vec<_>>>()
        .unwrap_or_else(fallback)
}

/// The angles table, `[frame][joint]`, with `None` where the angle is unknown (see the module
/// docs). `angles` is `[frame][joint]` for `model`, one row per frame of `task`, whose branches
/// are `model`'s (a model branch that `task` lacks counts as observed).
pub fn known_angles(
    model: &TreeModel,
    angles: &[Vec<f64>],
    task: &Task,
) -> anyhow::Result<Vec<Vec<Option<f64>>>> {
    let n = model.dof();
    if angles.len() != task.n_frames() {
        bail!(
            "the fitted angles have {} frames, the task {}",
            angles.len(),
            task.n_frames()
        );
    }
    let branch_of_task: Vec<Option<usize>> = model
        .branches
        .iter()
        .map(|b| task.branches.iter().position(|t| *t == b.name))
        .collect();
    let observed = |k: usize, f: usize| {
        branch_of_task[k].is_none_or(|t| task.poses[t].get(f).is_some_and(Option::is_some))
    };
    let common = model.common.len();
    angles
        .iter()
        .enumerate()
        .map(|(f, row)| {
            if row.len() != n {
                bail!("frame {f}: {} angles, the model has {n} joints", row.len());
            }
            let any = (0..model.n_branches()).any(|k| observed(k, f));
            let mut out = Vec::with_capacity(n);
            for (j, &q) in row.iter().enumerate() {
                let known = if j < common {
                    any
                } else {
                    let k = (0..model.n_branches())
                        .rfind(|&k| model.branch_offset(k) <= j)
                        .unwrap_or(0);
                    observed(k, f)
                };
                out.push((known && q.is_finite()).then_some(q));
            }
            Ok(out)
        })
        .collect()
}

/// `angles.csv`: the header `frame,<joint>,...`, then one row per frame, each angle in its
/// shortest round-trip form (`{}`), an unknown one as an empty cell.
pub fn angles_csv(names: &[String], table: &[Vec<Option<f64>>]) -> String {
    let mut s = String::from("frame");
    for n in names {
        s.push(',');
        s.push_str(n);
    }
    s.push('\n');
    for (f, row) in table.iter().enumerate() {
        let _ = write!(s, "{f}");
        for q in row {
            s.push(',');
            if let Some(q) = q {
                let _ = write!(s, "{q}");
            }
        }
        s.push('\n');
    }
    s
}

/// `angles.npz`: `angles` (float64 `[frames, joints]`, NaN where unknown), `joint_names`
/// (unicode `[joints]`) and `frame` (int64 `[frames]`), deflate-compressed.
pub fn angles_npz(names: &[String], table: &[Vec<Option<f64>>]) -> anyhow::Result<Vec<u8>> {
    let frames = table.len();
    let joints = names.len();
    let mut npz = npyz::npz::NpzWriter::new(Cursor::new(Vec::new()));
    let opts = || {
        npyz::zip::write::FileOptions::default()
            .compression_method(npyz::zip::CompressionMethod::Deflated)
    };
    let mut w = npz
        .array::<f64>("angles", opts())?
        .default_dtype()
        .shape(&[frames as u64, joints as u64])
        .begin_nd()?;
    w.extend(
        table
            .iter()
            .flat_map(|r| r.iter().map(|q| q.unwrap_or(f64::NAN))),
    )?;
    w.finish()?;
    let width = names
        .iter()
        .map(|n| n.chars().count())
        .max()
        .unwrap_or(0)
        .max(1);
    let dtype: npyz::TypeStr = format!("<U{width}")
        .parse()
        .context("the joint names' NumPy type")?;
    let mut w = npz
        .array::<str>("joint_names", opts())?
        .dtype(npyz::DType::Plain(dtype))
        .shape(&[joints as u64])
        .begin_nd()?;
    for n in names {
        w.push(n)?;
    }
    w.finish()?;
    let mut w = npz
        .array::<i64>("frame", opts())?
        .default_dtype()
        .shape(&[frames as u64])
        .begin_nd()?;
    w.extend(0..frames as i64)?;
    w.finish()?;
    let cursor = npz
        .zip_writer()
        .finish()
        .context("cannot finish the .npz archive")?;
    Ok(cursor.into_inner())
}

/// Writes `<prefix>angles.csv` and `<prefix>angles.npz` into `dir`, each atomically, for
/// `model`'s `angles` (`[frame][joint]`, rad) over `task`'s frames.
pub fn write_angles(
    dir: &Path,
    prefix: &str,
    model: &TreeModel,
    angles: &[Vec<f64>],
    task: &Task,
) -> anyhow::Result<()> {
    let table = known_angles(model, angles, task)
        .with_context(|| format!("cannot write {}{CSV_FILE} in {}", prefix, dir.display()))?;
    let names = joint_names(model);
    super::write_atomic(
        &dir.join(format!("{prefix}{CSV_FILE}")),
        angles_csv(&names, &table).as_bytes(),
    )?;
    let npz =
        angles_npz(&names, &table).with_context(|| format!("cannot build {}{NPZ_FILE}", prefix))?;
    super::write_atomic(&dir.join(format!("{prefix}{NPZ_FILE}")), &npz)
}

/// [`write_angles`] for a task whose truth is the fitted model and its angles (the task the
/// thesis files are written from); nothing when it has no truth.
pub fn write_fitted(dir: &Path, task: &Task) -> anyhow::Result<()> {
    match &task.truth {
        Some(t) => write_angles(dir, "", &t.model, &t.angles, task),
        None => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use handsynth_kinematics::nominal_hand;

    fn task_for(model: &TreeModel, frames: usize) -> Task {
        let names: Vec<String> = model.branches.iter().map(|b| b.name.clone()).collect();
        let poses = vec![vec![handsynth_dualquat::DualQuat::identity(); frames]; names.len()];
        Task::from_poses(names, poses)
    }

    #[test]
    fn names_are_the_urdf_joint_names() {
        let h = nominal_hand();
        let names = joint_names(&h);
        assert_eq!(names.len(), h.dof());
        assert_eq!(names[0], "common_FE");
        assert!(names.contains(&"index_MCP_FE".to_string()), "{names:?}");
        let urdf = handsynth_kinematics::io::urdf::model_to_urdf(&h).expect("urdf");
        let mut at = 0;
        for n in &names {
            let tag = format!("<joint name=\"{n}\" type=\"revolute\"");
            let p = urdf[at..]
                .find(&tag)
                .unwrap_or_else(|| panic!("{tag} in order"));
            at += p;
        }
    }

    #[test]
    fn unobserved_frames_give_empty_cells_and_nan() {
        let h = nominal_hand();
        let mut task = task_for(&h, 3);
        // Frame 1: nothing observed; frame 2: all but index.
        for p in &mut task.poses {
            p[1] = None;
        }
        let index = h.branch_index("index").expect("index");
        task.poses[index][2] = None;
        let angles = vec![
            vec![0.25; h.dof()],
            vec![0.5; h.dof()],
            vec![f64::NAN; h.dof()],
        ];
        let mut angles = angles;
        angles[2][0] = -1.5;
        angles[2][h.branch_offset(1)] = 2.0;
        let table = known_angles(&h, &angles, &task).expect("table");
        assert!(table[0].iter().all(|q| *q == Some(0.25)));
        assert!(table[1].iter().all(Option::is_none));
        assert_eq!(table[2][0], Some(-1.5));
        assert_eq!(table[2][h.branch_offset(index)], None);
        let csv = angles_csv(&joint_names(&h), &table);
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(lines.len(), 4);
        assert_eq!(lines[2], format!("1{}", ",".repeat(h.dof())));
        assert!(lines[3].starts_with("2,-1.5,"), "{}", lines[3]);
        let npz = angles_npz(&joint_names(&h), &table).expect("npz");
        let mut a = npyz::npz::NpzArchive::new(Cursor::new(npz)).expect("archive");
        let arr = a.by_name("angles").expect("read").expect("angles");
        assert_eq!(arr.shape(), &[3, h.dof() as u64]);
        let v: Vec<f64> = arr.into_vec().expect("f64");
        assert_eq!(v[0], 0.25);
        assert!(v[h.dof()].is_nan());
        assert_eq!(v[2 * h.dof()], -1.5);
        let names = a.by_name("joint_names").expect("read").expect("names");
        let names: Vec<String> = names.into_vec().expect("str");
        assert_eq!(names, joint_names(&h));
        let fr: Vec<i64> = a
            .by_name("frame")
            .expect("read")
            .expect("frame")
            .into_vec()
            .expect("i64");
        assert_eq!(fr, vec![0, 1, 2]);
    }

    #[test]
    fn full_precision_and_shape_errors() {
        let h = nominal_hand();
        let task = task_for(&h, 1);
        let q = 0.1 + 0.2;
        let table = known_angles(&h, &[vec![q; h.dof()]], &task).expect("table");
        let csv = angles_csv(&joint_names(&h), &table);
        let cell = csv
            .lines()
            .nth(1)
            .expect("row")
            .split(',')
            .nth(1)
            .expect("cell");
        assert_eq!(cell.parse::<f64>().expect("number"), q);
        let e = known_angles(&h, &[vec![0.0; 3]], &task).expect_err("short row");
        assert!(e.to_string().contains("frame 0: 3 angles"), "{e}");
        let e = known_angles(&h, &[], &task).expect_err("no frames");
        assert!(e.to_string().contains("0 frames, the task 1"), "{e}");
    }
}
