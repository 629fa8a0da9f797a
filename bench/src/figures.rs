//! The report's images of one scene, written into `<scene>/figures/` from the stage outputs:
//! the render, depth images side by side (true | measured, one colour scale), each method's cloud
//! projected into the first panoramic view, and its executed grasps drawn on that view. Also the
//! SVG plots of the report (success per kind and method, completeness vs σ).
use crate::layout;
use crate::registry::MethodSpec;
use crate::results::Results;
use anyhow::Context;
use glam::{DMat3, DVec3, Vec2, Vec3};
use image::{Rgb, RgbImage};
use scenes::{Camera, ResolvedScene};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// A perceptually ordered colour scale (dark blue → teal → yellow), t in [0, 1].
fn colormap(t: f32) -> Rgb<u8> {
    const STOPS: [[f32; 3]; 5] =
        [[68.0, 1.0, 84.0], [59.0, 82.0, 139.0], [33.0, 145.0, 140.0], [94.0, 201.0, 98.0], [253.0, 231.0, 37.0]];
    let t = t.clamp(0.0, 1.0) * 4.0;
    let i = (t.floor() as usize).min(3);
    let f = t - i as f32;
    let c = |k: usize| (STOPS[i][k] + f * (STOPS[i + 1][k] - STOPS[i][k])) as u8;
    Rgb([c(0), c(1), c(2)])
}

/// Depth images side by side with one colour scale over the valid values of both (black: no
/// return, 0 or non-finite).
fn depth_pair(a: (usize, usize, &[f32]), b: (usize, usize, &[f32])) -> RgbImage {
    let valid = |d: f32| d.is_finite() && d > 0.0;
    let mut values: Vec<f32> = a.2.iter().chain(b.2).copied().filter(|&d| valid(d)).collect();
    values.sort_by(|x, y| x.total_cmp(y));
    let pick = |q: f64| values.get(((values.len().max(1) - 1) as f64 * q) as usize).copied().unwrap_or(1.0);
    let (lo, hi) = (pick(0.02), pick(0.98).max(pick(0.02) + 1e-3));
    let gap = 8;
    let h = a.1.max(b.1);
    let mut img = RgbImage::from_pixel((a.0 + gap + b.0) as u32, h as u32, Rgb([255, 255, 255]));
    for (x0, (w, hh, d)) in [(0usize, a), (a.0 + gap, b)] {
        for y in 0..hh {
            for x in 0..w {
                let v = d[y * w + x];
                let c = if valid(v) { colormap((v - lo) / (hi - lo)) } else { Rgb([0, 0, 0]) };
                img.put_pixel((x0 + x) as u32, y as u32, c);
            }
        }
    }
    img
}

fn read_png(path: &Path) -> anyhow::Result<RgbImage> {
    Ok(image::open(path).with_context(|| format!("reading {}", path.display()))?.to_rgb8())
}

fn save(img: &RgbImage, path: &Path) -> anyhow::Result<()> {
    let mut bytes = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut bytes), image::ImageFormat::Png).context("encoding PNG")?;
    scenes::mesh::write_atomic(path, &bytes)?;
    Ok(())
}

fn dim(img: &RgbImage) -> RgbImage {
    let mut out = img.clone();
    for p in out.pixels_mut() {
        for c in &mut p.0 {
            *c = (*c as f32 * 0.45) as u8;
        }
    }
    out
}

fn dot(img: &mut RgbImage, p: Vec2, c: Rgb<u8>) {
    let (x, y) = (p.x.floor() as i64, p.y.floor() as i64);
    if x >= 0 && y >= 0 && (x as u32) < img.width() && (y as u32) < img.height() {
        img.put_pixel(x as u32, y as u32, c);
    }
}

fn line(img: &mut RgbImage, a: Vec2, b: Vec2, c: Rgb<u8>) {
    let n = ((b - a).abs().max_element().ceil() as usize).clamp(1, 4096);
    for i in 0..=n {
        dot(img, a + (b - a) * (i as f32 / n as f32), c);
    }
}

/// A scene cloud projected into `camera` over the dimmed view, coloured by height above the desk
/// (0 – 15 cm).
fn cloud_overlay(base: &RgbImage, camera: &Camera, points: &[Vec3]) -> RgbImage {
    let mut img = dim(base);
    let sx = img.width() as f32 / camera.width as f32;
    let sy = img.height() as f32 / camera.height as f32;
    for p in points {
        if let Some((px, depth)) = camera.project(*p)
            && depth > 0.0
        {
            dot(&mut img, px * Vec2::new(sx, sy), colormap(p.z / 0.15));
        }
    }
    img
}

/// Gripper outline of a grasp in the graspnetAPI convention (approach x, closing y): palm line,
/// two fingers to the contact depth, and the approach stem, world frame.
fn gripper_segments(rotation: DMat3, t: DVec3, width: f64, depth: f64) -> Vec<(DVec3, DVec3)> {
    let (x, y) = (rotation.x_axis, rotation.y_axis);
    let back = t - 0.02 * x;
    let (l, r) = (0.5 * width * y, -0.5 * width * y);
    vec![(back + l, back + r), (back + l, t + l + depth * x), (back + r, t + r + depth * x), (back, back - 0.04 * x)]
}

fn outcome_colour(outcome: Option<twin::Outcome>) -> Rgb<u8> {
    match outcome {
        Some(twin::Outcome::Success) => Rgb([60, 220, 60]),
        Some(twin::Outcome::Slipped) => Rgb([240, 200, 40]),
        Some(_) => Rgb([235, 60, 50]),
        None => Rgb([180, 180, 180]),
    }
}

/// Writes every figure of one scene into `<dir>/figures/`; missing stage outputs skip their figure.
pub fn scene_figures(dir: &Path, scene: &ResolvedScene, methods: &[MethodSpec]) -> anyhow::Result<()> {
    let figs = dir.join("figures");
    std::fs::create_dir_all(&figs)?;
    let pano = scene.rig("panoramic").and_then(|r| r.cameras.first()).context("the scene has no panoramic camera")?;
    let base = read_png(&dir.join("render/panoramic/images").join(format!("{}.png", pano.name)))?;
    save(&base, &figs.join("render.png"))?;
    if let Some(top) = scene.rig("top_down").and_then(|r| r.cameras.first()) {
        let truth = dir.join("render/top_down/depth").join(format!("{}.exr", top.name));
        let sensor = dir.join("sensor/raw/top_down/structured_light/depth").join(format!("{}.exr", top.name));
        if truth.is_file() && sensor.is_file() {
            let a = renderer::film::read_exr_channel(&truth, "Z")?;
            let b = renderer::film::read_exr_channel(&sensor, "Z")?;
            save(&depth_pair((a.0, a.1, &a.2), (b.0, b.1, &b.2)), &figs.join("depth_sensor.png"))?;
        }
    }
    let eval_dir = dir.join("nerf/train/eval");
    if let Ok(entries) = std::fs::read_dir(&eval_dir) {
        let mut depths: Vec<PathBuf> =
            entries.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.to_string_lossy().ends_with("_depth.exr")).collect();
        depths.sort();
        if let Some(pred) = depths.first() {
            let name = pred.file_name().and_then(|n| n.to_str()).unwrap_or("").trim_end_matches("_depth.exr").to_string();
            let truth = dir.join("render/panoramic/depth").join(format!("{name}.exr"));
            let a = renderer::film::read_exr_channel(&truth, "Z")?;
            let b = renderer::film::read_exr_channel(pred, "Z")?;
            save(&depth_pair((a.0, a.1, &a.2), (b.0, b.1, &b.2)), &figs.join("depth_nerf.png"))?;
        }
    }
    for spec in methods {
        let md = layout::method_dir(&spec.name);
        let cloud = layout::grasp_cloud(dir, &spec.name, spec.source.name(), spec.completion.is_some());
        if let Ok(c) = pipeline::cloud::read_ply(&cloud) {
            save(&cloud_overlay(&base, pano, &c.points), &figs.join(format!("cloud_{md}.png")))?;
        }
        let twin_dir = dir.join(layout::method_stage(&spec.name, "twin"));
        if let Ok(grasps) = pipeline::grasp::io::read_grasps(&twin_dir.join("grasps.npy")) {
            let outcomes: Vec<twin::TrialResult> =
                crate::cmd_twin::OutcomesFile::read(&twin_dir.join("outcomes.json")).map(|f| f.trials).unwrap_or_default();
            let mut img = dim(&base);
            // Draw failures first so the successes stay visible on top.
            let mut order: Vec<usize> = (0..grasps.len()).collect();
            let outcome_of = |i: usize| outcomes.iter().find(|t| t.grasp_index == i).map(|t| t.outcome);
            order.sort_by_key(|&i| outcome_of(i) == Some(twin::Outcome::Success));
            for i in order {
                let g = &grasps[i];
                let c = outcome_colour(outcome_of(i));
                let (rotation, translation) = g.frame_f64();
                for (a, b) in gripper_segments(rotation, translation, g.width as f64, g.depth as f64) {
                    if let (Some((pa, za)), Some((pb, zb))) = (pano.project(a.as_vec3()), pano.project(b.as_vec3()))
                        && za > 0.0
                        && zb > 0.0
                    {
                        line(&mut img, pa, pb, c);
                    }
                }
            }
            save(&img, &figs.join(format!("grasps_{md}.png")))?;
        }
    }
    Ok(())
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

const PALETTE: [&str; 6] = ["#4e79a7", "#f28e2b", "#59a14f", "#e15759", "#76b7b2", "#b07aa1"];

/// Grouped bar chart (SVG) of the twin success rate per object kind (groups) and method (bars).
pub fn success_svg(r: &Results) -> String {
    let methods = r.summary.methods();
    let mut kinds: Vec<String> = r.summary.rows.iter().map(|x| x.kind.clone()).filter(|k| k != "all").collect();
    kinds.sort();
    kinds.dedup();
    kinds.push("all".into());
    let (w, h, left, bottom, top) = (120.0 * kinds.len() as f64 + 80.0, 300.0, 50.0, 60.0, 20.0);
    let plot_h = h - bottom - top;
    let group_w = (w - left - 20.0) / kinds.len() as f64;
    let bar_w = group_w * 0.8 / methods.len().max(1) as f64;
    let mut s =
        format!(r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" font-family="sans-serif" font-size="11">"#);
    for k in 0..=4 {
        let y = top + plot_h * (1.0 - k as f64 / 4.0);
        s += &format!(
            r##"<line x1="{left}" x2="{}" y1="{y}" y2="{y}" stroke="#ddd"/><text x="{}" y="{}" text-anchor="end">{}%</text>"##,
            w - 20.0,
            left - 4.0,
            y + 4.0,
            k * 25
        );
    }
    for (ki, kind) in kinds.iter().enumerate() {
        let gx = left + ki as f64 * group_w + 0.1 * group_w;
        for (mi, m) in methods.iter().enumerate() {
            if let Some(rate) = r.summary.rows.iter().find(|x| x.method == *m && &x.kind == kind).and_then(|x| x.success_rate) {
                let bh = plot_h * rate;
                s += &format!(
                    r#"<rect x="{:.1}" y="{:.1}" width="{:.1}" height="{:.1}" fill="{}"><title>{} {}: {:.1} %</title></rect>"#,
                    gx + mi as f64 * bar_w,
                    top + plot_h - bh,
                    bar_w * 0.92,
                    bh,
                    PALETTE[mi % PALETTE.len()],
                    m,
                    escape(kind),
                    100.0 * rate
                );
            }
        }
        s += &format!(
            r#"<text x="{:.1}" y="{}" text-anchor="middle">{}</text>"#,
            gx + 0.4 * group_w,
            h - bottom + 16.0,
            escape(kind)
        );
    }
    for (mi, m) in methods.iter().enumerate() {
        let x = left + mi as f64 * 95.0;
        s += &format!(
            r#"<rect x="{x}" y="{}" width="10" height="10" fill="{}"/><text x="{}" y="{}">{}</text>"#,
            h - 22.0,
            PALETTE[mi % PALETTE.len()],
            x + 14.0,
            h - 13.0,
            m
        );
    }
    s += "</svg>";
    s
}

/// Line chart (SVG) of the NeRF cloud's glass completeness at 5 mm against σ (log axis), one
/// line per glass kind and extraction, averaged over scenes. None when no scene has a sweep.
pub fn sigma_svg(r: &Results) -> Option<String> {
    let mut curves: BTreeMap<String, BTreeMap<u32, (f64, usize)>> = BTreeMap::new();
    for s in &r.scenes {
        for p in &s.sigma_sweep {
            for (kind, c) in &p.completeness_5mm {
                let line = format!("{kind} ({})", p.extraction.name());
                let e = curves.entry(line).or_default().entry(p.sigma.to_bits()).or_insert((0.0, 0));
                e.0 += c;
                e.1 += 1;
            }
        }
    }
    if curves.is_empty() {
        return None;
    }
    let sigmas: Vec<f32> = {
        let mut v: Vec<f32> = curves.values().flat_map(|c| c.keys().map(|b| f32::from_bits(*b))).collect();
        v.sort_by(|a, b| a.total_cmp(b));
        v.dedup();
        v
    };
    let (lo, hi) = (sigmas[0].max(1e-3).ln(), sigmas[sigmas.len() - 1].max(1e-3).ln());
    let (w, h, left, bottom, top, right) = (520.0, 300.0, 50.0, 60.0, 20.0, 20.0);
    let x_of = |s: f32| left + (w - left - right) * if hi > lo { ((s.max(1e-3).ln() - lo) / (hi - lo)) as f64 } else { 0.5 };
    let y_of = |c: f64| top + (h - top - bottom) * (1.0 - c);
    let mut s =
        format!(r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" font-family="sans-serif" font-size="11">"#);
    for k in 0..=4 {
        let y = y_of(k as f64 / 4.0);
        s += &format!(
            r##"<line x1="{left}" x2="{}" y1="{y}" y2="{y}" stroke="#ddd"/><text x="{}" y="{}" text-anchor="end">{}%</text>"##,
            w - right,
            left - 4.0,
            y + 4.0,
            k * 25
        );
    }
    for sg in &sigmas {
        s += &format!(r#"<text x="{:.1}" y="{}" text-anchor="middle">{sg}</text>"#, x_of(*sg), h - bottom + 16.0);
    }
    s += &format!(
        r#"<text x="{}" y="{}" text-anchor="middle">density threshold σ (1/m, log scale)</text>"#,
        0.5 * (left + w - right),
        h - bottom + 34.0
    );
    for (i, (kind, pts)) in curves.iter().enumerate() {
        let c = PALETTE[i % PALETTE.len()];
        let path: Vec<String> =
            pts.iter().map(|(b, (sum, n))| format!("{:.1},{:.1}", x_of(f32::from_bits(*b)), y_of(sum / *n as f64))).collect();
        s += &format!(r#"<polyline points="{}" fill="none" stroke="{c}" stroke-width="2"/>"#, path.join(" "));
        s += &format!(
            r#"<rect x="{}" y="{}" width="10" height="10" fill="{c}"/><text x="{}" y="{}">{}</text>"#,
            left + i as f64 * 120.0,
            h - 14.0,
            left + i as f64 * 120.0 + 14.0,
            h - 5.0,
            escape(kind)
        );
    }
    s += "</svg>";
    Some(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_projected_grasp_outline_lands_where_the_camera_sees_it() {
        let cam = Camera::look_at("c", 64, 48, 0.8, Vec3::new(0.0, -0.5, 0.3), Vec3::ZERO);
        let segs = gripper_segments(DMat3::IDENTITY, DVec3::ZERO, 0.04, 0.02);
        // The palm line is centred 2 cm behind the grasp centre along the approach axis and spans the width.
        let (a, b) = segs[0];
        assert!(((a + b) * 0.5 - DVec3::new(-0.02, 0.0, 0.0)).length() < 1e-12);
        assert!(((a - b).length() - 0.04).abs() < 1e-12);
        let (centre, _) = cam.project(Vec3::ZERO).unwrap();
        assert!((centre - Vec2::new(32.0, 24.0)).length() < 1.0, "the look-at target projects to the image centre");
    }

    #[test]
    fn depth_pairs_share_one_scale_and_mark_missing_returns_black() {
        let a = vec![1.0f32, 2.0, 0.0, 1.5];
        let b = vec![2.0f32, f32::NAN, 1.0, 1.5];
        let img = depth_pair((2, 2, &a), (2, 2, &b));
        assert_eq!(img.width(), 2 + 8 + 2);
        assert_eq!(*img.get_pixel(0, 1), Rgb([0, 0, 0]), "0 is no return");
        assert_eq!(*img.get_pixel(11, 0), Rgb([0, 0, 0]), "NaN is no return");
        assert_eq!(img.get_pixel(1, 1), img.get_pixel(11, 1), "the same depth gets the same colour on both sides");
    }
}
