//! `glassgrasp scene`: resolve a spec and export the ground truth.
use std::path::PathBuf;

/// Arguments of `glassgrasp scene`.
#[derive(clap::Args)]
pub struct Args {
    /// Scene: a spec TOML file, a preset name (`default`, `tiny`) or a `scene.json` (checked and written again).
    #[arg(long)]
    scene: String,
    /// Output folder (scene.json, meshes/); it must be new or empty unless `--force`.
    #[arg(long)]
    out: PathBuf,
    /// Replace the contents of a non-empty `--out` (written beside it first, then swapped in).
    #[arg(long)]
    force: bool,
    /// Override the spec's seed.
    #[arg(long)]
    seed: Option<u64>,
}

/// Runs the subcommand.
pub fn run(args: Args) -> anyhow::Result<()> {
    let scene = scenes::load_scene(&args.scene, args.seed)?;
    crate::cmd_render::write_out_folder(&args.out, args.force, false, |dir| Ok(scene.export(dir)?))?;
    for o in &scene.objects {
        let t = o.world_from_object.translation;
        println!("{:>3} {:<18} at ({:+.3}, {:+.3}) m, height {:.3} m", o.id, o.name, t.x, t.y, o.shape.height());
    }
    println!("wrote {}", args.out.join("scene.json").display());
    Ok(())
}
