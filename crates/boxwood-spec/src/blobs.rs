//! The procedural `blobs` mesh of SPEC §3.2: a floor quad and 96 deformed cube-spheres.

use boxwood::{TriangleMesh, Vec3};

use crate::SplitMix64;

/// Number of blobs.
pub const BLOB_COUNT: usize = 96;
/// Each cube face of a blob is an `n x n` grid of quads.
pub const FACE_GRID: usize = 32;
/// Seed of the splitmix64 stream that places and deforms the blobs (`0x5EED0B10B5`).
pub const BLOBS_SEED: u64 = 0x005E_ED0B_10B5;
/// Vertex count of [`blobs`]: the floor plus `(n + 1)^2` per face.
pub const BLOBS_VERTEX_COUNT: usize = 4 + BLOB_COUNT * 6 * (FACE_GRID + 1) * (FACE_GRID + 1);
/// Triangle count of [`blobs`]: the floor plus `2 n^2` per face.
pub const BLOBS_TRIANGLE_COUNT: usize = 2 + BLOB_COUNT * 6 * 2 * FACE_GRID * FACE_GRID;

/// Grid vertices per cube face.
const FACE_VERTICES: usize = (FACE_GRID + 1) * (FACE_GRID + 1);

/// The `blobs` mesh, bit-exactly as SPEC §3.2 defines it (627,268 vertices, 1,179,650 triangles).
///
/// All arithmetic is `f64` in the order the spec writes it; Rust never contracts `a * b + c` into a fused
/// multiply-add, so the result is the same on every IEEE-754 machine.
pub fn blobs() -> TriangleMesh {
    let n = FACE_GRID;
    let dirs = face_directions();
    let mut positions = Vec::with_capacity(BLOBS_VERTEX_COUNT);
    let mut indices = Vec::with_capacity(BLOBS_TRIANGLE_COUNT);

    positions.extend([
        Vec3::new(-10.0, 0.0, -10.0),
        Vec3::new(110.0, 0.0, -10.0),
        Vec3::new(110.0, 0.0, 110.0),
        Vec3::new(-10.0, 0.0, 110.0),
    ]);
    indices.extend([[0, 2, 1], [0, 3, 2]]);

    let mut rng = SplitMix64::new(BLOBS_SEED);
    for _ in 0..BLOB_COUNT {
        let ur = rng.next_f64();
        let ux = rng.next_f64();
        let uy = rng.next_f64();
        let uz = rng.next_f64();
        let a: [f64; 6] = std::array::from_fn(|_| 2.0 * rng.next_f64() - 1.0);
        let r = 3.0 + 9.0 * ur;
        let (cx, cy, cz) = (100.0 * ux, 0.6 * r + 40.0 * uy, 100.0 * uz);

        for face in dirs.chunks_exact(FACE_VERTICES) {
            let base = positions.len() as u32;
            positions.extend(face.iter().map(|&[qx, qy, qz]| {
                // `*` associates to the left, so `a * x * y` is the spec's `(a * x) * y`.
                let mut s = a[0] * qx * qy;
                s += a[1] * qy * qz;
                s += a[2] * qz * qx;
                s += a[3] * qx * qx * qx;
                s += a[4] * qy * qy * qy;
                s += a[5] * qz * qz * qz;
                let rr = r * (1.0 + 0.25 * s);
                Vec3::new(
                    (cx + rr * qx) as f32,
                    (cy + rr * qy) as f32,
                    (cz + rr * qz) as f32,
                )
            }));
            let row = n as u32 + 1;
            for j in 0..n as u32 {
                for k in 0..n as u32 {
                    let v00 = base + j * row + k;
                    let (v01, v10) = (v00 + 1, v00 + row);
                    let v11 = v10 + 1;
                    indices.push([v00, v01, v11]);
                    indices.push([v00, v11, v10]);
                }
            }
        }
    }
    debug_assert_eq!(positions.len(), BLOBS_VERTEX_COUNT);
    debug_assert_eq!(indices.len(), BLOBS_TRIANGLE_COUNT);
    TriangleMesh::new(positions, indices)
        .expect("the blobs mesh is finite and its indices are in range")
}

/// The unit directions `q` of the grid points of the six cube faces (+X, -X, +Y, -Y, +Z, -Z), row `j`
/// then column `k`. They do not depend on the blob, so they are computed once and shared by all 96 blobs;
/// each is computed exactly as the spec writes it.
fn face_directions() -> Vec<[f64; 3]> {
    let n = FACE_GRID as f64;
    let mut dirs = Vec::with_capacity(6 * FACE_VERTICES);
    for f in 0..6 {
        for j in 0..=FACE_GRID {
            for k in 0..=FACE_GRID {
                let a = -1.0 + (2 * k) as f64 / n;
                let b = -1.0 + (2 * j) as f64 / n;
                let (px, py, pz) = match f {
                    0 => (1.0, a, b),
                    1 => (-1.0, b, a),
                    2 => (b, 1.0, a),
                    3 => (a, -1.0, b),
                    4 => (a, b, 1.0),
                    _ => (b, a, -1.0),
                };
                let l = ((px * px + py * py) + pz * pz).sqrt();
                dirs.push([px / l, py / l, pz / l]);
            }
        }
    }
    dirs
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_match_the_spec() {
        assert_eq!(BLOBS_VERTEX_COUNT, 627_268);
        assert_eq!(BLOBS_TRIANGLE_COUNT, 1_179_650);
    }

    #[test]
    fn face_directions_are_unit_and_cover_the_cube() {
        let dirs = face_directions();
        assert_eq!(dirs.len(), 6 * FACE_VERTICES);
        for d in &dirs {
            let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
            assert!((len - 1.0).abs() < 1e-15);
        }
        // Face centres point along +X, -X, +Y, -Y, +Z, -Z.
        let centre = FACE_GRID / 2 * (FACE_GRID + 1) + FACE_GRID / 2;
        let axes = [
            [1.0, 0.0, 0.0],
            [-1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, -1.0, 0.0],
            [0.0, 0.0, 1.0],
            [0.0, 0.0, -1.0],
        ];
        for (f, axis) in axes.iter().enumerate() {
            assert_eq!(&dirs[f * FACE_VERTICES + centre], axis, "face {f}");
        }
    }
}
