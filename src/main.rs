//! `partloc`: calibrate an RGB-D camera, locate it in the robot base frame, localize known parts.
//!
//! The binary only wires the library crates together: it parses arguments, reads and writes
//! files through `partloc-io`, and reports. Errors are handled once, here, with a non-zero exit.

mod cmd_bench;
mod cmd_calibrate;
mod cmd_demo;
mod cmd_eval;
mod cmd_frames;
mod cmd_locate;
mod cmd_locate_bop;
mod cmd_model;
mod cmd_synth;
mod input;
mod output;

use clap::{Parser, Subcommand};

/// partloc: find the parts a robot must pick.
#[derive(Debug, Parser)]
#[command(name = "partloc", version, about, long_about = None)]
struct Cli {
    /// Progress and per-stage timing on stderr (-vv for debug detail).
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    verbose: u8,
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Localize a built-in part in a synthetic scene rendered by partloc and report the pose
    /// error against the ground truth (needs no files).
    Demo(cmd_demo::DemoArgs),
    /// Localize a part (template views or CAD meshes) in a scene cloud.
    Locate(cmd_locate::LocateArgs),
    /// Prepare models offline: `partloc model prepare part.ply --out part.model`.
    Model(cmd_model::ModelArgs),
    /// Time the localization stages over repeated runs and print medians.
    Bench(cmd_bench::BenchArgs),
    /// Calibrate the camera: intrinsics from checkerboard images, or its pose against the robot
    /// (hand-eye).
    Calibrate(cmd_calibrate::CalibrateArgs),
    /// Compose, invert and convert rigid transforms between named frames.
    Frames(cmd_frames::FramesArgs),
    /// Render synthetic RGB-D scenes with ground truth and write them as a BOP dataset.
    Synth(cmd_synth::SynthArgs),
    /// Score a BOP results CSV against a BOP dataset's ground truth.
    Eval(cmd_eval::EvalArgs),
}

fn main() -> std::process::ExitCode {
    keep_freed_memory();
    let cli = Cli::parse();
    let level = match cli.verbose {
        0 => "warn",
        1 => "warn,partloc=info,partloc_locate=info",
        _ => "warn,partloc=debug,partloc_locate=debug,partloc_registration=debug",
    };
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(level));
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_target(false)
        .without_time()
        .init();
    let result = match cli.command {
        Command::Demo(a) => cmd_demo::run(a),
        Command::Locate(a) => cmd_locate::run(a, cli.verbose),
        Command::Model(a) => cmd_model::run(a),
        Command::Bench(a) => cmd_bench::run(a),
        Command::Calibrate(a) => cmd_calibrate::run(a),
        Command::Frames(a) => cmd_frames::run(a),
        Command::Synth(a) => cmd_synth::run(a),
        Command::Eval(a) => cmd_eval::run(a),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

/// Every image allocates and frees clouds of a few megabytes. glibc's malloc serves blocks above
/// its mmap threshold by `mmap` and returns freed memory at the top of its heaps above twice that
/// threshold to the kernel, so each image's buffers are fresh pages, zeroed by a page fault each
/// (49 000 faults over the 20 relay images; 6 % of the CPU time, and the faults of two threads
/// contend). Freeing one mmapped block raises both thresholds to its size (`mallopt(3)`, "dynamic
/// mmap threshold"): after this 16 MiB block (the adjustment takes blocks up to 32 MiB) the
/// buffers stay in the heap and are reused. Nothing is touched, so it costs no memory; other
/// allocators ignore it.
fn keep_freed_memory() {
    drop(std::hint::black_box(Vec::<u8>::with_capacity(16 << 20)));
}
