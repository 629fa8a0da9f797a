//! Capturing a frame: each pixel's structured-light returns decoded and triangulated, or the
//! time-of-flight depth, then the depth-edge filter.
use super::decode::{Contribution, decode};
use super::optics::{self, BranchEnd, camera_branches, illuminate, looks_into_projector, reflectance_cos};
use super::{PixelStatus, SensorConfig, SensorFrame, SensorModel, SensorRig};
use crate::error::Result;
use crate::integrator::ground_truth;
use crate::scene::RenderScene;
use glam::{Mat3, Vec2, Vec3};
use rayon::prelude::*;
use scenes::rng;
use std::f32::consts::{PI, TAU};

/// Sub-pixel offsets of the footprint rays (rotated grid), px from the pixel centre.
const FOOTPRINT_4: [Vec2; 4] =
    [Vec2::new(-0.125, -0.375), Vec2::new(0.375, -0.125), Vec2::new(0.125, 0.375), Vec2::new(-0.375, 0.125)];

/// A standard normal deviate from counters (Box–Muller on two counter-based uniforms).
fn gaussian(seed: u64, pixel: u64, purpose: u64) -> f32 {
    let u1 = rng::uniform(seed, &[pixel, purpose, 0]).max(1e-7);
    let u2 = rng::uniform(seed, &[pixel, purpose, 1]);
    (-2.0 * u1.ln()).sqrt() * (TAU * u2).cos()
}

/// Captures one depth frame of `scene` with the sensor `rig` (see the module documentation for
/// the model). The result is a pure function of the inputs and `cfg.seed`, for any thread count.
pub fn capture(scene: &RenderScene, rig: &SensorRig, cfg: &SensorConfig) -> Result<SensorFrame> {
    cfg.validate()?;
    let cam = &rig.camera;
    let (w, h) = (cam.width as usize, cam.height as usize);
    let rot = Mat3::from_quat(cam.world_from_camera.rotation);
    let eye = cam.centre();
    let [near, far] = cfg.working_range_m;
    let pixels: Vec<(f32, PixelStatus, f32)> = (0..w * h)
        .into_par_iter()
        .map_init(
            || (Vec::new(), Vec::new()),
            |(branches, contributions), index| {
                let centre = Vec2::new((index % w) as f32 + 0.5, (index / w) as f32 + 0.5);
                match cfg.model {
                    SensorModel::StructuredLight => {
                        structured_light_pixel(scene, rig, cfg, rot, eye, centre, index as u64, branches, contributions)
                    }
                    SensorModel::TimeOfFlight => {
                        let dc = cam.direction_camera(centre);
                        let len = dc.length();
                        let gt = ground_truth(scene, eye, (rot * dc) / len);
                        match gt.opaque_t.map(|t| t / len) {
                            None => (0.0, PixelStatus::Unlit, 0.0),
                            Some(z) if z < near || z > far => (0.0, PixelStatus::OutOfRange, 0.0),
                            Some(z) => {
                                let sigma = cfg.tof_sigma_at_1m_m * z;
                                let n = if cfg.noise { gaussian(cfg.seed, index as u64, 7) } else { 0.0 };
                                (z + sigma * n, PixelStatus::Valid, sigma)
                            }
                        }
                    }
                }
            },
        )
        .collect();
    let mut depth: Vec<f32> = pixels.iter().map(|p| p.0).collect();
    let mut status: Vec<PixelStatus> = pixels.iter().map(|p| p.1).collect();
    let mut sigma: Vec<f32> = pixels.iter().map(|p| p.2).collect();
    if cfg.model == SensorModel::StructuredLight && cfg.edge_jump_m > 0.0 {
        let valid = |i: usize| status[i] == PixelStatus::Valid;
        let mut drop = vec![false; w * h];
        for y in 0..h {
            for x in 0..w {
                let i = y * w + x;
                if !valid(i) {
                    continue;
                }
                let neighbours = [(x + 1 < w).then(|| i + 1), (y + 1 < h).then(|| i + w)];
                for j in neighbours.into_iter().flatten() {
                    if valid(j) && (depth[i] - depth[j]).abs() > cfg.edge_jump_m {
                        drop[i] = true;
                        drop[j] = true;
                    }
                }
            }
        }
        for i in 0..w * h {
            if drop[i] {
                status[i] = PixelStatus::EdgeDropout;
            }
        }
    }
    for i in 0..w * h {
        if status[i] != PixelStatus::Valid {
            depth[i] = 0.0;
            sigma[i] = 0.0;
        }
    }
    Ok(SensorFrame { model: cfg.model, rig: rig.clone(), depth, status, sigma })
}

/// One structured-light pixel: (depth, status, sigma).
#[allow(clippy::too_many_arguments)]
fn structured_light_pixel(
    scene: &RenderScene,
    rig: &SensorRig,
    cfg: &SensorConfig,
    rot: Mat3,
    eye: Vec3,
    centre: Vec2,
    index: u64,
    branches: &mut Vec<optics::Branch>,
    contributions: &mut Vec<Contribution>,
) -> (f32, PixelStatus, f32) {
    let offsets: &[Vec2] = if cfg.footprint_samples == 4 { &FOOTPRINT_4 } else { &[Vec2::ZERO] };
    let share = 1.0 / offsets.len() as f32;
    let k = PI * cfg.signal_per_ms_at_1m * cfg.exposure_ms;
    contributions.clear();
    for off in offsets {
        branches.clear();
        let d = (rot * rig.camera.direction_camera(centre + *off)).normalize();
        camera_branches(scene, eye, d, cfg, branches);
        for b in branches.iter() {
            match b.end {
                BranchEnd::Opaque { hit, wo } => {
                    let Some(lit) = illuminate(scene, rig, cfg, &hit, wo) else { continue };
                    let f_cos = reflectance_cos(scene, &hit, wo, lit.wi);
                    let amplitude = share * k * b.throughput * lit.throughput * f_cos / (lit.distance * lit.distance);
                    if amplitude > 0.0 && amplitude.is_finite() {
                        contributions.push(Contribution { amplitude, column: lit.pixel.x });
                    }
                }
                BranchEnd::Escaped { from, dir } => {
                    if let Some(q) = looks_into_projector(rig, cfg, from, dir) {
                        let r = cfg.projector_aperture_m;
                        let amplitude = share * b.throughput * cfg.signal_per_ms_at_1m * cfg.exposure_ms / (r * r);
                        contributions.push(Contribution { amplitude, column: q.x });
                    }
                }
            }
        }
    }
    let n = gaussian(cfg.seed, index, 3);
    let decoded = match decode(contributions, cfg, rig.projector.width, n) {
        Ok(d) => d,
        Err(status) => return (0.0, status, 0.0),
    };
    let [near, far] = cfg.working_range_m;
    match rig.triangulate(centre, decoded.column) {
        Some(z) if z >= near && z <= far => {
            let sigma = rig.triangulate(centre, decoded.column + decoded.sigma).map_or(0.0, |z2| (z2 - z).abs());
            (z, PixelStatus::Valid, sigma)
        }
        _ => (0.0, PixelStatus::OutOfRange, 0.0),
    }
}
