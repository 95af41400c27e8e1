//! Batch ray queries over slices, spread over threads in fixed chunks.

use super::{Hit, MeshBvh};
use crate::Ray;

/// Rays per unit of work: large enough to amortise scheduling, small enough to balance two cores.
pub const BATCH_CHUNK: usize = 4096;

impl MeshBvh {
    /// [`MeshBvh::intersect`] for every ray, in parallel (with the `parallel` feature, on the current
    /// rayon pool). Results do not depend on the thread count.
    ///
    /// # Panics
    /// When `out` and `rays` differ in length.
    pub fn intersect_batch(&self, rays: &[Ray], out: &mut [Option<Hit>]) {
        for_each_chunk(rays, out, |r| self.intersect(r));
    }

    /// [`MeshBvh::occluded`] for every ray, in parallel.
    ///
    /// # Panics
    /// When `out` and `rays` differ in length.
    pub fn occluded_batch(&self, rays: &[Ray], out: &mut [bool]) {
        for_each_chunk(rays, out, |r| self.occluded(r));
    }
}

/// `out[i] = query(&inputs[i])`, in chunks of [`BATCH_CHUNK`], in parallel with the `parallel` feature.
pub(super) fn for_each_chunk<I: Sync, T: Send>(
    rays: &[I],
    out: &mut [T],
    query: impl Fn(&I) -> T + Sync,
) {
    assert_eq!(rays.len(), out.len(), "one output per input");
    let run = |(rays, out): (&[I], &mut [T])| {
        for (r, o) in rays.iter().zip(out) {
            *o = query(r);
        }
    };
    #[cfg(feature = "parallel")]
    {
        use rayon::prelude::*;
        rays.par_chunks(BATCH_CHUNK)
            .zip(out.par_chunks_mut(BATCH_CHUNK))
            .for_each(run);
    }
    #[cfg(not(feature = "parallel"))]
    rays.chunks(BATCH_CHUNK)
        .zip(out.chunks_mut(BATCH_CHUNK))
        .for_each(run);
}
