//! The canonical binary BVH: a flat node array and a primitive permutation.
//!
//! Every builder produces a [`Bvh`]; every query and every other layout (wide trees, GPU buffers) reads it.

mod node;
mod refit;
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
    /// The nodes, stored from byte 32 of a 64-byte aligned buffer: siblings `(2k + 1, 2k + 2)` then
    /// share one cache line, so a traversal step that tests both children touches one line, not two.
    lines: Vec<CacheLine>,
    node_count: usize,
    prim_indices: Vec<u32>,
    depth: u32,
}

/// Two nodes on one cache line.
#[repr(C, align(64))]
#[derive(Clone, Copy, Debug, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
struct CacheLine([Node; 2]);

/// Copies nodes into cache-line storage, one padding node first.
fn to_lines(nodes: &[Node]) -> Vec<CacheLine> {
    let mut lines = zeroed_lines(nodes.len());
    bytemuck::cast_slice_mut::<CacheLine, Node>(&mut lines)[1..=nodes.len()].copy_from_slice(nodes);
    lines
}

/// Storage for `node_count` nodes, zeroed (pages the kernel maps on first write, not filled first).
fn zeroed_lines(node_count: usize) -> Vec<CacheLine> {
    bytemuck::zeroed_vec(node_count.div_ceil(2) + 1)
}

/// The `node_count` nodes stored in `lines` (after the unused first half line).
fn nodes_of(lines: &mut [CacheLine], node_count: usize) -> &mut [Node] {
    let flat: &mut [Node] = bytemuck::cast_slice_mut(lines);
    flat.get_mut(1..=node_count).unwrap_or(&mut [])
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
            lines: to_lines(&nodes),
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
            lines: zeroed_lines(node_count),
            node_count,
            prim_indices,
            depth: 0,
        };
        bvh.depth = write(nodes_of(&mut bvh.lines, node_count), &mut bvh.prim_indices);
        bvh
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
        self.lines
            .resize(node_count.div_ceil(2) + 1, bytemuck::Zeroable::zeroed());
        self.prim_indices.resize(prim_count, 0);
        self.node_count = node_count;
        self.depth = write(
            nodes_of(&mut self.lines, node_count),
            &mut self.prim_indices,
        );
    }

    #[inline(always)]
    pub fn nodes(&self) -> &[Node] {
        let flat: &[Node] = bytemuck::cast_slice(&self.lines);
        flat.get(1..=self.node_count).unwrap_or(&[])
    }

    pub(crate) fn nodes_mut(&mut self) -> &mut [Node] {
        nodes_of(&mut self.lines, self.node_count)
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
