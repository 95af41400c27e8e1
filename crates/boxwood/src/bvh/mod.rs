//! The canonical binary BVH: a flat node array and a primitive permutation.
//!
//! Every builder produces a [`Bvh`]; every query and every other layout (wide trees, GPU buffers) reads it.

mod node;
mod refit;
mod stats;
mod storage;
mod validate;

pub use node::Node;
pub use stats::{BvhStats, SahCost};
pub use validate::Problem;

use storage::NodeStorage;

/// A binary bounding volume hierarchy over primitives `0..primitive_count()`.
///
/// The root is `nodes[0]`; an empty BVH (no primitives) has no nodes. The builders also record the depth
/// (the number of edges from the root to the deepest leaf), which sizes the traversal stack.
#[derive(Default)]
pub struct Bvh {
    /// The nodes, node 0 at byte 32 of a cache line: siblings `(2k + 1, 2k + 2)` then share one, so a
    /// traversal step that tests both children touches one line, not two. After [`Bvh::rebuild`] it
    /// may hold more: the room the builder used, kept for the next rebuild.
    storage: NodeStorage,
    node_count: usize,
    prim_indices: Vec<u32>,
    depth: u32,
}

// By hand, not derived: the storage may hold room beyond the nodes.
impl Clone for Bvh {
    fn clone(&self) -> Self {
        Self {
            storage: NodeStorage::from_nodes(self.nodes()),
            node_count: self.node_count,
            prim_indices: self.prim_indices.clone(),
            depth: self.depth,
        }
    }
}

impl PartialEq for Bvh {
    fn eq(&self, other: &Self) -> bool {
        self.nodes() == other.nodes()
            && self.prim_indices == other.prim_indices
            && self.depth == other.depth
    }
}

impl std::fmt::Debug for Bvh {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Bvh")
            .field("nodes", &self.nodes())
            .field("prim_indices", &self.prim_indices)
            .field("depth", &self.depth)
            .finish()
    }
}

impl Bvh {
    /// Assembles a BVH from parts and checks it, returning every problem found.
    pub fn from_parts(nodes: Vec<Node>, prim_indices: Vec<u32>) -> Result<Self, Vec<Problem>> {
        let mut bvh = Self::from_parts_unchecked(nodes, prim_indices, 0);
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
            storage: NodeStorage::from_nodes(&nodes),
            node_count: nodes.len(),
            prim_indices,
            depth,
        }
    }

    /// Used by builders that write their nodes in place: `write` fills all `node_count` nodes (and may
    /// write the primitive order too) and returns the depth. Saves the copy (and the fresh pages) of
    /// assembling from a node array.
    pub(crate) fn from_node_writer(
        node_count: usize,
        prim_indices: Vec<u32>,
        write: impl FnOnce(&mut [Node], &mut [u32]) -> u32,
    ) -> Self {
        let mut bvh = Self {
            storage: NodeStorage::zeroed(node_count),
            node_count,
            prim_indices,
            depth: 0,
        };
        bvh.depth = write(bvh.storage.slots_mut(), &mut bvh.prim_indices);
        bvh
    }

    /// Used by builders that work in the tree's own storage (the LBVH): `write` gets room for `slots`
    /// nodes (this tree's storage where it is large enough, else fresh zeroed pages; either way the
    /// contents are junk to it) and the primitive order, `primitive_count` long, and returns the node
    /// count (the tree is the first nodes of the room) and the depth. With `shrink`, the storage is then
    /// cut to the nodes; without, the room stays allocated for the next rebuild.
    pub(crate) fn write_in_place(
        &mut self,
        slots: usize,
        primitive_count: usize,
        shrink: bool,
        write: impl FnOnce(&mut [Node], &mut [u32]) -> (usize, u32),
    ) {
        if self.storage.slot_count() < slots {
            self.storage = NodeStorage::default(); // freed first, so that the allocator may reuse it
            self.storage = NodeStorage::zeroed(slots);
        }
        if self.prim_indices.capacity() < primitive_count {
            self.prim_indices = Vec::new();
            self.prim_indices = bytemuck::zeroed_vec(primitive_count);
        } else {
            self.prim_indices.resize(primitive_count, 0);
        }
        let room = &mut self.storage.slots_mut()[..slots];
        let (node_count, depth) = write(room, &mut self.prim_indices);
        debug_assert!(node_count <= slots);
        self.node_count = node_count;
        self.depth = depth;
        if shrink {
            self.storage.shrink_to(node_count);
        }
    }

    /// [`Bvh::from_node_writer`] into this tree's own storage, for a tree rebuilt again and again (a
    /// scene's top level): `write` overwrites all `node_count` nodes and the `prim_count` entries of
    /// the primitive order, so nothing is allocated or cleared when the sizes stay the same.
    pub(crate) fn rewrite_nodes(
        &mut self,
        node_count: usize,
        prim_count: usize,
        write: impl FnOnce(&mut [Node], &mut [u32]) -> u32,
    ) {
        self.write_in_place(node_count, prim_count, false, |nodes, prim_indices| {
            (node_count, write(nodes, prim_indices))
        });
    }

    #[inline(always)]
    pub fn nodes(&self) -> &[Node] {
        &self.storage.slots()[..self.node_count]
    }

    pub(crate) fn nodes_mut(&mut self) -> &mut [Node] {
        &mut self.storage.slots_mut()[..self.node_count]
    }

    /// Renames the primitives: entry `k` of the primitive order becomes `f(entry)`.
    pub(crate) fn map_prim_indices(&mut self, f: impl Fn(u32) -> u32) {
        self.prim_indices.iter_mut().for_each(|i| *i = f(*i));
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
        self.node_count == 0
    }

    /// Edges from the root to the deepest leaf (0 for a single leaf or an empty tree).
    pub fn depth(&self) -> u32 {
        self.depth
    }

    /// Depth by walking the tree; assumes a valid tree.
    fn measure_depth(&self) -> u32 {
        if self.is_empty() {
            return 0;
        }
        let mut deepest = 0;
        let mut stack = vec![(0u32, 0u32)];
        while let Some((index, depth)) = stack.pop() {
            let node = &self.nodes()[index as usize];
            deepest = deepest.max(depth);
            if !node.is_leaf() {
                stack.push((node.first, depth + 1));
                stack.push((node.first + 1, depth + 1));
            }
        }
        deepest
    }
}
