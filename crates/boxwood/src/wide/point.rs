//! The closest triangle to a point on a [`PointTree`]: all children's box distances at once, the
//! nearest child next, a search radius that shrinks, and a branch-free SIMD distance to the four
//! triangles of a block at once.
//!
//! The block distance is, lane by lane, the distance to the triangle's plane where the point projects
//! inside the triangle (by the precomputed barycentric rows), else the nearest of its three edges: the
//! exact point-triangle distance up to rounding, with no branch on the Voronoi region. Only the winner
//! goes through the region test of [`closest_point_on_triangle`] at the end, for its closest point,
//! barycentrics and feature.

use glam::Vec3;

use super::lanes::{Lanes, Scalar, Simd, Width};
use super::node::WideNode;
use super::point_tree::{PointBlock, PointTree};
use super::simd::SimdPath;
use crate::geometry::{closest_point_on_triangle, TrianglePoint};
use crate::query::{Entry, InlineStack};

/// Entries held without allocating: an 8-wide tree of depth 36.
const STACK_INLINE: usize = 256;

/// The triangle nearest to a point: its squared distance, index in the mesh and closest point.
#[derive(Clone, Copy, Debug)]
pub(crate) struct NearestTriangle {
    pub distance_squared: f32,
    pub prim: u32,
    pub point: TrianglePoint,
}

#[inline(always)]
unsafe fn sub3<S: Simd<4>>(a: [S::F; 3], b: [S::F; 3]) -> [S::F; 3] {
    [S::sub(a[0], b[0]), S::sub(a[1], b[1]), S::sub(a[2], b[2])]
}

#[inline(always)]
unsafe fn dot3<S: Simd<4>>(a: [S::F; 3], b: [S::F; 3]) -> S::F {
    S::add(
        S::add(S::mul(a[0], b[0]), S::mul(a[1], b[1])),
        S::mul(a[2], b[2]),
    )
}

/// The squared distance from `s + v` to the segment from `s` to `s + e`.
#[inline(always)]
unsafe fn segment_distance<S: Simd<4>>(v: [S::F; 3], e: [S::F; 3]) -> S::F {
    // `min` and `max` keep their second operand on NaN, so a zero-length edge clamps to a corner.
    let t = S::max(
        S::min(S::div(dot3::<S>(v, e), dot3::<S>(e, e)), S::splat(1.0)),
        S::splat(0.0),
    );
    let r = [0, 1, 2].map(|k| S::sub(v[k], S::mul(e[k], t)));
    dot3::<S>(r, r)
}

/// The squared distances from `p` to the four triangles of `block` (NaN in unused lanes), and the
/// lanes within the squared radius `limit`.
#[inline(always)]
unsafe fn block_distances<S: Simd<4>>(
    block: &PointBlock,
    p: &[S::F; 3],
    limit: f32,
) -> (u32, [f32; 4]) {
    let row = |r: &[[f32; 4]; 3]| [0, 1, 2].map(|k| S::load(&r[k]));
    let (a, b, c) = (
        row(&block.corners[0]),
        row(&block.corners[1]),
        row(&block.corners[2]),
    );
    let (ap, bp) = (sub3::<S>(*p, a), sub3::<S>(*p, b));
    let edges = S::min(
        segment_distance::<S>(ap, sub3::<S>(b, a)),
        S::min(
            segment_distance::<S>(ap, sub3::<S>(c, a)),
            segment_distance::<S>(bp, sub3::<S>(c, b)),
        ),
    );
    // Inside: the projection's barycentrics are all non-negative.
    let (u, v) = (
        dot3::<S>(row(&block.u_row), ap),
        dot3::<S>(row(&block.v_row), ap),
    );
    let (zero, one) = (S::splat(0.0), S::splat(1.0));
    let inside = S::le(zero, u) & S::le(zero, v) & S::le(S::add(u, v), one);
    let height = dot3::<S>(row(&block.normal), ap);
    let plane = S::mul(height, height);
    let bound = S::splat(limit);
    let within = (inside & S::le(plane, bound)) | (!inside & S::le(edges, bound));
    let (edges, plane) = (S::store(edges), S::store(plane));
    let distance = std::array::from_fn(|i| {
        if inside & (1 << i) != 0 {
            plane[i]
        } else {
            edges[i]
        }
    });
    (within & 0b1111, distance)
}

/// The nearest triangle within the squared radius `limit`, the tree walked nearest child first.
///
/// # Safety
/// The CPU must support `NS` and `TS`.
#[inline(always)]
unsafe fn closest<NS: Simd<W>, TS: Simd<4>, const W: usize>(
    nodes: &[WideNode<W>],
    blocks: &[PointBlock],
    depth: u32,
    point: Vec3,
    mut limit: f32,
) -> Option<NearestTriangle> {
    if nodes.is_empty() {
        return None;
    }
    let node_p = point.to_array().map(|x| NS::splat(x));
    let tri_p = point.to_array().map(|x| TS::splat(x));
    let (zero, infinity) = (NS::splat(0.0), NS::splat(f32::INFINITY));
    // The block and lane of the nearest triangle so far.
    let mut best: Option<(usize, usize)> = None;
    // Each level leaves at most W - 1 siblings behind.
    let mut stack = InlineStack::<STACK_INLINE>::with_capacity((depth as usize + 1) * (W - 1) + 2);
    let mut current = Entry {
        node: 0,
        count: 0,
        t_near: 0.0,
    };
    loop {
        if current.count == 0 {
            let node = &nodes[current.node as usize];
            let mut d = zero;
            for (axis, &p) in node_p.iter().enumerate() {
                let below = NS::sub(NS::load(&node.bounds[axis]), p);
                let above = NS::sub(p, NS::load(&node.bounds[axis + 3]));
                let gap = NS::max(NS::max(below, above), zero);
                d = NS::add(d, NS::mul(gap, gap));
            }
            // Empty lanes (inverted boxes) are infinitely far even when the radius is infinite.
            let mut mask = NS::le(d, NS::splat(limit)) & NS::lt(d, infinity);
            let d = NS::store(d);
            if mask != 0 {
                // The nearest child next; the others wait unsorted (the radius found below the
                // nearest usually drops most of them when popped).
                let entry = |lane: usize| Entry {
                    node: node.child[lane],
                    count: node.count[lane],
                    t_near: d[lane],
                };
                let mut nearest = mask.trailing_zeros() as usize;
                mask &= mask - 1;
                while mask != 0 {
                    let lane = mask.trailing_zeros() as usize;
                    mask &= mask - 1;
                    let (near, far) = if d[lane] < d[nearest] {
                        (lane, nearest)
                    } else {
                        (nearest, lane)
                    };
                    stack.push_if(entry(far), true);
                    nearest = near;
                }
                current = entry(nearest);
                continue;
            }
        } else {
            let first = current.node as usize;
            for (b, block) in blocks[first..first + current.count as usize]
                .iter()
                .enumerate()
            {
                let (mut within, distance) = block_distances::<TS>(block, &tri_p, limit);
                while within != 0 {
                    let lane = within.trailing_zeros() as usize;
                    within &= within - 1;
                    let d = distance[lane];
                    // Strictly closer (or within the radius for the first): ties keep the first.
                    if d < limit || (best.is_none() && d <= limit) {
                        limit = d;
                        best = Some((first + b, lane));
                    }
                }
            }
        }
        // The next entry that can still hold something nearer.
        match std::iter::from_fn(|| stack.pop()).find(|e| e.t_near <= limit) {
            Some(e) => current = e,
            None => {
                return best.map(|(b, lane)| {
                    let c = closest_point_on_triangle(point, &blocks[b].corners_of(lane));
                    NearestTriangle {
                        distance_squared: (point - c.point).length_squared(),
                        prim: blocks[b].prims[lane],
                        point: c,
                    }
                })
            }
        }
    }
}

#[allow(private_bounds)]
impl<const W: usize> PointTree<W>
where
    Width<W>: Lanes<W>,
{
    /// The triangle nearest to `point` within the squared radius `limit` (inclusive), on the SIMD
    /// path `simd` (one this CPU has); `None` when there is none. `point` must be finite and `limit`
    /// not NaN.
    pub fn closest_triangle(
        &self,
        point: Vec3,
        limit: f32,
        simd: SimdPath,
    ) -> Option<NearestTriangle> {
        let (n, b, d) = (&self.nodes[..], &self.blocks[..], self.depth);
        // SAFETY: `simd` is available (the caller's contract, as `SimdPath::checked` gives).
        unsafe {
            match simd {
                SimdPath::Scalar => closest::<Scalar, Scalar, W>(n, b, d, point, limit),
                SimdPath::Sse => {
                    closest::<<Width<W> as Lanes<W>>::Sse, <Width<4> as Lanes<4>>::Sse, W>(
                        n, b, d, point, limit,
                    )
                }
                #[cfg(target_arch = "x86_64")]
                SimdPath::Avx2 => x86::closest_avx2(n, b, d, point, limit),
                #[cfg(target_arch = "x86_64")]
                SimdPath::Avx512 => x86::closest_avx512(n, b, d, point, limit),
                #[cfg(not(target_arch = "x86_64"))]
                _ => closest::<Scalar, Scalar, W>(n, b, d, point, limit),
            }
        }
    }
}

/// The wider paths' entry points: the query compiled with the path's CPU features.
#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::*;

    macro_rules! entry_point {
        ($name:ident, $features:literal, $lanes:ident) => {
            #[target_feature(enable = $features)]
            pub(super) unsafe fn $name<const W: usize>(
                nodes: &[WideNode<W>],
                blocks: &[PointBlock],
                depth: u32,
                point: Vec3,
                limit: f32,
            ) -> Option<NearestTriangle>
            where
                Width<W>: Lanes<W>,
            {
                closest::<<Width<W> as Lanes<W>>::$lanes, <Width<4> as Lanes<4>>::$lanes, W>(
                    nodes, blocks, depth, point, limit,
                )
            }
        };
    }

    entry_point!(closest_avx2, "avx2,fma", Avx2);
    entry_point!(closest_avx512, "avx2,fma,avx512f,avx512vl", Avx512);
}
