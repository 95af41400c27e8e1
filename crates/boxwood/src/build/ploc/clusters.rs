//! The clusters of one PLOC iteration: boxes as six coordinate arrays (structure of arrays, so the
//! search loads eight clusters' coordinate per instruction), and the tree node each cluster is.
//!
//! The box arrays have [`PAD`] slots before the first cluster and after the last holding the box of
//! everything, whose union with any cluster has infinite area: the search reads a fixed number of
//! neighbours on either side of every cluster without a bounds test, and never picks those.
//!
//! Two sets are allocated once, for all primitives, and used in turn (each iteration reads one and
//! writes the next): no iteration allocates. Iterations write disjoint parts of the next set in
//! parallel ([`for_each_part`]), each part at an offset given by a prefix sum over the chunks.

use glam::Vec3;

use super::layout::Made;
use super::CHUNK;
use crate::build::lbvh::LEAF;
use crate::build::BuildConfig;
use crate::{parallel, Aabb};

/// Padding slots on either side of the clusters' boxes: the largest radius and one block of lanes.
pub(super) const PAD: usize = BuildConfig::MAX_PLOC_RADIUS as usize + 8;

/// The clusters `0 .. len`; the arrays hold room for every primitive.
pub(super) struct Clusters {
    /// Cluster `i`'s box at `PAD + i`.
    pub lo: [Vec<f32>; 3],
    pub hi: [Vec<f32>; 3],
    /// An internal node of the tree being built, or `LEAF | sorted position`.
    pub node: Vec<u32>,
    pub len: usize,
}

/// Where a chunk's output starts: its first cluster of the next set and its first new internal node,
/// both counted from the start of the iteration's output.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(super) struct Offsets {
    pub clusters: u32,
    pub merges: u32,
}

impl Clusters {
    /// Room for `capacity` clusters, none yet (zeroed pages, mapped when first written).
    pub fn with_capacity(capacity: usize) -> Self {
        let zeros = || vec![0.0f32; capacity + 2 * PAD];
        let mut c = Clusters {
            lo: [zeros(), zeros(), zeros()],
            hi: [zeros(), zeros(), zeros()],
            node: vec![0; capacity],
            len: 0,
        };
        c.pad(0..PAD);
        c
    }

    /// Fills the box slots `slots` with padding.
    fn pad(&mut self, slots: std::ops::Range<usize>) {
        for axis in 0..3 {
            self.lo[axis][slots.clone()].fill(f32::NEG_INFINITY);
            self.hi[axis][slots.clone()].fill(f32::INFINITY);
        }
    }

    /// Sets the number of clusters (written by [`Clusters::parts`]) and pads after them.
    pub fn set_len(&mut self, len: usize) {
        self.len = len;
        self.pad(PAD + len..2 * PAD + len);
    }

    /// One cluster per box, moved and scaled into the unit cube (in `f64`, then rounded), so that no
    /// union area overflows or vanishes whatever the coordinates.
    pub fn from_boxes(boxes: &[Aabb]) -> Self {
        let bounds = boxes.iter().fold(Aabb::EMPTY, |b, p| b.union(p));
        let origin = bounds.min.as_dvec3();
        let extent = (bounds.max.as_dvec3() - origin).max_element();
        let scale = if extent > 0.0 { 1.0 / extent } else { 1.0 };
        let unit = |v: Vec3| ((v.as_dvec3() - origin) * scale).as_vec3();
        let mut c = Clusters::with_capacity(boxes.len());
        let chunks = boxes.len().div_ceil(CHUNK);
        let starts: Vec<Offsets> = (0..=chunks)
            .map(|k| Offsets {
                clusters: (k * CHUNK).min(boxes.len()) as u32,
                merges: 0,
            })
            .collect();
        for_each_part(c.parts(), &mut [], &starts, &|k, mut out, _| {
            let first = k * CHUNK;
            for (t, b) in boxes[first..first + out.len()].iter().enumerate() {
                out.set(t, unit(b.min), unit(b.max), LEAF | (first + t) as u32);
            }
        });
        c.set_len(boxes.len());
        c
    }

    /// The slots of every cluster there is room for, to be written.
    pub fn parts(&mut self) -> ClustersMut<'_> {
        let n = self.node.len();
        let [lx, ly, lz] = self.lo.each_mut().map(|v| &mut v[PAD..PAD + n]);
        let [hx, hy, hz] = self.hi.each_mut().map(|v| &mut v[PAD..PAD + n]);
        ClustersMut {
            lo: [lx, ly, lz],
            hi: [hx, hy, hz],
            node: &mut self.node,
        }
    }

    pub fn lo(&self, i: usize) -> Vec3 {
        let i = PAD + i;
        Vec3::new(self.lo[0][i], self.lo[1][i], self.lo[2][i])
    }

    pub fn hi(&self, i: usize) -> Vec3 {
        let i = PAD + i;
        Vec3::new(self.hi[0][i], self.hi[1][i], self.hi[2][i])
    }
}

/// A run of cluster slots being written.
pub(super) struct ClustersMut<'a> {
    lo: [&'a mut [f32]; 3],
    hi: [&'a mut [f32]; 3],
    node: &'a mut [u32],
}

impl<'a> ClustersMut<'a> {
    pub fn len(&self) -> usize {
        self.node.len()
    }

    pub fn set(&mut self, t: usize, lo: Vec3, hi: Vec3, node: u32) {
        for axis in 0..3 {
            self.lo[axis][t] = lo[axis];
            self.hi[axis][t] = hi[axis];
        }
        self.node[t] = node;
    }

    fn split_at(self, mid: usize) -> (Self, Self) {
        let [lx, ly, lz] = self.lo.map(|s| s.split_at_mut(mid));
        let [hx, hy, hz] = self.hi.map(|s| s.split_at_mut(mid));
        let (na, nb) = self.node.split_at_mut(mid);
        (
            ClustersMut {
                lo: [lx.0, ly.0, lz.0],
                hi: [hx.0, hy.0, hz.0],
                node: na,
            },
            ClustersMut {
                lo: [lx.1, ly.1, lz.1],
                hi: [hx.1, hy.1, hz.1],
                node: nb,
            },
        )
    }
}

/// `f(k, clusters, made)` for every chunk `k` (`starts` has one entry per chunk and one for the end),
/// each given its own slots of `out` and of the new internal nodes `made`, from its offsets up to the
/// next chunk's; in parallel, the chunks halved recursively. `out` and `made` start at `starts[0]`.
pub(super) fn for_each_part<F>(out: ClustersMut<'_>, made: &mut [Made], starts: &[Offsets], f: &F)
where
    F: Fn(usize, ClustersMut<'_>, &mut [Made]) + Sync,
{
    fn go<F>(first_chunk: usize, out: ClustersMut<'_>, made: &mut [Made], starts: &[Offsets], f: &F)
    where
        F: Fn(usize, ClustersMut<'_>, &mut [Made]) + Sync,
    {
        let chunks = starts.len() - 1;
        let [first, last] = [starts[0], starts[chunks]];
        let (out, _) = out.split_at((last.clusters - first.clusters) as usize);
        let (made, _) = made.split_at_mut((last.merges - first.merges) as usize);
        if chunks == 1 {
            return f(first_chunk, out, made);
        }
        let mid = chunks / 2;
        let (out_a, out_b) = out.split_at((starts[mid].clusters - first.clusters) as usize);
        let (made_a, made_b) = made.split_at_mut((starts[mid].merges - first.merges) as usize);
        parallel::join(
            || go(first_chunk, out_a, made_a, &starts[..=mid], f),
            || go(first_chunk + mid, out_b, made_b, &starts[mid..], f),
        );
    }
    if starts.len() > 1 {
        go(0, out, made, starts, f);
    }
}
