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
    /// A path that is there but is not a regular file (a folder, a FIFO, a device, a
    /// symbolic link to nothing) where a file was expected. Detected from the file's
    /// metadata, before opening it (opening a FIFO would block).
    #[error("{}: is {found}, expected a regular file", path.display())]
    NotAFile {
        /// The path.
        path: PathBuf,
        /// What it is instead.
        found: String,
    },
    /// A file or value beyond one of the stated limits ([`crate::limits`],
    /// `docs/LIMITS.md`).
    #[error("{context}: {what} is {value}, over the limit of {limit}")]
    Limit {
        /// Where (file, line, frame, branch, joint).
        context: String,
        /// What was measured.
        what: String,
        /// Its value.
        value: String,
        /// The limit it broke.
        limit: String,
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
