//! The exact SAH sweep for small nodes: sort along each axis and try every split position.
//!
//! For a handful of primitives this is cheaper than setting up bins, and it finds the best object split
//! rather than the best bin boundary. Orders are sorted as small index arrays and applied once, so the
//! 48-byte records move only for the winning axis. The sort is a sorting network, without branches on
//! the keys: an insertion sort's comparisons of random keys are mispredicted about half the time,
//! which at these sizes costs more than the network's extra comparisons.

use super::binned_sah::{Bin, MAX_BINS};
use super::partition::Partition;
use super::prim_ref::{PrimRef, RunBounds};

/// The best split found: along `axis`, the first `left_count` primitives in centroid order, at `cost`
/// (half area times primitive count).
pub(crate) struct SmallSplit {
    pub left_count: usize,
    pub cost: f32,
    order: [u8; MAX_BINS],
}

impl SmallSplit {
    /// Reorders `prims` along the split's axis (using `spare` as room) and cuts them at `left_count`;
    /// the bounds of both sides are grown on the way.
    pub fn apply(&self, prims: &mut [PrimRef], spare: &mut Vec<PrimRef>) -> Partition {
        let (mut left, mut right) = (RunBounds::EMPTY, RunBounds::EMPTY);
        let order = &self.order[..prims.len()];
        spare.clear();
        spare.extend(order[..self.left_count].iter().map(|&k| {
            let p = prims[k as usize];
            left.grow(&p);
            p
        }));
        spare.extend(order[self.left_count..].iter().map(|&k| {
            let p = prims[k as usize];
            right.grow(&p);
            p
        }));
        prims.copy_from_slice(spare);
        Partition {
            left_count: self.left_count,
            left,
            right,
        }
    }
}

/// The bits of a float as an integer with the same order (`total_cmp` order): negative floats have
/// all their bits flipped, others only the sign bit, without a branch on the sign.
fn sortable_bits(f: f32) -> u32 {
    let b = f.to_bits();
    let negative = ((b as i32) >> 31) as u32;
    b ^ (negative | 1 << 31)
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

/// The cheapest split over every position along the axes in `axes` (axis `a` is bit `a`; at least
/// one) of 2 to [`MAX_BINS`] primitives; two primitives are split along x whatever `axes` says.
/// Equal centroids keep their current order, and equal costs go to the more balanced split, which
/// keeps trees over coincident boxes shallow.
pub(crate) fn best_split(prims: &[PrimRef], axes: u8) -> SmallSplit {
    let n = prims.len();
    debug_assert!((2..=MAX_BINS).contains(&n));
    if n == 2 {
        return pair_split(prims);
    }
    let mut right_area = [0.0f32; MAX_BINS];
    // `orders[0]` is the given order, `orders[1 + axis]` the order along `axis`.
    let mut orders = [[0u8; MAX_BINS]; 4];
    for (k, o) in orders[0][..n].iter_mut().enumerate() {
        *o = k as u8;
    }
    // Every candidate is one integer, the least wins, so the choice takes no branch (which position
    // wins is unpredictable): the cost's bits (costs are never negative, so their bits order as the
    // costs do, with NaN above infinity), then the distance from the count median (equal costs go to
    // the more balanced split), then the order and the position (the earlier wins a tie). Costs that
    // overflow to infinity (boxes near f32::MAX) never win: the count median in the given order
    // remains.
    let candidate = |cost: f32, order: usize, i: usize| {
        u64::from(cost.to_bits()) << 32
            | (i.abs_diff(n / 2) as u64) << 16
            | (order as u64) << 8
            | i as u64
    };
    let mut best = candidate(f32::INFINITY, 0, n / 2);
    for axis in (0..3).filter(|a| axes >> a & 1 == 1) {
        // Sort (centroid, position) pairs as integers: the float's bits made order-preserving in the
        // high half, the position in the low half.
        let mut keys = [u64::MAX; MAX_BINS];
        for (k, key) in keys[..n].iter_mut().enumerate() {
            *key = (sortable_bits(prims[k].centroid[axis]) as u64) << 32 | k as u64;
        }
        sort_keys(&mut keys, n);
        let order = &mut orders[1 + axis];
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
            best = best.min(candidate(cost, 1 + axis, i));
        }
    }
    SmallSplit {
        left_count: (best & 0xff) as usize,
        cost: f32::from_bits((best >> 32) as u32),
        order: orders[(best >> 8 & 0xff) as usize],
    }
}

/// Applies a list of comparators `(a, b)` to an array of keys: each leaves the smaller key at `a`.
macro_rules! network {
    ($keys:ident; $(($a:literal, $b:literal)),* $(,)?) => {{
        $(
            let (x, y) = ($keys[$a], $keys[$b]);
            $keys[$a] = x.min(y);
            $keys[$b] = x.max(y);
        )*
    }};
}
/// Sorts `keys[..n]` (distinct keys, the rest `u64::MAX`) with the smallest network that covers `n`:
/// Batcher's odd-even merge sorts of 8 and 16 keys, written out so that every comparator compiles
/// to a compare and two conditional moves on registers. More keys (only with more than 16 bins) take
/// the library sort.
fn sort_keys(keys: &mut [u64; MAX_BINS], n: usize) {
    match n {
        0..=8 => network!(keys; (0, 1), (2, 3), (4, 5), (6, 7), (0, 2), (1, 3), (4, 6), (5, 7),
            (1, 2), (5, 6), (0, 4), (1, 5), (2, 6), (3, 7), (2, 4), (3, 5), (1, 2), (3, 4), (5, 6)),
        9..=16 => network!(keys; (0, 1), (2, 3), (4, 5), (6, 7), (8, 9), (10, 11), (12, 13),
            (14, 15), (0, 2), (1, 3), (4, 6), (5, 7), (8, 10), (9, 11), (12, 14), (13, 15), (1, 2),
            (5, 6), (9, 10), (13, 14), (0, 4), (1, 5), (2, 6), (3, 7), (8, 12), (9, 13), (10, 14),
            (11, 15), (2, 4), (3, 5), (10, 12), (11, 13), (1, 2), (3, 4), (5, 6), (9, 10), (11, 12),
            (13, 14), (0, 8), (1, 9), (2, 10), (3, 11), (4, 12), (5, 13), (6, 14), (7, 15), (4, 8),
            (5, 9), (6, 10), (7, 11), (2, 4), (3, 5), (6, 8), (7, 9), (10, 12), (11, 13), (1, 2),
            (3, 4), (5, 6), (7, 8), (9, 10), (11, 12), (13, 14)),
        _ => keys[..n].sort_unstable(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_rng::TestRng;

    /// A network sorts every input if it sorts every input of zeros and ones (Knuth's 0-1 principle):
    /// `n` ones and zeros, shifted up so that they stay distinct, then the padding.
    fn sorts_every_bit_pattern(n: usize) {
        for bits in 0u32..1 << n {
            let mut keys = [u64::MAX; MAX_BINS];
            for (k, key) in keys[..n].iter_mut().enumerate() {
                *key = u64::from(bits >> k & 1) << 32 | k as u64;
            }
            sort_keys(&mut keys, n);
            let ones = keys[..n].iter().map(|k| k >> 32).collect::<Vec<_>>();
            assert!(ones.is_sorted(), "{n}: {bits:b}");
        }
    }

    /// The sweep's choice, written the plain way: every axis of `axes` in a stable sort by centroid,
    /// every position; the least cost wins, then the more balanced split, then the earlier axis and
    /// position; the count median in the given order when every cost is infinite.
    fn reference_split(prims: &[PrimRef], axes: u8) -> (usize, f32, Vec<u32>) {
        let n = prims.len();
        let mut best = (n / 2, f32::INFINITY, prims.iter().map(|p| p.id).collect());
        for axis in (0..3).filter(|a| axes >> a & 1 == 1) {
            let mut sorted = prims.to_vec();
            sorted.sort_by(|a, b| a.centroid[axis].total_cmp(&b.centroid[axis]));
            for i in 1..n {
                let (mut left, mut right) = (Bin::EMPTY, Bin::EMPTY);
                sorted[..i].iter().for_each(|p| left.add(p));
                sorted[i..].iter().rev().for_each(|p| right.add(p));
                let cost = left.half_area() * i as f32 + right.half_area() * (n - i) as f32;
                let balance = |k: usize| k.abs_diff(n / 2);
                if cost < best.1 || (cost == best.1 && balance(i) < balance(best.0)) {
                    best = (i, cost, sorted.iter().map(|p| p.id).collect());
                }
            }
        }
        best
    }

    /// Random boxes, some of them repeated so that centroids and costs tie: the sweep makes the
    /// plain choice, and `apply` cuts the reordered run with the bounds of its sides.
    #[test]
    fn the_sweep_makes_the_plain_choice() {
        let mut rng = TestRng(3);
        for round in 0..400 {
            let n = 3 + round % 14;
            let mut boxes = rng.varied_boxes(n);
            if round % 3 == 0 {
                for k in (1..n).step_by(2) {
                    boxes[k] = boxes[k - 1];
                }
            }
            let centroids: Vec<_> = boxes.iter().map(|b| b.centroid()).collect();
            let mut prims = crate::build::top_down::prim_refs(&boxes, &centroids);
            let axes = 1 + (round % 7) as u8;
            let split = best_split(&prims, axes);
            let (left_count, cost, ids) = reference_split(&prims, axes);
            assert_eq!(
                (split.left_count, split.cost),
                (left_count, cost),
                "{round}"
            );
            let partition = split.apply(&mut prims, &mut Vec::new());
            assert!(prims.iter().map(|p| p.id).eq(ids), "{round}: the order");
            crate::build::partition::assert_bounds_of_sides(&prims, &partition);
        }
    }

    #[test]
    fn the_networks_sort_every_input() {
        for n in [2, 5, 8, 9, 13, 16] {
            sorts_every_bit_pattern(n);
        }
        // 2^32 patterns are too many: random distinct keys of every length instead.
        let mut rng = TestRng(11);
        for n in 0..=MAX_BINS {
            for _ in 0..200 {
                let mut keys = [u64::MAX; MAX_BINS];
                for (k, key) in keys[..n].iter_mut().enumerate() {
                    *key = (rng.next_u64() << 5) | k as u64;
                }
                let mut expected = keys;
                expected.sort_unstable();
                sort_keys(&mut keys, n);
                assert_eq!(keys, expected, "{n} keys");
            }
        }
    }
}
