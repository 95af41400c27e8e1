//! `boxwood bench --instances N`: a two-level scene of N placed copies of one mesh against the same
//! scene flattened into one BVH: TLAS rebuild time, incoherent rays, memory.
//!
//! The flattened scene holds at most [`FLATTEN_BUDGET`] triangles (1000 copies of a 262k-triangle mesh
//! would need tens of GB): when N copies exceed it, both structures are traced on the first K copies that
//! fit, and the flattened memory at N copies is extrapolated from K by its bytes per triangle (every
//! part of a `MeshBvh` grows linearly with the triangle count).

use anyhow::{ensure, Result};
use std::time::Instant;

use boxwood::glam::{Affine3A, Vec3};
use boxwood::scene::{Instance, InstanceId, Scene};
use boxwood::{BuildConfig, BuilderKind, MeshBvh, TriangleMesh};
use boxwood_spec::{Bounds, RaySet, SpecRay};
use serde_json::{json, Value};

use crate::bench::BenchArgs;
use crate::harness::{self, Query, Target, Timing};
use crate::json::{round, TraceRecord};
use crate::{mesh_source, progress, scatter};

/// The largest flattened scene built, in triangles (about 1.5 GB while building).
const FLATTEN_BUDGET: usize = 6 << 20;
/// The seed of the placements.
const SEED: u64 = 5;

/// The mesh of the run: the first one named, else crytek_sponza when the shared data has it (the size
/// the target names), else the bundled spot.
fn object_name(args: &BenchArgs) -> String {
    if let Some(name) = args.meshes.first() {
        return name.clone();
    }
    if mesh_source::shared_mesh_path("crytek_sponza").is_file() {
        "crytek_sponza".into()
    } else {
        eprintln!("crytek_sponza not found (set BOXWOOD_SHARED): using the bundled spot");
        "spot".into()
    }
}

/// Builds a scene of one mesh with `count` of `placements`, committed.
fn instanced(object: &TriangleMesh, placements: &[Affine3A]) -> Result<(Scene, Vec<InstanceId>)> {
    let mut scene = Scene::new();
    let geometry = scene.add_mesh(object, &BuildConfig::default())?;
    let ids = placements
        .iter()
        .map(|m| scene.add_instance(Instance::new(geometry, *m)?))
        .collect::<Result<_, _>>()?;
    scene.commit()?;
    Ok((scene, ids))
}

pub fn run(args: &BenchArgs, instances: usize) -> Result<()> {
    ensure!(instances > 0, "--instances must be at least 1");
    let named = mesh_source::load(&object_name(args))?;
    let object = &named.mesh;
    let placements = scatter::placements(&object.bounds(), instances, SEED);
    let pools = [harness::pool(1)?, harness::pool(args.threads)?];
    let threads = pools[1].current_num_threads();
    let spin = progress::spinner(format!("{}: building", named.name));
    let (blas, blas_ms) = pools[1].install(|| {
        harness::timed(args.passes, || {
            MeshBvh::new(object, &BuildConfig::default())
        })
    });
    drop(blas?);
    let (mut scene, ids) = instanced(object, &placements)?;

    spin.set_message(format!("{}: rebuilding the TLAS", named.name));
    // Each pass moves every instance (a frame of full motion), then times the commit alone: binned SAH
    // (the default) with one thread and all, then the LBVH with all.
    let mut tlas_ms = Vec::new();
    for (builder, pool) in [
        (BuilderKind::BinnedSah, &pools[0]),
        (BuilderKind::BinnedSah, &pools[1]),
        (BuilderKind::Lbvh, &pools[1]),
    ] {
        scene.set_tlas_builder(builder);
        let mut samples = Vec::new();
        for pass in 0..=args.passes.max(1) {
            let nudge = Affine3A::from_translation(Vec3::splat(1e-3 * pass as f32));
            for (&id, m) in ids.iter().zip(&placements) {
                scene.set_transform(id, nudge * *m)?;
            }
            let start = Instant::now();
            pool.install(|| scene.commit())?;
            if pass > 0 {
                samples.push(start.elapsed().as_secs_f64() * 1e3);
            }
        }
        tlas_ms.push(Timing::of(samples));
    }
    scene.set_tlas_builder(BuilderKind::BinnedSah);
    scene.commit()?;
    let stats = scene.stats();
    spin.finish_and_clear();
    let base = json!({
        "mode": "instances",
        "mesh": named.name,
        "triangles_per_instance": object.triangle_count(),
    });
    emit(
        args.json,
        &merge(
            &base,
            json!({
                "kind": "tlas",
                "instances": instances,
                "blas_build_ms": round(blas_ms.median_ms),
                "tlas_build_ms": round(tlas_ms[1].median_ms),
                "tlas_build_min_ms": round(tlas_ms[1].min_ms),
                "tlas_build_1t_ms": round(tlas_ms[0].median_ms),
                "tlas_build_lbvh_ms": round(tlas_ms[2].median_ms),
                "tlas_build_lbvh_min_ms": round(tlas_ms[2].min_ms),
                "threads": threads,
                "tlas_nodes": stats.tlas_nodes,
                "tlas_leaves": stats.tlas_leaves,
                "blas_bytes": stats.blas_bytes,
                "tlas_bytes": stats.tlas_bytes,
                "tlas_build_bytes": stats.tlas_build_bytes,
            }),
        ),
    );

    // The whole instanced scene, then the part of it that is flattened, traced both ways.
    let total_triangles = object.triangle_count() * instances;
    let rays = scene_rays(&scene);
    let full = trace_both(
        &scene,
        &rays,
        args,
        &pools,
        ("instanced", instances, total_triangles),
        &merge(&base, json!({"tlas_builder": "sah"})),
    );
    // The same scene over the LBVH's TLAS: what its faster rebuild costs the rays.
    scene.set_tlas_builder(BuilderKind::Lbvh);
    scene.commit()?;
    let full_lbvh = trace_both(
        &scene,
        &rays,
        args,
        &pools,
        ("instanced", instances, total_triangles),
        &merge(&base, json!({"tlas_builder": "lbvh"})),
    );
    scene.set_tlas_builder(BuilderKind::BinnedSah);
    scene.commit()?;
    let flat_count = instances.min((FLATTEN_BUDGET / object.triangle_count().max(1)).max(1));
    let spin = progress::spinner(format!("{}: flattening {flat_count} copies", named.name));
    let flat_mesh = scatter::flatten(object, &placements[..flat_count])?;
    let (flat, flat_ms) = pools[1]
        .install(|| harness::timed(0, || MeshBvh::new(&flat_mesh, &BuildConfig::default())));
    let flat = flat?;
    spin.finish_and_clear();
    let flat_triangles = flat_mesh.triangle_count();
    drop(flat_mesh);
    let (same_scene, rays) = if flat_count == instances {
        (full, rays)
    } else {
        drop(rays);
        let (part, _) = instanced(object, &placements[..flat_count])?;
        let rays = scene_rays(&part);
        let rates = trace_both(
            &part,
            &rays,
            args,
            &pools,
            ("instanced", flat_count, flat_triangles),
            &base,
        );
        (rates, rays)
    };
    let flat_base = merge(
        &base,
        json!({"flattened_build_ms": round(flat_ms.median_ms)}),
    );
    let flattened = trace_both(
        &flat,
        &rays,
        args,
        &pools,
        ("flattened", flat_count, flat_triangles),
        &flat_base,
    );

    // Every part of a MeshBvh is linear in its triangles: scale the measured bytes to all copies.
    let flat_bytes_at_n = flat.bytes() as f64 / flat_count as f64 * instances as f64;
    let extrapolated = flat_count != instances;
    emit(
        args.json,
        &merge(
            &base,
            json!({
                "kind": "memory",
                "instances": instances,
                "instanced_bytes": stats.bytes(),
                "flattened_instances": flat_count,
                "flattened_bytes": flat.bytes(),
                "flattened_bytes_at_instances": flat_bytes_at_n.round(),
                "extrapolated": extrapolated,
                "memory_ratio": round(flat_bytes_at_n / stats.bytes() as f64),
                "closest_speed_ratio": round(flattened[0] / same_scene[0]),
            }),
        ),
    );
    if !args.json {
        println!(
            "{}: {instances} instances of {} triangles; BLAS built in {:.1} ms; TLAS rebuilt in {:.3} ms ({threads} threads), {:.3} ms (1 thread), {:.3} ms by LBVH; {} TLAS nodes",
            named.name,
            object.triangle_count(),
            blas_ms.median_ms,
            tlas_ms[1].median_ms,
            tlas_ms[0].median_ms,
            tlas_ms[2].median_ms,
            stats.tlas_nodes
        );
        println!(
            "incoherent rays, closest / occlusion, Mrays/s with {threads} threads: {:.2} / {:.2} on all {instances} instances",
            full[0], full[1]
        );
        println!(
            "  with the LBVH's TLAS: {:.2} / {:.2} ({:.2}x / {:.2}x the binned SAH's TLAS)",
            full_lbvh[0],
            full_lbvh[1],
            full_lbvh[0] / full[0],
            full_lbvh[1] / full[1]
        );
        println!(
            "  on {flat_count} copies: instanced {:.2} / {:.2}, flattened {:.2} / {:.2} (flattened built in {:.0} ms): flattened / instanced = {:.2}x",
            same_scene[0], same_scene[1], flattened[0], flattened[1], flat_ms.median_ms, flattened[0] / same_scene[0]
        );
        println!(
            "memory: instanced {:.2} MB (BLAS {:.2}, TLAS {:.2}, its build records {:.2}); flattened {:.1} MB for {flat_count} copies, {:.1} MB for {instances}{}: {:.0}x the instanced",
            mb(stats.bytes()),
            mb(stats.blas_bytes),
            mb(stats.tlas_bytes),
            mb(stats.tlas_build_bytes),
            mb(flat.bytes()),
            flat_bytes_at_n / (1 << 20) as f64,
            if extrapolated { " (extrapolated)" } else { "" },
            flat_bytes_at_n / stats.bytes() as f64
        );
    }
    Ok(())
}

/// The SPEC's incoherent set over the committed scene's box: origins uniform inside it, directions
/// uniform.
fn scene_rays(scene: &Scene) -> Vec<SpecRay> {
    let b = scene.bounds();
    boxwood_spec::incoherent_rays(&Bounds {
        lo: b.min.to_array().map(f64::from),
        hi: b.max.to_array().map(f64::from),
    })
}

/// Closest and occlusion queries with one thread and with all; prints the JSON lines and returns the
/// all-thread Mrays/s of both.
/// `what` is the kind reported (`instanced` or `flattened`), the instance count and the triangles.
fn trace_both(
    target: &impl Target,
    rays: &[SpecRay],
    args: &BenchArgs,
    pools: &[rayon::ThreadPool; 2],
    (kind, instances, triangles): (&str, usize, usize),
    base: &Value,
) -> [f64; 2] {
    let mut rates = [0.0; 2];
    for (q, query) in [Query::Closest, Query::Occlusion].into_iter().enumerate() {
        for pool in pools {
            let run = harness::trace(target, rays, query, args.passes, pool);
            let record = TraceRecord {
                mesh: base["mesh"].as_str().unwrap_or_default(),
                builder: "sah",
                // Every BLAS, and the flattened mesh, are built in the default layout.
                layout: boxwood::Layout::Auto.resolve().name(),
                bytes_per_triangle: target.bytes() as f64 / triangles.max(1) as f64,
                triangles,
                build_ms: 0.0,
                set: RaySet::Incoherent.name(),
                query,
                threads: pool.current_num_threads(),
                run: &run,
            };
            let line = merge(
                base,
                merge(
                    &record.to_json(),
                    json!({"kind": kind, "instances": instances}),
                ),
            );
            emit(args.json, &line);
            rates[q] = run.mrays_per_s();
        }
    }
    rates
}

fn emit(json: bool, v: &Value) {
    if json {
        println!("{v}");
    }
}

/// `a` with `b`'s keys added (or replaced).
fn merge(a: &Value, b: Value) -> Value {
    let mut out = a.clone();
    if let (Some(o), Value::Object(b)) = (out.as_object_mut(), b) {
        o.extend(b);
    }
    out
}

fn mb(bytes: usize) -> f64 {
    bytes as f64 / (1 << 20) as f64
}
