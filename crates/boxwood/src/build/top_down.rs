//! The top-down driver that every splitting builder shares.
//!
//! Node slots are assigned without coordination between threads: a subtree over `n` primitives has at
//! most `2n - 2` descendants, so a node whose children hold `nl` and `nr` primitives puts its two children
//! in the next two slots, the left subtree in the `2nl - 2` slots after them and the right subtree in the
//! `2nr - 2` after those. Disjoint slices go to the two threads, the layout depends only on the splits,
//! and one final depth-first pass closes the gaps that leaves with several primitives leave behind.

use glam::Vec3;

use super::partition::{count_median, Partition};
use super::prim_ref::{PrimRef, RunBounds};
use super::BuildConfig;
use crate::{parallel, Aabb, Bvh, Node};

/// Below this many primitives a subtree is built by one thread: splitting work finer costs more than it
/// gains.
pub(crate) const PARALLEL_SUBTREE_MIN: usize = 4096;

/// What a builder decides for one node.
pub(crate) enum Decision {
    Leaf,
    Split(Partition),
    /// The builder found no split (for instance all centroids coincide): the driver makes a leaf if the
    /// node is small enough, and splits at the count median otherwise.
    NoSplit,
}

/// A node about to be split.
pub(crate) struct NodeInfo {
    pub bounds: RunBounds,
    pub depth: u32,
}

/// The one thing a builder provides: how to split a node's primitives (partitioning them in place).
pub(crate) trait SplitRule: Sync {
    /// Working memory reused from node to node within one build task (one per thread's subtree).
    type Scratch: Default + Send;

    fn split(
        &self,
        prims: &mut [PrimRef],
        node: &NodeInfo,
        config: &BuildConfig,
        scratch: &mut Self::Scratch,
    ) -> Decision;
}

pub(crate) fn build<R: SplitRule>(
    rule: &R,
    boxes: &[Aabb],
    centroids: &[Vec3],
    config: &BuildConfig,
) -> Bvh {
    let n = boxes.len();
    if n == 0 {
        return Bvh::default();
    }
    let mut prims = prim_refs(boxes, centroids);
    let root = NodeInfo {
        bounds: run_bounds(&prims),
        depth: 0,
    };
    // Zeroed by the allocator (fresh pages need no pass), not by a fill.
    let mut slots: Vec<Node> = bytemuck::zeroed_vec(2 * n - 1);
    let (root_slot, descendants) = slots.split_at_mut(1);
    let task = Task {
        prims: &mut prims,
        first: 0,
        node: root,
        slots: descendants,
        slot_base: 1,
    };
    let (root_node, leaves) = subtree(rule, config, &mut R::Scratch::default(), task);
    root_slot[0] = root_node;
    let (nodes, depth) = compact_with_leaves(&slots, leaves);
    let prim_indices = prims.iter().map(|p| p.id).collect();
    Bvh::from_parts_unchecked(nodes, prim_indices, depth)
}

/// The builders' records of primitives `0..n`, in input order.
pub(crate) fn prim_refs(boxes: &[Aabb], centroids: &[Vec3]) -> Vec<PrimRef> {
    parallel::map_indices(boxes.len(), PARALLEL_PASS_CHUNK, |i| PrimRef {
        min: boxes[i].min.into(),
        max: boxes[i].max.into(),
        centroid: centroids[i],
        id: i as u32,
    })
}

/// Primitives per task of the parallel passes over all primitives: small enough that a scene's
/// thousands of instances are shared between threads.
pub(crate) const PARALLEL_PASS_CHUNK: usize = 2048;

pub(crate) fn run_bounds(prims: &[PrimRef]) -> RunBounds {
    #[cfg(feature = "parallel")]
    {
        use rayon::prelude::*;
        prims
            .par_chunks(PARALLEL_PASS_CHUNK.max(prims.len() / 64))
            .map(RunBounds::of)
            .reduce(|| RunBounds::EMPTY, |a, b| a.union(&b))
    }
    #[cfg(not(feature = "parallel"))]
    {
        RunBounds::of(prims)
    }
}

/// One subtree to build: its primitives (which start at position `first` of the final order), its root's
/// bounds and depth, and the slots for its descendants (global index `slot_base` onwards).
struct Task<'a> {
    prims: &'a mut [PrimRef],
    first: u32,
    node: NodeInfo,
    slots: &'a mut [Node],
    slot_base: u32,
}

/// Builds a subtree, writing its descendants into the task's slots, and returns its root node and
/// its number of leaves.
fn subtree<R: SplitRule>(
    rule: &R,
    config: &BuildConfig,
    scratch: &mut R::Scratch,
    task: Task,
) -> (Node, usize) {
    let Task {
        prims,
        first,
        node,
        slots,
        slot_base,
    } = task;
    let n = prims.len();
    let bounds = node.bounds.bounds();
    let decision = if n == 1 {
        Decision::Leaf
    } else if node.depth >= config.max_depth {
        Decision::NoSplit
    } else {
        rule.split(prims, &node, config, scratch)
    };
    let partition = match decision {
        Decision::Leaf if n <= config.max_leaf_size as usize => {
            return (Node::leaf(&bounds, first, n as u32), 1)
        }
        Decision::Split(p) => p,
        Decision::Leaf | Decision::NoSplit => {
            if n <= config.max_leaf_size as usize {
                return (Node::leaf(&bounds, first, n as u32), 1);
            }
            count_median(prims, node.bounds.centroid_bounds().largest_axis())
        }
    };
    let nl = partition.left_count;
    let (left_prims, right_prims) = prims.split_at_mut(nl);
    let (pair, descendants) = slots.split_at_mut(2);
    let (left_slots, right_slots) = descendants.split_at_mut(2 * nl - 2);
    let depth = node.depth + 1;
    let left = Task {
        prims: left_prims,
        first,
        node: NodeInfo {
            bounds: partition.left,
            depth,
        },
        slots: left_slots,
        slot_base: slot_base + 2,
    };
    let right = Task {
        prims: right_prims,
        first: first + nl as u32,
        node: NodeInfo {
            bounds: partition.right,
            depth,
        },
        slots: right_slots,
        slot_base: slot_base + 2 * nl as u32,
    };
    let ((left, left_leaves), (right, right_leaves)) = if n >= PARALLEL_SUBTREE_MIN {
        // The right half may run on another thread: it gets working memory of its own.
        parallel::join(
            || subtree(rule, config, scratch, left),
            || subtree(rule, config, &mut R::Scratch::default(), right),
        )
    } else {
        (
            subtree(rule, config, scratch, left),
            subtree(rule, config, scratch, right),
        )
    };
    pair[0] = left;
    pair[1] = right;
    (
        Node::interior(&bounds, slot_base),
        left_leaves + right_leaves,
    )
}

/// Renumbers a slot array (root in slot 0, gaps allowed) depth-first into a dense one; returns it and
/// the tree depth.
pub(crate) fn compact(slots: &[Node]) -> (Vec<Node>, u32) {
    compact_with_leaves(slots, slots.iter().filter(|n| n.is_leaf()).count())
}

/// [`compact`] of a tree known to have `leaves` leaves: no pass over every slot to count them (the
/// gaps included, which a fresh build has never touched).
fn compact_with_leaves(slots: &[Node], leaves: usize) -> (Vec<Node>, u32) {
    let mut nodes = Vec::with_capacity(2 * leaves - 1);
    nodes.push(slots[0]);
    let mut stack = vec![(0usize, 0usize, 0u32)];
    let mut depth = 0;
    while let Some((slot, index, d)) = stack.pop() {
        depth = depth.max(d);
        let node = slots[slot];
        if node.is_leaf() {
            continue;
        }
        let children = node.first as usize;
        let new_first = nodes.len();
        nodes.push(slots[children]);
        nodes.push(slots[children + 1]);
        nodes[index].first = new_first as u32;
        stack.push((children + 1, new_first + 1, d + 1));
        stack.push((children, new_first, d + 1));
    }
    (nodes, depth)
}
