//! The density point cloud: σ queried on a regular grid inside the scene bound, points above a
//! threshold kept (the paper's idea: glass has a small but non-zero density), optionally only
//! those in front of some training camera's first high-weight sample (which drops density hidden
//! inside or behind opaque surfaces), coloured by the colour network.
use super::data::linear_from_srgb;
use super::model::NerfModel;
use super::occupancy::OccupancyGrid;
use super::render::{Ray, render_rays};
use crate::cloud::PointCloud;
use crate::error::{PipelineError, Result};
use crate::nn::MlpCache;
use glam::{Vec2, Vec3};
use rayon::prelude::*;
use scenes::Camera;
use serde::{Deserialize, Serialize};

/// Settings of the density cloud.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct DensityCloudConfig {
    /// Grid cells along the longest axis of the bound; the spacing is the same on all axes.
    pub resolution: usize,
    /// Keep points with σ above this, 1/m.
    pub sigma: f32,
    /// Keep only points in front of (nearer than, along some training camera's optical axis) that
    /// camera's first sample of weight above `first_hit_weight`, plus `margin`.
    pub visible_only: bool,
    /// Weight that makes a sample a ray's "first high-weight sample".
    pub first_hit_weight: f32,
    /// Slack behind the first high-weight sample, m.
    pub margin: f32,
    /// The visibility images are rendered at 1/this of each camera's resolution.
    pub visibility_downscale: u32,
}

impl Default for DensityCloudConfig {
    fn default() -> Self {
        DensityCloudConfig {
            resolution: 256,
            sigma: 10.0,
            visible_only: false,
            first_hit_weight: 0.5,
            margin: 0.005,
            visibility_downscale: 4,
        }
    }
}

/// A camera's first-high-weight-sample z-depth image (m; ∞ where no sample reached the weight).
struct FirstHit {
    camera: Camera,
    z: Vec<f32>,
}

fn first_hits(model: &NerfModel, grid: &OccupancyGrid, camera: &Camera, cfg: &DensityCloudConfig) -> FirstHit {
    let s = cfg.visibility_downscale.max(1);
    let mut cam = camera.clone();
    cam.width = (camera.width / s).max(1);
    cam.height = (camera.height / s).max(1);
    let (sx, sy) = (cam.width as f32 / camera.width as f32, cam.height as f32 / camera.height as f32);
    cam.fx *= sx;
    cam.cx *= sx;
    cam.fy *= sy;
    cam.cy *= sy;
    let forward = cam.world_from_camera.transform_vector(Vec3::Z);
    let rays: Vec<Ray> = (0..cam.width * cam.height)
        .map(|i| Ray::through_pixel(&cam, Vec2::new((i % cam.width) as f32 + 0.5, (i / cam.width) as f32 + 0.5)))
        .collect();
    let res = render_rays(model, grid, &rays, Some(Vec3::ZERO), cfg.first_hit_weight);
    let z = res.iter().zip(&rays).map(|(r, ray)| r.first_hit.map_or(f32::INFINITY, |t| t * ray.dir.dot(forward))).collect();
    FirstHit { camera: cam, z }
}

/// The density cloud of a model (world m; colours linear RGB in [0, 1], seen from the nearest
/// training camera). `cameras` are needed only with `visible_only`.
pub fn density_cloud(
    model: &NerfModel,
    grid: &OccupancyGrid,
    cameras: &[Camera],
    cfg: &DensityCloudConfig,
) -> Result<PointCloud> {
    let mut clouds = density_clouds(model, grid, cameras, cfg, &[cfg.sigma])?;
    Ok(clouds.remove(0))
}

/// The density clouds at each threshold of `sigmas` (1/m), each the [`density_cloud`] of `cfg`
/// with that σ (`cfg.sigma` itself is not used): the grid is queried, the visibility images
/// rendered and the colours computed once for all of them.
pub fn density_clouds(
    model: &NerfModel,
    grid: &OccupancyGrid,
    cameras: &[Camera],
    cfg: &DensityCloudConfig,
    sigmas: &[f32],
) -> Result<Vec<PointCloud>> {
    if cfg.resolution < 2 || cfg.resolution > 2048 {
        return Err(PipelineError::invalid("resolution", format!("{} is not in [2, 2048]", cfg.resolution)));
    }
    if sigmas.is_empty() {
        return Err(PipelineError::invalid("sigma", "no density threshold given"));
    }
    if let Some(bad) = sigmas.iter().find(|s| !s.is_finite() || **s < 0.0) {
        return Err(PipelineError::invalid("sigma", format!("{bad} must be a non-negative number")));
    }
    if cfg.visible_only && cameras.is_empty() {
        return Err(PipelineError::invalid("cameras", "visible_only needs at least one camera"));
    }
    let lowest = sigmas.iter().copied().fold(f32::INFINITY, f32::min);
    let ext = model.region.extent();
    let h = ext.max_element() / cfg.resolution as f32;
    let dims = (ext / h).ceil().as_uvec3().max(glam::UVec3::ONE);
    let (nx, ny, nz) = (dims.x as usize, dims.y as usize, dims.z as usize);
    // Grid points above the lowest threshold, with their σ; one z-slab at a time keeps memory
    // bounded.
    let mut kept: Vec<(Vec3, f32)> = Vec::new();
    for z in 0..nz {
        let slab: Vec<Vec3> = (0..nx * ny)
            .map(|i| model.region.min + Vec3::new((i % nx) as f32 + 0.5, (i / nx) as f32 + 0.5, z as f32 + 0.5) * h)
            .filter(|p| model.region.contains(*p))
            .collect();
        let sigma = model.query_density(&slab);
        kept.extend(slab.iter().zip(&sigma).filter(|(_, s)| **s > lowest).map(|(p, s)| (*p, *s)));
    }
    if cfg.visible_only {
        let hits: Vec<FirstHit> = cameras.iter().map(|c| first_hits(model, grid, c, cfg)).collect();
        kept = kept
            .into_par_iter()
            .filter(|(p, _)| {
                hits.iter().any(|fh| match fh.camera.project(*p) {
                    Some((px, z))
                        if px.x >= 0.0 && px.y >= 0.0 && px.x < fh.camera.width as f32 && px.y < fh.camera.height as f32 =>
                    {
                        z <= fh.z[px.y as usize * fh.camera.width as usize + px.x as usize] + cfg.margin
                    }
                    _ => false,
                })
            })
            .collect();
    }
    let points: Vec<Vec3> = kept.iter().map(|(p, _)| *p).collect();
    let colors = point_colors(model, &points, cameras);
    Ok(sigmas
        .iter()
        .map(|&s| {
            let (points, colors) =
                kept.iter().zip(&colors).filter(|((_, sigma), _)| *sigma > s).map(|((p, _), c)| (*p, *c)).unzip();
            PointCloud { points, colors, normals: Vec::new() }
        })
        .collect())
}

/// Colour (linear RGB) of each point seen from the nearest camera (or from above without cameras).
fn point_colors(model: &NerfModel, points: &[Vec3], cameras: &[Camera]) -> Vec<Vec3> {
    if points.is_empty() {
        return Vec::new();
    }
    let dirs: Vec<[f32; 3]> = points
        .iter()
        .map(|p| {
            let c = cameras.iter().map(|c| c.centre()).min_by(|a, b| a.distance_squared(*p).total_cmp(&b.distance_squared(*p)));
            c.map_or(-Vec3::Z, |c| (*p - c).normalize_or(-Vec3::Z)).to_array()
        })
        .collect();
    let mut colors = Vec::with_capacity(points.len());
    let mut cache = super::model::SampleCache::default();
    for (pc, dc) in points.chunks(1 << 15).zip(dirs.chunks(1 << 15)) {
        cache.density = MlpCache::default();
        model.forward(pc, dc, &mut cache);
        colors.extend(
            cache
                .color
                .output
                .chunks(3)
                .map(|c| Vec3::new(linear_from_srgb(c[0]), linear_from_srgb(c[1]), linear_from_srgb(c[2]))),
        );
    }
    colors
}
