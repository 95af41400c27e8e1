//! Triangles packed `P` to a block in SoA order (Embree's Triangle4 idea), and the watertight test of
//! one ray against a whole block at once.

use glam::Vec3;

use super::lanes::Simd;
use crate::geometry::{is_degenerate, TriangleHit, WatertightRay};
use crate::Ray;

/// `P` triangles: `corners[corner][axis][lane]`, and each lane's triangle index in the mesh.
///
/// Unused lanes and degenerate triangles hold NaN corners, which the watertight test never hits, so the
/// test needs no lane mask. 160 bytes for `P = 4` (40 bytes a triangle when full).
///
/// ```
/// assert_eq!(std::mem::size_of::<boxwood::wide::TriPacket<4>>(), 160);
/// ```
#[repr(C, align(16))]
#[derive(Clone, Copy, Debug)]
pub struct TriPacket<const P: usize> {
    pub corners: [[[f32; P]; 3]; 3],
    /// The triangle of each lane; `u32::MAX` in unused lanes.
    pub prims: [u32; P],
}

/// The prim id of an unused lane.
pub(crate) const NO_PRIM: u32 = u32::MAX;

impl<const P: usize> TriPacket<P> {
    /// Packs up to `P` triangles (`(mesh index, corners)`); degenerate ones are stored as NaN.
    pub(crate) fn pack(tris: &[(u32, [Vec3; 3])]) -> Self {
        debug_assert!(tris.len() <= P);
        let mut packet = Self {
            corners: [[[f32::NAN; P]; 3]; 3],
            prims: [NO_PRIM; P],
        };
        for (lane, &(prim, tri)) in tris.iter().enumerate() {
            packet.prims[lane] = prim;
            packet.set_corners(lane, tri);
        }
        packet
    }

    /// Stores the corners of the triangle in `lane`, NaN if it is degenerate.
    #[inline]
    pub(crate) fn set_corners(&mut self, lane: usize, tri: [Vec3; 3]) {
        self.store_corners(
            lane,
            if is_degenerate(tri) {
                [Vec3::NAN; 3]
            } else {
                tri
            },
        );
    }

    /// Stores `tri` in `lane` as it is (NaN for a degenerate triangle, as the caller decided).
    #[inline]
    pub(crate) fn store_corners(&mut self, lane: usize, tri: [Vec3; 3]) {
        for (corner, v) in self.corners.iter_mut().zip(tri) {
            corner[0][lane] = v.x;
            corner[1][lane] = v.y;
            corner[2][lane] = v.z;
        }
    }

    /// The corners of the triangle in `lane` (NaN for a degenerate one, as packed).
    pub fn corners_of(&self, lane: usize) -> [Vec3; 3] {
        // `each_ref`: mapping the array itself copies it, with 512-bit moves in an AVX-512 entry point.
        self.corners
            .each_ref()
            .map(|c| Vec3::new(c[0][lane], c[1][lane], c[2][lane]))
    }

    /// The lanes in use.
    pub fn len(&self) -> usize {
        self.prims.iter().take_while(|&&p| p != NO_PRIM).count()
    }

    pub fn is_empty(&self) -> bool {
        self.prims[0] == NO_PRIM
    }
}

/// A ray's constants for the block test, broadcast to every lane, with the axes in the watertight
/// test's order (kx, ky, kz): the origin's components so ordered, and where each axis's row of a corner
/// lies (bytes from the corner's start).
pub(crate) struct PacketRay<F> {
    origin: [F; 3],
    rows: [usize; 3],
    sx: F,
    sy: F,
    sz: F,
}

/// Per dominant axis `kz`, the axes (kx, ky, kz) with kx = kz + 1 and ky = kz + 2 (mod 3).
pub(crate) const AXES: [[usize; 3]; 3] = [[1, 2, 0], [2, 0, 1], [0, 1, 2]];

impl<F: Copy> PacketRay<F> {
    /// # Safety
    /// The CPU must support `S`.
    #[inline(always)]
    pub unsafe fn new<S: Simd<P, F = F>, const P: usize>(ray: &WatertightRay) -> Self {
        Self::sheared::<S, P>(ray.origin, ray.kz, [ray.sx, ray.sy, ray.sz])
    }

    /// The constants of [`WatertightRay::new`], straight from `ray`: the same divisions of the same
    /// components, so the same values. The axes are chosen at run time, so one instance of the block
    /// test (and of the traversal around it) serves every ray: three, one per dominant axis, cost a
    /// third of a mispredicted branch per ray on the choice and split the branch history of the rest.
    ///
    /// # Safety
    /// The CPU must support `S`.
    #[inline(always)]
    pub unsafe fn for_ray<S: Simd<P, F = F>, const P: usize>(ray: &Ray) -> Self {
        let kz = ray.dominant_axis();
        let [kx, ky, _] = AXES[kz];
        let d = ray.direction.to_array();
        let dz = d[kz];
        Self::sheared::<S, P>(ray.origin, kz, [d[kx] / dz, d[ky] / dz, 1.0 / dz])
    }

    #[inline(always)]
    unsafe fn sheared<S: Simd<P, F = F>, const P: usize>(
        origin: Vec3,
        kz: usize,
        [sx, sy, sz]: [f32; 3],
    ) -> Self {
        let axes = AXES[kz];
        let origin = origin.to_array();
        Self {
            origin: axes.map(|axis| S::splat(origin[axis])),
            rows: axes.map(|axis| axis * std::mem::size_of::<[f32; P]>()),
            sx: S::splat(sx),
            sy: S::splat(sy),
            sz: S::splat(sz),
        }
    }
}

/// What the block test computed for every lane: the lanes hit and what a hit needs.
pub(crate) struct BlockHits<F> {
    pub mask: u32,
    pub t: F,
    pub v: F,
    pub w: F,
    pub inv_det: F,
}

impl<F: Copy> BlockHits<F> {
    /// The nearest hit lane (the first of equals, as testing the lanes in order would keep) and its hit.
    ///
    /// # Safety
    /// The CPU must support `S`.
    #[inline(always)]
    pub unsafe fn nearest<S: Simd<P, F = F>, const P: usize>(&self) -> (usize, TriangleHit) {
        let t = S::store(self.t);
        let mut best = self.mask.trailing_zeros() as usize;
        let mut rest = self.mask & (self.mask - 1);
        while rest != 0 {
            let lane = rest.trailing_zeros() as usize;
            if t[lane] < t[best] {
                best = lane;
            }
            rest &= rest - 1;
        }
        let (v, w, inv_det) = (S::store(self.v), S::store(self.w), S::store(self.inv_det));
        (
            best,
            TriangleHit {
                t: t[best],
                u: v[best] * inv_det[best],
                v: w[best] * inv_det[best],
            },
        )
    }
}

/// The watertight test (`geometry/triangle.rs`) on every lane of a block for `t` strictly inside
/// `(t_min, t_max)`, with the same operations in the same order, so each lane's answer is bit-for-bit
/// that of [`crate::geometry::intersect_triangle_along`]. Lanes whose edge functions round to zero are
/// redone in `f64`, one by one, as the scalar test does.
///
/// # Safety
/// The CPU must support `S`.
#[inline(always)]
pub(crate) unsafe fn test_block<S: Simd<P>, const P: usize>(
    packet: &TriPacket<P>,
    ray: &PacketRay<S::F>,
    t_min: S::F,
    t_max: S::F,
) -> BlockHits<S::F> {
    let corners = shear::<S, P>(packet, ray);
    decide_sheared::<S, P>(&corners, ray.sz, t_min, t_max)
}

/// The edge functions of sheared corners (redone in `f64` where one rounds to zero) and the hit
/// decision: the part of the watertight test after the shear, lane by lane, whatever a lane holds (a
/// triangle of a block, or a ray of a packet against one triangle: `packet_leaf.rs`).
///
/// # Safety
/// The CPU must support `S`.
#[inline(always)]
pub(crate) unsafe fn decide_sheared<S: Simd<P>, const P: usize>(
    corners: &[[S::F; 3]; 3],
    sz: S::F,
    t_min: S::F,
    t_max: S::F,
) -> BlockHits<S::F> {
    let zero = S::splat(0.0);
    let mut edges = edge_functions::<S, P>(corners);
    let exact = S::eq(edges[0], zero) | S::eq(edges[1], zero) | S::eq(edges[2], zero);
    if exact != 0 {
        edges = edges_in_f64::<S, P>(exact, corners, edges);
    }
    decide::<S, P>(corners, edges, sz, t_min, t_max)
}

/// The three corners relative to the origin and sheared, `[x, y, z]` per corner (the paper's names).
#[inline(always)]
unsafe fn shear<S: Simd<P>, const P: usize>(
    packet: &TriPacket<P>,
    ray: &PacketRay<S::F>,
) -> [[S::F; 3]; 3] {
    let corner = |c: usize| {
        let rel = |k: usize| {
            debug_assert!(ray.rows[k] < std::mem::size_of::<[[f32; P]; 3]>());
            // SAFETY: `rows` holds the offsets of rows 0 to 2 of a corner (`PacketRay::sheared`).
            let row = unsafe {
                &*(&packet.corners[c] as *const [[f32; P]; 3])
                    .cast::<u8>()
                    .add(ray.rows[k])
                    .cast::<[f32; P]>()
            };
            S::sub(S::load(row), ray.origin[k])
        };
        let z = rel(2);
        [
            S::sub(rel(0), S::mul(ray.sx, z)),
            S::sub(rel(1), S::mul(ray.sy, z)),
            z,
        ]
    };
    [corner(0), corner(1), corner(2)]
}

/// The edge functions `[u, v, w]` of the sheared corners.
#[inline(always)]
unsafe fn edge_functions<S: Simd<P>, const P: usize>(
    [[ax, ay, _], [bx, by, _], [cx, cy, _]]: &[[S::F; 3]; 3],
) -> [S::F; 3] {
    [
        S::sub(S::mul(*cx, *by), S::mul(*cy, *bx)),
        S::sub(S::mul(*ax, *cy), S::mul(*ay, *cx)),
        S::sub(S::mul(*bx, *ay), S::mul(*by, *ax)),
    ]
}

/// The hit decision from the edge functions, as the scalar test's tail.
#[inline(always)]
unsafe fn decide<S: Simd<P>, const P: usize>(
    [[_, _, az], [_, _, bz], [_, _, cz]]: &[[S::F; 3]; 3],
    [u, v, w]: [S::F; 3],
    sz: S::F,
    t_min: S::F,
    t_max: S::F,
) -> BlockHits<S::F> {
    let zero = S::splat(0.0);
    // The scalar test's "some edge function negative and some positive", as the sign of the smallest and
    // the largest. A lane with a NaN edge function may answer otherwise, but its `det` and `t` are NaN,
    // so it misses either way.
    let negative = S::lt(S::min(S::min(u, v), w), zero);
    let positive = S::lt(zero, S::max(S::max(u, v), w));
    let det = S::add(S::add(u, v), w);
    let t_scaled = S::add(
        S::add(S::mul(u, S::mul(sz, *az)), S::mul(v, S::mul(sz, *bz))),
        S::mul(w, S::mul(sz, *cz)),
    );
    let inv_det = S::div(S::splat(1.0), det);
    let t = S::mul(t_scaled, inv_det);
    // NaN fails both comparisons, as in the scalar test.
    let in_range = S::lt(t_min, t) & S::lt(t, t_max);
    BlockHits {
        mask: !(negative & positive) & S::ne(det, zero) & in_range,
        t,
        v,
        w,
        inv_det,
    }
}

/// The scalar test's `f64` fallback for the lanes in `lanes`: all three edge functions again from the
/// same `f32` inputs. Inlined rather than called (a call would make the common case save its vector
/// registers around it, about a tenth of an occlusion ray's block-test instructions) and marked cold,
/// since it is rare: a ray through an edge or a vertex to the last bit.
#[cold]
#[inline(always)]
unsafe fn edges_in_f64<S: Simd<P>, const P: usize>(
    lanes: u32,
    [[ax, ay, _], [bx, by, _], [cx, cy, _]]: &[[S::F; 3]; 3],
    edges: [S::F; 3],
) -> [S::F; 3] {
    let [ax, ay, bx, by, cx, cy] = [ax, ay, bx, by, cx, cy].map(|x| S::store(*x).map(f64::from));
    let [mut u, mut v, mut w] = edges.map(|e| S::store(e));
    for lane in 0..P {
        if lanes & (1 << lane) != 0 {
            u[lane] = (cx[lane] * by[lane] - cy[lane] * bx[lane]) as f32;
            v[lane] = (ax[lane] * cy[lane] - ay[lane] * cx[lane]) as f32;
            w[lane] = (bx[lane] * ay[lane] - by[lane] * ax[lane]) as f32;
        }
    }
    [S::load(&u), S::load(&v), S::load(&w)]
}

#[cfg(test)]
mod tests {
    use super::super::lanes::Scalar;
    #[cfg(target_arch = "x86_64")]
    use super::super::lanes_x86::Sse4;
    use super::*;
    use crate::geometry::intersect_triangle_along;
    use crate::test_rng::TestRng;

    /// A block's triangles (`(mesh index, corners)`, as [`TriPacket::pack`] takes them).
    type Block = Vec<(u32, [Vec3; 3])>;

    /// Every lane of the block test against the scalar test, for a block of 4 (unused lanes NaN).
    unsafe fn check_block<S: Simd<4>, const KZ: usize>(
        tris: &[(u32, [Vec3; 3])],
        ray: &Ray,
    ) -> u32 {
        let wray = WatertightRay::new(ray);
        assert_eq!(wray.kz, KZ);
        let packet = TriPacket::<4>::pack(tris);
        let block_ray = PacketRay::new::<S, 4>(&wray);
        let (t_min, t_max) = (ray.t_min, ray.t_max);
        let hits = test_block::<S, 4>(&packet, &block_ray, S::splat(t_min), S::splat(t_max));
        let t = S::store(hits.t);
        for (lane, (_, tri)) in tris.iter().enumerate() {
            let expected = if is_degenerate(*tri) {
                None
            } else {
                intersect_triangle_along::<KZ>(&wray, tri, t_min, t_max)
            };
            let hit = hits.mask & (1 << lane) != 0;
            assert_eq!(hit, expected.is_some(), "lane {lane} of {tris:?}, {ray:?}");
            if let Some(e) = expected {
                assert_eq!(t[lane].to_bits(), e.t.to_bits(), "t of lane {lane}");
            }
        }
        hits.mask
    }

    /// Triangles on an integer grid hit by rays along an axis through grid points: edge functions that
    /// are exactly zero (the `f64` path) in many blocks, mixed with ordinary lanes and degenerate ones.
    fn grid_cases<const KZ: usize>(seed: u64) -> Vec<(Block, Ray)> {
        let mut rng = TestRng(seed);
        let grid = |rng: &mut TestRng| (rng.signed() * 3.0).round();
        let axis = |x: f32, y: f32, z: f32| match KZ {
            0 => Vec3::new(z, x, y),
            1 => Vec3::new(y, z, x),
            _ => Vec3::new(x, y, z),
        };
        (0..400)
            .map(|_| {
                let tris = (0..4)
                    .map(|i| {
                        let corner = |rng: &mut TestRng| {
                            axis(grid(rng), grid(rng), grid(rng) + 10.0 * (i as f32 + 1.0))
                        };
                        (i, [corner(&mut rng), corner(&mut rng), corner(&mut rng)])
                    })
                    .collect();
                let origin = axis(grid(&mut rng), grid(&mut rng), -5.0);
                // Mostly along the axis (through grid points), sometimes tilted a little.
                let tilt = if rng.next_u64().is_multiple_of(3) {
                    0.01
                } else {
                    0.0
                };
                let dir = axis(tilt * rng.signed(), tilt * rng.signed(), 1.0);
                let t_max = if rng.next_u64().is_multiple_of(4) {
                    25.0
                } else {
                    f32::INFINITY
                };
                (tris, Ray::with_range(origin, dir, 0.0, t_max))
            })
            .collect()
    }

    fn all_paths_match_scalar<const KZ: usize>() {
        let mut exact_blocks = 0;
        let mut hits = 0;
        for (tris, ray) in grid_cases::<KZ>(7 + KZ as u64) {
            let wray = WatertightRay::new(&ray);
            let packet = TriPacket::<4>::pack(&tris);
            // SAFETY (here and below): the scalar lanes run anywhere; SSE is part of the x86-64 baseline.
            let edges = unsafe {
                let block_ray = PacketRay::new::<Scalar, 4>(&wray);
                edge_functions::<Scalar, 4>(&shear::<Scalar, 4>(&packet, &block_ray))
            };
            exact_blocks += edges.iter().flatten().any(|&e| e == 0.0) as u32;
            unsafe {
                let mask = check_block::<Scalar, KZ>(&tris, &ray);
                hits += mask.count_ones();
                #[cfg(target_arch = "x86_64")]
                assert_eq!(check_block::<Sse4, KZ>(&tris, &ray), mask);
            }
        }
        // The cases must reach the `f64` path and hit something, or the test checks little.
        assert!(
            exact_blocks > 50,
            "only {exact_blocks} blocks with an exact zero"
        );
        assert!(hits > 100, "only {hits} hits");
    }

    /// The constants computed straight from the ray equal those of `WatertightRay::new` bit for bit,
    /// so both give the same block test.
    #[test]
    fn constants_from_the_ray_equal_the_watertight_ray() {
        let bits = |r: &PacketRay<[f32; 4]>| {
            let values = [r.origin[0], r.origin[1], r.origin[2], r.sx, r.sy, r.sz];
            (values.map(|v| v.map(f32::to_bits)), r.rows)
        };
        let mut rng = TestRng(17);
        for i in 0..10_000 {
            let mut d = rng.vec3();
            if i % 4 == 0 {
                d[i % 3] = -0.0;
            }
            let ray = Ray::new(rng.vec3() * 100.0, d);
            // SAFETY: the scalar lanes run anywhere.
            let (direct, general) = unsafe {
                (
                    PacketRay::for_ray::<Scalar, 4>(&ray),
                    PacketRay::new::<Scalar, 4>(&WatertightRay::new(&ray)),
                )
            };
            assert_eq!(bits(&direct), bits(&general), "{ray:?}");
            let kz = WatertightRay::new(&ray).kz;
            assert_eq!(direct.rows[2], kz * 16, "{ray:?}");
        }
    }

    #[test]
    fn block_test_equals_the_scalar_test_with_exact_zero_edges() {
        all_paths_match_scalar::<0>();
        all_paths_match_scalar::<1>();
        all_paths_match_scalar::<2>();
    }
}
