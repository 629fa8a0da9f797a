//! `glassgrasp nerf`: train the NeRF (on the CPU, or on a GPU through the wgpu backend) on a
//! `transforms.json`, evaluate held-out views, and extract the density point cloud.
use crate::progress::Progress;
use anyhow::{Context, bail};
use pipeline::nerf::{
    self, Backend, Dataset, DensityCloudConfig, LoadOptions, NerfConfig, RadianceField, Trainer, TrainingBackend, ViewMetrics,
    checkpoint,
};
use pipeline::stage_file::StageFile;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Arguments of `glassgrasp nerf`.
#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    command: Sub,
}

#[derive(clap::Subcommand)]
enum Sub {
    /// Train on a transforms.json; writes <out>/model.ggnerf, <out>/train.json and held-out renders.
    Train(TrainArgs),
    /// Render and score the held-out views of a data set with a trained model.
    Eval(EvalArgs),
    /// The point cloud of a trained model (σ on a grid, or per-ray first crossings) as a binary PLY with colours.
    Cloud(CloudArgs),
}

#[derive(clap::Args)]
struct TrainArgs {
    /// The transforms.json (instant-ngp / nerfstudio layout).
    #[arg(long)]
    data: PathBuf,
    /// Output folder.
    #[arg(long)]
    out: PathBuf,
    /// Training steps (default 2000 when no budget is given).
    #[arg(long)]
    steps: Option<u64>,
    /// Training time budget, s (training only; evaluation time is not counted).
    #[arg(long)]
    budget_s: Option<f64>,
    /// Seed of every random choice.
    #[arg(long, default_value_t = 42)]
    seed: u64,
    /// Hold out every k-th view for evaluation (0: none).
    #[arg(long, default_value_t = 8)]
    holdout_every: usize,
    /// Mask ids of glass objects, for the glass/opaque depth errors (e.g. `3,4`).
    #[arg(long, value_delimiter = ',')]
    glass_ids: Vec<u16>,
    /// Training times (s) at which to score up to 3 held-out views, e.g. `60,120,300`.
    #[arg(long, value_delimiter = ',')]
    eval_at_s: Vec<f64>,
    /// Clean references of the held-out views (a `transforms.json` of the same cameras rendered
    /// at a higher sample count, `glassgrasp render --holdout-every K --spp N`): the held-out
    /// renders are also scored against them, beside the training images' own noise PSNR.
    #[arg(long)]
    reference: Option<PathBuf>,
    /// Model/training configuration as JSON (fields of NerfConfig; missing fields take defaults).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Resume from a checkpoint instead of starting afresh (its configuration is used).
    #[arg(long)]
    resume: Option<PathBuf>,
    /// Save a checkpoint every this many steps (0: only at the end).
    #[arg(long, default_value_t = 0)]
    save_every: u64,
    /// Where to train (and render the held-out views): `auto` (a GPU through wgpu where there is
    /// one, else the CPU), `cpu`, or `wgpu` (any Vulkan adapter, a CPU one such as lavapipe
    /// included).
    #[arg(long, default_value = "auto")]
    backend: Backend,
    /// Print one line per this many steps (step, training seconds, batch loss and PSNR, distortion, rays,
    /// samples, grid occupancy; 0: none), for studying convergence.
    #[arg(long, default_value_t = 0)]
    log_every: u64,
}

#[derive(clap::Args)]
struct EvalArgs {
    /// Checkpoint written by `nerf train`.
    #[arg(long)]
    model: PathBuf,
    /// The transforms.json.
    #[arg(long)]
    data: PathBuf,
    /// Output folder for renders and eval.json.
    #[arg(long)]
    out: PathBuf,
    /// Hold out every k-th view, as in training.
    #[arg(long, default_value_t = 8)]
    holdout_every: usize,
    /// Mask ids of glass objects.
    #[arg(long, value_delimiter = ',')]
    glass_ids: Vec<u16>,
    /// Clean references of the held-out views, as for `nerf train` (scores written to
    /// `<out>/reference.json`).
    #[arg(long)]
    reference: Option<PathBuf>,
    /// Where the views are rendered: `auto`, `cpu` or `wgpu` (as for `nerf train`).
    #[arg(long, default_value = "auto")]
    backend: Backend,
}

#[derive(clap::Args)]
struct CloudArgs {
    /// Checkpoint written by `nerf train`.
    #[arg(long)]
    model: PathBuf,
    /// Where the model is queried: `auto`, `cpu` or `wgpu` (as for `nerf train`).
    #[arg(long, default_value = "auto")]
    backend: Backend,
    /// Density threshold σ, 1/m; several, comma-separated (`3,10,30`), make one cloud each from
    /// one query of the grid.
    #[arg(long, value_delimiter = ',', required = true)]
    sigma: Vec<f32>,
    /// Output PLY (binary little-endian, with colours); with several σ it must contain
    /// `{sigma}`, replaced by each threshold (`clouds/sigma_{sigma}.ply`).
    #[arg(long)]
    out: String,
    /// Grid cells along the longest axis of the bound.
    #[arg(long, default_value_t = 256)]
    resolution: usize,
    /// `grid`: keep only points in front of some training camera's first high-weight sample.
    #[arg(long)]
    visible: bool,
    /// Weight of a "high-weight" sample for --visible.
    #[arg(long, default_value_t = 0.5)]
    first_hit_weight: f32,
    /// How the cloud is taken: `grid` (σ above the threshold on a regular grid) or `rays`
    /// (Dex-NeRF: each training ray's first sample above σ, kept where other views agree).
    #[arg(long, value_enum, default_value_t = Extraction::Grid)]
    extraction: Extraction,
    /// `rays`: the training views are cast at 1/this of their resolution.
    #[arg(long, default_value_t = 2)]
    ray_downscale: u32,
    /// `rays`: views (its own included) that must see a surface at a point.
    #[arg(long, default_value_t = 2)]
    min_views: usize,
    /// `rays`: depth agreement of the multi-view test, m.
    #[arg(long, default_value_t = 0.005)]
    tolerance: f32,
    /// `rays`: drop a point when more than this share of the views that judge it see through it (1: off).
    #[arg(long, default_value_t = 1.0)]
    max_see_through: f32,
    /// `rays`: keep a point only when at least this share of the training views frame it (0: off).
    #[arg(long, default_value_t = nerf::RayCloudConfig::default().min_view_share)]
    min_view_share: f32,
}

/// How `nerf cloud` takes its points.
#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum Extraction {
    /// σ above the threshold on a regular grid over the scene bound.
    Grid,
    /// Each training ray's first sample with σ above the threshold, fused over the views.
    Rays,
}

/// Runs the subcommand.
pub fn run(args: Args) -> anyhow::Result<()> {
    match args.command {
        Sub::Train(a) => train(a),
        Sub::Eval(a) => eval(a),
        Sub::Cloud(a) => cloud(a),
    }
}

/// `train.json`: what `glassgrasp nerf train` writes beside its checkpoint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainReport {
    /// [`StageFile::FORMAT_VERSION`].
    pub format_version: u32,
    /// The training set's transforms.json.
    pub data: PathBuf,
    /// Steps trained.
    pub steps: u64,
    /// Training seconds (without evaluations).
    pub train_seconds: f64,
    /// Ray samples evaluated.
    pub samples: u64,
    /// Samples per training second.
    pub samples_per_second: f64,
    /// Share of the training time in the hash encoding.
    pub share_encoding: f64,
    /// … in the MLPs.
    pub share_mlp: f64,
    /// … in ray marching.
    pub share_march: f64,
    /// … in compositing.
    pub share_composite: f64,
    /// … in Adam.
    pub share_adam: f64,
    /// … in occupancy-grid updates.
    pub share_grid: f64,
    /// Threads of the host.
    pub threads: usize,
    /// What trained: `cpu (N threads)` or `wgpu on <adapter>`.
    pub device: String,
    /// Occupied share of the occupancy grid at the end.
    pub occupancy: f32,
    /// Held-out evaluations during training.
    pub eval_at: Vec<nerf::EvalPoint>,
    /// Final metrics per held-out view.
    pub held_out: Vec<ViewMetrics>,
    /// Their mean PSNR, dB.
    pub mean_psnr: Option<f32>,
    /// Their mean SSIM.
    pub mean_ssim: Option<f32>,
    /// Per held-out view with a clean reference: PSNR of the render and of the training-spp image
    /// against it, dB.
    pub reference: Vec<ReferenceScore>,
    /// Mean PSNR against the clean references, dB.
    pub mean_psnr_reference: Option<f32>,
    /// Mean PSNR of the training images against the clean references (their noise), dB.
    pub mean_noise_psnr: Option<f32>,
}

impl StageFile for TrainReport {
    const NAME: &'static str = "train.json";
    const FORMAT_VERSION: u32 = 2;
}

/// A held-out view scored against its clean reference.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReferenceScore {
    /// Camera name.
    pub view: String,
    /// The NeRF's render against the reference, dB.
    pub psnr: f32,
    /// The data set's image (the training sample count) against the reference, dB: the
    /// renderer's noise, the ceiling of any model's PSNR against the data set's images.
    pub noise_psnr: f32,
}

fn score(
    field: &dyn RadianceField,
    grid: &nerf::OccupancyGrid,
    data: &Dataset,
    views: &[usize],
    glass: &[u16],
    out: &Path,
    mut reference: Option<(&Dataset, &mut Vec<ReferenceScore>)>,
) -> anyhow::Result<Vec<ViewMetrics>> {
    let mut res = Vec::new();
    for &v in views {
        let view = &data.views[v];
        let (r, metrics) = nerf::render_and_evaluate(field, grid, data, v, glass)?;
        let name = &view.camera.name;
        nerf::eval::write_png(&out.join(format!("{name}.png")), r.width, r.height, &r.rgb)?;
        nerf::eval::write_depth_exr(&out.join(format!("{name}_depth.exr")), r.width, r.height, &r.depth_z)?;
        if let Some((refs, scores)) = reference.as_mut()
            && let Some(clean) = refs.views.iter().find(|c| c.camera.name == view.camera.name)
        {
            if clean.rgba.len() != view.rgba.len() {
                bail!(
                    "reference view `{}` has {} pixels, the data set's {}",
                    view.camera.name,
                    clean.rgba.len(),
                    view.rgba.len()
                );
            }
            // On black, as `render_and_evaluate` scores images with transparency.
            let rgb = |v: &nerf::View| -> Vec<[f32; 3]> { v.rgba.iter().map(|p| std::array::from_fn(|c| p[c] * p[3])).collect() };
            let (clean, noisy) = (rgb(clean), rgb(view));
            scores.push(ReferenceScore {
                view: view.camera.name.clone(),
                psnr: nerf::psnr(&r.rgb, &clean),
                noise_psnr: nerf::psnr(&noisy, &clean),
            });
        }
        res.push(metrics);
    }
    Ok(res)
}

/// The clean references of `--reference` (a `transforms.json`), read before any work; an error
/// when none of them is one of the `held_out` views of `data`.
fn load_reference(path: Option<&Path>, data: &Dataset, held_out: &[usize]) -> anyhow::Result<Option<Dataset>> {
    let Some(p) = path else { return Ok(None) };
    let clean = Dataset::load(p, LoadOptions::default())?;
    if !held_out.iter().any(|&v| clean.views.iter().any(|c| c.camera.name == data.views[v].camera.name)) {
        bail!("--reference {}: none of its views is a held-out view of {}", p.display(), data.path.display());
    }
    Ok(Some(clean))
}

/// [`score`] on the held-out views with renders into `out`, and against the clean references
/// (from [`load_reference`]) when given.
fn score_held_out(
    field: &dyn RadianceField,
    grid: &nerf::OccupancyGrid,
    data: &Dataset,
    held_out: &[usize],
    glass: &[u16],
    out: &Path,
    reference: Option<&Dataset>,
) -> anyhow::Result<(Vec<ViewMetrics>, Vec<ReferenceScore>)> {
    let mut scores = Vec::new();
    let metrics = score(field, grid, data, held_out, glass, out, reference.map(|r| (r, &mut scores)))?;
    if reference.is_some() {
        for r in &scores {
            println!(
                "{:<14} against the clean reference: PSNR {:6.2} dB (the data set's image: {:.2} dB)",
                r.view, r.psnr, r.noise_psnr
            );
        }
    }
    Ok((metrics, scores))
}

fn mean(v: impl Iterator<Item = f32>) -> Option<f32> {
    let (s, n) = v.fold((0.0f64, 0usize), |(s, n), x| (s + x as f64, n + 1));
    (n > 0).then(|| (s / n as f64) as f32)
}

fn train(a: TrainArgs) -> anyhow::Result<()> {
    // Every argument and output is checked before the data is read and training starts.
    if a.budget_s.is_some_and(|b| !(b > 0.0)) {
        bail!("invalid value for `--budget-s`: {} (must be a positive number of seconds)", a.budget_s.unwrap_or_default());
    }
    if let Some(t) = a.eval_at_s.iter().find(|t| !(t.is_finite() && **t >= 0.0)) {
        bail!("invalid value for `--eval-at-s`: {t} (times must be finite seconds ≥ 0)");
    }
    pipeline::cloud::ply::check_output_folder(&a.out.join("eval"))?;
    let data = Dataset::load(&a.data, LoadOptions { masks: true, depth: true })?;
    let (train_views, held_out) = data.split(a.holdout_every);
    let reference = load_reference(a.reference.as_deref(), &data, &held_out)?;
    let trainer = match &a.resume {
        Some(ckpt) => {
            let t = checkpoint::load(ckpt)?;
            t.check_data(&data)?;
            t
        }
        None => {
            let mut cfg: NerfConfig = match &a.config {
                Some(p) => serde_json::from_str(&std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?)
                    .with_context(|| format!("parsing {}", p.display()))?,
                None => NerfConfig::default(),
            };
            cfg.seed = a.seed;
            Trainer::new(cfg, &data, train_views.clone())?
        }
    };
    let steps = match (a.steps, a.budget_s) {
        (Some(s), _) => s,
        (None, Some(_)) => u64::MAX,
        (None, None) => 2000,
    };
    let budget = a.budget_s.unwrap_or(f64::INFINITY);
    println!(
        "{} views ({} training, {} held out), scene bound {:.3?}..{:.3?} m, model bound {:.3?}..{:.3?} m, step {:.2} mm, {} hash parameters, {} threads",
        data.views.len(),
        train_views.len(),
        held_out.len(),
        trainer.model.region.min.to_array(),
        trainer.model.region.max.to_array(),
        trainer.model.bound.min.to_array(),
        trainer.model.bound.max.to_array(),
        1e3 * trainer.model.step_size(),
        trainer.model.encoding.params.len(),
        rayon::current_num_threads()
    );
    let mut trainer = open_backend(a.backend, trainer, &data)?;
    println!("training on {}", trainer.describe());
    let template = "{bar:30} {pos}/{len} [{elapsed}] {msg}";
    let bar = if steps != u64::MAX {
        Progress::new("nerf train", steps, "steps", template)
    } else {
        Progress::new("nerf train", budget.ceil() as u64, "s", template)
    };
    let ckpt = a.out.join("model.ggnerf");
    let schedule = nerf::Schedule {
        steps,
        budget_s: budget,
        eval_at_s: a.eval_at_s.clone(),
        eval_views: held_out.iter().copied().take(3).collect(),
        glass_ids: a.glass_ids.clone(),
        save_every: a.save_every,
        checkpoint: ckpt.clone(),
    };
    let mut progress = TrainProgress {
        bar: &bar,
        by_steps: steps != u64::MAX,
        log_every: a.log_every,
        done: 0,
        ema_loss: None,
        recent: (0, 0.0),
    };
    let run = nerf::schedule::run(trainer.as_mut(), &data, &schedule, &mut progress)?;
    bar.finish();
    let device = trainer.describe();
    let trainer = trainer.synced()?;
    checkpoint::save(trainer, &ckpt)?;
    let field = open_field(a.backend, &trainer.model)?;
    let (metrics, reference_scores) =
        score_held_out(field.get(), &trainer.grid, &data, &held_out, &a.glass_ids, &a.out.join("eval"), reference.as_ref())?;
    for m in &metrics {
        println!(
            "{:<14} PSNR {:6.2} dB  SSIM {:.3}  depth MAE glass {}  opaque {}",
            m.view,
            m.psnr,
            m.ssim,
            m.depth_glass.map_or("-".into(), |d| format!("{:.1} mm", 1e3 * d.mae)),
            m.depth_opaque.map_or("-".into(), |d| format!("{:.1} mm", 1e3 * d.mae))
        );
    }
    let (train_s, samples, totals) = (run.train_seconds, run.samples, run.phase_seconds);
    let total = train_s.max(1e-9);
    let report = TrainReport {
        format_version: TrainReport::FORMAT_VERSION,
        data: a.data.clone(),
        steps: trainer.step,
        train_seconds: train_s,
        samples,
        samples_per_second: samples as f64 / total,
        share_encoding: totals[0] / total,
        share_mlp: totals[1] / total,
        share_march: totals[2] / total,
        share_composite: totals[3] / total,
        share_adam: totals[4] / total,
        share_grid: totals[5] / total,
        threads: rayon::current_num_threads(),
        device,
        occupancy: trainer.grid.occupancy(),
        eval_at: run.eval_at,
        mean_psnr: mean(metrics.iter().map(|m| m.psnr)),
        mean_ssim: mean(metrics.iter().map(|m| m.ssim)),
        held_out: metrics,
        mean_psnr_reference: mean(reference_scores.iter().map(|r| r.psnr)),
        mean_noise_psnr: mean(reference_scores.iter().map(|r| r.noise_psnr)),
        reference: reference_scores,
    };
    println!(
        "{} steps in {:.1} s: {:.0} k samples/s (encoding {:.0} %, MLP {:.0} %, marching {:.0} %, other {:.0} %); held-out PSNR {}",
        trainer.step,
        train_s,
        report.samples_per_second / 1e3,
        100.0 * report.share_encoding,
        100.0 * report.share_mlp,
        100.0 * report.share_march,
        100.0 * (report.share_composite + report.share_adam + report.share_grid),
        report.mean_psnr.map_or("-".into(), |p| format!("{p:.2} dB"))
    );
    report.write_to(&a.out)?;
    let path = TrainReport::path_in(&a.out);
    println!("wrote {} and {}", ckpt.display(), path.display());
    Ok(())
}

/// The progress bar and `--log-every` lines of `nerf train`.
struct TrainProgress<'a> {
    bar: &'a Progress,
    by_steps: bool,
    log_every: u64,
    /// Steps done in this run (a resumed run's step numbers start later).
    done: u64,
    ema_loss: Option<f32>,
    /// Samples and seconds since the message was last set.
    recent: (usize, f64),
}

impl nerf::RunObserver for TrainProgress<'_> {
    fn on_step(&mut self, s: &nerf::StepStats, train_s: f64, occupancy: f32) {
        self.done += 1;
        let done = self.done;
        let ema = self.ema_loss.map_or(s.loss, |e| 0.9 * e + 0.1 * s.loss);
        self.ema_loss = Some(ema);
        let db = -10.0 * ema.max(1e-10).log10();
        if self.log_every > 0 && (done.is_multiple_of(self.log_every) || done == 1) {
            self.bar.suspend(|| {
                eprintln!(
                    "step {:>6} {:>7.1} s  loss {:.5} (ema {ema:.5}, {db:.2} dB)  distortion {:.5}  rays {:>5} samples {:>6} occ {occupancy:.3}",
                    s.step, train_s, s.loss, s.distortion, s.rays, s.samples,
                )
            });
        }
        self.recent = (self.recent.0 + s.samples, self.recent.1 + s.seconds);
        if done.is_multiple_of(10) || done == 1 {
            self.bar.set_message(format!(
                "loss {ema:.5} PSNR {db:.2} dB {:.0} k samples/s occ {occupancy:.3}",
                self.recent.0 as f64 / self.recent.1.max(1e-9) / 1e3
            ));
            self.recent = (0, 0.0);
        }
        self.bar.set_position(if self.by_steps { done } else { train_s as u64 });
    }

    fn on_eval(&mut self, p: &nerf::EvalPoint) {
        self.bar.println(&format!(
            "{:.0} s of training (step {}): held-out PSNR {:.2} dB, SSIM {:.3}",
            p.train_seconds, p.step, p.psnr, p.ssim
        ));
    }
}

/// The GPU device the backend `choice` names: None for `cpu`, and for `auto` where there is no
/// real GPU (said once on stdout); an error for `wgpu` without an adapter, or a build without the
/// `wgpu` feature.
#[cfg(feature = "wgpu")]
fn gpu_device(choice: Backend) -> anyhow::Result<Option<gpu::GpuContext>> {
    let adapter = match choice {
        Backend::Cpu => return Ok(None),
        Backend::Wgpu => gpu::AdapterChoice::Any,
        Backend::Auto => gpu::AdapterChoice::HardwareOnly,
    };
    match gpu::GpuContext::new(adapter) {
        Ok(ctx) => Ok(Some(ctx)),
        Err(e) if choice == Backend::Auto => {
            println!("no GPU for the NeRF ({e}); using the CPU");
            Ok(None)
        }
        Err(e) => Err(anyhow::Error::new(e).context("`--backend wgpu`")),
    }
}

/// The trainer on the backend `choice` names (see [`Backend`]).
fn open_backend(choice: Backend, trainer: Trainer, data: &Dataset) -> anyhow::Result<Box<dyn TrainingBackend>> {
    #[cfg(feature = "wgpu")]
    if let Some(ctx) = gpu_device(choice)? {
        return Ok(Box::new(gpu::GpuTrainer::on(ctx, trainer, data).context("the wgpu NeRF backend")?));
    }
    #[cfg(not(feature = "wgpu"))]
    {
        let _ = data;
        if choice == Backend::Wgpu {
            bail!(
                "`--backend wgpu`: this glassgrasp was built without the `wgpu` feature (cargo build -p bench --features wgpu)"
            );
        }
    }
    Ok(Box::new(trainer))
}

/// The radiance field renders and clouds are computed with: the CPU model, or its parameters on
/// a GPU (see [`open_field`]).
enum Field<'a> {
    Cpu(&'a nerf::NerfModel),
    #[cfg(feature = "wgpu")]
    Gpu(Box<gpu::GpuField>),
}

impl Field<'_> {
    fn get(&self) -> &dyn RadianceField {
        match self {
            Field::Cpu(m) => *m,
            #[cfg(feature = "wgpu")]
            Field::Gpu(g) => g.as_ref(),
        }
    }
}

/// `model` as the field the backend `choice` names (`auto`: a GPU if there is one).
fn open_field(choice: Backend, model: &nerf::NerfModel) -> anyhow::Result<Field<'_>> {
    #[cfg(feature = "wgpu")]
    if let Some(ctx) = gpu_device(choice)? {
        return Ok(Field::Gpu(Box::new(gpu::GpuField::on(ctx, model).context("the wgpu radiance field")?)));
    }
    #[cfg(not(feature = "wgpu"))]
    if choice == Backend::Wgpu {
        bail!("`--backend wgpu`: this glassgrasp was built without the `wgpu` feature");
    }
    Ok(Field::Cpu(model))
}

fn eval(a: EvalArgs) -> anyhow::Result<()> {
    if a.holdout_every == 0 {
        bail!(
            "invalid value for `--holdout-every`: 0 holds out no view, so there is nothing to evaluate (give the k of training, default 8)"
        );
    }
    pipeline::cloud::ply::check_output_folder(&a.out)?;
    let trainer = checkpoint::load(&a.model)?;
    let data = Dataset::load(&a.data, LoadOptions { masks: true, depth: true })?;
    let (_, held_out) = data.split(a.holdout_every);
    let clean = load_reference(a.reference.as_deref(), &data, &held_out)?;
    let field = open_field(a.backend, &trainer.model)?;
    let (metrics, reference) =
        score_held_out(field.get(), &trainer.grid, &data, &held_out, &a.glass_ids, &a.out, clean.as_ref())?;
    for m in &metrics {
        println!("{:<14} PSNR {:6.2} dB  SSIM {:.3}", m.view, m.psnr, m.ssim);
    }
    let write = |name: &str, text: String| pipeline::cloud::ply::write_atomic(&a.out.join(name), text.as_bytes());
    write("eval.json", serde_json::to_string_pretty(&metrics)?)?;
    if !reference.is_empty() {
        write("reference.json", serde_json::to_string_pretty(&reference)?)?;
    }
    Ok(())
}

fn cloud(a: CloudArgs) -> anyhow::Result<()> {
    if a.sigma.len() > 1 && !a.out.contains("{sigma}") {
        anyhow::bail!("--out `{}`: with {} thresholds it must contain `{{sigma}}`", a.out, a.sigma.len());
    }
    for sigma in &a.sigma {
        pipeline::cloud::ply::check_output_file(Path::new(&a.out.replace("{sigma}", &sigma.to_string())))?;
    }
    let trainer = checkpoint::load(&a.model)?;
    let field = open_field(a.backend, &trainer.model)?;
    if a.extraction == Extraction::Rays {
        let t = Instant::now();
        for sigma in &a.sigma {
            let cfg = nerf::RayCloudConfig {
                sigma: *sigma,
                downscale: a.ray_downscale,
                min_views: a.min_views,
                tolerance: a.tolerance,
                max_see_through: a.max_see_through,
                min_view_share: a.min_view_share,
            };
            let cloud = nerf::ray_cloud(field.get(), &trainer.grid, &trainer.cameras, &cfg)?;
            let out = PathBuf::from(a.out.replace("{sigma}", &sigma.to_string()));
            pipeline::cloud::write_ply(&out, &cloud, pipeline::cloud::PlyEncoding::BinaryLittleEndian)?;
            println!("{} points where a training ray first crosses σ = {sigma} /m; wrote {}", cloud.len(), out.display());
        }
        println!("{} cloud(s) in {:.1} s", a.sigma.len(), t.elapsed().as_secs_f64());
        return Ok(());
    }
    let cfg = DensityCloudConfig {
        resolution: a.resolution,
        visible_only: a.visible,
        first_hit_weight: a.first_hit_weight,
        ..Default::default()
    };
    let t = Instant::now();
    let clouds = nerf::density_clouds(field.get(), &trainer.grid, &trainer.cameras, &cfg, &a.sigma)?;
    for (sigma, cloud) in a.sigma.iter().zip(&clouds) {
        let out = PathBuf::from(a.out.replace("{sigma}", &sigma.to_string()));
        pipeline::cloud::write_ply(&out, cloud, pipeline::cloud::PlyEncoding::BinaryLittleEndian)?;
        println!("{} points with σ > {sigma} /m; wrote {}", cloud.len(), out.display());
    }
    println!("{} cloud(s) in {:.1} s", clouds.len(), t.elapsed().as_secs_f64());
    Ok(())
}
