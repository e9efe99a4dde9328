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

fn read_text(path: &Path) -> Result<String, Error> {
    std::fs::read_to_string(path).map_err(|e| Error::Io {
        path: path.to_path_buf(),
        source: e,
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
pub fn read_model(path: &Path) -> Result<TreeModel, Error> {
    let text = read_text(path)?;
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

/// Reads a task: a thesis folder ([`thesis::read_thesis_dir`]) or a task JSON file.
pub fn read_task(path: &Path) -> Result<Task, Error> {
    if path.is_dir() {
        thesis::read_thesis_dir(path)
    } else {
        task_from_json(&read_text(path)?, path)
    }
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
}
