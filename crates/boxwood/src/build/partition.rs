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

/// Moves the primitives for which `goes_left` holds to the front, each one classified exactly once.
/// Returns `None` when one side would be empty.
#[inline]
pub(crate) fn partition_by(
    prims: &mut [PrimRef],
    mut goes_left: impl FnMut(&PrimRef) -> bool,
) -> Option<Partition> {
    let mut left = RunBounds::EMPTY;
    let mut right = RunBounds::EMPTY;
    let (mut i, mut j) = (0, prims.len());
    while i < j {
        // Work on a copy: growing the bounds from the just-swapped memory would read back a partly
        // overlapping store, which the CPU cannot forward.
        let p = prims[i];
        if goes_left(&p) {
            left.grow(&p);
            i += 1;
        } else {
            j -= 1;
            prims[i] = prims[j];
            prims[j] = p;
            right.grow(&p);
        }
    }
    (i > 0 && i < prims.len()).then_some(Partition {
        left_count: i,
        left,
        right,
    })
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
