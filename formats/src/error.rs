//! Errors of the mesh readers: every error names the file, the line (where
//! the format has lines) and what is wrong, so a user can fix the file.

use std::fmt;

/// What is wrong with a mesh file.
#[derive(Debug, Clone, PartialEq)]
pub enum MeshErrorKind {
    /// The file could not be read at all.
    Io(String),
    /// The file ended before the declared data was complete.
    Truncated(String),
    /// The header is missing or malformed.
    BadHeader(String),
    /// Declared and actual counts disagree (a face lists fewer indices than
    /// it declares, or there is more data than declared).
    CountMismatch(String),
    /// A face refers to a vertex that does not exist.
    IndexOutOfRange { index: i64, vertex_count: usize },
    /// A coordinate is NaN or infinite.
    NonFinite(String),
    /// A face has fewer than three vertices.
    FaceTooSmall(usize),
    /// A token is not a number.
    BadNumber(String),
    /// The mesh has no vertices or no faces (after cleaning).
    Empty(String),
    /// The file extension is not one we read.
    UnknownFormat(String),
    /// Any other error reported by a format library (tobj, ply-rs-bw).
    Format(String),
}

/// A mesh reading or validation error with its location.
#[derive(Debug, Clone, PartialEq)]
pub struct MeshError {
    /// File (or archive member) the error is about.
    pub file: String,
    /// 1-based line number, when the format has lines and it is known.
    pub line: Option<usize>,
    pub kind: MeshErrorKind,
}

impl MeshError {
    pub fn new(file: &str, line: Option<usize>, kind: MeshErrorKind) -> Self {
        Self { file: file.to_string(), line, kind }
    }
}

impl fmt::Display for MeshErrorKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        use MeshErrorKind::*;
        match self {
            Io(m) => write!(f, "cannot read: {m}"),
            Truncated(m) => write!(f, "truncated file: {m}"),
            BadHeader(m) => write!(f, "bad header: {m}"),
            CountMismatch(m) => write!(f, "count mismatch: {m}"),
            IndexOutOfRange { index, vertex_count } => {
                write!(f, "vertex index {index} out of range (the mesh has {vertex_count} vertices)")
            }
            NonFinite(m) => write!(f, "non-finite coordinate: {m}"),
            FaceTooSmall(n) => write!(f, "face with {n} vertices (at least 3 needed)"),
            BadNumber(m) => write!(f, "not a number: {m}"),
            Empty(m) => write!(f, "empty mesh: {m}"),
            UnknownFormat(m) => write!(f, "unknown mesh format: {m}"),
            Format(m) => write!(f, "{m}"),
        }
    }
}

impl fmt::Display for MeshError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.line {
            Some(l) => write!(f, "{}:{}: {}", self.file, l, self.kind),
            None => write!(f, "{}: {}", self.file, self.kind),
        }
    }
}

impl std::error::Error for MeshError {}
