//! Metrics that join predictions with ground truth (the only place in the project that does).
//! Distances in metres inside, reported in millimetres where the name says `_mm`.
use glam::Vec3;
use pipeline::cloud::metrics::{ThresholdScores, compare_surfaces};
use pipeline::cloud::neighbours::NeighbourIndex;
use serde::{Deserialize, Serialize};

/// Distance thresholds (m) at which accuracy, completeness and F-score are reported.
pub const THRESHOLDS_M: [f32; 2] = [0.002, 0.005];

/// Reconstruction quality of a predicted point set against a dense sample of the true surface.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReconstructionMetrics {
    /// Number of predicted points.
    pub predicted_points: usize,
    /// Symmetric Chamfer distance, mm: ½ (mean predicted→truth + mean truth→predicted).
    /// `None` when there are no predicted points.
    pub chamfer_mm: Option<f64>,
    /// Thresholds, mm, for the three lists below.
    pub thresholds_mm: Vec<f64>,
    /// Share of predicted points within each threshold of the true surface (precision).
    pub accuracy: Vec<f64>,
    /// Share of the true surface within each threshold of a predicted point (recall).
    pub completeness: Vec<f64>,
    /// Harmonic mean of accuracy and completeness per threshold.
    pub fscore: Vec<f64>,
}

/// Compares `predicted` with `truth` (a dense, roughly uniform sample of the true surface, m),
/// with `pipeline::cloud::metrics` (the project's one implementation and convention).
pub fn reconstruction(predicted: &[Vec3], truth: &[Vec3]) -> anyhow::Result<ReconstructionMetrics> {
    let thresholds_mm = THRESHOLDS_M.iter().map(|t| *t as f64 * 1e3).collect();
    if predicted.is_empty() {
        let zeros = vec![0.0; THRESHOLDS_M.len()];
        return Ok(ReconstructionMetrics {
            predicted_points: 0,
            chamfer_mm: None,
            thresholds_mm,
            accuracy: zeros.clone(),
            completeness: zeros.clone(),
            fscore: zeros,
        });
    }
    let c = compare_surfaces(predicted, truth, &THRESHOLDS_M)?;
    let each = |f: fn(&ThresholdScores) -> f32| c.thresholds.iter().map(|s| f(s) as f64).collect();
    Ok(ReconstructionMetrics {
        predicted_points: predicted.len(),
        chamfer_mm: Some(1e3 * c.chamfer() as f64),
        thresholds_mm,
        accuracy: each(|s| s.precision),
        completeness: each(|s| s.recall),
        fscore: each(|s| s.fscore),
    })
}

/// Labels each point with the index of the nearest true surface within `max_distance` (m), or
/// `None` (desk, background, floaters). `surfaces[i]` is a dense sample of object i's surface.
pub fn label_points(points: &[Vec3], surfaces: &[Vec<Vec3>], max_distance: f32) -> anyhow::Result<Vec<Option<usize>>> {
    let mut all = Vec::new();
    let mut owner = Vec::new();
    for (i, s) in surfaces.iter().enumerate() {
        all.extend_from_slice(s);
        owner.extend(std::iter::repeat_n(i, s.len()));
    }
    if all.is_empty() {
        return Ok(vec![None; points.len()]);
    }
    let index = NeighbourIndex::build(&all)?;
    Ok(points.iter().map(|&p| index.knn(p, 1).first().filter(|n| n.distance <= max_distance).map(|n| owner[n.index])).collect())
}

/// Intersection over union of two index sets.
pub fn iou(a: &[usize], b: &[usize]) -> f64 {
    let sa: std::collections::HashSet<usize> = a.iter().copied().collect();
    let sb: std::collections::HashSet<usize> = b.iter().copied().collect();
    let inter = sa.intersection(&sb).count();
    let union = sa.len() + sb.len() - inter;
    if union == 0 { 0.0 } else { inter as f64 / union as f64 }
}

/// Smallest absolute difference between two angles (rad) modulo `period` (rad), in [0, period/2].
pub fn angle_error(a: f32, b: f32, period: f32) -> f32 {
    let d = (a - b).rem_euclid(period);
    d.min(period - d)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sphere(n: usize, r: f32, c: Vec3) -> Vec<Vec3> {
        // Fibonacci sphere: near-uniform points.
        let golden = std::f32::consts::PI * (3.0 - 5f32.sqrt());
        (0..n)
            .map(|i| {
                let z = 1.0 - 2.0 * (i as f32 + 0.5) / n as f32;
                let s = (1.0 - z * z).sqrt();
                c + r * Vec3::new(s * (golden * i as f32).cos(), s * (golden * i as f32).sin(), z)
            })
            .collect()
    }

    #[test]
    fn identical_sets_are_perfect() {
        let s = sphere(2000, 0.05, Vec3::ZERO);
        let m = reconstruction(&s, &s).unwrap();
        assert_eq!(m.chamfer_mm, Some(0.0));
        assert!(m.accuracy.iter().chain(&m.completeness).chain(&m.fscore).all(|&x| x == 1.0));
    }

    #[test]
    fn concentric_spheres_have_the_radius_gap_as_chamfer() {
        let truth = sphere(20_000, 0.05, Vec3::ZERO);
        let pred = sphere(20_000, 0.053, Vec3::ZERO);
        let m = reconstruction(&pred, &truth).unwrap();
        let c = m.chamfer_mm.unwrap();
        assert!((c - 3.0).abs() < 0.3, "chamfer {c} mm, expected ≈ 3 mm");
        assert!(m.accuracy[0] < 0.01 && m.accuracy[1] > 0.99, "{:?}", m.accuracy);
    }

    #[test]
    fn a_half_reconstruction_is_half_complete_and_fully_accurate() {
        let truth = sphere(20_000, 0.05, Vec3::ZERO);
        let half: Vec<Vec3> = truth.iter().copied().filter(|p| p.z > 0.0).collect();
        let m = reconstruction(&half, &truth).unwrap();
        assert_eq!(m.accuracy[1], 1.0);
        // The lower half is complete within τ of the equator: a band of height τ, share τ / 2r.
        for (k, t) in THRESHOLDS_M.iter().enumerate() {
            let expected = 0.5 + t / (2.0 * 0.05);
            assert!((m.completeness[k] - expected as f64).abs() < 0.015, "τ = {t}: {:?}, expected {expected}", m.completeness);
        }
    }

    #[test]
    fn empty_prediction_scores_zero_without_chamfer() {
        let m = reconstruction(&[], &sphere(100, 0.05, Vec3::ZERO)).unwrap();
        assert_eq!(m.chamfer_mm, None);
        assert_eq!(m.completeness, vec![0.0, 0.0]);
    }

    #[test]
    fn labels_follow_the_nearest_surface() {
        let a = sphere(1000, 0.03, Vec3::new(-0.1, 0.0, 0.0));
        let b = sphere(1000, 0.03, Vec3::new(0.1, 0.0, 0.0));
        let pts = [Vec3::new(-0.07, 0.0, 0.0), Vec3::new(0.13, 0.0, 0.0), Vec3::new(0.0, 0.5, 0.0)];
        assert_eq!(label_points(&pts, &[a, b], 0.01).unwrap(), vec![Some(0), Some(1), None]);
    }

    #[test]
    fn iou_and_angles() {
        assert!((iou(&[1, 2, 3], &[2, 3, 4]) - 0.5).abs() < 1e-12);
        assert!((angle_error(0.1, std::f32::consts::TAU - 0.1, std::f32::consts::TAU) - 0.2).abs() < 1e-5);
        let sixty = std::f32::consts::FRAC_PI_3;
        assert!(angle_error(0.05, sixty - 0.05, sixty) < 0.1 + 1e-5);
    }
}
