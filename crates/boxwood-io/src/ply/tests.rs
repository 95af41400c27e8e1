//! The fast and the general binary reader must agree, on good and on broken data.

use std::io::Read;
use std::path::PathBuf;

use boxwood::{TriangleMesh, Vec3};

use super::*;

fn header(faces: &str, nv: usize, nf: usize) -> Vec<u8> {
    format!(
        "ply\nformat binary_little_endian 1.0\nelement vertex {nv}\nproperty float x\n\
         property float y\nproperty float z\nelement face {nf}\n\
         property list uchar {faces} vertex_indices\nend_header\n"
    )
    .into_bytes()
}

/// Five vertices, then a triangle, a quad and a pentagon with `int` indices.
fn polygons_int() -> Vec<u8> {
    let mut b = header("int", 5, 3);
    for i in 0..5 {
        for c in [i as f32, (i * i) as f32, -0.5] {
            b.extend_from_slice(&c.to_le_bytes());
        }
    }
    for face in [&[0i32, 1, 2][..], &[0, 1, 2, 3], &[4, 3, 2, 1, 0]] {
        b.push(face.len() as u8);
        for i in face {
            b.extend_from_slice(&i.to_le_bytes());
        }
    }
    b
}

fn both(
    bytes: &[u8],
) -> (
    Result<TriangleMesh, LoadError>,
    Result<TriangleMesh, LoadError>,
) {
    let layout = parse_header(bytes, "t.ply").unwrap();
    assert!(fast::applies(&layout));
    (
        read_with(bytes, "t.ply", true),
        read_with(bytes, "t.ply", false),
    )
}

#[test]
fn fast_and_general_agree_on_polygons() {
    let (fast, general) = both(&polygons_int());
    let fast = fast.unwrap();
    assert_eq!(fast, general.unwrap());
    assert_eq!(
        fast.indices(),
        &[
            [0, 1, 2],
            [0, 1, 2],
            [0, 2, 3],
            [4, 3, 2],
            [4, 2, 1],
            [4, 1, 0]
        ]
    );
    assert_eq!(fast.positions()[3], Vec3::new(3.0, 9.0, -0.5));
}

#[test]
fn fast_and_general_agree_on_every_truncation() {
    let bytes = polygons_int();
    let body = parse_header(&bytes, "t.ply").unwrap().header_len;
    for len in body..bytes.len() {
        let (fast, general) = both(&bytes[..len]);
        for e in [fast.unwrap_err(), general.unwrap_err()] {
            assert!(matches!(e, LoadError::Truncated { .. }), "{len}: {e}");
            assert!(
                e.to_string().starts_with("t.ply: truncated PLY data"),
                "{e}"
            );
        }
    }
}

#[test]
fn fast_and_general_report_the_same_bad_faces() {
    let nv_offset = header("int", 5, 3).len() + 5 * 12;
    let mut bad = polygons_int();
    // The quad's last index becomes -1, then 5.
    let quad_last = nv_offset + 13 + 1 + 12;
    for (value, needle) in [
        (-1i32, "face 1 uses vertex -1"),
        (5, "face 1 uses vertex 5"),
    ] {
        bad[quad_last..quad_last + 4].copy_from_slice(&value.to_le_bytes());
        let (fast, general) = both(&bad);
        let (fast, general) = (
            fast.unwrap_err().to_string(),
            general.unwrap_err().to_string(),
        );
        assert_eq!(fast, general);
        assert!(fast.contains(needle), "{fast}");
    }
    // A file whose only face has two vertices.
    let mut two = header("int", 5, 1);
    two.extend_from_slice(&polygons_int()[header("int", 5, 3).len()..nv_offset]);
    two.extend_from_slice(&[2, 0, 0, 0, 0, 1, 0, 0, 0]);
    let (fast, general) = both(&two);
    let (fast, general) = (
        fast.unwrap_err().to_string(),
        general.unwrap_err().to_string(),
    );
    assert_eq!(fast, general);
    assert!(fast.contains("face 0 has only 2 vertices"), "{fast}");
}

#[test]
fn only_the_exact_layout_takes_the_fast_path() {
    let applies = |text: &str| fast::applies(&parse_header(text.as_bytes(), "t.ply").unwrap());
    let good = "ply\nformat binary_little_endian 1.0\nelement vertex 0\nproperty float x\n\
                property float y\nproperty float z\nelement face 0\n\
                property list uchar uint vertex_indices\nend_header\n";
    assert!(applies(good));
    assert!(!applies(&good.replace("little", "big")));
    assert!(!applies(&good.replace("float z", "double z")));
    assert!(!applies(
        &good.replace("float z\n", "float z\nproperty float nx\n")
    ));
    assert!(!applies(&good.replace("uchar uint", "ushort uint")));
    assert!(!applies(
        &good.replace("end_header", "element edge 0\nend_header")
    ));
}

/// Where the shared test meshes are, or `None` (and a note) when they are absent.
fn shared_meshes() -> Option<PathBuf> {
    let root = std::env::var_os("BOXWOOD_SHARED")
        .map(PathBuf::from)
        .unwrap_or_else(|| concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared").into());
    let dir = root.join("data/meshes");
    if dir.is_dir() {
        Some(dir)
    } else {
        eprintln!("skipping: {} not found (set BOXWOOD_SHARED)", dir.display());
        None
    }
}

#[test]
fn fast_and_general_agree_on_a_real_mesh() {
    let Some(dir) = shared_meshes() else {
        return;
    };
    let path = dir.join("tri/bunny.ply.gz");
    let mut bytes = Vec::new();
    let raw = std::fs::read(&path).unwrap();
    flate2::read::GzDecoder::new(&raw[..])
        .read_to_end(&mut bytes)
        .unwrap();
    let (fast, general) = both(&bytes);
    let fast = fast.unwrap();
    assert_eq!(fast.triangle_count(), 69_451);
    assert_eq!(fast, general.unwrap());
}
