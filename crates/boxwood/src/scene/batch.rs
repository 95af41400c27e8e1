//! Batch ray queries over slices, spread over threads in fixed chunks.

use super::{Hit, MeshBvh};
use crate::Ray;

/// Rays per unit of work: large enough to amortise scheduling, small enough to balance two cores.
pub const BATCH_CHUNK: usize = 4096;

impl MeshBvh {
    /// [`MeshBvh::intersect`] for every ray, in parallel (with the `parallel` feature, on the current
    /// rayon pool). Results do not depend on the thread count. Each chunk runs
    /// [`MeshBvh::intersect_coherent`]: runs of coherent rays go in packets by themselves, with the
    /// results (and tie rule) stated there.
    ///
    /// # Panics
    /// When `out` and `rays` differ in length.
    pub fn intersect_batch(&self, rays: &[Ray], out: &mut [Option<Hit>]) {
        for_each_chunk_of(rays, out, |rays, out| self.intersect_coherent(rays, out));
    }

    /// [`MeshBvh::occluded`] for every ray, in parallel, each chunk by [`MeshBvh::occluded_coherent`].
    ///
    /// # Panics
    /// When `out` and `rays` differ in length.
    pub fn occluded_batch(&self, rays: &[Ray], out: &mut [bool]) {
        for_each_chunk_of(rays, out, |rays, out| self.occluded_coherent(rays, out));
    }
}

/// `out[i] = query(&inputs[i])`, in chunks of [`BATCH_CHUNK`], in parallel with the `parallel` feature.
pub(super) fn for_each_chunk<I: Sync, T: Send>(
    rays: &[I],
    out: &mut [T],
    query: impl Fn(&I) -> T + Sync,
) {
    for_each_chunk_of(rays, out, |rays, out| {
        for (r, o) in rays.iter().zip(out) {
            *o = query(r);
        }
    });
}

/// `run(chunk, out_chunk)` over chunks of [`BATCH_CHUNK`], in parallel with the `parallel` feature.
fn for_each_chunk_of<I: Sync, T: Send>(
    rays: &[I],
    out: &mut [T],
    run: impl Fn(&[I], &mut [T]) + Sync,
) {
    assert_eq!(rays.len(), out.len(), "one output per input");
    let run = |(rays, out): (&[I], &mut [T])| run(rays, out);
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
