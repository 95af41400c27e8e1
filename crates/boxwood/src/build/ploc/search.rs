//! Every cluster's nearest neighbour within `radius` positions: the cost of PLOC.
//!
//! The distance of two clusters is the surface area of their boxes' union. Clusters are searched eight
//! at a time, one lane each: their boxes stay in registers while the boxes `k` positions to the left
//! and to the right, `1 <= k <= radius`, are loaded as eight consecutive coordinates each (structure of
//! arrays; one instruction per coordinate with AVX2), and the running minima stay in registers too,
//! kept by selects instead of branches. The padding of [`Clusters`] stands in for the neighbours that
//! do not exist, so the loop has no bounds tests. Each pair is evaluated from both ends: twice the
//! arithmetic of the paper's scheme, which evaluates a pair once and offers it to both, but no
//! running minimum goes through memory, and that is what limited the scheme here. Chunks of clusters
//! run in parallel.
//!
//! Ties (equal areas) go to the lower position, so a cluster's nearest neighbour is the minimum of a
//! total order on its pairs and does not depend on the chunks: left-hand candidates are offered
//! farthest first and right-hand ones nearest first, each replacing the best so far only when
//! strictly nearer, and a left-hand best wins a tie with the right-hand one.

use super::clusters::{Clusters, PAD};
use super::CHUNK;
use crate::float::{max_num, min_num};
use crate::parallel;

/// Clusters searched at once, one per lane.
const LANES: usize = 8;

type Lanes<T> = [T; LANES];

/// `nearest[p]` for every cluster `p` (`nearest` has one entry per cluster, at least two clusters).
pub(super) fn nearest_neighbours(c: &Clusters, radius: usize, nearest: &mut [u32]) {
    assert!(c.len >= 2 && nearest.len() == c.len && radius + LANES <= PAD);
    let avx2 = has_avx2();
    parallel::for_each_chunk_mut(nearest, CHUNK, |k, out| {
        #[cfg(target_arch = "x86_64")]
        if avx2 {
            // SAFETY: the CPU has AVX2 (checked by `has_avx2`); the bounds are asserted above.
            return unsafe { x86::search_chunk(c, radius, k * CHUNK, out) };
        }
        let _ = avx2;
        search_chunk(c, radius, k * CHUNK, out)
    });
}

fn has_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// The nearest neighbours of clusters `first .. first + out.len()`: the reference, on any CPU.
fn search_chunk(c: &Clusters, radius: usize, first: usize, out: &mut [u32]) {
    for (b, out) in out.chunks_mut(LANES).enumerate() {
        let nearest = search_block(c, radius, first + b * LANES);
        out.copy_from_slice(&nearest[..out.len()]);
    }
}

/// The nearest neighbours of clusters `first .. first + LANES` (those past the last are padding and
/// give nothing of use).
#[inline(always)]
fn search_block(c: &Clusters, radius: usize, first: usize) -> Lanes<u32> {
    let slot = PAD + first;
    let own = load(c, slot);
    let position: Lanes<u32> = std::array::from_fn(|i| (first + i) as u32);
    let mut left = Nearest::default();
    let mut right = Nearest::default();
    for t in 1..=radius {
        let k = radius + 1 - t;
        let area = union_area(&own, &load(c, slot - k));
        left.offer(area, position.map(|p| p.wrapping_sub(k as u32)));
        let area = union_area(&own, &load(c, slot + t));
        right.offer(area, position.map(|p| p + t as u32));
    }
    std::array::from_fn(|i| {
        if right.area[i] < left.area[i] {
            right.index[i]
        } else {
            left.index[i]
        }
    })
}

/// The boxes in slots `slot .. slot + LANES`: min x, y, z, then max x, y, z.
#[inline(always)]
fn load(c: &Clusters, slot: usize) -> [Lanes<f32>; 6] {
    let lanes = |v: &[f32]| -> Lanes<f32> {
        *v[slot..]
            .first_chunk()
            .expect("padding follows the last cluster")
    };
    let ([lx, ly, lz], [hx, hy, hz]) = (&c.lo, &c.hi);
    [lx, ly, lz, hx, hy, hz].map(|v| lanes(v))
}

/// Surface area (half of it) of the union of `a` and `b`, lane by lane.
#[inline(always)]
fn union_area(a: &[Lanes<f32>; 6], b: &[Lanes<f32>; 6]) -> Lanes<f32> {
    std::array::from_fn(|i| {
        let ex = max_num(a[3][i], b[3][i]) - min_num(a[0][i], b[0][i]);
        let ey = max_num(a[4][i], b[4][i]) - min_num(a[1][i], b[1][i]);
        let ez = max_num(a[5][i], b[5][i]) - min_num(a[2][i], b[2][i]);
        ex * ey + ey * ez + ez * ex
    })
}

/// The nearest candidate so far of each lane.
struct Nearest {
    area: Lanes<f32>,
    index: Lanes<u32>,
}

impl Default for Nearest {
    fn default() -> Self {
        Nearest {
            area: [f32::INFINITY; LANES],
            index: [0; LANES],
        }
    }
}

impl Nearest {
    /// Takes the candidates strictly nearer than the best so far.
    #[inline(always)]
    fn offer(&mut self, area: Lanes<f32>, index: Lanes<u32>) {
        for i in 0..LANES {
            let nearer = area[i] < self.area[i];
            self.area[i] = if nearer { area[i] } else { self.area[i] };
            self.index[i] = if nearer { index[i] } else { self.index[i] };
        }
    }
}

/// [`search_chunk`] in AVX2 registers: the same operations lane by lane, so the same answers.
#[cfg(target_arch = "x86_64")]
mod x86 {
    use std::arch::x86_64::*;

    use super::{Clusters, Lanes, LANES, PAD};

    /// # Safety
    /// The CPU has AVX2; `c` has at least `first + out.len()` clusters and `radius + LANES <= PAD`,
    /// so every load stays within the padded box arrays.
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn search_chunk(c: &Clusters, radius: usize, first: usize, out: &mut [u32]) {
        for (b, out) in out.chunks_mut(LANES).enumerate() {
            let nearest = search_block(c, radius, first + b * LANES);
            out.copy_from_slice(&nearest[..out.len()]);
        }
    }

    /// The boxes in slots `slot .. slot + LANES`: min x, y, z, then max x, y, z.
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn load(c: &Clusters, slot: usize) -> [__m256; 6] {
        let ([lx, ly, lz], [hx, hy, hz]) = (&c.lo, &c.hi);
        debug_assert!(slot + LANES <= lx.len());
        let lanes = |v: &[f32]| _mm256_loadu_ps(v.as_ptr().add(slot));
        [lx, ly, lz, hx, hy, hz].map(|v| lanes(v))
    }

    /// Half the surface area of the union of `a` and `b`, lane by lane, as [`super::union_area`].
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn union_area(a: &[__m256; 6], b: &[__m256; 6]) -> __m256 {
        // `max_num(a, b)`/`min_num(a, b)` are `maxps`/`minps` with the operands in this order.
        let extent = |axis: usize| {
            _mm256_sub_ps(
                _mm256_max_ps(a[axis + 3], b[axis + 3]),
                _mm256_min_ps(a[axis], b[axis]),
            )
        };
        let (ex, ey, ez) = (extent(0), extent(1), extent(2));
        _mm256_add_ps(
            _mm256_add_ps(_mm256_mul_ps(ex, ey), _mm256_mul_ps(ey, ez)),
            _mm256_mul_ps(ez, ex),
        )
    }

    /// The best so far of each lane, replaced where `area` is strictly less.
    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn offer(best: &mut (__m256, __m256i), area: __m256, index: __m256i) {
        let nearer = _mm256_cmp_ps::<_CMP_LT_OQ>(area, best.0);
        best.0 = _mm256_blendv_ps(best.0, area, nearer);
        best.1 = _mm256_castps_si256(_mm256_blendv_ps(
            _mm256_castsi256_ps(best.1),
            _mm256_castsi256_ps(index),
            nearer,
        ));
    }

    #[inline]
    #[target_feature(enable = "avx2")]
    unsafe fn search_block(c: &Clusters, radius: usize, first: usize) -> Lanes<u32> {
        let slot = PAD + first;
        let own = load(c, slot);
        let position = _mm256_add_epi32(
            _mm256_set1_epi32(first as i32),
            _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7),
        );
        let none = (_mm256_set1_ps(f32::INFINITY), _mm256_setzero_si256());
        let (mut left, mut right) = (none, none);
        for t in 1..=radius {
            let k = radius + 1 - t;
            let area = union_area(&own, &load(c, slot - k));
            offer(
                &mut left,
                area,
                _mm256_sub_epi32(position, _mm256_set1_epi32(k as i32)),
            );
            let area = union_area(&own, &load(c, slot + t));
            offer(
                &mut right,
                area,
                _mm256_add_epi32(position, _mm256_set1_epi32(t as i32)),
            );
        }
        let right_wins = _mm256_cmp_ps::<_CMP_LT_OQ>(right.0, left.0);
        let nearest = _mm256_blendv_ps(
            _mm256_castsi256_ps(left.1),
            _mm256_castsi256_ps(right.1),
            right_wins,
        );
        let mut out = [0u32; LANES];
        _mm256_storeu_si256(out.as_mut_ptr().cast(), _mm256_castps_si256(nearest));
        out
    }
}

#[cfg(test)]
pub(super) mod tests {
    use super::*;
    use crate::build::BuildConfig;
    use crate::Aabb;
    use glam::Vec3;

    fn points(xs: &[f32]) -> Clusters {
        let boxes: Vec<Aabb> = xs
            .iter()
            .map(|&x| Aabb::new(Vec3::new(x, 0.0, 0.0), Vec3::new(x, 1.0, 1.0)))
            .collect();
        Clusters::from_boxes(&boxes)
    }

    /// The nearest neighbour by trying every candidate, the obvious way.
    pub(in super::super) fn nearest_slow(c: &Clusters, radius: usize) -> Vec<u32> {
        (0..c.len)
            .map(|i| {
                let candidates = i.saturating_sub(radius)..(i + radius + 1).min(c.len);
                let area =
                    |j: usize| Aabb::new(c.lo(i).min(c.lo(j)), c.hi(i).max(c.hi(j))).half_area();
                let mut best = None::<(f32, usize)>;
                for j in candidates.filter(|&j| j != i) {
                    if best.is_none_or(|(a, _)| area(j) < a) {
                        best = Some((area(j), j));
                    }
                }
                best.map_or(0, |b| b.1 as u32)
            })
            .collect()
    }

    #[test]
    fn search_matches_the_obvious_search_across_chunks() {
        let mut rng = crate::test_rng::TestRng(9);
        for n in [2usize, 3, 17, CHUNK + 5, 3 * CHUNK - 1] {
            // Few distinct values, so ties are common.
            let xs: Vec<f32> = (0..n).map(|_| (rng.next_u64() % 50) as f32).collect();
            let c = points(&xs);
            for radius in [1, 2, 16, 100, BuildConfig::MAX_PLOC_RADIUS as usize] {
                let mut fast = vec![0; n];
                nearest_neighbours(&c, radius, &mut fast);
                assert_eq!(fast, nearest_slow(&c, radius), "n {n} radius {radius}");
            }
        }
    }

    #[test]
    fn every_path_finds_the_same_neighbours() {
        let mut rng = crate::test_rng::TestRng(4);
        let boxes: Vec<Aabb> = (0..2 * CHUNK + 77)
            .map(|_| {
                let c = rng.vec3() * 10.0;
                Aabb::new(c, c + rng.vec3().abs())
            })
            .collect();
        let c = Clusters::from_boxes(&boxes);
        for radius in [1, 7, 16, 33] {
            let mut plain = vec![0; c.len];
            for (k, out) in plain.chunks_mut(CHUNK).enumerate() {
                search_chunk(&c, radius, k * CHUNK, out);
            }
            let mut dispatched = vec![0; c.len];
            nearest_neighbours(&c, radius, &mut dispatched);
            assert_eq!(plain, dispatched, "radius {radius}");
            assert_eq!(plain, nearest_slow(&c, radius), "radius {radius}");
        }
    }
}
