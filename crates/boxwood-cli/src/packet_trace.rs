//! `--packets` on `boxwood trace` and `boxwood bench`: the SPEC trace loop through the many-ray queries
//! ([`MeshBvh::intersect_coherent`], [`MeshBvh::occluded_coherent`]), which trace each run of 64
//! coherent rays as one packet and the other rays one by one, so the two loops compare single rays with
//! packets on the same rays, threads and chunks.

use boxwood::{MeshBvh, Ray};
use boxwood_spec::{Hits, SpecRay};
use rayon::prelude::*;

use crate::harness::{self, Query, TraceRun, CHUNK};

/// [`harness::trace`] with `packets` off; with it on, each chunk's rays are made (inside the timed
/// region, as there) and traced together.
pub fn trace(
    bvh: &MeshBvh,
    rays: &[SpecRay],
    query: Query,
    passes: usize,
    pool: &rayon::ThreadPool,
    packets: bool,
) -> TraceRun {
    if !packets {
        return harness::trace(bvh, rays, query, passes, pool);
    }
    let mut hits = Hits::misses(rays.len());
    let (_, timing) = pool.install(|| {
        harness::timed(passes, || {
            rays.par_chunks(CHUNK)
                .zip(hits.t.par_chunks_mut(CHUNK))
                .zip(hits.prim.par_chunks_mut(CHUNK))
                .for_each(|((rays, t), prim)| trace_chunk(bvh, rays, query, t, prim));
        })
    });
    TraceRun { hits, timing }
}

fn trace_chunk(bvh: &MeshBvh, rays: &[SpecRay], query: Query, t: &mut [f32], prim: &mut [u32]) {
    let rays: Vec<Ray> = rays.iter().map(SpecRay::to_ray).collect();
    match query {
        Query::Closest => {
            let mut out = vec![None; rays.len()];
            bvh.intersect_coherent(&rays, &mut out);
            for ((hit, t), prim) in out.iter().zip(t).zip(prim) {
                (*t, *prim) = hit.map_or((f32::INFINITY, Hits::NO_PRIM), |h| (h.t, h.prim));
            }
        }
        Query::Occlusion => {
            let mut out = vec![false; rays.len()];
            bvh.occluded_coherent(&rays, &mut out);
            for ((&occluded, t), prim) in out.iter().zip(t).zip(prim) {
                *t = if occluded { 0.0 } else { f32::INFINITY };
                *prim = Hits::NO_PRIM;
            }
        }
    }
}
