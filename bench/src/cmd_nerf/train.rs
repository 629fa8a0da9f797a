//! `glassgrasp nerf train`: the training run (steps or a time budget, held-out evaluations,
//! checkpoints) and its report, `train.json`, with the held-out scoring `nerf eval` shares.
use super::{open_backend, open_field};
use crate::progress::Progress;
use anyhow::{Context, bail};
use pipeline::nerf::{self, Backend, Dataset, LoadOptions, NerfConfig, RadianceField, Trainer, ViewMetrics, checkpoint};
use pipeline::stage_file::StageFile;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

#[derive(clap::Args, Debug, Clone, PartialEq)]
pub struct TrainArgs {
    /// The transforms.json (instant-ngp / nerfstudio layout).
    #[arg(long)]
    pub data: PathBuf,
    /// Output folder.
    #[arg(long)]
    pub out: PathBuf,
    /// Training steps (default 2000 when no budget is given).
    #[arg(long)]
    pub steps: Option<u64>,
    /// Training time budget, s (training only; evaluation time is not counted).
    #[arg(long)]
    pub budget_s: Option<f64>,
    /// Seed of every random choice.
    #[arg(long, default_value_t = 42)]
    pub seed: u64,
    /// Hold out every k-th view for evaluation (0: none).
    #[arg(long, default_value_t = 8)]
    pub holdout_every: usize,
    /// Mask ids of glass objects, for the glass/opaque depth errors (e.g. `3,4`).
    #[arg(long, value_delimiter = ',')]
    pub glass_ids: Vec<u16>,
    /// Training times (s) at which to score up to 3 held-out views, e.g. `60,120,300`.
    #[arg(long, value_delimiter = ',')]
    pub eval_at_s: Vec<f64>,
    /// Clean references of the held-out views (a `transforms.json` of the same cameras rendered
    /// at a higher sample count, `glassgrasp render --holdout-every K --spp N`): the held-out
    /// renders are also scored against them, beside the training images' own noise PSNR.
    #[arg(long)]
    pub reference: Option<PathBuf>,
    /// Model/training configuration as JSON (fields of NerfConfig; missing fields take defaults).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Resume from a checkpoint instead of starting afresh (its configuration is used).
    #[arg(long)]
    pub resume: Option<PathBuf>,
    /// Save a checkpoint every this many steps (0: only at the end).
    #[arg(long, default_value_t = 0)]
    pub save_every: u64,
    /// Where to train (and render the held-out views): `auto` (a GPU through wgpu where there is
    /// one, else the CPU), `cpu`, or `wgpu` (any Vulkan adapter, a CPU one such as lavapipe
    /// included).
    #[arg(long, default_value = "auto")]
    pub backend: Backend,
    /// Print one line per this many steps (step, training seconds, batch loss and PSNR, distortion, rays,
    /// samples, grid occupancy; 0: none), for studying convergence.
    #[arg(long, default_value_t = 0)]
    pub log_every: u64,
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

pub(super) fn score(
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
        nerf::eval::write_depth_exr(&out.join(format!("{name}_depth_median.exr")), r.width, r.height, &r.median_depth_z)?;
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
pub(super) fn load_reference(path: Option<&Path>, data: &Dataset, held_out: &[usize]) -> anyhow::Result<Option<Dataset>> {
    let Some(p) = path else { return Ok(None) };
    let clean = Dataset::load(p, LoadOptions::default())?;
    if !held_out.iter().any(|&v| clean.views.iter().any(|c| c.camera.name == data.views[v].camera.name)) {
        bail!("--reference {}: none of its views is a held-out view of {}", p.display(), data.path.display());
    }
    Ok(Some(clean))
}

/// [`score`] on the held-out views with renders into `out`, and against the clean references
/// (from [`load_reference`]) when given.
pub(super) fn score_held_out(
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

/// A depth error's mean absolute error in mm for printing, `-` when there were no pixels.
fn mm(d: Option<nerf::eval::DepthError>) -> String {
    d.map_or("-".into(), |d| format!("{:.1} mm", 1e3 * d.mae))
}

pub(super) fn mean(v: impl Iterator<Item = f32>) -> Option<f32> {
    let (s, n) = v.fold((0.0f64, 0usize), |(s, n), x| (s + x as f64, n + 1));
    (n > 0).then(|| (s / n as f64) as f32)
}

/// `nerf train`: trains the NeRF on a transforms.json and writes its model and report.
// Long on purpose: the command's sequence (checks, data, trainer, schedule, scoring, report),
// each step a call into `pipeline::nerf` with this command's printing between them.
pub fn train(a: TrainArgs) -> anyhow::Result<()> {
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
    let trainer = new_or_resumed(&a, &data, &train_views)?;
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
            "{:<14} PSNR {:6.2} dB  SSIM {:.3}  depth MAE (expected / median) glass {} / {}  opaque {} / {}",
            m.view,
            m.psnr,
            m.ssim,
            mm(m.depth_glass),
            mm(m.median_depth_glass),
            mm(m.depth_opaque),
            mm(m.median_depth_opaque)
        );
    }
    let report = train_report(&a, trainer, device, run, metrics, reference_scores);
    println!(
        "{} steps in {:.1} s: {:.0} k samples/s (encoding {:.0} %, MLP {:.0} %, marching {:.0} %, other {:.0} %); held-out PSNR {}",
        trainer.step,
        report.train_seconds,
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

/// The trainer of a new run (`--config`, `--seed`) or of the checkpoint `--resume` names
/// (checked against the data).
fn new_or_resumed(a: &TrainArgs, data: &Dataset, train_views: &[usize]) -> anyhow::Result<Trainer> {
    if let Some(ckpt) = &a.resume {
        let t = checkpoint::load(ckpt)?;
        t.check_data(data)?;
        return Ok(t);
    }
    let mut cfg: NerfConfig = match &a.config {
        Some(p) => serde_json::from_str(&std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?)
            .with_context(|| format!("parsing {}", p.display()))?,
        None => NerfConfig::default(),
    };
    cfg.seed = a.seed;
    Ok(Trainer::new(cfg, data, train_views.to_vec())?)
}

/// `train.json` of a finished run.
fn train_report(
    a: &TrainArgs,
    trainer: &Trainer,
    device: String,
    run: nerf::RunSummary,
    metrics: Vec<ViewMetrics>,
    reference_scores: Vec<ReferenceScore>,
) -> TrainReport {
    let (train_s, samples, totals) = (run.train_seconds, run.samples, run.phase_seconds);
    let total = train_s.max(1e-9);
    TrainReport {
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
    }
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

/// Every option at its command-line default, the data and output empty (the stage sets them).
impl Default for TrainArgs {
    fn default() -> Self {
        TrainArgs {
            data: PathBuf::new(),
            out: PathBuf::new(),
            steps: None,
            budget_s: None,
            seed: 42,
            holdout_every: 8,
            glass_ids: Vec::new(),
            eval_at_s: Vec::new(),
            reference: None,
            config: None,
            resume: None,
            save_every: 0,
            backend: Backend::Auto,
            log_every: 0,
        }
    }
}

impl crate::argv::ToArgv for TrainArgs {
    fn to_argv(&self) -> Vec<String> {
        let TrainArgs {
            data,
            out,
            steps,
            budget_s,
            seed,
            holdout_every,
            glass_ids,
            eval_at_s,
            reference,
            config,
            resume,
            save_every,
            backend,
            log_every,
        } = self;
        crate::argv::Argv::new(&["nerf", "train"])
            .path("--data", data)
            .path("--out", out)
            .some("--steps", *steps)
            .some("--budget-s", *budget_s)
            .value("--seed", seed)
            .value("--holdout-every", holdout_every)
            .list("--glass-ids", glass_ids)
            .list("--eval-at-s", eval_at_s)
            .some_path("--reference", reference.as_deref())
            .some_path("--config", config.as_deref())
            .some_path("--resume", resume.as_deref())
            .value("--save-every", save_every)
            .value("--backend", backend.name())
            .value("--log-every", log_every)
            .done()
    }
}
