//! Binned surface area heuristic (Wald 2007, "On fast construction of SAH-based bounding volume
//! hierarchies").
//!
//! Centroids are sorted into equal-width bins along each axis; one sweep over the bins from each side
//! gives the cost of every bin boundary as a split plane, and the cheapest wins unless a leaf is cheaper.
//! Large nodes are binned in parallel: bins merge by min/max and integer counts, which are exact, so the
//! result does not depend on how the work was divided.

use glam::Vec3A;

use super::partition::partition_by;
use super::prim_ref::PrimRef;
use super::top_down::{Decision, NodeInfo, SplitRule};
use super::BuildConfig;

pub(crate) const MAX_BINS: usize = 32;

/// Nodes with at least this many primitives are binned by several threads.
#[cfg(feature = "parallel")]
const PARALLEL_BINNING_MIN: usize = 1 << 16;

#[derive(Clone, Copy)]
struct Bin {
    min: Vec3A,
    max: Vec3A,
    count: u32,
}

impl Bin {
    const EMPTY: Bin = Bin {
        min: Vec3A::splat(f32::INFINITY),
        max: Vec3A::splat(f32::NEG_INFINITY),
        count: 0,
    };

    fn half_area(&self) -> f32 {
        let e = (self.max - self.min).max(Vec3A::ZERO);
        e.x * e.y + e.y * e.z + e.z * e.x
    }

    fn merge(&mut self, o: &Bin) {
        self.min = self.min.min(o.min);
        self.max = self.max.max(o.max);
        self.count += o.count;
    }
}

/// Bins of all three axes.
#[derive(Clone, Copy)]
struct Bins([[Bin; MAX_BINS]; 3]);

/// Maps a centroid to its bin on every axis; shared by binning and partitioning so both agree exactly.
#[derive(Clone, Copy)]
struct BinMap {
    origin: Vec3A,
    scale: Vec3A,
    last: f32,
}

impl BinMap {
    #[inline(always)]
    fn bins(&self, c: Vec3A) -> [usize; 3] {
        // Saturating float-to-int casts send NaN (0 * inf on a flat axis) to 0 and overflow to the
        // last bin, so every centroid lands in range.
        let b = ((c - self.origin) * self.scale).min(Vec3A::splat(self.last));
        [b.x as usize, b.y as usize, b.z as usize]
    }
}

pub(crate) struct BinnedSah {
    bins: usize,
}

impl BinnedSah {
    pub fn new(config: &BuildConfig) -> Self {
        Self { bins: config.bins }
    }

    fn bin_run(&self, map: &BinMap, prims: &[PrimRef]) -> Bins {
        let mut bins = Bins([[Bin::EMPTY; MAX_BINS]; 3]);
        for p in prims {
            let idx = map.bins(p.centroid.into());
            for (axis, &i) in idx.iter().enumerate() {
                let bin = &mut bins.0[axis][i];
                bin.min = bin.min.min(p.min);
                bin.max = bin.max.max(p.max);
                bin.count += 1;
            }
        }
        bins
    }

    fn bin(&self, map: &BinMap, prims: &[PrimRef]) -> Bins {
        #[cfg(feature = "parallel")]
        if prims.len() >= PARALLEL_BINNING_MIN {
            use rayon::prelude::*;
            let n = self.bins;
            return prims
                .par_chunks(1 << 14)
                .map(|chunk| self.bin_run(map, chunk))
                .reduce(
                    || Bins([[Bin::EMPTY; MAX_BINS]; 3]),
                    |mut a, b| {
                        for axis in 0..3 {
                            for i in 0..n {
                                a.0[axis][i].merge(&b.0[axis][i]);
                            }
                        }
                        a
                    },
                );
        }
        self.bin_run(map, prims)
    }
}

/// The cheapest bin boundary found: split before bin `bin` on `axis`, at `cost` (in units of half area
/// times primitive tests).
struct Best {
    axis: usize,
    bin: usize,
    cost: f32,
}

impl SplitRule for BinnedSah {
    fn split(&self, prims: &mut [PrimRef], node: &NodeInfo, config: &BuildConfig) -> Decision {
        let n = prims.len();
        let centroids = node.bounds;
        let extent = centroids.centroid_max - centroids.centroid_min;
        if extent.cmple(Vec3A::ZERO).all() {
            return Decision::NoSplit;
        }
        let nb = self.bins;
        let map = BinMap {
            origin: centroids.centroid_min,
            // Slightly fewer than `nb` bins' worth so the maximum centroid falls in the last bin.
            scale: Vec3A::splat(nb as f32 * (1.0 - 1e-6)) / extent,
            last: (nb - 1) as f32,
        };
        let bins = self.bin(&map, prims);

        // Costs are compared un-normalised (multiplied by the node's half area) so that a node of zero
        // area gives no NaN.
        let cost = config.sah;
        let mut best = Best {
            axis: 0,
            bin: 0,
            cost: f32::INFINITY,
        };
        for axis in 0..3 {
            if extent[axis] <= 0.0 {
                continue;
            }
            let row = &bins.0[axis][..nb];
            // right_area[i]: half area of bins i.. ; right_count likewise.
            let mut right_area = [0.0f32; MAX_BINS];
            let mut right_count = [0u32; MAX_BINS];
            let mut acc = Bin::EMPTY;
            for i in (1..nb).rev() {
                acc.merge(&row[i]);
                right_area[i] = acc.half_area();
                right_count[i] = acc.count;
            }
            let mut left = Bin::EMPTY;
            for i in 1..nb {
                left.merge(&row[i - 1]);
                let (nl, nr) = (left.count, right_count[i]);
                if nl == 0 || nr == 0 {
                    continue;
                }
                let c = left.half_area() * nl as f32 + right_area[i] * nr as f32;
                if c < best.cost {
                    best = Best {
                        axis,
                        bin: i,
                        cost: c,
                    };
                }
            }
        }
        if !best.cost.is_finite() {
            return Decision::NoSplit;
        }
        let area = node.bounds.bounds().half_area();
        let split_cost = cost.traversal * area + cost.intersection * best.cost;
        let leaf_cost = cost.intersection * area * n as f32;
        if n <= config.max_leaf_size as usize && split_cost >= leaf_cost {
            return Decision::Leaf;
        }
        let (axis, split) = (best.axis, best.bin);
        match partition_by(prims, |p| map.bins(p.centroid.into())[axis] < split) {
            Some(p) => Decision::Split(p),
            None => Decision::NoSplit,
        }
    }
}
