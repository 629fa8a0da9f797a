//! Evaluation helpers of the completion stage: surface distances to a shape known exactly by its
//! SDF (the metrics themselves are `crate::cloud::metrics`), and synthetic partial observations of
//! a known shape.
//!
//! The synthetic observations are made from a shape's mesh, so they are for tests and for the
//! benchmark's figures only; the pipeline itself never calls them on a scene.
use super::completion::Observation;
use super::sdf::{MeshSdf, gaussian};
use super::shapes::PriorShape;
use crate::cloud::PointCloud;
use crate::cloud::metrics::{SurfaceComparison, compare_with_accuracy};
use crate::error::{PipelineError, Result};
use glam::Vec3;
use rayon::prelude::*;
use scenes::{Pose, rng};
use serde::{Deserialize, Serialize};

/// Compares predicted points with a true surface given exactly by its signed distance `sdf`
/// (object frame, m) placed by `world_from_object`, and sampled as `truth` (world, m): accuracy is
/// each predicted point's exact distance to the true surface, completeness each true sample's
/// distance to the nearest predicted point.
pub fn compare_to_surface(
    pred: &[Vec3],
    sdf: &MeshSdf,
    world_from_object: &Pose,
    truth: &[Vec3],
    taus: &[f32],
) -> Result<SurfaceComparison> {
    if pred.is_empty() || truth.is_empty() {
        return Err(PipelineError::invalid("surface comparison", "both point sets must be non-empty"));
    }
    let object_from_world = world_from_object.inverse();
    let d_pt = pred.par_iter().map(|&p| sdf.distance(object_from_world.transform_point(p)).abs()).collect();
    compare_with_accuracy(d_pt, pred, truth, taus)
}

/// How a synthetic partial observation is made from a shape.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PartialViewConfig {
    /// Surface points drawn before the removal.
    pub points: usize,
    /// Fraction of them removed: those farthest along a random direction (a planar cut, as an
    /// occluded or unreconstructed side), within [0, 1).
    pub removed_fraction: f32,
    /// Largest elevation of the cut direction above or below the horizontal, rad (the top rim
    /// stays mostly visible, so that d_max is measurable as the paper assumes).
    pub max_elevation: f32,
    /// Standard deviation of Gaussian noise added to each coordinate, m.
    pub noise_std: f32,
    /// True surface points drawn for the evaluation.
    pub truth_points: usize,
}

impl Default for PartialViewConfig {
    fn default() -> Self {
        PartialViewConfig { points: 3000, removed_fraction: 0.3, max_elevation: 0.5, noise_std: 0.0, truth_points: 20_000 }
    }
}

/// A synthetic observation of a known shape and its true surface points.
#[derive(Debug, Clone)]
pub struct SyntheticObject {
    /// What completion gets: the partial cloud (world), the true pose and d_max measured from the
    /// partial cloud as the highest point above the desk (z = 0).
    pub observation: Observation,
    /// The whole true surface, world frame, m.
    pub truth: Vec<Vec3>,
    /// The true shape's exact signed distance, object frame, m.
    pub sdf: MeshSdf,
}

impl SyntheticObject {
    /// Compares predicted points (world, m) with the true surface: exact accuracy, completeness
    /// against [`truth`](Self::truth) (see [`compare_to_surface`]).
    pub fn compare(&self, pred: &[Vec3], taus: &[f32]) -> Result<SurfaceComparison> {
        compare_to_surface(pred, &self.sdf, &self.observation.world_from_object, &self.truth, taus)
    }
}

/// Samples `shape` (real size) placed by `world_from_object`, removes part of it and measures
/// d_max from what is left; deterministic in `seed`.
pub fn synthetic_observation(
    shape: &PriorShape,
    world_from_object: Pose,
    cfg: &PartialViewConfig,
    seed: u64,
) -> Result<SyntheticObject> {
    if cfg.points == 0
        || cfg.truth_points == 0
        || !(0.0..1.0).contains(&cfg.removed_fraction)
        || !(cfg.noise_std.is_finite() && cfg.noise_std >= 0.0)
    {
        return Err(PipelineError::invalid(
            "partial view",
            format!(
                "points ≥ 1 ({}), truth_points ≥ 1 ({}), removed_fraction in [0, 1) ({}) and noise_std ≥ 0 m ({}) are needed",
                cfg.points, cfg.truth_points, cfg.removed_fraction, cfg.noise_std
            ),
        ));
    }
    let sdf = MeshSdf::new(&shape.glassware.mesh(), shape.glassware.family())?;
    let truth = sdf.surface_samples(cfg.truth_points, rng::hash(seed, &[1]))?;
    let seen = sdf.surface_samples(cfg.points, rng::hash(seed, &[2]))?;
    let az = std::f32::consts::TAU * rng::uniform(seed, &[3]);
    let el = cfg.max_elevation * (2.0 * rng::uniform(seed, &[4]) - 1.0);
    let dir = Vec3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin());
    let centre = Vec3::new(0.0, 0.0, 0.5 * shape.glassware.height());
    let mut proj: Vec<(f32, usize)> = seen.iter().enumerate().map(|(i, (p, _))| ((*p - centre).dot(dir), i)).collect();
    proj.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let keep = ((1.0 - cfg.removed_fraction) * cfg.points as f32).round().max(1.0) as usize;
    let mut kept: Vec<usize> = proj[..keep.min(proj.len())].iter().map(|&(_, i)| i).collect();
    kept.sort_unstable();
    let noise_seed = rng::hash(seed, &[5]);
    let points: Vec<Vec3> = kept
        .iter()
        .map(|&i| {
            let n = Vec3::new(
                gaussian(noise_seed, &[i as u64, 0]),
                gaussian(noise_seed, &[i as u64, 1]),
                gaussian(noise_seed, &[i as u64, 2]),
            );
            world_from_object.transform_point(seen[i].0) + cfg.noise_std * n
        })
        .collect();
    let d_max = points.iter().map(|p| p.z).fold(f32::NEG_INFINITY, f32::max);
    Ok(SyntheticObject {
        observation: Observation { cloud: PointCloud::from_points(points), world_from_object, d_max },
        truth: truth.iter().map(|(p, _)| world_from_object.transform_point(*p)).collect(),
        sdf,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cloud::metrics::compare_surfaces;

    #[test]
    fn exact_accuracy_is_the_distance_to_the_true_surface() {
        let cup =
            scenes::glassware::CylindricalCup { radius_bottom: 0.04, radius_top: 0.04, height: 0.1, wall: 0.004, base: 0.008 };
        let shape = PriorShape { glassware: scenes::Glassware::CylindricalCup(cup), seed: 0 };
        let pose = Pose::from_yaw(0.4, Vec3::new(0.2, -0.1, 0.0));
        let view = PartialViewConfig { points: 500, truth_points: 4000, removed_fraction: 0.0, ..Default::default() };
        let obj = synthetic_observation(&shape, pose, &view, 3).unwrap();
        // The observed points lie on the surface: exact accuracy ~0 (float error only), while the
        // sampled comparison has the truth samples' spacing as its floor.
        let exact = obj.compare(&obj.observation.cloud.points, &[0.001]).unwrap();
        let sampled = compare_surfaces(&obj.observation.cloud.points, &obj.truth, &[0.001]).unwrap();
        assert!(exact.pred_to_truth < 1e-5, "{}", exact.pred_to_truth);
        assert!(sampled.pred_to_truth > 10.0 * exact.pred_to_truth.max(1e-6));
        assert_eq!(exact.truth_to_pred, sampled.truth_to_pred);
        // Points 3 mm outside the outer wall (radially) are 3 mm away.
        let off: Vec<Vec3> = (0..50)
            .map(|i| {
                let a = i as f32 * 0.1;
                pose.transform_point(Vec3::new(0.043 * a.cos(), 0.043 * a.sin(), 0.05))
            })
            .collect();
        let c = obj.compare(&off, &[0.002, 0.005]).unwrap();
        assert!((c.pred_to_truth - 0.003).abs() < 5e-5, "{}", c.pred_to_truth);
    }
}
