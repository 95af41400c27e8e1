//! The exact SAH sweep for small nodes: sort along each axis and try every split position.
//!
//! For a handful of primitives this is cheaper than setting up bins, and it finds the best object split
//! rather than the best bin boundary. Orders are sorted as small index arrays and applied once, so the
//! 48-byte records move only for the winning axis.

use super::binned_sah::{Bin, MAX_BINS};
use super::prim_ref::PrimRef;

/// The best split found: along `axis`, the first `left_count` primitives in centroid order, at `cost`
/// (half area times primitive count).
pub(crate) struct SmallSplit {
    pub left_count: usize,
    pub cost: f32,
    order: [u8; MAX_BINS],
}

impl SmallSplit {
    /// Reorders `prims` along the split's axis (using `spare` as room), ready to cut at `left_count`.
    pub fn apply(&self, prims: &mut [PrimRef], spare: &mut Vec<PrimRef>) {
        spare.clear();
        spare.extend(self.order[..prims.len()].iter().map(|&k| prims[k as usize]));
        prims.copy_from_slice(spare);
    }
}

/// The bits of a float as an integer with the same order (`total_cmp` order).
fn sortable_bits(f: f32) -> u32 {
    let b = f.to_bits();
    if b >> 31 == 1 {
        !b
    } else {
        b | 1 << 31
    }
}

fn half_area(p: &PrimRef) -> f32 {
    let mut b = Bin::EMPTY;
    b.add(p);
    b.half_area()
}

/// Two primitives have one split: what the sweep below finds for them (x wins the tie between axes,
/// the pair in x-centroid order), without sorting three times. Nodes of two are common at the bottom
/// of every tree.
fn pair_split(prims: &[PrimRef]) -> SmallSplit {
    let mut order = [0u8; MAX_BINS];
    if sortable_bits(prims[1].centroid.x) < sortable_bits(prims[0].centroid.x) {
        order[0] = 1;
    } else {
        order[1] = 1;
    }
    SmallSplit {
        left_count: 1,
        cost: prims.iter().map(half_area).sum(),
        order,
    }
}

/// The cheapest split over every axis and position of 2 to [`MAX_BINS`] primitives. Equal centroids
/// keep their current order, and equal costs go to the more balanced split, which keeps trees over
/// coincident boxes shallow.
pub(crate) fn best_split(prims: &[PrimRef]) -> SmallSplit {
    let n = prims.len();
    debug_assert!((2..=MAX_BINS).contains(&n));
    if n == 2 {
        return pair_split(prims);
    }
    let balance = |k: usize| k.abs_diff(n / 2);
    let mut right_area = [0.0f32; MAX_BINS];
    let mut identity = [0u8; MAX_BINS];
    for (k, o) in identity[..n].iter_mut().enumerate() {
        *o = k as u8;
    }
    // Costs that overflow to infinity (boxes near f32::MAX) never win: the count median in the given
    // order remains.
    let mut best = SmallSplit {
        left_count: n / 2,
        cost: f32::INFINITY,
        order: identity,
    };
    for axis in 0..3 {
        // Sort (centroid, position) pairs as integers: the float's bits made order-preserving in the
        // high half, the position in the low half.
        let mut keys = [0u64; MAX_BINS];
        for (k, key) in keys[..n].iter_mut().enumerate() {
            *key = (sortable_bits(prims[k].centroid[axis]) as u64) << 32 | k as u64;
        }
        keys[..n].sort_unstable();
        let mut order = identity;
        for (o, key) in order[..n].iter_mut().zip(&keys) {
            *o = *key as u8;
        }
        let prim = |k: usize| &prims[order[k] as usize];
        let mut acc = Bin::EMPTY;
        for i in (1..n).rev() {
            acc.add(prim(i));
            right_area[i] = acc.half_area();
        }
        let mut left = Bin::EMPTY;
        for (i, right) in right_area.iter().enumerate().take(n).skip(1) {
            left.add(prim(i - 1));
            let cost = left.half_area() * i as f32 + right * (n - i) as f32;
            if cost < best.cost || (cost == best.cost && balance(i) < balance(best.left_count)) {
                best = SmallSplit {
                    left_count: i,
                    cost,
                    order,
                };
            }
        }
    }
    best
}
