//! Timed build and trace runs as SPEC §5 prescribes, shared by `trace` and `bench`.

use std::time::Instant;

use anyhow::Result;
use boxwood::scene::Scene;
use boxwood::{Layout, MeshBvh, Ray, TriangleMesh};
use boxwood_spec::{Hits, SpecRay};
use rayon::prelude::*;

use crate::recipe::Recipe;

/// Rays handed to a thread at a time (SPEC §5).
pub const CHUNK: usize = 4096;

/// Closest hit or any hit.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Query {
    Closest,
    Occlusion,
}

impl Query {
    pub fn name(self) -> &'static str {
        match self {
            Query::Closest => "closest",
            Query::Occlusion => "occlusion",
        }
    }
}

/// A rayon pool of `threads` threads (0: one per core).
pub fn pool(threads: usize) -> Result<rayon::ThreadPool> {
    Ok(rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()?)
}

/// Timings of repeated runs, in milliseconds.
#[derive(Clone, Copy, Debug)]
pub struct Timing {
    pub median_ms: f64,
    pub min_ms: f64,
}

impl Timing {
    pub fn of(mut samples: Vec<f64>) -> Timing {
        samples.sort_by(f64::total_cmp);
        Timing {
            median_ms: samples[samples.len() / 2],
            min_ms: samples[0],
        }
    }
}

/// Runs `f` once to warm up, then `repeats` timed times.
pub fn timed<T>(repeats: usize, mut f: impl FnMut() -> T) -> (T, Timing) {
    let mut last = f();
    let samples = (0..repeats.max(1))
        .map(|_| {
            let start = Instant::now();
            last = f();
            start.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    (last, Timing::of(samples))
}

/// Builds the accelerator in `layout` (the conversion counts as build time): one warm-up build, then
/// `repeats` timed builds on `pool`.
pub fn build(
    mesh: &TriangleMesh,
    recipe: Recipe,
    layout: Layout,
    repeats: usize,
    pool: &rayon::ThreadPool,
) -> Result<(MeshBvh, Timing)> {
    let config = recipe.config();
    let (bvh, timing) =
        pool.install(|| timed(repeats, || MeshBvh::with_layout(mesh, &config, layout)));
    Ok((bvh?, timing))
}

/// What the timed trace loop queries: a mesh's BVH or an instanced scene.
pub trait Target: Sync {
    /// The closest hit's `t` and primitive.
    fn closest(&self, ray: &Ray) -> Option<(f32, u32)>;
    fn occluded(&self, ray: &Ray) -> bool;
    /// Bytes of the acceleration structures.
    fn bytes(&self) -> usize;
}

impl Target for MeshBvh {
    fn closest(&self, ray: &Ray) -> Option<(f32, u32)> {
        self.intersect(ray).map(|h| (h.t, h.prim))
    }

    fn occluded(&self, ray: &Ray) -> bool {
        MeshBvh::occluded(self, ray)
    }

    fn bytes(&self) -> usize {
        MeshBvh::bytes(self)
    }
}

impl Target for Scene {
    fn closest(&self, ray: &Ray) -> Option<(f32, u32)> {
        self.intersect(ray).map(|h| (h.t, h.prim))
    }

    fn occluded(&self, ray: &Ray) -> bool {
        Scene::occluded(self, ray)
    }

    fn bytes(&self) -> usize {
        self.stats().bytes()
    }
}

/// The result of tracing a ray set.
pub struct TraceRun {
    pub hits: Hits,
    pub timing: Timing,
}

impl TraceRun {
    /// Million rays per second of the median pass.
    pub fn mrays_per_s(&self) -> f64 {
        self.hits.len() as f64 / (self.timing.median_ms * 1e3)
    }

    /// Mean `t` over the rays that hit (closest-hit queries).
    pub fn mean_t(&self) -> f64 {
        let (sum, n) = self
            .hits
            .t
            .iter()
            .filter(|t| t.is_finite())
            .fold((0.0f64, 0usize), |(s, n), &t| (s + t as f64, n + 1));
        if n == 0 {
            0.0
        } else {
            sum / n as f64
        }
    }
}

/// Traces every ray: per ray, the library's ray is made from the float32 input, queried, and `t` and the
/// primitive stored, all inside the timed region. One warm-up pass, then `passes` timed passes.
pub fn trace(
    bvh: &impl Target,
    rays: &[SpecRay],
    query: Query,
    passes: usize,
    pool: &rayon::ThreadPool,
) -> TraceRun {
    let mut hits = Hits::misses(rays.len());
    let (_, timing) = pool.install(|| {
        timed(passes, || {
            rays.par_chunks(CHUNK)
                .zip(hits.t.par_chunks_mut(CHUNK))
                .zip(hits.prim.par_chunks_mut(CHUNK))
                .for_each(|((rays, t), prim)| trace_chunk(bvh, rays, query, t, prim));
        })
    });
    TraceRun { hits, timing }
}

fn trace_chunk(bvh: &impl Target, rays: &[SpecRay], query: Query, t: &mut [f32], prim: &mut [u32]) {
    for ((ray, t), prim) in rays.iter().zip(t).zip(prim) {
        let ray = ray.to_ray();
        match query {
            Query::Closest => match bvh.closest(&ray) {
                Some(hit) => (*t, *prim) = hit,
                None => (*t, *prim) = (f32::INFINITY, Hits::NO_PRIM),
            },
            Query::Occlusion => {
                *t = if bvh.occluded(&ray) {
                    0.0
                } else {
                    f32::INFINITY
                };
                *prim = Hits::NO_PRIM;
            }
        }
    }
}
