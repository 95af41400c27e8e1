//! Broken files: each error names the file, says where when it can, and says why; nothing
//! panics, whatever the bytes.

mod common;

use boxwood_io::{load, save, LoadError, Location};
use common::{gzip, load_err, sample_mesh, TempDir};

fn ascii_ply(vertices: &str, faces: &str, nv: usize, nf: usize) -> String {
    format!(
        "ply\nformat ascii 1.0\nelement vertex {nv}\nproperty float x\nproperty float y\n\
         property float z\nelement face {nf}\nproperty list uchar int vertex_indices\n\
         end_header\n{vertices}{faces}"
    )
}

const TRI: &str = "0 0 0\n1 0 0\n0 1 0\n";

#[test]
fn missing_file_unknown_extension_and_empty_files() {
    let dir = TempDir::new("basic");
    load_err(
        &dir.path("absent.ply"),
        &["cannot read the file", "No such file"],
    );
    load_err(
        &dir.file("mesh.off", "OFF\n"),
        &["unknown mesh file extension"],
    );
    load_err(&dir.file("noext", ""), &["unknown mesh file extension"]);
    load_err(
        &dir.file("empty.ply", ""),
        &["malformed PLY header", "empty"],
    );
    load_err(
        &dir.file("empty.stl", ""),
        &["malformed STL header", "empty"],
    );
    load_err(
        &dir.file("empty.mesh", ""),
        &["malformed ABMESH01 header", "empty"],
    );
    load_err(&dir.file("empty.ply.gz", ""), &[]);
    // A folder is not a file.
    std::fs::create_dir_all(dir.path("folder.ply")).unwrap();
    load_err(&dir.path("folder.ply"), &["cannot read the file"]);
}

#[test]
fn corrupt_and_truncated_gzip() {
    let dir = TempDir::new("gzip");
    let good = gzip(ascii_ply(TRI, "3 0 1 2\n", 3, 1).as_bytes());
    load_err(
        &dir.file("plain.ply.gz", ascii_ply(TRI, "", 3, 0)),
        &["corrupt gzip data"],
    );
    let mut flipped = good.clone();
    let mid = flipped.len() / 2;
    flipped[mid] ^= 0xff;
    flipped[mid + 1] ^= 0x55;
    load_err(
        &dir.file("flipped.ply.gz", &flipped),
        &["corrupt gzip data"],
    );
    load_err(
        &dir.file("cut.ply.gz", &good[..good.len() - 10]),
        &["corrupt gzip data"],
    );
}

#[test]
fn ply_bad_headers() {
    let dir = TempDir::new("ply-header");
    let good = ascii_ply(TRI, "3 0 1 2\n", 3, 1);
    load_err(
        &dir.file("magic.ply", "plx\n"),
        &["malformed PLY header", "magic"],
    );
    load_err(
        &dir.file("noend.ply", "ply\nformat ascii 1.0\nelement vertex 3\n"),
        &["malformed PLY header", "end_header"],
    );
    load_err(
        &dir.file(
            "badline.ply",
            good.replace("property float y", "property flt y"),
        ),
        &[
            "malformed PLY header",
            "line 5: Couldn't parse line. ('property flt y')",
        ],
    );
    load_err(
        &dir.file("noformat.ply", good.replace("format ascii 1.0\n", "")),
        &["malformed PLY header", "format"],
    );
    load_err(
        &dir.file("noy.ply", good.replace("property float y\n", "")),
        &["element 'vertex' has no property 'y'"],
    );
    load_err(
        &dir.file(
            "nov.ply",
            good.replace("element vertex 3", "element point 3"),
        ),
        &["no 'vertex' element"],
    );
    load_err(
        &dir.file("nolist.ply", good.replace("vertex_indices", "corners")),
        &["element 'face' has no 'vertex_indices'"],
    );
    load_err(
        &dir.file("floatlist.ply", good.replace("uchar int", "uchar float")),
        &["'vertex_indices' of element 'face' is a list of floats"],
    );
    load_err(
        &dir.file(
            "listx.ply",
            good.replace("property float x", "property list uchar float x"),
        ),
        &["property 'x' of element 'vertex' is a list"],
    );
}

#[test]
fn ply_non_finite_coordinates_name_the_vertex_and_line() {
    let dir = TempDir::new("ply-nan");
    for (bad, name) in [
        ("nan", "nan.ply"),
        ("inf", "inf.ply"),
        ("-infinity", "ninf.ply"),
        ("1e39", "big.ply"),
    ] {
        let text = ascii_ply(&format!("0 0 0\n1 {bad} 0\n0 1 0\n"), "3 0 1 2\n", 3, 1);
        let e = load_err(
            &dir.file(name, text),
            &["vertex 1 (line 11) has a non-finite coordinate"],
        );
        assert!(matches!(e, LoadError::NonFiniteVertex { .. }));
    }
    // Binary: the core crate's check, mapped to the file's vertex.
    let mut mesh_bytes = Vec::new();
    boxwood_io::write_ply(&mut mesh_bytes, &sample_mesh()).unwrap();
    let header_len = mesh_bytes
        .windows(11)
        .position(|w| w == b"end_header\n")
        .unwrap()
        + 11;
    let at = header_len + 2 * 12 + 4;
    mesh_bytes[at..at + 4].copy_from_slice(&f32::NAN.to_le_bytes());
    load_err(
        &dir.file("nan_bin.ply", &mesh_bytes),
        &["vertex 2 has a non-finite coordinate"],
    );
}

#[test]
fn ply_bad_faces_name_the_face() {
    let dir = TempDir::new("ply-faces");
    let cases = [
        (
            "3 0 1 2\n3 0 1 3\n",
            2,
            "face 1 (line 14) uses vertex 3, but the file has only 3 vertices",
        ),
        ("3 0 -1 2\n", 1, "face 0 (line 13) uses vertex -1"),
        (
            "3 0 1 2\n2 0 1\n",
            2,
            "face 1 (line 14) has only 2 vertices (a face needs at least 3)",
        ),
        ("0\n", 1, "face 0 (line 13) has only 0 vertices"),
        (
            "3 0 1 x\n",
            1,
            "face 0 (line 13): 'x' is not an integer index",
        ),
        (
            "3 0 1\n",
            1,
            "face 0 (line 13): the line ends before the items",
        ),
    ];
    for (k, (faces, nf, needle)) in cases.into_iter().enumerate() {
        let path = dir.file(&format!("f{k}.ply"), ascii_ply(TRI, faces, 3, nf));
        load_err(&path, &[needle]);
    }
    load_err(
        &dir.file("x.ply", ascii_ply("0 0 0\n1 zero 0\n0 1 0\n", "", 3, 0)),
        &["vertex 1 (line 11): 'zero' is not a number ('y')"],
    );
}

#[test]
fn ply_truncated_bodies() {
    let dir = TempDir::new("ply-truncated");
    load_err(
        &dir.file("short.ply", ascii_ply(TRI, "3 0 1 2\n", 3, 2)),
        &[
            "truncated PLY data",
            "declares 2 'face' records, but the data ends after 1",
        ],
    );
    load_err(
        &dir.file("short_v.ply", ascii_ply("0 0 0\n", "", 3, 0)),
        &[
            "truncated PLY data",
            "'vertex' records, but the data ends after 1",
        ],
    );
    // Binary, fast path: cut inside the vertices and inside the faces.
    let mut bytes = Vec::new();
    boxwood_io::write_ply(&mut bytes, &sample_mesh()).unwrap();
    let header_len = bytes
        .windows(11)
        .position(|w| w == b"end_header\n")
        .unwrap()
        + 11;
    let in_vertices = header_len + 30;
    load_err(
        &dir.file("cut_v.ply", &bytes[..in_vertices]),
        &[
            "truncated PLY data",
            "5 vertices",
            &format!("data ends at byte {in_vertices}"),
        ],
    );
    let in_faces = header_len + 5 * 12 + 13 + 5;
    load_err(
        &dir.file("cut_f.ply", &bytes[..in_faces]),
        &[
            "truncated PLY data",
            "face 1 of 3 needs 13 bytes",
            &format!("ends at byte {in_faces}"),
        ],
    );
    // Binary, general path (big endian).
    let be = String::from_utf8_lossy(&bytes[..header_len]).replace("little", "big");
    let mut be = be.into_bytes();
    be.extend_from_slice(&[0u8; 12 * 5]);
    be.extend_from_slice(&[3, 0, 0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 2]);
    let end = be.len();
    load_err(
        &dir.file("cut_be.ply", &be),
        &[
            "truncated PLY data",
            "face 1 of 3 starts at byte",
            &format!("data ends at byte {end}"),
        ],
    );
}

#[test]
fn truncated_and_bad_abmesh() {
    let dir = TempDir::new("abmesh");
    let path = dir.path("m.mesh");
    save(&path, &sample_mesh()).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let e = load_err(
        &dir.file("cut.mesh", &bytes[..bytes.len() - 1]),
        &["truncated ABMESH01 data", "need 112 bytes, found 111 bytes"],
    );
    assert!(matches!(e, LoadError::Truncated { .. }));
    load_err(
        &dir.file("hdr.mesh", &bytes[..10]),
        &["truncated", "16-byte header, found 10 bytes"],
    );
    load_err(
        &dir.file("magic.mesh", b"ABMESH02\0\0\0\0\0\0\0\0"),
        &["does not start with \"ABMESH01\""],
    );
    let mut huge = bytes[..16].to_vec();
    huge[8..12].copy_from_slice(&u32::MAX.to_le_bytes());
    load_err(
        &dir.file("huge.mesh", &huge),
        &["4294967295 vertices", "found 16 bytes"],
    );
}

#[test]
fn obj_errors_give_lines() {
    let dir = TempDir::new("obj");
    let v = "v 0 0 0\nv 1 0 0\nv 0 1 0\n";
    let e = load_err(
        &dir.file("range.obj", format!("{v}f 1 2 3\nf 1 2 4\n")),
        &["face 1 (line 5) uses vertex 4, but the file has only 3 vertices"],
    );
    assert!(matches!(e, LoadError::IndexOutOfRange { .. }));
    load_err(
        &dir.file("rel.obj", format!("{v}f -1 -2 -4\n")),
        &["face 0 (line 4) uses vertex -4"],
    );
    load_err(
        &dir.file("zero.obj", format!("{v}f 0 1 2\n")),
        &["uses vertex 0"],
    );
    load_err(
        &dir.file("two.obj", format!("{v}f 1 2\n")),
        &["face 0 (line 4) has only 2 vertices"],
    );
    load_err(
        &dir.file("num.obj", format!("{v}v 1 x 0\nf 1 2 3\n")),
        &["line 4", "position parse error"],
    );
    load_err(
        &dir.file("face.obj", format!("# c\n{v}f 1 2 q\n")),
        &["line 5", "face parse error"],
    );
    load_err(
        &dir.file("nan.obj", format!("{v}v nan 0 0\nf 1 2 4\n")),
        &["vertex 3 (line 4) has a non-finite coordinate"],
    );
    load_err(
        &dir.file("w0.obj", "v 1 1 1 0\n"),
        &["line 1", "scaling (w) by zero"],
    );
}

#[test]
fn stl_errors() {
    let dir = TempDir::new("stl");
    let mut bin = vec![0u8; 80];
    bin.extend_from_slice(&2u32.to_le_bytes());
    bin.extend_from_slice(&[0u8; 70]);
    load_err(
        &dir.file("cut.stl", &bin),
        &[
            "truncated STL data",
            "announces 2 facets, which need 184 bytes, found 154 bytes",
        ],
    );
    load_err(
        &dir.file("tiny.stl", [1u8, 2, 3]),
        &["84-byte header, found 3 bytes"],
    );
    let mut nan = vec![0u8; 80];
    nan.extend_from_slice(&1u32.to_le_bytes());
    nan.extend_from_slice(&[0u8; 50]);
    nan[84 + 12 + 16..84 + 12 + 20].copy_from_slice(&f32::INFINITY.to_le_bytes());
    load_err(
        &dir.file("inf.stl", &nan),
        &["facet 0 has a non-finite coordinate"],
    );
    let ascii = "solid s\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\n";
    load_err(
        &dir.file("short.stl", ascii),
        &["truncated STL data", "facet 0"],
    );
    let ascii = "solid s\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 nan 0\n";
    load_err(&dir.file("nan.stl", ascii), &["facet 0", "finite"]);
    let ascii = "solid s\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0\n";
    load_err(
        &dir.file("bad.stl", ascii),
        &["facet 0", "vertex f32 f32 f32"],
    );
}

#[test]
fn locations_are_structured() {
    let dir = TempDir::new("structured");
    let e = load(dir.file("f.ply", ascii_ply(TRI, "2 0 1\n", 3, 1))).unwrap_err();
    match e {
        LoadError::TooFewVertices { at, count, .. } => {
            assert_eq!(count, 2);
            assert_eq!(
                at,
                Location::Record {
                    kind: "face".into(),
                    index: 0,
                    line: Some(13)
                }
            );
        }
        other => panic!("{other}"),
    }
}

/// A tiny deterministic generator, so that the corruption test needs no dependency.
struct XorShift(u64);

impl XorShift {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
}

#[test]
fn corrupted_files_never_panic() {
    let dir = TempDir::new("fuzz");
    let mesh = sample_mesh();
    let mut seeds: Vec<(&str, Vec<u8>)> = Vec::new();
    for name in ["s.ply", "s.mesh"] {
        save(dir.path(name), &mesh).unwrap();
        seeds.push((name, std::fs::read(dir.path(name)).unwrap()));
    }
    seeds.push((
        "a.ply",
        ascii_ply(TRI, "3 0 1 2\n4 0 1 2 0\n", 3, 2).into_bytes(),
    ));
    seeds.push((
        "s.ply",
        ascii_ply(TRI, "", 3, 0)
            .replace(
                "element face 0\nproperty list uchar int vertex_indices",
                "element tristrips 1\nproperty list int int vertex_indices",
            )
            .into_bytes()
            .into_iter()
            .chain(b"5 0 1 2 -1 1\n".iter().copied())
            .collect(),
    ));
    seeds.push((
        "o.obj",
        b"v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1/1 2/1 3/1\nf -1 -2 -3\n".to_vec(),
    ));
    let mut stl = vec![0u8; 80];
    stl.extend_from_slice(&1u32.to_le_bytes());
    stl.extend_from_slice(&[0u8; 50]);
    seeds.push(("b.stl", stl));
    seeds.push((
        "a.stl",
        b"solid s\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid s\n".to_vec(),
    ));

    let mut rng = XorShift(0x9e37_79b9_7f4a_7c15);
    let interesting = [0u8, 1, 2, 3, 255, b'-', b'9', b' ', b'\n', b'/', 0x80];
    let mut failures = 0;
    for (name, seed) in &seeds {
        for round in 0..300 {
            let mut bytes = seed.clone();
            match round % 3 {
                0 => bytes.truncate(rng.below(bytes.len() + 1)),
                1 => {
                    for _ in 0..1 + rng.below(4) {
                        let at = rng.below(bytes.len());
                        bytes[at] = interesting[rng.below(interesting.len())];
                    }
                }
                _ => {
                    let at = rng.below(bytes.len());
                    let extra = interesting[rng.below(interesting.len())];
                    bytes.insert(at, extra);
                }
            }
            let format = boxwood_io::Format::from_path(name).unwrap();
            if let Err(e) = boxwood_io::load_from_reader(&bytes[..], format, name) {
                assert!(e.to_string().starts_with(&format!("{name}: ")), "{e}");
                failures += 1;
            }
            let gz = dir.file(&format!("{name}.gz"), gzip(&bytes));
            let _ = load(&gz);
        }
    }
    assert!(
        failures > 100,
        "the corruptions should break many files: {failures}"
    );
}
