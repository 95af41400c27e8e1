//! Any binary tree over Morton-sorted primitives, renumbered so that the LBVH's layout pass
//! ([`super::lbvh::layout`]) lays it out: that pass collapses the subtrees the SAH prefers as leaves
//! and writes the canonical node array, and HLBVH reuses it instead of writing its own (PLOC lays its
//! tree out in one pass of its own, `ploc/layout.rs`, whose tests compare it with this one).
//!
//! The layout wants leaves in depth-first order and internal nodes in Karras's numbering: the root is
//! 0, and a node over positions `lo ..= hi` split after `g` has its children numbered `g` (the left
//! child, by its last position) and `g + 1` (the right, by its first), leaves by their position. That
//! numbering fits every binary tree, not only radix trees: the `n - 1` split points of `n` ordered
//! leaves each belong to exactly one internal node, and a left and a right child can share a number
//! only if one of them is a single leaf (two nested ranges ending and starting at the same position).

use super::lbvh::{self, Inner, LEAF};
use super::BuildConfig;
use crate::{Aabb, Bvh};

/// A binary tree over the leaves `0 .. n`: `children[k]` are the two children of internal node `k`,
/// each another internal node or `LEAF | leaf`. `root` is an internal node, or `LEAF | 0` when
/// `n == 1` (and `children` is empty).
pub(super) struct Tree {
    pub children: Vec<[u32; 2]>,
    pub root: u32,
}

impl Tree {
    /// The tree in Karras's numbering, and the leaf at each depth-first position.
    pub fn karras_numbering(&self) -> (Vec<Inner>, Vec<u32>) {
        let internal = self.children.len();
        if internal == 0 {
            return (Vec::new(), vec![0]);
        }
        let counts = self.leaf_counts();
        let count = |c: u32| if c & LEAF != 0 { 1 } else { counts[c as usize] };
        let mut inner = vec![Inner { children: [0, 0] }; internal];
        let mut leaves = vec![0u32; internal + 1];
        // (node, first position, number in Karras's numbering)
        let mut stack = vec![(self.root, 0u32, 0u32)];
        while let Some((node, lo, number)) = stack.pop() {
            let [l, r] = self.children[node as usize];
            let split = lo + count(l) - 1;
            let mut child = |c: u32, first: u32, at: u32| {
                if c & LEAF != 0 {
                    leaves[at as usize] = c & !LEAF;
                    LEAF | at
                } else {
                    stack.push((c, first, at));
                    at
                }
            };
            let left = child(l, lo, split);
            let right = child(r, split + 1, split + 1);
            inner[number as usize] = Inner {
                children: [left, right],
            };
        }
        (inner, leaves)
    }

    /// Leaves below every internal node, by an explicit post-order walk (trees may be deep). A node
    /// is counted once both children are (0 means not yet).
    fn leaf_counts(&self) -> Vec<u32> {
        let mut counts = vec![0u32; self.children.len()];
        let mut stack = vec![self.root];
        while let Some(&node) = stack.last() {
            let count = |c: u32| if c & LEAF != 0 { 1 } else { counts[c as usize] };
            let [l, r] = self.children[node as usize];
            let (cl, cr) = (count(l), count(r));
            if cl != 0 && cr != 0 {
                stack.pop();
                counts[node as usize] = cl + cr;
                continue;
            }
            if cl == 0 {
                stack.push(l);
            }
            if cr == 0 {
                stack.push(r);
            }
        }
        counts
    }

    /// The finished [`Bvh`]: the tree's leaves are positions of the Morton order `prim_order` (whose
    /// boxes are `sorted_boxes`); they are put in depth-first order and laid out with SAH leaves.
    pub fn into_bvh(self, prim_order: &[u32], sorted_boxes: &[Aabb], config: &BuildConfig) -> Bvh {
        let (inner, leaves) = self.karras_numbering();
        drop(self);
        let prim_indices: Vec<u32> = lbvh::gather_by(&leaves, |p| prim_order[p as usize]);
        let boxes = lbvh::gather_by(&leaves, |p| sorted_boxes[p as usize]);
        let (nodes, depth) = lbvh::layout(&inner, &boxes, config);
        Bvh::from_parts_unchecked(nodes, prim_indices, depth)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_radix_tree_keeps_its_numbering() {
        let mut rng = crate::test_rng::TestRng(5);
        for n in [2usize, 3, 10, 1000] {
            let mut codes: Vec<u64> = (0..n).map(|_| rng.next_u64() % 64).collect();
            codes.sort_unstable();
            let radix = lbvh::hierarchy(&codes);
            let tree = Tree {
                children: radix.iter().map(|i| i.children).collect(),
                root: 0,
            };
            let (inner, leaves) = tree.karras_numbering();
            assert_eq!(inner, radix);
            assert_eq!(leaves, (0..n as u32).collect::<Vec<_>>());
        }
    }

    #[test]
    fn any_tree_gets_depth_first_leaves_and_distinct_numbers() {
        // ((2, 0), (3, (1, 4))) with internal nodes numbered bottom-up.
        let tree = Tree {
            children: vec![
                [LEAF | 2, LEAF],
                [LEAF | 1, LEAF | 4],
                [LEAF | 3, 1],
                [0, 2],
            ],
            root: 3,
        };
        let (inner, leaves) = tree.karras_numbering();
        assert_eq!(leaves, vec![2, 0, 3, 1, 4]);
        // Root 0 over 0..=4 split after 1; its left child (0..=1) is number 1, its right (2..=4) is 2;
        // node 2 splits after 2 (leaf 2, then 3..=4 numbered 3).
        assert_eq!(
            inner,
            vec![
                Inner { children: [1, 2] },
                Inner {
                    children: [LEAF, LEAF | 1]
                },
                Inner {
                    children: [LEAF | 2, 3]
                },
                Inner {
                    children: [LEAF | 3, LEAF | 4]
                },
            ]
        );
    }

    #[test]
    fn deep_chains_need_no_recursion() {
        // A caterpillar of 200 000 leaves: node k joins leaf k + 1 to node k - 1.
        let n = 200_000u32;
        let mut children = vec![[LEAF, LEAF | 1]];
        children.extend((1..n - 1).map(|k| [k - 1, LEAF | (k + 1)]));
        let tree = Tree {
            children,
            root: n - 2,
        };
        let (inner, leaves) = tree.karras_numbering();
        assert_eq!(leaves, (0..n).collect::<Vec<_>>());
        assert_eq!(inner[0].children, [n - 2, LEAF | (n - 1)]);
    }
}
