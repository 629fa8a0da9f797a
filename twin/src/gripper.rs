//! The Robotiq 2F-85 parallel gripper: dimensions, limits and how the model represents it.
//!
//! # Frame
//! The gripper frame is graspnetAPI's (see [`crate::grasp`]): origin at the centre of the
//! mounting face on the robot flange, x = approach (out of the flange, along the flange's z),
//! y = closing axis (from the left finger, at −y, to the right one), z = x × y. On the UR3e it is
//! mounted with x along the flange's z and y along the flange's y ([`FLANGE_FROM_GRIPPER`]).
//!
//! # Linkage
//! The real 2F-85 closes its fingers through a four-bar linkage per side driven by one motor.
//! The model represents it as two prismatic fingers (slide joints along ±y, 0 open to 42.5 mm
//! closed each) coupled by a joint equality constraint (right = left, so they stay symmetric
//! about the gripper axis as the parallel linkage does), and one force-limited position
//! actuator on a fixed tendon `closure = q_left + q_right` (the total closing travel). The
//! actuator's force acts on each finger with coefficient 1, so its force limit is the force
//! each pad presses with: the grip force. The linkage's small motion of the tips along the
//! approach while closing is not modelled.
//!
//! # Sources of the figures
//! - The geometry (stroke, fingertip distance, base, palm, finger links, pads) and the approach
//!   protocol (pre-grasp offset, preshape) are [`pipeline::grasp::robotiq`]'s, re-exported here:
//!   the grasp stage checks the gripper that this model executes.
//! - Grip force 20–235 N, closing speed 20–150 mm/s, mass 0.925 kg: Robotiq 2F-85/2F-140
//!   instruction manual, §6 specifications.
//! - Pad friction 0.8: dry rubber on glass, typical tables give 0.6–1.0 (Engineering ToolBox,
//!   "Friction and friction coefficients"); the lower middle is taken so that grasps are not
//!   flattered.
use glam::{DMat3, DMat4, DVec3};
pub use pipeline::grasp::robotiq::{
    APPROACH_DISTANCE, BASE_LENGTH, BASE_RADIUS, FINGER_THICKNESS, PAD_LENGTH, PAD_THICKNESS, PAD_WIDTH, PALM_HALF, PALM_X,
    PRESHAPE_MARGIN, STROKE, TIP_X, preshape_opening,
};

/// Travel of each finger from open to closed, m.
pub const FINGER_TRAVEL: f64 = 0.5 * STROKE;
/// Grip force limit, N, per pad (published range 20–235 N; a low setting, as for glass).
pub const GRIP_FORCE: f64 = 25.0;
/// Closing speed of the total opening, m/s (published 20–150 mm/s; the maximum).
pub const CLOSING_SPEED: f64 = 0.15;
/// Total mass, kg.
pub const MASS: f64 = 0.925;
/// Mass of one finger (linkage and pad), kg (estimate; the rest is the base).
pub const FINGER_MASS: f64 = 0.08;
/// Friction of the pads: sliding, torsional, rolling.
pub const PAD_FRICTION: [f64; 3] = [0.8, 0.005, 0.0001];

/// `flange_from_gripper`: gripper x along the flange's z, gripper y along the flange's y.
pub const FLANGE_FROM_GRIPPER: DMat4 = DMat4::from_cols(
    glam::DVec4::new(0.0, 0.0, 1.0, 0.0),
    glam::DVec4::new(0.0, 1.0, 0.0, 0.0),
    glam::DVec4::new(-1.0, 0.0, 0.0, 0.0),
    glam::DVec4::new(0.0, 0.0, 0.0, 1.0),
);

/// The gripper pose (`world_from_gripper`) that executes a graspnetAPI grasp: the fingertips at
/// `depth` past the grasp point along the approach.
pub fn world_from_gripper(rotation: &DMat3, translation: DVec3, depth: f64) -> DMat4 {
    let origin = translation - (TIP_X - depth) * rotation.x_axis;
    DMat4::from_mat3_translation(*rotation, origin)
}

/// Tendon setpoint (total closing travel, m) for an opening `width` between the pads.
pub fn closure_for_width(width: f64) -> f64 {
    (STROKE - width).clamp(0.0, STROKE)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mount_is_a_right_handed_rotation() {
        let r = DMat3::from_mat4(FLANGE_FROM_GRIPPER);
        assert!((r.determinant() - 1.0).abs() < 1e-12);
        assert_eq!(r * DVec3::X, DVec3::Z);
    }

    #[test]
    fn fingertips_reach_depth_past_the_grasp_point() {
        let r = DMat3::from_rotation_y(std::f64::consts::FRAC_PI_2); // approach along −z
        let t = DVec3::new(0.1, 0.2, 0.05);
        let g = world_from_gripper(&r, t, 0.02);
        let tip = g.transform_point3(DVec3::new(TIP_X, 0.0, 0.0));
        assert!((tip - (t + 0.02 * r.x_axis)).length() < 1e-12);
        assert!(tip.z < t.z);
    }
}
