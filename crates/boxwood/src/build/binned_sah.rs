//! Binned surface area heuristic (Wald 2007, "On fast construction of SAH-based bounding volume
//! hierarchies").
//!
//! Centroids are sorted into equal-width bins along each axis; one sweep over the bins from each side
//! gives the cost of every bin boundary as a split plane, and the cheapest wins unless a leaf is cheaper.
//! Large nodes are binned in parallel: bins merge by min/max and integer counts, which are exact, so the
//! result does not depend on how the work was divided. Nodes no larger than the bin count skip the bins
//! and take the exact sweep of [`super::small_sweep`], cheaper there and better.
//!
//! Axes along which the centroids spread much less than along the widest are neither binned
//! ([`BINNED_MIN_SPREAD`]) nor swept ([`SMALL_MIN_SPREAD`]): a split there leaves both children about
//! as wide as the node along the wider axes. Leaving them out saves binning and sorting work and
//! raises the SAH cost by under 0.1 % on the scanned meshes; on crytek_sponza it even lowers it by
//! 4 %, since a narrow axis whose few bins hide the better plane no longer wins a greedy choice.

use glam::{Vec3A, Vec3Swizzles};

use super::partition::{partition_by, partition_in_chunks, partition_into, Partition};
use super::prim_ref::{PrimRef, RunBounds};
use super::small_sweep;
#[cfg(feature = "parallel")]
use super::top_down::PARALLEL_PASS_CHUNK;
use super::top_down::{Decision, NodeInfo, SplitRule};
use super::BuildConfig;

pub(crate) const MAX_BINS: usize = 32;

/// Nodes with at least this many primitives are binned by several threads, in runs of at least
/// [`PARALLEL_PASS_CHUNK`]: a scene's root over thousands of instances is binned by both threads.
#[cfg(feature = "parallel")]
const PARALLEL_BINNING_MIN: usize = 2 * PARALLEL_PASS_CHUNK;

/// A box and a primitive count, in SIMD registers: the bins here and the exact sweep's running bounds.
#[derive(Clone, Copy)]
pub(crate) struct Bin {
    min: Vec3A,
    max: Vec3A,
    pub(crate) count: u32,
}

impl Bin {
    pub(crate) const EMPTY: Bin = Bin {
        min: Vec3A::splat(f32::INFINITY),
        max: Vec3A::splat(f32::NEG_INFINITY),
        count: 0,
    };

    #[inline(always)]
    pub(crate) fn half_area(&self) -> f32 {
        let e = (self.max - self.min).max(Vec3A::ZERO);
        // xy + yz + zx, summed in that order, without extracting lanes one by one.
        (e * e.yzx()).element_sum()
    }

    #[inline(always)]
    pub(crate) fn add(&mut self, p: &PrimRef) {
        self.min = self.min.min(p.min);
        self.max = self.max.max(p.max);
        self.count += 1;
    }

    #[inline(always)]
    fn merge(&mut self, o: &Bin) {
        self.min = self.min.min(o.min);
        self.max = self.max.max(o.max);
        self.count += o.count;
    }
}

/// The bins of the three axes, `[axis][bin]`; fixed-size rows so that a bin index masked below
/// [`MAX_BINS`] needs no bounds check in the binning loop.
pub(crate) struct Bins {
    rows: [[Bin; MAX_BINS]; 3],
    /// A second set of rows that every other primitive of a long run goes to (see [`bin_run`]).
    odd_rows: [[Bin; MAX_BINS]; 3],
    /// The sweep's half area and count of the bins right of each boundary: kept here rather than in
    /// arrays cleared for every node.
    right: [(f32, u32); MAX_BINS],
}

impl Default for Bins {
    fn default() -> Self {
        Bins {
            rows: [[Bin::EMPTY; MAX_BINS]; 3],
            odd_rows: [[Bin::EMPTY; MAX_BINS]; 3],
            right: [(0.0, 0); MAX_BINS],
        }
    }
}

/// Maps a centroid to its bin on every axis; shared by binning and partitioning so both agree exactly.
///
/// Float-to-integer `as` casts saturate, which costs several instructions each; instead the scaled
/// position is clamped to `[0, last]` in float and read off the mantissa after adding 2^23, which rounds
/// it to the nearest integer. Shifting by half a bin first makes that the floor (up to ties at exact
/// bin boundaries, which land the same way every time): any fixed, monotonic map would do, since the
/// same map bins and partitions.
#[derive(Clone, Copy)]
struct BinMap {
    origin: Vec3A,
    /// The centroid range's maximum (`origin` is its minimum).
    max: Vec3A,
    scale: Vec3A,
    last: f32,
    count: usize,
}

/// 2^23: adding it to a float in `[0, 2^23)` leaves the nearest integer in the low mantissa bits.
const ROUNDING_MAGIC: f32 = 8_388_608.0;

impl BinMap {
    /// `count` bins over the centroid bounds' extent on each axis.
    fn new(bounds: &RunBounds, extent: Vec3A, count: usize) -> Self {
        BinMap {
            origin: bounds.centroid_min,
            max: bounds.centroid_max,
            // Slightly fewer than `count` bins' worth so the maximum centroid falls in the last bin.
            scale: Vec3A::splat(count as f32 * (1.0 - 1e-6)) / extent,
            last: (count - 1) as f32,
            count,
        }
    }

    #[inline(always)]
    fn bins(&self, c: Vec3A) -> [usize; 3] {
        // maxps returns its second operand for a NaN first one (0 * inf on a flat axis): bin 0.
        let shifted = (c - self.origin) * self.scale - Vec3A::splat(0.5);
        let clamped = shifted.max(Vec3A::ZERO).min(Vec3A::splat(self.last));
        (clamped + Vec3A::splat(ROUNDING_MAGIC))
            .to_array()
            .map(|f| (f.to_bits() as usize) & (MAX_BINS - 1))
    }

    /// The test for "bin `boundary` or above on `axis`", which agrees with [`BinMap::bins`].
    fn plane(&self, axis: usize, boundary: usize) -> SplitPlane {
        SplitPlane {
            origin: self.origin[axis],
            scale: self.scale[axis],
            threshold: boundary as f32 + ROUNDING_MAGIC,
            axis,
        }
    }
}

/// A bin boundary on one axis as a test of a primitive's side, its numbers taken out of the vectors
/// once for a whole partition.
#[derive(Clone, Copy)]
struct SplitPlane {
    origin: f32,
    scale: f32,
    /// The first bin on the right, plus [`ROUNDING_MAGIC`].
    threshold: f32,
    axis: usize,
}

impl SplitPlane {
    /// Whether the primitive's bin is left of the boundary. The bin is the rounded sum that
    /// [`BinMap::bins`] computes, compared as a float: with the boundary between the first and the
    /// last bin, clamping to `[0, last]` first would change no answer (a sum is monotonic in its
    /// operand), so it is left out. The split axis has a positive extent, so no NaN arises.
    #[inline(always)]
    fn goes_left(&self, p: &PrimRef) -> bool {
        self.left_of(p.centroid[self.axis])
    }

    #[inline(always)]
    fn left_of(&self, c: f32) -> bool {
        let shifted = (c - self.origin) * self.scale - 0.5;
        shifted + ROUNDING_MAGIC < self.threshold
    }

    /// The least coordinate in `[lo, hi]` (the node's centroid range) that is not left: every step of
    /// [`SplitPlane::left_of`] is a monotonic float operation, so a centroid is left exactly when it
    /// is below this. Found from the plane's own position an ulp at a time (a few steps); it pays
    /// for itself over a long run, where one comparison per primitive replaces four operations.
    fn first_right(&self, lo: f32, hi: f32) -> f32 {
        let boundary = self.threshold - ROUNDING_MAGIC;
        let mut first = (self.origin + boundary / self.scale).max(lo).min(hi);
        // `hi` is in the last bin, at or right of the boundary, and `lo` in the first, left of it:
        // both loops stop inside the range.
        while self.left_of(first) && first < hi {
            first = first.next_up();
        }
        while first > lo && !self.left_of(first.next_down()) {
            first = first.next_down();
        }
        first
    }
}

/// The exact sweep of a small node leaves out the axes along which the centroids spread less than
/// this fraction of the widest.
const SMALL_MIN_SPREAD: f32 = 0.5;

/// Binned nodes leave out the axes along which the centroids spread less than this fraction of the
/// widest (as the top-level builder does).
const BINNED_MIN_SPREAD: f32 = 0.25;

/// Runs at least this long are split by comparing centroids with [`SplitPlane::first_right`].
const POSITION_TEST_MIN: usize = 64;

pub(crate) struct BinnedSah {
    bins: usize,
}

/// Working memory of one build task, reused node after node: the bins and room to reorder a small node.
#[derive(Default)]
pub(crate) struct SahScratch {
    bins: Bins,
    prims: Vec<PrimRef>,
}

impl BinnedSah {
    pub fn new(config: &BuildConfig) -> Self {
        Self { bins: config.bins }
    }
}

/// The cheapest bin boundary of a node, and the map that found it: [`BinnedSplit::partition`] applies it.
pub(crate) struct BinnedSplit {
    map: BinMap,
    axis: usize,
    /// The first bin on the right.
    boundary: usize,
    /// Half area times primitive count, summed over both sides.
    pub cost: f32,
}

impl BinnedSplit {
    /// Bins `prims` (whose bounds are `bounds`) into `count` bins per axis, `bins` as working memory,
    /// and returns the cheapest boundary; `None` when every centroid coincides or no boundary leaves
    /// primitives on both sides.
    ///
    /// An axis along which the centroids spread less than `min_spread` times as far as along the
    /// widest is neither binned nor swept (0 bins every axis): a split there leaves both children
    /// about as wide as the node along the wider axes, which the SAH seldom prefers, so a builder
    /// that must be fast saves the work at a small cost in quality.
    pub fn find(
        prims: &[PrimRef],
        bounds: &RunBounds,
        count: usize,
        bins: &mut Bins,
        min_spread: f32,
    ) -> Option<Self> {
        let extent = bounds.centroid_max - bounds.centroid_min;
        if extent.cmple(Vec3A::ZERO).all() {
            return None;
        }
        let mask = wide_axes(extent, min_spread);
        let map = BinMap::new(bounds, extent, count);
        bin(&map, prims, bins, mask);
        let (axis, boundary, cost) = best_boundary(count, bins, extent, mask)?;
        Some(Self {
            map,
            axis,
            boundary,
            cost,
        })
    }

    /// Moves the primitives left of the boundary to the front.
    pub fn partition(&self, prims: &mut [PrimRef]) -> Option<Partition> {
        let plane = self.map.plane(self.axis, self.boundary);
        if prims.len() >= POSITION_TEST_MIN {
            let (axis, first_right) = self.first_right(&plane);
            return partition_by(prims, |p| p.centroid[axis] < first_right);
        }
        partition_by(prims, |p| plane.goes_left(p))
    }

    /// The same split written from `src` into `dst`, without branches ([`partition_into`]).
    pub fn partition_into(&self, src: &[PrimRef], dst: &mut [PrimRef]) -> Option<Partition> {
        let plane = self.map.plane(self.axis, self.boundary);
        if src.len() >= POSITION_TEST_MIN {
            let (axis, first_right) = self.first_right(&plane);
            return partition_into(src, dst, |p| p.centroid[axis] < first_right);
        }
        partition_into(src, dst, |p| plane.goes_left(p))
    }

    /// The split axis and [`SplitPlane::first_right`] over the node's centroid range.
    fn first_right(&self, plane: &SplitPlane) -> (usize, f32) {
        let (lo, hi) = (self.map.origin[self.axis], self.map.max[self.axis]);
        (self.axis, plane.first_right(lo, hi))
    }

    /// The same split of a long run by all threads, in chunks of `chunk`, ending in `prims`
    /// ([`partition_in_chunks`]); `spare` is as much room again.
    pub fn partition_in_chunks(
        &self,
        prims: &mut [PrimRef],
        spare: &mut [PrimRef],
        chunk: usize,
    ) -> Option<Partition> {
        let (axis, first_right) = self.first_right(&self.map.plane(self.axis, self.boundary));
        partition_in_chunks(prims, spare, chunk, |p| p.centroid[axis] < first_right)
    }
}

/// The axes (as bits: axis `a` is bit `a`) along which the centroids spread at least `min_spread`
/// times as far as along the widest.
fn wide_axes(extent: Vec3A, min_spread: f32) -> u8 {
    let wide = extent.cmpge(Vec3A::splat(min_spread * extent.max_element()));
    wide.bitmask() as u8
}

/// Bins a run into the first `map.count` bins of the axes in `mask`.
fn bin_run(map: &BinMap, prims: &[PrimRef], bins: &mut Bins, mask: u8) {
    // One copy of the loop per set of axes, so the test of an axis is made once per run.
    match mask {
        0b001 => bin_run_along::<0b001>(map, prims, bins),
        0b010 => bin_run_along::<0b010>(map, prims, bins),
        0b100 => bin_run_along::<0b100>(map, prims, bins),
        0b011 => bin_run_along::<0b011>(map, prims, bins),
        0b101 => bin_run_along::<0b101>(map, prims, bins),
        0b110 => bin_run_along::<0b110>(map, prims, bins),
        _ => bin_run_along::<0b111>(map, prims, bins),
    }
}

fn bin_run_along<const AXES: u8>(map: &BinMap, prims: &[PrimRef], bins: &mut Bins) {
    let count = map.count;
    clear::<AXES>(&mut bins.rows, count);
    if prims.len() < TWO_ROW_SETS_MIN {
        prims
            .iter()
            .for_each(|p| add::<AXES>(map, p, &mut bins.rows));
        return;
    }
    // Two primitives in a row in the same bin would wait for each other's stores: alternating between
    // two sets of rows halves those chains, and the merge costs a few bins.
    clear::<AXES>(&mut bins.odd_rows, count);
    let pairs = prims.chunks_exact(2);
    if let [last] = pairs.remainder() {
        add::<AXES>(map, last, &mut bins.rows);
    }
    for pair in pairs {
        add::<AXES>(map, &pair[0], &mut bins.rows);
        add::<AXES>(map, &pair[1], &mut bins.odd_rows);
    }
    for (axis, (row, odd)) in bins.rows.iter_mut().zip(&bins.odd_rows).enumerate() {
        if AXES >> axis & 1 == 1 {
            row[..count]
                .iter_mut()
                .zip(&odd[..count])
                .for_each(|(b, o)| b.merge(o));
        }
    }
}

/// Runs at least this long are binned into two sets of rows.
const TWO_ROW_SETS_MIN: usize = 64;

fn clear<const AXES: u8>(rows: &mut [[Bin; MAX_BINS]; 3], count: usize) {
    for (axis, row) in rows.iter_mut().enumerate() {
        if AXES >> axis & 1 == 1 {
            row[..count].fill(Bin::EMPTY);
        }
    }
}

#[inline(always)]
fn add<const AXES: u8>(map: &BinMap, p: &PrimRef, rows: &mut [[Bin; MAX_BINS]; 3]) {
    let [x, y, z] = map.bins(p.centroid.into());
    let [xs, ys, zs] = rows;
    if AXES & 0b001 != 0 {
        xs[x].add(p);
    }
    if AXES & 0b010 != 0 {
        ys[y].add(p);
    }
    if AXES & 0b100 != 0 {
        zs[z].add(p);
    }
}

fn bin(map: &BinMap, prims: &[PrimRef], bins: &mut Bins, mask: u8) {
    #[cfg(feature = "parallel")]
    if prims.len() >= PARALLEL_BINNING_MIN {
        use rayon::prelude::*;
        let merged = prims
            .par_chunks(PARALLEL_PASS_CHUNK.max(prims.len() / 64))
            .map(|chunk| {
                let mut own = Box::<Bins>::default();
                bin_run(map, chunk, &mut own, mask);
                own
            })
            .reduce_with(|mut a, b| {
                for (a, b) in a.rows.iter_mut().zip(&b.rows) {
                    a.iter_mut().zip(b).for_each(|(a, b)| a.merge(b));
                }
                a
            });
        if let Some(merged) = merged {
            *bins = *merged;
        }
        return;
    }
    bin_run(map, prims, bins, mask)
}

/// The cheapest boundary between `nb` bins: `(axis, bin, cost)`, splitting before `bin`, the cost in
/// units of half area times primitive count.
/// Only the axes in `mask` are tried.
fn best_boundary(
    nb: usize,
    bins: &mut Bins,
    extent: Vec3A,
    mask: u8,
) -> Option<(usize, usize, f32)> {
    let mut best: Option<(usize, usize, f32)> = None;
    for axis in 0..3 {
        if extent[axis] <= 0.0 || mask >> axis & 1 == 0 {
            continue;
        }
        let row = &bins.rows[axis][..nb];
        // right[i]: the half area and count of bins i.. .
        let right = &mut bins.right;
        let mut acc = Bin::EMPTY;
        for i in (1..nb).rev() {
            acc.merge(&row[i]);
            right[i] = (acc.half_area(), acc.count);
        }
        let mut left = Bin::EMPTY;
        for i in 1..nb {
            left.merge(&row[i - 1]);
            let (nl, (right_area, nr)) = (left.count, right[i]);
            if nl == 0 || nr == 0 {
                continue;
            }
            let c = left.half_area() * nl as f32 + right_area * nr as f32;
            if best.is_none_or(|b| c < b.2) {
                best = Some((axis, i, c));
            }
        }
    }
    best
}

impl SplitRule for BinnedSah {
    type Scratch = SahScratch;

    fn split(
        &self,
        prims: &mut [PrimRef],
        node: &NodeInfo,
        config: &BuildConfig,
        scratch: &mut SahScratch,
    ) -> Decision {
        let n = prims.len();
        // Costs are compared un-normalised (multiplied by the node's half area) so that a node of zero
        // area gives no NaN.
        let area = node.bounds.bounds().half_area();
        let sah = config.sah;
        let worth_a_leaf = |split_cost: f32| {
            n <= config.max_leaf_size as usize
                && sah.traversal * area + sah.intersection * split_cost
                    >= sah.intersection * area * n as f32
        };
        if n <= self.bins {
            let extent = node.bounds.centroid_max - node.bounds.centroid_min;
            let split = small_sweep::best_split(prims, wide_axes(extent, SMALL_MIN_SPREAD));
            if worth_a_leaf(split.cost) {
                return Decision::Leaf;
            }
            return Decision::Split(split.apply(prims, &mut scratch.prims));
        }
        let Some(split) = BinnedSplit::find(
            prims,
            &node.bounds,
            self.bins,
            &mut scratch.bins,
            BINNED_MIN_SPREAD,
        ) else {
            return Decision::NoSplit;
        };
        if worth_a_leaf(split.cost) {
            return Decision::Leaf;
        }
        match split.partition(prims) {
            Some(p) => Decision::Split(p),
            None => Decision::NoSplit,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_rng::TestRng;

    #[test]
    fn the_first_right_position_agrees_with_the_bins() {
        let mut rng = TestRng(7);
        // Ranges near zero, far from it (a few ulps wide) and tiny ones, with every boundary.
        for (offset, width) in [
            (0.0, 1.0),
            (-3.0, 5.0),
            (1e7, 3.0),
            (-2e6, 1.0),
            (1e-30, 1e-35),
        ] {
            for count in [2, 3, 7, 16, 32] {
                let lo = offset + width * rng.signed().abs() * 0.1;
                let hi = lo + width;
                assert!(hi > lo, "a split axis has a positive extent");
                let mut bounds = RunBounds::EMPTY;
                bounds.centroid_min = Vec3A::splat(lo);
                bounds.centroid_max = Vec3A::splat(hi);
                let extent = bounds.centroid_max - bounds.centroid_min;
                let map = BinMap::new(&bounds, extent, count);
                for boundary in 1..count {
                    let plane = map.plane(0, boundary);
                    let first = plane.first_right(lo, hi);
                    assert!(!plane.left_of(first), "{lo} {hi} {count} {boundary}");
                    assert!(plane.left_of(first.next_down()) || first == lo);
                    // Random centroids, and the ulps around the position.
                    let mut c = first.next_down().next_down();
                    for k in 0..200 {
                        let c_k = if k < 5 {
                            c = c.next_up();
                            c
                        } else {
                            lo + (hi - lo) * rng.signed().abs()
                        };
                        let bin = map.bins(Vec3A::splat(c_k))[0];
                        assert_eq!(c_k < first, bin < boundary, "{c_k} in {lo}..{hi}");
                    }
                }
            }
        }
    }

    #[test]
    fn axes_spread_less_than_the_fraction_are_left_out() {
        assert_eq!(wide_axes(Vec3A::new(100.0, 1.0, 80.0), 0.125), 0b101);
        assert_eq!(wide_axes(Vec3A::new(100.0, 20.0, 80.0), 0.125), 0b111);
        assert_eq!(wide_axes(Vec3A::new(3.0, 100.0, 0.0), 0.125), 0b010);
        assert_eq!(wide_axes(Vec3A::new(5.0, 5.0, 5.0), 1.0), 0b111);
        assert_eq!(wide_axes(Vec3A::new(100.0, 20.0, 80.0), 0.7), 0b101);
        assert_eq!(wide_axes(Vec3A::new(100.0, 20.0, 80.0), 1.0), 0b001);
        // Flat axes too are binned when nothing is left out (the sweep skips them).
        assert_eq!(wide_axes(Vec3A::new(0.0, 0.0, 3.0), 0.0), 0b111);
    }
}
