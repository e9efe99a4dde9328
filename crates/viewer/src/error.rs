//! Errors of the viewer crate.

/// Everything the viewer can refuse. Every variant names the document (file name or the
/// label given to a pasted JSON string) it came from.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The document is not JSON, or not JSON of the expected shape.
    #[error("{source_name}: not a handsynth model or task: {source}")]
    Json {
        /// File name or label of the document.
        source_name: String,
        /// serde_json's message, with line and column.
        source: serde_json::Error,
    },
    /// The document is JSON but neither a model nor a task.
    #[error("{source_name}: {message}")]
    UnknownDocument {
        /// File name or label of the document.
        source_name: String,
        /// What was found instead.
        message: String,
    },
    /// A model or task that parses but fails its own validation.
    #[error("{source_name}: {source}")]
    Invalid {
        /// File name or label of the document.
        source_name: String,
        /// The kinematics crate's reason.
        source: handsynth_kinematics::Error,
    },
    /// A model or task file refused by `handsynth_kinematics::io` (its message names the
    /// file and, where known, the line).
    #[error(transparent)]
    Format(#[from] handsynth_kinematics::Error),
    /// A file could not be read.
    #[error("{path}: {message}")]
    Read {
        /// The file.
        path: String,
        /// The operating system's (or browser's) message.
        message: String,
    },
    /// A configuration vector of the wrong length was given for a model.
    #[error("model `{model}` has {dof} joints, but {given} angles were given")]
    AngleCount {
        /// The model's name.
        model: String,
        /// Its number of joints.
        dof: usize,
        /// The number of angles given.
        given: usize,
    },
}
