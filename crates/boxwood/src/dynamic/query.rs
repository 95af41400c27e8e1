//! Box queries, segment casts and tree-against-tree traversal, each reporting how much of the tree it
//! visited.

use glam::Vec3;

use super::node::NULL;
use super::proxy::ProxyId;
use super::tree::DynamicTree;
use crate::prefetch::prefetch;
use crate::Aabb;

/// What one query visited: a measure of tree quality independent of the machine.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct QueryStats {
    /// Nodes whose box was tested.
    pub nodes_visited: usize,
    /// Leaves whose fat box passed the test (the callback calls).
    pub leaves_visited: usize,
}

/// True when the segment `origin + t * delta`, `t` in `[0, t_max]`, meets the closed box (`inv` is
/// `1 / delta`). Axes with zero delta need the origin inside the slab.
#[inline]
pub(crate) fn segment_span(b: &Aabb, origin: Vec3, inv: Vec3, delta: Vec3, t_max: f32) -> bool {
    let mut t0 = 0.0f32;
    let mut t1 = t_max;
    for a in 0..3 {
        if delta[a] == 0.0 {
            if origin[a] < b.min[a] || origin[a] > b.max[a] {
                return false;
            }
        } else {
            let ta = (b.min[a] - origin[a]) * inv[a];
            let tb = (b.max[a] - origin[a]) * inv[a];
            t0 = t0.max(ta.min(tb));
            t1 = t1.min(ta.max(tb));
        }
    }
    t0 <= t1
}

/// [`Aabb::overlaps`] without short-circuits: six compares and no branch until the end.
#[inline]
pub(crate) fn overlaps(a: &Aabb, b: &Aabb) -> bool {
    (a.min.x <= b.max.x)
        & (b.min.x <= a.max.x)
        & (a.min.y <= b.max.y)
        & (b.min.y <= a.max.y)
        & (a.min.z <= b.max.z)
        & (b.min.z <= a.max.z)
}

impl DynamicTree {
    /// Calls `callback(proxy, user data)` for every proxy whose fat box overlaps `aabb` (closed boxes:
    /// touching counts); the callback returns `false` to stop. The callback filters on the tight box
    /// ([`DynamicTree::tight_aabb`]) where it needs the exact set.
    pub fn query(&self, aabb: &Aabb, mut callback: impl FnMut(ProxyId, u64) -> bool) -> QueryStats {
        let mut stack = Vec::with_capacity(64);
        self.query_slots(aabb, &mut stack, |slot| {
            callback(self.id_of(slot), self.proxies.user[slot as usize])
        })
    }

    /// The query loop on proxy slots, with a caller-owned stack (the broad phase reuses one).
    #[inline]
    pub(crate) fn query_slots(
        &self,
        aabb: &Aabb,
        stack: &mut Vec<u32>,
        mut callback: impl FnMut(u32) -> bool,
    ) -> QueryStats {
        let mut stats = QueryStats::default();
        if self.root == NULL {
            return stats;
        }
        stats.nodes_visited += 1;
        let root = &self.nodes[self.root as usize];
        if !overlaps(&root.aabb, aabb) {
            return stats;
        }
        if root.is_leaf() {
            stats.leaves_visited += 1;
            callback(root.child1);
            return stats;
        }
        // Children are tested before they are pushed: the stack holds only interior nodes that overlap.
        stack.clear();
        stack.push(self.root);
        while let Some(index) = stack.pop() {
            let node = &self.nodes[index as usize];
            for child in [node.child1, node.child2] {
                let c = &self.nodes[child as usize];
                stats.nodes_visited += 1;
                if !overlaps(&c.aabb, aabb) {
                    continue;
                }
                if !c.is_leaf() {
                    // Its children are read when it is popped: start loading them now.
                    prefetch(&self.nodes, c.child1 as usize);
                    prefetch(&self.nodes, c.child2 as usize);
                    stack.push(child);
                    continue;
                }
                stats.leaves_visited += 1;
                if !callback(c.child1) {
                    return stats;
                }
            }
        }
        stats
    }

    /// Casts the segment `origin + t * delta`, `t` in `[0, max_fraction]`, and calls
    /// `callback(proxy, user data, current max fraction)` for every proxy whose fat box it touches. The
    /// callback returns the new max fraction: unchanged to continue (all hits), smaller to clip the
    /// segment (closest hit), negative to stop. The slab test runs in `f32`: a segment that only grazes a
    /// box face may be rounded either way, so callers that need exact touching hits fatten their boxes.
    pub fn ray_cast(
        &self,
        origin: Vec3,
        delta: Vec3,
        max_fraction: f32,
        mut callback: impl FnMut(ProxyId, u64, f32) -> f32,
    ) -> QueryStats {
        let mut stats = QueryStats::default();
        if self.root == NULL
            || !origin.is_finite()
            || !delta.is_finite()
            || max_fraction.is_nan()
            || max_fraction < 0.0
        {
            return stats;
        }
        let inv = delta.recip();
        let mut t_max = max_fraction;
        let mut stack = Vec::with_capacity(64);
        stack.push(self.root);
        while let Some(index) = stack.pop() {
            let node = &self.nodes[index as usize];
            stats.nodes_visited += 1;
            if !segment_span(&node.aabb, origin, inv, delta, t_max) {
                continue;
            }
            if node.is_leaf() {
                stats.leaves_visited += 1;
                let slot = node.child1;
                let t = callback(self.id_of(slot), self.proxies.user[slot as usize], t_max);
                if t < 0.0 {
                    break;
                }
                t_max = t_max.min(t);
            } else {
                stack.push(node.child2);
                stack.push(node.child1);
            }
        }
        stats
    }

    /// Calls `callback(a, b)` for every proxy `a` of this tree and `b` of `other` whose fat boxes overlap,
    /// by descending both trees together (the larger node first).
    pub fn query_tree(
        &self,
        other: &DynamicTree,
        mut callback: impl FnMut(ProxyId, ProxyId),
    ) -> QueryStats {
        let mut stats = QueryStats::default();
        if self.root == NULL || other.root == NULL {
            return stats;
        }
        let mut stack = vec![(self.root, other.root)];
        while let Some((i, j)) = stack.pop() {
            let (a, b) = (&self.nodes[i as usize], &other.nodes[j as usize]);
            stats.nodes_visited += 1;
            if !a.aabb.overlaps(&b.aabb) {
                continue;
            }
            match (a.is_leaf(), b.is_leaf()) {
                (true, true) => {
                    stats.leaves_visited += 1;
                    callback(self.id_of(a.child1), other.id_of(b.child1));
                }
                (false, true) => {
                    stack.push((a.child2, j));
                    stack.push((a.child1, j));
                }
                (true, false) => {
                    stack.push((i, b.child2));
                    stack.push((i, b.child1));
                }
                (false, false) => {
                    if super::node::cost(&a.aabb) >= super::node::cost(&b.aabb) {
                        stack.push((a.child2, j));
                        stack.push((a.child1, j));
                    } else {
                        stack.push((i, b.child2));
                        stack.push((i, b.child1));
                    }
                }
            }
        }
        stats
    }

    pub(crate) fn id_of(&self, slot: u32) -> ProxyId {
        ProxyId {
            index: slot,
            generation: self.proxies.generation[slot as usize],
        }
    }
}
