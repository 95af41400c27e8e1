//! What can go wrong while reading or writing a mesh file, always naming the file.

use std::fmt;
use std::io;

use crate::Format;

/// Where in a file a problem was found.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Location {
    /// Record `index` (0-based) of a PLY element such as `vertex` or `face`, an OBJ face or
    /// vertex, or an STL facet, with its 1-based text line when the file is text.
    Record {
        /// What the record is: the PLY element name, `face`, `vertex` or `facet`.
        kind: String,
        /// 0-based position among the records of that kind.
        index: usize,
        /// 1-based line in a text file.
        line: Option<usize>,
    },
    /// A 1-based line of a text file.
    Line(usize),
    /// A byte offset into the (decompressed) data.
    Byte(u64),
}

impl Location {
    pub(crate) fn record(kind: &str, index: usize, line: Option<usize>) -> Self {
        Location::Record {
            kind: kind.to_owned(),
            index,
            line,
        }
    }
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Location::Record { kind, index, line } => {
                write!(f, "{kind} {index}")?;
                if let Some(line) = line {
                    write!(f, " (line {line})")?;
                }
                Ok(())
            }
            Location::Line(line) => write!(f, "line {line}"),
            Location::Byte(offset) => write!(f, "byte {offset}"),
        }
    }
}

/// Why a mesh file could not be loaded.
///
/// Every message starts with the file name, then says where (record, line or byte offset) when
/// the format allows, then why.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LoadError {
    /// The file could not be opened or read.
    #[error("{file}: cannot read the file: {source}")]
    Io {
        /// The file, as given.
        file: String,
        /// The underlying I/O error.
        #[source]
        source: io::Error,
    },
    /// The extension names no known format.
    #[error(
        "{file}: unknown mesh file extension \
         (expected .ply, .obj, .stl or .mesh, optionally followed by .gz)"
    )]
    UnknownFormat {
        /// The file, as given.
        file: String,
    },
    /// A `.gz` file that does not decompress.
    #[error("{file}: corrupt gzip data: {source}")]
    Gzip {
        /// The file, as given.
        file: String,
        /// The underlying I/O error.
        #[source]
        source: io::Error,
    },
    /// The header (PLY header, ABMESH magic, STL preamble) is missing or malformed.
    #[error("{file}: malformed {format} header: {reason}")]
    Header {
        /// The file, as given.
        file: String,
        /// The format being read.
        format: Format,
        /// What is wrong.
        reason: String,
    },
    /// The data ends before everything the header announced.
    #[error("{file}: truncated {format} data: {reason}")]
    Truncated {
        /// The file, as given.
        file: String,
        /// The format being read.
        format: Format,
        /// What is wrong.
        reason: String,
    },
    /// A record that does not parse.
    #[error("{file}: {at}: {reason}")]
    Syntax {
        /// The file, as given.
        file: String,
        /// Where in the file.
        at: Location,
        /// What is wrong.
        reason: String,
    },
    /// A vertex with a NaN or infinite coordinate.
    #[error("{file}: {at} has a non-finite coordinate {position:?}")]
    NonFiniteVertex {
        /// The file, as given.
        file: String,
        /// Where in the file.
        at: Location,
        /// The coordinates as read.
        position: [f32; 3],
    },
    /// A face that names a vertex the file does not have.
    #[error("{file}: {at} uses vertex {index}, but the file has only {vertex_count} vertices")]
    IndexOutOfRange {
        /// The file, as given.
        file: String,
        /// Where in the file.
        at: Location,
        /// The index as written in the file (1-based or negative for OBJ).
        index: i64,
        /// How many vertices the file has.
        vertex_count: usize,
    },
    /// A face with fewer than three vertices.
    #[error("{file}: {at} has only {count} vertices (a face needs at least 3)")]
    TooFewVertices {
        /// The file, as given.
        file: String,
        /// Where in the file.
        at: Location,
        /// How many vertices the face has.
        count: usize,
    },
    /// A required element or property is absent or has an unusable type.
    #[error("{file}: {reason}")]
    MissingProperty {
        /// The file, as given.
        file: String,
        /// What is missing.
        reason: String,
    },
    /// The data is readable but does not make a valid mesh (for instance too many vertices).
    #[error("{file}: {source}")]
    InvalidMesh {
        /// The file, as given.
        file: String,
        /// What the core crate objected to.
        #[source]
        source: boxwood::Error,
    },
}

impl LoadError {
    /// The file (or the name given to [`load_from_reader`](crate::load_from_reader)) the error is
    /// about.
    pub fn file(&self) -> &str {
        match self {
            LoadError::Io { file, .. }
            | LoadError::UnknownFormat { file }
            | LoadError::Gzip { file, .. }
            | LoadError::Header { file, .. }
            | LoadError::Truncated { file, .. }
            | LoadError::Syntax { file, .. }
            | LoadError::NonFiniteVertex { file, .. }
            | LoadError::IndexOutOfRange { file, .. }
            | LoadError::TooFewVertices { file, .. }
            | LoadError::MissingProperty { file, .. }
            | LoadError::InvalidMesh { file, .. } => file,
        }
    }
}

/// Why a mesh could not be saved.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SaveError {
    /// The file could not be created or written.
    #[error("{file}: cannot write the file: {source}")]
    Io {
        /// The file, as given.
        file: String,
        /// The underlying I/O error.
        #[source]
        source: io::Error,
    },
    /// Only `.ply` and `.mesh` (each optionally `.gz`) are written.
    #[error("{file}: cannot save in this format (use .ply or .mesh, optionally followed by .gz)")]
    UnsupportedFormat {
        /// The file, as given.
        file: String,
    },
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn locations_read_naturally() {
        assert_eq!(Location::record("face", 3, None).to_string(), "face 3");
        assert_eq!(
            Location::record("vertex", 0, Some(12)).to_string(),
            "vertex 0 (line 12)"
        );
        assert_eq!(Location::Line(7).to_string(), "line 7");
        assert_eq!(Location::Byte(16).to_string(), "byte 16");
    }

    #[test]
    fn messages_start_with_the_file() {
        let e = LoadError::IndexOutOfRange {
            file: "a.ply".into(),
            at: Location::record("face", 1, None),
            index: 9,
            vertex_count: 3,
        };
        assert_eq!(
            e.to_string(),
            "a.ply: face 1 uses vertex 9, but the file has only 3 vertices"
        );
        assert_eq!(e.file(), "a.ply");
    }
}
