//! Bakes a scene's desk-top albedo (`scenes::Texture::eval` on the top face) into a linear-RGB
//! EXR, for renderers that only take bitmaps (scripts/mitsuba/compare.py gives it to Mitsuba 3's
//! `bitmap` texture on the desk top).
//!
//! ```text
//! cargo run --release -p renderer --example desk_texture_exr -- <scene.json | spec.toml | preset> <out.exr> [TEXEL_MM [SUPERSAMPLE]]
//! ```
//!
//! The map covers the whole desk top, x ∈ [−size_x / 2, size_x / 2], y ∈ [−size_y / 2, size_y / 2]
//! (the desk is centred on the origin), with W = round(size_x / texel) columns and
//! H = round(size_y / texel) rows: column i covers x ∈ [−size_x / 2 + i dx, … + (i + 1) dx),
//! row j covers y ∈ [size_y / 2 − (j + 1) dy, size_y / 2 − j dy) (row 0 at +y, as a map seen from
//! above with +y up), dx = size_x / W, dy = size_y / H; each pixel holds the mean albedo over
//! its area (the mean of SUPERSAMPLE × SUPERSAMPLE points at the centres of a regular grid of
//! sub-cells; 1 = the albedo at the texel centre), at z = −`renderer::scene::DESK_CONTACT_GAP`
//! where the renderer draws the top. Texel means rather than point values, because the wood's
//! growth rings end in steps: a bilinear lookup of point values misses a step's position by up to
//! half a texel, while area means keep the mean over any larger area (a pixel's footprint).
//! Defaults: texel 0.25 mm, SUPERSAMPLE 2.
//!
//! Beside the map it writes `<out.exr>.json`: the grid (size, W, H, z) and the mean albedo of the
//! map, plus 256 probe points spread over the desk top with their exact albedo and the exact mean
//! over the 2 × 2 mm square around them (32 × 32 sub-cell centres), so that a reader can check its
//! lookup (orientation and interpolation) against the texture itself.
use glam::Vec3;
use rayon::prelude::*;
use renderer::scene::DESK_CONTACT_GAP;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [scene, out, rest @ ..] = args.as_slice() else {
        return Err("usage: desk_texture_exr <scene.json | spec.toml | preset> <out.exr> [TEXEL_MM [SUPERSAMPLE]]".into());
    };
    let texel_mm: f32 = rest.first().map_or(Ok(0.25), |s| s.parse())?;
    if !(texel_mm > 0.0 && texel_mm <= 100.0) {
        return Err(format!("TEXEL_MM must be within (0, 100], got {texel_mm}").into());
    }
    let ss: usize = rest.get(1).map_or(Ok(2), |s| s.parse())?;
    if !(1..=16).contains(&ss) {
        return Err(format!("SUPERSAMPLE must be within [1, 16], got {ss}").into());
    }
    let resolved = scenes::load_scene(scene, None)?;
    let desk = &resolved.desk;
    let [sx, sy] = desk.size;
    let texel = texel_mm * 1e-3;
    let width = ((sx / texel).round() as usize).max(1);
    let height = ((sy / texel).round() as usize).max(1);
    let (dx, dy) = (sx / width as f32, sy / height as f32);
    let z = -DESK_CONTACT_GAP;
    // Mean of the texture over the rectangle `wx` × `wy` centred on (x, y), n × n sub-cell centres.
    let rect_mean = |x: f32, y: f32, wx: f32, wy: f32, n: usize| {
        let mut sum = Vec3::ZERO;
        for b in 0..n {
            for a in 0..n {
                let (u, v) = ((a as f32 + 0.5) / n as f32 - 0.5, (b as f32 + 0.5) / n as f32 - 0.5);
                sum += desk.texture.eval(Vec3::new(x + u * wx, y + v * wy, z));
            }
        }
        sum / (n * n) as f32
    };
    let mut pixels = vec![Vec3::ZERO; width * height];
    pixels.par_chunks_mut(width).enumerate().for_each(|(j, row)| {
        let y = 0.5 * sy - (j as f32 + 0.5) * dy;
        for (i, px) in row.iter_mut().enumerate() {
            let x = -0.5 * sx + (i as f32 + 0.5) * dx;
            *px = rect_mean(x, y, dx, dy, ss);
        }
    });
    let mean = pixels.iter().fold(glam::DVec3::ZERO, |s, p| s + p.as_dvec3()) / pixels.len() as f64;

    // Probe points: a deterministic low-discrepancy (R2) sequence over the top, away from the
    // outermost half texel (where a bilinear lookup clamps).
    let probes: Vec<serde_json::Value> = (0..256)
        .map(|k| {
            let (a1, a2) = (0.754_877_7_f64, 0.569_840_3_f64);
            let (u, v) = ((0.5 + a1 * k as f64).fract(), (0.5 + a2 * k as f64).fract());
            let x = (-0.5 * sx + dx) as f64 + u * (sx - 2.0 * dx) as f64;
            let y = (-0.5 * sy + dy) as f64 + v * (sy - 2.0 * dy) as f64;
            let c = desk.texture.eval(Vec3::new(x as f32, y as f32, z));
            let m = rect_mean(x as f32, y as f32, 2e-3, 2e-3, 32);
            serde_json::json!({ "xy": [x as f32, y as f32], "albedo": [c.x, c.y, c.z], "mean_2mm": [m.x, m.y, m.z] })
        })
        .collect();
    let meta = serde_json::json!({
        "size": [sx, sy],
        "width": width,
        "height": height,
        "texel": [dx, dy],
        "z": z,
        "rows": "row 0 at +y; column 0 at -x; texel centres",
        "supersample": ss,
        "texture": desk.texture,
        "mean": [mean.x, mean.y, mean.z],
        "probes": probes,
    });

    renderer::film::write_rgb_exr(std::path::Path::new(out), width as u32, height as u32, &pixels)?;
    std::fs::write(format!("{out}.json"), serde_json::to_string_pretty(&meta)?)?;
    println!(
        "wrote {out} ({width} × {height}, texel {:.3} × {:.3} mm, means of {ss} × {ss} points, desk top of {sx} × {sy} m, row 0 at +y) and {out}.json",
        dx * 1e3,
        dy * 1e3
    );
    Ok(())
}
