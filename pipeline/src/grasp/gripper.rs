//! The grasp record in graspnetAPI's conventions and the gripper a grasp row means to
//! graspnetAPI's evaluator (the label gripper); the Robotiq 2F-85 the twin executes is
//! [`super::robotiq`], mapped onto the row there.
//!
//! # Gripper frame (graspnetAPI)
//! A grasp is a rigid transform gripper→world: `rotation` has the gripper's axes as columns
//! (x = approach, pointing from the palm towards the object; y = closing axis, from the left
//! finger to the right one; z = x × y, the "height" axis across the fingers) and `translation`
//! is the grasp point t in the world frame (m).
//!
//! # What a row means (graspnetAPI `eval_utils.collision_detection` and its Dex-Net grasp)
//!
//! | part | extent in the gripper frame | graspnetAPI |
//! |---|---|---|
//! | fingers | x ∈ (−[`Gripper::depth_base`], depth), width/2 < \|y\| < width/2 + [`Gripper::finger_width`], \|z\| < height/2 | `left_mask`, `right_mask` |
//! | palm | x ∈ (−depth_base − finger_width, −depth_base], \|y\| < width/2 + finger_width | `bottom_mask` |
//! | between the fingers | x ∈ (−depth_base, depth), \|y\| ≤ width/2 | `inner_mask` (< 10 points: empty) |
//! | contact line | the fingertip line x = depth, z = 0: each finger closes from y = ∓width/2 towards the other and touches the first surface it meets there | Dex-Net `close_fingers` from the centre t + depth·x |
//!
//! So `depth` is how far the fingertips reach past the grasp point (1–4 cm in GraspNet), the palm
//! sits 2 cm behind t whatever the depth, the finger length is depth + 2 cm, and height is 0.02.
//! The force-closure label of the two contacts is [`super::closure`]'s.
//!
//! # The 17-column row
//! `[score, width, height, depth, R00, R01, R02, R10, R11, R12, R20, R21, R22, tx, ty, tz, object_id]`
//! with R row-major (graspnetAPI `GraspGroup.grasp_group_array`).
use glam::{DMat3, DVec3, Mat3, Vec3};
use serde::{Deserialize, Serialize};

/// Number of columns of graspnetAPI's grasp array (`GRASP_ARRAY_LEN`).
pub const GRASP_ARRAY_LEN: usize = 17;

/// Widest opening a grasp row read from a file may have, m (wider than any parallel gripper).
pub const MAX_ROW_WIDTH: f64 = 0.5;

/// Deepest reach past the grasp point a grasp row read from a file may have, m.
pub const MAX_ROW_DEPTH: f64 = 0.2;

/// Largest |coordinate| of a grasp translation read from a file, m: a grasp farther from the
/// world origin than this lies in no scene (a desk is a metre across).
pub const MAX_GRASP_DISTANCE: f64 = 1e3;

/// The gripper a grasp row means to graspnetAPI's evaluator (see the module docs), m. Defaults
/// are graspnetAPI's, with the 2F-85's stroke as the widest row:
///
/// | field | default | source |
/// |---|---|---|
/// | `max_width` | 0.085 | 2F-85 stroke, 85 mm (Robotiq 2F-85/2F-140 instruction manual, specifications) |
/// | `height` | 0.02 | graspnetAPI `collision_detection`: `height = 0.02` |
/// | `finger_width` | 0.01 | graspnetAPI: `finger_width = 0.01`, the fingers' and the palm's thickness |
/// | `depth_base` | 0.02 | graspnetAPI: `depth_base = 0.02`, the palm's front face behind the grasp point |
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Gripper {
    /// Widest opening a row may have (between the fingers' inner faces), m.
    pub max_width: f32,
    /// Extent of the fingers and palm along the gripper's z axis (graspnetAPI "height"), m.
    pub height: f32,
    /// Thickness of a finger along the closing axis, and of the palm along the approach, m.
    pub finger_width: f32,
    /// Distance of the palm's front face behind the grasp point along the approach, m.
    pub depth_base: f32,
}

impl Default for Gripper {
    fn default() -> Self {
        Gripper::graspnet()
    }
}

impl Gripper {
    /// graspnetAPI's evaluator gripper with the 2F-85's stroke (see the table on [`Gripper`]).
    pub const fn graspnet() -> Self {
        Gripper { max_width: 0.085, height: 0.02, finger_width: 0.01, depth_base: 0.02 }
    }
    /// Checks that every dimension is finite and positive.
    pub fn validate(&self) -> crate::Result<()> {
        for (name, v) in [
            ("gripper.max_width", self.max_width),
            ("gripper.height", self.height),
            ("gripper.finger_width", self.finger_width),
            ("gripper.depth_base", self.depth_base),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(crate::PipelineError::invalid(name, format!("{v} m must be finite and positive")));
            }
        }
        Ok(())
    }
    /// Which part of the gripper (opened to `width`, reaching `depth`) a point given in the
    /// gripper frame lies in, if any (graspnetAPI's masks).
    pub fn region(&self, p: Vec3, width: f32, depth: f32) -> Option<GripperRegion> {
        if p.z.abs() >= 0.5 * self.height {
            return None;
        }
        let half = 0.5 * width;
        let outer = half + self.finger_width;
        if p.x >= depth || p.x <= -self.depth_base - self.finger_width || p.y.abs() >= outer {
            return None;
        }
        Some(if p.x > -self.depth_base {
            if p.y.abs() <= half { GripperRegion::Closing } else { GripperRegion::Finger }
        } else {
            GripperRegion::Palm
        })
    }
}

/// The parts of the label gripper's volume, in the gripper frame (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GripperRegion {
    /// Between the fingers: x ∈ (−depth_base, depth), |y| ≤ width/2.
    Closing,
    /// Inside a finger: the same x range, width/2 < |y| < width/2 + finger_width.
    Finger,
    /// The palm slab behind the fingers.
    Palm,
}

/// One grasp in graspnetAPI's conventions (see the module docs), plus what the scorer found.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Grasp {
    /// Quality, 1.1 − μ_min (GraspNet-1Billion), in (0, 1].
    pub score: f32,
    /// Opening between the fingers' inner faces, m.
    pub width: f32,
    /// Pad extent along the gripper z axis, m.
    pub height: f32,
    /// Distance the fingertips reach past the grasp point along the approach, m.
    pub depth: f32,
    /// Gripper→world rotation: columns are the approach (x), closing (y) and height (z) axes.
    pub rotation: Mat3,
    /// Grasp point in the world frame, m.
    pub translation: Vec3,
    /// Segment (object) id the grasp is for.
    pub object_id: u32,
    /// Smallest friction coefficient of the μ grid at which the two contacts are in force closure.
    pub mu_min: f32,
    /// The two contact points (left finger, right finger), world frame, m.
    pub contacts: [Vec3; 2],
    /// The contact normals from the cloud, pointing out of the object, world frame.
    pub contact_normals: [Vec3; 2],
}

impl Grasp {
    /// The approach axis (gripper x) in the world frame.
    pub fn approach(&self) -> Vec3 {
        self.rotation.x_axis
    }
    /// The closing axis (gripper y) in the world frame.
    pub fn closing(&self) -> Vec3 {
        self.rotation.y_axis
    }
    /// Maps a world point into the gripper frame.
    pub fn to_gripper(&self, p_world: Vec3) -> Vec3 {
        self.rotation.transpose() * (p_world - self.translation)
    }
    /// Maps a gripper-frame point into the world frame.
    pub fn to_world(&self, p_gripper: Vec3) -> Vec3 {
        self.rotation * p_gripper + self.translation
    }
    /// `world_from_gripper` in f64: the rotation (re-orthonormalised: x kept, y made orthogonal
    /// to it, z = x × y) and the grasp point (world frame, m), for simulation and kinematics.
    pub fn frame_f64(&self) -> (DMat3, DVec3) {
        let r = self.rotation.as_dmat3();
        let x = r.x_axis.normalize();
        let y = (r.y_axis - x * x.dot(r.y_axis)).normalize();
        (DMat3::from_cols(x, y, x.cross(y)), self.translation.as_dvec3())
    }
    /// The graspnetAPI 17-column row (R row-major). The score is written rounded to 1e-6 (an
    /// f32 holds about 7 digits), so that 1.1 − 0.1 is stored as 1.0, not 1.0000000149.
    pub fn to_row(&self) -> [f64; GRASP_ARRAY_LEN] {
        let r = self.rotation;
        let t = self.translation;
        [
            (self.score as f64 * 1e6).round() / 1e6,
            self.width as f64,
            self.height as f64,
            self.depth as f64,
            r.x_axis.x as f64,
            r.y_axis.x as f64,
            r.z_axis.x as f64,
            r.x_axis.y as f64,
            r.y_axis.y as f64,
            r.z_axis.y as f64,
            r.x_axis.z as f64,
            r.y_axis.z as f64,
            r.z_axis.z as f64,
            t.x as f64,
            t.y as f64,
            t.z as f64,
            self.object_id as f64,
        ]
    }
    /// A grasp from a graspnetAPI row. Fields the row lacks (μ_min, contacts) are derived or
    /// zero: μ_min = 1.1 − score. Rejects values not finite in f32, a negative width, height or
    /// depth, a width over [`MAX_ROW_WIDTH`] or a depth over [`MAX_ROW_DEPTH`], a translation
    /// farther than [`MAX_GRASP_DISTANCE`] from the origin, an object id that is not a
    /// non-negative integer and a rotation that is not proper orthonormal (tolerance 1e-3).
    pub fn from_row(row: &[f64]) -> crate::Result<Grasp> {
        if row.len() != GRASP_ARRAY_LEN {
            return Err(crate::PipelineError::invalid(
                "grasp row",
                format!("has {} columns, expected {GRASP_ARRAY_LEN}", row.len()),
            ));
        }
        if let Some(i) = row.iter().position(|v| !(*v as f32).is_finite()) {
            return Err(crate::PipelineError::invalid("grasp row", format!("column {i} ({}) is not a finite f32", row[i])));
        }
        if let Some(i) = (1..4).find(|&i| row[i] < 0.0) {
            let name = ["width", "height", "depth"][i - 1];
            return Err(crate::PipelineError::invalid("grasp row", format!("{name} (column {i}) {} m is negative", row[i])));
        }
        for (i, name, max) in [(1, "width", MAX_ROW_WIDTH), (3, "depth", MAX_ROW_DEPTH)] {
            if row[i] > max {
                return Err(crate::PipelineError::invalid(
                    "grasp row",
                    format!("{name} (column {i}) {} m is over {max} m", row[i]),
                ));
            }
        }
        if let Some(i) = (13..16).find(|&i| row[i].abs() > MAX_GRASP_DISTANCE) {
            return Err(crate::PipelineError::invalid(
                "grasp row",
                format!("translation (column {i}) {} m is farther than {MAX_GRASP_DISTANCE} m from the origin", row[i]),
            ));
        }
        let f = |i: usize| row[i] as f32;
        let rotation = Mat3::from_cols(Vec3::new(f(4), f(7), f(10)), Vec3::new(f(5), f(8), f(11)), Vec3::new(f(6), f(9), f(12)));
        let err = (rotation.transpose() * rotation - Mat3::IDENTITY).to_cols_array().iter().fold(0.0f32, |m, v| m.max(v.abs()));
        if err > 1e-3 || rotation.determinant() < 0.0 {
            return Err(crate::PipelineError::invalid(
                "grasp row",
                format!("rotation is not a proper orthonormal matrix (|RᵀR − I| = {err})"),
            ));
        }
        if row[16] < 0.0 || row[16] > u32::MAX as f64 || row[16].fract() != 0.0 {
            return Err(crate::PipelineError::invalid(
                "grasp row",
                format!("object_id (column 16) {} is not a non-negative integer", row[16]),
            ));
        }
        Ok(Grasp {
            score: f(0),
            width: f(1),
            height: f(2),
            depth: f(3),
            rotation,
            translation: Vec3::new(f(13), f(14), f(15)),
            object_id: row[16] as u32,
            mu_min: 1.1 - f(0),
            contacts: [Vec3::ZERO; 2],
            contact_normals: [Vec3::ZERO; 2],
        })
    }
}

/// The gripper→world rotation for an approach direction and an in-plane angle, as graspnetAPI's
/// `viewpoint_params_to_matrix`: x = approach; y₀ = (−aᵧ, aₓ, 0) normalised (or world y when the
/// approach is vertical); z₀ = x × y₀; then a rotation by `angle` (rad) about x, so
/// y = cos·y₀ + sin·z₀.
pub fn rotation_from_approach(approach: Vec3, angle: f32) -> Mat3 {
    let x = approach.normalize();
    let y0 = Vec3::new(-x.y, x.x, 0.0);
    let y0 = if y0.length_squared() < 1e-12 { Vec3::Y } else { y0.normalize() };
    let z0 = x.cross(y0);
    let (s, c) = angle.sin_cos();
    let y = c * y0 + s * z0;
    let z = -s * y0 + c * z0;
    Mat3::from_cols(x, y, z)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotation_is_proper_orthonormal_with_approach_as_x() {
        for (a, ang) in [(Vec3::new(0.3, -0.2, -0.9), 0.4), (Vec3::NEG_Z, 1.0), (Vec3::Z, 2.0), (Vec3::X, 0.0)] {
            let r = rotation_from_approach(a, ang);
            assert!((r.x_axis - a.normalize()).length() < 1e-6);
            assert!((r.transpose() * r - Mat3::IDENTITY).abs_diff_eq(Mat3::ZERO, 1e-5));
            assert!((r.determinant() - 1.0).abs() < 1e-5);
        }
        // Angle 0 for a horizontal approach along +x gives closing along +y and height along +z.
        let r = rotation_from_approach(Vec3::X, 0.0);
        assert!((r.y_axis - Vec3::Y).length() < 1e-6 && (r.z_axis - Vec3::Z).length() < 1e-6);
    }

    #[test]
    fn row_round_trip_and_row_major_layout() {
        let rotation = rotation_from_approach(Vec3::new(0.0, 1.0, -1.0), 0.7);
        let g = Grasp {
            score: 0.9,
            width: 0.05,
            height: 0.022,
            depth: 0.02,
            rotation,
            translation: Vec3::new(0.1, -0.2, 0.05),
            object_id: 3,
            mu_min: 0.2,
            contacts: [Vec3::ZERO; 2],
            contact_normals: [Vec3::ZERO; 2],
        };
        let row = g.to_row();
        // Row-major: element (i, j) of R at column 4 + 3 i + j.
        for i in 0..3 {
            for j in 0..3 {
                assert_eq!(row[4 + 3 * i + j] as f32, rotation.col(j)[i]);
            }
        }
        let back = Grasp::from_row(&row).unwrap();
        assert_eq!(back.rotation, g.rotation);
        assert_eq!(back.translation, g.translation);
        assert_eq!(back.object_id, 3);
        assert!((back.mu_min - 0.2).abs() < 1e-6);
        let mut bad = row;
        bad[4] = 2.0;
        assert!(Grasp::from_row(&bad).is_err());
        assert!(Grasp::from_row(&row[..16]).is_err());
        // Was: a translation of 1e30 m was read (and scored as an ordinary `empty`); 1e300
        // became an infinite f32 (issue 22 item 5).
        for (col, v, says) in [
            (13, 1e30, "translation (column 13)"),
            (15, -2e3, "translation (column 15)"),
            (14, 1e300, "column 14"),
            (1, -0.01, "width (column 1)"),
            (1, 0.6, "width (column 1)"),
            (3, 0.3, "depth (column 3)"),
            (16, 1.5, "object_id (column 16)"),
            (16, -1.0, "object_id (column 16)"),
        ] {
            let mut bad = row;
            bad[col] = v;
            let e = Grasp::from_row(&bad).unwrap_err().to_string();
            assert!(e.contains(says), "{col}: {e}");
        }
    }

    #[test]
    fn the_f64_frame_is_re_orthonormalised_about_the_approach() {
        let r = rotation_from_approach(Vec3::new(0.3, -0.2, -0.9), 0.4);
        // A rotation as a float32 file carries it: off by up to 1e-4 from orthonormal.
        let skewed = Mat3::from_cols(r.x_axis * 1.0001, r.y_axis + 1e-4 * r.x_axis, r.z_axis);
        let g = Grasp {
            score: 1.0,
            width: 0.05,
            height: 0.02,
            depth: 0.02,
            rotation: skewed,
            translation: Vec3::ZERO,
            object_id: 0,
            mu_min: 0.1,
            contacts: [Vec3::ZERO; 2],
            contact_normals: [Vec3::ZERO; 2],
        };
        let (f, t) = g.frame_f64();
        assert!((f.transpose() * f - DMat3::IDENTITY).to_cols_array().iter().all(|v| v.abs() < 1e-12));
        assert!((f.determinant() - 1.0).abs() < 1e-12);
        assert!(f.x_axis.dot(r.x_axis.as_dvec3()) > 1.0 - 1e-9, "the approach is kept");
        assert!(f.y_axis.dot(r.y_axis.as_dvec3()) > 1.0 - 1e-7);
        assert_eq!(t, DVec3::ZERO);
    }

    #[test]
    fn regions_follow_the_graspnet_layout() {
        let g = Gripper::graspnet();
        let (w, d) = (0.06, 0.02);
        assert_eq!(g.region(Vec3::new(0.0, 0.0, 0.0), w, d), Some(GripperRegion::Closing));
        assert_eq!(g.region(Vec3::new(0.0, 0.032, 0.0), w, d), Some(GripperRegion::Finger));
        assert_eq!(g.region(Vec3::new(0.0, 0.032, 0.011), w, d), None);
        // The fingers start 2 cm behind the grasp point whatever the depth, the palm behind them.
        assert_eq!(g.region(Vec3::new(-0.019, 0.0, 0.0), w, d), Some(GripperRegion::Closing));
        assert_eq!(g.region(Vec3::new(-0.019, -0.035, 0.0), 0.06, 0.04), Some(GripperRegion::Finger));
        assert_eq!(g.region(Vec3::new(-0.025, 0.0, 0.0), w, d), Some(GripperRegion::Palm));
        assert_eq!(g.region(Vec3::new(-0.031, 0.0, 0.0), w, d), None);
        assert_eq!(g.region(Vec3::new(d + 0.001, 0.0, 0.0), w, d), None);
        assert_eq!(g.region(Vec3::new(0.0, 0.041, 0.0), w, d), None);
    }
}
