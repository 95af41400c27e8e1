//! `boxwood bench --builders`: the build-speed against tree-quality trade-off of every builder, one table.
//!
//! Per mesh and builder: the time of `Bvh::build` from the triangles' boxes (the builder alone, without
//! copying triangles into the accelerator) with one thread and with all, triangles per second, the SAH
//! cost, and incoherent closest-hit Mrays/s through the resulting accelerator. Then the time of
//! `Bvh::rebuild` over the same boxes into the tree of the previous rebuild, as a tree rebuilt every
//! frame is: "build" is a cold build into fresh memory, "rebuild" a warm one into reused storage (the
//! same for builders that do not reuse it).

use anyhow::Result;
use boxwood::{Bvh, MeshBvh};
use boxwood_spec::RaySet;
use serde_json::json;

use crate::bench::{selected_meshes, selected_recipes, BenchArgs};
use crate::harness::{self, Query};
use crate::json::round;
use crate::{mesh_source, progress};

pub fn run(args: &BenchArgs) -> Result<()> {
    let pools = [harness::pool(1)?, harness::pool(args.threads)?];
    let threads = pools[1].current_num_threads();
    if !args.json {
        println!(
            "Builders (median of timed builds of the tree alone: build = Bvh::build, cold; \
             rebuild = Bvh::rebuild into the last tree, warm; incoherent closest hit)"
        );
        println!(
            "{:<16} {:<7} {:>10} {:>10} {:>10} {:>9} {:>10} {:>10} {:>9} {:>8} {:>9} {:>9}",
            "mesh",
            "builder",
            "triangles",
            "build 1T",
            format!("build {threads}T"),
            "Mtris/s",
            "rebuild 1T",
            format!("rebuild {threads}T"),
            "Mtris/s",
            "SAH",
            "inc 1T",
            format!("inc {threads}T"),
        );
    }
    for name in selected_meshes(&args.meshes) {
        let spin = progress::spinner(format!("loading {name}"));
        let named = mesh_source::load(&name)?;
        let mut rays = boxwood_spec::generate(RaySet::Incoherent, &named.mesh)?;
        rays.truncate(args.rays.unwrap_or(rays.len()));
        let boxes = named.mesh.triangle_bounds();
        spin.finish_and_clear();
        for builder in selected_recipes(args) {
            let config = builder.config();
            let build = |pool: &rayon::ThreadPool| {
                pool.install(|| harness::timed(args.passes, || Bvh::build(&boxes, &config)))
            };
            let (bvh, one) = build(&pools[0]);
            let (_, all) = build(&pools[1]);
            let mut bvh = bvh?;
            let mut rebuild = |pool: &rayon::ThreadPool| {
                pool.install(|| harness::timed(args.passes, || bvh.rebuild(&boxes, &config)))
            };
            let (done, rebuild_one) = rebuild(&pools[0]);
            done?;
            let (done, rebuild_all) = rebuild(&pools[1]);
            done?;
            let bvh = MeshBvh::from_bvh(&named.mesh, bvh)?;
            let sah = bvh.bvh().stats().sah_cost;
            let mrays = pools.each_ref().map(|pool| {
                harness::trace(&bvh, &rays, Query::Closest, args.passes, pool).mrays_per_s()
            });
            let triangles = named.mesh.triangle_count();
            let mtris = triangles as f64 / (all.median_ms * 1e3);
            let rebuild_mtris = triangles as f64 / (rebuild_all.median_ms * 1e3);
            if args.json {
                let v = json!({
                    "mesh": named.name,
                    "builder": builder.name(),
                    "triangles": triangles,
                    "build_ms_1t": round(one.median_ms),
                    "build_ms": round(all.median_ms),
                    "threads": threads,
                    "mtris_per_s": round(mtris),
                    "rebuild_ms_1t": round(rebuild_one.median_ms),
                    "rebuild_ms": round(rebuild_all.median_ms),
                    "rebuild_mtris_per_s": round(rebuild_mtris),
                    "sah_cost": round(sah),
                    "incoherent_mrays_per_s_1t": round(mrays[0]),
                    "incoherent_mrays_per_s": round(mrays[1]),
                });
                println!("{v}");
            } else {
                println!(
                    "{:<16} {:<7} {:>10} {:>10.1} {:>10.1} {:>9.2} {:>10.1} {:>10.1} {:>9.2} {:>8.2} {:>9.2} {:>9.2}",
                    named.name,
                    builder.name(),
                    triangles,
                    one.median_ms,
                    all.median_ms,
                    mtris,
                    rebuild_one.median_ms,
                    rebuild_all.median_ms,
                    rebuild_mtris,
                    sah,
                    mrays[0],
                    mrays[1]
                );
            }
        }
    }
    Ok(())
}
