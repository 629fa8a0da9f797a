//! Surface metrics between a predicted and a true surface, both sampled as points (same frame,
//! m): the one implementation the project reports (the benchmark's reconstruction figures, the
//! prior's evaluation, the NeRF glass evaluation).
//!
//! Convention: accuracy is the mean distance from each predicted point to the truth,
//! completeness the mean distance from each true point to the prediction, and the **Chamfer
//! distance is the mean of the two**, ½ (accuracy + completeness). At a threshold τ, precision is
//! the share of predicted points within τ of the truth, recall the share of true points within τ
//! of the prediction, and the F-score their harmonic mean.
use crate::cloud::neighbours::NeighbourIndex;
use crate::error::{PipelineError, Result};
use glam::Vec3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Precision, recall and F-score at one distance threshold.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ThresholdScores {
    /// The threshold τ, m.
    pub tau: f32,
    /// Share of predicted points within τ of the truth.
    pub precision: f32,
    /// Share of true points within τ of the prediction.
    pub recall: f32,
    /// Harmonic mean of precision and recall (0 when both are 0).
    pub fscore: f32,
}

/// Distances between a predicted and a true surface (see the module documentation).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SurfaceComparison {
    /// Mean distance from each predicted point to the truth (accuracy), m.
    pub pred_to_truth: f32,
    /// Mean distance from each true point to the nearest predicted point (completeness), m.
    pub truth_to_pred: f32,
    /// Scores at each requested threshold, in the order asked.
    pub thresholds: Vec<ThresholdScores>,
}

impl SurfaceComparison {
    /// Chamfer distance, ½ (accuracy + completeness), m.
    pub fn chamfer(&self) -> f32 {
        0.5 * (self.pred_to_truth + self.truth_to_pred)
    }
    /// The scores at threshold `tau` (m), if they were computed.
    pub fn at(&self, tau: f32) -> Option<&ThresholdScores> {
        self.thresholds.iter().find(|s| (s.tau - tau).abs() < 1e-9)
    }
    /// The F-score at threshold `tau` (m), if it was computed.
    pub fn fscore_at(&self, tau: f32) -> Option<f32> {
        self.at(tau).map(|s| s.fscore)
    }
}

/// Distance from each of `from` to the nearest point of `to`.
fn nearest_distances(from: &[Vec3], to: &NeighbourIndex) -> Vec<f32> {
    from.par_iter().map(|&p| to.knn(p, 1).first().map_or(f32::INFINITY, |n| n.distance)).collect()
}

/// Compares predicted points with true points at the thresholds `taus` (m). Both directions are
/// nearest-point distances, so each carries a floor of about half the other set's point spacing.
/// Both sets must be non-empty.
pub fn compare_surfaces(pred: &[Vec3], truth: &[Vec3], taus: &[f32]) -> Result<SurfaceComparison> {
    if pred.is_empty() || truth.is_empty() {
        return Err(PipelineError::invalid("surface comparison", "both point sets must be non-empty"));
    }
    let d_pt = nearest_distances(pred, &NeighbourIndex::build(truth)?);
    compare_with_accuracy(d_pt, pred, truth, taus)
}

/// Compares predicted points with true points when each predicted point's distance to the true
/// surface is already known (`pred_to_truth[i]` for `pred[i]`, m; e.g. exact, from an SDF);
/// completeness is measured from `truth` to the nearest predicted point.
pub fn compare_with_accuracy(pred_to_truth: Vec<f32>, pred: &[Vec3], truth: &[Vec3], taus: &[f32]) -> Result<SurfaceComparison> {
    if pred.is_empty() || truth.is_empty() || pred_to_truth.len() != pred.len() {
        return Err(PipelineError::invalid(
            "surface comparison",
            format!(
                "{} predicted points with {} distances and {} true points: both sets must be non-empty, one distance per predicted point",
                pred.len(),
                pred_to_truth.len(),
                truth.len()
            ),
        ));
    }
    let d_tp = nearest_distances(truth, &NeighbourIndex::build(pred)?);
    let mean = |d: &[f32]| (d.iter().map(|&v| v as f64).sum::<f64>() / d.len() as f64) as f32;
    let share = |d: &[f32], tau: f32| (d.iter().filter(|&&v| v <= tau).count() as f64 / d.len() as f64) as f32;
    let thresholds = taus
        .iter()
        .map(|&tau| {
            let (precision, recall) = (share(&pred_to_truth, tau), share(&d_tp, tau));
            let fscore = if precision + recall > 0.0 { 2.0 * precision * recall / (precision + recall) } else { 0.0 };
            ThresholdScores { tau, precision, recall, fscore }
        })
        .collect();
    Ok(SurfaceComparison { pred_to_truth: mean(&pred_to_truth), truth_to_pred: mean(&d_tp), thresholds })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(z: f32, n: usize, step: f32) -> Vec<Vec3> {
        (0..n * n).map(|i| Vec3::new((i % n) as f32 * step, (i / n) as f32 * step, z)).collect()
    }

    #[test]
    fn a_surface_against_itself_scores_perfectly() {
        let a = grid(0.0, 20, 0.001);
        let c = compare_surfaces(&a, &a, &[0.001]).unwrap();
        assert_eq!((c.pred_to_truth, c.truth_to_pred, c.chamfer()), (0.0, 0.0, 0.0));
        assert_eq!(c.at(0.001).unwrap(), &ThresholdScores { tau: 0.001, precision: 1.0, recall: 1.0, fscore: 1.0 });
    }

    #[test]
    fn an_offset_half_surface_has_the_analytic_distances_and_scores() {
        // Truth: a 20 × 20 grid at z = 0. Prediction: its first 10 rows lifted by 3 mm. Every
        // predicted point is 3 mm from the truth; the covered true points are 3 mm from the
        // prediction and the other half at 3 mm plus their distance to the last predicted row.
        let truth = grid(0.0, 20, 0.001);
        let pred: Vec<Vec3> = truth.iter().filter(|p| p.y < 0.0095).map(|p| *p + Vec3::Z * 0.003).collect();
        let c = compare_surfaces(&pred, &truth, &[0.0035, 0.006]).unwrap();
        assert!((c.pred_to_truth - 0.003).abs() < 1e-6);
        let expected: f64 = (0..20)
            .map(|row| {
                let dy = if row < 10 { 0.0 } else { (row - 9) as f64 * 0.001 };
                (0.003f64 * 0.003 + dy * dy).sqrt()
            })
            .sum::<f64>()
            / 20.0;
        assert!((c.truth_to_pred as f64 - expected).abs() < 1e-6, "{} vs {expected}", c.truth_to_pred);
        assert!((c.chamfer() - 0.5 * (c.pred_to_truth + c.truth_to_pred)).abs() < 1e-9);
        // τ = 3.5 mm: all predicted points, the 10 covered rows and none beyond (row 10 is at
        // √(3² + 1²) = 3.16 mm, so 11 rows).
        let s = c.at(0.0035).unwrap();
        assert_eq!((s.precision, s.recall), (1.0, 11.0 / 20.0));
        assert!((s.fscore - 2.0 * 0.55 / 1.55).abs() < 1e-6);
        // τ = 6 mm: rows up to √(6² − 3²) = 5.2 mm beyond the edge, i.e. 15 rows.
        assert_eq!(c.at(0.006).unwrap().recall, 15.0 / 20.0);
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

    #[test]
    fn empty_or_mismatched_inputs_are_named_errors() {
        let a = grid(0.0, 3, 0.001);
        assert!(compare_surfaces(&[], &a, &[]).unwrap_err().to_string().contains("non-empty"));
        assert!(compare_with_accuracy(vec![0.0], &a, &a, &[]).unwrap_err().to_string().contains("1 distances"));
    }
}
