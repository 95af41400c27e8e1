//! The errors of this crate.

use std::path::PathBuf;

/// What went wrong reading or writing a workload file, choosing a ray set, or building rays.
///
/// `kind` is the file type, `"rays"` or `"hits"`.
#[derive(Debug, thiserror::Error)]
pub enum SpecError {
    /// Reading or writing failed.
    #[error(transparent)]
    Io(#[from] std::io::Error),
    /// Another error, with the file it happened on.
    #[error("{}: {source}", path.display())]
    File {
        /// The file.
        path: PathBuf,
        /// What went wrong with it.
        #[source]
        source: Box<SpecError>,
    },
    /// The first 8 bytes are not the file type's magic.
    #[error("not a .{kind} file: the magic is {found:?}, expected {expected:?}")]
    BadMagic {
        /// The expected file type.
        kind: &'static str,
        /// The expected magic.
        expected: String,
        /// The bytes found, ASCII-escaped.
        found: String,
    },
    /// The header's flags are not 0, the only value version 1 of the spec defines.
    #[error(".{kind} file has flags {flags:#x}; version 1 of the spec requires 0")]
    BadFlags {
        /// The file type.
        kind: &'static str,
        /// The flags found.
        flags: u32,
    },
    /// The file is shorter than its header (or the header itself) requires.
    #[error(".{kind} file is truncated: {what} needs {expected} bytes, the file has {actual}")]
    Truncated {
        /// The file type.
        kind: &'static str,
        /// What needs the bytes: the header, or a header with a given `n`.
        what: String,
        /// The size the file must have.
        expected: u64,
        /// Its size.
        actual: u64,
    },
    /// The file is longer than its header says.
    #[error(".{kind} file has {extra} bytes after its {expected}-byte content")]
    TrailingBytes {
        /// The file type.
        kind: &'static str,
        /// The size the header gives.
        expected: u64,
        /// The bytes beyond it.
        extra: u64,
    },
    /// More records than a `u32` count can hold.
    #[error("{count} records exceed the 2^32 - 1 a .{kind} file can hold")]
    TooMany {
        /// The file type.
        kind: &'static str,
        /// The number of records.
        count: usize,
    },
    /// [`Hits`](crate::Hits) whose two arrays differ in length.
    #[error("hits have {t} distances but {prim} primitive ids")]
    LengthMismatch {
        /// Length of `t`.
        t: usize,
        /// Length of `prim`.
        prim: usize,
    },
    /// A ray-set name other than `primary` and `incoherent`.
    #[error("unknown ray set {0:?}: expected \"primary\" or \"incoherent\"")]
    UnknownRaySet(String),
    /// Rays were asked for a mesh without triangles, which has no bounding box.
    #[error("the mesh has no triangles, so it has no bounding box to build rays from")]
    EmptyMesh,
}

impl SpecError {
    /// This error, saying which file it is about.
    pub(crate) fn in_file(self, path: impl Into<PathBuf>) -> SpecError {
        SpecError::File {
            path: path.into(),
            source: Box::new(self),
        }
    }
}
