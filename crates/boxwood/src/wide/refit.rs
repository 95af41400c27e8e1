//! Refitting a wide tree in place: new triangle blocks and node boxes after vertices move, the shape
//! kept. Every lane's box is the union of the boxes of the triangles below it, which is the box of the
//! binary node that lane was collapsed from, so the result equals collapsing the refitted binary tree
//! again, at a fraction of the cost.

use glam::Vec3;

use super::node::WideNode;
use super::packet::{TriPacket, NO_PRIM};
use super::tree::WideBvh;
use crate::{Aabb, TriangleMesh};

impl<const W: usize, const P: usize> WideBvh<W, P> {
    /// Follows `mesh` (the triangles this tree was built over, moved; the caller checks the count).
    pub(crate) fn refit(&mut self, mesh: &TriangleMesh) {
        // Each block repacked with the box of its triangles, from the corners just read. Degenerate
        // triangles are NaN in the blocks but have a box in the binary tree, so they count here as they
        // do there. A block on the stack, not a vector per block: this runs once per block per frame.
        let repack = |packet: &mut TriPacket<P>| {
            let mut tris = [(NO_PRIM, [Vec3::ZERO; 3]); P];
            let n = packet.len();
            let mut bounds = Aabb::EMPTY;
            for (slot, &p) in tris.iter_mut().zip(&packet.prims[..n]) {
                let corners = mesh.triangle(p as usize);
                bounds = bounds.union(&Aabb::from_points(corners));
                *slot = (p, corners);
            }
            *packet = TriPacket::pack(&tris[..n]);
            bounds
        };
        #[cfg(feature = "parallel")]
        let block_boxes: Vec<Aabb> = {
            use rayon::prelude::*;
            self.packets
                .par_iter_mut()
                .with_min_len(1 << 10)
                .map(repack)
                .collect()
        };
        #[cfg(not(feature = "parallel"))]
        let block_boxes: Vec<Aabb> = self.packets.iter_mut().map(repack).collect();
        // Leaf lanes, every node on its own (in parallel): the union of their blocks' boxes.
        let fit_leaves = |node: &mut WideNode<W>| {
            for lane in 0..W {
                let (child, count) = (node.child[lane], node.count[lane]);
                if count > 0 {
                    let b = block_boxes[child as usize..(child + count) as usize]
                        .iter()
                        .fold(Aabb::EMPTY, |b, p| b.union(p));
                    node.set(lane, &b, child, count);
                }
            }
        };
        #[cfg(feature = "parallel")]
        {
            use rayon::prelude::*;
            self.nodes
                .par_iter_mut()
                .with_min_len(1 << 10)
                .for_each(fit_leaves);
        }
        #[cfg(not(feature = "parallel"))]
        self.nodes.iter_mut().for_each(fit_leaves);
        // The collapse appends a node's children after it, so reverse order visits children first.
        for i in (0..self.nodes.len()).rev() {
            for lane in 0..W {
                let (child, count) = (self.nodes[i].child[lane], self.nodes[i].count[lane]);
                // An empty lane points nowhere (no node but the root has index 0); leaves are done.
                if count > 0 || child == 0 {
                    continue;
                }
                let node = &self.nodes[child as usize];
                let b = (0..W).fold(Aabb::EMPTY, |b, l| b.union(&node.lane_bounds(l)));
                self.nodes[i].set(lane, &b, child, count);
            }
        }
    }
}
