//! How much a tree costs against the ideal: the measure a deforming mesh's rebuild rule reads.

use crate::{Aabb, Bvh, SahCost};

/// A tree's SAH cost and the sum of its triangles' box areas, both unnormalised (in half areas): their
/// ratio says how much more the tree costs than testing each triangle exactly when a ray enters its own
/// box.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct TreeCost {
    pub tree: f64,
    pub triangles: f64,
}

impl TreeCost {
    /// The binary tree's cost (with [`SahCost::default`]) over `boxes`, its primitives' boxes.
    pub fn of_binary(tree: &Bvh, boxes: &[Aabb]) -> Self {
        let root_area = tree
            .nodes()
            .first()
            .map_or(0.0, |root| root.bounds().half_area() as f64);
        Self {
            tree: tree.sah_cost(&SahCost::default()) * root_area,
            triangles: area_of(boxes),
        }
    }

    /// The tree's cost over its triangles' area (0 when they have none).
    pub fn relative(&self) -> f64 {
        if self.triangles > 0.0 {
            self.tree / self.triangles
        } else {
            0.0
        }
    }
}

/// The sum of the boxes' half areas, in fixed chunks so that it does not depend on the thread count.
pub(crate) fn area_of(boxes: &[Aabb]) -> f64 {
    crate::parallel::map_chunks(boxes, 1 << 14, |chunk| {
        chunk.iter().map(|b| b.half_area() as f64).sum::<f64>()
    })
    .into_iter()
    .sum()
}
