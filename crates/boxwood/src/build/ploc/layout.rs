//! The PLOC tree: every internal node summarised right after the iteration that made it (its children
//! are older), then laid out top-down in the canonical order.
//!
//! A summary holds what the layout needs: the node's box (in the scene's own coordinates), primitive
//! count, SAH cost, whether the SAH makes its subtree one leaf of up to `max_leaf_size` primitives,
//! and how many nodes its subtree keeps. Summaries are the LBVH's ([`Summary::parent`], the same rule
//! in the same arithmetic). The layout then writes root first, children as adjacent pairs after their
//! parent, the left subtree before the right, and primitives in depth-first order of the leaves: the
//! tree that the generic relabelling ([`crate::build::relabel`]) and the LBVH's layout pass give, in
//! one parallel walk instead of four.

use bytemuck::Zeroable;

use super::CHUNK;
use crate::build::lbvh::{Summary, LEAF};
use crate::build::BuildConfig;
use crate::{parallel, Aabb, Bvh, Node};

/// Subtrees over fewer primitives than this are laid out by one thread.
const PARALLEL_MIN: u32 = 4096;

/// An internal node as a merge made it.
#[derive(Clone, Copy, Zeroable)]
pub(super) struct Made {
    /// Internal nodes or `LEAF | sorted position`; the left one first in the order.
    pub children: [u32; 2],
    pub summary: Summary,
}

/// The tree made so far, over the Morton-sorted boxes.
pub(super) struct Tree<'a> {
    pub sorted_boxes: &'a [Aabb],
    pub config: &'a BuildConfig,
}

impl Tree<'_> {
    /// The summary of child reference `c`, given the nodes made before it.
    fn summary(&self, older: &[Made], c: u32) -> Summary {
        if c & LEAF != 0 {
            let pos = c & !LEAF;
            Summary::leaf(&self.sorted_boxes[pos as usize], pos, self.config)
        } else {
            older[c as usize].summary
        }
    }

    /// Summarises the nodes `made[first ..]`, whose children are all among `made[.. first]` or leaves.
    pub fn summarize(&self, made: &mut [Made], first: usize) {
        let (older, new) = made.split_at_mut(first);
        parallel::for_each_chunk_mut(new, CHUNK, |_, nodes| {
            for m in nodes {
                let [l, r] = m.children;
                m.summary = Summary::parent(
                    &self.summary(older, l),
                    &self.summary(older, r),
                    self.config,
                );
            }
        });
    }

    /// The finished [`Bvh`] below `root` (a node of `made`, or `LEAF | 0` for a single primitive);
    /// `order[pos]` is the primitive at sorted position `pos`.
    pub fn finish(&self, made: &[Made], root: u32, order: &[u32]) -> Bvh {
        let walk = Walk {
            tree: self,
            made,
            order,
        };
        let root_summary = self.summary(made, root);
        // Written in the tree's own storage: no node array to copy afterwards.
        Bvh::from_node_writer(
            root_summary.nodes as usize,
            vec![0u32; order.len()],
            |nodes, prims| {
                let (root_slot, descendants) = nodes.split_at_mut(1);
                let (root_node, depth) = walk.place(root, descendants, 1, prims, 0);
                root_slot[0] = root_node;
                depth
            },
        )
    }
}

/// The top-down walk that writes the layout.
struct Walk<'a> {
    tree: &'a Tree<'a>,
    made: &'a [Made],
    order: &'a [u32],
}

impl Walk<'_> {
    /// Primitives and nodes of child reference `c`'s subtree in the final tree.
    fn size(&self, c: u32) -> (u32, u32) {
        if c & LEAF != 0 {
            (1, 1)
        } else {
            let s = &self.made[c as usize].summary;
            (s.count, s.nodes)
        }
    }

    /// The node for child reference `c` and its depth; its descendants are written depth-first into
    /// `slots` (global index `slot_base` onwards: the children pair, then the left subtree, then the
    /// right) and its primitives into `prims` (global position `prim_base` onwards).
    fn place(
        &self,
        c: u32,
        slots: &mut [Node],
        slot_base: u32,
        prims: &mut [u32],
        prim_base: u32,
    ) -> (Node, u32) {
        if c & LEAF != 0 {
            let pos = (c & !LEAF) as usize;
            prims[0] = self.order[pos];
            return (Node::leaf(&self.tree.sorted_boxes[pos], prim_base, 1), 0);
        }
        let Made { children, summary } = &self.made[c as usize];
        if summary.collapse {
            self.primitives(c, prims);
            return (Node::leaf(&summary.bounds(), prim_base, summary.count), 0);
        }
        let [l, r] = *children;
        let (left_prims, left_nodes) = self.size(l);
        let (pair, descendants) = slots.split_at_mut(2);
        let (left_slots, right_slots) = descendants.split_at_mut(left_nodes as usize - 1);
        let (lp, rp) = prims.split_at_mut(left_prims as usize);
        let right_base = slot_base + 2 + left_nodes - 1;
        let mut left = || self.place(l, left_slots, slot_base + 2, lp, prim_base);
        let mut right = || self.place(r, right_slots, right_base, rp, prim_base + left_prims);
        let ((ln, ld), (rn, rd)) = if summary.count >= PARALLEL_MIN {
            parallel::join(left, right)
        } else {
            (left(), right())
        };
        pair[0] = ln;
        pair[1] = rn;
        (Node::interior(&summary.bounds(), slot_base), 1 + ld.max(rd))
    }

    /// Writes the primitives below `c` in depth-first order (a subtree made one leaf: at most 255).
    fn primitives(&self, c: u32, out: &mut [u32]) -> usize {
        if c & LEAF != 0 {
            out[0] = self.order[(c & !LEAF) as usize];
            return 1;
        }
        let [l, r] = self.made[c as usize].children;
        let left = self.primitives(l, out);
        left + self.primitives(r, &mut out[left..])
    }
}
