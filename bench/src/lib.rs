//! The glassgrasp benchmark as a library: the command line (`glassgrasp`, [`main`]), the
//! benchmark's stages and their joins, results and reports.
//!
//! Module map (README § Layout):
//! - `cmd_*`: one subcommand each; argument parsing and the call into the stage's crate;
//! - [`argv`]: a stage's typed arguments back to its command line ([`argv::ToArgv`]);
//! - [`layout`]: every path of a run folder and the truth-attribution constants;
//! - [`job`]: one scene's stages ([`job::StageCall`]: the typed stage commands), their cache keys
//!   ([`cache`]) and times;
//! - [`registry`]: the methods ([`registry::MethodSpec`]) and their cloud sources;
//! - [`sources`]: the built-in cloud sources (truth, sensor, NeRF, COLMAP) and the NeRF's figures;
//! - [`chain`]: the stages every method shares after its cloud (voxel, segment, complete, match,
//!   grasp, twin);
//! - [`join`]: where the truth meets the predictions (matching, pose errors, executable top-k,
//!   evaluation);
//! - [`driver`]: one scene through the shared stages and every method;
//! - [`results`], [`report`], [`figures`]: the figures of a run and their presentation.
use clap::{Parser, Subcommand};
use std::process::ExitCode;

pub mod argv;
pub mod cache;
pub mod chain;
pub mod cmd_bench;
pub mod cmd_colmap;
pub mod cmd_complete;
pub mod cmd_generate;
pub mod cmd_grasp;
pub mod cmd_nerf;
pub mod cmd_prior;
pub mod cmd_render;
pub mod cmd_scene;
pub mod cmd_segment;
pub mod cmd_sensor;
pub mod cmd_twin;
pub mod code;
pub mod config;
pub mod dataset;
pub mod driver;
pub mod figures;
pub mod grasp_eval;
pub mod job;
pub mod join;
pub mod layout;
pub mod metrics;
pub mod progress;
pub mod registry;
pub mod report;
pub mod results;
pub mod sources;
pub mod truth;

/// Simulation benchmark and digital twin for grasping transparent objects.
#[derive(Parser)]
#[command(name = "glassgrasp", version, about)]
pub struct Cli {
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

/// Reads a JSON file into `T`; errors name the file.
pub fn read_json<T: serde::de::DeserializeOwned>(path: &std::path::Path) -> anyhow::Result<T> {
    use anyhow::Context;
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))
}

/// The `glassgrasp` program: parses the process's arguments, runs the command and prints its
/// error chain on failure.
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    match dispatch(cli.command) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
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
