//! Errors of the kinematics crate.

use std::path::PathBuf;

/// Everything this crate can refuse.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A model whose numbers or names do not make a valid tree.
    #[error("invalid model: {0}")]
    InvalidModel(String),
    /// A branch name the model does not have.
    #[error("unknown branch `{name}`; this model has: {}", known.join(", "))]
    UnknownBranch {
        /// The name asked for.
        name: String,
        /// The names the model has.
        known: Vec<String>,
    },
    /// A file could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A file's content is not what was expected.
    #[error("{}:{line}: expected {expected}, found {found}", path.display())]
    Parse {
        /// The file.
        path: PathBuf,
        /// 1-based line (0 when the whole file is at fault).
        line: usize,
        /// What the reader wanted.
        expected: String,
        /// What it found.
        found: String,
    },
    /// A JSON document that does not follow the schema.
    #[error("{}: {source}", path.display())]
    Json {
        /// The file.
        path: PathBuf,
        /// serde_json's message (with line and column).
        source: serde_json::Error,
    },
    /// Inconsistent data: counts that do not match, etc.
    #[error("{context}: {message}")]
    Data {
        /// Where (file, frame, branch).
        context: String,
        /// What is wrong.
        message: String,
    },
}
