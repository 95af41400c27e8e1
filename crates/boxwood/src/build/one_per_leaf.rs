//! Binned SAH for trees with one primitive per leaf, such as a scene's top level (one box per
//! instance), which is rebuilt every frame.
//!
//! The general driver ([`super::top_down`]) serves any leaf size: it keeps slots with gaps for
//! multi-primitive leaves, closes them in a compaction pass, and sorts small nodes for an exact sweep.
//! With one primitive per leaf none of that is needed. A subtree over `n` primitives has exactly
//! `2n - 1` nodes, so every node is written where it stays. Nodes are binned with fewer bins as they get
//! smaller (at the bottom of the tree, where most nodes are, sorting three axes costs more than the
//! exact sweep gains), and the smallest try every split. A binned split is written into a second buffer
//! without branches; the children then partition back into the first.

use super::binned_sah::{Bin, BinnedSplit, Bins};
use super::partition::{count_median, Partition};
use super::prim_ref::{PrimRef, RunBounds};
use super::top_down::{prim_refs, run_bounds};
use super::BuildConfig;
use crate::{parallel, Aabb, Bvh, Node};
use glam::Vec3;

/// Builds with `config.bins` bins at most per node; `config.max_depth` bounds the depth of SAH splits
/// (count medians below it), as in the general driver. The SAH costs do not matter: every leaf holds one
/// primitive.
pub(crate) fn build(boxes: &[Aabb], centroids: &[Vec3], config: &BuildConfig) -> Bvh {
    let mut prims = prim_refs(boxes, centroids);
    let bounds = run_bounds(&prims);
    let mut bvh = Bvh::default();
    build_into(&mut bvh, &mut prims, &mut Vec::new(), bounds, config);
    bvh
}

/// [`build`] over records made by the caller (whose ids become the primitive order), `bounds` being
/// theirs, into `bvh`'s own storage; `spare` is room to partition into. A caller that keeps `bvh`,
/// `prims` and `spare` from one build to the next (a scene's top level) allocates nothing.
pub(crate) fn build_into(
    bvh: &mut Bvh,
    prims: &mut [PrimRef],
    spare: &mut Vec<PrimRef>,
    bounds: RunBounds,
    config: &BuildConfig,
) {
    let n = prims.len();
    if n == 0 {
        *bvh = Bvh::default();
        return;
    }
    // Only the room matters: every pass writes the part it reads back.
    if spare.len() < n {
        *spare = bytemuck::zeroed_vec(n);
    }
    let spare = &mut spare[..n];
    // Nodes are written where they stay: no node array to copy into the tree afterwards.
    bvh.rewrite_nodes(2 * n - 1, n, |nodes, prim_indices| {
        let (root, descendants) = nodes.split_at_mut(1);
        let task = Task {
            prims,
            spare,
            ids: prim_indices,
            first: 0,
            bounds,
            depth: 0,
            slots: descendants,
            slot_base: 1,
        };
        let (root_node, depth) = node(config, &mut Bins::default(), task);
        root[0] = root_node;
        depth
    })
}

/// A subtree to build: its primitives, as much room again to partition them into, the slice of the
/// final primitive order it fills (global index `first` onwards), their bounds, its root's depth, and
/// the `2n - 2` slots of its descendants (global index `slot_base` onwards).
struct Task<'a> {
    prims: &'a mut [PrimRef],
    spare: &'a mut [PrimRef],
    ids: &'a mut [u32],
    first: u32,
    bounds: RunBounds,
    depth: u32,
    slots: &'a mut [Node],
    slot_base: u32,
}

/// Bins per axis for a node of `n` primitives: one per three primitives, at most `max`. One per two
/// gives a SAH cost 0.3 % lower (10,000 scattered instances) for 4 % more work: most nodes are
/// small, and each bin costs the sweep over it.
fn bin_count(n: usize, max: usize) -> usize {
    (n / 3).clamp(2, max)
}

/// Builds a subtree into its slots; returns its root node and the depth of its deepest leaf. Half of
/// all nodes are leaves: they are made here, without the call that a larger subtree costs.
#[inline(always)]
fn node(config: &BuildConfig, bins: &mut Bins, task: Task) -> (Node, u32) {
    if let [prim] = task.prims {
        task.ids[0] = prim.id;
        return (Node::leaf(&task.bounds.bounds(), task.first, 1), task.depth);
    }
    subtree(config, bins, task)
}

/// [`node`] for a task of at least two primitives.
fn subtree(config: &BuildConfig, bins: &mut Bins, task: Task) -> (Node, u32) {
    let Task {
        prims,
        spare,
        ids,
        first,
        bounds,
        depth,
        slots,
        slot_base,
    } = task;
    let n = prims.len();
    // A small subtree is at most `EXHAUSTIVE_MAX - 1` levels deep: below the depth limit, it is
    // built without tasks, partitions or bounds of its children (about half of all interior nodes).
    if n <= EXHAUSTIVE_MAX && depth + EXHAUSTIVE_MAX as u32 <= config.max_depth {
        let height = small_subtree(prims, ids, first, slots, slot_base);
        return (Node::interior(&bounds.bounds(), slot_base), depth + height);
    }
    let node_box = bounds.bounds();
    let (partition, moved) = split(prims, spare, &bounds, depth, config, bins);
    // The children's primitives are where the split left them; the other buffer is their room.
    let (prims, spare) = if moved {
        (spare, prims)
    } else {
        (prims, spare)
    };
    let nl = partition.left_count;
    let (left_prims, right_prims) = prims.split_at_mut(nl);
    let (left_spare, right_spare) = spare.split_at_mut(nl);
    let (left_ids, right_ids) = ids.split_at_mut(nl);
    let (pair, descendants) = slots.split_at_mut(2);
    let (left_slots, right_slots) = descendants.split_at_mut(2 * nl - 2);
    let left = Task {
        prims: left_prims,
        spare: left_spare,
        ids: left_ids,
        first,
        bounds: partition.left,
        depth: depth + 1,
        slots: left_slots,
        slot_base: slot_base + 2,
    };
    let right = Task {
        prims: right_prims,
        spare: right_spare,
        ids: right_ids,
        first: first + nl as u32,
        bounds: partition.right,
        depth: depth + 1,
        slots: right_slots,
        slot_base: slot_base + 2 * nl as u32,
    };
    let ((left, left_depth), (right, right_depth)) = if n >= PARALLEL_SUBTREE_MIN {
        parallel::join(
            || node(config, bins, left),
            || node(config, &mut Bins::default(), right),
        )
    } else {
        (node(config, bins, left), node(config, bins, right))
    };
    pair[0] = left;
    pair[1] = right;
    (
        Node::interior(&node_box, slot_base),
        left_depth.max(right_depth),
    )
}

/// Below this many primitives a subtree is built by one thread. Lower than the general driver's
/// threshold: the subtrees of a scene's few thousand instances are small, and a binned split can send
/// two thirds of them one way, which only finer tasks even out between the threads.
const PARALLEL_SUBTREE_MIN: usize = 1024;

/// A node is binned only along the axes where its centroids spread at least this fraction as far as
/// along the widest (instances on a ground plane: never the vertical, and often one axis only).
/// Against binning all three: 10,000 instances scattered on a plane have a SAH cost 0.2 % higher,
/// for 7 % less work per rebuild (an eighth: +0.0 %, 0 %; a half: +0.04 %, -4 %; the widest only:
/// +1.0 %, -14 %).
const MIN_SPREAD: f32 = 0.7;

/// Nodes of at least this many primitives are partitioned by all threads, in chunks of
/// [`PARALLEL_PARTITION_CHUNK`].
const PARALLEL_PARTITION_MIN: usize = 8192;
const PARALLEL_PARTITION_CHUNK: usize = 2048;

/// Nodes of at most this many primitives try every split into two sides (1 for two primitives, 3 for
/// three, 7 for four): about half the interior nodes, where binning three axes costs more than that.
const EXHAUSTIVE_MAX: usize = 4;

/// The split of a node of at least two primitives: the cheapest of all splits of a small node, in
/// place; the cheapest bin boundary of a larger one, written into `spare` (then `true` comes back); or
/// the count median in place when the node is too deep or no boundary separates its centroids.
fn split(
    prims: &mut [PrimRef],
    spare: &mut [PrimRef],
    bounds: &RunBounds,
    depth: u32,
    config: &BuildConfig,
    bins: &mut Bins,
) -> (Partition, bool) {
    if depth < config.max_depth {
        if prims.len() <= EXHAUSTIVE_MAX {
            let left_count = exhaustive_split(prims);
            let partition = Partition {
                left_count,
                left: RunBounds::of(&prims[..left_count]),
                right: RunBounds::of(&prims[left_count..]),
            };
            return (partition, false);
        }
        let count = bin_count(prims.len(), config.bins);
        if let Some(split) = BinnedSplit::find(prims, bounds, count, bins, MIN_SPREAD) {
            // The root of thousands of instances is split by both threads; below it, the
            // subtrees already run on both.
            if prims.len() >= PARALLEL_PARTITION_MIN {
                if let Some(partition) =
                    split.partition_in_chunks(prims, spare, PARALLEL_PARTITION_CHUNK)
                {
                    return (partition, false);
                }
            } else if let Some(partition) = split.partition_into(prims, spare) {
                return (partition, true);
            }
        }
    }
    let axis = bounds.centroid_bounds().largest_axis();
    (count_median(prims, axis), false)
}

/// Builds the descendants of a node of 2 to [`EXHAUSTIVE_MAX`] primitives into its `2n - 2` slots
/// (global index `slot_base` onwards), splitting each by [`exhaustive_split`], and fills its part of
/// the primitive order (global index `first` onwards); returns the height of its deepest leaf.
fn small_subtree(
    prims: &mut [PrimRef],
    ids: &mut [u32],
    first: u32,
    slots: &mut [Node],
    slot_base: u32,
) -> u32 {
    let nl = exhaustive_split(prims);
    let (left_prims, right_prims) = prims.split_at_mut(nl);
    let (left_ids, right_ids) = ids.split_at_mut(nl);
    let (pair, descendants) = slots.split_at_mut(2);
    let (left_slots, right_slots) = descendants.split_at_mut(2 * nl - 2);
    let (left, left_height) = small_child(left_prims, left_ids, first, left_slots, slot_base + 2);
    let (right, right_height) = small_child(
        right_prims,
        right_ids,
        first + nl as u32,
        right_slots,
        slot_base + 2 * nl as u32,
    );
    pair[0] = left;
    pair[1] = right;
    1 + left_height.max(right_height)
}

/// A child of [`small_subtree`] (same arguments): a leaf, made here without a call of its own, or a
/// smaller subtree; with its height.
#[inline(always)]
fn small_child(
    prims: &mut [PrimRef],
    ids: &mut [u32],
    first: u32,
    slots: &mut [Node],
    slot_base: u32,
) -> (Node, u32) {
    let bounds = prims.iter().fold(Aabb::EMPTY, |b, p| {
        b.union(&Aabb::new(p.min.into(), p.max.into()))
    });
    if let [prim] = prims {
        ids[0] = prim.id;
        return (Node::leaf(&bounds, first, 1), 0);
    }
    let height = small_subtree(prims, ids, first, slots, slot_base);
    (Node::interior(&bounds, slot_base), height)
}

/// The split of 2 to [`EXHAUSTIVE_MAX`] primitives with the least SAH cost, the left side moved to the
/// front in order; returns the left count.
fn exhaustive_split(prims: &mut [PrimRef]) -> usize {
    let n = prims.len();
    debug_assert!((2..=EXHAUSTIVE_MAX).contains(&n));
    if n == 2 {
        // One split only, in the order given: a third of all interior nodes.
        return 1;
    }
    // A split is the bit mask of its left side; the last primitive always goes right, so each split
    // is tried once. Costs are finite (the boxes are) or, for boxes near `f32::MAX`, infinite, in
    // which case the first split stands.
    let goes_left = |mask: u32, i: usize| mask >> i & 1 == 1;
    // Of equal costs, the most even split wins, so equal boxes give a balanced tree.
    let imbalance = |mask: u32| (2 * mask.count_ones() as usize).abs_diff(n);
    let mut best = (f32::INFINITY, 1);
    for mask in 1..1u32 << (n - 1) {
        let (mut left, mut right) = (Bin::EMPTY, Bin::EMPTY);
        for (i, p) in prims.iter().enumerate() {
            if goes_left(mask, i) {
                left.add(p);
            } else {
                right.add(p);
            }
        }
        let cost = left.half_area() * left.count as f32 + right.half_area() * right.count as f32;
        if cost < best.0 || (cost == best.0 && imbalance(mask) < imbalance(best.1)) {
            best = (cost, mask);
        }
    }
    let mask = best.1;
    let mut ordered = [prims[0]; EXHAUSTIVE_MAX];
    let mut k = 0;
    for left_side in [true, false] {
        for (i, p) in prims.iter().enumerate() {
            if goes_left(mask, i) == left_side {
                ordered[k] = *p;
                k += 1;
            }
        }
    }
    prims.copy_from_slice(&ordered[..n]);
    mask.count_ones() as usize
}

#[cfg(test)]
mod tests {
    use super::*;

    fn prims(boxes: &[Aabb]) -> Vec<PrimRef> {
        let centroids: Vec<Vec3> = boxes.iter().map(Aabb::centroid).collect();
        prim_refs(boxes, &centroids)
    }

    fn ids(prims: &[PrimRef]) -> Vec<u32> {
        let mut ids: Vec<u32> = prims.iter().map(|p| p.id).collect();
        ids.sort_unstable();
        ids
    }

    #[test]
    fn small_nodes_split_apart_their_clusters() {
        let unit = |x: f32| Aabb::new(Vec3::new(x, 0.0, 0.0), Vec3::new(x + 1.0, 1.0, 1.0));
        // Interleaved, so that no split by position in the run is the answer.
        let mut run = prims(&[unit(0.0), unit(10.0), unit(0.5), unit(10.5)]);
        assert_eq!(exhaustive_split(&mut run), 2);
        let (left, right) = run.split_at(2);
        let mut sides = [ids(left), ids(right)];
        sides.sort();
        assert_eq!(sides, [vec![0, 2], vec![1, 3]]);
        // Three: the far one alone.
        let mut run = prims(&[unit(0.0), unit(20.0), unit(0.5)]);
        let lone = if exhaustive_split(&mut run) == 1 {
            &run[..1]
        } else {
            &run[2..]
        };
        assert_eq!(ids(lone), [1]);
    }

    #[test]
    fn equal_boxes_split_evenly() {
        let same = vec![Aabb::new(Vec3::ZERO, Vec3::ONE); 4];
        let mut run = prims(&same);
        assert_eq!(exhaustive_split(&mut run), 2);
        assert_eq!(ids(&run), [0, 1, 2, 3]);
    }
}
