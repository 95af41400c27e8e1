//! Which parser a file goes to, decided by its name.

use std::fmt;
use std::path::Path;

/// A mesh file format.
///
/// ```
/// use boxwood_io::{Compression, Format};
/// assert_eq!(Format::from_path("scene/Dragon.PLY.gz"), Some(Format::Ply));
/// assert_eq!(Compression::from_path("scene/Dragon.PLY.gz"), Compression::Gzip);
/// assert_eq!(Format::from_path("notes.txt"), None);
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Format {
    /// Stanford PLY: ASCII, binary little endian or binary big endian.
    Ply,
    /// Wavefront OBJ (positions and faces only).
    Obj,
    /// STL, ASCII or binary.
    Stl,
    /// boxwood's own raw format (`.mesh`): `"ABMESH01"`, `u32` vertex and triangle counts, then
    /// `f32` positions and `u32` indices, all little endian.
    AbMesh,
}

impl Format {
    /// The format named by the file extension, case-insensitive, looking through a trailing
    /// `.gz`; `None` for an unknown extension.
    pub fn from_path(path: impl AsRef<Path>) -> Option<Format> {
        let name = file_name_lowercase(path.as_ref());
        let inner = name.strip_suffix(".gz").unwrap_or(&name);
        let (_, ext) = inner.rsplit_once('.')?;
        match ext {
            "ply" => Some(Format::Ply),
            "obj" => Some(Format::Obj),
            "stl" => Some(Format::Stl),
            "mesh" => Some(Format::AbMesh),
            _ => None,
        }
    }
}

impl fmt::Display for Format {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Format::Ply => "PLY",
            Format::Obj => "OBJ",
            Format::Stl => "STL",
            Format::AbMesh => "ABMESH01",
        })
    }
}

/// How the bytes of a mesh file are wrapped.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Compression {
    /// Stored as is.
    None,
    /// gzip (a `.gz` suffix).
    Gzip,
}

impl Compression {
    /// [`Compression::Gzip`] when the file name ends in `.gz` (any case).
    pub fn from_path(path: impl AsRef<Path>) -> Compression {
        if file_name_lowercase(path.as_ref()).ends_with(".gz") {
            Compression::Gzip
        } else {
            Compression::None
        }
    }
}

fn file_name_lowercase(path: &Path) -> String {
    path.file_name()
        .map(|n| n.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn extensions_are_case_insensitive_and_look_through_gz() {
        let cases = [
            ("a.ply", Some(Format::Ply), Compression::None),
            ("dir.obj/a.PLY.GZ", Some(Format::Ply), Compression::Gzip),
            ("a.Obj", Some(Format::Obj), Compression::None),
            ("a.obj.gz", Some(Format::Obj), Compression::Gzip),
            ("a.stl", Some(Format::Stl), Compression::None),
            ("a.b.MESH", Some(Format::AbMesh), Compression::None),
            ("a.gz", None, Compression::Gzip),
            ("ply", None, Compression::None),
            ("a.off", None, Compression::None),
            ("", None, Compression::None),
        ];
        for (path, format, compression) in cases {
            assert_eq!(Format::from_path(path), format, "{path}");
            assert_eq!(Compression::from_path(path), compression, "{path}");
        }
    }
}
