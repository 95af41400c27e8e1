//! `boxwood bench --broadphase`: the workload of `shared/bench/BROADPHASE.md` on boxwood's dynamic tree,
//! timed as that file prescribes (thread CPU time first, wall time too), as a table or JSON lines.

use std::time::Instant;

use anyhow::{bail, ensure, Result};
use boxwood::dynamic::{
    BroadPhase, BroadPhaseConfig, DynamicTree, MoveStrategy, ProxyId, TreeConfig,
};
use serde_json::{json, Value};

use crate::broadphase_workload::{self as work, IBox};
use crate::json::round;

/// Timed frames after the build frame.
const FRAMES: usize = 100;
/// The static workload's sizes.
const STATIC_BOXES: usize = 1_000_000;
const QUERIES: usize = 100_000;

#[derive(clap::Args, Debug)]
pub struct BroadphaseArgs {
    /// Run the broad-phase workload of BROADPHASE.md instead of the ray-tracing SPEC.
    #[arg(long)]
    pub broadphase: bool,
    /// Dynamic scene sizes (with --broadphase).
    #[arg(long, value_delimiter = ',', default_value = "10000")]
    pub n: Vec<usize>,
    /// Dimensions, 2 or 3 (with --broadphase).
    #[arg(long, value_delimiter = ',', default_value = "3")]
    pub dim: Vec<usize>,
    /// How moved proxies reach the tree: `rebuild` (enlarge, then a partial rebuild per frame), `reinsert`.
    #[arg(long, value_delimiter = ',', default_value = "rebuild")]
    pub strategy: Vec<String>,
    /// Fat-box margin in metres (1 m = 1024 ticks).
    #[arg(long, default_value_t = 0.1)]
    pub margin: f32,
    /// Also run the static workload: 1M boxes, 100k box queries, 100k segments, tree against tree.
    #[arg(long = "static")]
    pub static_workload: bool,
}

/// The thread's CPU time in seconds (`CLOCK_THREAD_CPUTIME_ID`).
fn thread_cpu_s() -> f64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec and the clock id is a constant libc knows.
    unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
}

/// CPU and wall milliseconds of `f`.
fn timed<R>(f: impl FnOnce() -> R) -> (R, f64, f64) {
    let (c0, w0) = (thread_cpu_s(), Instant::now());
    let r = f();
    let cpu = (thread_cpu_s() - c0) * 1e3;
    (r, cpu, w0.elapsed().as_secs_f64() * 1e3)
}

fn load_1m() -> f64 {
    std::fs::read_to_string("/proc/loadavg")
        .ok()
        .and_then(|s| s.split_whitespace().next()?.parse().ok())
        .unwrap_or(f64::NAN)
}

/// Median, mean and 90th percentile.
fn summary(mut v: Vec<f64>) -> (f64, f64, f64) {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    let med = if n % 2 == 1 {
        v[n / 2]
    } else {
        (v[n / 2 - 1] + v[n / 2]) / 2.0
    };
    let p90 = v[((n * 9) / 10).min(n - 1)];
    (med, v.iter().sum::<f64>() / n as f64, p90)
}

fn strategy_of(name: &str) -> Result<MoveStrategy> {
    Ok(match name {
        "reinsert" => MoveStrategy::Reinsert,
        "rebuild" => MoveStrategy::EnlargeAndRebuild,
        other => bail!("unknown --strategy {other:?} (reinsert or rebuild)"),
    })
}

pub fn run(args: &BroadphaseArgs, as_json: bool) -> Result<()> {
    let mut rows = Vec::new();
    for &dim in &args.dim {
        ensure!(dim == 2 || dim == 3, "--dim must be 2 or 3, not {dim}");
        for &n in &args.n {
            ensure!(
                (2..=u32::MAX as usize / 2).contains(&n),
                "--n must be at least 2"
            );
            for name in &args.strategy {
                let row = run_dynamic(dim, n, strategy_of(name)?, args.margin)?;
                if as_json {
                    println!("{row}");
                }
                rows.push(row);
            }
        }
        if args.static_workload {
            let row = run_static(dim)?;
            if as_json {
                println!("{row}");
            } else {
                print_static(&row);
            }
        }
    }
    if !as_json && !rows.is_empty() {
        print_dynamic(&rows);
    }
    Ok(())
}

/// `S_f` and `P_f` of the current pair set (the broad phase's pairs are already exact: its tight boxes
/// are the integer boxes, which `f32` holds exactly).
fn checksum(bp: &BroadPhase) -> (u64, usize) {
    let s = bp
        .pair_indices()
        .fold(0u64, |s, (a, b)| s.wrapping_add(work::pair_hash(a, b)));
    (s, bp.pair_count())
}

/// How many reported pairs fail the spec's exact integer test (any fails the run). Run outside the
/// timed region: it re-checks the broad phase's own exact test, so timing it would count that test twice.
fn wrong_pairs(bp: &BroadPhase, bodies: &[work::Body]) -> usize {
    bp.pair_indices()
        .filter(|&(a, b)| {
            !bodies[a as usize]
                .ibox()
                .overlaps(&bodies[b as usize].ibox())
        })
        .count()
}

/// One timed frame: every proxy gets its new box, the broad phase updates, the checksum is taken.
fn frame(bp: &mut BroadPhase, ids: &[ProxyId], bodies: &[work::Body]) -> Result<(u64, usize)> {
    for (&id, b) in ids.iter().zip(bodies) {
        bp.move_proxy(id, b.ibox().to_aabb(), b.velocity())?;
    }
    bp.update();
    Ok(checksum(bp))
}

fn strategy_name(s: MoveStrategy) -> &'static str {
    match s {
        MoveStrategy::Reinsert => "boxwood DynamicTree (reinsert)",
        MoveStrategy::EnlargeAndRebuild => "boxwood DynamicTree (enlarge + partial rebuild)",
    }
}

/// The dynamic workload: frame 0 creates every proxy, frames 1..=100 move every box and update.
fn run_dynamic(dim: usize, n: usize, strategy: MoveStrategy, margin: f32) -> Result<Value> {
    let (mut bodies, side) = work::dynamic_scene(dim, n);
    let config = BroadPhaseConfig {
        tree: TreeConfig {
            margin,
            ..TreeConfig::default()
        },
        strategy,
        parallel: false,
    };
    let mut wrong = 0usize;
    let mut bp = BroadPhase::new(config);
    let (built, build_cpu, build_wall) = timed(|| -> Result<_> {
        let ids = bodies
            .iter()
            .enumerate()
            .map(|(i, b)| bp.create(b.ibox().to_aabb(), i as u64))
            .collect::<Result<Vec<_>, _>>()?;
        bp.update();
        Ok((ids, checksum(&bp)))
    });
    let (ids, (s0, p0)) = built?;
    wrong += wrong_pairs(&bp, &bodies);
    let mut run_checksum = boxwood_spec::mix64(s0);
    let (mut total, mut min, mut max) = (p0, p0, p0);
    let (mut cpu, mut wall) = (Vec::with_capacity(FRAMES), Vec::with_capacity(FRAMES));
    let (mut height, mut candidates) = (bp.tree().height(), 0usize);
    for _ in 0..FRAMES {
        work::step(&mut bodies, dim, side);
        let (result, c, w) = timed(|| frame(&mut bp, &ids, &bodies));
        let (s, p) = result?;
        wrong += wrong_pairs(&bp, &bodies);
        run_checksum = boxwood_spec::mix64(run_checksum ^ s);
        (total, min, max) = (total + p, min.min(p), max.max(p));
        cpu.push(c);
        wall.push(w);
        height = height.max(bp.tree().height());
        candidates += bp.candidate_count();
    }
    ensure!(
        wrong == 0,
        "{wrong} reported pairs fail the exact overlap test"
    );
    let problems = bp.tree().validate();
    ensure!(problems.is_empty(), "the tree is broken: {problems:?}");
    let (cpu_med, cpu_mean, cpu_p90) = summary(cpu);
    let (wall_med, wall_mean, wall_p90) = summary(wall);
    Ok(json!({
        "workload": "dynamic",
        "impl": strategy_name(strategy),
        "D": dim,
        "N": n,
        "frames": FRAMES,
        "checksum": format!("{run_checksum:016x}"),
        "pairs_total": total,
        "pairs_min": min,
        "pairs_max": max,
        "pairs_mean": round(total as f64 / (FRAMES + 1) as f64),
        "candidates_mean": round(candidates as f64 / FRAMES as f64),
        "build_ms": round(build_cpu),
        "build_wall_ms": round(build_wall),
        "frame_cpu_med_ms": round(cpu_med),
        "frame_cpu_mean_ms": round(cpu_mean),
        "frame_cpu_p90_ms": round(cpu_p90),
        "frame_med_ms": round(wall_med),
        "frame_mean_ms": round(wall_mean),
        "frame_p90_ms": round(wall_p90),
        "margin_m": margin,
        "tree_height_max": height,
        "log2_n": round((n as f64).log2()),
        "sah_cost": round(bp.tree().sah_cost()),
        "threads": 1,
        "load_1m": load_1m(),
    }))
}

fn print_dynamic(rows: &[Value]) {
    println!(
        "{:<48} {:>2} {:>8} {:>18} {:>11} {:>9} {:>12} {:>13} {:>8} {:>7}",
        "dynamic (BROADPHASE.md v1)",
        "D",
        "N",
        "checksum",
        "pairs/frame",
        "build ms",
        "frame cpu ms",
        "frame wall ms",
        "height",
        "log2 N"
    );
    // `Value`'s Display ignores widths: format each cell as a string first.
    let cell = |r: &Value, key: &str| match &r[key] {
        Value::String(s) => s.clone(),
        v => v.to_string(),
    };
    for r in rows {
        println!(
            "{:<48} {:>2} {:>8} {:>18} {:>11} {:>9} {:>12} {:>13} {:>8} {:>7}",
            cell(r, "impl"),
            cell(r, "D"),
            cell(r, "N"),
            cell(r, "checksum"),
            cell(r, "pairs_mean"),
            cell(r, "build_ms"),
            cell(r, "frame_cpu_med_ms"),
            cell(r, "frame_med_ms"),
            cell(r, "tree_height_max"),
            cell(r, "log2_n"),
        );
    }
}

/// The static reference results of BROADPHASE.md: (box query hits, checksum, segment hits, checksum).
fn static_reference(dim: usize) -> (usize, u64, usize, u64) {
    if dim == 3 {
        (
            1_640_087,
            0xf038_1a11_8453_80dc,
            861_529,
            0xdf1d_8cd3_48b1_8d25,
        )
    } else {
        (
            918_073,
            0x08ac_86df_c63c_fdf9,
            1_267_981,
            0xa197_5aa0_e9f3_2d86,
        )
    }
}

/// A bulk-built tree over integer boxes, fat by one tick so that the `f32` tests never lose a touching
/// candidate; the exact integer tests then decide.
fn static_tree(boxes: &[IBox]) -> Result<DynamicTree> {
    let config = TreeConfig {
        margin: 1.0 / work::TICKS,
        displacement_multiplier: 0.0,
    };
    Ok(DynamicTree::build(
        config,
        boxes
            .iter()
            .enumerate()
            .map(|(i, b)| (b.to_aabb(), i as u64)),
    )?)
}

/// The static workload: build over 1M boxes, 100k box queries, 100k segments, tree against tree.
fn run_static(dim: usize) -> Result<Value> {
    let (boxes, side) = work::static_scene(dim, STATIC_BOXES);
    let queries = work::query_boxes(dim, QUERIES, side);
    let segments = work::segments(dim, QUERIES, side);
    let (tree, build_cpu, build_wall) = timed(|| static_tree(&boxes));
    let tree = tree?;
    let ((q_hits, q_sum), q_cpu, q_wall) = timed(|| {
        let (mut hits, mut sum) = (0usize, 0u64);
        for (q, qb) in queries.iter().enumerate() {
            tree.query(&qb.to_aabb(), |_, id| {
                if boxes[id as usize].overlaps(qb) {
                    hits += 1;
                    sum = sum.wrapping_add(work::hit_hash(q as u32, id as u32));
                }
                true
            });
        }
        (hits, sum)
    });
    let ((r_hits, r_sum), r_cpu, r_wall) = timed(|| {
        let (mut hits, mut sum) = (0usize, 0u64);
        for (r, seg) in segments.iter().enumerate() {
            tree.ray_cast(seg.origin(), seg.delta(), 1.0, |_, id, t_max| {
                if seg.touches(&boxes[id as usize]) {
                    hits += 1;
                    sum = sum.wrapping_add(work::hit_hash(r as u32, id as u32));
                }
                t_max
            });
        }
        (hits, sum)
    });
    let (query_tree, tvt_build_cpu, _) = timed(|| static_tree(&queries));
    let query_tree = query_tree?;
    let ((t_hits, t_sum), tvt_cpu, tvt_wall) = timed(|| {
        let (mut hits, mut sum) = (0usize, 0u64);
        query_tree.query_tree(&tree, |q, id| {
            let (q, id) = (q.index(), id.index());
            if boxes[id as usize].overlaps(&queries[q as usize]) {
                hits += 1;
                sum = sum.wrapping_add(work::hit_hash(q, id));
            }
        });
        (hits, sum)
    });
    let (ref_q, ref_qs, ref_r, ref_rs) = static_reference(dim);
    let per_s = |count: usize, ms: f64| round(count as f64 / (ms * 1e-3));
    Ok(json!({
        "workload": "static",
        "impl": "boxwood DynamicTree (bulk binned SAH build)",
        "D": dim,
        "N": STATIC_BOXES,
        "build_ms": round(build_cpu),
        "build_wall_ms": round(build_wall),
        "tree_height": tree.height(),
        "sah_cost": round(tree.sah_cost()),
        "queries": QUERIES,
        "query_hits": q_hits,
        "query_checksum": format!("{q_sum:016x}"),
        "query_ms": round(q_cpu),
        "query_wall_ms": round(q_wall),
        "queries_per_s": per_s(QUERIES, q_cpu),
        "segments": QUERIES,
        "segment_hits": r_hits,
        "segment_checksum": format!("{r_sum:016x}"),
        "segment_ms": round(r_cpu),
        "segment_wall_ms": round(r_wall),
        "segments_per_s": per_s(QUERIES, r_cpu),
        "tvt_build_ms": round(tvt_build_cpu),
        "tvt_ms": round(tvt_cpu),
        "tvt_wall_ms": round(tvt_wall),
        "tvt_pairs": t_hits,
        "tvt_checksum": format!("{t_sum:016x}"),
        "matches_reference": q_hits == ref_q && q_sum == ref_qs && r_hits == ref_r && r_sum == ref_rs
            && t_hits == ref_q && t_sum == ref_qs,
        "threads": 1,
        "load_1m": load_1m(),
    }))
}

fn print_static(r: &Value) {
    println!(
        "static D={}: build {} ms (height {}, SAH {}); box queries {} hits {} ({}/s); segments {} hits {} ({}/s); tree vs tree {} ms, {} pairs {}; matches reference: {}",
        r["D"], r["build_ms"], r["tree_height"], r["sah_cost"],
        r["query_hits"], r["query_checksum"], r["queries_per_s"],
        r["segment_hits"], r["segment_checksum"], r["segments_per_s"],
        r["tvt_ms"], r["tvt_pairs"], r["tvt_checksum"], r["matches_reference"],
    );
}
