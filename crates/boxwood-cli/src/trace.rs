//! `boxwood rays` and `boxwood trace`: the SPEC ray files, so any library can run exactly the same rays.

use std::path::PathBuf;

use anyhow::{Context, Result};
use boxwood::build::Quality;
use boxwood::{BuilderKind, Layout};
use boxwood_spec::RaySet;

use crate::harness::{self, Query};
use crate::json::TraceRecord;
use crate::recipe::Recipe;
use crate::{mesh_source, progress};

#[derive(clap::Args, Debug)]
pub struct RaysArgs {
    /// The mesh whose bounds place the rays (a file, `blobs`, `spot`, or a shared mesh name).
    pub mesh: String,
    /// `primary` (1024x1024 pinhole camera) or `incoherent` (2^20 random rays in the bounding box).
    #[arg(long)]
    pub set: RaySet,
    /// The `.rays` file to write.
    #[arg(short, long)]
    pub output: PathBuf,
}

pub fn run_rays(args: &RaysArgs) -> Result<()> {
    let named = mesh_source::load(&args.mesh)?;
    let rays = boxwood_spec::generate(args.set, &named.mesh)?;
    boxwood_spec::save_rays(&args.output, &rays)?;
    println!(
        "wrote {} {} rays of {} to {}",
        rays.len(),
        args.set,
        named.name,
        args.output.display()
    );
    Ok(())
}

#[derive(clap::Args, Debug)]
pub struct TraceArgs {
    /// The mesh (a file, `blobs`, `spot`, or a shared mesh name).
    pub mesh: String,
    /// A `.rays` file (see `boxwood rays`).
    pub rays: PathBuf,
    /// Any-hit queries instead of closest hit: `t` is 0 for occluded rays.
    #[arg(long)]
    pub occlusion: bool,
    /// Threads (0: one per core).
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    #[arg(long, default_value = "sah")]
    pub builder: BuilderKind,
    /// A quality preset (`fast`, `balanced`, `high`) instead of `--builder`.
    #[arg(long)]
    pub quality: Option<Quality>,
    /// Traversal layout: bvh2, bvh4, bvh8 or auto.
    #[arg(long, default_value = "auto")]
    pub layout: Layout,
    /// Timed passes after one warm-up pass; the median is reported.
    #[arg(long, default_value_t = 3)]
    pub passes: usize,
    /// The `.hits` file to write.
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
    /// Trace runs of 64 coherent rays as packets (the others one by one) instead of ray by ray.
    #[arg(long)]
    pub packets: bool,
}

pub fn run_trace(args: &TraceArgs) -> Result<()> {
    let spin = progress::spinner(format!("loading {}", args.mesh));
    let named = mesh_source::load(&args.mesh)?;
    let rays = boxwood_spec::load_rays(&args.rays)
        .with_context(|| format!("reading {}", args.rays.display()))?;
    let pool = harness::pool(args.threads)?;
    spin.set_message("building");
    let recipe = Recipe::pick(args.builder, args.quality);
    let (bvh, build) = harness::build(&named.mesh, recipe, args.layout, 3, &pool)?;
    spin.set_message(format!("tracing {} rays", rays.len()));
    let query = if args.occlusion {
        Query::Occlusion
    } else {
        Query::Closest
    };
    let run = crate::packet_trace::trace(&bvh, &rays, query, args.passes, &pool, args.packets);
    spin.finish_and_clear();
    if let Some(out) = &args.output {
        boxwood_spec::save_hits(out, &run.hits)?;
    }
    let set = args
        .rays
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let record = TraceRecord {
        mesh: &named.name,
        builder: recipe.name(),
        layout: bvh.layout().name(),
        bytes_per_triangle: bvh.bytes() as f64 / named.mesh.triangle_count().max(1) as f64,
        triangles: named.mesh.triangle_count(),
        build_ms: build.median_ms,
        set: &set,
        query,
        threads: pool.current_num_threads(),
        run: &run,
    };
    if args.json {
        let mut v = record.to_json();
        v["packets"] = serde_json::json!(args.packets);
        println!("{v}");
    } else {
        println!(
            "{}: {} triangles, {} build {:.1} ms, {} {:.1} B/tri; {} {}{} rays in {:.1} ms = {:.2} Mrays/s ({} threads), {} hits",
            named.name,
            named.mesh.triangle_count(),
            recipe,
            build.median_ms,
            record.layout,
            record.bytes_per_triangle,
            rays.len(),
            query.name(),
            if args.packets { " (packets)" } else { "" },
            run.timing.median_ms,
            run.mrays_per_s(),
            pool.current_num_threads(),
            run.hits.hit_count()
        );
    }
    Ok(())
}
