//! The Universal Robots UR3e: its published Denavit–Hartenberg kinematics, joint and speed
//! limits, the home pose, forward kinematics and the closed-form inverse kinematics (all up to
//! eight solutions). The MuJoCo model of the arm (links, masses, torque limits, actuators) is
//! `twin/models/ur3e/`; the twin's tests check that its kinematics are this chain's.
//!
//! # Frames
//! `base` is DH frame 0 of the arm: origin on the base joint axis at the mounting face, z up along
//! joint 1. `flange` is DH frame 6: origin at the centre of the tool flange, z out of the flange.
//! Joint angles are in radians with UR's zero (the arm stretched out horizontally along −x of the
//! base frame, because a2 and a3 are negative).
//!
//! # Sources of the figures
//! - DH parameters: Universal Robots, "DH parameters for calculations of kinematics and
//!   dynamics" (UR support article, table for the UR3e; its masses and centres of mass are in
//!   the model's `ur3e_body.xml`).
//! - Joint ranges: UR3e technical specifications ("working range ±360° on all joints"); the elbow
//!   is held to ±180° here, which is what the arm's own geometry allows without folding into
//!   itself.
//! - Speed limits: UR3e specifications (base, shoulder, elbow 180 °/s; wrists 360 °/s).
//!
//! # Inverse kinematics
//! The UR arm has three parallel middle axes (joints 2, 3, 4) and a spherical-like wrist offset,
//! which gives a closed form (after K. P. Hawkins, "Analytic inverse kinematics for the Universal
//! Robots UR-5/UR-10 arms", 2013): θ1 from the wrist-centre position (two branches: shoulder
//! left/right), θ5 from the flange position across the shoulder plane (two branches: wrist
//! up/down), θ6 from the orientation, then a planar two-link problem for θ2, θ3 (two branches:
//! elbow up/down) and θ4 from the remaining planar rotation.
use glam::{DMat3, DMat4, DVec3};

/// DH offset along z of joint 1 (base to shoulder height), m.
pub const D1: f64 = 0.15185;
/// DH length of the upper arm (along x of frame 1), m.
pub const A2: f64 = -0.24355;
/// DH length of the forearm, m.
pub const A3: f64 = -0.2132;
/// DH offset of wrist 1, m.
pub const D4: f64 = 0.13105;
/// DH offset of wrist 2, m.
pub const D5: f64 = 0.08535;
/// DH offset of wrist 3 (to the flange face), m.
pub const D6: f64 = 0.0921;

/// DH link lengths `a` per joint, m.
pub const DH_A: [f64; 6] = [0.0, A2, A3, 0.0, 0.0, 0.0];
/// DH offsets `d` per joint, m.
pub const DH_D: [f64; 6] = [D1, 0.0, 0.0, D4, D5, D6];
/// DH twists `α` per joint, rad.
pub const DH_ALPHA: [f64; 6] =
    [std::f64::consts::FRAC_PI_2, 0.0, 0.0, std::f64::consts::FRAC_PI_2, -std::f64::consts::FRAC_PI_2, 0.0];

/// Joint position limits, rad (±2π; elbow ±π, see the module notes).
pub const JOINT_LIMITS: [[f64; 2]; 6] = {
    use std::f64::consts::{PI, TAU};
    [[-TAU, TAU], [-TAU, TAU], [-PI, PI], [-TAU, TAU], [-TAU, TAU], [-TAU, TAU]]
};
/// Joint speed limits, rad/s.
pub const SPEED_LIMITS: [f64; 6] = {
    use std::f64::consts::PI;
    [PI, PI, PI, 2.0 * PI, 2.0 * PI, 2.0 * PI]
};

/// The home configuration, rad: shoulder lifted, elbow bent, the flange pointing straight down
/// in front of the base (in the base frame's −x half, where θ1 = 0 reaches).
pub const HOME: [f64; 6] = {
    use std::f64::consts::FRAC_PI_2;
    // θ2 + θ3 + θ4 = −π/2 keeps the flange axis vertical; the flange sits 0.20 m in front of the
    // base axis, 0.37 m above the mounting face.
    [0.0, -1.9, 1.5, -FRAC_PI_2 + 0.4, -FRAC_PI_2, 0.0]
};

/// One DH transform `Rz(θ) Tz(d) Tx(a) Rx(α)` (frame i−1 → frame i).
pub fn dh_transform(theta: f64, d: f64, a: f64, alpha: f64) -> DMat4 {
    let (st, ct) = theta.sin_cos();
    let (sa, ca) = alpha.sin_cos();
    DMat4::from_cols_array(&[
        ct,
        st,
        0.0,
        0.0, //
        -st * ca,
        ct * ca,
        sa,
        0.0, //
        st * sa,
        -ct * sa,
        ca,
        0.0, //
        a * ct,
        a * st,
        d,
        1.0,
    ])
}

/// Forward kinematics: `base_from_flange` for joint angles `q` (rad).
pub fn forward(q: &[f64; 6]) -> DMat4 {
    (0..6).fold(DMat4::IDENTITY, |t, i| t * dh_transform(q[i], DH_D[i], DH_A[i], DH_ALPHA[i]))
}

/// Forward kinematics of every DH frame: `base_from_frame[i]` for i = 1..=6 (index 0 = frame 1).
pub fn forward_frames(q: &[f64; 6]) -> [DMat4; 6] {
    let mut out = [DMat4::IDENTITY; 6];
    let mut t = DMat4::IDENTITY;
    for i in 0..6 {
        t *= dh_transform(q[i], DH_D[i], DH_A[i], DH_ALPHA[i]);
        out[i] = t;
    }
    out
}

/// Wraps an angle into (−π, π].
pub fn wrap_angle(a: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    let mut r = a.rem_euclid(TAU);
    if r > PI {
        r -= TAU;
    }
    r
}

/// True when every joint of `q` lies within [`JOINT_LIMITS`].
pub fn within_limits(q: &[f64; 6]) -> bool {
    q.iter().zip(JOINT_LIMITS.iter()).all(|(v, [lo, hi])| (*lo..=*hi).contains(v))
}

/// All closed-form inverse-kinematics solutions for `base_from_flange` (rigid; m, rad), each
/// joint wrapped into (−π, π]. Up to eight; fewer near the workspace boundary, none when the
/// pose is out of reach. At a wrist singularity (sin θ5 ≈ 0), θ6 is set to `q6_hint`.
pub fn inverse(base_from_flange: &DMat4, q6_hint: f64) -> Vec<[f64; 6]> {
    let t = base_from_flange;
    let r = DMat3::from_mat4(*t);
    let p = t.w_axis.truncate();
    let x6 = r.x_axis;
    let y6 = r.y_axis;
    let z6 = r.z_axis;
    // Wrist-centre (frame 5 origin) position.
    let p5 = p - D6 * z6;
    let rho = (p5.x * p5.x + p5.y * p5.y).sqrt();
    let mut out = Vec::with_capacity(8);
    if rho < D4 - 1e-12 {
        return out;
    }
    let phi = p5.y.atan2(p5.x);
    let psi = (D4 / rho).clamp(-1.0, 1.0).acos();
    for s1 in [1.0, -1.0] {
        let q1 = phi + s1 * psi + std::f64::consts::FRAC_PI_2;
        let (sn1, cs1) = q1.sin_cos();
        let c5 = (p.x * sn1 - p.y * cs1 - D4) / D6;
        if c5.abs() > 1.0 + 1e-9 {
            continue;
        }
        let a5 = c5.clamp(-1.0, 1.0).acos();
        for s5 in [1.0, -1.0] {
            let q5 = s5 * a5;
            let sin5 = q5.sin();
            let q6 = if sin5.abs() < 1e-9 {
                q6_hint
            } else {
                // X̂₆₀ and Ŷ₆₀ (frame 0's axes seen from frame 6) are the first two rows of R.
                let num = -y6.x * sn1 + y6.y * cs1;
                let den = x6.x * sn1 - x6.y * cs1;
                (num / sin5).atan2(den / sin5)
            };
            // Frame 1 → frame 4: T14 = T01⁻¹ T06 T56⁻¹ T45⁻¹.
            let t01 = dh_transform(q1, DH_D[0], DH_A[0], DH_ALPHA[0]);
            let t45 = dh_transform(q5, DH_D[4], DH_A[4], DH_ALPHA[4]);
            let t56 = dh_transform(q6, DH_D[5], DH_A[5], DH_ALPHA[5]);
            let t14 = t01.inverse() * *t * t56.inverse() * t45.inverse();
            let p14 = t14.w_axis.truncate();
            // Frame 3 origin in frame 1: frame 4's origin minus d4 along z (parallel axes).
            let p13 = p14 - DVec3::new(0.0, 0.0, D4);
            let l2 = p13.x * p13.x + p13.y * p13.y;
            let c3 = (l2 - A2 * A2 - A3 * A3) / (2.0 * A2 * A3);
            if c3.abs() > 1.0 + 1e-9 {
                continue;
            }
            let a3 = c3.clamp(-1.0, 1.0).acos();
            for s3 in [1.0, -1.0] {
                let q3 = s3 * a3;
                let q2 = p13.y.atan2(p13.x) - (A3 * q3.sin()).atan2(A2 + A3 * q3.cos());
                let q234 = t14.x_axis.y.atan2(t14.x_axis.x);
                let q4 = q234 - q2 - q3;
                out.push([wrap_angle(q1), wrap_angle(q2), wrap_angle(q3), wrap_angle(q4), wrap_angle(q5), wrap_angle(q6)]);
            }
        }
    }
    out
}

/// Among the 2π-equivalents of each joint of `q`, the one nearest `reference` that stays within
/// [`JOINT_LIMITS`]; `None` when some joint has no equivalent within its limits.
pub fn nearest_equivalent(q: &[f64; 6], reference: &[f64; 6]) -> Option<[f64; 6]> {
    use std::f64::consts::TAU;
    let mut out = [0.0; 6];
    for i in 0..6 {
        let [lo, hi] = JOINT_LIMITS[i];
        let base = q[i] + TAU * ((reference[i] - q[i]) / TAU).round();
        out[i] = [base, base - TAU, base + TAU]
            .into_iter()
            .filter(|v| (lo..=hi).contains(v))
            .min_by(|a, b| (a - reference[i]).abs().total_cmp(&(b - reference[i]).abs()))?;
    }
    Some(out)
}

/// Distance between two configurations used to rank IK solutions: the largest joint step
/// weighted by the joint's speed limit, s (time to move there at full speed).
pub fn travel_time(a: &[f64; 6], b: &[f64; 6]) -> f64 {
    (0..6).map(|i| (a[i] - b[i]).abs() / SPEED_LIMITS[i]).fold(0.0, f64::max)
}

/// Every IK solution for `base_from_flange`, each moved to its 2π-equivalent nearest
/// `reference` within limits, sorted by [`travel_time`] from `reference`.
pub fn solutions_near(base_from_flange: &DMat4, reference: &[f64; 6]) -> Vec<[f64; 6]> {
    let mut sols: Vec<[f64; 6]> =
        inverse(base_from_flange, reference[5]).iter().filter_map(|q| nearest_equivalent(q, reference)).collect();
    sols.sort_by(|a, b| travel_time(a, reference).total_cmp(&travel_time(b, reference)));
    sols
}

#[cfg(test)]
mod tests {
    use super::*;
    use scenes::rng::Stream;

    fn max_abs_diff(a: &DMat4, b: &DMat4) -> f64 {
        a.to_cols_array().iter().zip(b.to_cols_array().iter()).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
    }

    #[test]
    fn zero_pose_matches_the_published_geometry() {
        // At q = 0 the arm lies along −x (a2, a3 < 0): flange at x = a2 + a3, y = −(d4 + d6),
        // z = d1 − d5.
        let t = forward(&[0.0; 6]);
        let p = t.w_axis.truncate();
        assert!((p - DVec3::new(A2 + A3, -(D4 + D6), D1 - D5)).length() < 1e-12, "{p}");
    }

    #[test]
    fn fk_of_ik_is_the_pose_for_random_reachable_poses() {
        let mut rng = Stream::new(3, "ik-test");
        let mut checked = 0;
        for _ in 0..500 {
            let q: [f64; 6] = std::array::from_fn(|i| rng.range(JOINT_LIMITS[i][0].max(-3.1), JOINT_LIMITS[i][1].min(3.1)));
            let target = forward(&q);
            let sols = inverse(&target, 0.0);
            assert!(!sols.is_empty(), "no IK solution for a pose produced by FK, q = {q:?}");
            let mut found = false;
            for s in &sols {
                assert!(within_limits(s), "{s:?} outside limits");
                let err = max_abs_diff(&forward(s), &target);
                assert!(err < 1e-6, "FK(IK(T)) differs by {err} for q = {q:?}, solution {s:?}");
                found |= (0..6).all(|i| wrap_angle(s[i] - q[i]).abs() < 1e-6);
            }
            // Away from singularities the generating configuration is among the solutions.
            if q[4].sin().abs() > 0.05 {
                assert!(found, "q = {q:?} not among {sols:?}");
                checked += 1;
            }
        }
        assert!(checked > 400);
    }

    #[test]
    fn a_generic_pose_has_eight_distinct_solutions() {
        let q = [0.3, -1.7, 2.0, -1.4, -1.3, 0.4];
        let sols = inverse(&forward(&q), 0.0);
        assert_eq!(sols.len(), 8);
        for (i, a) in sols.iter().enumerate() {
            for b in &sols[i + 1..] {
                assert!((0..6).any(|k| wrap_angle(a[k] - b[k]).abs() > 1e-4));
            }
        }
    }

    #[test]
    fn poses_out_of_reach_have_no_solution() {
        let t = DMat4::from_translation(DVec3::new(0.8, 0.0, 0.3));
        assert!(inverse(&t, 0.0).is_empty());
    }

    #[test]
    fn nearest_equivalent_respects_limits() {
        let q = [3.0, 0.0, 3.0, 0.0, 0.0, -3.0];
        let r = [-3.0, 0.0, -3.0, 0.0, 0.0, 3.0];
        let e = nearest_equivalent(&q, &r).unwrap();
        assert!((e[0] - (3.0 - std::f64::consts::TAU)).abs() < 1e-12);
        // The elbow may not wrap past ±π.
        assert_eq!(e[2], 3.0);
        assert!((e[5] - (-3.0 + std::f64::consts::TAU)).abs() < 1e-12);
        assert!(within_limits(&e));
    }

    #[test]
    fn home_points_the_flange_down() {
        let t = forward(&HOME);
        let z = t.z_axis.truncate();
        assert!(z.dot(DVec3::NEG_Z) > 0.999, "flange z = {z}");
        assert!(within_limits(&HOME));
    }
}
