//! Reading the documents the viewer can show: models and tasks.
//!
//! The file formats have one home, `handsynth_kinematics::io`; this module only decides
//! which reader a document needs, by its content (or a `.urdf` name), not its file name:
//! * `"schema": "handsynth.model/1"` → [`io::model_from_json`];
//! * `"schema": "handsynth.task/1"` → [`io::task_from_json`] (validated, its truth too);
//! * no schema tag, but `common` and `branches` → a bare serialised [`TreeModel`], validated;
//! * a name ending in `.urdf` → [`io::urdf::model_from_urdf`].
//!
//! Anything else is an [`Error`] naming the document.

use std::path::Path;

use handsynth_kinematics::io::{self, MODEL_SCHEMA};
use handsynth_kinematics::{Task, TreeModel, TASK_SCHEMA};
use serde_json::Value;

use crate::Error;

/// A parsed document.
#[derive(Clone, Debug, PartialEq)]
pub enum Document {
    /// A tree model.
    Model(TreeModel),
    /// A task (measured nail poses, perhaps with ground truth).
    Task(Task),
}

/// Parses a document's text; `source_name` (a file name, or a label for pasted text) names
/// it in errors.
pub fn parse_document(source_name: &str, text: &str) -> Result<Document, Error> {
    let path = Path::new(source_name);
    if path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("urdf"))
    {
        return Ok(Document::Model(io::urdf::model_from_urdf(text, path)?));
    }
    let value: Value = serde_json::from_str(text).map_err(|source| Error::Json {
        source_name: source_name.to_string(),
        source,
    })?;
    let obj = value.as_object().ok_or_else(|| Error::UnknownDocument {
        source_name: source_name.to_string(),
        message: "the top level is not a JSON object".into(),
    })?;
    match obj.get("schema").and_then(Value::as_str) {
        Some(MODEL_SCHEMA) => Ok(Document::Model(io::model_from_json(text, path)?)),
        Some(TASK_SCHEMA) => Ok(Document::Task(io::task_from_json(text, path)?)),
        None if obj.contains_key("common") && obj.contains_key("branches") => {
            // Parsed again from the text so that errors carry line and column.
            let model: TreeModel = serde_json::from_str(text).map_err(|source| Error::Json {
                source_name: source_name.to_string(),
                source,
            })?;
            model.validate().map_err(|source| Error::Invalid {
                source_name: source_name.to_string(),
                source,
            })?;
            Ok(Document::Model(model))
        }
        other => Err(Error::UnknownDocument {
            source_name: source_name.to_string(),
            message: format!(
                "neither a model (`\"schema\": \"{MODEL_SCHEMA}\"`) nor a task \
                 (`\"schema\": \"{TASK_SCHEMA}\"`); schema tag: {}",
                other.unwrap_or("none")
            ),
        }),
    }
}

/// A model as `handsynth.model/1` JSON (the web page's `nominal_model_json` hook).
pub fn model_to_json(model: &TreeModel) -> String {
    io::model_to_json(model)
}

#[cfg(test)]
mod tests {
    use super::*;
    use handsynth_kinematics::{fk_all, nominal_hand};

    #[test]
    fn model_round_trip_bare_and_urdf_forms() {
        let hand = nominal_hand();
        let text = model_to_json(&hand);
        assert_eq!(
            parse_document("hand.json", &text).unwrap(),
            Document::Model(hand.clone())
        );
        // A bare serialised TreeModel (no schema tag) is accepted too.
        let bare = serde_json::to_string(&hand).unwrap();
        assert_eq!(
            parse_document("bare.json", &bare).unwrap(),
            Document::Model(hand.clone())
        );
        // URDF, recognised by the name.
        let urdf = handsynth_kinematics::io::urdf::model_to_urdf(&hand).unwrap();
        assert!(matches!(
            parse_document("hand.urdf", &urdf).unwrap(),
            Document::Model(m) if m.dof() == 26
        ));
    }

    #[test]
    fn task_is_recognised_and_validated() {
        let hand = nominal_hand();
        let nails = fk_all(&hand, &vec![0.0; hand.dof()]);
        let task = Task::from_poses(vec!["index".into()], vec![vec![nails[0]; 3]]);
        let text = serde_json::to_string(&task).unwrap();
        assert_eq!(
            parse_document("t.json", &text).unwrap(),
            Document::Task(task.clone())
        );
        let mut bad = task;
        bad.poses[0].pop();
        bad.branches.push("thumb".into());
        let e = parse_document("bad.json", &serde_json::to_string(&bad).unwrap()).unwrap_err();
        assert!(e.to_string().starts_with("bad.json: "), "{e}");
    }

    #[test]
    fn bad_documents_name_the_source() {
        let e = parse_document("x.json", "{ not json").unwrap_err();
        assert!(matches!(e, Error::Json { .. }));
        assert!(e.to_string().contains("x.json") && e.to_string().contains("line 1"));
        let e = parse_document("y.json", "[1, 2]").unwrap_err();
        assert!(e.to_string().contains("y.json") && e.to_string().contains("not a JSON object"));
        let e = parse_document("z.json", r#"{"schema": "other/1"}"#).unwrap_err();
        assert!(e.to_string().contains("other/1"), "{e}");
        // A model that parses but is invalid (no branches).
        let e =
            parse_document("m.json", r#"{"name": "m", "common": [], "branches": []}"#).unwrap_err();
        assert!(matches!(e, Error::Invalid { .. }), "{e}");
        assert!(e.to_string().contains("m.json"));
        let e = parse_document(
            "n.json",
            r#"{"schema": "handsynth.model/1", "name": "m", "common": [], "branches": []}"#,
        )
        .unwrap_err();
        assert!(e.to_string().contains("n.json"), "{e}");
    }
}
