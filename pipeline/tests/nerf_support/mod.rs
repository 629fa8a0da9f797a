//! The small analytic scene of the NeRF tests (two coloured solids over a checkered plane),
//! ray-cast into PNGs and a `transforms.json`, so that NeRF tests do not depend on the renderer;
//! shared by `pipeline/tests/nerf.rs` and the wgpu backend's tests (`gpu/tests`).
#![allow(dead_code)]
use glam::{Vec2, Vec3};
use pipeline::nerf::{BackgroundMode, NerfConfig, OccupancyConfig, Ray};
use pipeline::nn::{AdamConfig, HashEncodingConfig};
use scenes::frame::TransformsJson;
use scenes::{Camera, Rig};
use std::path::{Path, PathBuf};

pub const BOX_MIN: Vec3 = Vec3::new(-0.3, -0.25, 0.0);
pub const BOX_MAX: Vec3 = Vec3::new(-0.1, -0.05, 0.2);
pub const SPHERE_C: Vec3 = Vec3::new(0.2, 0.15, 0.12);
pub const SPHERE_R: f32 = 0.12;
pub const SKY: Vec3 = Vec3::new(0.55, 0.65, 0.85);
pub const BOUND: [Vec3; 2] = [Vec3::new(-1.0, -1.0, -0.05), Vec3::new(1.0, 1.0, 0.35)];

/// First surface hit along a ray: (t, colour, inside the bound). Lambert-like shading that does
/// not depend on the view, so a NeRF can reproduce it.
pub fn trace(o: Vec3, d: Vec3) -> Option<(f32, Vec3)> {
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

pub fn cameras(n: usize, w: u32, h: u32) -> Vec<Camera> {
    let target = Vec3::new(0.0, 0.0, 0.05);
    scenes::camera::orbit_positions(n, 1.3, 50f32.to_radians(), 75f32.to_radians(), target, 0.3)
        .into_iter()
        .enumerate()
        .map(|(i, eye)| Camera::look_at(format!("view_{i:03}"), w, h, 35f32.to_radians(), eye, target))
        .collect()
}

/// Writes the analytic scene's views (2×2 supersampled) and `transforms.json` into `dir`.
pub fn write_scene(dir: &Path, n: usize, w: u32, h: u32) -> (PathBuf, Vec<Camera>) {
    let cams = cameras(n, w, h);
    std::fs::create_dir_all(dir.join("images")).unwrap();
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
        image::RgbImage::from_raw(w, h, bytes).unwrap().save(dir.join(format!("images/{}.png", cam.name))).unwrap();
    }
    let rig = Rig { name: "test".into(), cameras: cams.clone() };
    let mut tj = TransformsJson::from_rig(&rig, BOUND);
    for f in &mut tj.frames {
        f.depth_file_path = None;
        f.mask_path = None;
    }
    let path = dir.join("transforms.json");
    tj.write(&path).unwrap();
    (path, cams)
}

pub fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("gg-nerf-{name}-{}", std::process::id()));
    std::fs::remove_dir_all(&d).ok();
    d
}

/// A model sized to train in seconds.
pub fn small_config(seed: u64) -> NerfConfig {
    NerfConfig {
        encoding: HashEncodingConfig { levels: 8, log2_table_size: 14, features: 2, n_min: 8, n_max: 256 },
        density_hidden: 32,
        color_hidden: 32,
        // A short history (decay 0.8 every 8 steps) suits a run of a few hundred steps.
        // The thin fog a model keeps in free space after only a few hundred steps has σ·Δt ≈ 0.02
        // per step, so the emptiness threshold is raised from instant-ngp's 0.01 to 0.05.
        occupancy: OccupancyConfig {
            resolution: 32,
            warmup_steps: 64,
            update_interval: 8,
            decay: 0.8,
            min_optical_thickness: 0.05,
        },
        // A batch of 2¹³ samples is 32 times smaller than instant-ngp's, so its gradients are
        // noisier: a third of instant-ngp's learning rate, no decay in so short a run.
        adam: AdamConfig { lr: 3e-3, decay_start: 100_000, ..Default::default() },
        steps_per_diagonal: 256,
        max_samples_per_ray: 256,
        target_samples_per_step: 1 << 13,
        // This scene's sky is one constant colour, which a learned background takes over at once;
        // the grid test below is about the density alone, so it trains as instant-ngp does on
        // synthetic data (the learned background has its own test).
        background: BackgroundMode::Random,
        seed,
        ..Default::default()
    }
}
