//! The partial rebuild that follows [`DynamicTree::enlarge_proxy`] (Box2D v3's `b2DynamicTree_Rebuild`):
//! every node marked enlarged is freed, the subtrees hanging off them are kept whole, and a binned SAH
//! build joins those subtrees again. When only a few leaves were enlarged, their marked paths reach most
//! of the way up the tree apart from each other, so freeing the marked nodes would rebuild about
//! `leaves * (height - log2 leaves)` nodes; re-inserting those few leaves (Box2D 2.4's move) is cheaper
//! then and keeps the tree as good.

use super::node::{cost, ENLARGED, NULL};
use super::tree::{check_box, DynamicTree, TreeConfig};
use crate::{Aabb, Error};

const BINS: usize = 8;

/// Re-insert the enlarged leaves one by one, rather than rebuild above them, while they number at most
/// one in this many proxies (docs/BENCHMARKS.md, broad phase: both ways cost about the same per leaf
/// when a third of the leaves move, and re-insertion wins more the fewer move).
const REINSERT_ONE_IN: usize = 8;

impl DynamicTree {
    /// A tree over many boxes at once (`(box, user data)`; proxy `i` gets the `i`-th box): one binned SAH
    /// build instead of one insertion per box, for static scenes and first frames.
    ///
    /// ```
    /// use boxwood::dynamic::{DynamicTree, TreeConfig};
    /// use boxwood::{Aabb, Vec3};
    /// let boxes = (0..100).map(|i| (Aabb::new(Vec3::splat(i as f32), Vec3::splat(i as f32 + 0.5)), i));
    /// let tree = DynamicTree::build(TreeConfig::default(), boxes)?;
    /// assert_eq!(tree.proxy_count(), 100);
    /// assert!(tree.validate().is_empty());
    /// assert!(tree.height() <= 14);
    /// # Ok::<(), boxwood::Error>(())
    /// ```
    pub fn build(
        config: TreeConfig,
        boxes: impl IntoIterator<Item = (Aabb, u64)>,
    ) -> Result<Self, Error> {
        let mut tree = Self::new(config);
        let mut leaves = Vec::new();
        for (aabb, user) in boxes {
            check_box(&aabb)?;
            if leaves.len() >= NULL as usize / 2 {
                return Err(Error::TooLarge {
                    count: leaves.len() + 1,
                });
            }
            let index = leaves.len() as u32;
            let fat = tree.fatten(&aabb, glam::Vec3::ZERO);
            let leaf = tree.allocate_node();
            let node = &mut tree.nodes[leaf as usize];
            node.aabb = fat;
            node.child1 = index;
            let p = &mut tree.proxies;
            p.leaf.push(leaf);
            p.generation.push(0);
            p.user.push(user);
            p.tight.push(aabb);
            p.fat.push(fat);
            leaves.push(leaf);
        }
        if !leaves.is_empty() {
            tree.root = tree.build_over(&mut leaves);
            tree.nodes[tree.root as usize].parent = NULL;
        }
        Ok(tree)
    }

    /// Rebuilds the part of the tree above the enlarged nodes (all of it when `full`), with binned SAH
    /// splits on the centroids of the kept subtrees, and returns how many subtrees were joined. When few
    /// leaves were enlarged (and not `full`), it re-inserts them instead and returns how many.
    pub fn rebuild(&mut self, full: bool) -> usize {
        let enlarged = std::mem::take(&mut self.enlarged);
        if self.root == NULL {
            return 0;
        }
        if !full && enlarged.len() <= self.proxy_count() / REINSERT_ONE_IN {
            let count = self.reinsert_enlarged(&enlarged);
            self.enlarged = enlarged;
            self.enlarged.clear();
            return count;
        }
        self.enlarged = enlarged;
        self.enlarged.clear();
        let mut parts = Vec::new();
        let mut stack = vec![self.root];
        while let Some(index) = stack.pop() {
            let node = &mut self.nodes[index as usize];
            if node.is_leaf() || (!full && node.flags & ENLARGED == 0) {
                node.flags &= !ENLARGED;
                parts.push(index);
            } else {
                stack.push(node.child2);
                stack.push(node.child1);
                self.free_node(index);
            }
        }
        let count = parts.len();
        self.root = self.build_over(&mut parts);
        self.nodes[self.root as usize].parent = NULL;
        count
    }

    /// Unmarks every enlarged node, takes the enlarged leaves of `slots` out (each removal refits its
    /// path exactly, undoing the in-place growth) and inserts them again with rotations.
    fn reinsert_enlarged(&mut self, slots: &[u32]) -> usize {
        let mut leaves = Vec::with_capacity(slots.len());
        for &slot in slots {
            let leaf = self.proxies.leaf[slot as usize];
            if leaf == NULL || self.nodes[leaf as usize].flags & ENLARGED == 0 {
                continue;
            }
            // Marks lie on the paths to the root (and on paths of destroyed enlarged leaves, which stay
            // marked: still sound, and the next partial rebuild clears them).
            let mut index = leaf;
            while index != NULL && self.nodes[index as usize].flags & ENLARGED != 0 {
                self.nodes[index as usize].flags &= !ENLARGED;
                index = self.nodes[index as usize].parent;
            }
            leaves.push(leaf);
        }
        for &leaf in &leaves {
            self.remove_leaf(leaf);
        }
        for &leaf in &leaves {
            self.insert_leaf(leaf, true);
        }
        leaves.len()
    }

    /// Joins the subtrees `parts` under new interior nodes and returns the top one.
    pub(crate) fn build_over(&mut self, parts: &mut [u32]) -> u32 {
        if parts.len() == 1 {
            return parts[0];
        }
        let centres: Vec<glam::Vec3> = parts
            .iter()
            .map(|&p| self.nodes[p as usize].aabb.centroid())
            .collect();
        let mut order: Vec<u32> = (0..parts.len() as u32).collect();
        // (range start, range end, parent, whether this range is the parent's first child)
        let mut work = vec![(0usize, parts.len(), NULL, true)];
        let mut created = Vec::with_capacity(parts.len());
        let mut top = NULL;
        while let Some((start, end, parent, first)) = work.pop() {
            let index = if end - start == 1 {
                parts[order[start] as usize]
            } else {
                let node = self.allocate_node();
                created.push(node);
                let mid = self.split(&mut order[start..end], parts, &centres) + start;
                work.push((mid, end, node, false));
                work.push((start, mid, node, true));
                node
            };
            self.nodes[index as usize].parent = parent;
            if parent == NULL {
                top = index;
            } else if first {
                self.nodes[parent as usize].child1 = index;
            } else {
                self.nodes[parent as usize].child2 = index;
            }
        }
        // Parents were created before their children: refit in reverse creation order.
        for &index in created.iter().rev() {
            let n = self.nodes[index as usize];
            let (c1, c2) = (
                &self.nodes[n.child1 as usize],
                &self.nodes[n.child2 as usize],
            );
            let (aabb, height) = (c1.aabb.union(&c2.aabb), 1 + c1.height.max(c2.height));
            let node = &mut self.nodes[index as usize];
            node.aabb = aabb;
            node.height = height;
        }
        top
    }

    /// Orders `order` (indices into `parts`) so that the first `k` go left, and returns `k`
    /// (`0 < k < len`): the binned SAH split on the widest centroid axis, the middle when that fails.
    fn split(&self, order: &mut [u32], parts: &[u32], centres: &[glam::Vec3]) -> usize {
        let mut bounds = Aabb::EMPTY;
        for &o in order.iter() {
            bounds.grow(centres[o as usize]);
        }
        let axis = bounds.largest_axis();
        let (lo, extent) = (bounds.min[axis], bounds.max[axis] - bounds.min[axis]);
        let half = order.len() / 2;
        if extent.is_nan() || extent <= 0.0 {
            return half;
        }
        let scale = BINS as f32 / extent;
        let bin_of = |c: glam::Vec3| (((c[axis] - lo) * scale) as usize).min(BINS - 1);
        let mut counts = [0usize; BINS];
        let mut boxes = [Aabb::EMPTY; BINS];
        for &o in order.iter() {
            let b = bin_of(centres[o as usize]);
            counts[b] += 1;
            boxes[b].grow_aabb(&self.nodes[parts[o as usize] as usize].aabb);
        }
        // Sweep from the right, then from the left, pricing each of the BINS - 1 planes.
        let mut right_cost = [0.0f32; BINS];
        let (mut acc, mut n) = (Aabb::EMPTY, 0usize);
        for b in (1..BINS).rev() {
            acc.grow_aabb(&boxes[b]);
            n += counts[b];
            right_cost[b] = if n == 0 { 0.0 } else { cost(&acc) * n as f32 };
        }
        let (mut acc, mut n) = (Aabb::EMPTY, 0usize);
        let mut best = (f32::INFINITY, 0usize);
        for b in 0..BINS - 1 {
            acc.grow_aabb(&boxes[b]);
            n += counts[b];
            if n == 0 || n == order.len() {
                continue;
            }
            let c = cost(&acc) * n as f32 + right_cost[b + 1];
            if c < best.0 {
                best = (c, b + 1);
            }
        }
        if best.0.is_infinite() {
            return half;
        }
        let mut k = 0;
        for i in 0..order.len() {
            if bin_of(centres[order[i] as usize]) < best.1 {
                order.swap(i, k);
                k += 1;
            }
        }
        k
    }
}
