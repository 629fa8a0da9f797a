//! Figures of the CPU NeRF on the analytic test scene (two solids over a checkered plane, ray-cast
//! here, not path-traced): trained samples per second, the share of time in encoding, MLP and
//! marching, and held-out PSNR after given training times.
//!
//! `cargo run --release -p pipeline --example nerf_analytic -- [out_dir] [views] [width] [height] [seconds,...]`
//! (defaults `/tmp/nerf-analytic 24 160 120 30,60,120`); uses `NerfConfig::default()`.
use glam::{Vec2, Vec3};
use pipeline::nerf::{Dataset, LoadOptions, NerfConfig, Ray, Trainer, psnr, render_view_bg};
use scenes::frame::TransformsJson;
use scenes::{Camera, Rig};
use std::path::{Path, PathBuf};

const BOX_MIN: Vec3 = Vec3::new(-0.3, -0.25, 0.0);
const BOX_MAX: Vec3 = Vec3::new(-0.1, -0.05, 0.2);
const SPHERE_C: Vec3 = Vec3::new(0.2, 0.15, 0.12);
const SPHERE_R: f32 = 0.12;
const SKY: Vec3 = Vec3::new(0.55, 0.65, 0.85);
const BOUND: [Vec3; 2] = [Vec3::new(-1.0, -1.0, -0.05), Vec3::new(1.0, 1.0, 0.35)];

/// First surface hit along a ray: (t, colour, inside the bound). Lambert-like shading that does
/// not depend on the view, so a NeRF can reproduce it.
fn trace(o: Vec3, d: Vec3) -> Option<(f32, Vec3)> {
    let light = Vec3::new(0.3, -0.4, 0.85).normalize();
    let mut best: Option<(f32, Vec3, Vec3)> = None; // t, albedo, normal
    let mut consider = |t: f32, albedo: Vec3, n: Vec3| {
        if t > 1e-4 && best.is_none_or(|b| t < b.0) {
            best = Some((t, albedo, n));
        }
    };
    // Plane z = 0 over the bound's footprint, checkered in 0.25 m squares.
    if d.z < 0.0 {
        let t = -o.z / d.z;
        let p = o + t * d;
        if p.x.abs() <= 1.0 && p.y.abs() <= 1.0 {
            let check = ((p.x / 0.25).floor() as i32 + (p.y / 0.25).floor() as i32).rem_euclid(2) == 0;
            consider(t, if check { Vec3::new(0.85, 0.82, 0.75) } else { Vec3::new(0.2, 0.25, 0.45) }, Vec3::Z);
        }
    }
    // Box.
    let inv = d.recip();
    let (t0, t1) = ((BOX_MIN - o) * inv, (BOX_MAX - o) * inv);
    let (near, far) = (t0.min(t1).max_element(), t0.max(t1).min_element());
    if far > near && near > 0.0 {
        let p = o + near * d;
        let c = 0.5 * (BOX_MIN + BOX_MAX);
        let q = (p - c) / (0.5 * (BOX_MAX - BOX_MIN));
        let a = q.abs();
        let n = if a.x >= a.y && a.x >= a.z {
            Vec3::X * q.x.signum()
        } else if a.y >= a.z {
            Vec3::Y * q.y.signum()
        } else {
            Vec3::Z * q.z.signum()
        };
        consider(near, Vec3::new(0.85, 0.2, 0.15), n);
    }
    // Sphere.
    let oc = o - SPHERE_C;
    let b = oc.dot(d);
    let disc = b * b - (oc.length_squared() - SPHERE_R * SPHERE_R);
    if disc > 0.0 {
        let t = -b - disc.sqrt();
        consider(t, Vec3::new(0.2, 0.75, 0.3), (o + t * d - SPHERE_C) / SPHERE_R);
    }
    best.map(|(t, albedo, n)| (t, albedo * (0.35 + 0.65 * n.dot(light).max(0.0))))
}

fn cameras(n: usize, w: u32, h: u32) -> Vec<Camera> {
    let target = Vec3::new(0.0, 0.0, 0.05);
    scenes::camera::orbit_positions(n, 1.3, 50f32.to_radians(), 75f32.to_radians(), target, 0.3)
        .into_iter()
        .enumerate()
        .map(|(i, eye)| Camera::look_at(format!("view_{i:03}"), w, h, 35f32.to_radians(), eye, target))
        .collect()
}

/// Writes the analytic scene's views (2×2 supersampled) and `transforms.json` into `dir`.
fn write_scene(dir: &Path, n: usize, w: u32, h: u32) -> (PathBuf, Vec<Camera>) {
    let cams = cameras(n, w, h);
    std::fs::create_dir_all(dir.join("images")).expect("write scene");
    for cam in &cams {
        let mut bytes = Vec::with_capacity((w * h * 3) as usize);
        for j in 0..h {
            for i in 0..w {
                let mut c = Vec3::ZERO;
                for s in 0..4 {
                    let px = Vec2::new(i as f32 + 0.25 + 0.5 * (s % 2) as f32, j as f32 + 0.25 + 0.5 * (s / 2) as f32);
                    let ray = Ray::through_pixel(cam, px);
                    c += trace(ray.origin, ray.dir).map_or(SKY, |(_, col)| col);
                }
                bytes.extend((c / 4.0).to_array().map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8));
            }
        }
        image::RgbImage::from_raw(w, h, bytes)
            .expect("write scene")
            .save(dir.join(format!("images/{}.png", cam.name)))
            .expect("write scene");
    }
    let rig = Rig { name: "test".into(), cameras: cams.clone() };
    let mut tj = TransformsJson::from_rig(&rig, BOUND);
    for f in &mut tj.frames {
        f.depth_file_path = None;
        f.mask_path = None;
    }
    let path = dir.join("transforms.json");
    tj.write(&path).expect("write scene");
    (path, cams)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let dir = PathBuf::from(args.first().map(String::as_str).unwrap_or("/tmp/nerf-analytic"));
    let num = |i: usize, d: u32| args.get(i).and_then(|s| s.parse().ok()).unwrap_or(d);
    let (n, w, h) = (num(1, 24) as usize, num(2, 160), num(3, 120));
    let marks: Vec<f64> = args.get(4).map_or(vec![30.0, 60.0, 120.0], |s| s.split(',').filter_map(|x| x.parse().ok()).collect());
    let (path, _) = write_scene(&dir, n, w, h);
    let data = Dataset::load(&path, LoadOptions::default())?;
    let (train, held) = data.split(8);
    let mut t = Trainer::new(NerfConfig::default(), &data, train)?;
    println!(
        "{} training views, held out {:?}, {}x{} px, {} threads",
        t.train_views.len(),
        held,
        w,
        h,
        rayon::current_num_threads()
    );
    let (mut secs, mut samples, mut sh) = (0.0f64, 0u64, [0.0f64; 4]);
    for &mark in &marks {
        while secs < mark {
            let s = t.step(&data)?;
            secs += s.seconds;
            samples += s.samples as u64;
            sh[0] += s.t_encoding;
            sh[1] += s.t_mlp;
            sh[2] += s.t_march;
            sh[3] += s.t_composite + s.t_adam + s.t_grid;
        }
        let p: Vec<f32> = held
            .iter()
            .map(|&v| {
                let truth: Vec<[f32; 3]> = data.views[v].rgba.iter().map(|p| [p[0], p[1], p[2]]).collect();
                psnr(&render_view_bg(&t.model, &t.grid, &data.views[v].camera, None).rgb, &truth)
            })
            .collect();
        let mean = p.iter().sum::<f32>() / p.len().max(1) as f32;
        println!(
            "{:6.0} s, step {:5}: {:.0} k samples/s (encoding {:.0} %, MLP {:.0} %, marching {:.0} %, other {:.0} %), occupancy {:.3}, held-out PSNR {:.2} dB {:?}",
            secs,
            t.step,
            samples as f64 / secs / 1e3,
            100.0 * sh[0] / secs,
            100.0 * sh[1] / secs,
            100.0 * sh[2] / secs,
            100.0 * sh[3] / secs,
            t.grid.occupancy(),
            mean,
            p
        );
    }
    Ok(())
}
