//! `glassgrasp`: the command line of the benchmark. Each subcommand lives in its own `cmd_*.rs`.
use clap::{Parser, Subcommand};
use std::process::ExitCode;

mod cache;
mod cmd_bench;
mod cmd_colmap;
mod cmd_complete;
mod cmd_generate;
mod cmd_grasp;
mod cmd_nerf;
mod cmd_prior;
mod cmd_render;
mod cmd_scene;
mod cmd_segment;
mod cmd_sensor;
mod cmd_twin;
mod config;
mod dataset;
mod driver;
mod figures;
mod grasp_eval;
mod metrics;
mod progress;
mod report;
mod results;
mod truth;

/// Simulation benchmark and digital twin for grasping transparent objects.
#[derive(Parser)]
#[command(name = "glassgrasp", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// The end-to-end benchmark: `run` a config (every method through every stage, executed in
    /// the twin, scored against the truth), `compare` two results, `merge` shards, `report`.
    Bench(cmd_bench::Args),
    /// Train the CPU NeRF on a transforms.json, score held-out views, extract the density cloud.
    Nerf(cmd_nerf::Args),
    /// Resolve a scene spec (file or preset name) and write scene.json and meshes.
    Scene(cmd_scene::Args),
    /// MuJoCo digital twin (UR3e + Robotiq 2F-85): `export` the model, `run` grasps, `bench` the speed.
    Twin(cmd_twin::Args),
    /// Shape prior: `train --config <toml>` (auto-decoder on the glassware families), `eval`.
    Prior(cmd_prior::Args),
    /// Complete segmented objects with the shape prior; optionally substitute them into the scene cloud.
    Complete(cmd_complete::Args),
    /// Path-trace a scene's camera rigs with ground truth (depth, normals, masks, transforms.json).
    Render(cmd_render::Args),
    /// Segment a scene cloud (PLY): desk plane, objects, poses, classes and scales.
    Segment(cmd_segment::Args),
    /// COLMAP baseline: features, matching and triangulation with the known poses of a transforms.json (dense stereo where COLMAP has CUDA).
    Colmap(cmd_colmap::Args),
    /// Predict GraspNet-style grasps on a segmented cloud (or one sampled from the truth), optionally scored on the true meshes.
    Grasp(cmd_grasp::Args),
    /// Simulated depth camera (structured light or ideal ToF) at a rig's cameras: depth, validity, cloud, evaluation.
    Sensor(cmd_sensor::Args),
    /// Generate a synthetic transparent-object dataset (native, BOP, depth completion) from a dataset config.
    Generate(cmd_generate::Args),
}

/// Runs one `glassgrasp` command line (without the program name) in this process: how the
/// benchmark runs its stages, so each stage is exactly the command a user would type.
pub fn run_cli(args: &[String]) -> anyhow::Result<()> {
    let cli = Cli::try_parse_from(std::iter::once("glassgrasp".to_string()).chain(args.iter().cloned()))
        .map_err(|e| anyhow::anyhow!("invalid stage command `glassgrasp {}`: {e}", args.join(" ")))?;
    dispatch(cli.command)
}

fn dispatch(command: Command) -> anyhow::Result<()> {
    match command {
        Command::Bench(args) => cmd_bench::run(args),
        Command::Nerf(args) => cmd_nerf::run(args),
        Command::Scene(args) => cmd_scene::run(args),
        Command::Twin(args) => cmd_twin::run(args),
        Command::Render(args) => cmd_render::run(args),
        Command::Prior(args) => cmd_prior::run(args),
        Command::Complete(args) => cmd_complete::run(args),
        Command::Segment(args) => cmd_segment::run(args),
        Command::Colmap(args) => cmd_colmap::run(args),
        Command::Grasp(args) => cmd_grasp::run(args),
        Command::Sensor(args) => cmd_sensor::run(args),
        Command::Generate(args) => cmd_generate::run(args),
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match dispatch(cli.command) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
