//! The closest triangle to a point on a [`PointTree`]: all children's bounds at once (the larger of
//! the distances to the child's box and to its cylinder), the nearest child next, a search radius
//! that shrinks, and a branch-free SIMD distance to the four triangles of a block at once.
//!
//! The cylinder distance is computed in `f32` and so are the triangle distances; so that rounding
//! never lets it exceed a triangle's computed distance (which would change the answer), both the
//! radius and the half height are grown by a slack of `2^-17` times the largest coordinate magnitude
//! of the point and the mesh, far above either computation's error (a few dozen units in the last
//! place of those magnitudes).
//!
//! The block distance is, lane by lane, the distance to the triangle's plane where the point projects
//! inside the triangle (by the precomputed barycentric rows), else the nearest of its three edges: the
//! exact point-triangle distance up to rounding, with no branch on the Voronoi region. Only the winner
//! goes through the region test of [`closest_point_on_triangle`] at the end, for its closest point,
//! barycentrics and feature.

use glam::Vec3;

use super::lanes::{Lanes, Scalar, Simd, Width};
use super::point_tree::{PointBlock, PointNode, PointTree};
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

/// The cylinders' slack per unit of coordinate magnitude (see the module comment).
const CYLINDER_SLACK: f32 = 1.0 / (1 << 17) as f32;

#[inline(always)]
unsafe fn sub3<S: Simd<N>, const N: usize>(a: [S::F; 3], b: [S::F; 3]) -> [S::F; 3] {
    [S::sub(a[0], b[0]), S::sub(a[1], b[1]), S::sub(a[2], b[2])]
}

#[inline(always)]
unsafe fn dot3<S: Simd<N>, const N: usize>(a: [S::F; 3], b: [S::F; 3]) -> S::F {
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
        S::min(S::div(dot3::<S, 4>(v, e), dot3::<S, 4>(e, e)), S::splat(1.0)),
        S::splat(0.0),
    );
    let r = [0, 1, 2].map(|k| S::sub(v[k], S::mul(e[k], t)));
    dot3::<S, 4>(r, r)
}

/// The squared lower bound of the distance from `p` to each child of `node`: the larger of the
/// distances to its box and to its cylinder (grown by `slack`), and the box distance alone (infinite
/// for an empty lane).
#[inline(always)]
unsafe fn child_bounds<S: Simd<W>, const W: usize>(
    node: &PointNode<W>,
    p: &[S::F; 3],
    slack: S::F,
) -> (S::F, S::F) {
    let zero = S::splat(0.0);
    let mut boxed = zero;
    for (axis, &p) in p.iter().enumerate() {
        let below = S::sub(S::load(&node.boxes.bounds[axis]), p);
        let above = S::sub(p, S::load(&node.boxes.bounds[axis + 3]));
        let gap = S::max(S::max(below, above), zero);
        boxed = S::add(boxed, S::mul(gap, gap));
    }
    let row = |r: &[[f32; W]; 3]| [0, 1, 2].map(|k| S::load(&r[k]));
    let (q, axis) = (sub3::<S, W>(*p, row(&node.centre)), row(&node.axis));
    let height = dot3::<S, W>(q, axis);
    let lateral = [0, 1, 2].map(|k| S::sub(q[k], S::mul(height, axis[k])));
    let distance = S::sqrt(dot3::<S, W>(lateral, lateral));
    let height = S::max(height, S::sub(zero, height));
    let over = S::max(
        S::sub(height, S::add(S::load(&node.half_height), slack)),
        zero,
    );
    let out = S::max(S::sub(distance, S::add(S::load(&node.radius), slack)), zero);
    let cylinder = S::add(S::mul(over, over), S::mul(out, out));
    // `max` keeps its second operand on NaN: the box bound where the cylinder's overflowed.
    (S::max(cylinder, boxed), boxed)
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
    let (ap, bp) = (sub3::<S, 4>(*p, a), sub3::<S, 4>(*p, b));
    let edges = S::min(
        segment_distance::<S>(ap, sub3::<S, 4>(b, a)),
        S::min(
            segment_distance::<S>(ap, sub3::<S, 4>(c, a)),
            segment_distance::<S>(bp, sub3::<S, 4>(c, b)),
        ),
    );
    // Inside: the projection's barycentrics are all non-negative.
    let (u, v) = (
        dot3::<S, 4>(row(&block.u_row), ap),
        dot3::<S, 4>(row(&block.v_row), ap),
    );
    let (zero, one) = (S::splat(0.0), S::splat(1.0));
    let inside = S::le(zero, u) & S::le(zero, v) & S::le(S::add(u, v), one);
    let height = dot3::<S, 4>(row(&block.normal), ap);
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
    tree: &PointTree<W>,
    point: Vec3,
    mut limit: f32,
) -> Option<NearestTriangle> {
    let (nodes, blocks) = (&tree.nodes[..], &tree.blocks[..]);
    if nodes.is_empty() {
        return None;
    }
    let node_p = point.to_array().map(|x| NS::splat(x));
    let tri_p = point.to_array().map(|x| TS::splat(x));
    let slack = NS::splat(CYLINDER_SLACK * point.abs().max_element().max(tree.magnitude));
    let infinity = NS::splat(f32::INFINITY);
    // The block and lane of the nearest triangle so far.
    let mut best: Option<(usize, usize)> = None;
    // Each level leaves at most W - 1 siblings behind.
    let mut stack =
        InlineStack::<STACK_INLINE>::with_capacity((tree.depth as usize + 1) * (W - 1) + 2);
    let mut current = Entry {
        node: 0,
        count: 0,
        t_near: 0.0,
    };
    loop {
        if current.count == 0 {
            let node = &nodes[current.node as usize];
            let (d, boxed) = child_bounds::<NS, W>(node, &node_p, slack);
            // Empty lanes (inverted boxes) are infinitely far even when the radius is infinite.
            let mut mask = NS::le(d, NS::splat(limit)) & NS::lt(boxed, infinity);
            let d = NS::store(d);
            let node = &node.boxes;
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
        // SAFETY: `simd` is available (the caller's contract, as `SimdPath::checked` gives).
        unsafe {
            match simd {
                SimdPath::Scalar => closest::<Scalar, Scalar, W>(self, point, limit),
                SimdPath::Sse => {
                    closest::<<Width<W> as Lanes<W>>::Sse, <Width<4> as Lanes<4>>::Sse, W>(
                        self, point, limit,
                    )
                }
                #[cfg(target_arch = "x86_64")]
                SimdPath::Avx2 => x86::closest_avx2(self, point, limit),
                #[cfg(target_arch = "x86_64")]
                SimdPath::Avx512 => x86::closest_avx512(self, point, limit),
                #[cfg(not(target_arch = "x86_64"))]
                _ => closest::<Scalar, Scalar, W>(self, point, limit),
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
                tree: &PointTree<W>,
                point: Vec3,
                limit: f32,
            ) -> Option<NearestTriangle>
            where
                Width<W>: Lanes<W>,
            {
                closest::<<Width<W> as Lanes<W>>::$lanes, <Width<4> as Lanes<4>>::$lanes, W>(
                    tree, point, limit,
                )
            }
        };
    }

    entry_point!(closest_avx2, "avx2,fma", Avx2);
    entry_point!(closest_avx512, "avx2,fma,avx512f,avx512vl", Avx512);
}
