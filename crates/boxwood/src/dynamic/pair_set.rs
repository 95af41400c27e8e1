//! Pair sets as sorted vectors of `u64` keys (`min << 32 | max` of the two proxy slots): merging and
//! differencing are linear scans, and the order is the same for any thread count.

use super::query::overlaps;
use crate::prefetch::prefetch;
use crate::Aabb;

/// The key of the unordered pair `{a, b}`.
#[inline]
pub(crate) fn pair_key(a: u32, b: u32) -> u64 {
    let (lo, hi) = if a < b { (a, b) } else { (b, a) };
    (u64::from(lo) << 32) | u64::from(hi)
}

/// The two slots of a key, smaller first.
#[inline]
pub(crate) fn pair_slots(key: u64) -> (u32, u32) {
    ((key >> 32) as u32, key as u32)
}

/// `out = {k in a : keep(k)} ∪ b` for sorted, duplicate-free inputs: the filter and the merge in one pass.
pub(crate) fn merge_kept_into(
    a: &[u64],
    mut keep: impl FnMut(u64) -> bool,
    b: &[u64],
    out: &mut Vec<u64>,
) {
    out.clear();
    out.reserve(a.len() + b.len());
    let mut j = 0;
    for &x in a {
        if !keep(x) {
            continue;
        }
        while j < b.len() && b[j] < x {
            out.push(b[j]);
            j += 1;
        }
        j += usize::from(j < b.len() && b[j] == x);
        out.push(x);
    }
    out.extend_from_slice(&b[j..]);
}

/// How many keys ahead [`overlapping_into`] asks for the second box: enough to cover a memory load.
const PREFETCH_AHEAD: usize = 16;

/// `out` = the keys of `keys` whose two boxes in `boxes` (indexed by slot) overlap, in order. The first
/// slots of sorted keys rise steadily, the second ones jump about the table, so their boxes are
/// prefetched a few keys ahead.
pub(crate) fn overlapping_into(keys: &[u64], boxes: &[Aabb], out: &mut Vec<u64>) {
    out.clear();
    for (i, &k) in keys.iter().enumerate() {
        if let Some(&ahead) = keys.get(i + PREFETCH_AHEAD) {
            prefetch(boxes, pair_slots(ahead).1 as usize);
        }
        let (a, b) = pair_slots(k);
        if overlaps(&boxes[a as usize], &boxes[b as usize]) {
            out.push(k);
        }
    }
}

/// Calls `begun` for each key of `new` missing from `old` and `ended` for each key of `old` missing from
/// `new` (both sorted, duplicate-free), in key order.
pub(crate) fn difference(
    old: &[u64],
    new: &[u64],
    mut begun: impl FnMut(u64),
    mut ended: impl FnMut(u64),
) {
    let (mut i, mut j) = (0, 0);
    while i < old.len() && j < new.len() {
        let (x, y) = (old[i], new[j]);
        if x < y {
            ended(x);
            i += 1;
        } else if y < x {
            begun(y);
            j += 1;
        } else {
            i += 1;
            j += 1;
        }
    }
    old[i..].iter().for_each(|&x| ended(x));
    new[j..].iter().for_each(|&y| begun(y));
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_are_unordered_and_sort_by_smaller_then_larger() {
        assert_eq!(pair_key(3, 1), pair_key(1, 3));
        assert_eq!(pair_slots(pair_key(7, 2)), (2, 7));
        assert!(pair_key(1, 9) < pair_key(2, 3));
    }

    #[test]
    fn merge_and_difference_agree_with_sets() {
        let a = [1u64, 4, 5, 9];
        let b = [2u64, 4, 10];
        let mut out = Vec::new();
        merge_kept_into(&a, |_| true, &b, &mut out);
        assert_eq!(out, [1, 2, 4, 5, 9, 10]);
        merge_kept_into(&a, |k| k != 4 && k != 9, &b, &mut out);
        assert_eq!(out, [1, 2, 4, 5, 10]);
        merge_kept_into(&a, |_| false, &[], &mut out);
        assert!(out.is_empty());
        merge_kept_into(&[], |_| true, &b, &mut out);
        assert_eq!(out, b);
        let (mut begun, mut ended) = (Vec::new(), Vec::new());
        difference(&a, &b, |k| begun.push(k), |k| ended.push(k));
        assert_eq!(begun, [2, 10]);
        assert_eq!(ended, [1, 5, 9]);
    }

    #[test]
    fn overlapping_keeps_touching_pairs_only() {
        use glam::Vec3;
        let unit = |x: f32| Aabb::new(Vec3::new(x, 0.0, 0.0), Vec3::new(x + 1.0, 1.0, 1.0));
        // Slots 0 and 1 touch, 2 is apart; enough keys to run the prefetch past the end.
        let boxes: Vec<Aabb> = [0.0, 1.0, 5.0].into_iter().map(unit).collect();
        let keys: Vec<u64> = (0..40)
            .map(|i| [pair_key(0, 1), pair_key(0, 2), pair_key(1, 2)][i % 3])
            .collect();
        let mut out = Vec::new();
        overlapping_into(&keys, &boxes, &mut out);
        assert_eq!(out, vec![pair_key(0, 1); 14]);
    }
}
