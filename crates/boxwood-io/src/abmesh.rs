//! The ABMESH01 format (`.mesh`): a raw dump that loads without parsing.
//!
//! Layout, all little endian: `"ABMESH01"` (8 bytes), `u32` vertex count `nv`, `u32` triangle
//! count `nt`, `nv` times `f32 x, y, z`, `nt` times `u32 a, b, c`. Nothing may follow.

use std::io::{self, Write};

use boxwood::{TriangleMesh, Vec3};

use crate::faces::finish;
use crate::{Format, LoadError, Location};

const MAGIC: &[u8; 8] = b"ABMESH01";
const HEADER_LEN: usize = 16;

/// Reads a whole ABMESH01 file from memory.
pub(crate) fn read(bytes: &[u8], file: &str) -> Result<TriangleMesh, LoadError> {
    let truncated = |reason: String| LoadError::Truncated {
        file: file.to_owned(),
        format: Format::AbMesh,
        reason,
    };
    if bytes.len() < HEADER_LEN {
        let n = bytes.len().min(MAGIC.len());
        let magic_ok = bytes[..n] == MAGIC[..n];
        if !magic_ok || bytes.is_empty() {
            return Err(LoadError::Header {
                file: file.to_owned(),
                format: Format::AbMesh,
                reason: if bytes.is_empty() {
                    "the file is empty".into()
                } else {
                    format!(
                        "does not start with \"ABMESH01\" (found {:?})",
                        lossy(bytes)
                    )
                },
            });
        }
        return Err(truncated(format!(
            "expected a {HEADER_LEN}-byte header, found {} bytes",
            bytes.len()
        )));
    }
    if &bytes[..8] != MAGIC {
        return Err(LoadError::Header {
            file: file.to_owned(),
            format: Format::AbMesh,
            reason: format!(
                "does not start with \"ABMESH01\" (found {:?})",
                lossy(&bytes[..8])
            ),
        });
    }
    let nv = u32_at(bytes, 8) as usize;
    let nt = u32_at(bytes, 12) as usize;
    // u64 arithmetic: with u32 counts this cannot overflow, even on 32-bit targets.
    let expected = HEADER_LEN as u64 + 12 * nv as u64 + 12 * nt as u64;
    if (bytes.len() as u64) < expected {
        return Err(truncated(format!(
            "{nv} vertices and {nt} triangles need {expected} bytes, found {} bytes",
            bytes.len()
        )));
    }
    if (bytes.len() as u64) > expected {
        return Err(LoadError::Syntax {
            file: file.to_owned(),
            at: Location::Byte(expected),
            reason: format!(
                "{} unexpected bytes after the last triangle ({nv} vertices and {nt} triangles \
                 need {expected} bytes)",
                bytes.len() as u64 - expected
            ),
        });
    }
    let (vertex_data, index_data) = bytes[HEADER_LEN..].split_at(12 * nv);
    let positions: Vec<Vec3> = vertex_data
        .chunks_exact(12)
        .map(|c| Vec3::new(f32_at(c, 0), f32_at(c, 4), f32_at(c, 8)))
        .collect();
    let mut triangles = Vec::with_capacity(nt);
    for (t, c) in index_data.chunks_exact(12).enumerate() {
        let tri = [u32_at(c, 0), u32_at(c, 4), u32_at(c, 8)];
        if let Some(&index) = tri.iter().find(|&&i| i as usize >= nv) {
            return Err(LoadError::IndexOutOfRange {
                file: file.to_owned(),
                at: Location::record("triangle", t, None),
                index: i64::from(index),
                vertex_count: nv,
            });
        }
        triangles.push(tri);
    }
    finish(file, positions, triangles, |i| {
        Location::record("vertex", i, None)
    })
}

/// Writes `mesh` in the ABMESH01 layout.
pub(crate) fn write(mut writer: impl Write, mesh: &TriangleMesh) -> io::Result<()> {
    let count = |n: usize| {
        u32::try_from(n).map_err(|_| {
            io::Error::new(
                io::ErrorKind::InvalidInput,
                "ABMESH01 counts are u32: the mesh is too large",
            )
        })
    };
    let mut block =
        Vec::with_capacity(HEADER_LEN + 12 * (mesh.vertex_count() + mesh.triangle_count()));
    block.extend_from_slice(MAGIC);
    block.extend_from_slice(&count(mesh.vertex_count())?.to_le_bytes());
    block.extend_from_slice(&count(mesh.triangle_count())?.to_le_bytes());
    for p in mesh.positions() {
        for c in p.to_array() {
            block.extend_from_slice(&c.to_le_bytes());
        }
    }
    for tri in mesh.indices() {
        for i in tri {
            block.extend_from_slice(&i.to_le_bytes());
        }
    }
    writer.write_all(&block)?;
    writer.flush()
}

fn lossy(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

fn f32_at(bytes: &[u8], at: usize) -> f32 {
    f32::from_le_bytes([bytes[at], bytes[at + 1], bytes[at + 2], bytes[at + 3]])
}

fn u32_at(bytes: &[u8], at: usize) -> u32 {
    u32::from_le_bytes([bytes[at], bytes[at + 1], bytes[at + 2], bytes[at + 3]])
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> TriangleMesh {
        TriangleMesh::new(
            vec![Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::new(1.5, -2.0, 1e-30)],
            vec![[0, 1, 2], [2, 1, 3], [3, 3, 3]],
        )
        .unwrap()
    }

    fn bytes_of(mesh: &TriangleMesh) -> Vec<u8> {
        let mut out = Vec::new();
        write(&mut out, mesh).unwrap();
        out
    }

    #[test]
    fn round_trip_is_exact() {
        let mesh = sample();
        let bytes = bytes_of(&mesh);
        assert_eq!(bytes.len(), 16 + 4 * 12 + 3 * 12);
        assert_eq!(read(&bytes, "m.mesh").unwrap(), mesh);
    }

    #[test]
    fn every_truncation_is_reported_with_sizes() {
        let bytes = bytes_of(&sample());
        for len in 1..bytes.len() {
            let e = read(&bytes[..len], "m.mesh").unwrap_err();
            let msg = e.to_string();
            assert!(msg.starts_with("m.mesh: truncated"), "{len}: {msg}");
            assert!(msg.contains(&format!("found {len} bytes")), "{len}: {msg}");
        }
    }

    #[test]
    fn trailing_bytes_bad_magic_and_bad_indices_are_errors() {
        let mut bytes = bytes_of(&sample());
        bytes.push(0);
        let msg = read(&bytes, "m.mesh").unwrap_err().to_string();
        assert!(msg.contains("byte 100: 1 unexpected bytes"), "{msg}");

        let mut bytes = bytes_of(&sample());
        bytes[7] = b'2';
        let msg = read(&bytes, "m.mesh").unwrap_err().to_string();
        assert!(msg.contains("does not start with \"ABMESH01\""), "{msg}");

        let mut bytes = bytes_of(&sample());
        let last = bytes.len() - 4;
        bytes[last..].copy_from_slice(&4u32.to_le_bytes());
        let msg = read(&bytes, "m.mesh").unwrap_err().to_string();
        assert_eq!(
            msg,
            "m.mesh: triangle 2 uses vertex 4, but the file has only 4 vertices"
        );

        let mut bytes = bytes_of(&sample());
        bytes[16 + 12 + 4..16 + 12 + 8].copy_from_slice(&f32::NAN.to_le_bytes());
        let msg = read(&bytes, "m.mesh").unwrap_err().to_string();
        assert!(
            msg.contains("m.mesh: vertex 1 has a non-finite coordinate"),
            "{msg}"
        );
    }
}
