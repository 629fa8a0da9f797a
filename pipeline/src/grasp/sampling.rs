//! Candidate sampling in GraspNet's manner: seed points by farthest point sampling, approach views
//! on a Fibonacci sphere, in-plane angles and depths.
use glam::Vec3;

/// Farthest point sampling: `k` indices into `points` (fewer when there are fewer points). Starts
/// from the point farthest from the centroid, then repeatedly takes the point farthest from those
/// already chosen (ties to the lowest index), so it is deterministic and needs no seed.
pub fn farthest_point_sampling(points: &[Vec3], k: usize) -> Vec<usize> {
    if points.is_empty() || k == 0 {
        return Vec::new();
    }
    let centroid = points.iter().copied().sum::<Vec3>() / points.len() as f32;
    let argmax =
        |d: &[f32]| d.iter().enumerate().fold((0usize, f32::NEG_INFINITY), |b, (i, &v)| if v > b.1 { (i, v) } else { b }).0;
    let first = argmax(&points.iter().map(|p| p.distance_squared(centroid)).collect::<Vec<_>>());
    let mut chosen = vec![first];
    let mut dist: Vec<f32> = points.iter().map(|p| p.distance_squared(points[first])).collect();
    while chosen.len() < k.min(points.len()) {
        let next = argmax(&dist);
        if dist[next] <= 0.0 {
            break; // only duplicates remain
        }
        chosen.push(next);
        let q = points[next];
        for (d, p) in dist.iter_mut().zip(points) {
            *d = d.min(p.distance_squared(q));
        }
    }
    chosen
}

/// `n` unit view directions on a Fibonacci sphere, as GraspNet's `generate_views` (φ = (√5 − 1)/2,
/// zᵢ = (2i + 1)/n − 1). GraspNet approaches *along −view*, i.e. from the view point towards the
/// object; [`approach_directions`] returns those approaches.
pub fn fibonacci_views(n: usize) -> Vec<Vec3> {
    let phi = (5f64.sqrt() - 1.0) / 2.0;
    (0..n)
        .map(|i| {
            let z = (2.0 * i as f64 + 1.0) / n as f64 - 1.0;
            let r = (1.0 - z * z).max(0.0).sqrt();
            let a = 2.0 * std::f64::consts::PI * i as f64 * phi;
            Vec3::new((r * a.cos()) as f32, (r * a.sin()) as f32, z as f32)
        })
        .collect()
}

/// The approach directions (−view for each of the Fibonacci `views`, in their order) that point
/// against the outward normal `n_out` within `max_angle`, or along `down` (a unit vector) within
/// `top_angle` (rad): approach · (−n_out) ≥ cos max_angle or approach · down ≥ cos top_angle.
pub fn approach_directions(views: &[Vec3], n_out: Vec3, max_angle: f32, down: Vec3, top_angle: f32) -> Vec<Vec3> {
    let (c, c_top) = (max_angle.cos(), top_angle.cos());
    views.iter().map(|&v| -v).filter(|a| a.dot(-n_out) >= c || (top_angle > 0.0 && a.dot(down) >= c_top)).collect()
}

/// `n` in-plane angles evenly over [0, π) (the gripper is symmetric under a half turn), rad.
pub fn inplane_angles(n: usize) -> Vec<f32> {
    (0..n).map(|i| std::f32::consts::PI * i as f32 / n as f32).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fps_spreads_points() {
        // Points on a line 0..100: 3 samples must be both ends and the middle.
        let pts: Vec<Vec3> = (0..=100).map(|i| Vec3::new(i as f32, 0.0, 0.0)).collect();
        let mut s = farthest_point_sampling(&pts, 3);
        s.sort();
        assert_eq!(s, vec![0, 50, 100]);
        assert_eq!(farthest_point_sampling(&pts[..2], 5).len(), 2);
        assert!(farthest_point_sampling(&[], 5).is_empty());
        assert_eq!(farthest_point_sampling(&[Vec3::ONE; 4], 3).len(), 1);
    }

    #[test]
    fn views_are_unit_and_uniform() {
        let v = fibonacci_views(300);
        assert_eq!(v.len(), 300);
        assert!(v.iter().all(|d| (d.length() - 1.0).abs() < 1e-5));
        let mean = v.iter().copied().sum::<Vec3>() / 300.0;
        assert!(mean.length() < 0.01);
        // A 60° cone holds (1 − cos 60°)/2 = 25 % of a uniform sphere.
        let kept = approach_directions(&v, Vec3::Z, 60f32.to_radians(), Vec3::NEG_Z, 0.0);
        assert!((kept.len() as i32 - 75).abs() <= 3, "{} views kept", kept.len());
        assert!(kept.iter().all(|a| a.z <= -0.5 + 1e-6));
        // With a horizontal normal (+x) the views within 30° of straight down join those within
        // 60° of −x, each once.
        let side = approach_directions(&v, Vec3::X, 60f32.to_radians(), Vec3::NEG_Z, 30f32.to_radians());
        let top: Vec<_> = side.iter().filter(|a| a.dot(Vec3::NEG_X) < 0.5 - 1e-6).collect();
        assert!(!top.is_empty() && top.iter().all(|a| a.z <= -(30f32.to_radians().cos()) + 1e-6));
        let cone = v.iter().filter(|w| w.z >= 30f32.to_radians().cos()).count();
        let overlap = v.iter().filter(|w| w.z >= 30f32.to_radians().cos() && w.x >= 0.5).count();
        let base = approach_directions(&v, Vec3::X, 60f32.to_radians(), Vec3::NEG_Z, 0.0).len();
        assert_eq!(side.len(), base + cone - overlap);
    }

    #[test]
    fn angles_cover_half_a_turn() {
        let a = inplane_angles(12);
        assert_eq!(a.len(), 12);
        assert_eq!(a[0], 0.0);
        assert!((a[11] - 11.0 * std::f32::consts::PI / 12.0).abs() < 1e-6);
    }
}
