//! The checks of SPEC §4.3, and the eyes of the SPEC §4.1 table.

mod common;

use boxwood::{intersect_triangle, WatertightRay};
use boxwood_spec::{
    blobs, generate, primary_eye, Bounds, RaySet, BLOBS_TRIANGLE_COUNT, BLOBS_VERTEX_COUNT,
    IMAGE_SIZE,
};
use sha2::{Digest, Sha256};

/// Checks `eye` against a table entry printed with a few digits: each coordinate must round to the
/// printed value (within half a unit of its last digit).
fn assert_eye_matches(eye: [f64; 3], table: [&str; 3]) {
    for (k, (x, s)) in eye.iter().zip(table).enumerate() {
        let decimals = s.split_once('.').map_or(0, |(_, frac)| frac.len());
        let tol = 0.5 * 10f64.powi(-(decimals as i32)) * (1.0 + 1e-9);
        let printed: f64 = s.parse().unwrap();
        assert!(
            (x - printed).abs() <= tol,
            "eye[{k}] = {x}, the spec prints {s}"
        );
    }
}

fn mesh_eye(mesh: &boxwood::TriangleMesh) -> [f64; 3] {
    primary_eye(&Bounds::of_mesh(mesh).expect("non-empty mesh"))
}

#[test]
fn bunny_primary_eye() {
    let Some(path) = common::shared_mesh("bunny") else {
        return;
    };
    let mesh = common::load_ply_gz(&path);
    assert_eq!(mesh.triangle_count(), 69_451);
    let table = ["0.120794929", "0.210252624", "0.273733705"];
    assert_eye_matches(mesh_eye(&mesh), table);
    // The float32 eye, bit for bit. SPEC §4.3 quotes it as (0.12079515, 0.210252658, 0.273734303), but
    // that is not the float32 rounding of the §4.1 table's double eye above: it lies 30, 2 and 20 ulps
    // away, so the two cannot both hold. The table agrees with this implementation for all three meshes
    // (and with the NumPy reference, and blobs' sha256), so the check uses float32(table eye).
    let expected = table.map(|s| s.parse::<f32>().unwrap());
    let rays = generate(RaySet::Primary, &mesh).unwrap();
    assert_eq!(
        rays[0].origin.map(f32::to_bits),
        expected.map(f32::to_bits),
        "{:?}",
        rays[0].origin
    );
    assert!(rays.iter().all(|r| r.origin == rays[0].origin));
}

/// SPEC §4.3: about 24.4 % of the bunny's primary rays hit (Embree: 255,927 of 1,048,576). Without a
/// BVH, check it by brute force on a stratified sample: the centre pixel of each 16 x 16 block.
#[test]
fn bunny_primary_hit_fraction() {
    let Some(path) = common::shared_mesh("bunny") else {
        return;
    };
    let mesh = common::load_ply_gz(&path);
    let tris: Vec<[boxwood::Vec3; 3]> = (0..mesh.triangle_count())
        .map(|i| mesh.triangle(i))
        .collect();
    let rays = generate(RaySet::Primary, &mesh).unwrap();
    let sample: Vec<_> = (0..64)
        .flat_map(|j| (0..64).map(move |i| (16 * j + 8) * IMAGE_SIZE + 16 * i + 8))
        .collect();
    let hits = sample
        .iter()
        .filter(|&&r| {
            let ray = WatertightRay::new(&rays[r].to_ray());
            tris.iter()
                .any(|&t| intersect_triangle(&ray, &t, 0.0, f32::INFINITY).is_some())
        })
        .count();
    let fraction = hits as f64 / sample.len() as f64;
    eprintln!(
        "bunny: {hits} of {} sampled primary rays hit ({:.2} %)",
        sample.len(),
        100.0 * fraction
    );
    // The binomial standard deviation of a 4096-ray sample is 0.7 %.
    assert!(
        (fraction - 0.244).abs() < 0.02,
        "{hits} of {} hit",
        sample.len()
    );
}

#[test]
fn sponza_primary_eye() {
    let Some(path) = common::shared_mesh("crytek_sponza") else {
        return;
    };
    let mesh = common::load_ply_gz(&path);
    assert_eq!(mesh.triangle_count(), 262_205);
    assert_eye_matches(mesh_eye(&mesh), ["248.981888", "250.628539", "506.19878"]);
}

#[test]
fn blobs_mesh_is_bit_exact() {
    let mesh = blobs();
    assert_eq!(mesh.vertex_count(), BLOBS_VERTEX_COUNT);
    assert_eq!(mesh.triangle_count(), BLOBS_TRIANGLE_COUNT);
    assert_eq!(
        (mesh.vertex_count(), mesh.triangle_count()),
        (627_268, 1_179_650)
    );
    let digest = Sha256::digest(common::mesh_bytes(&mesh));
    let hex: String = digest.iter().map(|b| format!("{b:02x}")).collect();
    assert_eq!(
        hex,
        "50769ba16a27174429826ab6bcaca5cb37f0c83ec031cf0312865fc99d1a2c4c"
    );
    assert_eye_matches(mesh_eye(&mesh), ["150.070594", "99.8694026", "249.781838"]);
}

#[test]
fn generation_is_deterministic() {
    let mesh = blobs();
    assert_eq!(mesh, blobs());
    for set in RaySet::ALL {
        assert_eq!(
            generate(set, &mesh).unwrap(),
            generate(set, &mesh).unwrap(),
            "{set}"
        );
    }
}
