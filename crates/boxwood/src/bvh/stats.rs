//! Size and quality figures of a [`Bvh`].

use super::{Bvh, Node};

/// The constants of the surface area heuristic.
///
/// The SAH cost of a tree is the sum, over interior nodes `n`, of `A(n) / A(root) * traversal`, plus
/// the sum, over leaves `l`, of `A(l) / A(root) * count(l) * intersection`, `A` being surface area: the
/// expected cost of a ray through the root box, in units of one primitive test. The defaults (1.0 and 1.0) are
/// those of tinybvh and madmann91/bvh, so costs compare with theirs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SahCost {
    /// Cost of visiting one interior node (testing its two child boxes).
    pub traversal: f32,
    /// Cost of one primitive test.
    pub intersection: f32,
}

impl Default for SahCost {
    fn default() -> Self {
        Self {
            traversal: 1.0,
            intersection: 1.0,
        }
    }
}

/// What [`Bvh::stats`] reports.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BvhStats {
    pub nodes: usize,
    pub leaves: usize,
    pub primitives: usize,
    /// Edges from the root to the deepest leaf.
    pub depth: u32,
    pub average_leaf_size: f64,
    pub max_leaf_size: u32,
    /// With [`SahCost::default`].
    pub sah_cost: f64,
    /// Bytes of the node array and the primitive permutation.
    pub bytes: usize,
}

impl Bvh {
    /// Counts, depth, SAH cost (with [`SahCost::default`]) and memory.
    ///
    /// ```
    /// use boxwood::{Aabb, BuildConfig, Bvh, Vec3};
    /// let boxes: Vec<Aabb> = (0..64).map(|i| Aabb::from_point(Vec3::splat(i as f32))).collect();
    /// let stats = Bvh::build(&boxes, &BuildConfig::default()).unwrap().stats();
    /// assert_eq!(stats.primitives, 64);
    /// assert_eq!(stats.nodes, 2 * stats.leaves - 1);
    /// ```
    pub fn stats(&self) -> BvhStats {
        let nodes = self.nodes();
        let leaves: Vec<_> = nodes.iter().filter(|n| n.is_leaf()).collect();
        let max_leaf_size = leaves.iter().map(|n| n.count).max().unwrap_or(0);
        BvhStats {
            nodes: nodes.len(),
            leaves: leaves.len(),
            primitives: self.primitive_count(),
            depth: self.depth(),
            average_leaf_size: if leaves.is_empty() {
                0.0
            } else {
                self.primitive_count() as f64 / leaves.len() as f64
            },
            max_leaf_size,
            sah_cost: self.sah_cost(&SahCost::default()),
            bytes: std::mem::size_of_val(nodes) + std::mem::size_of_val(self.prim_indices()),
        }
    }

    /// The SAH cost of the tree with the given constants (0 for an empty tree).
    pub fn sah_cost(&self, cost: &SahCost) -> f64 {
        let Some(root) = self.nodes().first() else {
            return 0.0;
        };
        let root_area = root.bounds().half_area() as f64;
        let node_cost = |n: &Node| {
            let area = n.bounds().half_area() as f64;
            if n.is_leaf() {
                area * n.count as f64 * cost.intersection as f64
            } else {
                area * cost.traversal as f64
            }
        };
        // In parallel over fixed chunks (summed in order, so the same for any thread count): a
        // deforming mesh measures its tree every frame.
        let total: f64 = crate::parallel::map_chunks(self.nodes(), 1 << 14, |chunk| {
            chunk.iter().map(node_cost).sum::<f64>()
        })
        .into_iter()
        .sum();
        // A tree whose root box has no area (all primitives on one point or line) has no SAH cost.
        if root_area > 0.0 {
            total / root_area
        } else {
            0.0
        }
    }
}
