//! The packet traversal: a whole [`RayPacket`] walks the wide tree together. Each node tests all its
//! children against the packet's interval bounds at once (conservative: a child is dropped only when no
//! ray of the packet would enter it), children are visited nearest first by their lower entry bound,
//! entries beyond the largest limit of the live rays are dropped, and at a leaf each ray's own slab test
//! picks the rays that go on to the triangle blocks: runs of several rays tested together against one
//! triangle at a time (`packet_leaf.rs`), the others one ray at a time by the single-ray block test
//! ([`test_block`]), both with the single-ray test's operations, so every hit is the single-ray hit bit
//! for bit.

use std::marker::PhantomData;
use std::mem::MaybeUninit;

use super::lanes::Simd;
use super::node::WideNode;
use super::packet::{test_block, PacketRay, TriPacket};
use super::packet_leaf::{any_in_leaf, closest_in_leaf, dense_rays};
use super::ray_packet::{rays_entering, test_node_packet, PacketBounds, RayPacket, PACKET_SIZE};
use super::stack::{stack_buffer, WideStack, INLINE};
use crate::geometry::{TriangleHit, WatertightRay};
use crate::prefetch::prefetch;

/// A node or leaf still to visit: as the single-ray traversal's entry, plus where its box lives (lane
/// `lane` of node `parent`), which the leaf's per-ray filter reads.
#[derive(Clone, Copy)]
struct PacketEntry {
    node: u32,
    count: u32,
    t_near: f32,
    parent: u32,
    lane: u32,
}

/// What a leaf did to the packet: the rays still live and whether any limit shrank.
struct LeafOutcome {
    alive: u64,
    limits_changed: bool,
}

/// What a query does at a leaf with one ray, or with runs of rays tested `W` at a time. A trait rather
/// than a closure: a closure would not inherit the CPU features of the SIMD path's entry point, and its
/// vector operations would not inline.
trait RayAtLeaf<const W: usize, const P: usize> {
    /// Ray `r` of `packet` against `leaf`'s blocks; true when its limit shrank.
    ///
    /// # Safety
    /// The CPU must support the lane types of the implementation.
    unsafe fn visit(&mut self, leaf: &[TriPacket<P>], packet: &mut RayPacket, r: usize) -> bool;

    /// The rays of `rays`, in dense runs ([`dense_rays`]), against `leaf`'s triangles; true when a
    /// limit shrank.
    ///
    /// # Safety
    /// The CPU must support the lane types of the implementation.
    unsafe fn visit_runs(
        &mut self,
        leaf: &[TriPacket<P>],
        packet: &mut RayPacket,
        rays: u64,
    ) -> bool;

    /// The rays still live.
    fn alive(&self, packet: &RayPacket) -> u64;
}

/// A query over the blocks of a tree.
struct Leaves<'a, Q, const W: usize, const P: usize> {
    blocks: &'a [TriPacket<P>],
    query: Q,
}

impl<Q: RayAtLeaf<W, P>, const W: usize, const P: usize> Leaves<'_, Q, W, P> {
    /// The blocks `first .. first + count` against each live ray of `rays`, which enter their box:
    /// runs of `W` rays with several of them together, the others ray by ray.
    ///
    /// # Safety
    /// The CPU must support the lane types of `Q`.
    #[inline(always)]
    unsafe fn visit(
        &mut self,
        packet: &mut RayPacket,
        first: u32,
        count: u32,
        rays: u64,
    ) -> LeafOutcome {
        let leaf = &self.blocks[first as usize..(first + count) as usize];
        let dense = dense_rays::<W>(packet, rays);
        let mut limits_changed = dense != 0 && self.query.visit_runs(leaf, packet, dense);
        let mut m = rays & !dense;
        while m != 0 {
            let r = m.trailing_zeros() as usize;
            m &= m - 1;
            limits_changed |= self.query.visit(leaf, packet, r);
        }
        LeafOutcome {
            alive: self.query.alive(packet),
            limits_changed,
        }
    }
}

/// Visits the leaves the packet reaches with the live rays that enter each leaf's box; stops when no
/// ray is live. With `NEAREST_FIRST` the children of a node are visited by increasing entry bound;
/// without it (any hit) in lane order.
///
/// # Safety
/// The CPU must support `S` and the lane types of `leaves`.
#[inline(always)]
unsafe fn traverse_packet<S: Simd<W>, const W: usize, const P: usize, const NEAREST_FIRST: bool>(
    nodes: &[WideNode<W>],
    depth: u32,
    packet: &mut RayPacket,
    leaves: &mut Leaves<impl RayAtLeaf<W, P>, W, P>,
) {
    if nodes.is_empty() {
        return;
    }
    let bounds = PacketBounds::new::<S, W>(packet);
    let mut alive = packet.lanes();
    let mut t_max = packet.t_max_high::<S, W>();
    // Each level leaves at most W - 1 siblings behind.
    let needed = (depth as usize + 1) * (W - 1) + 2;
    let mut inline = [const { MaybeUninit::<PacketEntry>::uninit() }; INLINE];
    let mut heap = Vec::new();
    let mut stack = WideStack::over(stack_buffer(needed, &mut inline, &mut heap));
    // SAFETY (every push): the stack holds `needed` entries, more than the traversal ever keeps.
    stack.push(PacketEntry {
        node: 0,
        count: 0,
        t_near: f32::NEG_INFINITY,
        parent: 0,
        lane: 0,
    });
    while let Some(e) = stack.pop() {
        if e.t_near > t_max {
            continue;
        }
        if e.count > 0 {
            let box_ = nodes[e.parent as usize].lane_bounds(e.lane as usize);
            let rays = rays_entering::<S, W>(packet, alive, &box_);
            if rays == 0 {
                continue;
            }
            let outcome = leaves.visit(packet, e.node, e.count, rays);
            alive = outcome.alive;
            if alive == 0 {
                return;
            }
            if outcome.limits_changed {
                t_max = packet.t_max_high::<S, W>();
            }
            continue;
        }
        let n = &nodes[e.node as usize];
        let (mask, t_near_lanes) =
            test_node_packet::<S, W>(&n.bounds, &bounds, &packet.near, &packet.far, t_max);
        let t_near = S::store(t_near_lanes);
        let entry = |lane: u32| {
            let lane = lane as usize;
            let (child, count) = (n.child[lane], n.count[lane]);
            if count == 0 {
                prefetch(nodes, child as usize);
            } else {
                prefetch(leaves.blocks, child as usize);
            }
            PacketEntry {
                node: child,
                count,
                t_near: t_near[lane],
                parent: e.node,
                lane: lane as u32,
            }
        };
        if NEAREST_FIRST {
            // Nearest last, so it pops first.
            stack.push_nearest_last::<S, W>(mask, t_near_lanes, &t_near, entry);
        } else {
            let mut rest = mask;
            while rest != 0 {
                stack.push(entry(rest.trailing_zeros()));
                rest &= rest - 1;
            }
        }
    }
}

/// The closest hit in `blocks` of one ray below `t_max`, which shrinks to each hit found.
#[inline(always)]
unsafe fn closest_in_blocks<S: Simd<P>, const P: usize>(
    blocks: &[TriPacket<P>],
    ray: &WatertightRay,
    t_min: f32,
    t_max: &mut f32,
    best: &mut Option<(TriangleHit, u32)>,
) -> bool {
    let ray = PacketRay::new::<S, P>(ray);
    let t_min = S::splat(t_min);
    let mut found = false;
    for block in blocks {
        let hits = test_block::<S, P>(block, &ray, t_min, S::splat(*t_max));
        if hits.mask != 0 {
            let (lane, hit) = hits.nearest::<S, P>();
            *t_max = hit.t;
            *best = Some((hit, block.prims[lane]));
            found = true;
        }
    }
    found
}

/// True when one ray hits any triangle of `blocks` strictly between its limits.
#[inline(always)]
unsafe fn any_in_blocks<S: Simd<P>, const P: usize>(
    blocks: &[TriPacket<P>],
    ray: &WatertightRay,
    t_min: f32,
    t_max: f32,
) -> bool {
    let ray = PacketRay::new::<S, P>(ray);
    let (t_min, t_max) = (S::splat(t_min), S::splat(t_max));
    blocks
        .iter()
        .any(|block| test_block::<S, P>(block, &ray, t_min, t_max).mask != 0)
}

/// The closest-hit query: each entering ray's closest hit in the blocks, its limit shrunk to it; runs
/// on lanes `NS`, single rays on lanes `TS`.
struct Closest<NS, TS> {
    lanes: PhantomData<(NS, TS)>,
    best: [Option<(TriangleHit, u32)>; PACKET_SIZE],
}

impl<NS: Simd<W>, TS: Simd<P>, const W: usize, const P: usize> RayAtLeaf<W, P> for Closest<NS, TS> {
    #[inline(always)]
    unsafe fn visit(&mut self, leaf: &[TriPacket<P>], packet: &mut RayPacket, r: usize) -> bool {
        let (ray, t_min) = (&packet.watertight[r], packet.t_min[r]);
        closest_in_blocks::<TS, P>(leaf, ray, t_min, &mut packet.t_max[r], &mut self.best[r])
    }

    #[inline(always)]
    unsafe fn visit_runs(
        &mut self,
        leaf: &[TriPacket<P>],
        packet: &mut RayPacket,
        rays: u64,
    ) -> bool {
        closest_in_leaf::<NS, W, P>(leaf, packet, rays, &mut self.best)
    }

    #[inline(always)]
    fn alive(&self, packet: &RayPacket) -> u64 {
        packet.lanes()
    }
}

/// The any-hit query: an entering ray that hits a triangle is done; lanes as [`Closest`].
struct Any<NS, TS> {
    lanes: PhantomData<(NS, TS)>,
    alive: u64,
}

impl<NS: Simd<W>, TS: Simd<P>, const W: usize, const P: usize> RayAtLeaf<W, P> for Any<NS, TS> {
    #[inline(always)]
    unsafe fn visit(&mut self, leaf: &[TriPacket<P>], packet: &mut RayPacket, r: usize) -> bool {
        let (ray, t_min, t_max) = (&packet.watertight[r], packet.t_min[r], packet.t_max[r]);
        if any_in_blocks::<TS, P>(leaf, ray, t_min, t_max) {
            self.alive &= !(1u64 << r);
        }
        false
    }

    #[inline(always)]
    unsafe fn visit_runs(
        &mut self,
        leaf: &[TriPacket<P>],
        packet: &mut RayPacket,
        rays: u64,
    ) -> bool {
        self.alive &= !any_in_leaf::<NS, W, P>(leaf, packet, rays);
        false
    }

    #[inline(always)]
    fn alive(&self, _: &RayPacket) -> u64 {
        self.alive
    }
}

/// The closest hit of each ray of `packet` into `out`, node lanes `NS`, block lanes `TS`.
///
/// # Safety
/// The CPU must support `NS` and `TS`.
#[inline(always)]
pub(crate) unsafe fn closest_packet<NS: Simd<W>, TS: Simd<P>, const W: usize, const P: usize>(
    nodes: &[WideNode<W>],
    blocks: &[TriPacket<P>],
    depth: u32,
    packet: &mut RayPacket,
    out: &mut [Option<(TriangleHit, u32)>],
) {
    let mut leaves = Leaves {
        blocks,
        query: Closest::<NS, TS> {
            lanes: PhantomData,
            best: [None; PACKET_SIZE],
        },
    };
    traverse_packet::<NS, W, P, true>(nodes, depth, packet, &mut leaves);
    out.copy_from_slice(&leaves.query.best[..packet.len]);
}

/// For each ray of `packet`, whether any triangle is hit; a ray stops at its first hit block and
/// the packet when all have.
///
/// # Safety
/// The CPU must support `NS` and `TS`.
#[inline(always)]
pub(crate) unsafe fn any_packet<NS: Simd<W>, TS: Simd<P>, const W: usize, const P: usize>(
    nodes: &[WideNode<W>],
    blocks: &[TriPacket<P>],
    depth: u32,
    packet: &mut RayPacket,
    out: &mut [bool],
) {
    let mut leaves = Leaves {
        blocks,
        query: Any::<NS, TS> {
            lanes: PhantomData,
            alive: packet.lanes(),
        },
    };
    traverse_packet::<NS, W, P, false>(nodes, depth, packet, &mut leaves);
    write_occluded(leaves.query.alive, out);
}

/// `out[i]` is whether ray `i` is done (its bit of `alive` clear). Out of line: inlined into a SIMD
/// entry point compiled for AVX-512, this loop is vectorised with 512-bit registers, which lower the
/// clock of many Xeons for what follows.
#[inline(never)]
fn write_occluded(alive: u64, out: &mut [bool]) {
    for (i, o) in out.iter_mut().enumerate() {
        *o = alive & (1u64 << i) == 0;
    }
}
