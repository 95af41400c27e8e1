//! The wide traversal, written once over the lane types of a SIMD path: all children of a node tested
//! at once, the hit ones visited nearest first, entries beyond the closest hit so far dropped.

use super::lanes::Simd;
use super::node::WideNode;
use super::packet::{test_block, PacketRay, TriPacket};
use crate::geometry::{TriangleHit, WatertightRay};
use crate::prefetch::prefetch;
use crate::query::{Entry, InlineStack};
use crate::Ray;

/// Entries held without allocating: enough for a BVH8 of depth 18 or a BVH4 of depth 42.
const STACK_INLINE: usize = 128;

/// A ray's constants for the node test, broadcast to every lane: per axis the origin, the reciprocal
/// direction for the near planes and the widened one for the far planes (as [`Ray::slab`]), and which
/// row of a node holds the near and the far plane.
struct NodeRay<F> {
    origin: [F; 3],
    inv: [F; 3],
    inv_far: [F; 3],
    near: [usize; 3],
    far: [usize; 3],
    t_min: F,
}

impl<F: Copy> NodeRay<F> {
    #[inline(always)]
    unsafe fn new<S: Simd<W, F = F>, const W: usize>(ray: &Ray) -> Self {
        let octant = ray.octant();
        Self {
            origin: ray.origin.to_array().map(|x| S::splat(x)),
            inv: ray.inv_direction().to_array().map(|x| S::splat(x)),
            inv_far: ray.inv_direction_far().to_array().map(|x| S::splat(x)),
            near: [0, 1, 2].map(|a| a + 3 * octant[a]),
            far: [0, 1, 2].map(|a| a + 3 * (1 - octant[a])),
            t_min: S::splat(ray.t_min),
        }
    }
}

/// The slab test of [`Ray::slab`] on every lane: the lanes the ray enters before `t_max`, and the entry
/// distances. `max`/`min` keep their (never NaN) second operand, so a slab whose plane holds the origin
/// of a parallel ray adds no constraint, exactly as in the canonical test.
#[inline(always)]
unsafe fn test_node<S: Simd<W>, const W: usize>(
    node: &WideNode<W>,
    ray: &NodeRay<S::F>,
    t_max: f32,
) -> (u32, S::F) {
    let dist = |row: usize, axis: usize, scale: S::F| {
        S::mul(S::sub(S::load(&node.bounds[row]), ray.origin[axis]), scale)
    };
    let t_near = S::max(
        dist(ray.near[0], 0, ray.inv[0]),
        S::max(
            dist(ray.near[1], 1, ray.inv[1]),
            S::max(dist(ray.near[2], 2, ray.inv[2]), ray.t_min),
        ),
    );
    let t_far = S::min(
        dist(ray.far[0], 0, ray.inv_far[0]),
        S::min(
            dist(ray.far[1], 1, ray.inv_far[1]),
            S::min(dist(ray.far[2], 2, ray.inv_far[2]), S::splat(t_max)),
        ),
    );
    (S::le(t_near, t_far), t_near)
}

/// Visits the leaves the ray reaches: `leaf(first_packet, packets)` returns whether to stop and the new
/// distance limit (`leaves` are the packets, only asked for ahead of use). With `NEAREST_FIRST`, the hit children of a node are visited nearest first (one and
/// two hit children, the common cases, take no sort) and entries beyond the limit are dropped; without
/// it (any-hit queries, whose limit never shrinks), in lane order, with no distances kept: as Embree's
/// occlusion traversal does, since any hit ends the search wherever it lies.
///
/// # Safety
/// The CPU must support `S`.
#[inline(always)]
unsafe fn traverse<S: Simd<W>, L, const W: usize, const NEAREST_FIRST: bool>(
    nodes: &[WideNode<W>],
    leaves: &[L],
    depth: u32,
    ray: &Ray,
    mut leaf: impl FnMut(u32, u32) -> (bool, f32),
) {
    if nodes.is_empty() || !ray.is_valid() {
        return;
    }
    let node_ray = NodeRay::new::<S, W>(ray);
    let mut t_max = ray.t_max;
    // Each level leaves at most W - 1 siblings behind.
    let mut stack = InlineStack::<STACK_INLINE>::with_capacity((depth as usize + 1) * (W - 1) + 2);
    let mut node = 0usize;
    'nodes: loop {
        let n = &nodes[node];
        let (mut mask, t_near) = test_node::<S, W>(n, &node_ray, t_max);
        let mut next = None;
        // Every hit child's memory is asked for as soon as it is known: a child pushed for later has
        // arrived when it pops (about a third faster on dragon, whose tree is far bigger than the cache).
        let child = |lane: u32, t_near: f32| {
            let (node, count) = (n.child[lane as usize], n.count[lane as usize]);
            if count == 0 {
                prefetch(nodes, node as usize);
            } else {
                prefetch(leaves, node as usize);
            }
            Entry {
                node,
                count,
                t_near,
            }
        };
        if mask != 0 && !NEAREST_FIRST {
            next = Some(child(mask.trailing_zeros(), f32::NEG_INFINITY));
            mask &= mask - 1;
            while mask != 0 {
                stack.push_if(child(mask.trailing_zeros(), f32::NEG_INFINITY), true);
                mask &= mask - 1;
            }
        } else if mask != 0 {
            let t = S::store(t_near);
            let entry = |lane: u32| child(lane, t[lane as usize]);
            let first = entry(mask.trailing_zeros());
            mask &= mask - 1;
            if mask == 0 {
                next = Some(first);
            } else if mask & (mask - 1) == 0 {
                let second = entry(mask.trailing_zeros());
                let (near, far) = if second.t_near < first.t_near {
                    (second, first)
                } else {
                    (first, second)
                };
                stack.push_if(far, true);
                next = Some(near);
            } else {
                let from = stack.len();
                stack.push_if(first, true);
                while mask != 0 {
                    stack.push_if(entry(mask.trailing_zeros()), true);
                    mask &= mask - 1;
                }
                stack.sort_top_nearest_last(from);
            }
        }
        loop {
            let e = match next.take() {
                Some(e) => e,
                None => match stack.pop() {
                    Some(e) if e.t_near <= t_max => e,
                    Some(_) => continue,
                    None => return,
                },
            };
            if e.count == 0 {
                node = e.node as usize;
                continue 'nodes;
            }
            let (stop, limit) = leaf(e.node, e.count);
            if stop {
                return;
            }
            t_max = limit;
        }
    }
}

/// The closest hit (distance, barycentrics, mesh triangle) with node lanes `NS` and block lanes `TS`.
///
/// # Safety
/// The CPU must support `NS` and `TS`.
#[inline(always)]
pub(crate) unsafe fn closest<
    NS: Simd<W>,
    TS: Simd<P>,
    const W: usize,
    const P: usize,
    const KZ: usize,
>(
    nodes: &[WideNode<W>],
    packets: &[TriPacket<P>],
    depth: u32,
    ray: &Ray,
    wray: &WatertightRay,
) -> Option<(TriangleHit, u32)> {
    let block_ray = PacketRay::new::<TS, P>(wray);
    let t_min = TS::splat(ray.t_min);
    let mut best: Option<(TriangleHit, u32)> = None;
    let mut t_max = ray.t_max;
    traverse::<NS, _, W, true>(nodes, packets, depth, ray, |first, count| {
        for packet in &packets[first as usize..(first + count) as usize] {
            let hits = test_block::<TS, P, KZ>(packet, &block_ray, t_min, TS::splat(t_max));
            if hits.mask != 0 {
                let (lane, hit) = hits.nearest::<TS, P>();
                t_max = hit.t;
                best = Some((hit, packet.prims[lane]));
            }
        }
        (false, t_max)
    });
    best
}

/// True when any triangle is hit; stops at the first block with a hit.
///
/// # Safety
/// The CPU must support `NS` and `TS`.
#[inline(always)]
pub(crate) unsafe fn any<
    NS: Simd<W>,
    TS: Simd<P>,
    const W: usize,
    const P: usize,
    const KZ: usize,
>(
    nodes: &[WideNode<W>],
    packets: &[TriPacket<P>],
    depth: u32,
    ray: &Ray,
    wray: &WatertightRay,
) -> bool {
    let block_ray = PacketRay::new::<TS, P>(wray);
    let (t_min, t_max) = (TS::splat(ray.t_min), TS::splat(ray.t_max));
    let mut found = false;
    traverse::<NS, _, W, false>(nodes, packets, depth, ray, |first, count| {
        found = packets[first as usize..(first + count) as usize]
            .iter()
            .any(|packet| test_block::<TS, P, KZ>(packet, &block_ray, t_min, t_max).mask != 0);
        (found, ray.t_max)
    });
    found
}
