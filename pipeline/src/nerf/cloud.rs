//! The density point cloud: σ queried on a regular grid inside the scene bound, points above a
//! threshold kept (the paper's idea: glass has a small but non-zero density), optionally only
//! those in front of some training camera's first high-weight sample (which drops density hidden
//! inside or behind opaque surfaces), coloured by the colour network; and Dex-NeRF's per-ray
//! cloud ([`ray_cloud`]): each training ray's first sample above σ, fused over the views by a
//! multi-view agreement test ([`fuse_crossings`]).
use super::data::{Aabb, linear_from_srgb};
use super::field::RadianceField;
use super::occupancy::OccupancyGrid;
use super::render::{Ray, render_rays};
use crate::cloud::PointCloud;
use crate::error::{PipelineError, Result};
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

fn first_hits(field: &dyn RadianceField, grid: &OccupancyGrid, camera: &Camera, cfg: &DensityCloudConfig) -> FirstHit {
    let cam = downscaled(camera, cfg.visibility_downscale.max(1));
    let forward = cam.world_from_camera.transform_vector(Vec3::Z);
    let rays: Vec<Ray> = (0..cam.width * cam.height)
        .map(|i| Ray::through_pixel(&cam, Vec2::new((i % cam.width) as f32 + 0.5, (i / cam.width) as f32 + 0.5)))
        .collect();
    let res = render_rays(field, grid, &rays, Some(Vec3::ZERO), cfg.first_hit_weight);
    let z = res.iter().zip(&rays).map(|(r, ray)| r.first_hit.map_or(f32::INFINITY, |t| t * ray.dir.dot(forward))).collect();
    FirstHit { camera: cam, z }
}

/// The density cloud of a model (world m; colours linear RGB in [0, 1], seen from the nearest
/// training camera). `cameras` are needed only with `visible_only`.
pub fn density_cloud(
    field: &dyn RadianceField,
    grid: &OccupancyGrid,
    cameras: &[Camera],
    cfg: &DensityCloudConfig,
) -> Result<PointCloud> {
    let mut clouds = density_clouds(field, grid, cameras, cfg, &[cfg.sigma])?;
    Ok(clouds.remove(0))
}

/// The density clouds at each threshold of `sigmas` (1/m), each the [`density_cloud`] of `cfg`
/// with that σ (`cfg.sigma` itself is not used): the grid is queried, the visibility images
/// rendered and the colours computed once for all of them.
pub fn density_clouds(
    field: &dyn RadianceField,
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
    if !(cfg.first_hit_weight >= 0.0 && cfg.first_hit_weight < 1.0) {
        return Err(PipelineError::invalid("first_hit_weight", format!("{}: must be a weight in [0, 1)", cfg.first_hit_weight)));
    }
    if !(cfg.margin >= 0.0 && cfg.margin.is_finite()) {
        return Err(PipelineError::invalid("margin", format!("{} m: must be a finite length ≥ 0", cfg.margin)));
    }
    if cfg.visible_only && cameras.is_empty() {
        return Err(PipelineError::invalid("cameras", "visible_only needs at least one camera"));
    }
    let lowest = sigmas.iter().copied().fold(f32::INFINITY, f32::min);
    let model = field.model();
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
        let sigma = field.density(&slab);
        kept.extend(slab.iter().zip(&sigma).filter(|(_, s)| **s > lowest).map(|(p, s)| (*p, *s)));
    }
    if cfg.visible_only {
        let hits: Vec<FirstHit> = cameras.iter().map(|c| first_hits(field, grid, c, cfg)).collect();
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
    let colors = point_colors(field, &points, cameras);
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
fn point_colors(field: &dyn RadianceField, points: &[Vec3], cameras: &[Camera]) -> Vec<Vec3> {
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
    for (pc, dc) in points.chunks(1 << 15).zip(dirs.chunks(1 << 15)) {
        let (_, rgb) = field.radiance(pc, dc);
        colors.extend(rgb.chunks(3).map(|c| Vec3::new(linear_from_srgb(c[0]), linear_from_srgb(c[1]), linear_from_srgb(c[2]))));
    }
    colors
}

/// Settings of the per-ray cloud ([`ray_cloud`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RayCloudConfig {
    /// A ray's surface is its first sample with σ above this, 1/m (Dex-NeRF's threshold idea).
    pub sigma: f32,
    /// The training views are cast at 1/this of their resolution.
    pub downscale: u32,
    /// A point is kept when at least this many views (its own included) see a surface within
    /// `tolerance` of it.
    pub min_views: usize,
    /// Depth agreement of the multi-view test, m (along the other view's optical axis).
    pub tolerance: f32,
    /// A point is dropped when more than this share of the views that judge it (agree, or see
    /// free space there: their rays at its pixel and around pass it without a crossing) see
    /// through it; 1 turns the test off. A surface stops the rays of the views that see it,
    /// while fog's first crossings scatter in depth, so other views' rays pass them.
    pub max_see_through: f32,
    /// A point is kept only when at least this share of all the views frame it (it projects
    /// into their image, hidden or not); 0 turns the test off. The workspace a capture orbits is
    /// framed by nearly every view, while the desk's periphery, seen by few views and at grazing
    /// angles, is where a NeRF's floaters gather (README § NeRF).
    pub min_view_share: f32,
}

impl Default for RayCloudConfig {
    fn default() -> Self {
        RayCloudConfig { sigma: 30.0, downscale: 2, min_views: 2, tolerance: 0.005, max_see_through: 1.0, min_view_share: 0.9 }
    }
}

impl RayCloudConfig {
    /// Checks every field; names the first bad one.
    pub fn validate(&self) -> Result<()> {
        if !(self.sigma.is_finite() && self.sigma > 0.0) {
            return Err(PipelineError::invalid("ray cloud sigma", format!("{}: must be a positive number", self.sigma)));
        }
        if !(1..=64).contains(&self.downscale) {
            return Err(PipelineError::invalid("ray cloud downscale", format!("{}: must be in 1..=64", self.downscale)));
        }
        if self.min_views == 0 {
            return Err(PipelineError::invalid("ray cloud min_views", "0: must be at least 1"));
        }
        if !(self.tolerance.is_finite() && self.tolerance > 0.0) {
            return Err(PipelineError::invalid("ray cloud tolerance", format!("{}: must be a positive length", self.tolerance)));
        }
        for (name, share) in [("max_see_through", self.max_see_through), ("min_view_share", self.min_view_share)] {
            if !(0.0..=1.0).contains(&share) {
                return Err(PipelineError::invalid(format!("ray cloud {name}"), format!("{share}: must be a share in 0..=1")));
            }
        }
        Ok(())
    }
}

/// `camera` with its image shrunk by `factor` (intrinsics scaled; the same field of view).
fn downscaled(camera: &Camera, factor: u32) -> Camera {
    let mut cam = camera.clone();
    cam.width = (camera.width / factor).max(1);
    cam.height = (camera.height / factor).max(1);
    let (sx, sy) = (cam.width as f32 / camera.width as f32, cam.height as f32 / camera.height as f32);
    cam.fx *= sx;
    cam.cx *= sx;
    cam.fy *= sy;
    cam.cy *= sy;
    cam
}

/// Ray parameter (m) of each ray's first sample with σ above `sigma` inside the model's bound,
/// marched through the occupancy grid at the model's step with the same half-step offset as
/// [`render_rays`]; `None` where no sample reaches it.
pub fn first_crossings(field: &dyn RadianceField, grid: &OccupancyGrid, rays: &[Ray], sigma: f32) -> Vec<Option<f32>> {
    let model = field.model();
    let dt = model.step_size();
    let max = model.config.max_samples_per_ray;
    let round = 16usize;
    // Per ray: next t, end of the bound, samples taken, done.
    let mut state: Vec<(f32, f32, usize, bool)> = rays
        .iter()
        .map(|r| match model.bound.intersect(r.origin, r.dir) {
            Some((a, b)) => (a + 0.5 * dt, b, 0, false),
            None => (0.0, 0.0, 0, true),
        })
        .collect();
    let mut hit = vec![None; rays.len()];
    loop {
        let active: Vec<usize> = (0..rays.len()).filter(|&i| !state[i].3).collect();
        if active.is_empty() {
            break;
        }
        let marched: Vec<(Vec<f32>, f32)> = active
            .par_iter()
            .map(|&i| {
                let (t, t_end, taken, _) = state[i];
                let mut ts = Vec::with_capacity(round);
                let t_next = super::render::march(&rays[i], grid, t, t_end, dt, round.min(max - taken), &mut ts);
                (ts, t_next)
            })
            .collect();
        let points: Vec<Vec3> = active
            .iter()
            .zip(&marched)
            .flat_map(|(&i, (ts, _))| ts.iter().map(move |&t| rays[i].origin + t * rays[i].dir))
            .collect();
        let sigmas = if points.is_empty() { Vec::new() } else { field.density(&points) };
        let mut k = 0;
        for (&i, (ts, t_next)) in active.iter().zip(&marched) {
            let s = &mut state[i];
            for &t in ts {
                if hit[i].is_none() && sigmas[k] > sigma {
                    hit[i] = Some(t);
                }
                k += 1;
            }
            s.2 += ts.len();
            s.0 = *t_next;
            s.3 = hit[i].is_some() || ts.is_empty() || s.0 >= s.1 || s.2 >= max;
        }
    }
    hit
}

/// One view's first crossings: its camera (at the resolution cast) and z-depth image (m along
/// the optical axis, row-major, ∞ where the ray crossed nothing).
#[derive(Debug, Clone, PartialEq)]
pub struct CrossingView {
    /// The camera the rays were cast from.
    pub camera: Camera,
    /// Z-depth per pixel, m; ∞ for none.
    pub z: Vec<f32>,
}

/// What another view says about a point.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Verdict {
    /// The point is behind the view or projects outside its image.
    OutOfFrame,
    /// The point is behind the view's crossing (hidden): no evidence.
    Unseen,
    /// The view has a crossing within the tolerance at the point's pixel or a neighbour.
    Agrees,
    /// The view's rays at the point's pixel and all its neighbours pass the point (their
    /// crossings lie beyond it, or there are none): it sees free space there.
    SeesThrough,
}

impl CrossingView {
    /// This view's verdict on world point `p` with depth agreement `tolerance` (m).
    fn verdict(&self, p: Vec3, tolerance: f32) -> Verdict {
        let Some((px, depth)) = self.camera.project(p) else { return Verdict::OutOfFrame };
        let (w, h) = (self.camera.width as i64, self.camera.height as i64);
        let (x, y) = (px.x.floor() as i64, px.y.floor() as i64);
        if x < 0 || y < 0 || x >= w || y >= h {
            return Verdict::OutOfFrame;
        }
        let mut through = true;
        for (dx, dy) in (-1..=1).flat_map(|dy| (-1..=1).map(move |dx| (dx, dy))) {
            let (u, v) = (x + dx, y + dy);
            if u < 0 || v < 0 || u >= w || v >= h {
                continue;
            }
            let z = self.z[(v * w + u) as usize];
            if (z - depth).abs() <= tolerance {
                return Verdict::Agrees;
            }
            through &= z > depth + tolerance;
        }
        if through { Verdict::SeesThrough } else { Verdict::Unseen }
    }
}

/// The fused cloud of first-crossing views (world m): every view's crossing inside `region` that
/// at least `cfg.min_views` views (its own included) agree on within `cfg.tolerance`, that at
/// most a `cfg.max_see_through` share of the views with a verdict see through, and that at least
/// a `cfg.min_view_share` of all views frame (see [`RayCloudConfig`]), in view and pixel order.
pub fn fuse_crossings(views: &[CrossingView], region: &Aabb, cfg: &RayCloudConfig) -> Vec<Vec3> {
    views
        .iter()
        .enumerate()
        .flat_map(|(i, view)| {
            let cam = &view.camera;
            (0..view.z.len())
                .into_par_iter()
                .filter_map(|k| {
                    let z = view.z[k];
                    if !z.is_finite() {
                        return None;
                    }
                    let pixel = Vec2::new((k as u32 % cam.width) as f32 + 0.5, (k as u32 / cam.width) as f32 + 0.5);
                    let p = cam.world_from_camera.transform_point(cam.direction_camera(pixel) * z);
                    if !region.contains(p) {
                        return None;
                    }
                    let (mut agree, mut through, mut framed) = (1usize, 0usize, 1usize);
                    for (j, other) in views.iter().enumerate() {
                        if j != i {
                            let verdict = other.verdict(p, cfg.tolerance);
                            framed += usize::from(verdict != Verdict::OutOfFrame);
                            match verdict {
                                Verdict::Agrees => agree += 1,
                                Verdict::SeesThrough => through += 1,
                                Verdict::Unseen | Verdict::OutOfFrame => {}
                            }
                        }
                    }
                    (agree >= cfg.min_views
                        && through as f32 <= cfg.max_see_through * (agree + through) as f32
                        && framed as f32 >= cfg.min_view_share * views.len() as f32)
                        .then_some(p)
                })
                .collect::<Vec<_>>()
        })
        .collect()
}

/// Dex-NeRF's cloud: each training camera's rays (at 1/`downscale` resolution) stop at their
/// first sample with σ > `sigma` ([`first_crossings`]), fused by [`fuse_crossings`] (a multi-view
/// consistency test that drops what a single view's rays invent). World m; colours as
/// [`density_cloud`]'s.
pub fn ray_cloud(
    field: &dyn RadianceField,
    grid: &OccupancyGrid,
    cameras: &[Camera],
    cfg: &RayCloudConfig,
) -> Result<PointCloud> {
    let model = field.model();
    cfg.validate()?;
    if cameras.is_empty() {
        return Err(PipelineError::invalid("cameras", "the per-ray cloud needs at least one training camera"));
    }
    let views: Vec<CrossingView> = cameras
        .iter()
        .map(|c| {
            let camera = downscaled(c, cfg.downscale);
            let rays: Vec<Ray> = (0..camera.width * camera.height)
                .map(|i| Ray::through_pixel(&camera, Vec2::new((i % camera.width) as f32 + 0.5, (i / camera.width) as f32 + 0.5)))
                .collect();
            let forward = camera.world_from_camera.transform_vector(Vec3::Z);
            let hits = first_crossings(field, grid, &rays, cfg.sigma);
            let z = hits.iter().zip(&rays).map(|(h, r)| h.map_or(f32::INFINITY, |t| t * r.dir.dot(forward))).collect();
            CrossingView { camera, z }
        })
        .collect();
    let points = fuse_crossings(&views, &model.region, cfg);
    let colors = point_colors(field, &points, cameras);
    Ok(PointCloud { points, colors, normals: Vec::new() })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A view of the plane z = 0 (its exact z-depth image) from `eye`, looking at the origin.
    fn plane_view(eye: Vec3) -> CrossingView {
        let camera = Camera::look_at("v", 40, 30, 0.8, eye, Vec3::ZERO);
        let z = (0..camera.width * camera.height)
            .map(|k| {
                let ray =
                    Ray::through_pixel(&camera, Vec2::new((k % camera.width) as f32 + 0.5, (k / camera.width) as f32 + 0.5));
                let t = -ray.origin.z / ray.dir.z;
                t * ray.dir.dot(camera.world_from_camera.transform_vector(Vec3::Z))
            })
            .collect();
        CrossingView { camera, z }
    }

    #[test]
    fn fusion_keeps_surfaces_two_views_see_and_drops_what_one_view_invents() {
        let region = Aabb { min: Vec3::new(-1.0, -1.0, -0.1), max: Vec3::new(1.0, 1.0, 0.5) };
        let a = plane_view(Vec3::new(-0.2, 0.05, 0.6));
        let mut b = plane_view(Vec3::new(0.25, -0.1, 0.5));
        // A floater in one view only: 10 cm in front of the plane at b's centre pixel.
        let centre = (15 * 40 + 20) as usize;
        b.z[centre] -= 0.1;
        let cfg = |min_views| RayCloudConfig { min_views, min_view_share: 0.0, ..Default::default() };
        let fused = fuse_crossings(&[a.clone(), b.clone()], &region, &cfg(2));
        assert!(fused.iter().all(|p| p.z.abs() < 1e-4), "every kept point lies on the plane");
        let alone = fuse_crossings(&[a.clone(), b.clone()], &region, &cfg(1));
        assert_eq!(alone.len(), 2 * 40 * 30, "one view suffices with min_views 1");
        assert_eq!(alone.iter().filter(|p| p.z.abs() > 0.05).count(), 1, "the floater is there without the test");
        // Only the pixels whose plane point the other view also sees are kept: most, not all.
        assert!(fused.len() > 40 * 30 && fused.len() < 2 * 40 * 30 - 1, "{}", fused.len());
        // A region that excludes the plane keeps nothing.
        let above = Aabb { min: Vec3::new(-1.0, -1.0, 0.01), max: Vec3::new(1.0, 1.0, 0.5) };
        assert!(fuse_crossings(&[a.clone(), b.clone()], &above, &cfg(1)).iter().all(|p| p.z >= 0.01));
        // With the framing test one view's points need the other view to frame them too (its
        // image, hidden or not): the same set as two agreeing views here, floater included,
        // since b's image frames its own floater and a's frames the plane behind it.
        let share = |s| RayCloudConfig { min_views: 1, min_view_share: s, ..Default::default() };
        let framed = fuse_crossings(&[a.clone(), b.clone()], &region, &share(0.9));
        assert!(framed.len() >= fused.len() && framed.len() < alone.len(), "{} of {}", framed.len(), alone.len());
        assert!(
            framed
                .iter()
                .all(|p| a.camera.project(*p).is_some_and(|(px, _)| px.x >= 0.0 && px.y >= 0.0 && px.x < 40.0 && px.y < 30.0))
        );
        assert_eq!(fuse_crossings(&[a, b], &region, &share(0.5)).len(), alone.len(), "half of two views is one");
    }

    #[test]
    fn ray_cloud_settings_are_checked() {
        assert!(RayCloudConfig::default().validate().is_ok());
        for (cfg, what) in [
            (RayCloudConfig { sigma: 0.0, ..Default::default() }, "sigma"),
            (RayCloudConfig { downscale: 0, ..Default::default() }, "downscale"),
            (RayCloudConfig { min_views: 0, ..Default::default() }, "min_views"),
            (RayCloudConfig { tolerance: f32::NAN, ..Default::default() }, "tolerance"),
            (RayCloudConfig { min_view_share: 1.5, ..Default::default() }, "min_view_share"),
        ] {
            let e = cfg.validate().unwrap_err().to_string();
            assert!(e.contains(what), "{what}: {e}");
        }
    }
}
