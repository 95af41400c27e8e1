//! The canonical binary BVH: a flat node array and a primitive permutation.
//!
//! Every builder produces a [`Bvh`]; every query and every other layout (wide trees, GPU buffers) reads it.

mod node;
mod stats;
mod validate;

pub use node::Node;
pub use stats::{BvhStats, SahCost};
pub use validate::Problem;

/// A binary bounding volume hierarchy over primitives `0..primitive_count()`.
///
/// The root is `nodes[0]`; an empty BVH (no primitives) has no nodes. The builders also record the depth
/// (the number of edges from the root to the deepest leaf), which sizes the traversal stack.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Bvh {
    nodes: Vec<Node>,
    prim_indices: Vec<u32>,
    depth: u32,
}

impl Bvh {
    /// Assembles a BVH from parts and checks it, returning every problem found.
    pub fn from_parts(nodes: Vec<Node>, prim_indices: Vec<u32>) -> Result<Self, Vec<Problem>> {
        let mut bvh = Self {
            nodes,
            prim_indices,
            depth: 0,
        };
        bvh.validate()?;
        bvh.depth = bvh.measure_depth();
        Ok(bvh)
    }

    /// Used by builders, whose output the tests validate.
    pub(crate) fn from_parts_unchecked(
        nodes: Vec<Node>,
        prim_indices: Vec<u32>,
        depth: u32,
    ) -> Self {
        Self {
            nodes,
            prim_indices,
            depth,
        }
    }

    pub fn nodes(&self) -> &[Node] {
        &self.nodes
    }

    /// `prim_indices()[k]` is the original index of the primitive in BVH position `k`; a leaf covers the
    /// positions `first .. first + count`.
    pub fn prim_indices(&self) -> &[u32] {
        &self.prim_indices
    }

    pub fn primitive_count(&self) -> usize {
        self.prim_indices.len()
    }

    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    /// Edges from the root to the deepest leaf (0 for a single leaf or an empty tree).
    pub fn depth(&self) -> u32 {
        self.depth
    }

    /// Depth by walking the tree; assumes a valid tree.
    fn measure_depth(&self) -> u32 {
        if self.nodes.is_empty() {
            return 0;
        }
        let mut deepest = 0;
        let mut stack = vec![(0u32, 0u32)];
        while let Some((index, depth)) = stack.pop() {
            let node = &self.nodes[index as usize];
            deepest = deepest.max(depth);
            if !node.is_leaf() {
                stack.push((node.first, depth + 1));
                stack.push((node.first + 1, depth + 1));
            }
        }
        deepest
    }
}
