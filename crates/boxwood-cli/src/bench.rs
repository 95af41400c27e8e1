//! `boxwood bench`: the SPEC workload (build, primary closest, incoherent closest and occlusion, with one
//! thread and with all), as a table or as JSON lines.

use anyhow::Result;
use boxwood::build::Quality;
use boxwood::{BuilderKind, Layout, UpdatePolicy};
use boxwood_spec::RaySet;
use serde_json::json;

use crate::harness::{self, Query, TraceRun};
use crate::json::{round, TraceRecord};
use crate::recipe::Recipe;
use crate::{bench_animated, bench_builders, counts, mesh_source, progress};

/// The SPEC's standard meshes, smallest first; shared ones are skipped when absent.
const DEFAULT_MESHES: [&str; 4] = ["bunny", "crytek_sponza", "dragon", "blobs"];

#[derive(clap::Args, Debug)]
pub struct BenchArgs {
    /// Meshes (files, `blobs`, `spot`, or shared mesh names). Default: bunny, crytek_sponza, dragon (when
    /// the shared data is there) and blobs.
    pub meshes: Vec<String>,
    /// Builders to compare (repeat or separate with commas). Default: all.
    #[arg(long, value_delimiter = ',')]
    pub builder: Vec<BuilderKind>,
    /// Quality presets to compare (`fast`, `balanced`, `high`; repeat or separate with commas), run
    /// after the builders of `--builder`. Given alone, only the presets run.
    #[arg(long, value_delimiter = ',')]
    pub quality: Vec<Quality>,
    /// Traversal layout: bvh2, bvh4, bvh8 or auto.
    #[arg(long, default_value = "auto")]
    pub layout: Layout,
    /// Threads of the multi-threaded runs (0: one per core).
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// Timed builds and timed trace passes, after one warm-up each; medians are reported.
    #[arg(long, default_value_t = 3)]
    pub passes: usize,
    /// One JSON object per result line instead of tables.
    #[arg(long)]
    pub json: bool,
    /// Instead: the builders' trade-off, one table (build ms, Mtris/s, SAH cost, incoherent Mrays/s).
    #[arg(long, conflicts_with = "animated")]
    pub builders: bool,
    /// Instead: one mesh (default dragon, else spot) deformed over `--frames` frames, followed by refit,
    /// rebuild (with the one `--builder`, default sah) and the automatic rule.
    #[arg(long)]
    pub animated: bool,
    /// Frames of `--animated`.
    #[arg(long, default_value_t = 100, requires = "animated", value_parser = clap::value_parser!(u64).range(1..))]
    pub frames: u64,
    /// Incoherent rays traced by `--builders` (default: the SPEC's 2^20) and per frame by `--animated`
    /// (default 2^16): the first ones of the SPEC set.
    #[arg(long)]
    pub rays: Option<usize>,
    /// The automatic rule's threshold in `--animated`: rebuild once the refitted tree's SAH cost exceeds
    /// this multiple of the cost when built.
    #[arg(long, default_value_t = UpdatePolicy::DEFAULT_MAX_DEGRADATION, requires = "animated")]
    pub max_degradation: f64,
    #[command(flatten)]
    pub broadphase: crate::bench_broadphase::BroadphaseArgs,
    /// Instead of the SPEC workload: a scene of N instances of one mesh (the first MESH, else
    /// crytek_sponza when present, else spot) against the same scene flattened into one BVH.
    #[arg(long, value_name = "N")]
    pub instances: Option<usize>,
    /// Trace runs of 64 coherent rays as packets (the others one by one) instead of ray by ray.
    #[arg(long)]
    pub packets: bool,
    /// Closest-point, sphere-overlap and mesh-vs-mesh queries near the surface (default mesh: dragon),
    /// with 1 and 2 threads, instead of the ray workload.
    #[arg(long)]
    pub closest_point: bool,
}

/// The three traced workloads of the SPEC.
const WORKLOADS: [(RaySet, Query); 3] = [
    (RaySet::Primary, Query::Closest),
    (RaySet::Incoherent, Query::Closest),
    (RaySet::Incoherent, Query::Occlusion),
];

struct Row {
    mesh: String,
    builder: Recipe,
    triangles: usize,
    build_ms: [f64; 2],
    sah: f64,
    nodes: usize,
    depth: u32,
    bytes_per_tri: f64,
    /// Nodes visited and triangles tested per incoherent closest-hit ray.
    per_ray: (f64, f64),
    /// Per workload: Mrays/s with one thread and with all, hits, mean t.
    traces: Vec<([f64; 2], usize, f64)>,
}

pub fn run(args: &BenchArgs) -> Result<()> {
    if args.builders {
        return bench_builders::run(args);
    }
    if args.animated {
        return bench_animated::run(args);
    }
    if args.broadphase.broadphase {
        return crate::bench_broadphase::run(&args.broadphase, args.json);
    }
    if let Some(n) = args.instances {
        return crate::bench_instances::run(args, n);
    }
    if args.closest_point {
        return crate::bench_proximity::run(args);
    }
    let meshes = selected_meshes(&args.meshes);
    let builders = selected_recipes(args);
    let pools = [harness::pool(1)?, harness::pool(args.threads)?];
    let all_threads = pools[1].current_num_threads();
    let mut rows = Vec::new();
    for name in &meshes {
        let spin = progress::spinner(format!("loading {name}"));
        let named = mesh_source::load(name)?;
        spin.set_message(format!("{name}: generating rays"));
        let primary = boxwood_spec::generate(RaySet::Primary, &named.mesh)?;
        let incoherent = boxwood_spec::generate(RaySet::Incoherent, &named.mesh)?;
        spin.finish_and_clear();
        for &builder in &builders {
            let bar = progress::bar(8, format!("{name} {builder}"));
            let (bvh, build_1) =
                harness::build(&named.mesh, builder, args.layout, args.passes, &pools[0])?;
            bar.inc(1);
            let (_, build_n) =
                harness::build(&named.mesh, builder, args.layout, args.passes, &pools[1])?;
            bar.inc(1);
            let stats = bvh.bvh().stats();
            let per_ray = pools[1].install(|| counts::per_ray(&named.mesh, bvh.bvh(), &incoherent));
            let mut traces = Vec::new();
            for (set, query) in WORKLOADS {
                let rays = if set == RaySet::Primary {
                    &primary
                } else {
                    &incoherent
                };
                let runs: Vec<TraceRun> = pools
                    .iter()
                    .map(|pool| {
                        let run = crate::packet_trace::trace(
                            &bvh,
                            rays,
                            query,
                            args.passes,
                            pool,
                            args.packets,
                        );
                        bar.inc(1);
                        run
                    })
                    .collect();
                if args.json {
                    for (run, pool) in runs.iter().zip(&pools) {
                        let record = TraceRecord {
                            mesh: &named.name,
                            builder: builder.name(),
                            layout: bvh.layout().name(),
                            bytes_per_triangle: bvh.bytes() as f64 / stats.primitives.max(1) as f64,
                            triangles: named.mesh.triangle_count(),
                            build_ms: if pool.current_num_threads() == 1 {
                                build_1.median_ms
                            } else {
                                build_n.median_ms
                            },
                            set: set.name(),
                            query,
                            threads: pool.current_num_threads(),
                            run,
                        };
                        let mut v = record.to_json();
                        v["sah_cost"] = json!(round(stats.sah_cost));
                        v["nodes"] = json!(stats.nodes);
                        v["visits_per_ray"] = json!(round(per_ray.0));
                        v["tests_per_ray"] = json!(round(per_ray.1));
                        v["packets"] = json!(args.packets);
                        println!("{v}");
                    }
                }
                traces.push((
                    [runs[0].mrays_per_s(), runs[1].mrays_per_s()],
                    runs[1].hits.hit_count(),
                    runs[1].mean_t(),
                ));
            }
            bar.finish_and_clear();
            rows.push(Row {
                mesh: named.name.clone(),
                builder,
                triangles: named.mesh.triangle_count(),
                build_ms: [build_1.median_ms, build_n.median_ms],
                sah: stats.sah_cost,
                nodes: stats.nodes,
                depth: stats.depth,
                bytes_per_tri: bvh.bytes() as f64 / stats.primitives.max(1) as f64,
                per_ray,
                traces,
            });
        }
    }
    if !args.json {
        print_tables(&rows, all_threads, args.layout.resolve());
    }
    Ok(())
}

/// The builders and presets asked for (`--builder`, then `--quality`); by default every builder, except
/// for `--animated`, which follows the default (binned SAH).
pub fn selected_recipes(args: &BenchArgs) -> Vec<Recipe> {
    let asked: Vec<Recipe> = args
        .builder
        .iter()
        .map(|&b| Recipe::Builder(b))
        .chain(args.quality.iter().map(|&q| Recipe::Quality(q)))
        .collect();
    match (asked.is_empty(), args.animated) {
        (false, _) => asked,
        (true, false) => BuilderKind::ALL.map(Recipe::Builder).to_vec(),
        (true, true) => vec![Recipe::Builder(BuilderKind::default())],
    }
}

/// The meshes asked for, or the default set less the shared meshes that are absent.
pub fn selected_meshes(asked: &[String]) -> Vec<String> {
    if !asked.is_empty() {
        return asked.to_vec();
    }
    DEFAULT_MESHES
        .iter()
        .filter(|name| {
            let present = **name == "blobs" || mesh_source::shared_mesh_path(name).is_file();
            if !present {
                eprintln!(
                    "skipping {name}: {} not found (set BOXWOOD_SHARED)",
                    mesh_source::shared_mesh_path(name).display()
                );
            }
            present
        })
        .map(|s| s.to_string())
        .collect()
}

fn print_tables(rows: &[Row], threads: usize, layout: Layout) {
    println!(
        "Build (median of timed builds; SAH cost with traversal 1, triangle 1; layout {layout})"
    );
    println!(
        "Build (median of timed builds; SAH cost with traversal 1, triangle 1; visits and tests: nodes \
         and triangles per incoherent closest-hit ray)"
    );
    println!(
        "{:<16} {:<8} {:>10} {:>10} {:>10} {:>9} {:>8} {:>10} {:>6} {:>8} {:>9} {:>9}",
        "mesh",
        "builder",
        "triangles",
        "ms 1T",
        format!("ms {threads}T"),
        "Mtris/s",
        "SAH",
        "nodes",
        "depth",
        "B/tri",
        "visits",
        "tests"
    );
    for r in rows {
        println!(
            "{:<16} {:<8} {:>10} {:>10.1} {:>10.1} {:>9.2} {:>8.2} {:>10} {:>6} {:>8.1} {:>9.1} {:>9.1}",
            r.mesh,
            r.builder.name(),
            r.triangles,
            r.build_ms[0],
            r.build_ms[1],
            r.triangles as f64 / (r.build_ms[1] * 1e3),
            r.sah,
            r.nodes,
            r.depth,
            r.bytes_per_tri,
            r.per_ray.0,
            r.per_ray.1
        );
    }
    println!();
    println!("Trace (Mrays/s, median pass; hits and mean t of the closest-hit sets)");
    println!(
        "{:<16} {:<8} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9} {:>10} {:>10} {:>10} {:>10}",
        "mesh",
        "builder",
        "prim 1T",
        format!("prim {threads}T"),
        "inc 1T",
        format!("inc {threads}T"),
        "occ 1T",
        format!("occ {threads}T"),
        "prim hits",
        "prim t",
        "inc hits",
        "inc t"
    );
    for r in rows {
        let [p, i, o] = [&r.traces[0], &r.traces[1], &r.traces[2]];
        println!(
            "{:<16} {:<8} {:>9.2} {:>9.2} {:>9.2} {:>9.2} {:>9.2} {:>9.2} {:>10} {:>10.4} {:>10} {:>10.4}",
            r.mesh, r.builder.name(), p.0[0], p.0[1], i.0[0], i.0[1], o.0[0], o.0[1], p.1, p.2, i.1, i.2
        );
    }
}
