//! Writes a scene's procedural environment as an equirectangular (lat-long) linear-RGB EXR, for
//! renderers that only take maps (scripts/mitsuba/compare.py gives it to Mitsuba 3's `envmap`).
//!
//! ```text
//! cargo run --release -p renderer --example sky_exr -- <scene.json | spec.toml | preset> <out.exr> [WIDTH [HEIGHT]]
//! ```
//!
//! The map follows `scenes::Environment::Map` (and so `renderer::envmap`): column i covers the
//! azimuths [2π i / W, 2π (i + 1) / W) from world +x towards +y, row j the polar angles
//! [π j / H, π (j + 1) / H) from +z; each pixel holds `Environment::eval_procedural` at its centre
//! direction. Default size 2048 × 1024.
use glam::Vec3;
use std::f32::consts::{PI, TAU};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [scene, out, rest @ ..] = args.as_slice() else {
        return Err("usage: sky_exr <scene.json | spec.toml | preset> <out.exr> [WIDTH [HEIGHT]]".into());
    };
    let width: usize = rest.first().map_or(Ok(2048), |s| s.parse())?;
    let height: usize = rest.get(1).map_or(Ok(width / 2), |s| s.parse())?;
    if width == 0 || height == 0 {
        return Err("WIDTH and HEIGHT must be ≥ 1".into());
    }
    let resolved = scenes::load_scene(scene, None)?;
    let env = &resolved.environment;
    if env.eval_procedural(Vec3::Z).is_none() {
        return Err(format!("the environment of {scene} is not procedural (it is already a map): {env:?}").into());
    }
    let mut pixels = vec![Vec3::ZERO; width * height];
    for (j, row) in pixels.chunks_mut(width).enumerate() {
        let theta = PI * (j as f32 + 0.5) / height as f32;
        for (i, px) in row.iter_mut().enumerate() {
            let phi = TAU * (i as f32 + 0.5) / width as f32;
            let d = Vec3::new(theta.sin() * phi.cos(), theta.sin() * phi.sin(), theta.cos());
            *px = env.eval_procedural(d).unwrap_or(Vec3::ZERO);
        }
    }
    renderer::film::write_rgb_exr(std::path::Path::new(out), width as u32, height as u32, &pixels)?;
    println!("wrote {out} ({width} × {height}, lat-long, azimuth from +x towards +y, row 0 at +z)");
    Ok(())
}
