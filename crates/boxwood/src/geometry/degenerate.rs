//! Degenerate triangles: those whose edges' cross product is zero in `f64`. The test is answered in
//! `f32` wherever the `f32` cross product proves it nonzero (a refit or a collapse asks it of every
//! triangle), and in `f64` only where it cannot.
//!
//! The proof, per component of the cross product (`p - q`, with `p` and `q` products of edges, so
//! `|p| + |q| = max(|p + q|, |p - q|)`): the `f32` edges, products, sum and difference each round once
//! (relative error at most `u = 2^-24`; a product that underflows is off by at most `2^-150`), so the
//! exact component is within `3.001 u (|p| + |q|) + 2^-149` of the `f32` one. In `f64` (edges and
//! products rounded to `2^-53`, no underflow for `f32` inputs) the component is zero only if its two
//! products round to the same double, which needs the exact component to be within
//! `3.001 * 2^-53 (|p| + |q|)`. A component whose `|p - q|` in `f32` exceeds `2^-20 |p + q| + 2^-99`
//! (`16 u`: room for the bound's own rounding) is therefore nonzero in `f64` too: where `p` and `q`
//! have the same sign, `|p + q|` is their magnitude; where not, `|p - q|` is, and it exceeds `2^-99`,
//! far above the error. Overflow and NaN make the comparison false, which sends the triangle to `f64`.

use glam::{Vec3, Vec3A, Vec3Swizzles};

/// The relative margin of the proof (`16 u`): a power of two, so multiplying by it is exact.
const RELATIVE: f32 = 1.0 / (1 << 20) as f32;

/// The absolute margin of the proof: above every underflow error, and a normal `f32`.
const ABSOLUTE: f32 = 1.0 / (1u128 << 99) as f32;

/// True when the triangle has no area at `f64` precision (repeated or collinear vertices). Such triangles
/// stay in a mesh, keep their index and are never hit.
#[inline]
pub fn is_degenerate(tri: [Vec3; 3]) -> bool {
    // Indexed: `tri.map` would build the array through memory.
    is_degenerate_a([0, 1, 2].map(|k| Vec3A::from(tri[k])))
}

/// [`is_degenerate`] of corners already in vector registers.
#[inline(always)]
pub(crate) fn is_degenerate_a(tri: [Vec3A; 3]) -> bool {
    !cross_proven_nonzero(tri) && cross_is_zero_in_f64(tri.map(Vec3::from))
}

/// Whether the `f32` cross product of the edges proves the `f64` one nonzero (see the module).
#[inline(always)]
fn cross_proven_nonzero([v0, v1, v2]: [Vec3A; 3]) -> bool {
    let (e1, e2) = (v1 - v0, v2 - v0);
    let p = e1.yzx() * e2.zxy();
    let q = e1.zxy() * e2.yzx();
    let bound = (p + q).abs() * RELATIVE + Vec3A::splat(ABSOLUTE);
    (p - q).abs().cmpgt(bound).any()
}

/// The definition: the cross product of the edges from the first corner, in `f64`, is zero.
#[inline(never)]
fn cross_is_zero_in_f64([v0, v1, v2]: [Vec3; 3]) -> bool {
    let e1 = v1.as_dvec3() - v0.as_dvec3();
    let e2 = v2.as_dvec3() - v0.as_dvec3();
    e1.cross(e2) == glam::DVec3::ZERO
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_rng::TestRng;

    /// Nearly collinear, tiny, huge and subnormal triangles, exactly flat ones on a grid, and ones with
    /// a repeated corner: the proof never claims a flat triangle, and the answer is the definition's.
    #[test]
    fn equals_the_f64_definition() {
        let mut pick = TestRng(7);
        let mut below = |n: usize| (pick.next_u64() % n as u64) as usize;
        let mut rng = TestRng(8);
        let scales = [
            1e-42, 1e-38, 1e-30, 1e-20, 1e-3, 1.0, 1e3, 1e17, 1e19, 1e30, 3e38,
        ];
        let (mut proven, mut flat) = (0, 0);
        for _ in 0..1_000_000 {
            let scale = scales[below(scales.len())];
            let tri = match below(4) {
                0 => {
                    // On a line through grid points: flat in exact arithmetic.
                    let grid = |rng: &mut TestRng| (rng.vec3() * 64.0).round();
                    let (a, d) = (grid(&mut rng), grid(&mut rng));
                    [a, a + d, a + d * (below(7) as f32 - 3.0)].map(|v| v * scale)
                }
                1 => {
                    let a = rng.vec3() * scale;
                    [a, a, rng.vec3() * scale]
                }
                _ => {
                    let (a, d) = (rng.vec3() * scale, rng.vec3() * scale);
                    // Along the edge, off it by a random, often tiny, amount.
                    let off = [0.0, 1e-9, 1e-7, 1e-5, 1e-2][below(5)];
                    [
                        a,
                        a + d,
                        a + d * rng.signed() * 2.0 + rng.vec3() * scale * off,
                    ]
                }
            };
            let tri = tri.map(|v| v.clamp(Vec3::splat(-f32::MAX), Vec3::splat(f32::MAX)));
            let exact = cross_is_zero_in_f64(tri);
            if cross_proven_nonzero(tri.map(Vec3A::from)) {
                assert!(!exact, "proved a flat triangle nonzero: {tri:?}");
                proven += 1;
            }
            assert_eq!(is_degenerate(tri), exact, "{tri:?}");
            flat += exact as usize;
        }
        // Both answers are common, so the proof is tested near its edge.
        assert!(
            flat > 100_000 && proven > 50_000,
            "{flat} flat, {proven} proven"
        );
    }

    /// Ordinary triangles, of any size a mesh has, never need `f64`.
    #[test]
    fn ordinary_triangles_are_proven_in_f32() {
        let mut rng = TestRng(9);
        let mut slow = 0;
        for i in 0..100_000 {
            let scale = [1e-6, 1e-2, 1.0, 1e2, 1e6][i % 5];
            let a = rng.vec3() * 1e3 * scale;
            let tri = [a, a + rng.vec3() * scale, a + rng.vec3() * scale];
            slow += !cross_proven_nonzero(tri.map(Vec3A::from)) as usize;
        }
        assert!(slow < 10, "{slow} of 100000 went to f64");
    }
}
