//! Good files of every format, written by hand or by `save`, load to the expected mesh.

mod common;

use boxwood::{TriangleMesh, Vec3};
use boxwood_io::{load, load_from_reader, save, Format};
use common::{gzip, sample_mesh, TempDir};

#[test]
fn save_then_load_is_exact_for_every_writable_format() {
    let dir = TempDir::new("roundtrip");
    let mesh = sample_mesh();
    for name in ["m.mesh", "m.ply", "m.MESH.gz", "m.ply.gz"] {
        let path = dir.path(name);
        save(&path, &mesh).unwrap();
        assert_eq!(load(&path).unwrap(), mesh, "{name}");
    }
    let empty = TriangleMesh::new(vec![], vec![]).unwrap();
    for name in ["e.mesh", "e.ply"] {
        save(dir.path(name), &empty).unwrap();
        assert_eq!(load(dir.path(name)).unwrap(), empty, "{name}");
    }
}

#[test]
fn save_refuses_formats_it_cannot_write() {
    let dir = TempDir::new("save-refuses");
    for name in ["m.obj", "m.stl", "m.txt"] {
        let e = save(dir.path(name), &sample_mesh()).unwrap_err();
        assert!(e.to_string().contains(name), "{e}");
        assert!(e.to_string().contains("cannot save"), "{e}");
    }
    let e = save(dir.path("no/such/dir/m.ply"), &sample_mesh()).unwrap_err();
    assert!(e.to_string().contains("m.ply: cannot write"), "{e}");
}

const ASCII_PLY: &str = "ply
format ascii 1.0
comment a quad, a pentagon, a triangle; extra properties everywhere
element vertex 6
property double x
property float y
property int z
property float nx
property list uchar float tags
element face 3
property uchar flags
property list uchar int vertex_indices
property float quality
element edge 1
property int vertex1
property int vertex2
end_header
0 0 0 nan 0
1. 0 0 inf 2 0.5 0.25
1 1 0 0 0

0 1 0 0 1 7
.5 2 0 0 0
2 2 1 0 0
9 4 0 1 2 3 1.0
0 5 1 4 4 3 2 0.5
0 3 3 5 4 0
0 1
";

#[test]
fn ascii_ply_with_polygons_extra_properties_and_lenient_numbers() {
    let mesh = load_from_reader(ASCII_PLY.as_bytes(), Format::Ply, "a.ply").unwrap();
    assert_eq!(mesh.vertex_count(), 6);
    assert_eq!(mesh.positions()[1], Vec3::new(1.0, 0.0, 0.0));
    assert_eq!(mesh.positions()[4], Vec3::new(0.5, 2.0, 0.0));
    // Quad (0,1,2,3) -> 2 fans, pentagon (1,4,4,3,2) -> 3 (one degenerate, kept), triangle.
    assert_eq!(
        mesh.indices(),
        &[
            [0, 1, 2],
            [0, 2, 3],
            [1, 4, 4],
            [1, 4, 3],
            [1, 3, 2],
            [3, 5, 4]
        ]
    );
}

/// The same mesh as [`ASCII_PLY`], binary, with big-endian doubles and `ushort`/`uint` lists.
fn binary_ply(big_endian: bool) -> Vec<u8> {
    let format = if big_endian {
        "binary_big_endian"
    } else {
        "binary_little_endian"
    };
    let mut b = format!(
        "ply\nformat {format} 1.0\nelement vertex 6\nproperty double x\nproperty double y\n\
         property double z\nproperty uchar red\nelement face 3\n\
         property list ushort uint vertex_index\nend_header\n"
    )
    .into_bytes();
    let v = [
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [1.0, 1.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.5, 2.0, 0.0],
        [2.0, 2.0, 1.0],
    ];
    for p in v {
        for c in p {
            let c: f64 = c;
            b.extend_from_slice(&if big_endian {
                c.to_be_bytes()
            } else {
                c.to_le_bytes()
            });
        }
        b.push(200);
    }
    for face in [&[0u32, 1, 2, 3][..], &[1, 4, 4, 3, 2], &[3, 5, 4]] {
        let n = face.len() as u16;
        b.extend_from_slice(&if big_endian {
            n.to_be_bytes()
        } else {
            n.to_le_bytes()
        });
        for &i in face {
            b.extend_from_slice(&if big_endian {
                i.to_be_bytes()
            } else {
                i.to_le_bytes()
            });
        }
    }
    b
}

#[test]
fn binary_ply_both_endians_match_ascii() {
    let ascii = load_from_reader(ASCII_PLY.as_bytes(), Format::Ply, "a.ply").unwrap();
    for big_endian in [false, true] {
        let bytes = binary_ply(big_endian);
        let mesh = load_from_reader(&bytes[..], Format::Ply, "b.ply").unwrap();
        assert_eq!(mesh, ascii, "big endian: {big_endian}");
    }
}

#[test]
fn binary_ply_with_a_huge_element_of_no_properties_loads_at_once() {
    let bytes = binary_ply(true);
    let text = String::from_utf8_lossy(&bytes);
    let header_end = text.find("end_header").unwrap();
    let mut forged = bytes[..header_end].to_vec();
    forged.extend_from_slice(b"element nothing 1000000000000000000\n");
    forged.extend_from_slice(&bytes[header_end..]);
    let mesh = load_from_reader(&forged[..], Format::Ply, "n.ply").unwrap();
    assert_eq!(mesh.triangle_count(), 6);
}

#[test]
fn binary_ply_from_a_gz_file_with_upper_case_extension() {
    let dir = TempDir::new("ply-gz");
    let path = dir.file("B.PLY.GZ", gzip(&binary_ply(false)));
    assert_eq!(load(&path).unwrap().triangle_count(), 6);
}

#[test]
fn ply_tristrips_are_expanded_with_alternating_winding() {
    let text = "ply\nformat ascii 1.0\nelement vertex 5\nproperty float x\nproperty float y\n\
                property float z\nelement tristrips 1\nproperty list int int vertex_indices\n\
                end_header\n0 0 0\n1 0 0\n0 1 0\n1 1 0\n2 1 0\n8 0 1 2 3 -1 3 3 4\n";
    let mesh = load_from_reader(text.as_bytes(), Format::Ply, "s.ply").unwrap();
    // 0 1 2 3 -> (0,1,2), (2,1,3); after the restart 3 3 4 only stitches.
    assert_eq!(mesh.indices(), &[[0, 1, 2], [2, 1, 3]]);
}

#[test]
fn empty_ply_mesh_is_valid() {
    let text = "ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\n\
                property float z\nelement face 0\nproperty list uchar int vertex_indices\n\
                end_header\n";
    let mesh = load_from_reader(text.as_bytes(), Format::Ply, "e.ply").unwrap();
    assert!(mesh.is_empty());
    // Vertices without faces are a valid mesh too.
    let points = text.replace("vertex 0", "vertex 1") + "1 2 3\n";
    let mesh = load_from_reader(points.as_bytes(), Format::Ply, "p.ply").unwrap();
    assert_eq!((mesh.vertex_count(), mesh.triangle_count()), (1, 0));
}

const OBJ: &str = "# a quad, then a triangle and a pentagon with relative indices
mtllib missing.mtl
o first
v 0 0 0
v 1 0 0
v 1 1 0
v 0 1 0 1.0
vt 0 0
vn 0 0 1
usemtl nothing
f 1/1/1 2/1/1 3/1/1 4/1/1
g second
v 2 0 0 0.5
v 2 2 0 0.1 0.2 0.3
f -2 -1 -3
s off
f 1 2 -2 6 4
l 1 2 3
p 1
";

#[test]
fn obj_with_quad_negative_indices_groups_and_junk() {
    let mesh = load_from_reader(OBJ.as_bytes(), Format::Obj, "q.obj").unwrap();
    let corners: Vec<[Vec3; 3]> = (0..mesh.triangle_count())
        .map(|i| mesh.triangle(i))
        .collect();
    let v = |x: f32, y: f32| Vec3::new(x, y, 0.0);
    // `v 2 0 0 0.5` has w = 0.5: x/w = 4.
    assert_eq!(
        corners,
        vec![
            [v(0.0, 0.0), v(1.0, 0.0), v(1.0, 1.0)],
            [v(0.0, 0.0), v(1.0, 1.0), v(0.0, 1.0)],
            [v(4.0, 0.0), v(2.0, 2.0), v(0.0, 1.0)],
            [v(0.0, 0.0), v(1.0, 0.0), v(4.0, 0.0)],
            [v(0.0, 0.0), v(4.0, 0.0), v(2.0, 2.0)],
            [v(0.0, 0.0), v(2.0, 2.0), v(0.0, 1.0)],
        ]
    );
    // One model: the six vertices appear once each.
    assert_eq!(mesh.vertex_count(), 6);
}

#[test]
fn obj_from_gz_and_empty_obj() {
    let dir = TempDir::new("obj");
    let path = dir.file("q.obj.gz", gzip(OBJ.as_bytes()));
    assert_eq!(load(&path).unwrap().triangle_count(), 6);
    let path = dir.file("empty.obj", "# nothing here\n");
    assert!(load(&path).unwrap().is_empty());
}

const ASCII_STL: &str = "solid two
  facet normal 0 0 1
    outer loop
      vertex 0 0 0
      vertex 1 0 0
      vertex 1 1 0
    endloop
  endfacet
  facet normal 0 0 1
    outer loop
      vertex 0 0 0
      vertex 1 1 0
      vertex 0 1 0
    endloop
  endfacet
endsolid two
";

fn binary_stl(header: &[u8], tris: &[[[f32; 3]; 3]]) -> Vec<u8> {
    let mut b = vec![0u8; 80];
    b[..header.len()].copy_from_slice(header);
    b.extend_from_slice(&(tris.len() as u32).to_le_bytes());
    for t in tris {
        b.extend_from_slice(&[0u8; 12]);
        for c in t.iter().flatten() {
            b.extend_from_slice(&c.to_le_bytes());
        }
        b.extend_from_slice(&[0, 0]);
    }
    b
}

#[test]
fn ascii_and_binary_stl_merge_shared_corners() {
    let square = [
        [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0]],
        [[0.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]],
    ];
    let ascii = load_from_reader(ASCII_STL.as_bytes(), Format::Stl, "a.stl").unwrap();
    assert_eq!((ascii.vertex_count(), ascii.triangle_count()), (4, 2));
    assert_eq!(ascii.indices(), &[[0, 1, 2], [0, 2, 3]]);
    let bare = ASCII_STL.replace("solid two\n", "solid\n");
    assert_eq!(
        load_from_reader(bare.as_bytes(), Format::Stl, "b.stl").unwrap(),
        ascii
    );
    // Binary, including the common case of a header that itself starts with "solid".
    for header in [&b"binary"[..], b"solid but binary"] {
        let bytes = binary_stl(header, &square);
        let mesh = load_from_reader(&bytes[..], Format::Stl, "b.stl").unwrap();
        assert_eq!(mesh, ascii);
    }
    let dir = TempDir::new("stl");
    assert_eq!(
        load(dir.file("s.STL", binary_stl(b"x", &square))).unwrap(),
        ascii
    );
    assert!(load(dir.file("e.stl", binary_stl(b"x", &[])))
        .unwrap()
        .is_empty());
}
