//! The Robotiq 2F-85 parallel gripper: the figures the trials use (stroke, closing speed, the
//! mount on the flange) and how the model represents it. The MuJoCo model of the gripper
//! (bodies, masses, pads, tendon, actuator and the sources of their figures) is
//! `twin/models/robotiq_2f85/`; the twin's tests check it against the geometry here.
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
//! actuator on a fixed tendon `closure = q_left + q_right` (the total closing travel; see
//! [`closure_for_width`]). The actuator's force acts on each finger with coefficient 1, so its
//! force limit (25 N, `2f85.xml`) is the force each pad presses with: the grip force. The
//! linkage's small motion of the tips along the approach while closing is not modelled.
//!
//! # Sources of the figures
//! - The geometry (stroke, fingertip distance, base, palm, finger links, pads) and the approach
//!   protocol (pre-grasp offset, preshape) are [`pipeline::grasp::robotiq`]'s, re-exported here:
//!   the grasp stage checks the gripper that this model executes.
//! - Closing speed 20–150 mm/s: Robotiq 2F-85/2F-140 instruction manual, §6 specifications
//!   (grip force, mass and pad friction: `2f85.xml`).
use glam::{DMat3, DMat4, DVec3};
pub use pipeline::grasp::robotiq::{
    APPROACH_DISTANCE, BASE_LENGTH, BASE_RADIUS, FINGER_THICKNESS, PAD_LENGTH, PAD_THICKNESS, PAD_WIDTH, PALM_HALF, PALM_X,
    PRESHAPE_MARGIN, STROKE, TIP_X, preshape_opening,
};

/// Closing speed of the total opening, m/s (published 20–150 mm/s; the maximum).
pub const CLOSING_SPEED: f64 = 0.15;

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
