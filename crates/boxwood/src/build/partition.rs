//! Splitting a run of primitives in place, with the bounds of both sides grown on the way.

use super::prim_ref::{PrimRef, RunBounds};
use crate::parallel;

/// The two sides of a split node: `left` holds the first `left_count` primitives of its run.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Partition {
    pub left_count: usize,
    pub left: RunBounds,
    pub right: RunBounds,
}

/// Moves the primitives for which `goes_left` holds to the front. Returns `None` when one side would
/// be empty.
///
/// A split plane through a node sends primitives either way at random, so a branch on the side
/// would be mispredicted about half the time; nothing here branches on it. Blocks of [`BLOCK`]
/// primitives at both ends are classified into lists of the misplaced ones, which are then swapped
/// pairwise (Edelkamp and Weiss 2016, "BlockQuicksort"), so only misplaced primitives move; the middle
/// left over takes [`partition_rest`]. The bounds of both sides are grown afterwards, in one pass
/// each over memory still in cache.
#[inline]
pub(crate) fn partition_by(
    prims: &mut [PrimRef],
    mut goes_left: impl FnMut(&PrimRef) -> bool,
) -> Option<Partition> {
    let n = prims.len();
    // `prims[..l]` goes left and `prims[r..]` right; the blocks are `prims[l..l + BLOCK]` and
    // `prims[r - BLOCK..r]`, and the lists hold their misplaced primitives not yet swapped, by
    // offset from `l` and from `r - 1`.
    let (mut l, mut r) = (0, n);
    let (mut wrong_left, mut wrong_right) = ([0u8; BLOCK], [0u8; BLOCK]);
    let (mut from_left, mut count_left, mut from_right, mut count_right) = (0, 0, 0, 0);
    while r - l >= 2 * BLOCK {
        if count_left == 0 {
            from_left = 0;
            for (i, p) in prims[l..l + BLOCK].iter().enumerate() {
                wrong_left[count_left] = i as u8;
                count_left += usize::from(!goes_left(p));
            }
        }
        if count_right == 0 {
            from_right = 0;
            for (i, p) in prims[r - BLOCK..r].iter().rev().enumerate() {
                wrong_right[count_right] = i as u8;
                count_right += usize::from(goes_left(p));
            }
        }
        let swaps = count_left.min(count_right);
        for k in 0..swaps {
            let a = l + wrong_left[from_left + k] as usize;
            let b = r - 1 - wrong_right[from_right + k] as usize;
            prims.swap(a, b);
        }
        (from_left, count_left) = (from_left + swaps, count_left - swaps);
        (from_right, count_right) = (from_right + swaps, count_right - swaps);
        if count_left == 0 {
            l += BLOCK;
        }
        if count_right == 0 {
            r -= BLOCK;
        }
    }
    // A block with misplaced primitives left is still inside `l..r`, which is classified again.
    let left = l + partition_rest(&mut prims[l..r], goes_left);
    (left > 0 && left < n).then(|| Partition {
        left_count: left,
        left: RunBounds::of(&prims[..left]),
        right: RunBounds::of(&prims[left..]),
    })
}

/// The block length of [`partition_by`].
const BLOCK: usize = 32;

/// Moves the primitives for which `goes_left` holds to the front and returns how many there are:
/// every primitive is swapped with the first one of the right side found so far, whichever side it
/// goes to, and only the cursor moves by the side (Lomuto's scheme without its branch).
#[inline(always)]
fn partition_rest(prims: &mut [PrimRef], mut goes_left: impl FnMut(&PrimRef) -> bool) -> usize {
    let mut left = 0;
    for i in 0..prims.len() {
        let is_left = goes_left(&prims[i]);
        // `left <= i`: the run before `i` holds `left` primitives of the left side, then the right.
        prims.swap(i, left);
        left += usize::from(is_left);
    }
    left
}

/// Like [`partition_by`], but from `src` into `dst` (as long), without a branch on the side: every
/// primitive is stored at both the next left and the next right position of `dst` and only the cursor
/// of its side moves on. A split plane through a node sends primitives either way at random, so the
/// branch of the in-place version is mispredicted about half the time. The right side ends up in
/// reverse order, which only changes the order of equal work below.
#[inline]
pub(crate) fn partition_into(
    src: &[PrimRef],
    dst: &mut [PrimRef],
    goes_left: impl FnMut(&PrimRef) -> bool,
) -> Option<Partition> {
    let n = src.len();
    let left = split_into(src, &mut dst[..n], goes_left);
    (left > 0 && left < n).then(|| Partition {
        left_count: left,
        left: RunBounds::of(&dst[..left]),
        right: RunBounds::of(&dst[left..n]),
    })
}

/// The loop of [`partition_into`] into `dst` (as long as `src`): returns the left count.
#[inline(always)]
fn split_into(
    src: &[PrimRef],
    dst: &mut [PrimRef],
    mut goes_left: impl FnMut(&PrimRef) -> bool,
) -> usize {
    let n = src.len();
    assert_eq!(dst.len(), n, "room for every primitive");
    let (mut left, mut right) = (0, n);
    for p in src {
        let p = *p;
        let is_left = goes_left(&p);
        // After `i` primitives, `left + (n - right) == i < n`, so `left <= i < right` and both
        // stores are in bounds.
        debug_assert!(left < right && right <= n);
        unsafe {
            *dst.get_unchecked_mut(left) = p;
            *dst.get_unchecked_mut(right - 1) = p;
        }
        left += usize::from(is_left);
        right -= usize::from(!is_left);
    }
    left
}

/// [`partition_into`] of a long run by all threads, the split ending in `src`: each chunk of `src`
/// splits into its own part of `dst` (`dst` as long as `src`), then every chunk's left side is
/// copied back to the front of `src`, in chunk order, and every right side after them. The chunks do
/// not depend on the thread count, so neither does the result.
pub(crate) fn partition_in_chunks(
    src: &mut [PrimRef],
    dst: &mut [PrimRef],
    chunk: usize,
    goes_left: impl Fn(&PrimRef) -> bool + Sync,
) -> Option<Partition> {
    let n = src.len();
    let dst = &mut dst[..n];
    let sides = {
        let src = &*src;
        parallel::map_chunks_mut(dst, chunk, |k, part| {
            let left = split_into(&src[k * chunk..][..part.len()], part, &goes_left);
            (
                left,
                RunBounds::of(&part[..left]),
                RunBounds::of(&part[left..]),
            )
        })
    };
    let left_count: usize = sides.iter().map(|&(left, _, _)| left).sum();
    if left_count == 0 || left_count == n {
        return None;
    }
    // Each chunk's part of `dst` with the two places in `src` its sides go to.
    let (mut lefts, mut rights) = src.split_at_mut(left_count);
    let mut copies = Vec::with_capacity(sides.len());
    for (part, &(left, _, _)) in dst.chunks(chunk).zip(&sides) {
        let (to_left, rest) = std::mem::take(&mut lefts).split_at_mut(left);
        let (to_right, others) = std::mem::take(&mut rights).split_at_mut(part.len() - left);
        (lefts, rights) = (rest, others);
        copies.push((part, to_left, to_right));
    }
    parallel::for_each_chunk_mut(&mut copies, 1, |_, copy| {
        let [(part, to_left, to_right)] = copy else {
            unreachable!("chunks of one")
        };
        let (left, right) = part.split_at(to_left.len());
        to_left.copy_from_slice(left);
        to_right.copy_from_slice(right);
    });
    let union = |side: fn(&(usize, RunBounds, RunBounds)) -> RunBounds| {
        sides
            .iter()
            .fold(RunBounds::EMPTY, |all, s| all.union(&side(s)))
    };
    Some(Partition {
        left_count,
        left: union(|s| s.1),
        right: union(|s| s.2),
    })
}

/// Splits at the count median along `axis`, ordering by centroid and then by primitive index so the
/// result is unique even when centroids coincide. Needs at least two primitives.
pub(crate) fn count_median(prims: &mut [PrimRef], axis: usize) -> Partition {
    debug_assert!(prims.len() >= 2);
    let mid = prims.len() / 2;
    prims.select_nth_unstable_by(mid, |a, b| {
        a.centroid[axis]
            .total_cmp(&b.centroid[axis])
            .then(a.id.cmp(&b.id))
    });
    Partition {
        left_count: mid,
        left: RunBounds::of(&prims[..mid]),
        right: RunBounds::of(&prims[mid..]),
    }
}

/// The bounds `partition` gives are those of the two sides of `prims`.
#[cfg(test)]
pub(crate) fn assert_bounds_of_sides(prims: &[PrimRef], partition: &Partition) {
    let (left, right) = prims.split_at(partition.left_count);
    for (side, bounds) in [(left, partition.left), (right, partition.right)] {
        let of = RunBounds::of(side);
        assert_eq!(
            (of.min, of.max, of.centroid_min, of.centroid_max),
            (
                bounds.min,
                bounds.max,
                bounds.centroid_min,
                bounds.centroid_max
            )
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::build::top_down::prim_refs;
    use crate::test_rng::TestRng;

    /// Every length around the block sizes, with few, half and most primitives going left: the
    /// primitives are the same ones afterwards, each on its side, and the bounds are those of the
    /// sides.
    #[test]
    fn partition_by_sends_each_primitive_to_its_side() {
        let mut rng = TestRng(5);
        for n in (0..=4 * BLOCK + 3).chain([257, 1000]) {
            for share in [0.05, 0.5, 0.95] {
                let boxes = rng.varied_boxes(n);
                let centroids: Vec<_> = boxes.iter().map(|b| b.centroid()).collect();
                let goes = |p: &PrimRef| (p.id as f32 * 0.618_034).fract() < share;
                let mut prims = prim_refs(&boxes, &centroids);
                let expected_left = prims.iter().filter(|p| goes(p)).count();
                let partition = partition_by(&mut prims, goes);
                let mut ids: Vec<u32> = prims.iter().map(|p| p.id).collect();
                ids.sort_unstable();
                assert!(ids.iter().copied().eq(0..n as u32), "{n}: a permutation");
                let Some(partition) = partition else {
                    assert!(expected_left == 0 || expected_left == n, "{n} {share}");
                    continue;
                };
                let (left, right) = prims.split_at(partition.left_count);
                assert_eq!(left.len(), expected_left, "{n} {share}");
                assert!(left.iter().all(goes) && !right.iter().any(goes));
                assert_bounds_of_sides(&prims, &partition);
            }
        }
    }
}
