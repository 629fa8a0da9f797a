//! `glassgrasp render`: path-trace a scene's camera rigs with full ground truth.
use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};
use renderer::{RenderOptions, RigSelection};
use std::path::PathBuf;

/// Arguments of `glassgrasp render`.
#[derive(clap::Args)]
pub struct Args {
    /// Scene spec: a TOML file, a preset name (`default`, `tiny`), or a `scene.json`.
    #[arg(long)]
    scene: String,
    /// Output folder (scene.json, meshes/, one folder per rig).
    #[arg(long)]
    out: PathBuf,
    /// Render only the first N views of each rig.
    #[arg(long)]
    views: Option<usize>,
    /// Then render only the views `nerf train --holdout-every K` holds out (their clean references).
    #[arg(long)]
    holdout_every: Option<usize>,
    /// Image width, px (intrinsics scaled; height follows the aspect unless given).
    #[arg(long)]
    width: Option<u32>,
    /// Image height, px.
    #[arg(long)]
    height: Option<u32>,
    /// Samples per pixel (default: the scene's render settings).
    #[arg(long)]
    spp: Option<u32>,
    /// Maximum path depth (default: the scene's render settings).
    #[arg(long)]
    max_depth: Option<u32>,
    /// Which rig: `panoramic`, `top_down`, or `all`.
    #[arg(long, default_value = "all")]
    rig: String,
    /// Override the spec's seed.
    #[arg(long)]
    seed: Option<u64>,
    /// Also write linear-light EXR images.
    #[arg(long)]
    exr: bool,
    /// Per-sample radiance clamp (0 = off).
    #[arg(long)]
    clamp: Option<f32>,
    /// Physically exact caustics (glass blocks shadow rays; noisier) instead of the default
    /// Fresnel-attenuated transparent glass shadows.
    #[arg(long)]
    exact_caustics: bool,
}

/// Runs the subcommand.
pub fn run(args: Args) -> anyhow::Result<()> {
    let resolved = if args.scene.ends_with(".json") {
        scenes::ResolvedScene::load(std::path::Path::new(&args.scene))?
    } else {
        let mut spec = scenes::SceneSpec::load(&args.scene)?;
        if let Some(seed) = args.seed {
            spec.seed = seed;
        }
        spec.resolve().with_context(|| format!("resolving scene `{}`", args.scene))?
    };
    let mut opts = RenderOptions::from_settings(&resolved.render, resolved.seed);
    if let Some(s) = args.spp {
        opts.spp = s;
    }
    if let Some(d) = args.max_depth {
        opts.max_depth = d;
    }
    if let Some(c) = args.clamp {
        opts.clamp = c;
    }
    opts.write_linear_exr |= args.exr;
    if args.exact_caustics {
        opts.caustics = renderer::CausticMode::Exact;
    }
    opts.views = args.views;
    opts.holdout_every = args.holdout_every;
    opts.width = args.width;
    opts.height = args.height;
    opts.rigs = if args.rig == "all" { RigSelection::All } else { RigSelection::Named(args.rig.clone()) };
    opts.validate()?;
    let total: usize = renderer::render::planned_rigs(&resolved, &opts)?.iter().map(|r| r.cameras.len()).sum();
    let bar = ProgressBar::new(total as u64);
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} views  {elapsed} (eta {eta})  {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let summary = renderer::render_scene(&resolved, &args.out, &opts, &|v, done, _| {
        bar.set_message(format!("{}/{} {:.2} s", v.rig, v.camera, v.seconds));
        bar.set_position(done as u64);
    })?;
    bar.finish_and_clear();
    let n = summary.views.len().max(1) as f64;
    let rays = summary.rays();
    let threads = rayon::current_num_threads();
    println!(
        "rendered {} views ({} triangles, {} spp, max depth {}) into {}",
        summary.views.len(),
        summary.triangles,
        opts.spp,
        opts.max_depth,
        args.out.display()
    );
    println!(
        "time: {:.1} s total, {:.2} s BVH and scene, {:.3} s per view (tracing {:.3} s per view)",
        summary.total_seconds,
        summary.prepare_seconds,
        summary.total_seconds / n,
        summary.trace_seconds() / n
    );
    println!(
        "rays: {} ({} closest-hit incl. {} camera, {} shadow); {:.2} M rays/s on {threads} threads = {:.2} M rays/s per thread",
        rays.total(),
        rays.closest,
        summary.views.iter().map(|v| v.camera_samples).sum::<u64>(),
        rays.shadow,
        summary.rays_per_second() / 1e6,
        summary.rays_per_second() / 1e6 / threads as f64
    );
    println!("camera samples: {:.3} M/s", summary.samples_per_second() / 1e6);
    Ok(())
}
