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
            // The maximum lands on 2^bits exactly: clamp it into the last cell.
            ((p[axis] as f64 - self.min[axis]) * self.scale[axis]).clamp(0.0, self.top) as u64
        };
        [q(0), q(1), q(2)]
    }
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
    let q = Quantizer::new(bounds, 21);
    let code = |c: &Vec3| {
        let [x, y, z] = q.cell(*c);
        (expand_bits_21(x) << 2) | (expand_bits_21(y) << 1) | expand_bits_21(z)
    };
    #[cfg(feature = "parallel")]
    {
        use rayon::prelude::*;
        centroids
            .par_iter()
            .with_min_len(1 << 14)
            .map(code)
            .collect()
    }
    #[cfg(not(feature = "parallel"))]
    {
        centroids.iter().map(code).collect()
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
    fn huge_extents_do_not_overflow() {
        let pts = [Vec3::splat(-f32::MAX), Vec3::ZERO, Vec3::splat(f32::MAX)];
        let codes = morton63(&pts, &centroid_bounds(&pts));
        assert_eq!(codes[0], 0);
        assert_eq!(codes[2], (1 << 63) - 1);
        assert!(codes[0] < codes[1] && codes[1] < codes[2]);
    }
}
