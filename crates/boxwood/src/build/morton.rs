//! Morton codes of centroids, normalised to the centroid bounds.
//!
//! Each axis is quantised to `bits` bits over the centroids' own bounds, then the bits are interleaved
//! (x in the highest position of each triple, then y, then z). An axis with zero extent (all centroids share
//! that coordinate) maps to 0, so all-equal centroids give all-zero codes; ties between equal codes are
//! the sorter's business (it keeps index order). The arithmetic is done in `f64`, so even extents near
//! `f32::MAX` neither overflow nor lose the order of distinct coordinates more than the quantisation does.
//!
//! Public so that other front ends (a GPU builder, say) can reproduce the exact codes.
//!
//! ```
//! use boxwood::build::morton::{centroid_bounds, morton30};
//! use boxwood::Vec3;
//! let pts = [Vec3::ZERO, Vec3::new(1.0, 0.0, 0.0), Vec3::ONE];
//! // (1, 0, 0) is in the last x cell, so every x bit is set; the far corner sets every bit.
//! assert_eq!(morton30(&pts, &centroid_bounds(&pts)), vec![0, 0x2492_4924, (1 << 30) - 1]);
//! ```

use glam::Vec3;

use super::radix_sort;
use crate::Aabb;

/// Spreads the low 10 bits of `v` so that two zero bits follow each: `b9 0 0 b8 0 0 ... b0`.
#[inline]
pub fn expand_bits_10(v: u32) -> u32 {
    let mut x = v & 0x3ff;
    x = (x | (x << 16)) & 0x0300_00ff;
    x = (x | (x << 8)) & 0x0300_f00f;
    x = (x | (x << 4)) & 0x030c_30c3;
    x = (x | (x << 2)) & 0x0924_9249;
    x
}

/// Spreads the low 21 bits of `v` so that two zero bits follow each.
#[inline]
pub fn expand_bits_21(v: u64) -> u64 {
    let mut x = v & 0x1f_ffff;
    x = (x | (x << 32)) & 0x001f_0000_0000_ffff;
    x = (x | (x << 16)) & 0x001f_0000_ff00_00ff;
    x = (x | (x << 8)) & 0x100f_00f0_0f00_f00f;
    x = (x | (x << 4)) & 0x10c3_0c30_c30c_30c3;
    x = (x | (x << 2)) & 0x1249_2492_4924_9249;
    x
}

/// Maps points of `bounds` to integer grid cells `0 .. 2^bits` per axis.
#[derive(Clone, Copy, Debug)]
struct Quantizer {
    min: [f64; 3],
    scale: [f64; 3],
    top: f64,
}

impl Quantizer {
    /// `bounds` must be non-empty and finite (the centroid bounds of a validated input).
    fn new(bounds: &Aabb, bits: u32) -> Self {
        let cells = (1u64 << bits) as f64;
        let mut min = [0.0; 3];
        let mut scale = [0.0; 3];
        for axis in 0..3 {
            min[axis] = bounds.min[axis] as f64;
            let extent = bounds.max[axis] as f64 - min[axis];
            // A flat axis maps every centroid to cell 0.
            scale[axis] = if extent > 0.0 { cells / extent } else { 0.0 };
        }
        Self {
            min,
            scale,
            top: cells - 1.0,
        }
    }

    #[inline]
    fn cell(&self, p: Vec3) -> [u64; 3] {
        let q = |axis: usize| {
            // Truncated, then clamped into the grid (the maximum lands on 2^bits exactly), in integers:
            // the same cell as clamping the float first, in fewer instructions.
            let cell = ((p[axis] as f64 - self.min[axis]) * self.scale[axis]) as i64;
            cell.clamp(0, self.top as i64) as u64
        };
        [q(0), q(1), q(2)]
    }
}

/// The 63-bit code of a cell of the 21-bit grid.
#[inline(always)]
fn interleave21([x, y, z]: [u64; 3]) -> u64 {
    (expand_bits_21(x) << 2) | (expand_bits_21(y) << 1) | expand_bits_21(z)
}

/// Bounds of the centroids (empty for no centroids).
pub fn centroid_bounds(centroids: &[Vec3]) -> Aabb {
    // In parallel chunks: min and max are exact, so the order of the unions does not matter.
    crate::parallel::map_chunks(centroids, 1 << 15, |chunk| {
        let mut b = Aabb::EMPTY;
        for &c in chunk {
            b.grow(c);
        }
        b
    })
    .iter()
    .fold(Aabb::EMPTY, |a, b| a.union(b))
}

/// 30-bit codes (10 bits per axis) of `centroids` within `bounds` (finite; points outside are clamped
/// to it).
pub fn morton30(centroids: &[Vec3], bounds: &Aabb) -> Vec<u32> {
    let q = Quantizer::new(bounds, 10);
    centroids
        .iter()
        .map(|&c| {
            let [x, y, z] = q.cell(c);
            (expand_bits_10(x as u32) << 2)
                | (expand_bits_10(y as u32) << 1)
                | expand_bits_10(z as u32)
        })
        .collect()
}

/// 63-bit codes (21 bits per axis) of `centroids` within `bounds` (finite; points outside are clamped
/// to it). The top bit is always 0.
pub fn morton63(centroids: &[Vec3], bounds: &Aabb) -> Vec<u64> {
    let mut codes = bytemuck::zeroed_vec(centroids.len());
    morton63_into(&mut codes, |i| centroids[i], bounds);
    codes
}

/// [`morton63`] of `centroid(i)` into `codes[i]`, for every `i` (in parallel with the `parallel`
/// feature): callers that derive centroids on the fly need no array of them. Returns the bits that
/// differ between codes (what [`super::radix_sort::varying_bits`] gives), found on the way.
pub(crate) fn morton63_into(
    codes: &mut [u64],
    centroid: impl Fn(usize) -> Vec3 + Sync,
    bounds: &Aabb,
) -> u64 {
    const CHUNK: usize = 1 << 14;
    let q = Quantizer::new(bounds, 21);
    #[cfg(target_arch = "x86_64")]
    let simd =
        std::arch::is_x86_feature_detected!("avx") && std::arch::is_x86_feature_detected!("bmi2");
    let per_chunk = crate::parallel::map_chunks_mut(codes, CHUNK, |c, chunk| {
        let centroid_of = |k: usize| centroid(c * CHUNK + k);
        #[cfg(target_arch = "x86_64")]
        if simd {
            // SAFETY: the CPU has AVX and BMI2 (checked above).
            unsafe { avx_bmi2::fill(chunk, centroid_of, &q) };
            return radix_sort::set_and_all_bits(chunk);
        }
        for (k, code) in chunk.iter_mut().enumerate() {
            *code = interleave21(q.cell(centroid_of(k)));
        }
        radix_sort::set_and_all_bits(chunk)
    });
    radix_sort::varying_of(&per_chunk)
}

/// The same codes in fewer instructions: the three axes quantised at once in `f64` lanes, and
/// interleaved by one bit-deposit instruction per axis instead of five shift-and-mask steps.
#[cfg(target_arch = "x86_64")]
mod avx_bmi2 {
    use std::arch::x86_64::*;

    use super::Quantizer;
    use glam::Vec3;

    /// Bit 0 of every triple: where [`super::expand_bits_21`] puts the 21 bits.
    const Z_BITS: u64 = 0x1249_2492_4924_9249;

    /// `codes[k]` is the code of `centroid(k)`, as [`Quantizer::cell`] and [`super::interleave21`]
    /// give it.
    #[target_feature(enable = "avx,bmi2")]
    pub(super) fn fill(codes: &mut [u64], centroid: impl Fn(usize) -> Vec3, q: &Quantizer) {
        let min = _mm256_set_pd(0.0, q.min[2], q.min[1], q.min[0]);
        let scale = _mm256_set_pd(0.0, q.scale[2], q.scale[1], q.scale[0]);
        let top = _mm256_set1_pd(q.top);
        for (k, code) in codes.iter_mut().enumerate() {
            let c = centroid(k);
            let p = _mm256_cvtps_pd(_mm_set_ps(0.0, c.z, c.y, c.x));
            let v = _mm256_mul_pd(_mm256_sub_pd(p, min), scale);
            // Clamped into the grid, then truncated: the scalar path's cell (a NaN lane takes the
            // second operand of the max, 0, where the scalar conversion also gives 0).
            let v = _mm256_min_pd(_mm256_max_pd(v, _mm256_setzero_pd()), top);
            let cell = _mm256_cvttpd_epi32(v);
            let [x, y, z] = [
                _mm_extract_epi32::<0>(cell),
                _mm_extract_epi32::<1>(cell),
                _mm_extract_epi32::<2>(cell),
            ]
            .map(|a| a as u64);
            *code = _pdep_u64(x, Z_BITS << 2) | _pdep_u64(y, Z_BITS << 1) | _pdep_u64(z, Z_BITS);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Interleaving bit by bit, the obvious way.
    fn interleave_slow(cell: [u64; 3], bits: u32) -> u64 {
        let mut code = 0;
        for b in (0..bits).rev() {
            for c in cell {
                code = (code << 1) | ((c >> b) & 1);
            }
        }
        code
    }

    #[test]
    fn expansion_matches_bit_by_bit_interleaving() {
        for v in [
            0u64, 1, 2, 3, 0x155, 0x2aa, 0x3ff, 0x1f_ffff, 0x12_3456, 0x0a_bcde,
        ] {
            assert_eq!(
                expand_bits_10(v as u32) as u64,
                interleave_slow([v & 0x3ff, 0, 0], 10) >> 2
            );
            assert_eq!(expand_bits_21(v), interleave_slow([v, 0, 0], 21) >> 2);
        }
        assert_eq!(expand_bits_10(0x3ff), 0x0924_9249);
        assert_eq!(expand_bits_21(0x1f_ffff), 0x1249_2492_4924_9249);
    }

    #[test]
    fn known_codes() {
        let bounds = Aabb::new(Vec3::ZERO, Vec3::splat(1024.0));
        let pts = [
            Vec3::ZERO,
            Vec3::new(1024.0, 0.0, 0.0),
            Vec3::new(0.0, 1024.0, 0.0),
            Vec3::new(0.0, 0.0, 1024.0),
            Vec3::splat(1024.0),
            Vec3::new(1.0, 2.0, 3.0),
            Vec3::new(5.0, 0.0, 0.0),
        ];
        let codes = morton30(&pts, &bounds);
        assert_eq!(codes[0], 0);
        assert_eq!(codes[1], 0x2492_4924); // x bits in every third position from the top
        assert_eq!(codes[2], 0x1249_2492);
        assert_eq!(codes[3], 0x0924_9249);
        assert_eq!(codes[4], (1 << 30) - 1);
        // x = 1, y = 2, z = 3: z contributes bits 0 and 3, y bit 4, x bit 2.
        assert_eq!(codes[5], 0b1_1101);
        assert_eq!(codes[6], 0b100_000_100);
        let c63 = morton63(&pts, &bounds);
        assert_eq!(c63[4], (1 << 63) - 1);
        for (p, &code) in pts.iter().zip(&c63) {
            let cell = Quantizer::new(&bounds, 21).cell(*p);
            assert_eq!(code, interleave_slow(cell, 21));
        }
    }

    #[test]
    fn flat_and_equal_centroids() {
        let same = vec![Vec3::new(3.0, -2.0, 7.0); 5];
        let b = centroid_bounds(&same);
        assert!(morton63(&same, &b).iter().all(|&c| c == 0));
        assert!(morton30(&same, &b).iter().all(|&c| c == 0));
        // Flat in y: only x and z bits are set.
        let flat = [Vec3::new(0.0, 5.0, 0.0), Vec3::new(1.0, 5.0, 1.0)];
        let b = centroid_bounds(&flat);
        let y_bits = expand_bits_21(0x1f_ffff) << 1;
        assert!(morton63(&flat, &b).iter().all(|&c| c & y_bits == 0));
        assert_eq!(morton63(&flat, &b)[1], ((1 << 63) - 1) & !y_bits);
    }

    #[test]
    fn simd_codes_match_the_portable_ones() {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx") && std::arch::is_x86_feature_detected!("bmi2")
        {
            let mut rng = crate::test_rng::TestRng(5);
            let bounds = Aabb::new(Vec3::new(-3.0, 0.0, 1e-3), Vec3::new(5.0, 1e6, 1e-3));
            // Inside, outside, on the faces, flat axis, and non-finite points.
            let mut points: Vec<Vec3> = (0..5000).map(|_| rng.vec3() * 2e6 - 1e6).collect();
            points.extend((0..5000).map(|_| bounds.min + rng.vec3() * (bounds.max - bounds.min)));
            points.extend([
                bounds.min,
                bounds.max,
                Vec3::NAN,
                Vec3::INFINITY,
                Vec3::NEG_INFINITY,
            ]);
            for bounds in [
                bounds,
                Aabb::new(Vec3::splat(-f32::MAX), Vec3::splat(f32::MAX)),
            ] {
                let q = Quantizer::new(&bounds, 21);
                let mut codes = vec![0; points.len()];
                // SAFETY: checked above.
                unsafe { avx_bmi2::fill(&mut codes, |k| points[k], &q) };
                for (p, code) in points.iter().zip(codes) {
                    assert_eq!(code, interleave21(q.cell(*p)), "{p}");
                }
            }
        }
    }

    #[test]
    fn huge_extents_do_not_overflow() {
        let pts = [Vec3::splat(-f32::MAX), Vec3::ZERO, Vec3::splat(f32::MAX)];
        let codes = morton63(&pts, &centroid_bounds(&pts));
        assert_eq!(codes[0], 0);
        assert_eq!(codes[2], (1 << 63) - 1);
        assert!(codes[0] < codes[1] && codes[1] < codes[2]);
    }
}
