//! Writes the simplest binary PLY, which is also the layout the fast reader takes.

use std::io::{self, Write};

use boxwood::TriangleMesh;

/// Writes `mesh` as binary little-endian PLY: `float x, y, z` per vertex and
/// `list uchar uint vertex_indices` per face.
pub(crate) fn write_ply(mut writer: impl Write, mesh: &TriangleMesh) -> io::Result<()> {
    write!(
        writer,
        "ply\nformat binary_little_endian 1.0\ncomment written by boxwood-io\n\
         element vertex {}\nproperty float x\nproperty float y\nproperty float z\n\
         element face {}\nproperty list uchar uint vertex_indices\nend_header\n",
        mesh.vertex_count(),
        mesh.triangle_count()
    )?;
    // Encoded in blocks: one write call per value would be slow on an unbuffered writer.
    let mut block = Vec::with_capacity(64 * 1024);
    for p in mesh.positions() {
        for c in p.to_array() {
            block.extend_from_slice(&c.to_le_bytes());
        }
        flush_if_full(&mut writer, &mut block)?;
    }
    for tri in mesh.indices() {
        block.push(3);
        for i in tri {
            block.extend_from_slice(&i.to_le_bytes());
        }
        flush_if_full(&mut writer, &mut block)?;
    }
    writer.write_all(&block)?;
    writer.flush()
}

fn flush_if_full(writer: &mut impl Write, block: &mut Vec<u8>) -> io::Result<()> {
    if block.len() + 16 > block.capacity() {
        writer.write_all(block)?;
        block.clear();
    }
    Ok(())
}
