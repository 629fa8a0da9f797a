//! Completion of one object: normalise its partial cloud with the pose and the height scale α,
//! fit a latent code to the observed points (SDF 0) with Adam and DeepSDF's code regulariser,
//! extract the decoder's surface and map it back to the world frame.
//!
//! Frames: the observation is in the world frame (m); the pose is object→world (base centre at
//! the origin, z up, handle along +x); the prior works in its unit-height frame
//! ([`UnitFrame`]), which is the canonical frame (height h_std, scale α = h_std / d_max) divided
//! by h_std, so `u = p_object / d_max − (0, 0, ½)`.
use super::decoder::DecoderCache;
use super::prior::Prior;
use super::shapes::UnitFrame;
use super::surface::{GridConfig, extract_surface};
use crate::cloud::PointCloud;
use crate::error::{PipelineError, Result};
use crate::nn::{AdamConfig, AdamState};
use glam::Vec3;
use scenes::Pose;
use serde::{Deserialize, Serialize};

/// Settings of the latent fit and the surface extraction.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CompletionConfig {
    /// Adam iterations of the code fit (DeepSDF: 800).
    pub iterations: usize,
    /// Adam learning rate of the code (DeepSDF: 5e-3), divided by 10 after half the iterations.
    pub lr: f32,
    /// Weight of the code regulariser λ‖z‖² (DeepSDF: 1e-4).
    pub code_reg: f32,
    /// Observed points used in the fit at most (evenly strided subset of the cloud).
    pub max_points: usize,
    /// Surface-extraction grid (unit-height frame).
    pub grid: GridConfig,
}

impl Default for CompletionConfig {
    fn default() -> Self {
        CompletionConfig { iterations: 200, lr: 5e-3, code_reg: 1e-4, max_points: 600, grid: GridConfig::default() }
    }
}

/// What the pose stage hands to completion for one object.
#[derive(Debug, Clone, PartialEq)]
pub struct Observation {
    /// The object's (partial) segment, world frame, m.
    pub cloud: PointCloud,
    /// Estimated object→world pose.
    pub world_from_object: Pose,
    /// Estimated height d_max: distance of the farthest point from the desk plane, m.
    pub d_max: f32,
}

/// A completed object.
#[derive(Debug, Clone, PartialEq)]
pub struct Completion {
    /// Dense surface points with outward unit normals, world frame, m.
    pub cloud: PointCloud,
    /// Triangles over `cloud.points` (the extracted mesh).
    pub triangles: Vec<[u32; 3]>,
    /// The fitted latent code.
    pub code: Vec<f32>,
    /// The scale α = h_std / d_max that took the object to the canonical frame.
    pub alpha: f32,
    /// Mean |f| of the decoder at the observed points after the fit, m (object scale).
    pub residual: f32,
}

/// Checks the observation and returns its points in the unit-height frame and α.
pub fn normalise(prior: &Prior, obs: &Observation) -> Result<(Vec<Vec3>, f32)> {
    if obs.cloud.is_empty() {
        return Err(PipelineError::invalid("observation cloud", "is empty: nothing to complete"));
    }
    if let Some(i) = obs.cloud.points.iter().position(|p| !p.is_finite()) {
        return Err(PipelineError::invalid(format!("observation point {i}"), format!("non-finite {}", obs.cloud.points[i])));
    }
    let alpha = prior.h_std() / obs.d_max;
    if !(obs.d_max.is_finite() && alpha.is_finite() && alpha > 0.0) {
        return Err(PipelineError::invalid(
            "height scale",
            format!("d_max {} m gives α = {alpha}; α must be positive and finite", obs.d_max),
        ));
    }
    let q = obs.world_from_object.rotation;
    if !(q.is_finite() && (q.length() - 1.0).abs() < 1e-3 && obs.world_from_object.translation.is_finite()) {
        return Err(PipelineError::invalid("pose", format!("{:?} is not a finite rigid transform", obs.world_from_object)));
    }
    let object_from_world = obs.world_from_object.inverse();
    let pts = obs.cloud.points.iter().map(|&p| UnitFrame::from_object(object_from_world.transform_point(p), obs.d_max)).collect();
    Ok((pts, alpha))
}

/// Fits a latent code to unit-height points that lie on the surface (SDF 0), starting from the
/// zero (mean-shape) code. Returns the code and the mean |f| at the points (unit-height frame).
pub fn fit_code(prior: &Prior, points: &[Vec3], cfg: &CompletionConfig) -> Result<(Vec<f32>, f32)> {
    if points.is_empty() {
        return Err(PipelineError::invalid("fit points", "is empty"));
    }
    if cfg.max_points == 0 || !(cfg.lr.is_finite() && cfg.lr > 0.0) || !(cfg.code_reg.is_finite() && cfg.code_reg >= 0.0) {
        return Err(PipelineError::invalid("completion", "max_points must be ≥ 1, lr > 0 and code_reg ≥ 0"));
    }
    let n = points.len().min(cfg.max_points);
    let pts: Vec<Vec3> = (0..n).map(|i| points[i * points.len() / n]).collect();
    let l = prior.latent_dim();
    let delta = prior.config.train.clamp;
    let mut z = vec![0.0f32; l];
    let adam = AdamConfig {
        lr: cfg.lr,
        beta1: 0.9,
        beta2: 0.999,
        epsilon: 1e-8,
        decay_start: (cfg.iterations / 2) as u64,
        decay_interval: u64::MAX / 4,
        decay_factor: 0.1,
    };
    let mut state = AdamState::new(l);
    let mut cache = DecoderCache::default();
    let mut codes = vec![0.0f32; n * l];
    let mut dz = vec![0.0f32; n * l];
    for it in 1..=cfg.iterations as u64 {
        for row in codes.chunks_mut(l) {
            row.copy_from_slice(&z);
        }
        prior.decoder.forward(&codes, &pts, &mut cache);
        let dout: Vec<f32> = cache.output().iter().map(|&f| if f.abs() < delta { f.signum() / n as f32 } else { 0.0 }).collect();
        let mut grad = prior.decoder.zero_grad();
        prior.decoder.backward(&mut cache, &dout, &mut grad, Some(&mut dz));
        let mut g = vec![0.0f32; l];
        for row in dz.chunks(l) {
            g.iter_mut().zip(row).for_each(|(a, b)| *a += b);
        }
        g.iter_mut().zip(&z).for_each(|(a, zi)| *a += 2.0 * cfg.code_reg * zi);
        adam.update(it, &mut z, &mut g, &mut state, 0.0, false);
    }
    if z.iter().any(|v| !v.is_finite()) {
        return Err(PipelineError::invalid("latent fit", "diverged to a non-finite code"));
    }
    let f = prior.decoder.eval(&z, &pts);
    let residual = f.iter().map(|v| v.abs() as f64).sum::<f64>() / n as f64;
    Ok((z, residual as f32))
}

/// The decoder's surface for code `z`, mapped to the world frame of `obs`.
pub fn surface_for_code(prior: &Prior, obs: &Observation, z: &[f32], grid: &GridConfig) -> Result<(PointCloud, Vec<[u32; 3]>)> {
    let (lo, hi) = prior.config.domain_box();
    let mesh = extract_surface(&prior.decoder, z, lo, hi, grid)?;
    if mesh.positions.is_empty() {
        return Err(PipelineError::invalid("completion", "the decoder's surface is empty for this code"));
    }
    let pose = &obs.world_from_object;
    let points = mesh.positions.iter().map(|&u| pose.transform_point(UnitFrame::to_object(u, obs.d_max))).collect();
    let normals = mesh.normals.iter().map(|&n| pose.transform_vector(n)).collect();
    Ok((PointCloud { points, normals, colors: Vec::new() }, mesh.triangles))
}

/// Completes one object: normalise, fit the code, extract the surface in the world frame.
pub fn complete(prior: &Prior, obs: &Observation, cfg: &CompletionConfig) -> Result<Completion> {
    let (pts, alpha) = normalise(prior, obs)?;
    let (code, residual) = fit_code(prior, &pts, cfg)?;
    let (cloud, triangles) = surface_for_code(prior, obs, &code, &cfg.grid)?;
    Ok(Completion { cloud, triangles, code, alpha, residual: residual * obs.d_max })
}

/// The mean-shape baseline: the zero code's surface placed with the observation's pose and
/// height (no fit).
pub fn mean_shape(prior: &Prior, obs: &Observation, grid: &GridConfig) -> Result<Completion> {
    let (pts, alpha) = normalise(prior, obs)?;
    let code = vec![0.0f32; prior.latent_dim()];
    let f = prior.decoder.eval(&code, &pts);
    let residual = f.iter().map(|v| v.abs() as f64).sum::<f64>() / f.len() as f64;
    let (cloud, triangles) = surface_for_code(prior, obs, &code, grid)?;
    Ok(Completion { cloud, triangles, code, alpha, residual: residual as f32 * obs.d_max })
}

/// The scene cloud with the object's partial points (`object_indices`) replaced by its completed
/// surface, as the paper does before grasp prediction. When the scene has colours the completed
/// points take the mean colour of the removed ones; normals are kept only if the scene has them.
pub fn substitute(scene: &PointCloud, object_indices: &[usize], completed: &PointCloud) -> Result<PointCloud> {
    let mut remove = vec![false; scene.len()];
    for &i in object_indices {
        *remove.get_mut(i).ok_or_else(|| {
            PipelineError::invalid("object indices", format!("index {i} outside the scene cloud of {}", scene.len()))
        })? = true;
    }
    let keep: Vec<usize> = (0..scene.len()).filter(|&i| !remove[i]).collect();
    let mut out = scene.select(&keep);
    let mut add = PointCloud::from_points(completed.points.clone());
    if scene.has_colors() {
        let mean = if object_indices.is_empty() {
            Vec3::splat(0.5)
        } else {
            object_indices.iter().map(|&i| scene.colors[i]).sum::<Vec3>() / object_indices.len() as f32
        };
        add.colors = vec![mean; add.len()];
    }
    if scene.has_normals() && completed.has_normals() {
        add.normals = completed.normals.clone();
    }
    if out.is_empty() {
        return Ok(add);
    }
    out.extend(&add);
    Ok(out)
}
