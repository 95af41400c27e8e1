//! Refitting: new boxes for every node after primitives move, the topology unchanged.

use super::Bvh;
use crate::{Aabb, Error, Node};

impl Bvh {
    /// Recomputes every node's box bottom-up from new primitive boxes (`boxes[i]` for primitive `i`),
    /// keeping the tree's shape and primitive order. Each box is the exact union of its primitives'
    /// boxes, as a fresh build would give; the quality of the tree may degrade as primitives move.
    ///
    /// Fails, leaving the tree as it was, when the number of boxes differs from the primitive count or a
    /// box is empty, NaN or infinite.
    ///
    /// ```
    /// use boxwood::{Aabb, BuildConfig, Bvh, Vec3};
    /// let mut boxes: Vec<Aabb> = (0..50).map(|i| Aabb::from_point(Vec3::splat(i as f32))).collect();
    /// let mut bvh = Bvh::build(&boxes, &BuildConfig::default()).unwrap();
    /// for b in &mut boxes {
    ///     *b = Aabb::new(b.min * 2.0, b.max * 2.0 + Vec3::ONE);
    /// }
    /// bvh.refit(&boxes).unwrap();
    /// assert_eq!(bvh.validate_with_boxes(&boxes), Ok(()));
    /// assert_eq!(bvh.nodes()[0].bounds(), Aabb::new(Vec3::ZERO, Vec3::splat(99.0)));
    /// assert!(bvh.refit(&boxes[1..]).is_err());
    /// ```
    pub fn refit(&mut self, boxes: &[Aabb]) -> Result<(), Error> {
        if boxes.len() != self.primitive_count() {
            return Err(Error::InvalidConfig(format!(
                "{} boxes to refit a tree over {} primitives",
                boxes.len(),
                self.primitive_count()
            )));
        }
        if let Some(primitive) = first_invalid(boxes) {
            return Err(Error::InvalidPrimitiveBox {
                primitive,
                min: boxes[primitive].min.to_array(),
                max: boxes[primitive].max.to_array(),
            });
        }
        self.refit_leaves_with(|_, prim| boxes[prim as usize]);
        Ok(())
    }

    /// [`Bvh::refit`] with the box of each primitive given as `leaf_box(slot, prim)` (slot: its place
    /// in [`Bvh::prim_indices`]), for callers that keep the boxes in another order; unchecked.
    pub(crate) fn refit_leaves_with(&mut self, leaf_box: impl Fn(usize, u32) -> Aabb + Sync) {
        let prims = std::mem::take(&mut self.prim_indices);
        let nodes = self.nodes_mut();
        // Leaves first, each on its own and in parallel: they hold all the scattered reads of the boxes.
        let fit_leaf = |node: &mut Node| {
            if node.is_leaf() {
                let slots = node.first as usize..(node.first + node.count) as usize;
                let b = slots.fold(Aabb::EMPTY, |b, slot| b.union(&leaf_box(slot, prims[slot])));
                set_bounds(node, &b);
            }
        };
        #[cfg(feature = "parallel")]
        {
            use rayon::prelude::*;
            nodes
                .par_iter_mut()
                .with_min_len(1 << 12)
                .for_each(fit_leaf);
        }
        #[cfg(not(feature = "parallel"))]
        nodes.iter_mut().for_each(fit_leaf);
        let fit_interior = |nodes: &mut [Node], index: usize| {
            let c = nodes[index].first as usize;
            let b = nodes[c].bounds().union(&nodes[c + 1].bounds());
            set_bounds(&mut nodes[index], &b);
        };
        // The builders' layout puts children after their parent, so reverse index order visits
        // children first; a tree laid out otherwise is caught on the way and redone in post-order.
        let mut children_first = true;
        for index in (0..nodes.len()).rev() {
            if nodes[index].is_leaf() {
                continue;
            }
            if nodes[index].first as usize <= index {
                children_first = false;
                break;
            }
            fit_interior(nodes, index);
        }
        if !children_first {
            for index in post_order(nodes) {
                if !nodes[index].is_leaf() {
                    fit_interior(nodes, index);
                }
            }
        }
        self.prim_indices = prims;
    }
}

/// The first box that is empty, NaN or infinite (searched in parallel: this runs every frame).
fn first_invalid(boxes: &[Aabb]) -> Option<usize> {
    let invalid = |b: &Aabb| b.is_empty() || !b.is_finite();
    #[cfg(feature = "parallel")]
    {
        use rayon::prelude::*;
        boxes
            .par_iter()
            .with_min_len(1 << 12)
            .position_first(invalid)
    }
    #[cfg(not(feature = "parallel"))]
    boxes.iter().position(invalid)
}

fn set_bounds(node: &mut Node, b: &Aabb) {
    node.min = b.min.to_array();
    node.max = b.max.to_array();
}

/// Node indices with every child before its parent, for trees laid out some other way.
fn post_order(nodes: &[Node]) -> Vec<usize> {
    let mut order = Vec::with_capacity(nodes.len());
    let mut stack = if nodes.is_empty() { vec![] } else { vec![0] };
    // A pre-order reversed lists every node after all its descendants.
    while let Some(i) = stack.pop() {
        order.push(i);
        let n = &nodes[i];
        if !n.is_leaf() {
            stack.push(n.first as usize);
            stack.push(n.first as usize + 1);
        }
    }
    order.reverse();
    order
}
