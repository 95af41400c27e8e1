//! Centroid median split: halve the longest axis of the centroid bounds.

use super::partition::partition_by;
use super::prim_ref::PrimRef;
use super::top_down::{Decision, NodeInfo, SplitRule};
use super::BuildConfig;

pub(crate) struct MedianSplit;

impl SplitRule for MedianSplit {
    type Scratch = ();

    fn split(
        &self,
        prims: &mut [PrimRef],
        node: &NodeInfo,
        config: &BuildConfig,
        _: &mut (),
    ) -> Decision {
        if prims.len() <= config.max_leaf_size as usize {
            return Decision::Leaf;
        }
        let centroids = node.bounds.centroid_bounds();
        let axis = centroids.largest_axis();
        let mid = centroids.centroid()[axis];
        // One side empty (all centroids on one side of the middle, or all equal): the driver falls back
        // to the count median.
        match partition_by(prims, |p| p.centroid[axis] < mid) {
            Some(p) => Decision::Split(p),
            None => Decision::NoSplit,
        }
    }
}
