//! Binned SAH for trees with one primitive per leaf, such as a scene's top level (one box per
//! instance), which is rebuilt every frame.
//!
//! The general driver ([`super::top_down`]) serves any leaf size: it keeps slots with gaps for
//! multi-primitive leaves, closes them in a compaction pass, and sorts small nodes for an exact sweep.
//! With one primitive per leaf none of that is needed. A subtree over `n` primitives has exactly
//! `2n - 1` nodes, so every node is written where it stays. Small nodes are binned like large ones, with
//! fewer bins: at the bottom of the tree, where most nodes are, sorting three axes costs more than the
//! exact sweep gains.

use bytemuck::Zeroable;

use super::binned_sah::{BinnedSplit, Bins};
use super::partition::{count_median, Partition};
use super::prim_ref::{PrimRef, RunBounds};
use super::top_down::{prim_refs, run_bounds, PARALLEL_SUBTREE_MIN};
use super::BuildConfig;
use crate::{parallel, Aabb, Bvh, Node};
use glam::Vec3;

/// Builds with `config.bins` bins at most per node; `config.max_depth` bounds the depth of SAH splits
/// (count medians below it), as in the general driver. The SAH costs do not matter: every leaf holds one
/// primitive.
pub(crate) fn build(boxes: &[Aabb], centroids: &[Vec3], config: &BuildConfig) -> Bvh {
    let n = boxes.len();
    if n == 0 {
        return Bvh::default();
    }
    let mut prims = prim_refs(boxes, centroids);
    let bounds = run_bounds(&prims);
    let mut nodes = vec![Node::zeroed(); 2 * n - 1];
    let (root, descendants) = nodes.split_at_mut(1);
    let task = Task {
        prims: &mut prims,
        first: 0,
        bounds,
        depth: 0,
        slots: descendants,
        slot_base: 1,
    };
    let (root_node, depth) = subtree(config, &mut Bins::default(), task);
    root[0] = root_node;
    let prim_indices = prims.iter().map(|p| p.id).collect();
    Bvh::from_parts_unchecked(nodes, prim_indices, depth)
}

/// A subtree to build: its primitives (at `first` onwards in the final order), their bounds, its
/// root's depth, and the `2n - 2` slots of its descendants (global index `slot_base` onwards).
struct Task<'a> {
    prims: &'a mut [PrimRef],
    first: u32,
    bounds: RunBounds,
    depth: u32,
    slots: &'a mut [Node],
    slot_base: u32,
}

/// Bins per axis for a node of `n` primitives: about one per two primitives, at most `max`.
fn bin_count(n: usize, max: usize) -> usize {
    (n / 2).clamp(2, max)
}

/// Builds a subtree into its slots; returns its root node and the depth of its deepest leaf.
fn subtree(config: &BuildConfig, bins: &mut Bins, task: Task) -> (Node, u32) {
    let Task {
        prims,
        first,
        bounds,
        depth,
        slots,
        slot_base,
    } = task;
    let n = prims.len();
    let node_box = bounds.bounds();
    if n == 1 {
        return (Node::leaf(&node_box, first, 1), depth);
    }
    let partition = split(prims, &bounds, depth, config, bins);
    let nl = partition.left_count;
    let (left_prims, right_prims) = prims.split_at_mut(nl);
    let (pair, descendants) = slots.split_at_mut(2);
    let (left_slots, right_slots) = descendants.split_at_mut(2 * nl - 2);
    let left = Task {
        prims: left_prims,
        first,
        bounds: partition.left,
        depth: depth + 1,
        slots: left_slots,
        slot_base: slot_base + 2,
    };
    let right = Task {
        prims: right_prims,
        first: first + nl as u32,
        bounds: partition.right,
        depth: depth + 1,
        slots: right_slots,
        slot_base: slot_base + 2 * nl as u32,
    };
    let ((left, left_depth), (right, right_depth)) = if n >= PARALLEL_SUBTREE_MIN {
        parallel::join(
            || subtree(config, bins, left),
            || subtree(config, &mut Bins::default(), right),
        )
    } else {
        (subtree(config, bins, left), subtree(config, bins, right))
    };
    pair[0] = left;
    pair[1] = right;
    (
        Node::interior(&node_box, slot_base),
        left_depth.max(right_depth),
    )
}

/// The split of a node of at least two primitives: the cheapest bin boundary, or the count median when
/// the node is too deep or no boundary separates its centroids.
fn split(
    prims: &mut [PrimRef],
    bounds: &RunBounds,
    depth: u32,
    config: &BuildConfig,
    bins: &mut Bins,
) -> Partition {
    let axis = bounds.centroid_bounds().largest_axis();
    if prims.len() == 2 || depth >= config.max_depth {
        return count_median(prims, axis);
    }
    BinnedSplit::find(prims, bounds, bin_count(prims.len(), config.bins), bins)
        .and_then(|s| s.partition(prims))
        .unwrap_or_else(|| count_median(prims, axis))
}
