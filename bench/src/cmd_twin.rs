//! `glassgrasp twin`: the MuJoCo digital twin.
//!
//! - `twin export --scene <scene.json> --out scene.xml [--mode arm|floating]`: the whole model
//!   for MuJoCo's viewer (`python -m mujoco.viewer --mjcf scene.xml` or `simulate scene.xml`):
//!   the generated scene, and beside it, under `models/`, the robot's MJCF files it includes.
//! - `twin run --scene <scene.json> --grasps <grasps.npy|json> [--mode arm|floating] --out
//!   outcomes.json [--trajectory traj.json] [--trial-config trial.json]`: executes every grasp,
//!   writes the outcomes.
//! - `twin bench --scene <scene.json> [--mode arm|floating]`: builds reference antipodal grasps
//!   from the true geometry of every object, runs them and reports trials per second per thread.
use crate::progress::Progress;
use anyhow::{Context, bail};
use glam::{DMat3, DVec3};
use scenes::{ResolvedScene, SceneObject, Shape};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;
use twin::collision::Decomposition;
use twin::sim::{Outcome, TrialResult};
use twin::{Grasp, Mode, ModelOptions, TrialConfig, Twin};

/// The terminal bar of the trials.
const TRIALS_BAR: &str = "{bar:40} {pos}/{len} trials  {elapsed} (eta {eta})";

/// Arguments of `glassgrasp twin`.
#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    command: TwinCommand,
}

#[derive(clap::Subcommand)]
enum TwinCommand {
    /// Write the MJCF model of a scene (open it in MuJoCo's viewer).
    Export(ExportArgs),
    /// Execute grasps on a scene and write their outcomes.
    Run(RunArgs),
    /// Generate reference grasps from the true geometry, run them and report the speed.
    Bench(BenchArgs),
}

/// The scene and robot of every `twin` subcommand.
#[derive(clap::Args, Debug, Clone, PartialEq)]
pub struct Common {
    /// The scene: a `scene.json` written by `glassgrasp scene`, a spec TOML file or a preset name.
    #[arg(long)]
    pub scene: String,
    /// Robot: the UR3e with the 2F-85 (`arm`) or the 2F-85 alone (`floating`).
    #[arg(long, default_value = "arm", value_parser = parse_mode)]
    pub mode: Mode,
    /// Decompose every object with VHACD instead of the exact built-in decompositions.
    #[arg(long)]
    pub vhacd: bool,
}

/// `--mode`: a [`Mode`] by its name.
fn parse_mode(s: &str) -> Result<Mode, String> {
    [Mode::Arm, Mode::Floating].into_iter().find(|m| m.name() == s).ok_or_else(|| format!("`{s}` is not `arm` or `floating`"))
}

#[derive(clap::Args)]
struct ExportArgs {
    #[command(flatten)]
    common: Common,
    /// Output MJCF file; the robot's files it includes are written beside it, under `models/`.
    #[arg(long)]
    out: PathBuf,
    /// Leave out the objects' render meshes (visual-only geoms).
    #[arg(long)]
    no_visual: bool,
}

/// Arguments of `glassgrasp twin run`.
#[derive(clap::Args, Debug, Clone, PartialEq)]
pub struct RunArgs {
    #[command(flatten)]
    pub common: Common,
    /// Grasps: graspnetAPI `(n, 17)` `.npy`, or `.json` rows.
    #[arg(long)]
    pub grasps: PathBuf,
    /// Output outcomes JSON.
    #[arg(long)]
    pub out: PathBuf,
    /// Also write the state of every trial (qpos, qvel, ctrl, mocap pose) to this JSON file.
    #[arg(long)]
    pub trajectory: Option<PathBuf>,
    /// Simulation steps (2 ms) between recorded states; 1 records every step, which replays
    /// bit for bit.
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u64).range(1..=100_000))]
    pub trajectory_every: u64,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Trial parameters: a JSON `twin::TrialConfig` object with any of its fields (lift_height,
    /// hold_time, …, SI units); the others keep their defaults, unknown fields are errors.
    #[arg(long)]
    pub trial_config: Option<PathBuf>,
}

/// Every option at its command-line default, the scene and paths empty (the stage sets them).
impl Default for RunArgs {
    fn default() -> Self {
        RunArgs {
            common: Common { scene: String::new(), mode: Mode::Arm, vhacd: false },
            grasps: PathBuf::new(),
            out: PathBuf::new(),
            trajectory: None,
            trajectory_every: 10,
            threads: None,
            trial_config: None,
        }
    }
}

impl crate::argv::ToArgv for RunArgs {
    fn to_argv(&self) -> Vec<String> {
        let RunArgs { common: Common { scene, mode, vhacd }, grasps, out, trajectory, trajectory_every, threads, trial_config } =
            self;
        crate::argv::Argv::new(&["twin", "run"])
            .value("--scene", scene)
            .value("--mode", mode.name())
            .flag("--vhacd", *vhacd)
            .path("--grasps", grasps)
            .path("--out", out)
            .some_path("--trajectory", trajectory.as_deref())
            .value("--trajectory-every", trajectory_every)
            .some("--threads", *threads)
            .some_path("--trial-config", trial_config.as_deref())
            .done()
    }
}

#[derive(clap::Args)]
struct BenchArgs {
    #[command(flatten)]
    common: Common,
    /// Azimuths per object for the side grasps (plus as many top-down grasps on open cups).
    #[arg(long, default_value_t = 4)]
    per_object: usize,
    /// Worker threads (default 1, so the rate is per core).
    #[arg(long, default_value_t = 1)]
    threads: usize,
    /// Also write the generated grasps as a graspnetAPI `.npy`.
    #[arg(long)]
    grasps_out: Option<PathBuf>,
    /// Also write the outcomes JSON.
    #[arg(long)]
    out: Option<PathBuf>,
}

impl Common {
    fn options(&self) -> ModelOptions {
        ModelOptions {
            mode: self.mode,
            decomposition: if self.vhacd { Decomposition::Vhacd } else { Decomposition::Exact },
            ..Default::default()
        }
    }
    fn load_scene(&self) -> anyhow::Result<ResolvedScene> {
        Ok(scenes::load_scene(&self.scene, None)?)
    }
}

/// `twin run`: executes the grasps of `a.grasps` on its scene and writes their outcomes.
pub fn run_trials(a: RunArgs) -> anyhow::Result<()> {
    check_writable("--out", &a.out)?;
    if let Some(p) = &a.trajectory {
        check_writable("--trajectory", p)?;
    }
    let trial = match &a.trial_config {
        Some(p) => TrialConfig::read(p).context("--trial-config")?,
        None => TrialConfig::default(),
    };
    let scene = a.common.load_scene()?;
    let opts = a.common.options();
    let grasps = pipeline::grasp::io::read_grasps(&a.grasps)?;
    let twin = Twin::with_trial_config(&scene, &opts, trial)?;
    twin.check_grasps(&grasps)?;
    let t = Instant::now();
    let every = if a.trajectory.is_some() { a.trajectory_every as usize } else { 0 };
    let progress = Progress::new("twin run", grasps.len() as u64, "trials", TRIALS_BAR);
    let results = pool(a.threads)?.install(|| twin.run_all_with_progress(&grasps, every, &|| progress.inc(1)))?;
    progress.finish();
    let secs = t.elapsed().as_secs_f64();
    let (trials, trajs): (Vec<_>, Vec<_>) = results.into_iter().unzip();
    if let Some(p) = &a.trajectory {
        let trajs: Vec<_> = trajs.into_iter().flatten().collect();
        scenes::mesh::write_atomic(p, serde_json::to_string(&trajs)?.as_bytes())?;
        println!("wrote {}", p.display());
    }
    for (k, v) in counts(&trials) {
        println!("{k:>12}: {v}");
    }
    println!("{} trials in {secs:.2} s", trials.len());
    write_outcomes(&a.out, &scene, opts.mode, a.grasps.display().to_string(), trials)?;
    println!("wrote {}", a.out.display());
    Ok(())
}

/// Checks, before any simulation, that `path` can be written as a file: it is not a folder, and
/// its nearest existing ancestor is a folder where a file can be created (a probe file is made
/// there and removed again; nothing else is created).
fn check_writable(flag: &str, path: &Path) -> anyhow::Result<()> {
    if path.is_dir() {
        bail!("{flag} {} is a folder; give a file name", path.display());
    }
    let mut dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    while !dir.exists() {
        dir = dir.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    }
    if !dir.is_dir() {
        bail!("{flag} {}: {} is a file, not a folder", path.display(), dir.display());
    }
    let probe = dir.join(format!(".glassgrasp-probe-{}", std::process::id()));
    std::fs::File::create(&probe)
        .with_context(|| format!("{flag} {}: cannot create a file in {}", path.display(), dir.display()))?;
    std::fs::remove_file(&probe).ok();
    Ok(())
}
/// The outcomes file of `twin run` / `twin bench` (`--out`).
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct OutcomesFile {
    /// [`OutcomesFile::FORMAT_VERSION`].
    pub format_version: u32,
    /// The scene's name.
    pub scene: String,
    /// How the grasps were executed.
    pub mode: Mode,
    /// The grasp file, as its path was given.
    pub grasps: String,
    /// Trials per outcome, and `unstable`.
    pub counts: BTreeMap<String, usize>,
    /// Every trial.
    pub trials: Vec<TrialResult>,
}

impl OutcomesFile {
    /// The format version written and read.
    pub const FORMAT_VERSION: u32 = 1;
    /// Reads an outcomes file; errors name it.
    pub fn read(path: &Path) -> pipeline::Result<Self> {
        pipeline::stage_file::read_versioned(path, Self::FORMAT_VERSION)
    }
}

fn counts(results: &[TrialResult]) -> BTreeMap<String, usize> {
    let mut c = BTreeMap::new();
    for o in
        [Outcome::Success, Outcome::Unreachable, Outcome::TransitCollision, Outcome::Collision, Outcome::Empty, Outcome::Slipped]
    {
        let name = serde_json::to_value(o).ok().and_then(|v| v.as_str().map(String::from)).unwrap_or_default();
        c.insert(name, results.iter().filter(|r| r.outcome == o).count());
    }
    c.insert("unstable".into(), results.iter().filter(|r| r.unstable).count());
    c
}

fn write_outcomes(
    path: &Path,
    scene: &ResolvedScene,
    mode: Mode,
    grasps: String,
    trials: Vec<TrialResult>,
) -> anyhow::Result<()> {
    let file = OutcomesFile {
        format_version: OutcomesFile::FORMAT_VERSION,
        scene: scene.name.clone(),
        mode,
        grasps,
        counts: counts(&trials),
        trials,
    };
    pipeline::stage_file::write_json(path, &file)?;
    Ok(())
}

fn pool(threads: Option<usize>) -> anyhow::Result<rayon::ThreadPool> {
    let mut b = rayon::ThreadPoolBuilder::new();
    if let Some(n) = threads {
        if n == 0 {
            bail!("--threads must be at least 1");
        }
        b = b.num_threads(n);
    }
    Ok(b.build()?)
}

/// Runs the subcommand.
pub fn run(args: Args) -> anyhow::Result<()> {
    match args.command {
        TwinCommand::Export(a) => {
            let scene = a.common.load_scene()?;
            let opts = ModelOptions { visual_meshes: !a.no_visual, ..a.common.options() };
            let xml = twin::model::mjcf(&scene, &opts)?;
            // Compile it once, so a broken model is reported here rather than in the viewer.
            Twin::new(&scene, &opts)?;
            // The robot's files go beside the scene, at the relative paths its includes name
            // (models/ur3e/…, models/robotiq_2f85/…), before the scene that needs them.
            let dir = a.out.parent().unwrap_or(Path::new(""));
            for (rel, text) in twin::model::ROBOT_FILES {
                scenes::mesh::write_atomic(&dir.join(rel), text.as_bytes())?;
            }
            scenes::mesh::write_atomic(&a.out, xml.as_bytes())?;
            // And load what was written as MuJoCo's viewer will, includes resolved from disk.
            twin::model::compile_file(&a.out).context("the exported files")?;
            println!(
                "wrote {} and the robot's files under {} ({} objects, {:?} mode)",
                a.out.display(),
                dir.join("models").display(),
                scene.objects.len(),
                opts.mode
            );
            Ok(())
        }
        TwinCommand::Run(a) => run_trials(a),
        TwinCommand::Bench(a) => {
            if a.per_object == 0 {
                bail!("--per-object must be at least 1 (grasps per object and direction)");
            }
            if a.threads == 0 {
                bail!("--threads must be at least 1");
            }
            for (flag, p) in [("--out", &a.out), ("--grasps-out", &a.grasps_out)] {
                if let Some(p) = p {
                    check_writable(flag, p)?;
                }
            }
            let scene = a.common.load_scene()?;
            let opts = a.common.options();
            let grasps = reference_grasps(&scene, a.per_object);
            if grasps.is_empty() {
                bail!("no object of scene `{}` fits the 85 mm gripper", scene.name);
            }
            if let Some(p) = &a.grasps_out {
                pipeline::grasp::io::write_grasps_npy(p, &grasps)?;
            }
            let t = Instant::now();
            let twin = Twin::new(&scene, &opts)?;
            let build = t.elapsed().as_secs_f64();
            let t = Instant::now();
            let progress = Progress::new("twin bench", grasps.len() as u64, "trials", TRIALS_BAR);
            let results = pool(Some(a.threads))?.install(|| twin.run_all_with_progress(&grasps, 0, &|| progress.inc(1)))?;
            progress.finish();
            let secs = t.elapsed().as_secs_f64();
            let trials: Vec<TrialResult> = results.into_iter().map(|(r, _)| r).collect();
            let simulated = trials.iter().filter(|r| r.steps > 0).count();
            let sim_time: f64 = trials.iter().map(|r| r.sim_time).sum();
            for (k, v) in counts(&trials) {
                println!("{k:>12}: {v}");
            }
            println!(
                "{:?} mode, scene `{}`: model built in {build:.2} s; {} trials ({simulated} simulated, {sim_time:.1} s simulated) in {secs:.2} s on {} thread(s)",
                opts.mode,
                scene.name,
                trials.len(),
                a.threads
            );
            println!(
                "{:.1} trials/s per thread ({:.1} simulated trials/s per thread, {:.0}x real time)",
                trials.len() as f64 / secs / a.threads as f64,
                simulated as f64 / secs / a.threads as f64,
                sim_time / secs / a.threads as f64
            );
            if let Some(p) = &a.out {
                write_outcomes(p, &scene, opts.mode, "reference grasps (twin bench)".into(), trials)?;
            }
            Ok(())
        }
    }
}

/// Half the extent of the object's cross-section at height `z` (object frame) along the
/// horizontal unit vector `dir`: the half width a gripper closing along `dir` meets there. The
/// cross-section is the set of points where the mesh's triangle edges cross the plane.
fn half_extent(obj: &SceneObject, z: f32, dir: DVec3) -> Option<f64> {
    let mesh = obj.shape.mesh();
    let mut best: Option<f64> = None;
    for t in 0..mesh.len() {
        let tri = mesh.triangle(t);
        for k in 0..3 {
            let (a, b) = (tri[k], tri[(k + 1) % 3]);
            if (a.z - z) * (b.z - z) <= 0.0 && a.z != b.z {
                let p = a + (b - a) * ((z - a.z) / (b.z - a.z));
                let e = p.as_dvec3().dot(dir).abs();
                best = Some(best.map_or(e, |m: f64| m.max(e)));
            }
        }
    }
    best
}

/// Reference antipodal grasps from the true geometry: for every object, `n` side grasps at
/// evenly spaced azimuths (approach horizontal towards the axis, at 60 % of the height; the
/// wine glass at the middle of its bowl) and, for open glassware, `n` top-down grasps across the
/// rim 15 mm below it. Widths are the object's extent along the closing axis at the grasp
/// height; grasps wider than 80 mm are left out. World frame, graspnetAPI convention.
pub fn reference_grasps(scene: &ResolvedScene, n: usize) -> Vec<Grasp> {
    let mut out = Vec::new();
    for obj in &scene.objects {
        let h = obj.shape.height();
        let (z_side, top_down) = match obj.shape {
            Shape::Glass { glass: scenes::Glassware::WineGlass(w) } => (h - 0.5 * w.bowl_height, true),
            Shape::Glass { .. } => (0.6 * h, true),
            _ => (0.6 * h, false),
        };
        let wfo = obj.world_from_object;
        let r_wo = DMat3::from_quat(wfo.rotation.as_dquat());
        for k in 0..n {
            let phi = std::f64::consts::TAU * k as f64 / n as f64 + 0.3;
            // Side grasp: approach towards the axis from azimuth phi.
            let radial = DVec3::new(phi.cos(), phi.sin(), 0.0);
            let closing = DVec3::new(-phi.sin(), phi.cos(), 0.0);
            let mut push = |approach_o: DVec3, closing_o: DVec3, z: f32, depth: f64| {
                let Some(half) = half_extent(obj, z, closing_o) else { return };
                let width = 2.0 * half;
                if width > 0.08 {
                    return;
                }
                let x = r_wo * approach_o;
                let y = r_wo * closing_o;
                let t = wfo.transform_point(glam::Vec3::new(0.0, 0.0, z)).as_dvec3();
                out.push(Grasp {
                    score: 1.0,
                    width: width as f32,
                    height: 0.022,
                    depth: depth as f32,
                    rotation: DMat3::from_cols(x, y, x.cross(y)).as_mat3(),
                    translation: t.as_vec3(),
                    object_id: obj.id as u32,
                    mu_min: 0.1,
                    contacts: [glam::Vec3::ZERO; 2],
                    contact_normals: [glam::Vec3::ZERO; 2],
                });
            };
            push(-radial, closing, z_side, 0.01);
            if top_down {
                push(DVec3::NEG_Z, closing, h - 0.015, 0.02);
            }
        }
    }
    out
}
