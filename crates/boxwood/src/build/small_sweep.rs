//! The exact SAH sweep for small nodes: sort along each axis and try every split position.
//!
//! For a handful of primitives this is cheaper than setting up bins, and it finds the best object split
//! rather than the best bin boundary. Orders are sorted as small index arrays and applied once, so the
//! 48-byte records move only for the winning axis. The sort is a sorting network, without branches on
//! the keys: an insertion sort's comparisons of random keys are mispredicted about half the time,
//! which at these sizes costs more than the network's extra comparisons.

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
    for axis in (0..3).filter(|a| axes >> a & 1 == 1) {
        // Sort (centroid, position) pairs as integers: the float's bits made order-preserving in the
        // high half, the position in the low half.
        let mut keys = [u64::MAX; MAX_BINS];
        for (k, key) in keys[..n].iter_mut().enumerate() {
            *key = (sortable_bits(prims[k].centroid[axis]) as u64) << 32 | k as u64;
        }
        sort_keys(&mut keys, n);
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
        // The axis's best position, chosen without a branch: which position wins is unpredictable.
        let better = |cost: f32, i: usize, (best_cost, best_i): (f32, usize)| {
            // `|` and `&` rather than `||` and `&&`: no branches.
            (cost < best_cost) | ((cost == best_cost) & (balance(i) < balance(best_i)))
        };
        let mut axis_best = (f32::INFINITY, n / 2);
        let mut left = Bin::EMPTY;
        for (i, right) in right_area.iter().enumerate().take(n).skip(1) {
            left.add(prim(i - 1));
            let cost = left.half_area() * i as f32 + right * (n - i) as f32;
            let take = better(cost, i, axis_best);
            axis_best.0 = if take { cost } else { axis_best.0 };
            axis_best.1 = if take { i } else { axis_best.1 };
        }
        if better(axis_best.0, axis_best.1, (best.cost, best.left_count)) {
            best = SmallSplit {
                left_count: axis_best.1,
                cost: axis_best.0,
                order,
            };
        }
    }
    best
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
