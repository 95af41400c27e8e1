//! The nodes' storage: sibling pairs on one cache line, from zeroed pages the kernel maps lazily.
//!
//! A `Vec` of a 64-byte aligned type would give the alignment, but the standard allocator zeroes
//! over-aligned memory by writing it (only allocations aligned to at most 16 bytes come from `calloc`),
//! which maps every page of the tree up front: on some machines that first touch costs more than
//! building the tree. So the storage is a `calloc`'d buffer of 16-byte chunks, and the nodes start at
//! the chunk that puts node 0 at byte 32 of a cache line: siblings `(2k + 1, 2k + 2)` then share a line.

use bytemuck::{Pod, Zeroable};

use super::Node;

/// Sixteen bytes: the largest alignment the allocator zeroes lazily.
#[repr(C, align(16))]
#[derive(Clone, Copy, Pod, Zeroable)]
struct Chunk([u32; 4]);

/// Chunks per node.
const NODE_CHUNKS: usize = 2;

/// Chunks that may precede node 0: its place in a cache line is one of four.
const ALIGN_SLACK: usize = 3;

/// Room for nodes, node 0 at byte 32 of a cache line.
#[derive(Default)]
pub(super) struct NodeStorage {
    chunks: Vec<Chunk>,
    /// The chunk holding the start of node 0.
    start: usize,
}

impl NodeStorage {
    /// Room for `slots` nodes, zeroed (pages mapped on first write, not written first).
    pub fn zeroed(slots: usize) -> Self {
        let mut storage = Self {
            chunks: bytemuck::zeroed_vec(slots * NODE_CHUNKS + ALIGN_SLACK),
            start: 0,
        };
        storage.start = storage.aligned_start();
        storage
    }

    /// A copy of `nodes`, with no room beyond them.
    pub fn from_nodes(nodes: &[Node]) -> Self {
        let mut storage = Self::zeroed(nodes.len());
        storage.slots_mut().copy_from_slice(nodes);
        storage
    }

    /// How many nodes fit.
    pub fn slot_count(&self) -> usize {
        self.chunks.len().saturating_sub(ALIGN_SLACK) / NODE_CHUNKS
    }

    #[inline(always)]
    pub fn slots(&self) -> &[Node] {
        let end = self.start + self.slot_count() * NODE_CHUNKS;
        bytemuck::cast_slice(&self.chunks[self.start..end])
    }

    pub fn slots_mut(&mut self) -> &mut [Node] {
        let end = self.start + self.slot_count() * NODE_CHUNKS;
        bytemuck::cast_slice_mut(&mut self.chunks[self.start..end])
    }

    /// Gives back the room beyond the first `slots` nodes, keeping them.
    pub fn shrink_to(&mut self, slots: usize) {
        if slots >= self.slot_count() {
            return;
        }
        let len = slots * NODE_CHUNKS;
        self.chunks.truncate(len + ALIGN_SLACK);
        // Shrinking in place keeps the alignment; an allocator that moves the buffer may change it.
        self.chunks.shrink_to_fit();
        let start = self.aligned_start();
        if start != self.start {
            self.chunks.copy_within(self.start..self.start + len, start);
            self.start = start;
        }
    }

    /// The first chunk at byte 32 of a cache line.
    fn aligned_start(&self) -> usize {
        let address = self.chunks.as_ptr() as usize;
        ((32 + 64 - address % 64) % 64) / std::mem::size_of::<Chunk>()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn node(i: u32) -> Node {
        Node {
            min: [i as f32; 3],
            first: i,
            max: [i as f32 + 1.0; 3],
            count: 1,
        }
    }

    #[test]
    fn node_zero_sits_at_byte_32_of_a_line_and_shrinking_keeps_the_nodes() {
        for slots in [0usize, 1, 2, 3, 17, 1000, 100_000] {
            let mut storage = NodeStorage::zeroed(slots);
            assert_eq!(storage.slot_count(), slots);
            assert!(storage.slots().iter().all(|n| *n == Node::zeroed()));
            if slots > 0 {
                assert_eq!(storage.slots().as_ptr() as usize % 64, 32);
            }
            for (i, n) in storage.slots_mut().iter_mut().enumerate() {
                *n = node(i as u32);
            }
            let kept = slots / 3;
            storage.shrink_to(kept);
            assert_eq!(storage.slot_count(), kept);
            assert!(storage
                .slots()
                .iter()
                .enumerate()
                .all(|(i, n)| *n == node(i as u32)));
            if kept > 0 {
                assert_eq!(storage.slots().as_ptr() as usize % 64, 32);
            }
            let copy = NodeStorage::from_nodes(storage.slots());
            assert_eq!(copy.slots(), storage.slots());
        }
    }
}
