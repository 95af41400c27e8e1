//! Mutual nearest neighbours merge; the clusters are compacted, in order, into the next set.
//!
//! Both steps run in parallel over the search's chunks: one pass counts what each chunk keeps and
//! merges, a prefix sum over the chunks gives each its offsets, and a second pass writes the merged
//! and the surviving clusters there, numbering the new internal nodes in position order. So the tree
//! does not depend on the thread count.
//!
//! A guard keeps the worst case bounded: when an iteration merges fewer than one cluster in
//! [`STALL_FRACTION`] (points on a line, whose unions all have zero area, or distances that grow along
//! the order, would otherwise merge one pair per iteration, quadratic time and a tree as deep as the
//! input), the clusters left unpaired are also paired with their next unpaired neighbour in the order.

use super::clusters::{for_each_part, Clusters, Offsets};
use super::layout::Made;
use super::CHUNK;
use crate::parallel;

/// An iteration that merges fewer than one cluster in this many pairs the rest in order.
pub(super) const STALL_FRACTION: usize = 32;

/// `p` and its nearest neighbour chose each other.
#[inline(always)]
fn is_mutual(nearest: &[u32], p: usize) -> bool {
    nearest[nearest[p] as usize] as usize == p
}

/// Makes `nearest` the partners of this iteration (after a stall, see the module notes, the unpaired
/// clusters are paired in order as well, by making them each other's nearest) and fills `starts` with
/// every chunk's offsets and, last, the totals: the number of clusters left and of merges.
pub(super) fn pair_up(nearest: &mut [u32], starts: &mut Vec<Offsets>) {
    let chunks = nearest.len().div_ceil(CHUNK);
    starts.clear();
    starts.resize(chunks + 1, Offsets::default());
    count(nearest, &mut starts[..chunks]);
    let merges: usize = starts[..chunks].iter().map(|s| s.merges as usize).sum();
    if merges * STALL_FRACTION < nearest.len() {
        pair_the_rest(nearest);
        count(nearest, &mut starts[..chunks]);
    }
    let mut total = Offsets::default();
    for s in starts.iter_mut() {
        let own = *s;
        *s = total;
        total.clusters += own.clusters;
        total.merges += own.merges;
    }
}

/// Each chunk's clusters kept (merged or not) and merges.
fn count(nearest: &[u32], counts: &mut [Offsets]) {
    parallel::for_each_chunk_mut(counts, 1, |k, c| {
        let positions = k * CHUNK..((k + 1) * CHUNK).min(nearest.len());
        let mut kept = 0;
        let mut merges = 0;
        for p in positions {
            let merging = is_mutual(nearest, p);
            let first = p < nearest[p] as usize;
            kept += u32::from(!merging || first);
            merges += u32::from(merging && first);
        }
        c[0] = Offsets {
            clusters: kept,
            merges,
        };
    });
}

/// Pairs every cluster without a mutual partner with the next such cluster in the order.
///
/// Rewriting an unpaired cluster's nearest never makes or breaks another pair: a cluster whose nearest
/// it is was not its mutual partner either.
fn pair_the_rest(nearest: &mut [u32]) {
    let mut waiting: Option<usize> = None;
    for p in 0..nearest.len() {
        if is_mutual(nearest, p) {
            continue;
        }
        match waiting.take() {
            Some(w) => {
                nearest[w] = p as u32;
                nearest[p] = w as u32;
            }
            None => waiting = Some(p),
        }
    }
}

/// Writes the clusters of the next iteration into `next`: each mutual pair (`partner`, from
/// [`pair_up`]) as one new internal node at the lower partner's place, numbered from `first_node` in
/// position order (its children into `made`, which starts at that node), the rest unchanged.
pub(super) fn merge(
    c: &Clusters,
    partner: &[u32],
    starts: &[Offsets],
    first_node: u32,
    made: &mut [Made],
    next: &mut Clusters,
) {
    for_each_part(next.parts(), made, starts, &|k, mut out, made| {
        let positions = k * CHUNK..((k + 1) * CHUNK).min(partner.len());
        let mut node = first_node + starts[k].merges;
        let (mut slot, mut merged) = (0, 0);
        // Without branches on the pairing, which is as good as random: every position writes its
        // slot, and only those that stay advance it (a skipped write is overwritten by the next).
        for p in positions {
            let j = partner[p] as usize;
            let merging = is_mutual(partner, p);
            let first = p < j;
            let with = if merging { j } else { p };
            let node_id = if merging { node } else { c.node[p] };
            if slot < out.len() {
                out.set(
                    slot,
                    c.lo(p).min(c.lo(with)),
                    c.hi(p).max(c.hi(with)),
                    node_id,
                );
            }
            slot += usize::from(!merging || first);
            if merged < made.len() {
                made[merged].children = [c.node[p], c.node[j]];
            }
            let merges = merging && first;
            merged += usize::from(merges);
            node += u32::from(merges);
        }
        debug_assert_eq!((slot, merged), (out.len(), made.len()));
    });
    next.set_len(starts[starts.len() - 1].clusters as usize);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stalls_pair_the_rest_in_order() {
        // Every cluster's nearest is the first: one mutual pair, a stall.
        let mut nearest = vec![0u32; 100];
        nearest[0] = 1;
        let mut starts = Vec::new();
        pair_up(&mut nearest, &mut starts);
        assert_eq!(&nearest[..6], &[1, 0, 3, 2, 5, 4]);
        assert!((0..100).all(|p| is_mutual(&nearest, p)));
        assert_eq!(
            starts,
            [
                Offsets::default(),
                Offsets {
                    clusters: 50,
                    merges: 50
                }
            ]
        );
        // One merge in twenty clusters is no stall: only mutual pairs.
        let mut nearest = vec![0u32; 20];
        nearest[0] = 1;
        pair_up(&mut nearest, &mut starts);
        assert_eq!((0..20).filter(|&p| is_mutual(&nearest, p)).count(), 2);
        assert_eq!(
            starts[1],
            Offsets {
                clusters: 19,
                merges: 1
            }
        );
    }

    #[test]
    fn offsets_count_every_chunk() {
        // Neighbours pair up (0, 1), (2, 3), ...; the last of an odd count stays alone.
        let n = 3 * CHUNK + 7;
        let mut nearest: Vec<u32> = (0..n as u32).map(|p| p ^ 1).collect();
        nearest[n - 1] = (n - 2) as u32;
        let mut starts = Vec::new();
        pair_up(&mut nearest, &mut starts);
        let per_chunk = CHUNK as u32 / 2;
        for (k, s) in starts.iter().enumerate().take(4) {
            let at = k as u32 * per_chunk;
            assert_eq!(
                *s,
                Offsets {
                    clusters: at,
                    merges: at
                }
            );
        }
        let merges = (n as u32 - 1) / 2;
        assert_eq!(
            starts[4],
            Offsets {
                clusters: merges + 1,
                merges
            }
        );
    }
}
