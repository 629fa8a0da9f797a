//! Completeness and accuracy of NeRF density clouds on the glass objects of a scene (benchmark
//! side: it joins the pipeline's clouds with the ground truth, which `pipeline` never reads).
//!
//! `cargo run --release -p bench --example nerf_glass_eval -- <scene.json> <tolerance_m> <cloud.ply>...`
//!
//! For each transparent object, the cloud points inside its neighbourhood (its bounding sphere
//! plus 2 cm) are compared with a dense sample of its true surface (world frame, 0.4 mm apart on
//! average, so that approximation's error is far below the tolerance) by
//! `pipeline::cloud::metrics`: accuracy = their precision at the tolerance, completeness = the
//! recall of the surface samples at the tolerance.
use anyhow::{Context, bail};
use pipeline::cloud::metrics::compare_surfaces;
use pipeline::cloud::read_ply;
use std::path::PathBuf;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.len() < 3 {
        bail!("usage: nerf_glass_eval <scene.json> <tolerance_m> <cloud.ply>...");
    }
    let scene = scenes::ResolvedScene::load(&PathBuf::from(&args[0]))?;
    let tol: f32 = args[1].parse().context("tolerance (m)")?;
    println!("{:<28} {:<16} {:>9} {:>13} {:>9}", "cloud", "object", "points", "completeness", "accuracy");
    for ply in &args[2..] {
        let cloud = read_ply(&PathBuf::from(ply))?;
        for obj in scene.objects.iter().filter(|o| o.is_transparent()) {
            let mesh = obj.world_mesh();
            let area = mesh.area() as f32;
            let n_dense = ((area / (0.0004f32 * 0.0004)) as usize).clamp(20_000, 2_000_000);
            let surface: Vec<_> = mesh.sample_surface(n_dense, 7).into_iter().map(|(p, _)| p).collect();
            let (lo, hi) = mesh.bounds().context("empty mesh")?;
            let (centre, radius) = (0.5 * (lo + hi), 0.5 * (hi - lo).length() + 0.02);
            let near: Vec<_> = cloud.points.iter().copied().filter(|p| p.distance(centre) <= radius).collect();
            let (completeness, accuracy) = if near.is_empty() {
                (0.0, f32::NAN)
            } else {
                let c = compare_surfaces(&near, &surface, &[tol])?;
                (c.thresholds[0].recall, c.thresholds[0].precision)
            };
            let name = std::path::Path::new(ply).file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
            println!("{:<28} {:<16} {:>9} {:>13.3} {:>9.3}", name, obj.name, near.len(), completeness, accuracy);
        }
    }
    Ok(())
}
