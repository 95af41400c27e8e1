//! STL, ASCII or binary, through `stl_io`; identical corners are merged into one vertex.

use std::borrow::Cow;
use std::collections::HashMap;
use std::io::{Cursor, ErrorKind};

use boxwood::{TriangleMesh, Vec3};

use crate::faces::finish;
use crate::{Format, LoadError, Location};

const BINARY_HEADER: usize = 84;
const FACET_BYTES: u64 = 50;

/// Reads a whole STL file from memory.
pub(crate) fn read(bytes: &[u8], file: &str) -> Result<TriangleMesh, LoadError> {
    let header = |reason: String| LoadError::Header {
        file: file.to_owned(),
        format: Format::Stl,
        reason,
    };
    let truncated = |reason: String| LoadError::Truncated {
        file: file.to_owned(),
        format: Format::Stl,
        reason,
    };
    if bytes.is_empty() {
        return Err(header("the file is empty".into()));
    }
    let binary_len = bytes.get(80..BINARY_HEADER).map(|c| {
        BINARY_HEADER as u64 + FACET_BYTES * u64::from(u32::from_le_bytes([c[0], c[1], c[2], c[3]]))
    });
    // Many binary files start their free-form header with "solid" too; the size settles it.
    let ascii = bytes.starts_with(b"solid") && binary_len != Some(bytes.len() as u64);
    // `stl_io` picks ASCII by the prefix "solid " (with a space), so each case is spelt the way
    // it understands: a space after a bare "solid", and no "solid" atop a binary header.
    let data: Cow<[u8]> = if ascii && bytes.get(5) != Some(&b' ') {
        Cow::Owned([b"solid ", &bytes[5..]].concat())
    } else if !ascii && bytes.starts_with(b"solid") {
        let mut patched = bytes.to_vec();
        patched[0] = b'S';
        Cow::Owned(patched)
    } else {
        Cow::Borrowed(bytes)
    };
    if !ascii {
        match binary_len {
            None => {
                return Err(truncated(format!(
                    "a binary STL needs an {BINARY_HEADER}-byte header, found {} bytes",
                    bytes.len()
                )))
            }
            Some(expected) if (bytes.len() as u64) < expected => {
                return Err(truncated(format!(
                    "the header announces {} facets, which need {expected} bytes, found {} bytes",
                    (expected - BINARY_HEADER as u64) / FACET_BYTES,
                    bytes.len()
                )))
            }
            // Bytes after the last facet are padding some writers add: ignored.
            Some(_) => {}
        }
    }

    let mut cursor = Cursor::new(&data[..]);
    let facets = stl_io::create_stl_reader(&mut cursor).map_err(|e| header(e.to_string()))?;
    let mut positions = Vec::new();
    let mut triangles = Vec::new();
    let mut ids: HashMap<[u32; 3], u32> = HashMap::new();
    for (index, facet) in facets.enumerate() {
        let at = || Location::record("facet", index, None);
        let facet = facet.map_err(|e| {
            if e.kind() == ErrorKind::UnexpectedEof {
                truncated(format!("{}: {e}", at()))
            } else {
                LoadError::Syntax {
                    file: file.to_owned(),
                    at: at(),
                    reason: e.to_string(),
                }
            }
        })?;
        let mut tri = [0u32; 3];
        for (corner, v) in tri.iter_mut().zip(facet.vertices) {
            let p = Vec3::from_array(v.0);
            if !p.is_finite() {
                return Err(LoadError::NonFiniteVertex {
                    file: file.to_owned(),
                    at: at(),
                    position: v.0,
                });
            }
            // Bit patterns as keys: exact duplicates merge, nothing else does.
            let next = positions.len() as u32;
            *corner = *ids.entry(v.0.map(f32::to_bits)).or_insert_with(|| {
                positions.push(p);
                next
            });
        }
        triangles.push(tri);
    }
    finish(file, positions, triangles, |i| {
        Location::record("vertex", i, None)
    })
}
