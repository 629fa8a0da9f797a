//! The desk plane P_desk: a seeded RANSAC fit refined by least squares (PCA) on its inliers.
//!
//! The plane is `n · p + d = 0` in the cloud's frame (m), with `n` a unit normal oriented *up*:
//! towards the side of the plane whose off-plane points (within `orientation_reach`) lie farther
//! from it in sum (the objects stand on the desk and rise from it, so that is their side); when
//! no point lies off the plane, towards `+z` of the cloud frame. Heights above the desk are `n · p + d`.
//!
//! The desk frame (see [`DeskPlane::cloud_from_desk`]) has its origin at the foot of the
//! perpendicular from the cloud frame's origin onto the plane, `z = n`, `x` the cloud frame's
//! `x` axis projected onto the plane (its `y` axis when `x` is nearly normal to the plane), and
//! `y = z × x`. Footprints are the `(x, y)` coordinates of points in this frame, m. For a world
//! cloud whose desk top is `z = 0`, the desk frame is the world frame.
use crate::cloud::local_pca;
use crate::error::{PipelineError, Result};
use glam::{Mat3, Quat, Vec2, Vec3};
use scenes::Pose;
use serde::Serialize;

/// Parameters of the RANSAC desk fit.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlaneConfig {
    /// Seed of the hypothesis draws (default 0).
    pub seed: u64,
    /// Hypotheses tried (default 300).
    pub iterations: usize,
    /// Inlier distance from the plane, m (default 0.004).
    pub threshold: f32,
    /// Points used to score hypotheses (a seeded subset of the cloud; default 20 000).
    pub score_points: usize,
    /// Fraction of the cloud the plane must hold to be accepted (default 0.1).
    pub min_fraction: f32,
    /// Inliers the plane must hold to be accepted (default 50).
    pub min_inliers: usize,
    /// Least-squares refinement rounds on the inliers (default 3).
    pub refine_rounds: usize,
    /// Off-plane points vote for the side the normal faces with their distance, up to this, m
    /// (default 0.5).
    pub orientation_reach: f32,
}

impl Default for PlaneConfig {
    fn default() -> Self {
        PlaneConfig {
            seed: 0,
            iterations: 300,
            threshold: 0.004,
            score_points: 20_000,
            min_fraction: 0.1,
            min_inliers: 50,
            refine_rounds: 3,
            orientation_reach: 0.5,
        }
    }
}

/// The fitted desk plane `n · p + d = 0` (cloud frame, m).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
pub struct DeskPlane {
    /// Unit normal, oriented up (see the module documentation).
    pub normal: Vec3,
    /// Offset `d`, m: the plane is `normal · p + d = 0`.
    pub offset: f32,
    /// Points within the inlier threshold of the refined plane.
    pub inliers: usize,
    /// RMS distance of the inliers to the plane, m.
    pub rms: f32,
    /// Desk frame → cloud frame (see the module documentation).
    pub cloud_from_desk: Pose,
}

/// Counter-based uniform integer in `[0, n)` (SplitMix64 finaliser over seed and counters).
pub(crate) fn draw(seed: u64, a: u64, b: u64, n: usize) -> usize {
    let mut z = seed ^ a.wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ b.wrapping_mul(0xc2b2_ae3d_27d4_eb4f);
    for _ in 0..2 {
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^= z >> 31;
    }
    ((z >> 11) as f64 / (1u64 << 53) as f64 * n as f64) as usize % n.max(1)
}

impl DeskPlane {
    /// A plane from a unit normal (oriented as given) and offset, with its desk frame.
    pub fn new(normal: Vec3, offset: f32, inliers: usize, rms: f32) -> Self {
        let n = normal.normalize();
        let x = {
            let px = Vec3::X - n * n.x;
            if px.length() > 0.3 { px.normalize() } else { (Vec3::Y - n * n.y).normalize() }
        };
        let y = n.cross(x);
        let rotation = Quat::from_mat3(&Mat3::from_cols(x, y, n)).normalize();
        DeskPlane { normal: n, offset, inliers, rms, cloud_from_desk: Pose { rotation, translation: -offset * n } }
    }
    /// Signed height of `p` above the plane, m.
    pub fn height(&self, p: Vec3) -> f32 {
        self.normal.dot(p) + self.offset
    }
    /// `p` (cloud frame) in the desk frame, m.
    pub fn to_desk(&self, p: Vec3) -> Vec3 {
        self.cloud_from_desk.inverse().transform_point(p)
    }
    /// The footprint of `p`: its `(x, y)` in the desk frame, m.
    pub fn footprint(&self, p: Vec3) -> Vec2 {
        self.to_desk(p).truncate()
    }
    /// The point of the plane with desk coordinates `q`, in the cloud frame, m.
    pub fn from_footprint(&self, q: Vec2) -> Vec3 {
        self.cloud_from_desk.transform_point(q.extend(0.0))
    }
}

/// Fits the desk plane to `points` (cloud frame, m). Fails with [`PipelineError::EmptyCloud`]
/// on no points and [`PipelineError::NoPlane`] when the best plane holds too few inliers.
pub fn fit_desk_plane(points: &[Vec3], config: &PlaneConfig) -> Result<DeskPlane> {
    let n = points.len();
    if n == 0 {
        return Err(PipelineError::EmptyCloud { what: "desk plane fit".into() });
    }
    if config.threshold.is_nan() || config.threshold <= 0.0 || config.iterations == 0 {
        return Err(PipelineError::invalid("plane config", "threshold must be positive and iterations at least 1"));
    }
    let needed = config.min_inliers.max((config.min_fraction * n as f32).ceil() as usize).max(3);
    if n < 3 {
        return Err(PipelineError::NoPlane { points: n, best_inliers: 0, needed });
    }
    let subset: Vec<Vec3> = if n <= config.score_points {
        points.to_vec()
    } else {
        (0..config.score_points).map(|i| points[draw(config.seed, 1, i as u64, n)]).collect()
    };
    let t = config.threshold;
    let mut best: Option<(usize, Vec3, f32)> = None;
    for it in 0..config.iterations {
        let (i, j, k) = (
            draw(config.seed, 2, 3 * it as u64, n),
            draw(config.seed, 2, 3 * it as u64 + 1, n),
            draw(config.seed, 2, 3 * it as u64 + 2, n),
        );
        let (a, b, c) = (points[i], points[j], points[k]);
        let cross = (b - a).cross(c - a);
        let scale = (b - a).length() * (c - a).length();
        if !(cross.length() > 1e-3 * scale && scale > 0.0) {
            continue; // degenerate (repeated or collinear) sample
        }
        let nrm = cross.normalize();
        let d = -nrm.dot(a);
        let count = subset.iter().filter(|p| (nrm.dot(**p) + d).abs() <= t).count();
        if best.is_none_or(|(c, _, _)| count > c) {
            best = Some((count, nrm, d));
        }
    }
    let Some((_, mut nrm, mut d)) = best else {
        return Err(PipelineError::NoPlane { points: n, best_inliers: 0, needed });
    };
    let inliers_of =
        |nrm: Vec3, d: f32| -> Vec<Vec3> { points.iter().copied().filter(|p| (nrm.dot(*p) + d).abs() <= t).collect() };
    let mut inl = inliers_of(nrm, d);
    for _ in 0..config.refine_rounds {
        let Some(pca) = local_pca(inl.iter().copied()) else { break };
        let cand = if pca.axes[0].dot(nrm) < 0.0 { -pca.axes[0] } else { pca.axes[0] };
        let cand_d = -cand.dot(pca.centroid);
        let next = inliers_of(cand, cand_d);
        if next.len() < 3 {
            break;
        }
        (nrm, d, inl) = (cand, cand_d, next);
    }
    if inl.len() < needed {
        return Err(PipelineError::NoPlane { points: n, best_inliers: inl.len(), needed });
    }
    // A plane must be two-dimensional: reject inlier sets that are a line (or a point).
    if let Some(pca) = local_pca(inl.iter().copied())
        && pca.eigenvalues[1] < (10.0 * t) * (10.0 * t) * 1e-2
    {
        return Err(PipelineError::NoPlane { points: n, best_inliers: 0, needed });
    }
    // Off-plane points vote with their distance from it: objects rise up to their height above
    // the desk, while a depth sensor's ghosts through glass (the desk seen by refraction) lie a
    // few millimetres below it, and can outnumber the objects' points (seed 3 of the default
    // preset: 1840 below against 1798 above, but 28 m against 120 m of distance).
    let (mut above, mut below) = (0f64, 0f64);
    for p in points {
        let h = nrm.dot(*p) + d;
        if h > t && h <= config.orientation_reach {
            above += h as f64;
        } else if h < -t && h >= -config.orientation_reach {
            below -= h as f64;
        }
    }
    if below > above || (below == above && nrm.z < 0.0) {
        (nrm, d) = (-nrm, -d);
    }
    let rms = (inl.iter().map(|p| (nrm.dot(*p) + d).powi(2) as f64).sum::<f64>() / inl.len() as f64).sqrt() as f32;
    Ok(DeskPlane::new(nrm, d, inl.len(), rms))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tilted_plane_with_clutter_is_recovered_and_oriented_towards_the_clutter() {
        let normal = Vec3::new(0.1, -0.2, -1.0).normalize(); // pointing down: must be flipped
        let (u, v) = normal.any_orthonormal_pair();
        let mut pts = Vec::new();
        for i in 0..3000u64 {
            let a = draw(9, 0, i, 10_000) as f32 / 10_000.0 - 0.5;
            let b = draw(9, 1, i, 10_000) as f32 / 10_000.0 - 0.5;
            pts.push(u * a + v * b + normal * 0.2);
        }
        for i in 0..1000u64 {
            let a = draw(9, 2, i, 1000) as f32 / 1000.0 * 0.1;
            pts.push(u * 0.05 + normal * (0.2 + 0.01 + a)); // a column "above" along +normal
        }
        let p = fit_desk_plane(&pts, &PlaneConfig::default()).unwrap();
        // Clutter is on the +normal side, so the fitted normal is +normal.
        assert!(p.normal.dot(normal) > 0.99999, "{:?}", p.normal);
        assert!((p.height(normal * 0.2)).abs() < 1e-5);
        assert_eq!(p.inliers, 3000);
        let q = p.footprint(u * 0.1 + normal * 0.3);
        assert!((p.from_footprint(q) - (u * 0.1 + normal * 0.2)).length() < 1e-5);
    }

    /// A depth sensor's ghosts through glass, more points than the object but a few millimetres
    /// under the desk, do not turn the desk upside down: the object rises farther.
    #[test]
    fn ghosts_under_the_desk_outnumbering_an_object_do_not_flip_it() {
        let mut pts: Vec<Vec3> = (0..3000u64)
            .map(|i| Vec3::new(draw(5, 0, i, 1000) as f32 / 1000.0 - 0.5, draw(5, 1, i, 1000) as f32 / 1000.0 - 0.5, 0.0))
            .collect();
        for i in 0..1000u64 {
            let h = 0.01 + 0.1 * draw(5, 2, i, 1000) as f32 / 1000.0;
            pts.push(Vec3::new(0.05, 0.05 + 0.02 * draw(5, 3, i, 1000) as f32 / 1000.0, h)); // an object's side
            pts.push(Vec3::new(-0.1, 0.1 + 0.02 * draw(5, 4, i, 1000) as f32 / 1000.0, -0.005 - 0.004 * (h - 0.01) * 10.0));
        }
        for i in 0..200u64 {
            pts.push(Vec3::new(-0.12, 0.1 + 0.02 * draw(5, 5, i, 1000) as f32 / 1000.0, -0.006)); // more ghosts
        }
        let p = fit_desk_plane(&pts, &PlaneConfig::default()).unwrap();
        assert!(p.normal.z > 0.9999, "{:?}", p.normal);
    }

    #[test]
    fn no_plane_in_a_volume_and_no_points() {
        let pts: Vec<Vec3> = (0..5000u64)
            .map(|i| Vec3::new(draw(3, 0, i, 1000) as f32, draw(3, 1, i, 1000) as f32, draw(3, 2, i, 1000) as f32) * 3e-4)
            .collect();
        assert!(matches!(fit_desk_plane(&pts, &PlaneConfig::default()), Err(PipelineError::NoPlane { .. })));
        assert!(matches!(fit_desk_plane(&[], &PlaneConfig::default()), Err(PipelineError::EmptyCloud { .. })));
    }
}
