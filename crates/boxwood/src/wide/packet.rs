//! Triangles packed `P` to a block in SoA order (Embree's Triangle4 idea), and the watertight test of
//! one ray against a whole block at once.

use glam::Vec3;

use super::lanes::Simd;
use crate::geometry::{is_degenerate, TriangleHit, WatertightRay};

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
            if !is_degenerate(tri) {
                for (corner, v) in tri.iter().enumerate() {
                    for axis in 0..3 {
                        packet.corners[corner][axis][lane] = v[axis];
                    }
                }
            }
        }
        packet
    }

    /// The corners of the triangle in `lane` (NaN for a degenerate one, as packed).
    pub fn corners_of(&self, lane: usize) -> [Vec3; 3] {
        self.corners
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

/// A ray's constants for the block test, broadcast to every lane.
pub(crate) struct PacketRay<F> {
    origin: [F; 3],
    sx: F,
    sy: F,
    sz: F,
    zero: F,
    one: F,
}

impl<F: Copy> PacketRay<F> {
    /// # Safety
    /// The CPU must support `S`.
    #[inline(always)]
    pub unsafe fn new<S: Simd<P, F = F>, const P: usize>(ray: &WatertightRay) -> Self {
        Self {
            origin: ray.origin.to_array().map(|o| S::splat(o)),
            sx: S::splat(ray.sx),
            sy: S::splat(ray.sy),
            sz: S::splat(ray.sz),
            zero: S::splat(0.0),
            one: S::splat(1.0),
        }
    }
}

/// What the block test computed for every lane: the lanes hit and what a hit needs.
pub(crate) struct BlockHits<F> {
    pub mask: u32,
    t: F,
    v: F,
    w: F,
    inv_det: F,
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
pub(crate) unsafe fn test_block<S: Simd<P>, const P: usize, const KZ: usize>(
    packet: &TriPacket<P>,
    ray: &PacketRay<S::F>,
    t_min: S::F,
    t_max: S::F,
) -> BlockHits<S::F> {
    let (kx, ky) = ((KZ + 1) % 3, (KZ + 2) % 3);
    // One corner relative to the origin, sheared: (x, y, z) of the paper.
    let corner = |c: usize| {
        let rel = |axis: usize| S::sub(S::load(&packet.corners[c][axis]), ray.origin[axis]);
        let z = rel(KZ);
        (
            S::sub(rel(kx), S::mul(ray.sx, z)),
            S::sub(rel(ky), S::mul(ray.sy, z)),
            z,
        )
    };
    let (ax, ay, az) = corner(0);
    let (bx, by, bz) = corner(1);
    let (cx, cy, cz) = corner(2);
    let mut u = S::sub(S::mul(cx, by), S::mul(cy, bx));
    let mut v = S::sub(S::mul(ax, cy), S::mul(ay, cx));
    let mut w = S::sub(S::mul(bx, ay), S::mul(by, ax));
    let zero = ray.zero;
    let exact = S::eq(u, zero) | S::eq(v, zero) | S::eq(w, zero);
    if exact != 0 {
        (u, v, w) = edges_in_f64::<S, P>(exact, [ax, ay, bx, by, cx, cy], [u, v, w]);
    }
    // The scalar test's "some edge function negative and some positive", as the sign of the smallest and
    // the largest. A lane with a NaN edge function may answer otherwise, but its `det` and `t` are NaN,
    // so it misses either way.
    let negative = S::lt(S::min(S::min(u, v), w), zero);
    let positive = S::lt(zero, S::max(S::max(u, v), w));
    let det = S::add(S::add(u, v), w);
    let t_scaled = S::add(
        S::add(S::mul(u, S::mul(ray.sz, az)), S::mul(v, S::mul(ray.sz, bz))),
        S::mul(w, S::mul(ray.sz, cz)),
    );
    let inv_det = S::div(ray.one, det);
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
/// same `f32` inputs.
#[cold]
#[inline(never)]
unsafe fn edges_in_f64<S: Simd<P>, const P: usize>(
    lanes: u32,
    sheared: [S::F; 6],
    edges: [S::F; 3],
) -> (S::F, S::F, S::F) {
    let [ax, ay, bx, by, cx, cy] = sheared.map(|x| S::store(x).map(f64::from));
    let [mut u, mut v, mut w] = edges.map(|e| S::store(e));
    for lane in 0..P {
        if lanes & (1 << lane) != 0 {
            u[lane] = (cx[lane] * by[lane] - cy[lane] * bx[lane]) as f32;
            v[lane] = (ax[lane] * cy[lane] - ay[lane] * cx[lane]) as f32;
            w[lane] = (bx[lane] * ay[lane] - by[lane] * ax[lane]) as f32;
        }
    }
    (S::load(&u), S::load(&v), S::load(&w))
}
