//! Files: versioned JSON for models (`handsynth.model/1`) and tasks (`handsynth.task/1`), the
//! thesis's text format ([`thesis`], App. D.2) and URDF ([`urdf`]).
//!
//! # JSON schemas
//! * **Model** (`handsynth.model/1`, [`ModelFile`]): `schema`, `name`, `common` (joints),
//!   `branches` (`name`, `joints`, `tool`); a joint is `name`, `axis` (`dir`: unit direction,
//!   `moment`: Plücker moment, mm, in the reference configuration), `lower`, `upper` (rad); a
//!   pose (`tool`) is a unit dual quaternion `{"real": [i, j, k, w], "dual": [i, j, k, w]}`
//!   (`real + ε ½ t real`, mm). `topology` and `dh` (each branch chain's D-H parameters,
//!   [`crate::dh`]) are written for reading by people and other tools and ignored on input:
//!   the axes are the model.
//! * **Task** (`handsynth.task/1`, [`crate::Task`]): `schema`, `branches`, `pose_frame`
//!   (`model` or `camera`), optional `frame_names`, `poses[branch][frame]` (a pose or `null`
//!   where not observed), optional `truth` (`model` as above without the schema tag, and
//!   `angles[frame][joint]`).
//!
//! Numbers round-trip exactly (shortest representation, correctly rounded parsing).

pub mod braces;
pub mod geometry;
pub mod mjcf;
pub mod thesis;
pub mod urdf;

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::dh::{branch_dh, DhChain};
use crate::limits::{MAX_MODEL_FILE_BYTES, MAX_TASK_FILE_BYTES};
use crate::{Branch, Error, Joint, Task, TreeModel, TASK_SCHEMA};

/// The schema tag of model files.
pub const MODEL_SCHEMA: &str = "handsynth.model/1";

/// Joint counts, for people reading a model file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Topology {
    /// Joints of the common chain.
    pub common: usize,
    /// `[branch name, joints]` in branch order.
    pub branches: Vec<(String, usize)>,
    /// All joints.
    pub dof: usize,
}

/// One branch chain's D-H parameters (common joints, then the branch's).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BranchDh {
    /// The branch.
    pub branch: String,
    /// Its chain in D-H form.
    pub chain: DhChain,
}

/// The on-disk form of a model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModelFile {
    /// Always [`MODEL_SCHEMA`].
    pub schema: String,
    /// The model's name.
    pub name: String,
    /// Informational: joint counts.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub topology: Option<Topology>,
    /// The common chain.
    pub common: Vec<Joint>,
    /// The branches.
    pub branches: Vec<Branch>,
    /// Informational: D-H parameters of every branch chain.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub dh: Vec<BranchDh>,
}

impl ModelFile {
    /// The file form of `model`, with topology and D-H parameters filled in.
    pub fn new(model: &TreeModel) -> Self {
        Self {
            schema: MODEL_SCHEMA.to_string(),
            name: model.name.clone(),
            topology: Some(Topology {
                common: model.common.len(),
                branches: model
                    .branches
                    .iter()
                    .map(|b| (b.name.clone(), b.joints.len()))
                    .collect(),
                dof: model.dof(),
            }),
            common: model.common.clone(),
            branches: model.branches.clone(),
            dh: (0..model.n_branches())
                .map(|k| BranchDh {
                    branch: model.branches[k].name.clone(),
                    chain: branch_dh(model, k),
                })
                .collect(),
        }
    }

    /// The model (schema checked, model validated).
    pub fn into_model(self, context: &str) -> Result<TreeModel, Error> {
        if self.schema != MODEL_SCHEMA {
            return Err(Error::Data {
                context: context.to_string(),
                message: format!("schema is `{}`, expected `{MODEL_SCHEMA}`", self.schema),
            });
        }
        let m = TreeModel {
            name: self.name,
            common: self.common,
            branches: self.branches,
        };
        m.validate().map_err(|e| Error::Data {
            context: context.to_string(),
            message: e.to_string(),
        })?;
        Ok(m)
    }
}

fn json_err(path: &Path, source: serde_json::Error) -> Error {
    Error::Json {
        path: path.to_path_buf(),
        source,
    }
}

fn io_err(path: &Path, source: std::io::Error) -> Error {
    Error::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// What a path that is not a regular file is, in words, from its (not followed) metadata.
fn kind_of(ft: std::fs::FileType) -> &'static str {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if ft.is_fifo() {
            return "a FIFO (named pipe)";
        }
        if ft.is_socket() {
            return "a socket";
        }
        if ft.is_char_device() {
            return "a character device";
        }
        if ft.is_block_device() {
            return "a block device";
        }
    }
    if ft.is_dir() {
        "a folder"
    } else if ft.is_symlink() {
        "a symbolic link"
    } else {
        "not a regular file"
    }
}

/// Whether `path` is there (`Ok(false)`: nothing by that name), and if so that it is a
/// regular file or a symbolic link to one. Anything else there (a folder, a FIFO, a device,
/// a link to nothing or to a non-file) is an [`Error::NotAFile`] saying what it is. Looks at
/// metadata only: never opens the path, so a FIFO cannot block.
pub fn probe_file(path: &Path) -> Result<bool, Error> {
    let own = match std::fs::symlink_metadata(path) {
        Ok(m) => m,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(false),
        Err(e) => return Err(io_err(path, e)),
    };
    let target = if own.file_type().is_symlink() {
        match std::fs::metadata(path) {
            Ok(m) => m,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                let to = std::fs::read_link(path)
                    .map(|t| format!(" to `{}`", t.display()))
                    .unwrap_or_default();
                return Err(Error::NotAFile {
                    path: path.to_path_buf(),
                    found: format!("a dangling symbolic link{to} (its target does not exist)"),
                });
            }
            Err(e) => return Err(io_err(path, e)),
        }
    } else {
        own.clone()
    };
    if target.is_file() {
        return Ok(true);
    }
    let what = kind_of(target.file_type());
    Err(Error::NotAFile {
        path: path.to_path_buf(),
        found: if own.file_type().is_symlink() {
            format!("a symbolic link to {what}")
        } else {
            what.to_string()
        },
    })
}

/// Reads a text file of at most `max_bytes` bytes: refuses anything that is not a regular
/// file ([`probe_file`]: checked before opening, so a FIFO cannot block), a file over the
/// limit (from its size, before reading; and while reading, should it grow), and bytes that
/// are not UTF-8 (with the line of the first bad byte). `what` names the kind of file in the
/// size error (e.g. "a task file").
pub fn read_text_limited(path: &Path, max_bytes: u64, what: &str) -> Result<String, Error> {
    use std::io::Read as _;
    if !probe_file(path)? {
        return Err(io_err(
            path,
            std::io::Error::new(std::io::ErrorKind::NotFound, "no such file"),
        ));
    }
    let too_big = |size: String| Error::Limit {
        context: path.display().to_string(),
        what: format!("the size of {what}"),
        value: size,
        limit: format!("{max_bytes} bytes"),
    };
    let len = std::fs::metadata(path).map_err(|e| io_err(path, e))?.len();
    if len > max_bytes {
        return Err(too_big(format!("{len} bytes")));
    }
    let f = std::fs::File::open(path).map_err(|e| io_err(path, e))?;
    let mut bytes = Vec::with_capacity(usize::try_from(len).unwrap_or(0));
    f.take(max_bytes + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| io_err(path, e))?;
    if bytes.len() as u64 > max_bytes {
        return Err(too_big(format!(
            "more than {max_bytes} bytes (it grew while read)"
        )));
    }
    String::from_utf8(bytes).map_err(|e| {
        let at = e.utf8_error().valid_up_to();
        let b = e.as_bytes();
        Error::Parse {
            path: path.to_path_buf(),
            line: 1 + b[..at].iter().filter(|&&c| c == b'\n').count(),
            expected: "UTF-8 text".into(),
            found: format!("the byte 0x{:02x} at offset {at}", b[at]),
        }
    })
}

fn write_text(path: &Path, text: &str) -> Result<(), Error> {
    if let Some(d) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(d).map_err(|e| Error::Io {
            path: d.to_path_buf(),
            source: e,
        })?;
    }
    std::fs::write(path, text).map_err(|e| Error::Io {
        path: path.to_path_buf(),
        source: e,
    })
}

#[derive(Deserialize)]
struct SchemaOnly {
    schema: Option<String>,
}

/// A model as `handsynth.model/1` JSON text.
pub fn model_to_json(model: &TreeModel) -> String {
    // Serialising plain data with finite numbers cannot fail.
    serde_json::to_string_pretty(&ModelFile::new(model)).unwrap_or_default() + "\n"
}

/// A model from JSON text: a `handsynth.model/1` document, or the truth model of a
/// `handsynth.task/1` document. `path` names the source in errors.
pub fn model_from_json(text: &str, path: &Path) -> Result<TreeModel, Error> {
    let ctx = path.display().to_string();
    let tag: SchemaOnly = serde_json::from_str(text).map_err(|e| json_err(path, e))?;
    match tag.schema.as_deref() {
        Some(MODEL_SCHEMA) => {
            let f: ModelFile = serde_json::from_str(text).map_err(|e| json_err(path, e))?;
            f.into_model(&ctx)
        }
        Some(TASK_SCHEMA) => {
            let t = task_from_json(text, path)?;
            t.truth.map(|t| t.model).ok_or_else(|| Error::Data {
                context: ctx,
                message: "this task has no truth model".into(),
            })
        }
        other => Err(Error::Data {
            context: ctx,
            message: format!(
                "schema is {}, expected `{MODEL_SCHEMA}` (or a `{TASK_SCHEMA}` with a truth)",
                other.map_or("missing".to_string(), |s| format!("`{s}`"))
            ),
        }),
    }
}

/// Reads a model: URDF when the name ends in `.urdf`, JSON otherwise.
/// Files over [`MAX_MODEL_FILE_BYTES`], and paths that are not regular files, are refused
/// before reading.
pub fn read_model(path: &Path) -> Result<TreeModel, Error> {
    let text = read_text_limited(path, MAX_MODEL_FILE_BYTES, "a model file")?;
    if path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("urdf"))
    {
        urdf::model_from_urdf(&text, path)
    } else {
        model_from_json(&text, path)
    }
}

/// Writes a model as `handsynth.model/1` JSON.
pub fn write_model_json(path: &Path, model: &TreeModel) -> Result<(), Error> {
    write_text(path, &model_to_json(model))
}

/// A task as JSON text.
pub fn task_to_json(task: &Task) -> String {
    serde_json::to_string_pretty(task).unwrap_or_default() + "\n"
}

/// A task from JSON text, validated: schema, counts, unit poses, and branch names that the
/// truth model (if any) has. `path` names the source in errors.
pub fn task_from_json(text: &str, path: &Path) -> Result<Task, Error> {
    let t: Task = serde_json::from_str(text).map_err(|e| json_err(path, e))?;
    let ctx = path.display().to_string();
    t.validate(&ctx)?;
    if let Some(tr) = &t.truth {
        for b in &t.branches {
            if tr.model.branch_index(b).is_none() {
                return Err(Error::Data {
                    context: ctx,
                    message: format!(
                        "unknown branch `{b}`: the truth model has {}",
                        tr.model
                            .branches
                            .iter()
                            .map(|b| b.name.as_str())
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                });
            }
        }
    }
    Ok(t)
}

/// Reads a task: a thesis folder ([`thesis::read_thesis_dir`]) or a task JSON file (over
/// [`MAX_TASK_FILE_BYTES`], or not a regular file: refused before reading).
pub fn read_task(path: &Path) -> Result<Task, Error> {
    if path.is_dir() {
        thesis::read_thesis_dir(path)
    } else {
        task_from_json(&read_task_text(path)?, path)
    }
}

/// The text of a task JSON file, with the checks of [`read_task`] (file type, size, UTF-8);
/// for callers that look at the document before parsing it as a task.
pub fn read_task_text(path: &Path) -> Result<String, Error> {
    read_text_limited(path, MAX_TASK_FILE_BYTES, "a task file")
}

/// Writes a task as JSON.
pub fn write_task_json(path: &Path, task: &Task) -> Result<(), Error> {
    write_text(path, &task_to_json(task))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{generate_task, nominal_hand, random_subject, rng_for, GenOptions, SubjectOptions};

    #[test]
    fn model_json_round_trips_exactly() {
        let s = random_subject(
            &nominal_hand(),
            &SubjectOptions::default(),
            &mut rng_for(2, 1),
        )
        .expect("subject");
        let text = model_to_json(&s);
        assert!(text.contains("\"schema\": \"handsynth.model/1\""));
        assert!(text.contains("\"dh\""));
        let back = model_from_json(&text, Path::new("m.json")).expect("read");
        assert_eq!(back, s);
        assert_eq!(model_to_json(&back), text);
    }

    #[test]
    fn task_json_round_trips_exactly() {
        let s = random_subject(
            &nominal_hand(),
            &SubjectOptions::default(),
            &mut rng_for(2, 1),
        )
        .expect("subject");
        let t = generate_task(
            &s,
            &GenOptions {
                poses: 30,
                ..Default::default()
            },
            &mut rng_for(2, 0),
        );
        let dir = tempfile::tempdir().expect("tmp");
        let p = dir.path().join("sub/task.json");
        write_task_json(&p, &t).expect("write");
        let back = read_task(&p).expect("read");
        assert_eq!(back, t);
        assert_eq!(task_to_json(&back), task_to_json(&t));
        // A task's truth model reads as a model.
        assert_eq!(read_model(&p).expect("model"), s);
    }

    #[test]
    fn bad_json_is_refused_with_location() {
        let t = generate_task(
            &nominal_hand(),
            &GenOptions {
                poses: 3,
                ..Default::default()
            },
            &mut rng_for(2, 0),
        );
        let text = task_to_json(&t);
        let p = Path::new("task.json");
        let e = task_from_json(&text[..text.len() / 2], p)
            .expect_err("truncated")
            .to_string();
        assert!(e.contains("task.json") && e.contains("line"), "{e}");
        let e = task_from_json(&text.replacen("handsynth.task/1", "handsynth.task/9", 1), p)
            .expect_err("schema")
            .to_string();
        assert!(e.contains("expected `handsynth.task/1`"), "{e}");
        let e = task_from_json(&text.replacen("\"index\"", "\"toe\"", 1), p)
            .expect_err("unknown branch")
            .to_string();
        assert!(e.contains("unknown branch `toe`"), "{e}");
        // A non-unit pose: scale the first real part.
        let mut bad = t.clone();
        bad.poses[0][1] = bad.poses[0][1].map(|q| q.scale(1.5));
        let e = task_from_json(&task_to_json(&bad), p)
            .expect_err("non-unit")
            .to_string();
        assert!(e.contains("frame 1") && e.contains("unit"), "{e}");
        let e = model_from_json("{\"schema\": \"x\"}", Path::new("m.json"))
            .expect_err("schema")
            .to_string();
        assert!(e.contains("m.json") && e.contains("`x`"), "{e}");
    }

    fn small_task() -> Task {
        generate_task(
            &nominal_hand(),
            &GenOptions {
                poses: 3,
                ..Default::default()
            },
            &mut rng_for(2, 0),
        )
    }

    fn refused(t: &Task, needles: &[&str]) {
        let e = task_from_json(&task_to_json(t), Path::new("t.json"))
            .expect_err("refused")
            .to_string();
        for n in needles {
            assert!(e.contains(n), "`{n}` not in: {e}");
        }
    }

    #[test]
    fn implausible_tasks_are_refused_with_the_limit() {
        let t = small_task();
        let mut dup = t.clone();
        dup.branches[3] = "middle".into();
        refused(
            &dup,
            &[
                "t.json",
                "branch name `middle` appears twice (branches 1 and 3)",
            ],
        );
        let mut empty = t.clone();
        empty.poses.iter_mut().for_each(Vec::clear);
        empty.truth = None;
        refused(&empty, &["t.json", "no frames"]);
        let mut none = t.clone();
        none.branches.clear();
        none.poses.clear();
        none.truth = None;
        refused(&none, &["t.json", "no branches"]);
        let mut far = t.clone();
        far.poses[4][2] = Some(handsynth_dualquat::DualQuat::from_translation(
            &nalgebra::Vector3::new(0.0, 0.0, -1e300),
        ));
        refused(
            &far,
            &[
                "t.json: branch `thumb`, frame 2",
                "1e300 mm",
                "limit of 10000 mm",
            ],
        );
        // Just inside the limit is fine.
        far.poses[4][2] = Some(handsynth_dualquat::DualQuat::from_translation(
            &nalgebra::Vector3::new(0.0, 0.0, -9999.0),
        ));
        task_from_json(&task_to_json(&far), Path::new("t.json")).expect("inside the limit");
        let mut angle = t.clone();
        if let Some(tr) = angle.truth.as_mut() {
            tr.angles[1][7] = 2e4;
        }
        refused(&angle, &["truth frame 1, joint 7", "20000 rad"]);
        let mut model = t;
        if let Some(tr) = model.truth.as_mut() {
            tr.model.branches[0].joints[0].upper = 1e308;
        }
        refused(&model, &["truth model", "1e308 rad", "12.566371 rad"]);
    }

    #[test]
    fn implausible_models_are_refused_with_the_limit() {
        let h = nominal_hand();
        let check = |m: &TreeModel, needles: &[&str]| {
            let e = m.validate().expect_err("refused").to_string();
            for n in needles {
                assert!(e.contains(n), "`{n}` not in: {e}");
            }
        };
        let mut m = h.clone();
        m.branches[1].tool =
            handsynth_dualquat::DualQuat::from_translation(&nalgebra::Vector3::new(2e4, 0.0, 0.0));
        check(&m, &["branch `middle`", "20000 mm", "limit of 10000 mm"]);
        let mut m = h.clone();
        m.common[0].axis = handsynth_dualquat::Line::from_point_dir(
            &nalgebra::Vector3::new(0.0, 5e4, 0.0),
            &nalgebra::Vector3::x(),
        );
        check(&m, &["common joint", "|moment|", "limit of 10000 mm"]);
        let mut m = h.clone();
        m.branches[4].joints[2].lower = -20.0;
        check(&m, &["thumb joint", "is 20 rad", "4π"]);
        let mut m = h.clone();
        m.branches[0].joints[2].name = m.branches[0].joints[1].name.clone();
        check(&m, &["appears twice in branch `index`"]);
        let mut m = h;
        m.branches[2].name = "index".into();
        check(
            &m,
            &["branch name `index` appears twice (branches 0 and 2)"],
        );
    }

    #[cfg(unix)]
    #[test]
    fn files_that_are_not_regular_files_or_too_big_are_refused_unopened() {
        let dir = tempfile::tempdir().expect("tmp");
        let d = dir.path();
        assert!(!probe_file(&d.join("absent")).expect("absent is fine"));
        std::fs::write(d.join("f.json"), "{}").expect("write");
        assert!(probe_file(&d.join("f.json")).expect("a file"));
        std::os::unix::fs::symlink(d.join("f.json"), d.join("link.json")).expect("link");
        assert!(probe_file(&d.join("link.json")).expect("a link to a file"));
        std::os::unix::fs::symlink(d.join("gone"), d.join("dangling.json")).expect("link");
        let e = probe_file(&d.join("dangling.json"))
            .expect_err("dangling")
            .to_string();
        assert!(
            e.contains("dangling.json: is a dangling symbolic link"),
            "{e}"
        );
        std::os::unix::fs::symlink(d, d.join("dirlink")).expect("link");
        let e = probe_file(&d.join("dirlink"))
            .expect_err("dir link")
            .to_string();
        assert!(e.contains("a symbolic link to a folder"), "{e}");
        let e = read_task(&d.join("dangling.json"))
            .expect_err("task")
            .to_string();
        assert!(e.contains("dangling"), "{e}");
        // Size: from the metadata (a sparse file), before reading.
        let big = d.join("big.json");
        std::fs::File::create(&big)
            .expect("create")
            .set_len(crate::limits::MAX_MODEL_FILE_BYTES + 1)
            .expect("len");
        let e = read_model(&big).expect_err("big").to_string();
        assert!(
            e.contains("big.json: the size of a model file is 67108865 bytes")
                && e.contains("limit of 67108864 bytes"),
            "{e}"
        );
        // Not UTF-8: the line of the first bad byte.
        std::fs::write(d.join("bin.json"), b"{\n\n\xff}").expect("write");
        let e = read_task(&d.join("bin.json"))
            .expect_err("binary")
            .to_string();
        assert!(
            e.contains("bin.json:3: expected UTF-8 text, found the byte 0xff"),
            "{e}"
        );
    }

    #[test]
    fn deep_json_is_a_clean_located_error() {
        // Where the schema expects a value: a type error at the second `[`.
        let deep = format!(
            "{{\"schema\": \"handsynth.task/1\", \"branches\": {}",
            "[".repeat(20_000)
        );
        let e = task_from_json(&deep, Path::new("t.json"))
            .expect_err("deep")
            .to_string();
        assert!(e.contains("t.json") && e.contains("line 1"), "{e}");
        // Where values are skipped (an unknown field): serde_json skips without recursing.
        let deep = format!(
            "{{\"schema\": \"handsynth.model/1\", \"x\": {}",
            "[".repeat(20_000)
        );
        let e = model_from_json(&deep, Path::new("m.json"))
            .expect_err("deep")
            .to_string();
        assert!(e.contains("m.json") && e.contains("line 1"), "{e}");
        // A generic JSON value (what callers probe a file with) meets the recursion limit.
        let e = serde_json::from_str::<serde_json::Value>(&deep).expect_err("deep");
        assert!(e.to_string().contains("recursion limit exceeded"), "{e}");
    }
}
