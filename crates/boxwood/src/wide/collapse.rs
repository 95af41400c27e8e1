//! From the canonical binary tree to a `W`-wide one whose leaves are blocks of `P` triangles.
//!
//! Each wide node takes the children of a binary node and, while it has room, opens (replaces by its two
//! children) the child with the largest surface area, as Embree's collapse does. Which binary subtrees
//! end as leaves is decided bottom-up with the SAH of the *wide* tree: a subtree becomes one leaf when
//! testing its triangles as `ceil(n / P)` blocks costs less than a wide node over what opening it would
//! give. So the cost of the packing (half-empty blocks cost as much as full ones) is part of the decision.
//!
//! The layout is that of a depth-first walk which numbers a node's interior children together when it
//! meets the node and then descends into the last of them first. So every wide subtree's descendants,
//! and its blocks, are one contiguous run of the output whose length the plan knows: the output is
//! allocated once and large subtrees fill their own runs in parallel, with the same result on any number
//! of threads.

use std::sync::atomic::{AtomicU32, Ordering};

use glam::Vec3;

use super::node::WideNode;
use super::packet::TriPacket;
use crate::parallel::{join, map_indices};
use crate::prefetch::prefetch;
use crate::{Bvh, TriangleMesh};

/// SAH weight of one wide-node test.
pub(super) const NODE_COST: f32 = 1.0;
/// SAH weight of one block test (`P` triangles at once).
pub(super) const BLOCK_COST: f32 = 1.0;
/// Interior binary subtrees become leaves only up to this many blocks; binary leaves always stay leaves.
const MAX_LEAF_BLOCKS: usize = 2;
/// Binary (plan) or wide (fill) levels near the root that split their subtrees into parallel tasks;
/// below them, and in subtrees of fewer than [`MIN_PARALLEL_BLOCKS`] blocks, the work is sequential.
const PARALLEL_LEVELS: u32 = 12;
const MIN_PARALLEL_BLOCKS: u32 = 1024;
/// Elements per task of the parallel first writes of the outputs.
const INIT_CHUNK: usize = 8192;

/// A wide tree: nodes (root first), triangle blocks, and depth (edges from the root to the deepest node).
pub(crate) struct Collapsed<const W: usize, const P: usize> {
    pub nodes: Vec<WideNode<W>>,
    pub packets: Vec<TriPacket<P>>,
    pub depth: u32,
}

/// What the plan decided for one binary node.
#[derive(Clone, Copy, Default)]
struct Decision {
    /// SAH cost of the wide subtree (or leaf) made from it.
    cost: f32,
    prims: u32,
    as_leaf: bool,
    /// Blocks of its subtree.
    blocks: u32,
    /// Wide nodes below the one made from it (0 for a leaf).
    nodes_below: u32,
}

/// One [`Decision`] per binary node, and its half area. Subtrees are planned in parallel, each writing
/// only its own nodes' slots, so the slots are atomics (plain loads and stores on x86-64) rather than a
/// locked array.
struct Plan {
    slots: Vec<[AtomicU32; 5]>,
}

/// The high bit of the blocks slot holds `as_leaf` (a tree has fewer than 2^31 blocks: `u32` prim ids).
const LEAF_BIT: u32 = 1 << 31;

impl Plan {
    fn get(&self, node: usize) -> Decision {
        let [cost, prims, blocks, nodes_below, _] = self.slots[node]
            .each_ref()
            .map(|s| s.load(Ordering::Relaxed));
        Decision {
            cost: f32::from_bits(cost),
            prims,
            as_leaf: blocks & LEAF_BIT != 0,
            blocks: blocks & !LEAF_BIT,
            nodes_below,
        }
    }

    /// Records the decision for `node`, whose half area is `area`.
    fn set(&self, node: usize, d: Decision, area: f32) {
        let blocks = d.blocks | if d.as_leaf { LEAF_BIT } else { 0 };
        let values = [
            d.cost.to_bits(),
            d.prims,
            blocks,
            d.nodes_below,
            area.to_bits(),
        ];
        for (slot, value) in self.slots[node].iter().zip(values) {
            slot.store(value, Ordering::Relaxed);
        }
    }

    /// The half area of a decided node that a wide node can open (not a leaf), `None` for a leaf.
    fn openable_area(&self, node: usize) -> Option<f32> {
        let [.., blocks, _, area] = &self.slots[node];
        (blocks.load(Ordering::Relaxed) & LEAF_BIT == 0)
            .then(|| f32::from_bits(area.load(Ordering::Relaxed)))
    }

    /// The binary nodes a wide node over `node` gets as children: start with its two children, then open
    /// the largest-area child that is not a leaf until there are `W` (or nothing is left to open).
    fn children<const W: usize>(&self, bvh: &Bvh, node: usize) -> ([usize; W], usize) {
        let nodes = bvh.nodes();
        let first = nodes[node].first as usize;
        let mut set = [0usize; W];
        // Each child's area when it can be opened, `None` for a leaf: computed once per child.
        let mut openable = [None; W];
        let entry = |c: usize| self.openable_area(c);
        (set[0], set[1]) = (first, first + 1);
        (openable[0], openable[1]) = (entry(first), entry(first + 1));
        let mut len = 2;
        while len < W {
            // The largest area, the last of equals (as `Iterator::max_by`).
            let mut widest: Option<(usize, f32)> = None;
            for (i, area) in openable[..len].iter().enumerate() {
                if let Some(a) = *area {
                    if widest.is_none_or(|(_, w)| a.total_cmp(&w).is_ge()) {
                        widest = Some((i, a));
                    }
                }
            }
            let Some((i, _)) = widest else { break };
            let opened = nodes[set[i]].first as usize;
            (set[i], set[len]) = (opened, opened + 1);
            (openable[i], openable[len]) = (entry(opened), entry(opened + 1));
            len += 1;
        }
        (set, len)
    }
}

fn half_area(bvh: &Bvh, node: usize) -> f32 {
    bvh.nodes()[node].bounds().half_area()
}

fn leaf_cost<const P: usize>(area: f32, prims: u32) -> f32 {
    area * BLOCK_COST * (prims as usize).div_ceil(P) as f32
}

/// Decides `node` once its children (and the nodes opening them reaches) are decided.
fn decide<const W: usize, const P: usize>(plan: &Plan, bvh: &Bvh, node: usize) {
    let n = &bvh.nodes()[node];
    let area = half_area(bvh, node);
    let leaf = |prims: u32| Decision {
        cost: leaf_cost::<P>(area, prims),
        prims,
        as_leaf: true,
        blocks: (prims as usize).div_ceil(P) as u32,
        nodes_below: 0,
    };
    if n.is_leaf() {
        plan.set(node, leaf(n.count), area);
        return;
    }
    let first = n.first as usize;
    let prims = plan.get(first).prims + plan.get(first + 1).prims;
    // One block costs its area, which no wide node over the subtree undercuts (it costs that area, at
    // a node cost no lower, and its lanes on top): the comparison below would choose the leaf, so the
    // opening is not worked out.
    if prims as usize <= P && BLOCK_COST <= NODE_COST {
        plan.set(node, leaf(prims), area);
        return;
    }
    let (children, len) = plan.children::<W>(bvh, node);
    let lanes = children[..len].iter().map(|&c| plan.get(c));
    let wide = area * NODE_COST + lanes.clone().map(|d| d.cost).sum::<f32>();
    let as_leaf = prims as usize <= MAX_LEAF_BLOCKS * P && leaf_cost::<P>(area, prims) <= wide;
    let decision = if as_leaf {
        leaf(prims)
    } else {
        Decision {
            cost: wide,
            prims,
            as_leaf,
            blocks: lanes.clone().map(|d| d.blocks).sum(),
            nodes_below: lanes
                .filter(|d| !d.as_leaf)
                .map(|d| 1 + d.nodes_below)
                .sum(),
        }
    };
    plan.set(node, decision, area);
}

/// Decides every node of the subtree at `root`, children before parents: in parallel near the root
/// (each task owns a subtree, and a node is decided after the join of its children's tasks), then
/// sequentially with an explicit stack, so deep trees cannot overflow the call stack.
fn plan_subtree<const W: usize, const P: usize>(plan: &Plan, bvh: &Bvh, root: usize, level: u32) {
    let n = &bvh.nodes()[root];
    if level < PARALLEL_LEVELS && !n.is_leaf() {
        let first = n.first as usize;
        join(
            || plan_subtree::<W, P>(plan, bvh, first, level + 1),
            || plan_subtree::<W, P>(plan, bvh, first + 1, level + 1),
        );
        decide::<W, P>(plan, bvh, root);
        return;
    }
    // (node, whether its children are decided)
    let mut stack = vec![(root, false)];
    while let Some((i, children_done)) = stack.pop() {
        let n = &bvh.nodes()[i];
        if n.is_leaf() || children_done {
            decide::<W, P>(plan, bvh, i);
        } else {
            // The left child pops first: its subtree follows the children pair in memory and the
            // right one's follows it, so the walk reads the nodes forwards (right first, it jumped
            // back and forth between subtrees, and most of the plan's time was spent waiting for
            // nodes).
            stack.extend([
                (i, true),
                (n.first as usize + 1, false),
                (n.first as usize, false),
            ]);
        }
    }
}

/// Where one wide subtree goes: the node itself, the run of its descendants (global index `base`) and
/// the run of its blocks (global index `first_block`).
struct Target<'a, const W: usize, const P: usize> {
    binary: usize,
    node: &'a mut WideNode<W>,
    below: &'a mut [WideNode<W>],
    base: u32,
    blocks: &'a mut [TriPacket<P>],
    first_block: u32,
    depth: u32,
}

struct Collapser<'a, const W: usize, const P: usize> {
    bvh: &'a Bvh,
    mesh: &'a TriangleMesh,
    plan: Plan,
}

impl<const W: usize, const P: usize> Collapser<'_, W, P> {
    /// The wide node over `binary`: interior lanes numbered from `first_child` in lane order, leaf lanes
    /// packed into the front of `blocks` (global index `first_block`) in lane order. Also its interior
    /// children, and the blocks it used.
    fn make_node(
        &self,
        binary: usize,
        first_child: u32,
        blocks: &mut [TriPacket<P>],
        first_block: u32,
    ) -> (WideNode<W>, [usize; W], usize, usize) {
        let (children, len) = self.plan.children::<W>(self.bvh, binary);
        let mut decisions = [Decision::default(); W];
        let mut leaves = [0usize; W];
        let mut leaf_count = 0;
        for (&c, d) in children[..len].iter().zip(&mut decisions) {
            *d = self.plan.get(c);
            leaves[leaf_count] = c;
            leaf_count += usize::from(d.as_leaf);
        }
        self.prefetch_leaves(&leaves[..leaf_count]);
        let mut node = WideNode::empty();
        let mut interior = [0usize; W];
        let (mut interior_len, mut used) = (0, 0);
        for (lane, (&c, d)) in children[..len].iter().zip(&decisions).enumerate() {
            let bounds = self.bvh.nodes()[c].bounds();
            if d.as_leaf {
                let count = d.blocks as usize;
                self.pack_leaf(c, &mut blocks[used..used + count]);
                node.set(lane, &bounds, first_block + used as u32, d.blocks);
                used += count;
            } else {
                node.set(lane, &bounds, first_child + interior_len as u32, 0);
                interior[interior_len] = c;
                interior_len += 1;
            }
        }
        (node, interior, interior_len, used)
    }

    /// Packs the triangles of the binary subtree at `binary` (a leaf of the wide tree), in BVH order
    /// (left subtree first), `P` to a block, into `out` (exactly its blocks).
    fn pack_leaf(&self, binary: usize, out: &mut [TriPacket<P>]) {
        let mut lane_buf = [(0u32, [Vec3::ZERO; 3]); P];
        let (mut lanes, mut next) = (0, 0);
        self.for_each_prim(binary, |id| {
            lane_buf[lanes] = (id, self.mesh.triangle(id as usize));
            lanes += 1;
            if lanes == P {
                out[next] = TriPacket::pack(&lane_buf);
                (lanes, next) = (0, next + 1);
            }
        });
        if lanes > 0 {
            out[next] = TriPacket::pack(&lane_buf[..lanes]);
        }
    }

    /// Asks for what packing the wide leaves `leaves` (binary nodes) reads from the mesh: the
    /// triangles lie in tree order, scattered over the mesh, and a profile of the collapse had a third
    /// of `pack_leaf`'s samples on the load of a triangle's vertex indices. So all the leaves'
    /// indices are asked for at once, then (once they arrive) their vertices, rather than one
    /// triangle's chain of loads at a time.
    fn prefetch_leaves(&self, leaves: &[usize]) {
        let (indices, positions) = (self.mesh.indices(), self.mesh.positions());
        for &c in leaves {
            self.for_each_prim(c, |id| prefetch(indices, id as usize));
        }
        for &c in leaves {
            self.for_each_prim(c, |id| {
                for &v in &indices[id as usize] {
                    prefetch(positions, v as usize);
                }
            });
        }
    }

    /// Calls `f` with each primitive of the binary subtree at `binary` (a leaf of the wide tree), in
    /// BVH order (left subtree first).
    #[inline(always)]
    fn for_each_prim(&self, binary: usize, mut f: impl FnMut(u32)) {
        let (nodes, ids) = (self.bvh.nodes(), self.bvh.prim_indices());
        // An interior wide leaf holds at most `MAX_LEAF_BLOCKS * P` triangles (`P <= 8`), so fewer
        // binary nodes than that wait on the stack at any time.
        let mut stack = [0usize; MAX_LEAF_BLOCKS * 8];
        let mut depth = 1;
        stack[0] = binary;
        while depth > 0 {
            depth -= 1;
            let n = &nodes[stack[depth]];
            if n.is_leaf() {
                ids[n.first as usize..(n.first + n.count) as usize]
                    .iter()
                    .for_each(|&id| f(id));
            } else {
                stack[depth] = n.first as usize + 1;
                stack[depth + 1] = n.first as usize;
                depth += 2;
            }
        }
    }

    /// Fills `t` one node at a time in the layout's order; returns the depth of its deepest node.
    fn fill_sequential(&self, t: Target<'_, W, P>) -> u32 {
        let (mut next_node, mut next_block) = (0usize, 0usize);
        let mut deepest = t.depth;
        // (binary node, its slot in `t.below`, or `None` for `t.node`, depth)
        let mut stack = vec![(t.binary, None, t.depth)];
        while let Some((binary, slot, depth)) = stack.pop() {
            deepest = deepest.max(depth);
            let first_child = t.base + next_node as u32;
            let first_block = t.first_block + next_block as u32;
            let (node, interior, len, used) = self.make_node(
                binary,
                first_child,
                &mut t.blocks[next_block..],
                first_block,
            );
            next_block += used;
            match slot {
                None => *t.node = node,
                Some(s) => t.below[s] = node,
            }
            for &c in &interior[..len] {
                stack.push((c, Some(next_node), depth + 1));
                next_node += 1;
            }
        }
        deepest
    }

    /// Fills `t`, splitting large subtrees near the root into parallel tasks over their own runs.
    fn fill(&self, t: Target<'_, W, P>, level: u32) -> u32 {
        if level >= PARALLEL_LEVELS || self.plan.get(t.binary).blocks < MIN_PARALLEL_BLOCKS {
            return self.fill_sequential(t);
        }
        let (node, interior, len, used) = self.make_node(t.binary, t.base, t.blocks, t.first_block);
        *t.node = node;
        let (slots, mut below) = t.below.split_at_mut(len);
        let mut blocks = &mut t.blocks[used..];
        let (mut base, mut first_block) = (t.base + len as u32, t.first_block + used as u32);
        // The last interior child's run comes first.
        let mut tasks = Vec::with_capacity(len);
        for (slot, &c) in slots.iter_mut().zip(&interior[..len]).rev() {
            let d = self.plan.get(c);
            let (own_below, rest) = std::mem::take(&mut below).split_at_mut(d.nodes_below as usize);
            let (own_blocks, rest_blocks) =
                std::mem::take(&mut blocks).split_at_mut(d.blocks as usize);
            tasks.push(Target {
                binary: c,
                node: slot,
                below: own_below,
                base,
                blocks: own_blocks,
                first_block,
                depth: t.depth + 1,
            });
            (below, blocks) = (rest, rest_blocks);
            base += d.nodes_below;
            first_block += d.blocks;
        }
        self.fill_all(tasks, level + 1).max(t.depth)
    }

    /// [`Self::fill`] of every task, in parallel; the deepest depth.
    fn fill_all(&self, mut tasks: Vec<Target<'_, W, P>>, level: u32) -> u32 {
        if tasks.len() <= 1 {
            return tasks.pop().map_or(0, |t| self.fill(t, level));
        }
        let second = tasks.split_off(tasks.len() / 2);
        let (a, b) = join(
            || self.fill_all(tasks, level),
            || self.fill_all(second, level),
        );
        a.max(b)
    }
}

/// Collapses `bvh` (built over `mesh`'s triangles) into a `W`-wide tree with blocks of `P` triangles.
/// A tree that is a single leaf gets a root with that leaf as its only child.
pub(crate) fn collapse<const W: usize, const P: usize>(
    bvh: &Bvh,
    mesh: &TriangleMesh,
) -> Collapsed<W, P> {
    if bvh.is_empty() {
        return Collapsed {
            nodes: Vec::new(),
            packets: Vec::new(),
            depth: 0,
        };
    }
    // The outputs are tens of megabytes: first written by both threads, which share the page faults.
    let plan = Plan {
        slots: map_indices(bvh.nodes().len(), INIT_CHUNK, |_| Default::default()),
    };
    plan_subtree::<W, P>(&plan, bvh, 0, 0);
    let c = Collapser::<W, P> { bvh, mesh, plan };
    let root = c.plan.get(0);
    let empty_packet = TriPacket::pack(&[]);
    let mut packets = map_indices(root.blocks as usize, INIT_CHUNK, |_| empty_packet);
    let mut nodes = map_indices(1 + root.nodes_below as usize, INIT_CHUNK, |_| {
        WideNode::empty()
    });
    if root.as_leaf {
        c.pack_leaf(0, &mut packets);
        nodes[0].set(0, &bvh.nodes()[0].bounds(), 0, root.blocks);
        return Collapsed {
            nodes,
            packets,
            depth: 0,
        };
    }
    let (node, below) = nodes.split_first_mut().expect("one node at least");
    let target = Target {
        binary: 0,
        node,
        below,
        base: 1,
        blocks: &mut packets,
        first_block: 0,
        depth: 0,
    };
    let depth = c.fill(target, 0);
    Collapsed {
        nodes,
        packets,
        depth,
    }
}
