//! A leaf's triangles against a run of `W` rays of a packet at once: the watertight test of `packet.rs`
//! with the roles swapped (one triangle broadcast to every lane, one ray per lane). The operations and
//! their order are the block test's, so each (ray, triangle) pair gets the single-ray answer bit for
//! bit; and each ray meets the triangles in the single-ray order (blocks in order, lanes in order, each
//! against the limit the ones before left, kept in a register), which keeps the nearest hit and, among
//! equals, the first, as the block test's choice does.
//!
//! Worth it only where a run holds several rays ([`DENSE_RUN`]): a run of one to three rays costs a full
//! vector test per triangle, where the single-ray block test covers four triangles per vector test.

use super::lanes::Simd;
use super::packet::{decide_sheared, BlockHits, TriPacket, AXES};
use super::ray_packet::{ray_lanes, RayPacket, PACKET_SIZE};
use crate::geometry::TriangleHit;

/// Runs with at least this many rays entering a leaf are tested together; the others ray by ray.
/// On crytek_sponza's camera rays a leaf is entered by about 6 rays per run of 8, on dragon's by 2.
pub(crate) const DENSE_RUN: u32 = 4;

/// The rays of `rays` (a mask) that lie in runs of `W` rays holding at least [`DENSE_RUN`] of them and
/// sharing one dominant axis.
#[inline(always)]
pub(crate) fn dense_rays<const W: usize>(packet: &RayPacket, rays: u64) -> u64 {
    packet
        .kz_lanes
        .iter()
        .fold(0, |dense, &k| dense | dense_runs::<W>(k & rays))
}

/// The runs of `W` bits of `bits` that hold at least [`DENSE_RUN`] set bits, by counting all runs at
/// once in the bits themselves: a loop over the runs compiles to 512-bit vector code in the AVX-512
/// entry point, and code using 512-bit registers runs at a lower clock on many Xeons.
#[inline(always)]
fn dense_runs<const W: usize>(bits: u64) -> u64 {
    const { assert!(W == 4 || W == 8) };
    // Pairs, then nibbles: each nibble holds its set bits (0 to 4).
    let pairs = bits - ((bits >> 1) & 0x5555_5555_5555_5555);
    let nibbles = (pairs & 0x3333_3333_3333_3333) + ((pairs >> 2) & 0x3333_3333_3333_3333);
    let (counts, high, ones) = if W == 8 {
        // Bytes: 0 to 8, so adding 128 - DENSE_RUN sets the top bit exactly when >= DENSE_RUN.
        let bytes = (nibbles + (nibbles >> 4)) & 0x0f0f_0f0f_0f0f_0f0f;
        let add = (0x80 - DENSE_RUN as u64) * 0x0101_0101_0101_0101;
        (bytes + add, 0x8080_8080_8080_8080u64, 0xff)
    } else {
        let add = (0x8 - DENSE_RUN as u64) * 0x1111_1111_1111_1111;
        (nibbles + add, 0x8888_8888_8888_8888u64, 0xf)
    };
    // Each marked run's top bit, spread over its whole run, keeps the run's bits.
    let marks = (counts & high) >> (W - 1);
    bits & (marks * ones)
}

/// The closest hits of the rays of `rays` (entering the leaf, in dense runs: [`dense_rays`]) in
/// `blocks`: each hit ray's limit shrinks to its hit and `best` holds the hit. True when any did.
///
/// # Safety
/// The CPU must support `S`.
#[inline(always)]
pub(crate) unsafe fn closest_in_leaf<S: Simd<W>, const W: usize, const P: usize>(
    blocks: &[TriPacket<P>],
    packet: &mut RayPacket,
    rays: u64,
    best: &mut [Option<(TriangleHit, u32)>; PACKET_SIZE],
) -> bool {
    let mut shrank = false;
    for (kz, first, lanes) in Runs::<W>::new(packet, rays) {
        let run = Run::<S, W>::new(packet, first, kz);
        let (mut t_max, mut u, mut v) = (run.t_max, S::splat(0.0), S::splat(0.0));
        let (mut found, mut prim) = (0u32, [0u32; W]);
        for block in blocks {
            for lane in 0..block.len() {
                let hits = run.test(block, lane, t_max);
                let m = hits.mask & lanes;
                if m == 0 {
                    continue;
                }
                // The products `BlockHits::nearest` forms for a block's nearest hit.
                t_max = S::select(m, hits.t, t_max);
                u = S::select(m, S::mul(hits.v, hits.inv_det), u);
                v = S::select(m, S::mul(hits.w, hits.inv_det), v);
                found |= m;
                let mut rest = m;
                while rest != 0 {
                    prim[rest.trailing_zeros() as usize] = block.prims[lane];
                    rest &= rest - 1;
                }
            }
        }
        if found == 0 {
            continue;
        }
        shrank = true;
        let (t, u, v) = (S::store(t_max), S::store(u), S::store(v));
        let mut rest = found;
        while rest != 0 {
            let l = rest.trailing_zeros() as usize;
            rest &= rest - 1;
            packet.t_max[first + l] = t[l];
            let hit = TriangleHit {
                t: t[l],
                u: u[l],
                v: v[l],
            };
            best[first + l] = Some((hit, prim[l]));
        }
    }
    shrank
}

/// The rays of `rays` (entering the leaf, in dense runs) that hit a triangle of `blocks` strictly
/// between their limits.
///
/// # Safety
/// The CPU must support `S`.
#[inline(always)]
pub(crate) unsafe fn any_in_leaf<S: Simd<W>, const W: usize, const P: usize>(
    blocks: &[TriPacket<P>],
    packet: &RayPacket,
    rays: u64,
) -> u64 {
    let mut hit = 0u64;
    for (kz, first, lanes) in Runs::<W>::new(packet, rays) {
        let run = Run::<S, W>::new(packet, first, kz);
        let mut open = lanes;
        'blocks: for block in blocks {
            for lane in 0..block.len() {
                open &= !run.test(block, lane, run.t_max).mask;
                if open == 0 {
                    break 'blocks;
                }
            }
        }
        hit |= ((lanes & !open) as u64) << first;
    }
    hit
}

/// The rays of `rays` among the `W` from `first`, as a mask of the run's lanes.
#[inline(always)]
fn run_lanes<const W: usize>(rays: u64, first: usize) -> u32 {
    const { assert!(PACKET_SIZE.is_multiple_of(W) && W <= 32) };
    ((rays >> first) & ((1u64 << W) - 1)) as u32
}

/// The runs of `W` rays that hold rays of a mask, per dominant axis: `(kz, first, lanes)`, with `lanes`
/// the mask of the run's rays of axis `kz`. An iterator rather than a helper taking a closure: a
/// closure would not inherit the entry point's CPU features.
struct Runs<const W: usize> {
    rays: [u64; 3],
    kz: usize,
    first: usize,
}

impl<const W: usize> Runs<W> {
    #[inline(always)]
    fn new(packet: &RayPacket, rays: u64) -> Self {
        Self {
            rays: packet.kz_lanes.map(|k| k & rays),
            kz: 0,
            first: 0,
        }
    }
}

impl<const W: usize> Iterator for Runs<W> {
    type Item = (usize, usize, u32);

    #[inline(always)]
    fn next(&mut self) -> Option<Self::Item> {
        while self.kz < 3 {
            if self.first >= PACKET_SIZE {
                (self.kz, self.first) = (self.kz + 1, 0);
                continue;
            }
            let (first, lanes) = (self.first, run_lanes::<W>(self.rays[self.kz], self.first));
            self.first += W;
            if lanes != 0 {
                return Some((self.kz, first, lanes));
            }
        }
        None
    }
}

/// The constants of the `W` rays of a packet from `first`, all of dominant axis `kz`: the origin in
/// the axis order (kx, ky, kz), the shear, the limits.
struct Run<S: Simd<W>, const W: usize> {
    axes: [usize; 3],
    origin: [S::F; 3],
    shear: [S::F; 3],
    t_min: S::F,
    t_max: S::F,
}

impl<S: Simd<W>, const W: usize> Run<S, W> {
    /// # Safety
    /// The CPU must support `S`; `first + W <= PACKET_SIZE`.
    #[inline(always)]
    unsafe fn new(packet: &RayPacket, first: usize, kz: usize) -> Self {
        let axes = AXES[kz];
        // SAFETY: `first + W <= PACKET_SIZE` (the runs start at multiples of `W`).
        let lanes = |a: &[f32; PACKET_SIZE]| unsafe { ray_lanes::<S, W>(a, first) };
        Self {
            axes,
            origin: axes.map(|axis| lanes(&packet.origin[axis])),
            shear: [0, 1, 2].map(|k| lanes(&packet.shear[k])),
            t_min: lanes(&packet.t_min),
            t_max: lanes(&packet.t_max),
        }
    }

    /// The triangle in `lane` of `block` against the run's rays below `t_max`: the block test's shear
    /// (the corners relative to the origin, then sheared), then its decision.
    ///
    /// # Safety
    /// The CPU must support `S`.
    #[inline(always)]
    unsafe fn test<const P: usize>(
        &self,
        block: &TriPacket<P>,
        lane: usize,
        t_max: S::F,
    ) -> BlockHits<S::F> {
        let [a, b, c] = &block.corners;
        let corners = [
            self.shear_corner::<P>(a, lane),
            self.shear_corner::<P>(b, lane),
            self.shear_corner::<P>(c, lane),
        ];
        decide_sheared::<S, W>(&corners, self.shear[2], self.t_min, t_max)
    }

    /// One corner (`corner[axis][lane]` of a block) relative to each ray's origin, then sheared, as
    /// the block test's `shear`. A method, not a closure, so that it inlines with the CPU features.
    ///
    /// # Safety
    /// The CPU must support `S`.
    #[inline(always)]
    unsafe fn shear_corner<const P: usize>(
        &self,
        corner: &[[f32; P]; 3],
        lane: usize,
    ) -> [S::F; 3] {
        let [kx, ky, kz] = self.axes;
        let z = S::sub(S::splat(corner[kz][lane]), self.origin[2]);
        [
            S::sub(
                S::sub(S::splat(corner[kx][lane]), self.origin[0]),
                S::mul(self.shear[0], z),
            ),
            S::sub(
                S::sub(S::splat(corner[ky][lane]), self.origin[1]),
                S::mul(self.shear[1], z),
            ),
            z,
        ]
    }
}

#[cfg(test)]
mod tests {
    use glam::Vec3;

    use super::super::lanes::Scalar;
    #[cfg(target_arch = "x86_64")]
    use super::super::lanes_x86::SsePair;
    use super::*;
    use crate::geometry::{intersect_triangle, WatertightRay};
    use crate::test_rng::TestRng;
    use crate::{Aabb, Ray};

    /// Triangles on an integer grid in front of a tile of rays through half-grid points (so that edge
    /// functions are often exactly zero, the `f64` path), some rays tilted, one triangle degenerate; the tile's rays spread a
    /// little around `axis`, so some runs mix dominant axes when `axis` is diagonal.
    fn case(rng: &mut TestRng, axis: Vec3) -> (Vec<TriPacket<4>>, Vec<Ray>) {
        let grid = |rng: &mut TestRng| (rng.signed() * 3.0).round();
        let tris: Vec<(u32, [Vec3; 3])> = (0..10)
            .map(|i| {
                let mut corner = || Vec3::new(grid(rng), grid(rng), grid(rng)) + axis * 8.0;
                let tri = [corner(), corner(), corner()];
                (i, if i == 3 { [tri[0]; 3] } else { tri })
            })
            .collect();
        let blocks = tris.chunks(4).map(TriPacket::<4>::pack).collect();
        let tilt = if rng.next_u64().is_multiple_of(2) {
            0.0
        } else {
            0.02
        };
        let rays = (0..PACKET_SIZE)
            .map(|i| {
                let origin = Vec3::new(grid(rng), grid(rng), grid(rng)) * 0.5 - axis * 2.0;
                let spread = Vec3::new(rng.signed(), rng.signed(), rng.signed()) * tilt;
                let t_max = if i % 5 == 0 { 9.0 } else { f32::INFINITY };
                Ray::with_range(origin, axis + spread, 0.0, t_max)
            })
            .collect();
        (blocks, rays)
    }

    /// The reference: each ray against the triangles in block and lane order with the scalar test,
    /// keeping the first of the nearest.
    fn expected(blocks: &[TriPacket<4>], ray: &Ray) -> Option<(f32, f32, f32, u32)> {
        let w = WatertightRay::new(ray);
        let mut best = None;
        let mut t_max = ray.t_max;
        for block in blocks {
            for lane in 0..block.len() {
                if let Some(h) = intersect_triangle(&w, &block.corners_of(lane), ray.t_min, t_max) {
                    t_max = h.t;
                    best = Some((h.t, h.u, h.v, block.prims[lane]));
                }
            }
        }
        best
    }

    unsafe fn runs_match_the_scalar_test<S: Simd<8>>() -> (u32, u32) {
        let mut rng = TestRng(5);
        let (mut tested, mut hits) = (0, 0);
        for i in 0..300 {
            let axis = [Vec3::Z, Vec3::X, -Vec3::Y, Vec3::new(1.0, 1.0, 0.02)][i % 4];
            let (blocks, rays) = case(&mut rng, axis);
            let mut packet = RayPacket::empty();
            let scene = Aabb::new(Vec3::splat(-100.0), Vec3::splat(100.0));
            if !packet.load(&rays, &scene) {
                continue;
            }
            let all = packet.lanes();
            let mut best = [None; PACKET_SIZE];
            closest_in_leaf::<S, 8, 4>(&blocks, &mut packet, all, &mut best);
            // The closest-hit test shrank the limits: the any-hit test gets the rays afresh.
            assert!(packet.load(&rays, &scene));
            let occluded = any_in_leaf::<S, 8, 4>(&blocks, &packet, all);
            for (r, ray) in rays.iter().enumerate() {
                let want = expected(&blocks, ray);
                let got = best[r].map(|(h, p): (TriangleHit, u32)| (h.t, h.u, h.v, p));
                let bits = |x: Option<(f32, f32, f32, u32)>| {
                    x.map(|(t, u, v, p)| (t.to_bits(), u.to_bits(), v.to_bits(), p))
                };
                assert_eq!(bits(got), bits(want), "ray {r} of case {i}: {ray:?}");
                assert_eq!(
                    occluded & (1 << r) != 0,
                    want.is_some(),
                    "ray {r} of case {i}"
                );
                hits += want.is_some() as u32;
            }
            tested += 1;
        }
        (tested, hits)
    }

    #[test]
    fn runs_of_rays_equal_the_scalar_test_bit_for_bit() {
        // SAFETY: the scalar lanes run anywhere; SSE is part of the x86-64 baseline.
        let (tested, hits) = unsafe { runs_match_the_scalar_test::<Scalar>() };
        assert!(tested > 100 && hits > 1000, "{tested} packets, {hits} hits");
        #[cfg(target_arch = "x86_64")]
        unsafe {
            runs_match_the_scalar_test::<SsePair>();
            if crate::wide::SimdPath::Avx2.is_available() {
                runs_match_the_scalar_test::<super::super::lanes_x86::Avx8>();
            }
            if crate::wide::SimdPath::Avx512.is_available() {
                runs_match_the_scalar_test::<super::super::lanes_x86::Avx512x8>();
            }
        }
    }

    fn dense_runs_by_counting<const W: usize>(bits: u64) -> u64 {
        (0..PACKET_SIZE).step_by(W).fold(0, |dense, first| {
            let run = run_lanes::<W>(bits, first);
            if run.count_ones() >= DENSE_RUN {
                dense | (run as u64) << first
            } else {
                dense
            }
        })
    }

    #[test]
    fn dense_runs_are_the_runs_with_enough_rays() {
        let mut rng = TestRng(11);
        let mut cases = vec![0, u64::MAX, 0x0f0f_0f0f_0f0f_0f0f, 0x0707_0707_0707_0707];
        // Sparse, mixed and dense masks.
        cases.extend((0..3000).map(|i| {
            let (a, b) = (rng.next_u64(), rng.next_u64());
            [a & b, a, a | b][i % 3]
        }));
        for bits in cases {
            assert_eq!(
                dense_runs::<8>(bits),
                dense_runs_by_counting::<8>(bits),
                "{bits:#x}"
            );
            assert_eq!(
                dense_runs::<4>(bits),
                dense_runs_by_counting::<4>(bits),
                "{bits:#x}"
            );
        }
    }
}
