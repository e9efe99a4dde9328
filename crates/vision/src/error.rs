//! Errors of this crate: one enum, every input error names its file, line or frame.

use std::path::PathBuf;

/// What is wrong in a calibration file (the `what` of [`Error::Calibration`]).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CalibrationIssue {
    /// The file's format could not be recognised from its extension or first bytes.
    #[error("unrecognised calibration format (expected OpenCV FileStorage YAML or XML, or JSON)")]
    UnknownFormat,
    /// A required key is absent.
    #[error("missing key `{key}`")]
    MissingKey {
        /// The key.
        key: &'static str,
    },
    /// A number could not be parsed.
    #[error("`{key}`: cannot read `{token}` as a number")]
    BadNumber {
        /// The key whose value it is.
        key: String,
        /// The offending text.
        token: String,
    },
    /// A matrix has the wrong shape.
    #[error("`{key}` is {rows}x{cols}, expected {expected}")]
    BadShape {
        /// The key.
        key: &'static str,
        /// Rows declared.
        rows: usize,
        /// Columns declared.
        cols: usize,
        /// What was expected, in words.
        expected: &'static str,
    },
    /// `data` holds a different number of values than `rows * cols`.
    #[error("`{key}` declares {expected} values (rows x cols) but data holds {found}")]
    DataCount {
        /// The key.
        key: String,
        /// `rows * cols`.
        expected: usize,
        /// Values found.
        found: usize,
    },
    /// A syntax error.
    #[error("syntax error: expected {expected}")]
    Syntax {
        /// What the parser expected, in words.
        expected: &'static str,
    },
    /// A value is out of range (negative focal length, zero image size, NaN...).
    #[error("`{key}` = {value} is invalid: {reason}")]
    BadValue {
        /// The key.
        key: &'static str,
        /// The value.
        value: f64,
        /// Why, in words.
        reason: &'static str,
    },
    /// The JSON form failed to deserialize.
    #[error("JSON: {0}")]
    Json(String),
    /// Elements nested deeper than the reader accepts.
    #[error("elements nested deeper than {limit} levels (the limit of the calibration reader)")]
    TooDeep {
        /// The deepest nesting accepted.
        limit: usize,
    },
    /// A key is given twice (the file is ambiguous).
    #[error("`{key}` is given twice (first on line {first_line})")]
    DuplicateKey {
        /// The key (`name.field` inside a matrix).
        key: String,
        /// The line of its first occurrence.
        first_line: usize,
    },
}

/// Errors of `handsynth-vision`.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file could not be read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// A file is larger than the limit for its kind; refused before it is read.
    #[error("{path}: {size} bytes, more than the {limit}-byte limit for {what}")]
    FileTooLarge {
        /// The file.
        path: PathBuf,
        /// Its size in bytes.
        size: u64,
        /// The limit in bytes.
        limit: u64,
        /// The kind of file, in words.
        what: &'static str,
    },
    /// A frame path is not a readable regular file (a folder, a dangling link, a FIFO...).
    #[error("frame {index} ({path}) is {kind}, not an image file")]
    NotAFile {
        /// 0-based position in the sequence.
        index: usize,
        /// The path.
        path: PathBuf,
        /// What it is instead, in words.
        kind: &'static str,
    },
    /// An image's header declares more pixels than accepted; refused before decoding.
    #[error("frame {index} ({path}) is {width}x{height} px: {limit} (checked from the header before decoding)")]
    ImageTooLarge {
        /// 0-based position in the sequence.
        index: usize,
        /// The file.
        path: PathBuf,
        /// Declared width.
        width: u32,
        /// Declared height.
        height: u32,
        /// The limit exceeded, in words.
        limit: String,
    },
    /// A calibration file is malformed. `line` is 1-based, 0 when not known.
    #[error("{path}:{line}: {what}")]
    Calibration {
        /// The file.
        path: PathBuf,
        /// 1-based line of the problem (0 when the problem is not at one line).
        line: usize,
        /// What is wrong.
        what: CalibrationIssue,
    },
    /// A frame of an image sequence could not be decoded.
    #[error("frame {index} ({path}): {source}")]
    Frame {
        /// 0-based position in the sequence.
        index: usize,
        /// The file.
        path: PathBuf,
        /// The decoder's error.
        #[source]
        source: image::ImageError,
    },
    /// A frame has a size different from the first frame's.
    #[error("frame {index} ({path}) is {width}x{height}, the sequence is {expected_width}x{expected_height}")]
    FrameSize {
        /// 0-based position in the sequence.
        index: usize,
        /// The file.
        path: PathBuf,
        /// Its width.
        width: u32,
        /// Its height.
        height: u32,
        /// The sequence's width.
        expected_width: u32,
        /// The sequence's height.
        expected_height: u32,
    },
    /// A folder or glob matched no image files.
    #[error("{path}: no image files (png, jpg, jpeg, pgm, ppm, pnm) found")]
    EmptySequence {
        /// The folder or pattern.
        path: PathBuf,
    },
    /// A glob pattern is malformed.
    #[error("glob pattern `{pattern}`: {message}")]
    BadGlob {
        /// The pattern.
        pattern: String,
        /// The glob crate's message.
        message: String,
    },
    /// An image could not be written.
    #[error("writing {path}: {source}")]
    Write {
        /// The file.
        path: PathBuf,
        /// The encoder's error.
        #[source]
        source: image::ImageError,
    },
    /// A labelling file is malformed.
    #[error("{path}: {message}")]
    Labels {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A parameter given by the caller is invalid.
    #[error("invalid parameter `{name}` = {value}: {reason}")]
    InvalidParameter {
        /// The parameter.
        name: &'static str,
        /// Its value.
        value: f64,
        /// Why.
        reason: &'static str,
    },
    /// The image is smaller than needed.
    #[error("image is {width}x{height}, the camera expects {expected_width}x{expected_height}")]
    ImageSize {
        /// Image width.
        width: u32,
        /// Image height.
        height: u32,
        /// Camera width.
        expected_width: u32,
        /// Camera height.
        expected_height: u32,
    },
    /// Fingers could not be labelled (fewer markers than fingers, or a bad labelling).
    #[error("cannot label fingers: {found} markers found in frame {frame}, need {needed}")]
    Labelling {
        /// The frame.
        frame: usize,
        /// Markers found.
        found: usize,
        /// Markers needed.
        needed: usize,
    },
    /// The first frame's marker layout does not say which finger is which.
    #[error(
        "cannot label fingers from the layout of frame {frame}: {reason}; give a labelling file"
    )]
    Layout {
        /// The frame.
        frame: usize,
        /// Why the layout is undecidable.
        reason: String,
    },
    /// A motion-capture file (C3D or TRC) is malformed or unusable. `line` is 1-based, 0 when
    /// the problem is not at one line (a binary C3D file, the file as a whole).
    #[error("{}{}: {message}", path.display(), if *line > 0 { format!(":{line}") } else { String::new() })]
    Mocap {
        /// The file.
        path: PathBuf,
        /// 1-based line of the problem (0 when not at one line).
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// A marker cluster (`name=M1,M2,M3`) that is malformed or cannot give poses.
    #[error("cluster `{cluster}`: {message}")]
    Cluster {
        /// The cluster's name (or the whole spec when it has none).
        cluster: String,
        /// What is wrong.
        message: String,
    },
}

/// `Result` with this crate's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;
