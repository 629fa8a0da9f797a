//! `glassgrasp nerf`: train the NeRF (on the CPU, or on a GPU through the wgpu backend) on a
//! `transforms.json`, evaluate held-out views, and extract the density point cloud.
use anyhow::{Context, bail};
use pipeline::nerf::{
    self, Backend, Dataset, DensityCloudConfig, LoadOptions, RadianceField, Trainer, TrainingBackend, checkpoint,
};
use std::path::{Path, PathBuf};
use std::time::Instant;

mod train;
pub use train::{ReferenceScore, TrainArgs, TrainReport, train};
use train::{load_reference, score_held_out};

/// Arguments of `glassgrasp nerf`.
#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    command: Sub,
}

#[derive(clap::Subcommand)]
enum Sub {
    /// Train on a transforms.json; writes <out>/model.ggnerf, <out>/train.json and held-out renders.
    Train(train::TrainArgs),
    /// Render and score the held-out views of a data set with a trained model.
    Eval(EvalArgs),
    /// The point cloud of a trained model (σ on a grid, or per-ray first crossings) as a binary PLY with colours.
    Cloud(CloudArgs),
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

#[derive(clap::Args, Debug, Clone, PartialEq)]
pub struct CloudArgs {
    /// Checkpoint written by `nerf train`.
    #[arg(long)]
    pub model: PathBuf,
    /// Where the model is queried: `auto`, `cpu` or `wgpu` (as for `nerf train`).
    #[arg(long, default_value = "auto")]
    pub backend: Backend,
    /// Density threshold σ, 1/m; several, comma-separated (`3,10,30`), make one cloud each from
    /// one query of the grid.
    #[arg(long, value_delimiter = ',', required = true)]
    pub sigma: Vec<f32>,
    /// Output PLY (binary little-endian, with colours); with several σ it must contain
    /// `{sigma}`, replaced by each threshold (`clouds/sigma_{sigma}.ply`).
    #[arg(long)]
    pub out: String,
    /// Grid cells along the longest axis of the bound.
    #[arg(long, default_value_t = 256)]
    pub resolution: usize,
    /// `grid`: keep only points in front of some training camera's first high-weight sample.
    #[arg(long)]
    pub visible: bool,
    /// Weight of a "high-weight" sample for --visible.
    #[arg(long, default_value_t = 0.5)]
    pub first_hit_weight: f32,
    /// How the cloud is taken: `grid` (σ above the threshold on a regular grid) or `rays`
    /// (Dex-NeRF: each training ray's first sample above σ, kept where other views agree).
    #[arg(long, value_enum, default_value_t = CloudExtraction::Grid)]
    pub extraction: CloudExtraction,
    /// `rays`: the training views are cast at 1/this of their resolution.
    #[arg(long, default_value_t = 2)]
    pub ray_downscale: u32,
    /// `rays`: views (its own included) that must see a surface at a point.
    #[arg(long, default_value_t = 2)]
    pub min_views: usize,
    /// `rays`: depth agreement of the multi-view test, m.
    #[arg(long, default_value_t = 0.005)]
    pub tolerance: f32,
    /// `rays`: drop a point when more than this share of the views that judge it see through it (1: off).
    #[arg(long, default_value_t = 1.0)]
    pub max_see_through: f32,
    /// `rays`: keep a point only when at least this share of the training views frame it (0: off).
    #[arg(long, default_value_t = nerf::RayCloudConfig::default().min_view_share)]
    pub min_view_share: f32,
}

/// How the NeRF's point cloud is taken (`glassgrasp nerf cloud --extraction`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Default, serde::Serialize, serde::Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum CloudExtraction {
    /// σ above the threshold on a regular grid over the scene bound, in front of some training
    /// camera's first high-weight sample.
    #[default]
    Grid,
    /// Dex-NeRF: each training ray's first sample above σ (half resolution), kept where a second
    /// view sees a surface within 5 mm.
    Rays,
}

impl CloudExtraction {
    /// The value of `nerf cloud --extraction`.
    pub fn name(self) -> &'static str {
        match self {
            CloudExtraction::Grid => "grid",
            CloudExtraction::Rays => "rays",
        }
    }
}

/// Runs the subcommand.
pub fn run(args: Args) -> anyhow::Result<()> {
    match args.command {
        Sub::Train(a) => train::train(a),
        Sub::Eval(a) => eval(a),
        Sub::Cloud(a) => cloud(a),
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

/// `nerf cloud`: extracts the density point cloud of a trained model.
pub fn cloud(a: CloudArgs) -> anyhow::Result<()> {
    if a.sigma.len() > 1 && !a.out.contains("{sigma}") {
        anyhow::bail!("--out `{}`: with {} thresholds it must contain `{{sigma}}`", a.out, a.sigma.len());
    }
    for sigma in &a.sigma {
        pipeline::cloud::ply::check_output_file(Path::new(&a.out.replace("{sigma}", &sigma.to_string())))?;
    }
    let trainer = checkpoint::load(&a.model)?;
    let field = open_field(a.backend, &trainer.model)?;
    if a.extraction == CloudExtraction::Rays {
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

/// Every option at its command-line default, the model, thresholds and output empty (the stage
/// sets them).
impl Default for CloudArgs {
    fn default() -> Self {
        CloudArgs {
            model: PathBuf::new(),
            backend: Backend::Auto,
            sigma: Vec::new(),
            out: String::new(),
            resolution: 256,
            visible: false,
            first_hit_weight: 0.5,
            extraction: CloudExtraction::Grid,
            ray_downscale: 2,
            min_views: 2,
            tolerance: 0.005,
            max_see_through: 1.0,
            min_view_share: nerf::RayCloudConfig::default().min_view_share,
        }
    }
}

impl crate::argv::ToArgv for CloudArgs {
    fn to_argv(&self) -> Vec<String> {
        let CloudArgs {
            model,
            backend,
            sigma,
            out,
            resolution,
            visible,
            first_hit_weight,
            extraction,
            ray_downscale,
            min_views,
            tolerance,
            max_see_through,
            min_view_share,
        } = self;
        crate::argv::Argv::new(&["nerf", "cloud"])
            .path("--model", model)
            .value("--backend", backend.name())
            .list("--sigma", sigma)
            .value("--out", out)
            .value("--resolution", resolution)
            .flag("--visible", *visible)
            .value("--first-hit-weight", first_hit_weight)
            .choice("--extraction", extraction)
            .value("--ray-downscale", ray_downscale)
            .value("--min-views", min_views)
            .value("--tolerance", tolerance)
            .value("--max-see-through", max_see_through)
            .value("--min-view-share", min_view_share)
            .done()
    }
}
