//! The shared test meshes: every `tri/*.ply.gz` has the counts and bounds of the manifest, and
//! the original files (tristrips, ASCII, other layouts, OBJ) give the same triangles.
//! Skipped, with a note, when the shared folder is absent.

mod common;

use std::path::Path;
use std::time::Instant;

use boxwood::TriangleMesh;
use boxwood_io::load;
use common::shared_meshes;

struct Entry {
    name: String,
    tri_file: String,
    triangles: usize,
    vertices: usize,
    bbox: [[f64; 3]; 2],
}

fn manifest(dir: &Path) -> Vec<Entry> {
    let text = std::fs::read_to_string(dir.join("manifest.json")).unwrap();
    let json: serde_json::Value = serde_json::from_str(&text).unwrap();
    let corner = |v: &serde_json::Value| -> [f64; 3] {
        let a = v.as_array().expect("bbox corner is an array");
        [0, 1, 2].map(|k| a[k].as_f64().unwrap())
    };
    json.as_array()
        .expect("manifest.json is a list of meshes")
        .iter()
        .map(|m| Entry {
            name: m["name"].as_str().unwrap().to_owned(),
            tri_file: m["tri_file"].as_str().unwrap().to_owned(),
            triangles: m["triangles"].as_u64().unwrap() as usize,
            vertices: m["vertices"].as_u64().unwrap() as usize,
            bbox: [corner(&m["bbox_min"]), corner(&m["bbox_max"])],
        })
        .collect()
}

/// The box of all vertices, referenced or not, as the manifest counts it.
fn all_vertex_bounds(mesh: &TriangleMesh) -> [[f64; 3]; 2] {
    let mut b = [[f64::INFINITY; 3], [f64::NEG_INFINITY; 3]];
    for p in mesh.positions() {
        for k in 0..3 {
            b[0][k] = b[0][k].min(f64::from(p[k]));
            b[1][k] = b[1][k].max(f64::from(p[k]));
        }
    }
    b
}

#[test]
fn every_manifest_mesh_loads_with_its_counts_and_bounds() {
    let Some(dir) = shared_meshes() else {
        return;
    };
    let entries = manifest(&dir);
    assert!(!entries.is_empty());
    let start = Instant::now();
    for e in &entries {
        let t = Instant::now();
        let mesh = load(dir.join(&e.tri_file)).unwrap();
        eprintln!(
            "{:>18}: {:>9} triangles {:>8} vertices in {:>6.0} ms",
            e.name,
            mesh.triangle_count(),
            mesh.vertex_count(),
            t.elapsed().as_secs_f64() * 1e3
        );
        assert_eq!(mesh.triangle_count(), e.triangles, "{}", e.name);
        assert_eq!(mesh.vertex_count(), e.vertices, "{}", e.name);
        let got = all_vertex_bounds(&mesh);
        for (g, want) in got.iter().flatten().zip(e.bbox.iter().flatten()) {
            // The manifest rounds to about four significant digits.
            assert!(
                (g - want).abs() <= 1e-3 * want.abs().max(1e-2),
                "{}: {got:?} vs {:?}",
                e.name,
                e.bbox
            );
        }
    }
    eprintln!(
        "all {} meshes in {:.2} s",
        entries.len(),
        start.elapsed().as_secs_f64()
    );
}

/// Triangle by triangle, the corners agree to within `ulps` units in the last place (decimal
/// sources may round differently from the converter's parser).
fn assert_same_triangles(name: &str, a: &TriangleMesh, b: &TriangleMesh, ulps: u32) {
    assert_eq!(a.triangle_count(), b.triangle_count(), "{name}");
    for i in 0..a.triangle_count() {
        for (p, q) in a.triangle(i).iter().zip(b.triangle(i)) {
            for k in 0..3 {
                let d = (p[k].to_bits() as i64 - q[k].to_bits() as i64).unsigned_abs();
                assert!(
                    p[k] == q[k] || d <= u64::from(ulps),
                    "{name}: triangle {i}: {p} vs {q}"
                );
            }
        }
    }
}

#[test]
fn originals_match_their_uniform_copies() {
    let Some(dir) = shared_meshes() else {
        return;
    };
    // (original, uniform copy, exact index match): tristrips, binary with normals, binary with
    // int indices, and two ASCII files; then OBJ, whose vertices come in order of first use.
    let cases = [
        ("cow.ply", "cow", true),
        ("igea.ply.gz", "igea", true),
        ("horse.ply.gz", "horse", true),
        ("lucy_blendify.ply.gz", "lucy_15k", true),
        ("bun_zipper.ply.gz", "bunny", true),
        ("dragon_vrip_res4.ply.gz", "dragon_res4", true),
        ("suzanne.obj", "suzanne", false),
        ("teapot.obj", "teapot", false),
        ("fandisk.obj.gz", "fandisk", false),
    ];
    for (original, name, exact) in cases {
        let path = dir.join("original").join(original);
        if !path.is_file() {
            eprintln!("skipping {original}: not found");
            continue;
        }
        let t = Instant::now();
        let a = load(&path).unwrap();
        let ms = t.elapsed().as_secs_f64() * 1e3;
        eprintln!(
            "{original:>24}: {:>7} triangles in {ms:>5.0} ms",
            a.triangle_count()
        );
        let b = load(dir.join(format!("tri/{name}.ply.gz"))).unwrap();
        if exact {
            assert_eq!(a.indices(), b.indices(), "{name}");
            assert_eq!(a.vertex_count(), b.vertex_count(), "{name}");
        }
        assert_same_triangles(name, &a, &b, 1);
    }
}
