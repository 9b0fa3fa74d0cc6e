//! Error types of the file readers and writers.
//!
//! In-memory parsers (`parse_*`, `decode_*`, `encode_*`) return a [`FormatError`] that names the
//! format and, where known, the line and field. The path-based readers and writers wrap it in an
//! [`Error`] that adds the file name.

use std::fmt;
use std::path::{Path, PathBuf};

/// Malformed content of a file format (or a value that cannot be encoded in it).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FormatError {
    /// The format, e.g. `"PCD"`.
    pub format: &'static str,
    /// 1-based line number (text formats and headers) where the problem was found.
    pub line: Option<usize>,
    /// The field, property or element concerned.
    pub field: Option<String>,
    /// What is wrong.
    pub message: String,
}

impl FormatError {
    /// A new error of `format` with `message`.
    pub fn new(format: &'static str, message: impl Into<String>) -> Self {
        FormatError {
            format,
            line: None,
            field: None,
            message: message.into(),
        }
    }

    /// Sets the 1-based line number.
    #[must_use]
    pub fn at_line(mut self, line: usize) -> Self {
        self.line = Some(line);
        self
    }

    /// Sets the field (property, element) concerned.
    #[must_use]
    pub fn in_field(mut self, field: impl Into<String>) -> Self {
        self.field = Some(field.into());
        self
    }
}

impl fmt::Display for FormatError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.format)?;
        if let Some(line) = self.line {
            write!(f, " line {line}")?;
        }
        if let Some(field) = &self.field {
            write!(f, " field '{field}'")?;
        }
        write!(f, ": {}", self.message)
    }
}

impl std::error::Error for FormatError {}

/// Error of a path-based reader or writer; every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The operating system could not read or write the file.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The file's content is malformed or cannot be represented.
    #[error("{}: {source}", path.display())]
    Format {
        /// The file.
        path: PathBuf,
        /// What is wrong, and where.
        source: FormatError,
    },
    /// The file extension does not name a supported format.
    #[error("{}: unsupported file extension '{extension}' (expected {expected})", path.display())]
    UnsupportedExtension {
        /// The file.
        path: PathBuf,
        /// The extension found (empty when there is none).
        extension: String,
        /// The supported extensions, for the message.
        expected: &'static str,
    },
}

/// A cloud cannot take the requested organized shape.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("cannot arrange {points} points as {width} x {height}")]
pub struct ShapeError {
    /// Points in the cloud.
    pub points: usize,
    /// Requested columns.
    pub width: usize,
    /// Requested rows.
    pub height: usize,
}

/// Result of the path-based readers and writers.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Reads a whole file, naming it in the error.
pub(crate) fn read_file(path: &Path) -> Result<Vec<u8>> {
    std::fs::read(path).map_err(|source| Error::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Writes a whole file, naming it in the error.
pub(crate) fn write_file(path: &Path, bytes: &[u8]) -> Result<()> {
    std::fs::write(path, bytes).map_err(|source| Error::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Attaches the file name to an in-memory parse result.
pub(crate) fn in_file<T>(path: &Path, r: std::result::Result<T, FormatError>) -> Result<T> {
    r.map_err(|source| Error::Format {
        path: path.to_path_buf(),
        source,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_name_file_line_and_field() {
        let e = Error::Format {
            path: PathBuf::from("a/b.pcd"),
            source: FormatError::new("PCD", "not a number")
                .at_line(12)
                .in_field("x"),
        };
        assert_eq!(
            e.to_string(),
            "a/b.pcd: PCD line 12 field 'x': not a number"
        );
    }
}
