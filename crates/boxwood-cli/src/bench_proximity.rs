//! `boxwood bench --closest-point`: closest-point queries for points near the surface of a mesh
//! (dragon by default), with one and with two threads; also sphere-overlap queries at the same points
//! and one mesh-vs-mesh contact query.
//!
//! The points are seeded surface samples: a triangle drawn uniformly among the non-degenerate ones, a
//! uniform point on it, moved along its normal by exactly 1 % of the bounding-box diagonal, to either
//! side at random.
//!
//! The first closest-point query builds the tree those queries share; its build time and size are
//! reported on a line of their own, before the timed passes.

use anyhow::{bail, Result};
use boxwood::geometry::{is_degenerate, Sphere};
use boxwood::glam::{Affine3A, Quat};
use boxwood::{BuildConfig, MeshBvh, TriangleMesh, Vec3};
use boxwood_spec::SplitMix64;
use rayon::prelude::*;
use serde_json::json;

use crate::bench::BenchArgs;
use crate::harness::{self, Timing};
use crate::json::round;
use crate::{mesh_source, progress};

/// Queries per timed pass.
const QUERIES: usize = 1_000_000;
/// How far off the surface the points are, as a fraction of the bounding-box diagonal.
const OFFSET: f32 = 0.01;
/// The seed of the point set.
const SEED: u64 = 0x5EED_C105_E5E7;

pub fn run(args: &BenchArgs) -> Result<()> {
    let names = if args.meshes.is_empty() {
        vec!["dragon".to_string()]
    } else {
        args.meshes.clone()
    };
    let pools = [harness::pool(1)?, harness::pool(2)?];
    for name in &names {
        let spin = progress::spinner(format!("loading {name}"));
        let named = mesh_source::load(name)?;
        spin.set_message(format!("{name}: building"));
        let bvh = MeshBvh::new(&named.mesh, &BuildConfig::default())?;
        let points = near_surface_points(&named.mesh, QUERIES)?;
        spin.finish_and_clear();
        let diagonal = (named.mesh.bounds().max - named.mesh.bounds().min).length();
        // The first closest-point query builds the search tree the others share: timed apart.
        let started = std::time::Instant::now();
        bvh.closest_point(points[0]);
        let tree_ms = started.elapsed().as_secs_f64() * 1e3;
        let tree_bytes = bvh.closest_point_tree_bytes();
        let per_triangle = tree_bytes as f64 / named.mesh.triangle_count().max(1) as f64;
        if args.json {
            println!(
                "{}",
                json!({"mesh": named.name, "query": "closest_point_tree", "build_ms": round(tree_ms),
                       "bytes": tree_bytes, "bytes_per_triangle": round(per_triangle)})
            );
        } else {
            println!(
                "{:<12} {:<16}    {tree_ms:>10.2} ms  {:.1} MB, {per_triangle:.1} bytes per triangle",
                named.name,
                "closest_tree",
                tree_bytes as f64 / 1e6
            );
        }
        let mut sums = Vec::new();
        for pool in &pools {
            let threads = pool.current_num_threads();
            let (sum, timing) = pool.install(|| {
                harness::timed(args.passes, || {
                    let found = bvh.closest_points(&points);
                    found
                        .iter()
                        .flatten()
                        .map(|c| c.distance as f64)
                        .sum::<f64>()
                })
            });
            sums.push(sum);
            report(
                args,
                &named.name,
                "closest_point",
                threads,
                &timing,
                sum / QUERIES as f64,
            );
            let ball = OFFSET * diagonal;
            let (count, timing) = pool.install(|| {
                harness::timed(args.passes, || {
                    points
                        .par_iter()
                        .with_min_len(256)
                        .map(|&p| bvh.triangles_in_sphere(&Sphere::new(p, ball)).len())
                        .sum::<usize>()
                })
            });
            report(
                args,
                &named.name,
                "sphere_overlap",
                threads,
                &timing,
                count as f64 / QUERIES as f64,
            );
        }
        if sums[0] != sums[1] {
            bail!(
                "closest points differ between 1 and 2 threads: {} vs {}",
                sums[0],
                sums[1]
            );
        }
        // Contact: the mesh against a copy turned by 30 degrees about a tilted axis through its centre.
        let centre = named.mesh.bounds().centroid();
        let turn = Affine3A::from_translation(centre)
            * Affine3A::from_quat(Quat::from_axis_angle(
                Vec3::new(1.0, 1.0, 0.0).normalize(),
                0.5,
            ))
            * Affine3A::from_translation(-centre);
        let (pairs, timing) =
            harness::timed(args.passes, || bvh.intersecting_triangle_pairs(&bvh, &turn));
        if args.json {
            println!(
                "{}",
                json!({"mesh": named.name, "query": "mesh_vs_mesh", "threads": 1,
                       "median_ms": round(timing.median_ms), "pairs": pairs.len()})
            );
        } else {
            println!(
                "{:<12} {:<16} {:>2}T {:>10.2} ms  {} intersecting triangle pairs",
                named.name,
                "mesh_vs_mesh",
                1,
                timing.median_ms,
                pairs.len()
            );
        }
    }
    Ok(())
}

/// One result line: queries per second of the median pass, and a mean that shows the work was done.
fn report(args: &BenchArgs, mesh: &str, query: &str, threads: usize, timing: &Timing, mean: f64) {
    let per_s = QUERIES as f64 / (timing.median_ms * 1e-3);
    if args.json {
        println!(
            "{}",
            json!({"mesh": mesh, "query": query, "threads": threads, "queries": QUERIES,
                   "median_ms": round(timing.median_ms), "min_ms": round(timing.min_ms),
                   "mqueries_per_s": round(per_s * 1e-6), "mean": mean})
        );
    } else {
        println!(
            "{mesh:<12} {query:<16} {threads:>2}T {:>10.2} ms  {:>7.3} Mqueries/s  mean {mean:.6}",
            timing.median_ms,
            per_s * 1e-6
        );
    }
}

/// `count` seeded points at `OFFSET` of the diagonal off the surface.
fn near_surface_points(mesh: &TriangleMesh, count: usize) -> Result<Vec<Vec3>> {
    let good: Vec<usize> = (0..mesh.triangle_count())
        .filter(|&i| !is_degenerate(mesh.triangle(i)))
        .collect();
    if good.is_empty() {
        bail!("the mesh has no triangle of nonzero area to sample");
    }
    let offset = OFFSET * (mesh.bounds().max - mesh.bounds().min).length();
    let mut rng = SplitMix64::new(SEED);
    let unit = |rng: &mut SplitMix64| (rng.next_u64() >> 40) as f32 / (1u64 << 24) as f32;
    Ok((0..count)
        .map(|_| {
            let [a, b, c] = mesh.triangle(good[(rng.next_u64() % good.len() as u64) as usize]);
            let (mut u, mut v) = (unit(&mut rng), unit(&mut rng));
            if u + v > 1.0 {
                (u, v) = (1.0 - u, 1.0 - v);
            }
            let normal = (b - a).cross(c - a).normalize();
            let side = if rng.next_u64() & 1 == 0 { 1.0 } else { -1.0 };
            a + (b - a) * u + (c - a) * v + normal * (side * offset)
        })
        .collect())
}
