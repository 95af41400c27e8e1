//! The closest triangle to a point on a [`PointTree`]: all children's bounds at once (the larger of
//! the distances to the child's box and to its cylinder), the nearest child next, a search radius
//! that shrinks, and a branch-free SIMD distance to the eight triangles of a block at once. A hint (the
//! block of the answer for a point nearby) gives about the final radius before the walk starts.
//!
//! The answer does not depend on the order of the visit nor on the hint: it is the triangle of least
//! computed distance, the first block and lane among equals. For that, no bound may exceed the computed
//! distance of a triangle inside it: the box and cylinder distances are computed in `f32`, and so are
//! the triangle distances, so the boxes, radii and half heights are grown by a slack of `2^-17` times
//! the largest coordinate magnitude of the point and the mesh, far above either computation's error
//! (a few dozen units in the last place of those magnitudes).
//!
//! The block distance is, lane by lane, the distance to the triangle's plane where the point projects
//! inside the triangle (by the precomputed barycentric rows), else the nearest of its three edges: the
//! exact point-triangle distance up to rounding, with no branch on the Voronoi region. Only the winner
//! goes through the region test of [`closest_point_on_triangle`] at the end, for its closest point,
//! barycentrics and feature.

use glam::Vec3;

use super::lanes::{Lanes, Scalar, Simd, Width};
use super::point_tree::{PointBlock, PointNode, PointTree, BLOCK_LANES as B};
use super::simd::SimdPath;
use super::stack::{stack_buffer, WideStack};
use crate::geometry::{closest_point_on_triangle, TrianglePoint};
use std::mem::MaybeUninit;

use crate::query::Entry;

/// The triangle nearest to a point: its squared distance, index in the mesh and closest point.
#[derive(Clone, Copy, Debug)]
pub(crate) struct NearestTriangle {
    pub distance_squared: f32,
    pub prim: u32,
    pub point: TrianglePoint,
    /// The triangle's block in the tree: a hint for the search from a point nearby.
    pub block: usize,
}

/// Entries held without allocating: an 8-wide tree of depth 36.
const STACK_INLINE: usize = 256;

/// The cylinders' slack per unit of coordinate magnitude (see the module comment).
const CYLINDER_SLACK: f32 = 1.0 / (1 << 17) as f32;

// No closure holds a SIMD operation here: a closure does not inherit the entry point's
// `#[target_feature]`s, and where it is not inlined its intrinsics become calls.

#[inline(always)]
unsafe fn load3<S: Simd<N>, const N: usize>(r: &[[f32; N]; 3]) -> [S::F; 3] {
    [S::load(&r[0]), S::load(&r[1]), S::load(&r[2])]
}

/// `a - b * t`.
#[inline(always)]
unsafe fn sub_scaled3<S: Simd<N>, const N: usize>(
    a: [S::F; 3],
    b: [S::F; 3],
    t: S::F,
) -> [S::F; 3] {
    [
        S::sub(a[0], S::mul(b[0], t)),
        S::sub(a[1], S::mul(b[1], t)),
        S::sub(a[2], S::mul(b[2], t)),
    ]
}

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
unsafe fn segment_distance<S: Simd<B>>(v: [S::F; 3], e: [S::F; 3]) -> S::F {
    // `min` and `max` keep their second operand on NaN, so a zero-length edge clamps to a corner.
    let t = S::max(
        S::min(
            S::div(dot3::<S, B>(v, e), dot3::<S, B>(e, e)),
            S::splat(1.0),
        ),
        S::splat(0.0),
    );
    let r = sub_scaled3::<S, B>(v, e, t);
    dot3::<S, B>(r, r)
}

/// The squared lower bound of the distance from `p` to each child of `node`: the larger of the
/// distances to its box and to its cylinder (both grown by `slack`), and the box distance alone
/// (infinite for an empty lane).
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
        let gap = S::max(S::sub(S::max(below, above), slack), zero);
        boxed = S::add(boxed, S::mul(gap, gap));
    }
    let (q, axis) = (
        sub3::<S, W>(*p, load3::<S, W>(&node.centre)),
        load3::<S, W>(&node.axis),
    );
    let height = dot3::<S, W>(q, axis);
    let lateral = sub_scaled3::<S, W>(q, axis, height);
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

/// The nearest triangle of `block` to `p` within the squared radius `limit`: its squared distance and
/// lane (the first of equals).
#[inline(always)]
unsafe fn block_nearest<S: Simd<B>>(
    block: &PointBlock,
    p: &[S::F; 3],
    limit: f32,
) -> Option<(f32, usize)> {
    let (a, b, c) = (
        load3::<S, B>(&block.corners[0]),
        load3::<S, B>(&block.corners[1]),
        load3::<S, B>(&block.corners[2]),
    );
    let (ap, bp) = (sub3::<S, B>(*p, a), sub3::<S, B>(*p, b));
    let edges = S::min(
        segment_distance::<S>(ap, sub3::<S, B>(b, a)),
        S::min(
            segment_distance::<S>(ap, sub3::<S, B>(c, a)),
            segment_distance::<S>(bp, sub3::<S, B>(c, b)),
        ),
    );
    // Inside: the projection's barycentrics are all non-negative.
    let (u, v) = (
        dot3::<S, B>(load3::<S, B>(&block.u_row), ap),
        dot3::<S, B>(load3::<S, B>(&block.v_row), ap),
    );
    let (zero, one) = (S::splat(0.0), S::splat(1.0));
    let inside = S::le(zero, u) & S::le(zero, v) & S::le(S::add(u, v), one);
    let height = dot3::<S, B>(load3::<S, B>(&block.normal), ap);
    // `min` keeps its second operand on NaN: unused lanes become infinitely far.
    let infinity = S::splat(f32::INFINITY);
    let (edges, plane) = (
        S::store(S::min(edges, infinity)),
        S::store(S::min(S::mul(height, height), infinity)),
    );
    let lanes: [(f32, usize); B] = std::array::from_fn(|i| {
        let d = if inside & (1 << i) != 0 {
            plane[i]
        } else {
            edges[i]
        };
        (d, i)
    });
    // Pairwise, the left one kept on a tie: the first lane of the least distance.
    let mut level = lanes;
    let mut width = B;
    while width > 1 {
        width /= 2;
        for i in 0..width {
            let (x, y) = (level[2 * i], level[2 * i + 1]);
            level[i] = if y.0 < x.0 { y } else { x };
        }
    }
    Some(level[0]).filter(|&(d, _)| d <= limit)
}

/// Measures the triangles of `blocks[index]`: the nearest within the squared radius `limit` becomes
/// `best` and the new radius when nearer than `best`, or as near and first in the tree (so that the
/// answer does not depend on the order of the visit).
#[inline(always)]
unsafe fn visit_block<S: Simd<B>>(
    blocks: &[PointBlock],
    index: usize,
    p: &[S::F; 3],
    limit: &mut f32,
    best: &mut Option<(usize, usize)>,
) {
    if let Some((d, lane)) = block_nearest::<S>(&blocks[index], p, *limit) {
        if d < *limit || best.is_none_or(|best| (index, lane) < best) {
            *limit = d;
            *best = Some((index, lane));
        }
    }
}

/// The nearest triangle within the squared radius `limit`, the tree walked nearest child first, from
/// the radius of the block `hint` (when it is one of the tree's) where there is one.
///
/// # Safety
/// The CPU must support `NS` and `TS`.
#[inline(always)]
unsafe fn closest<NS: Simd<W>, TS: Simd<B>, const W: usize>(
    tree: &PointTree<W>,
    point: Vec3,
    mut limit: f32,
    hint: Option<usize>,
) -> Option<NearestTriangle> {
    let (nodes, blocks) = (&tree.nodes[..], &tree.blocks[..]);
    if nodes.is_empty() {
        return None;
    }
    let node_p = point.to_array().map(|x| NS::splat(x));
    let tri_p = point.to_array().map(|x| TS::splat(x));
    let slack = NS::splat(CYLINDER_SLACK * point.abs().max_element().max(tree.magnitude));
    let infinity = NS::splat(f32::INFINITY);
    // The block and lane of the nearest triangle so far. Ties go to the first block and lane, so
    // that the answer does not depend on the order of the visit (nor on the hint).
    let mut best: Option<(usize, usize)> = None;
    if let Some(index) = hint.filter(|&b| b < blocks.len()) {
        visit_block::<TS>(blocks, index, &tri_p, &mut limit, &mut best);
    }
    // Each level leaves at most W - 1 siblings behind, and `push_if` writes one more.
    let needed = (tree.depth as usize + 1) * (W - 1) + 2;
    let mut inline = [const { MaybeUninit::<Entry>::uninit() }; STACK_INLINE];
    let mut heap = Vec::new();
    let mut stack = WideStack::over(stack_buffer(needed, &mut inline, &mut heap));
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
            let mask = NS::le(d, NS::splat(limit)) & NS::lt(boxed, infinity);
            if mask != 0 {
                // The nearest child next (the first of equals); the others wait unsorted (the
                // radius found below the nearest usually drops most of them when popped). No
                // branch depends on the lanes' order, a coin toss to a predictor: a lane outside
                // `mask` is farther than every lane in it (or infinitely far), so the least bound
                // of all lanes is the nearest child's.
                let dv = d;
                let d = NS::store(d);
                let least = d
                    .iter()
                    .fold(f32::INFINITY, |m, &x| if x < m { x } else { m });
                let nearest = (NS::eq(dv, NS::splat(least)) & mask).trailing_zeros() as usize;
                let node = &node.boxes;
                let entry = |lane: usize| Entry {
                    node: node.child[lane],
                    count: node.count[lane],
                    t_near: d[lane],
                };
                for lane in 0..W {
                    let keep = (mask >> lane) & 1 != 0 && lane != nearest;
                    // SAFETY: at most W - 1 kept per level (see `needed`).
                    unsafe { stack.push_if(entry(lane), keep) };
                }
                current = entry(nearest);
                continue;
            }
        } else {
            let first = current.node as usize;
            for index in first..first + current.count as usize {
                visit_block::<TS>(blocks, index, &tri_p, &mut limit, &mut best);
            }
        }
        // The next entry that can still hold something nearer.
        match std::iter::from_fn(|| stack.pop()).find(|e| e.t_near <= limit) {
            Some(e) => current = e,
            None => return best.map(|(b, lane)| nearest_in(blocks, b, lane, point)),
        }
    }
}

/// The answer for the triangle at `lane` of block `b`. Out of line: inlined into the AVX-512 entry
/// point, reading the corners compiles to 512-bit moves, which lower the clock of many Xeons.
#[inline(never)]
fn nearest_in(blocks: &[PointBlock], b: usize, lane: usize, point: Vec3) -> NearestTriangle {
    let c = closest_point_on_triangle(point, &blocks[b].corners_of(lane));
    NearestTriangle {
        distance_squared: (point - c.point).length_squared(),
        prim: blocks[b].prims[lane],
        point: c,
        block: b,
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
    ///
    /// `hint` is a block to measure first, [`NearestTriangle::block`] of a point nearby: the search
    /// then starts with about the final radius. The answer is the same with any hint or none.
    pub fn closest_triangle(
        &self,
        point: Vec3,
        limit: f32,
        simd: SimdPath,
        hint: Option<usize>,
    ) -> Option<NearestTriangle> {
        // SAFETY: `simd` is available (the caller's contract, as `SimdPath::checked` gives).
        unsafe {
            match simd {
                SimdPath::Scalar => closest::<Scalar, Scalar, W>(self, point, limit, hint),
                SimdPath::Sse => {
                    closest::<<Width<W> as Lanes<W>>::Sse, <Width<B> as Lanes<B>>::Sse, W>(
                        self, point, limit, hint,
                    )
                }
                #[cfg(target_arch = "x86_64")]
                SimdPath::Avx2 => x86::closest_avx2(self, point, limit, hint),
                #[cfg(target_arch = "x86_64")]
                SimdPath::Avx512 => x86::closest_avx512(self, point, limit, hint),
                #[cfg(not(target_arch = "x86_64"))]
                _ => closest::<Scalar, Scalar, W>(self, point, limit, hint),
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
                hint: Option<usize>,
            ) -> Option<NearestTriangle>
            where
                Width<W>: Lanes<W>,
            {
                closest::<<Width<W> as Lanes<W>>::$lanes, <Width<B> as Lanes<B>>::$lanes, W>(
                    tree, point, limit, hint,
                )
            }
        };
    }

    entry_point!(closest_avx2, "avx2,fma", Avx2);
    entry_point!(closest_avx512, "avx2,fma,avx512f,avx512vl", Avx512);
}

#[cfg(test)]
mod tests {
    use super::super::point_tree::tests::{soup, tree_of};
    use super::*;
    use crate::geometry::is_degenerate;
    use crate::test_rng::TestRng;

    /// A flat grid of unit squares, two triangles each: points above its corners and edges are
    /// equally near several triangles.
    fn grid(n: usize) -> Vec<[Vec3; 3]> {
        let at = |i: usize, j: usize| Vec3::new(i as f32, j as f32, 0.0);
        (0..n * n)
            .flat_map(|k| {
                let (i, j) = (k % n, k / n);
                [
                    [at(i, j), at(i + 1, j), at(i + 1, j + 1)],
                    [at(i, j), at(i + 1, j + 1), at(i, j + 1)],
                ]
            })
            .collect()
    }

    fn same(a: Option<NearestTriangle>, b: Option<NearestTriangle>) -> bool {
        let key = |f: Option<NearestTriangle>| {
            f.map(|f| (f.distance_squared.to_bits(), f.prim, f.point, f.block))
        };
        key(a) == key(b)
    }

    #[test]
    fn the_nearest_is_brute_force_s_and_the_same_for_every_hint_and_simd_path() {
        let mut r = TestRng(7);
        let grid_points = (0..200).map(|k| {
            // Above corners, edge midpoints and face points of the grid.
            let (i, j) = ((k % 7) as f32, (k / 7 % 7) as f32);
            Vec3::new(i + [0.0, 0.5, 0.25][k % 3], j + [0.0, 0.0, 0.5][k % 3], 0.3)
        });
        for (m, tris) in [soup(700), grid(8)].iter().enumerate() {
            let tree = tree_of(tris);
            let points: Vec<Vec3> = if m == 0 {
                (0..200).map(|_| r.vec3() * 12.0 - 1.0).collect()
            } else {
                grid_points.clone().collect()
            };
            for &p in &points {
                let brute = tris
                    .iter()
                    .filter(|t| !is_degenerate(**t))
                    .map(|t| (p - closest_point_on_triangle(p, t).point).length_squared())
                    .fold(f32::INFINITY, f32::min);
                let reference = tree.closest_triangle(p, f32::INFINITY, SimdPath::Scalar, None);
                let found = reference.expect("a triangle");
                assert!(
                    (found.distance_squared - brute).abs() <= 1e-5 * brute.max(1e-3),
                    "mesh {m} at {p}: {} against {brute}",
                    found.distance_squared
                );
                for simd in SimdPath::available() {
                    let hints = (0..tree.blocks.len() + 1).map(Some).chain([None]);
                    for hint in hints {
                        let got = tree.closest_triangle(p, f32::INFINITY, simd, hint);
                        assert!(
                            same(got, reference),
                            "mesh {m} at {p}, {simd}, hint {hint:?}"
                        );
                    }
                    // Within a radius: the same triangle, or none beyond it.
                    let limit = brute * 0.5;
                    assert!(tree.closest_triangle(p, limit, simd, Some(0)).is_none());
                    // (The filter's distance may differ from the final one in the last bits.)
                    let limit = found.distance_squared * (1.0 + 1e-5);
                    let got = tree.closest_triangle(p, limit, simd, Some(0));
                    assert!(
                        same(got, reference),
                        "mesh {m} at {p}, {simd}, near the limit"
                    );
                }
            }
        }
    }
}
