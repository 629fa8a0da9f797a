//! `glassgrasp render`: path-trace a scene's camera rigs with full ground truth.
use anyhow::{Context, bail};
use renderer::{RenderOptions, RigSelection};
use scenes::{ResolvedScene, Rig};
use std::path::{Path, PathBuf};

/// Arguments of `glassgrasp render`.
#[derive(clap::Args, Debug, Clone, PartialEq)]
pub struct Args {
    /// Scene spec: a TOML file, a preset name (`default`, `tiny`), or a `scene.json`.
    #[arg(long)]
    pub scene: String,
    /// Output folder (scene.json, meshes/, one folder per rig). It must be new or empty, or hold a
    /// render of the same scene without the rigs rendered now (they are added), unless `--force`.
    #[arg(long)]
    pub out: PathBuf,
    /// Replace the contents of a non-empty `--out`: the render is written into a fresh folder
    /// beside it that takes its place once complete, so a failed render leaves it as it was.
    #[arg(long)]
    pub force: bool,
    /// Render only the first N views of each rig.
    #[arg(long)]
    pub views: Option<usize>,
    /// Then render only the views `nerf train --holdout-every K` holds out (their clean references).
    #[arg(long)]
    pub holdout_every: Option<usize>,
    /// Image width, px (intrinsics scaled; height follows the aspect unless given).
    #[arg(long)]
    pub width: Option<u32>,
    /// Image height, px.
    #[arg(long)]
    pub height: Option<u32>,
    /// Samples per pixel (default: the scene's render settings).
    #[arg(long)]
    pub spp: Option<u32>,
    /// Maximum path depth (default: the scene's render settings).
    #[arg(long)]
    pub max_depth: Option<u32>,
    /// Which rig: `panoramic`, `top_down`, or `all`.
    #[arg(long, default_value = "all")]
    pub rig: String,
    /// Seed: for a spec or preset, the scene's seed (layout and path tracing); for a
    /// `scene.json`, only the path tracer's random numbers (the layout and the recorded seed stay).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Also write linear-light EXR images.
    #[arg(long)]
    pub exr: bool,
    /// Per-sample radiance clamp (0 = off).
    #[arg(long)]
    pub clamp: Option<f32>,
    /// Physically exact caustics (glass blocks shadow rays; noisier) instead of the default
    /// Fresnel-attenuated transparent glass shadows.
    #[arg(long)]
    pub exact_caustics: bool,
}

/// Runs the subcommand.
pub fn run(args: Args) -> anyhow::Result<()> {
    // A scene.json keeps its layout and recorded seed; `--seed` then draws other samples only
    // (the clean references of held-out views must not share the training images' samples).
    let json = args.scene.ends_with(".json");
    let resolved = scenes::load_scene(&args.scene, if json { None } else { args.seed })?;
    let sampler_seed = if json { args.seed.unwrap_or(resolved.seed) } else { resolved.seed };
    let mut opts = RenderOptions::from_settings(&resolved.render, sampler_seed);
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
    let rigs = renderer::render::planned_rigs(&resolved, &opts)?;
    renderer::render::check_memory(&rigs)?;
    let added_to = (!args.force).then(|| existing_render_without(&args.out, &resolved, &rigs)).flatten();
    let total: usize = rigs.iter().map(|r| r.cameras.len()).sum();
    let bar = crate::progress::Progress::new(
        "render",
        total as u64,
        "views",
        "{bar:40} {pos}/{len} views  {elapsed} (eta {eta})  {msg}",
    );
    let adding = added_to.is_some();
    let scene = added_to.unwrap_or(resolved);
    let summary = write_out_folder(&args.out, args.force, adding, |dir| {
        Ok(renderer::render_scene(&scene, dir, &opts, &|v, done, _| {
            bar.set_message(format!("{}/{} {:.2} s", v.rig, v.camera, v.seconds));
            bar.set_position(done as u64);
        })?)
    })?;
    bar.finish();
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

/// When `out` holds a render of `scene` (its `scene.json` has the same name, seed, desk,
/// objects, lights and environment) without any of `rigs`, that scene with `rigs` taken from
/// `scene`, so the rigs rendered before keep their cameras as rendered; otherwise `None`.
fn existing_render_without(out: &Path, scene: &ResolvedScene, rigs: &[Rig]) -> Option<ResolvedScene> {
    if rigs.iter().any(|r| out.join(&r.name).exists()) {
        return None;
    }
    let mut before = ResolvedScene::load(&out.join("scene.json")).ok()?;
    let same = (&before.name, before.seed, &before.desk, &before.objects, &before.lights, &before.environment)
        == (&scene.name, scene.seed, &scene.desk, &scene.objects, &scene.lights, &scene.environment);
    if !same {
        return None;
    }
    for rig in rigs.iter().filter_map(|r| scene.rig(&r.name)) {
        match before.rigs.iter_mut().find(|b| b.name == rig.name) {
            Some(slot) => *slot = rig.clone(),
            None => before.rigs.push(rig.clone()),
        }
    }
    Some(before)
}

/// Whether `dir` is missing or an empty folder (a file there is an error).
fn is_empty_folder(dir: &Path) -> anyhow::Result<bool> {
    match std::fs::read_dir(dir) {
        Ok(mut entries) => Ok(entries.next().is_none()),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(true),
        Err(e) if dir.exists() && !dir.is_dir() => bail!("--out {} is a file, not a folder ({e})", dir.display()),
        Err(e) => Err(e).with_context(|| format!("reading --out {}", dir.display())),
    }
}

/// Writes a command's output folder `out` with `write`: straight into it when it is missing or
/// empty (or `add` says the command only adds to it); with `force`, into a fresh sibling folder
/// that replaces `out` once everything is written, so stale files never sit beside new ones and
/// a failed run leaves `out` as it was; otherwise a non-empty `out` is an error.
pub fn write_out_folder<T>(
    out: &Path,
    force: bool,
    add: bool,
    write: impl FnOnce(&Path) -> anyhow::Result<T>,
) -> anyhow::Result<T> {
    if add || is_empty_folder(out)? {
        return write(out);
    }
    if !force {
        bail!("--out {} is not empty: give --force to replace its contents, or choose a new or empty folder", out.display());
    }
    let name = out.file_name().with_context(|| format!("--out {} has no folder name", out.display()))?.to_string_lossy();
    let parent = out.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let staging = parent.join(format!(".{name}.new-{}", std::process::id()));
    let old = parent.join(format!(".{name}.old-{}", std::process::id()));
    for p in [&staging, &old] {
        if p.exists() {
            std::fs::remove_dir_all(p).with_context(|| format!("removing the leftover {}", p.display()))?;
        }
    }
    let result = match write(&staging) {
        Ok(r) => r,
        Err(e) => {
            std::fs::remove_dir_all(&staging).ok();
            return Err(e);
        }
    };
    std::fs::rename(out, &old).with_context(|| format!("moving the old {} aside", out.display()))?;
    if let Err(e) = std::fs::rename(&staging, out) {
        std::fs::rename(&old, out).ok();
        return Err(e).with_context(|| format!("moving {} to {}", staging.display(), out.display()));
    }
    std::fs::remove_dir_all(&old).with_context(|| format!("removing the old contents {}", old.display()))?;
    Ok(result)
}

/// Every option at its command-line default, the scene and output empty (the stage sets them).
impl Default for Args {
    fn default() -> Self {
        Args {
            scene: String::new(),
            out: PathBuf::new(),
            force: false,
            views: None,
            holdout_every: None,
            width: None,
            height: None,
            spp: None,
            max_depth: None,
            rig: "all".into(),
            seed: None,
            exr: false,
            clamp: None,
            exact_caustics: false,
        }
    }
}

impl crate::argv::ToArgv for Args {
    fn to_argv(&self) -> Vec<String> {
        let Args {
            scene,
            out,
            force,
            views,
            holdout_every,
            width,
            height,
            spp,
            max_depth,
            rig,
            seed,
            exr,
            clamp,
            exact_caustics,
        } = self;
        crate::argv::Argv::new(&["render"])
            .value("--scene", scene)
            .path("--out", out)
            .flag("--force", *force)
            .some("--views", *views)
            .some("--holdout-every", *holdout_every)
            .some("--width", *width)
            .some("--height", *height)
            .some("--spp", *spp)
            .some("--max-depth", *max_depth)
            .value("--rig", rig)
            .some("--seed", *seed)
            .flag("--exr", *exr)
            .some("--clamp", *clamp)
            .flag("--exact-caustics", *exact_caustics)
            .done()
    }
}
