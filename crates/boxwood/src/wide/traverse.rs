//! The wide traversal, written once over the lane types of a SIMD path: all children of a node tested
//! at once, the hit ones visited nearest first, entries beyond the closest hit so far dropped.

use super::lanes::Simd;
use super::node::WideNode;
use super::packet::{test_block, PacketRay, TriPacket};
use super::stack::{nearest_first, with_stack, WideStack};
use crate::geometry::TriangleHit;
use crate::prefetch::prefetch_at;
use crate::query::Entry;
use crate::Ray;

/// A ray's constants for the node test, broadcast to every lane: per axis the origin, the reciprocal
/// direction for the near planes and the widened one for the far planes (as [`Ray::slab`]), and where
/// in a node the near plane's row lies (bytes from the node's start; the far row is
/// [`OctantRows::far`] of it).
struct NodeRay<F> {
    origin: [F; 3],
    inv: [F; 3],
    inv_far: [F; 3],
    near: [usize; 3],
    t_min: F,
}

/// Per octant ([`Ray::octant_mask`]), the byte offsets in a node of `W` lanes of each axis's near-plane
/// row: one table read per ray instead of arithmetic on the octant.
struct OctantRows<const W: usize>;

impl<const W: usize> OctantRows<W> {
    const ROW_BYTES: usize = W * std::mem::size_of::<f32>();
    const NEAR: [[usize; 3]; 8] = {
        let mut table = [[0; 3]; 8];
        let mut octant = 0;
        while octant < 8 {
            let mut axis = 0;
            while axis < 3 {
                table[octant][axis] = (axis + 3 * ((octant >> axis) & 1)) * Self::ROW_BYTES;
                axis += 1;
            }
            octant += 1;
        }
        table
    };

    /// The far row of `axis` from its near row: rows `axis` (min) and `axis + 3` (max) swap under one
    /// constant `xor`, so the traversal keeps three offsets in general registers rather than six
    /// (fewer spills: 1 % fewer instructions per closest-hit ray).
    #[inline(always)]
    fn far(axis: usize, near: usize) -> usize {
        near ^ ((axis * Self::ROW_BYTES) ^ ((axis + 3) * Self::ROW_BYTES))
    }
}

impl<F: Copy> NodeRay<F> {
    #[inline(always)]
    unsafe fn new<S: Simd<W, F = F>, const W: usize>(ray: &Ray) -> Self {
        Self {
            origin: ray.origin.to_array().map(|x| S::splat(x)),
            inv: ray.inv_direction().to_array().map(|x| S::splat(x)),
            inv_far: ray.inv_direction_far().to_array().map(|x| S::splat(x)),
            near: OctantRows::<W>::NEAR[ray.octant_mask() & 7],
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
    t_max: S::F,
) -> (u32, S::F) {
    let dist = |offset: usize, axis: usize, scale: S::F| {
        debug_assert!(offset < std::mem::size_of_val(&node.bounds));
        // SAFETY: `OctantRows` gives the offsets of rows 0 to 5 of `bounds`, the node's first field.
        let plane = unsafe { &*(node as *const WideNode<W>).cast::<u8>().add(offset).cast() };
        S::mul(S::sub(S::load(plane), ray.origin[axis]), scale)
    };
    let t_near = S::max(
        dist(ray.near[0], 0, ray.inv[0]),
        S::max(
            dist(ray.near[1], 1, ray.inv[1]),
            S::max(dist(ray.near[2], 2, ray.inv[2]), ray.t_min),
        ),
    );
    let t_far = S::min(
        dist(OctantRows::<W>::far(0, ray.near[0]), 0, ray.inv_far[0]),
        S::min(
            dist(OctantRows::<W>::far(1, ray.near[1]), 1, ray.inv_far[1]),
            S::min(
                dist(OctantRows::<W>::far(2, ray.near[2]), 2, ray.inv_far[2]),
                t_max,
            ),
        ),
    );
    (S::le(t_near, t_far), t_near)
}

/// Visits the leaves the ray reaches: `leaf(first_packet, packets)` returns whether to stop and the new
/// distance limit (`leaves` are the packets, only asked for ahead of use). With `NEAREST_FIRST`, the hit
/// children of a node are visited nearest first (one to three hit children, the common cases, are
/// ordered in registers; more are written to their places on the stack) and entries beyond the limit
/// are dropped. Without it (any-hit queries, whose limit never shrinks) no distances are kept, as in
/// Embree's occlusion traversal, since any hit ends the search wherever it lies: the hit children are
/// visited in reverse lane order, as Embree does (visiting hit leaves first instead needed 11 % more
/// node visits and 13 % more instructions per occlusion ray on crytek_sponza, with a branch that
/// mispredicts).
///
/// # Safety
/// The CPU must support `S`; `nodes` must not be empty and the ray must be valid ([`Ray::is_valid`]).
#[inline(always)]
unsafe fn traverse<S: Simd<W>, L, const W: usize, const NEAREST_FIRST: bool>(
    nodes: &[WideNode<W>],
    leaves: &[L],
    depth: u32,
    ray: &Ray,
    mut leaf: impl FnMut(u32, u32) -> (bool, f32),
) {
    debug_assert!(!nodes.is_empty() && ray.is_valid());
    let node_ray = NodeRay::new::<S, W>(ray);
    let mut t_max = ray.t_max;
    // Broadcast once per limit rather than once per node.
    let mut t_max_lanes = S::splat(t_max);
    // Each level leaves at most W - 1 siblings behind.
    let needed = (depth as usize + 1) * (W - 1) + 2;
    with_stack(needed, |stack| {
        let mut cur = Entry {
            node: 0,
            count: 0,
            t_near: f32::NEG_INFINITY,
        };
        loop {
            if cur.count == 0 {
                debug_assert!((cur.node as usize) < nodes.len());
                // SAFETY: the collapse only writes child indices of nodes and blocks that exist.
                let n = unsafe { nodes.get_unchecked(cur.node as usize) };
                // The children's references lie in the node's last cache line, which the test does not
                // read: asked for now, it arrives with the boxes rather than after the test (a tenth of
                // the samples of an occlusion ray on dragon waited for it).
                prefetch_at(&n.child);
                let (mut mask, t_near) = test_node::<S, W>(n, &node_ray, t_max_lanes);
                if mask != 0 {
                    let child = |lane: u32, t_near: f32| Entry {
                        node: n.child[lane as usize],
                        count: n.count[lane as usize],
                        t_near,
                    };
                    // SAFETY (the pushes): a node pushes at most W - 1 entries more than it pops,
                    // and only the nodes on the path from the root to the current one have entries
                    // on the stack.
                    let push = |stack: &mut WideStack<'_>, e: Entry| {
                        prefetch_entry(nodes, leaves, &e);
                        stack.push(e);
                    };
                    if !NEAREST_FIRST {
                        cur = child(mask.trailing_zeros(), f32::NEG_INFINITY);
                        mask &= mask - 1;
                        while mask != 0 {
                            push(stack, cur);
                            cur = child(mask.trailing_zeros(), f32::NEG_INFINITY);
                            mask &= mask - 1;
                        }
                        continue;
                    }
                    let hits = mask;
                    let t = S::store(t_near);
                    let entry = |lane: u32| child(lane, t[lane as usize]);
                    let first = entry(mask.trailing_zeros());
                    mask &= mask - 1;
                    if mask == 0 {
                        cur = first;
                        continue;
                    }
                    if mask & (mask - 1) == 0 {
                        let second = entry(mask.trailing_zeros());
                        let (near, far) = if second.t_near < first.t_near {
                            (second, first)
                        } else {
                            (first, second)
                        };
                        push(stack, far);
                        cur = near;
                        continue;
                    }
                    let second = entry(mask.trailing_zeros());
                    mask &= mask - 1;
                    let third = entry(mask.trailing_zeros());
                    mask &= mask - 1;
                    if mask == 0 {
                        // Three, ordered in registers; the nearest is visited at once.
                        let [near, middle, far] = nearest_first([third, second, first]);
                        push(stack, far);
                        push(stack, middle);
                        cur = near;
                        continue;
                    }
                    stack.push_nearest_last::<S, W>(hits, t_near, &t, |lane| {
                        let e = entry(lane);
                        prefetch_entry(nodes, leaves, &e);
                        e
                    });
                }
            } else {
                let (stop, limit) = leaf(cur.node, cur.count);
                if stop {
                    return;
                }
                t_max = limit;
                t_max_lanes = S::splat(limit);
            }
            cur = loop {
                match stack.pop() {
                    Some(e) if !NEAREST_FIRST || e.t_near <= t_max => break e,
                    Some(_) => {}
                    None => return,
                }
            };
        }
    })
}

/// Asks for the memory of an entry pushed for later: every child visited later than its siblings is
/// asked for as soon as it is known, so it has arrived when it pops (about a third faster on dragon,
/// whose tree is far bigger than the cache). The child visited next is not: it is read at once.
#[inline(always)]
fn prefetch_entry<N, L>(nodes: &[N], leaves: &[L], e: &Entry) {
    if e.count == 0 {
        prefetch_at(nodes.as_ptr().wrapping_add(e.node as usize));
    } else {
        prefetch_at(leaves.as_ptr().wrapping_add(e.node as usize));
    }
}

/// The closest hit (distance, barycentrics) and the block lane of its triangle (`packet * P + lane`)
/// with node lanes `NS` and block lanes `TS`.
///
/// # Safety
/// The CPU must support `NS` and `TS`; `nodes` must not be empty and the ray must be valid.
#[inline(always)]
pub(crate) unsafe fn closest<NS: Simd<W>, TS: Simd<P>, const W: usize, const P: usize>(
    nodes: &[WideNode<W>],
    packets: &[TriPacket<P>],
    depth: u32,
    ray: &Ray,
) -> Option<(TriangleHit, u32)> {
    let block_ray = PacketRay::for_ray::<TS, P>(ray);
    let t_min = TS::splat(ray.t_min);
    let mut best: Option<(TriangleHit, u32)> = None;
    let mut t_max = ray.t_max;
    traverse::<NS, _, W, true>(nodes, packets, depth, ray, |first, count| {
        for (k, packet) in blocks(packets, first, count).iter().enumerate() {
            let hits = test_block::<TS, P>(packet, &block_ray, t_min, TS::splat(t_max));
            if hits.mask != 0 {
                let (lane, hit) = hits.nearest::<TS, P>();
                t_max = hit.t;
                best = Some((hit, (first as usize + k) as u32 * P as u32 + lane as u32));
            }
        }
        (false, t_max)
    });
    best
}

/// True when any triangle is hit; stops at the first block with a hit.
///
/// # Safety
/// As for [`closest`].
#[inline(always)]
pub(crate) unsafe fn any<NS: Simd<W>, TS: Simd<P>, const W: usize, const P: usize>(
    nodes: &[WideNode<W>],
    packets: &[TriPacket<P>],
    depth: u32,
    ray: &Ray,
) -> bool {
    let block_ray = PacketRay::for_ray::<TS, P>(ray);
    let (t_min, t_max) = (TS::splat(ray.t_min), TS::splat(ray.t_max));
    let mut found = false;
    traverse::<NS, _, W, false>(nodes, packets, depth, ray, |first, count| {
        found = blocks(packets, first, count)
            .iter()
            .any(|packet| test_block::<TS, P>(packet, &block_ray, t_min, t_max).mask != 0);
        (found, ray.t_max)
    });
    found
}

/// The blocks of a leaf.
#[inline(always)]
fn blocks<const P: usize>(packets: &[TriPacket<P>], first: u32, count: u32) -> &[TriPacket<P>] {
    let range = first as usize..(first + count) as usize;
    debug_assert!(range.end <= packets.len());
    // SAFETY: the collapse writes leaves over blocks that exist.
    unsafe { packets.get_unchecked(range) }
}

#[cfg(test)]
mod tests {
    use super::super::lanes::Scalar;
    use super::*;
    use crate::test_rng::slab_cases;

    /// Lane by lane, the node test equals [`Ray::slab`] (hit or miss, and the entry distance bit for
    /// bit) in every octant, with zero and negative-zero direction components: the octant table
    /// names the rows the canonical test reads.
    unsafe fn node_test_matches_slab<S: Simd<8>>() {
        let mut hits = 0;
        for (i, (ray, a, b, limit)) in slab_cases(5, 20_000).enumerate() {
            let mut node = WideNode::<8>::empty();
            let (la, lb) = (i % 8, (i + 3) % 8);
            node.set(la, &a, 0, 0);
            node.set(lb, &b, 0, 0);
            let (mask, t_near) =
                test_node::<S, 8>(&node, &NodeRay::new::<S, 8>(&ray), S::splat(limit));
            let t_near = S::store(t_near);
            for (lane, t_near) in t_near.into_iter().enumerate() {
                let bounds = node.lane_bounds(lane);
                let [x0, y0, z0] = bounds.min.to_array();
                let [x1, y1, z1] = bounds.max.to_array();
                let expected = ray.slab(&[x0, y0, z0, 0.0, x1, y1, z1, 0.0], limit);
                assert_eq!(
                    mask & (1 << lane) != 0,
                    expected.is_some(),
                    "{ray:?} {bounds:?}"
                );
                if let Some((t, _)) = expected {
                    assert_eq!(t_near.to_bits(), t.to_bits(), "{ray:?} {bounds:?}");
                    hits += 1;
                }
            }
            assert_eq!(mask & !((1 << la) | (1 << lb)), 0, "an empty lane was hit");
        }
        assert!(hits > 500, "only {hits} hits");
    }

    #[test]
    fn node_test_equals_the_canonical_slab_test_on_every_path() {
        // SAFETY: the scalar lanes run anywhere; SSE is part of the x86-64 baseline; AVX2 only
        // where detected.
        unsafe {
            node_test_matches_slab::<Scalar>();
            #[cfg(target_arch = "x86_64")]
            {
                node_test_matches_slab::<super::super::lanes_x86::SsePair>();
                if crate::wide::SimdPath::Avx2.is_available() {
                    node_test_matches_slab::<super::super::lanes_x86::Avx8>();
                }
            }
        }
    }

    #[test]
    fn octant_rows_name_the_near_and_far_planes() {
        for (octant, rows) in OctantRows::<8>::NEAR.into_iter().enumerate() {
            for (axis, row) in rows.into_iter().enumerate() {
                let negative = (octant >> axis) & 1 == 1;
                let (min_row, max_row) = (axis * 32, (axis + 3) * 32);
                let (near, far) = if negative {
                    (max_row, min_row)
                } else {
                    (min_row, max_row)
                };
                let found = (row, OctantRows::<8>::far(axis, row));
                assert_eq!(found, (near, far));
            }
        }
    }
}
