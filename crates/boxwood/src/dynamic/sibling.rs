//! Where a new leaf goes: the sibling that adds the least surface area, found by a greedy descent with
//! branch-and-bound (the scheme of Box2D v3's `b2FindBestSibling`).

use super::node::{cost, NULL};
use super::tree::DynamicTree;
use crate::prefetch::prefetch;
use crate::Aabb;

impl DynamicTree {
    /// The node that, paired with a new leaf of box `d` under a new parent, costs least: the new parent's
    /// area plus the growth of every ancestor. The descent stops when neither child's lower bound can beat
    /// the best found so far.
    pub(crate) fn find_best_sibling(&self, d: &Aabb) -> u32 {
        let area_d = cost(d);
        let mut index = self.root;
        let root = &self.nodes[index as usize];
        let mut best = index;
        let mut best_cost = cost(&root.aabb.union(d));
        // Area growth of the ancestors of `index` (including it) if the leaf goes below it.
        let mut inherited = 0.0f32;
        let centre = d.centroid();
        loop {
            let node = &self.nodes[index as usize];
            if node.is_leaf() {
                break;
            }
            inherited += cost(&node.aabb.union(d)) - cost(&node.aabb);
            let (c1, c2) = (node.child1, node.child2);
            let (n1, n2) = (&self.nodes[c1 as usize], &self.nodes[c2 as usize]);
            // The descent goes on into one of them: load both pairs of grandchildren meanwhile.
            for n in [n1, n2] {
                if !n.is_leaf() {
                    prefetch(&self.nodes, n.child1 as usize);
                    prefetch(&self.nodes, n.child2 as usize);
                }
            }
            let direct1 = cost(&n1.aabb.union(d));
            let direct2 = cost(&n2.aabb.union(d));
            if direct1 + inherited < best_cost {
                best = c1;
                best_cost = direct1 + inherited;
            }
            if direct2 + inherited < best_cost {
                best = c2;
                best_cost = direct2 + inherited;
            }
            // Below a child, the leaf costs at least its own area plus that child's growth.
            let lower1 = if n1.is_leaf() {
                f32::INFINITY
            } else {
                inherited + direct1 - cost(&n1.aabb) + area_d
            };
            let lower2 = if n2.is_leaf() {
                f32::INFINITY
            } else {
                inherited + direct2 - cost(&n2.aabb) + area_d
            };
            if best_cost <= lower1 && best_cost <= lower2 {
                break;
            }
            index = if lower1 < lower2 {
                c1
            } else if lower2 < lower1 {
                c2
            } else {
                // A tie (common when the leaf lies inside both children): the nearer centre.
                let d1 = (n1.aabb.centroid() - centre).length_squared();
                let d2 = (n2.aabb.centroid() - centre).length_squared();
                if d1 <= d2 {
                    c1
                } else {
                    c2
                }
            };
            debug_assert!(index != NULL);
        }
        best
    }
}
