//! The one PLY layout that big meshes come in, read straight from the bytes: binary little
//! endian, `float x, y, z` and nothing else per vertex, one `uchar`-counted `int`/`uint` index
//! list per face. `ply-rs-bw` builds a record per element, several times slower on such files.

use boxwood::Vec3;
use ply_rs_bw::ply::{ElementDef, Encoding, PropertyType, ScalarType};

use super::Layout;
use crate::faces::TriangleSink;
use crate::{Format, LoadError, Location};

/// Whether the body has exactly the layout [`read_body`] reads.
pub(super) fn applies(layout: &Layout) -> bool {
    let elements = &layout.header.elements;
    if layout.header.encoding != Encoding::BinaryLittleEndian || elements.len() != 2 {
        return false;
    }
    let (Some(vertex), Some(face)) = (elements.get("vertex"), elements.get("face")) else {
        return false;
    };
    let float_xyz = vertex.properties.len() == 3
        && vertex
            .properties
            .iter()
            .zip(["x", "y", "z"])
            .all(|((name, p), want)| {
                name == want && p.data_type == PropertyType::Scalar(ScalarType::Float)
            });
    let list = face.properties.len() == 1
        && face.properties.iter().all(|(name, p)| {
            (name == "vertex_indices" || name == "vertex_index")
                && matches!(
                    p.data_type,
                    PropertyType::List(ScalarType::UChar, ScalarType::Int | ScalarType::UInt)
                )
        });
    elements.get_index_of("vertex") == Some(0) && float_xyz && list
}

pub(super) fn read_body(
    body: &[u8],
    layout: &Layout,
    file: &str,
    positions: &mut Vec<Vec3>,
    sink: &mut TriangleSink<'_>,
) -> Result<(), LoadError> {
    let end = layout.header_len + body.len();
    let truncated = |reason: String| LoadError::Truncated {
        file: file.to_owned(),
        format: Format::Ply,
        reason,
    };
    let nv = layout.vertex_count;
    let vertex_bytes = nv.checked_mul(12).filter(|&n| n <= body.len()).ok_or_else(|| {
        truncated(format!(
            "the header declares {nv} vertices, {} bytes from byte {}, but the data ends at byte {end}",
            nv as u128 * 12,
            layout.header_len
        ))
    })?;
    let (vertex_data, mut rest) = body.split_at(vertex_bytes);
    positions.reserve_exact(nv);
    positions.extend(
        vertex_data
            .chunks_exact(12)
            .map(|c| Vec3::new(f32_at(c, 0), f32_at(c, 4), f32_at(c, 8))),
    );

    let face: &ElementDef = &layout.header.elements[1];
    let signed = matches!(
        face.properties[0].data_type,
        PropertyType::List(_, ScalarType::Int)
    );
    let nf = face.count;
    // Reserve only what the data can hold, so a lying header cannot exhaust memory.
    sink.triangles.reserve(nf.min(rest.len() / 13));
    let mut polygon = Vec::new();
    for index in 0..nf {
        let start = end - rest.len();
        let need = rest.first().map(|&n| 1 + 4 * usize::from(n));
        let Some(record) = need.and_then(|need| rest.get(..need)) else {
            return Err(truncated(format!(
                "face {index} of {nf} needs {} bytes from byte {start}, but the data ends at byte {end}",
                need.unwrap_or(1)
            )));
        };
        rest = &rest[record.len()..];
        let raw = |k: usize| u32_at(record, 1 + 4 * k);
        let valid = |r: u32| (r as usize) < nv && !(signed && (r as i32) < 0);
        if record[0] == 3 && valid(raw(0)) && valid(raw(1)) && valid(raw(2)) {
            sink.triangles.push([raw(0), raw(1), raw(2)]);
        } else {
            // Anything but a good triangle: the general polygon code triangulates or reports.
            polygon.clear();
            polygon.extend((0..usize::from(record[0])).map(|k| {
                let r = raw(k);
                if signed {
                    i64::from(r as i32)
                } else {
                    i64::from(r)
                }
            }));
            sink.polygon(&polygon, || Location::record("face", index, None))?;
        }
    }
    Ok(())
}

fn f32_at(bytes: &[u8], at: usize) -> f32 {
    f32::from_le_bytes([bytes[at], bytes[at + 1], bytes[at + 2], bytes[at + 3]])
}

fn u32_at(bytes: &[u8], at: usize) -> u32 {
    u32::from_le_bytes([bytes[at], bytes[at + 1], bytes[at + 2], bytes[at + 3]])
}
