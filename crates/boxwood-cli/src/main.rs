//! `boxwood`: render a scene, inspect a mesh's BVH, and run the standard ray-tracing benchmark.

mod bench;
mod bench_animated;
mod bench_broadphase;
mod bench_builders;
mod bench_instances;
mod bench_proximity;
mod broadphase_workload;
mod counts;
mod harness;
mod info;
mod json;
mod mesh_source;
mod packet_trace;
mod progress;
mod recipe;
mod render;
mod scatter;
mod trace;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "boxwood",
    version,
    about = "Bounding volume hierarchies for ray tracing and collision"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Render a mesh (default: the bundled scene) to a PNG with a small path tracer.
    Render(render::RenderArgs),
    /// Print mesh and BVH statistics.
    Info(info::InfoArgs),
    /// Write a SPEC ray set (`primary` or `incoherent`) of a mesh to a `.rays` file.
    Rays(trace::RaysArgs),
    /// Trace a `.rays` file against a mesh and write the `.hits` file.
    Trace(trace::TraceArgs),
    /// Run the SPEC benchmark workload and print a table.
    Bench(bench::BenchArgs),
    /// Convert a mesh to another file format (`.mesh`, `.ply`).
    Convert(info::ConvertArgs),
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    let result = match &cli.command {
        Command::Render(a) => render::run(a),
        Command::Info(a) => info::run(a),
        Command::Rays(a) => trace::run_rays(a),
        Command::Trace(a) => trace::run_trace(a),
        Command::Bench(a) => bench::run(a),
        Command::Convert(a) => info::run_convert(a),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("boxwood: error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
