//! Evaluation helpers of the completion stage: surface distances (Chamfer, F-score) between two
//! point sets, and synthetic partial observations of a known shape.
//!
//! The synthetic observations are made from a shape's mesh, so they are for tests and for the
//! benchmark's figures only; the pipeline itself never calls them on a scene.
use super::completion::Observation;
use super::sdf::{MeshSdf, gaussian};
use super::shapes::PriorShape;
use crate::cloud::PointCloud;
use crate::cloud::neighbours::NeighbourIndex;
use crate::error::{PipelineError, Result};
use glam::Vec3;
use rayon::prelude::*;
use scenes::{Pose, rng};
use serde::{Deserialize, Serialize};

/// Distances between a predicted and a true surface, both sampled as points (same frame, m).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SurfaceComparison {
    /// Mean distance from each predicted point to the nearest true point (accuracy), m.
    pub pred_to_truth: f32,
    /// Mean distance from each true point to the nearest predicted point (completeness), m.
    pub truth_to_pred: f32,
    /// `(τ, F-score)`: harmonic mean of precision (predicted points within τ of the truth) and
    /// recall (true points within τ of the prediction), τ in m.
    pub fscore: Vec<(f32, f32)>,
}

impl SurfaceComparison {
    /// Symmetric Chamfer distance, the sum of both mean distances, m.
    pub fn chamfer(&self) -> f32 {
        self.pred_to_truth + self.truth_to_pred
    }
    /// The F-score at threshold `tau` (m), if it was computed.
    pub fn fscore_at(&self, tau: f32) -> Option<f32> {
        self.fscore.iter().find(|(t, _)| (t - tau).abs() < 1e-9).map(|(_, f)| *f)
    }
}

fn nearest_distances(from: &[Vec3], to: &NeighbourIndex) -> Vec<f32> {
    from.par_iter().map(|&p| to.knn(p, 1).first().map_or(f32::INFINITY, |n| n.distance)).collect()
}

/// Compares predicted points with true points at the F-score thresholds `taus` (m). Both
/// directions are nearest-point distances, so each carries a floor of about half the other set's
/// point spacing; [`SyntheticObject::compare`] measures accuracy exactly instead.
pub fn compare_surfaces(pred: &[Vec3], truth: &[Vec3], taus: &[f32]) -> Result<SurfaceComparison> {
    if pred.is_empty() || truth.is_empty() {
        return Err(PipelineError::invalid("surface comparison", "both point sets must be non-empty"));
    }
    let d_pt = nearest_distances(pred, &NeighbourIndex::build(truth)?);
    comparison_from_distances(d_pt, truth, pred, taus)
}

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
    comparison_from_distances(d_pt, truth, pred, taus)
}

/// Means and F-scores from the predicted→true distances `d_pt` and the true points.
fn comparison_from_distances(d_pt: Vec<f32>, truth: &[Vec3], pred: &[Vec3], taus: &[f32]) -> Result<SurfaceComparison> {
    let d_tp = nearest_distances(truth, &NeighbourIndex::build(pred)?);
    let mean = |d: &[f32]| (d.iter().map(|&v| v as f64).sum::<f64>() / d.len() as f64) as f32;
    let frac = |d: &[f32], tau: f32| d.iter().filter(|&&v| v <= tau).count() as f32 / d.len() as f32;
    let fscore = taus
        .iter()
        .map(|&tau| {
            let (p, r) = (frac(&d_pt, tau), frac(&d_tp, tau));
            (tau, if p + r > 0.0 { 2.0 * p * r / (p + r) } else { 0.0 })
        })
        .collect();
    Ok(SurfaceComparison { pred_to_truth: mean(&d_pt), truth_to_pred: mean(&d_tp), fscore })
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

    #[test]
    fn identical_sets_score_zero_and_perfect() {
        let pts: Vec<Vec3> = (0..200).map(|i| Vec3::new(i as f32 * 0.01, 0.0, 0.0)).collect();
        let c = compare_surfaces(&pts, &pts, &[0.002]).unwrap();
        assert_eq!(c.chamfer(), 0.0);
        assert_eq!(c.fscore_at(0.002), Some(1.0));
    }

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

    #[test]
    fn shifted_set_has_the_shift_as_distance() {
        let a: Vec<Vec3> = (0..50).map(|i| Vec3::new(i as f32, 0.0, 0.0)).collect();
        let b: Vec<Vec3> = a.iter().map(|p| *p + Vec3::new(0.0, 0.003, 0.0)).collect();
        let c = compare_surfaces(&a, &b, &[0.002, 0.005]).unwrap();
        assert!((c.pred_to_truth - 0.003).abs() < 1e-6 && (c.truth_to_pred - 0.003).abs() < 1e-6);
        assert_eq!(c.fscore_at(0.002), Some(0.0));
        assert_eq!(c.fscore_at(0.005), Some(1.0));
    }
}
