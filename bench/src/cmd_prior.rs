//! `glassgrasp prior`: train the shape prior from a TOML config, and evaluate a prior on
//! synthetic partial mugs (in-distribution and held-out), against the partial input and the
//! mean shape.
use crate::progress::Progress;
use anyhow::{Context, bail};
use pipeline::cloud::metrics::SurfaceComparison;
use pipeline::complete::evaluate::{PartialViewConfig, synthetic_observation};
use pipeline::complete::shapes::PriorShape;
use pipeline::complete::{CompletionConfig, Prior, PriorConfig, complete, mean_shape, train_prior, training_set};
use scenes::Pose;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Arguments of `glassgrasp prior`.
#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    command: PriorCommand,
}

#[derive(clap::Subcommand)]
enum PriorCommand {
    /// Train a prior: shapes, SDF samples, auto-decoder; writes the prior file.
    Train {
        /// Prior configuration (TOML; see priors/mug.toml).
        #[arg(long)]
        config: PathBuf,
        /// Output prior file (default: the config's path with extension `.prior`).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Replace an existing prior file (the shipped `priors/mug.prior` is one).
        #[arg(long)]
        force: bool,
    },
    /// Complete synthetic partial objects and report Chamfer distances and F-scores.
    Eval {
        /// Prior file.
        #[arg(long)]
        prior: PathBuf,
        /// Objects per split.
        #[arg(long, default_value_t = 10)]
        count: usize,
        /// Fraction of each object's surface removed, in [0, 1).
        #[arg(long, default_value_t = 0.3)]
        removed: f32,
        /// Seed of the test shapes, poses and cuts.
        #[arg(long, default_value_t = 7)]
        seed: u64,
        /// Family of the test shapes.
        #[arg(long, default_value = "mug")]
        family: String,
        /// Surface points drawn per object before the removal.
        #[arg(long, default_value_t = PartialViewConfig::default().points)]
        points: usize,
        /// Standard deviation of Gaussian noise added to each observed coordinate, m.
        #[arg(long, default_value_t = 0.0)]
        noise: f32,
        /// Also write the figures as JSON here.
        #[arg(long)]
        json: Option<PathBuf>,
    },
}

/// Runs the subcommand.
pub fn run(args: Args) -> anyhow::Result<()> {
    match args.command {
        PriorCommand::Train { config, out, force } => train(&config, out, force),
        PriorCommand::Eval { prior, count, removed, seed, family, points, noise, json } => {
            let view = PartialViewConfig { removed_fraction: removed, points, noise_std: noise, ..Default::default() };
            eval(&prior, count, &view, seed, &family, json.as_deref())
        }
    }
}

fn train(config_path: &Path, out: Option<PathBuf>, force: bool) -> anyhow::Result<()> {
    let text = std::fs::read_to_string(config_path).with_context(|| format!("reading {}", config_path.display()))?;
    let config: PriorConfig = toml::from_str(&text).with_context(|| format!("parsing {}", config_path.display()))?;
    config.validate().with_context(|| format!("checking {}", config_path.display()))?;
    let out = out.unwrap_or_else(|| config_path.with_extension("prior"));
    // Checked before minutes of training: never replace a prior (the shipped one is checksummed)
    // without being asked, and never train for a folder that cannot take the file.
    if out.exists() && !force {
        bail!("{} exists (a trained prior); give --force to replace it, or another --out", out.display());
    }
    let folder = out.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let probe = folder.join(format!(".prior-train-probe-{}", std::process::id()));
    std::fs::write(&probe, b"").with_context(|| format!("the output folder {} is not writable", folder.display()))?;
    std::fs::remove_file(&probe).ok();
    let t0 = Instant::now();
    eprintln!(
        "sampling {} shapes ({:?}) × {} SDF samples …",
        config.shapes.count, config.shapes.families, config.samples.per_shape
    );
    let set = training_set(&config)?;
    let sample_s = t0.elapsed().as_secs_f64();
    let bar = Progress::new(
        "prior train",
        config.train.epochs as u64,
        "epochs",
        "{elapsed_precise} [{bar:30}] epoch {pos}/{len} {msg}",
    );
    let t1 = Instant::now();
    let prior = train_prior(&config, &set, |p| {
        bar.set_message(format!("loss {:.5} |z|² {:.4}", p.loss, p.code_norm2));
        bar.set_position(p.epoch as u64);
    })?;
    bar.finish();
    let train_s = t1.elapsed().as_secs_f64();
    prior.save(&out)?;
    let bytes = std::fs::read(&out).with_context(|| format!("re-reading {}", out.display()))?;
    let report = prior.report.clone().context("training produced no report")?;
    println!("prior written to {} ({} bytes, FNV-1a-64 {:016x})", out.display(), bytes.len(), pipeline::nn::fnv1a64(&bytes));
    println!(
        "{} parameters, {} codes of {}, {} SDF samples; {} epochs, {} steps",
        report.n_params, config.shapes.count, config.decoder.latent_dim, report.n_samples, report.epochs, report.steps
    );
    println!(
        "loss (clamped L1, unit height) {:.5} → {:.5}; sampling {:.1} s, training {:.1} s on {} threads",
        report.first_loss,
        report.final_loss,
        sample_s,
        train_s,
        rayon::current_num_threads()
    );
    Ok(())
}

#[derive(Serialize, Default, Clone)]
struct Figures {
    objects: usize,
    pred_to_truth_mm: f64,
    truth_to_pred_mm: f64,
    chamfer_mm: f64,
    fscore_2mm: f64,
    fscore_5mm: f64,
    seconds_per_object: f64,
}

impl Figures {
    fn add(&mut self, c: &SurfaceComparison, seconds: f64) {
        self.objects += 1;
        self.pred_to_truth_mm += 1e3 * c.pred_to_truth as f64;
        self.truth_to_pred_mm += 1e3 * c.truth_to_pred as f64;
        self.chamfer_mm += 1e3 * c.chamfer() as f64;
        self.fscore_2mm += c.fscore_at(0.002).unwrap_or(0.0) as f64;
        self.fscore_5mm += c.fscore_at(0.005).unwrap_or(0.0) as f64;
        self.seconds_per_object += seconds;
    }
    fn mean(&self) -> Figures {
        let n = self.objects.max(1) as f64;
        Figures {
            objects: self.objects,
            pred_to_truth_mm: self.pred_to_truth_mm / n,
            truth_to_pred_mm: self.truth_to_pred_mm / n,
            chamfer_mm: self.chamfer_mm / n,
            fscore_2mm: self.fscore_2mm / n,
            fscore_5mm: self.fscore_5mm / n,
            seconds_per_object: self.seconds_per_object / n,
        }
    }
}

/// Figures of the three methods on one split.
/// The `prior eval --json` report.
#[derive(Serialize)]
struct PriorEvalReport {
    /// The prior file evaluated.
    prior: String,
    /// The glass family of the shapes.
    family: String,
    /// How the partial views were made.
    view: PartialViewConfig,
    /// Seed of the shapes and views.
    seed: u64,
    /// Worker threads (the per-object times depend on it).
    threads: usize,
    /// The completion's settings.
    completion: CompletionConfig,
    /// Figures by split (`in-distribution`, `held-out`), then by method (`partial`,
    /// `mean_shape`, `completed`).
    figures: BTreeMap<String, BTreeMap<String, Figures>>,
}

fn eval_split(
    prior: &Prior,
    shapes: &[PriorShape],
    view: &PartialViewConfig,
    cfg: &CompletionConfig,
    seed: u64,
) -> anyhow::Result<[Figures; 3]> {
    let taus = [0.002, 0.005];
    let mut figs: [Figures; 3] = Default::default();
    for (i, shape) in shapes.iter().enumerate() {
        let s = scenes::rng::hash(seed, &[i as u64]);
        let yaw = std::f32::consts::TAU * scenes::rng::uniform(s, &[10]);
        let t = glam::Vec3::new(0.4 * scenes::rng::uniform(s, &[11]) - 0.2, 0.4 * scenes::rng::uniform(s, &[12]) - 0.2, 0.0);
        let obj = synthetic_observation(shape, Pose::from_yaw(yaw, t), view, s)?;
        figs[0].add(&obj.compare(&obj.observation.cloud.points, &taus)?, 0.0);
        let t0 = Instant::now();
        let mean = mean_shape(prior, &obj.observation, &cfg.grid)?;
        let mean_s = t0.elapsed().as_secs_f64();
        figs[1].add(&obj.compare(&mean.cloud.points, &taus)?, mean_s);
        let t1 = Instant::now();
        let done = complete(prior, &obj.observation, cfg)?;
        let done_s = t1.elapsed().as_secs_f64();
        let c = obj.compare(&done.cloud.points, &taus)?;
        eprintln!(
            "  object {i}: completed chamfer {:.2} mm, F@5mm {:.3}, {:.2} s ({} points)",
            1e3 * c.chamfer(),
            c.fscore_at(0.005).unwrap_or(0.0),
            done_s,
            done.cloud.len()
        );
        figs[2].add(&c, done_s);
    }
    Ok(figs.map(|f| f.mean()))
}

fn eval(
    prior_path: &Path,
    count: usize,
    view: &PartialViewConfig,
    seed: u64,
    family: &str,
    json: Option<&Path>,
) -> anyhow::Result<()> {
    // Checked before minutes of completions: a table of zero objects looks like a perfect score.
    if count == 0 {
        bail!("invalid value for `--count`: 0 (must be at least 1 object per split)");
    }
    if let Some(path) = json {
        pipeline::cloud::ply::check_output_file(path)?;
    }
    let prior = Prior::load(prior_path)?;
    let removed = view.removed_fraction;
    let cfg = CompletionConfig::default();
    let shapes_cfg = &prior.config.shapes;
    let splits = [
        ("in-distribution", shapes_cfg.in_distribution_shapes(family, count, seed)?),
        ("held-out", shapes_cfg.held_out_shapes(family, count, seed)?),
    ];
    let mut table = BTreeMap::new();
    println!(
        "{:<16} {:<10} {:>9} {:>9} {:>9} {:>7} {:>7} {:>8}",
        "split", "method", "acc mm", "comp mm", "CD mm", "F@2mm", "F@5mm", "s/obj"
    );
    for (name, shapes) in &splits {
        eprintln!(
            "{name}: {} {family}s, {:.0} % of {} points removed, noise σ {:.1} mm",
            shapes.len(),
            100.0 * removed,
            view.points,
            1e3 * view.noise_std
        );
        let figs = eval_split(&prior, shapes, view, &cfg, scenes::rng::hash(seed, &[name.len() as u64]))?;
        let mut split = BTreeMap::new();
        for (method, f) in ["partial", "mean_shape", "completed"].iter().zip(&figs) {
            println!(
                "{:<16} {:<10} {:>9.2} {:>9.2} {:>9.2} {:>7.3} {:>7.3} {:>8.2}",
                name,
                method,
                f.pred_to_truth_mm,
                f.truth_to_pred_mm,
                f.chamfer_mm,
                f.fscore_2mm,
                f.fscore_5mm,
                f.seconds_per_object
            );
            split.insert(method.to_string(), f.clone());
        }
        table.insert(name.to_string(), split);
    }
    if let Some(path) = json {
        let doc = PriorEvalReport {
            prior: prior_path.display().to_string(),
            family: family.to_string(),
            view: view.clone(),
            seed,
            threads: rayon::current_num_threads(),
            completion: cfg,
            figures: table,
        };
        pipeline::cloud::ply::write_atomic(path, serde_json::to_string_pretty(&doc)?.as_bytes())?;
    }
    Ok(())
}
