//! # boxwood-io
//!
//! Loads triangle meshes from PLY, OBJ, STL and boxwood's raw `.mesh` (ABMESH01) files, plain or
//! gzip-compressed, into a validated [`boxwood::TriangleMesh`], and saves meshes as PLY or
//! `.mesh`.
//!
//! * Polygons are fan-triangulated `(v0, vi, vi+1)`; PLY `tristrips` are expanded.
//! * Degenerate triangles are kept as they are; an empty mesh is a valid result.
//! * Every error is a [`LoadError`] whose message names the file, then where (record, line or
//!   byte) when the format allows, then why. No input makes the loader panic.
//!
//! ```
//! use boxwood::{TriangleMesh, Vec3};
//!
//! let mesh = TriangleMesh::new(vec![Vec3::ZERO, Vec3::X, Vec3::Y], vec![[0, 1, 2]]).unwrap();
//! let path = std::env::temp_dir().join(format!("boxwood-io-doc-{}.ply.gz", std::process::id()));
//! boxwood_io::save(&path, &mesh).unwrap();
//! assert_eq!(boxwood_io::load(&path).unwrap(), mesh);
//! # std::fs::remove_file(&path).unwrap();
//! ```

#![warn(missing_docs)]

mod abmesh;
mod error;
mod faces;
mod format;
mod obj;
mod ply;
mod stl;

use std::fs::{self, File};
use std::io::{self, BufWriter, Read, Write};
use std::path::Path;

use boxwood::TriangleMesh;
use flate2::read::MultiGzDecoder;
use flate2::write::GzEncoder;

pub use error::{LoadError, Location, SaveError};
pub use format::{Compression, Format};

/// Loads a mesh, choosing the format from the file name: `.ply`, `.obj`, `.stl` or `.mesh`, any
/// case, optionally followed by `.gz` for gzip.
///
/// The whole file is read (and decompressed) into memory first, then parsed.
///
/// ```
/// use boxwood::{TriangleMesh, Vec3};
///
/// let dir = std::env::temp_dir().join(format!("boxwood-io-load-{}", std::process::id()));
/// std::fs::create_dir_all(&dir).unwrap();
/// let path = dir.join("quad.obj");
/// std::fs::write(&path, "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n").unwrap();
///
/// let mesh = boxwood_io::load(&path).unwrap();
/// assert_eq!(mesh.triangle_count(), 2);
///
/// let err = boxwood_io::load(dir.join("missing.ply")).unwrap_err();
/// assert!(err.to_string().contains("missing.ply"));
/// # std::fs::remove_dir_all(&dir).unwrap();
/// ```
pub fn load(path: impl AsRef<Path>) -> Result<TriangleMesh, LoadError> {
    let path = path.as_ref();
    let file = path.display().to_string();
    let Some(format) = Format::from_path(path) else {
        return Err(LoadError::UnknownFormat { file });
    };
    let raw = match fs::read(path) {
        Ok(raw) => raw,
        Err(source) => return Err(LoadError::Io { file, source }),
    };
    let bytes = match Compression::from_path(path) {
        Compression::None => raw,
        Compression::Gzip => match gunzip(&raw) {
            Ok(bytes) => bytes,
            Err(source) => return Err(LoadError::Gzip { file, source }),
        },
    };
    parse(&bytes, format, &file)
}

/// Loads a mesh of a known format from uncompressed data (wrap a gzip stream in
/// [`flate2::read::MultiGzDecoder`] first); `name_for_errors` stands for the file in messages.
///
/// ```
/// use boxwood_io::{load_from_reader, Format};
///
/// let ply = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n\
///            property float z\nelement face 1\nproperty list uchar int vertex_indices\n\
///            end_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n";
/// let mesh = load_from_reader(ply.as_bytes(), Format::Ply, "inline.ply").unwrap();
/// assert_eq!((mesh.vertex_count(), mesh.triangle_count()), (3, 1));
/// ```
pub fn load_from_reader(
    mut reader: impl Read,
    format: Format,
    name_for_errors: &str,
) -> Result<TriangleMesh, LoadError> {
    let mut bytes = Vec::new();
    reader
        .read_to_end(&mut bytes)
        .map_err(|source| LoadError::Io {
            file: name_for_errors.to_owned(),
            source,
        })?;
    parse(&bytes, format, name_for_errors)
}

/// Reads an ABMESH01 (`.mesh`) stream: `"ABMESH01"`, `u32` vertex count, `u32` triangle count,
/// `f32` positions, `u32` indices, all little endian. Short data is reported as truncated, with
/// the bytes expected and found.
///
/// ```
/// use boxwood::{TriangleMesh, Vec3};
///
/// let mesh = TriangleMesh::new(vec![Vec3::ZERO, Vec3::X, Vec3::Y], vec![[0, 1, 2]]).unwrap();
/// let mut bytes = Vec::new();
/// boxwood_io::write_abmesh(&mut bytes, &mesh).unwrap();
/// assert_eq!(bytes.len(), 16 + 3 * 12 + 12);
/// assert_eq!(boxwood_io::read_abmesh(&bytes[..], "m.mesh").unwrap(), mesh);
///
/// let err = boxwood_io::read_abmesh(&bytes[..40], "m.mesh").unwrap_err();
/// assert!(err.to_string().contains("need 64 bytes, found 40 bytes"), "{err}");
/// ```
pub fn read_abmesh(reader: impl Read, name_for_errors: &str) -> Result<TriangleMesh, LoadError> {
    load_from_reader(reader, Format::AbMesh, name_for_errors)
}

/// Writes `mesh` in the ABMESH01 layout (see [`read_abmesh`]).
pub fn write_abmesh(writer: impl Write, mesh: &TriangleMesh) -> io::Result<()> {
    abmesh::write(writer, mesh)
}

/// Writes `mesh` as binary little-endian PLY: `float x, y, z` per vertex, then
/// `list uchar uint vertex_indices` per face.
///
/// ```
/// use boxwood::{TriangleMesh, Vec3};
///
/// let mesh = TriangleMesh::new(vec![Vec3::ZERO, Vec3::X, Vec3::Y], vec![[0, 1, 2]]).unwrap();
/// let mut bytes = Vec::new();
/// boxwood_io::write_ply(&mut bytes, &mesh).unwrap();
/// let back = boxwood_io::load_from_reader(&bytes[..], boxwood_io::Format::Ply, "m.ply").unwrap();
/// assert_eq!(back, mesh);
/// ```
pub fn write_ply(writer: impl Write, mesh: &TriangleMesh) -> io::Result<()> {
    ply::write_ply(writer, mesh)
}

/// Saves `mesh` as `.ply` (binary little endian) or `.mesh` (ABMESH01), gzip-compressed when the
/// name ends in `.gz`. Vertex order and indices are kept exactly, so [`load`] gives back an
/// equal mesh.
///
/// ```
/// use boxwood::{TriangleMesh, Vec3};
///
/// let mesh = TriangleMesh::new(vec![Vec3::ZERO, Vec3::X, Vec3::Y], vec![[0, 1, 2]]).unwrap();
/// let dir = std::env::temp_dir().join(format!("boxwood-io-save-{}", std::process::id()));
/// std::fs::create_dir_all(&dir).unwrap();
/// for name in ["tri.mesh", "tri.ply", "tri.mesh.gz"] {
///     boxwood_io::save(dir.join(name), &mesh).unwrap();
///     assert_eq!(boxwood_io::load(dir.join(name)).unwrap(), mesh);
/// }
/// assert!(boxwood_io::save(dir.join("tri.obj"), &mesh).is_err());
/// # std::fs::remove_dir_all(&dir).unwrap();
/// ```
pub fn save(path: impl AsRef<Path>, mesh: &TriangleMesh) -> Result<(), SaveError> {
    let path = path.as_ref();
    let file = path.display().to_string();
    let format = match Format::from_path(path) {
        Some(f @ (Format::Ply | Format::AbMesh)) => f,
        _ => return Err(SaveError::UnsupportedFormat { file }),
    };
    let write = |out: &mut dyn Write| match format {
        Format::AbMesh => abmesh::write(out, mesh),
        _ => ply::write_ply(out, mesh),
    };
    let result = File::create(path).and_then(|f| {
        let mut out = BufWriter::new(f);
        match Compression::from_path(path) {
            Compression::None => write(&mut out)?,
            Compression::Gzip => {
                let mut gz = GzEncoder::new(&mut out, flate2::Compression::default());
                write(&mut gz)?;
                gz.finish()?;
            }
        }
        out.flush()
    });
    result.map_err(|source| SaveError::Io { file, source })
}

/// Parses a whole uncompressed file held in memory.
fn parse(bytes: &[u8], format: Format, file: &str) -> Result<TriangleMesh, LoadError> {
    match format {
        Format::Ply => ply::read(bytes, file),
        Format::Obj => obj::read(bytes, file),
        Format::Stl => stl::read(bytes, file),
        Format::AbMesh => abmesh::read(bytes, file),
    }
}

/// Decompresses all gzip members of `raw`.
fn gunzip(raw: &[u8]) -> io::Result<Vec<u8>> {
    // The trailer holds the size mod 2^32: a good first capacity, capped by deflate's best ratio
    // so that a forged trailer cannot reserve gigabytes.
    let hint = raw
        .len()
        .checked_sub(4)
        .map(|at| u32::from_le_bytes([raw[at], raw[at + 1], raw[at + 2], raw[at + 3]]) as usize)
        .unwrap_or(0)
        .min(raw.len().saturating_mul(1032));
    let mut out = Vec::with_capacity(hint);
    MultiGzDecoder::new(raw).read_to_end(&mut out)?;
    Ok(out)
}
