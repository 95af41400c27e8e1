//! Splitting a run of primitives in place, with the bounds of both sides grown on the way.

use super::prim_ref::{PrimRef, RunBounds};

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
