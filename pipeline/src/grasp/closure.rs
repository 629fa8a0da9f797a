//! Two-contact force closure with Coulomb friction, as GraspNet-1Billion scores its labels.
//!
//! Two point contacts with friction coefficient μ are in force closure when the line joining them
//! lies inside both friction cones (Nguyen 1988; Dex-Net's `PointGraspMetrics3D.force_closure`):
//! with θᵢ the angle between contact i's normal and the line to the other contact,
//! θᵢ ≤ atan μ for both. The smallest sufficient coefficient is therefore
//! μ* = max(tan θ₁, tan θ₂). The normal's sign is ignored (|cos θ|), as Dex-Net does with
//! `use_abs_value`, because normals estimated from a cloud have no reliable orientation.
//!
//! GraspNet tests μ on the grid 0.1, 0.2, …, 1.0 ([`MU_GRID`]); μ_min is the smallest grid value
//! ≥ μ* and the grasp's score is 1.1 − μ_min, so scores lie in {0.1, …, 1.0}; a grasp that needs
//! μ > 1.0 is not in force closure and is rejected.
use glam::Vec3;

/// GraspNet-1Billion's friction grid for labels: 0.1 to 1.0 in steps of 0.1.
pub const MU_GRID: [f32; 10] = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0];

/// The smallest friction coefficient μ* = max(tan θ₁, tan θ₂) that puts two contacts
/// (`p1`, `n1`) and (`p2`, `n2`) in force closure (see the module docs). Points in any frame,
/// normals need not be unit or oriented. `None` when the contacts coincide or a normal is zero.
pub fn required_friction(p1: Vec3, n1: Vec3, p2: Vec3, n2: Vec3) -> Option<f32> {
    let line = p2 - p1;
    let len = line.length();
    if len < 1e-6 || n1.length_squared() < 1e-12 || n2.length_squared() < 1e-12 {
        return None;
    }
    let dir = line / len;
    let tan_of = |n: Vec3| {
        let cos = n.normalize().dot(dir).abs().min(1.0);
        let sin = (1.0 - cos * cos).max(0.0).sqrt();
        if cos <= 1e-9 { f32::INFINITY } else { sin / cos }
    };
    Some(tan_of(n1).max(tan_of(n2)))
}

/// The smallest value of `grid` (ascending) that is ≥ `mu_required`, with a 1e-6 tolerance so that
/// an analytic tan θ equal to a grid value lands on it; `None` above the grid.
pub fn quantise_mu(mu_required: f32, grid: &[f32]) -> Option<f32> {
    grid.iter().copied().find(|&m| mu_required <= m + 1e-6)
}

/// GraspNet's score of a grasp whose contacts need `mu_min`: 1.1 − μ_min, computed in f64 and
/// rounded to 1e-6, so that it is the f32 nearest the decimal (0.7, not 0.70000005).
pub fn score_from_mu(mu_min: f32) -> f32 {
    ((1.1 - mu_min as f64) * 1e6).round() as f32 / 1e6
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn antipodal_contacts_need_no_friction() {
        let mu = required_friction(Vec3::new(0.0, -0.03, 0.0), Vec3::NEG_Y, Vec3::new(0.0, 0.03, 0.0), Vec3::Y).unwrap();
        assert!(mu < 1e-6);
        assert_eq!(quantise_mu(mu, &MU_GRID), Some(0.1));
        assert!((score_from_mu(0.1) - 1.0).abs() < 1e-6);
    }

    #[test]
    fn tilted_normals_need_tan_theta() {
        for deg in [5.0f32, 17.0, 30.0, 40.0, 44.0] {
            let t = deg.to_radians();
            // Left normal tilted by θ, right normal exact; sign flipped to check |cos|.
            let n1 = Vec3::new(t.sin(), -t.cos(), 0.0);
            let mu = required_friction(Vec3::new(0.0, -0.02, 0.0), -n1, Vec3::new(0.0, 0.02, 0.0), Vec3::Y).unwrap();
            assert!((mu - t.tan()).abs() < 1e-5, "θ = {deg}°: μ* = {mu}, tan θ = {}", t.tan());
            let q = quantise_mu(mu, &MU_GRID).unwrap();
            assert!(q >= t.tan() - 1e-6 && q - 0.1 < t.tan(), "grid value {q} for tan θ = {}", t.tan());
        }
        // Both tilted: the larger angle decides.
        let a = 10f32.to_radians();
        let b = 35f32.to_radians();
        let mu = required_friction(
            Vec3::ZERO,
            Vec3::new(a.sin(), -a.cos(), 0.0),
            Vec3::new(0.0, 0.05, 0.0),
            Vec3::new(0.0, b.cos(), b.sin()),
        )
        .unwrap();
        assert!((mu - b.tan()).abs() < 1e-5);
    }

    #[test]
    fn contact_line_tilt_counts_like_normal_tilt() {
        // Normals exactly along ±y but the contacts offset along x: the line is tilted by θ.
        let t = 25f32.to_radians();
        let p2 = Vec3::new(0.04 * t.tan(), 0.04, 0.0);
        let mu = required_friction(Vec3::ZERO, Vec3::NEG_Y, p2, Vec3::Y).unwrap();
        assert!((mu - t.tan()).abs() < 1e-5);
        assert_eq!(quantise_mu(mu, &MU_GRID), Some(0.5));
    }

    #[test]
    fn beyond_the_grid_is_no_force_closure() {
        let t = 50f32.to_radians();
        let mu = required_friction(Vec3::ZERO, Vec3::new(t.sin(), t.cos(), 0.0), Vec3::Y * 0.03, Vec3::Y).unwrap();
        assert!(mu > 1.0);
        assert_eq!(quantise_mu(mu, &MU_GRID), None);
        assert!(required_friction(Vec3::ZERO, Vec3::Y, Vec3::ZERO, Vec3::Y).is_none());
        assert_eq!(quantise_mu(0.3, &MU_GRID), Some(0.3));
    }
}
