//! Rigid transforms. A `Pose` named `a_from_b` maps points in frame b to frame a.
use crate::error::{Result, SceneError};
use glam::{Affine3A, Mat3, Mat4, Quat, Vec3};
use serde::{Deserialize, Serialize};

/// A rigid transform: rotation (unit quaternion, stored x y z w as glam does) then translation (m).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// Rotation, unit quaternion `[x, y, z, w]`.
    pub rotation: Quat,
    /// Translation in metres.
    pub translation: Vec3,
}

impl Default for Pose {
    fn default() -> Self {
        Pose::IDENTITY
    }
}

impl Pose {
    /// The identity transform.
    pub const IDENTITY: Pose = Pose { rotation: Quat::IDENTITY, translation: Vec3::ZERO };

    /// A pose from a rotation and a translation.
    pub fn new(rotation: Quat, translation: Vec3) -> Self {
        Pose { rotation: rotation.normalize(), translation }
    }
    /// A rotation about world z by `yaw` radians, then a translation.
    pub fn from_yaw(yaw: f32, translation: Vec3) -> Self {
        Pose::new(Quat::from_rotation_z(yaw), translation)
    }
    /// A pose from a rotation matrix whose columns are the frame's axes, and a translation.
    pub fn from_axes(x: Vec3, y: Vec3, z: Vec3, translation: Vec3) -> Self {
        Pose::new(Quat::from_mat3(&Mat3::from_cols(x, y, z)), translation)
    }
    /// Rotation as a matrix.
    pub fn matrix3(&self) -> Mat3 {
        Mat3::from_quat(self.rotation)
    }
    /// As a 4×4 homogeneous matrix (column-major, acting on column vectors).
    pub fn to_mat4(&self) -> Mat4 {
        Mat4::from_rotation_translation(self.rotation, self.translation)
    }
    /// As an affine transform.
    pub fn to_affine(&self) -> Affine3A {
        Affine3A::from_rotation_translation(self.rotation, self.translation)
    }
    /// Pose from a rigid 4×4 matrix (any scale is dropped).
    pub fn from_mat4(m: &Mat4) -> Self {
        let (_, r, t) = m.to_scale_rotation_translation();
        Pose::new(r, t)
    }
    /// The inverse transform (`b_from_a` for `a_from_b`).
    pub fn inverse(&self) -> Pose {
        let r = self.rotation.inverse();
        Pose { rotation: r, translation: -(r * self.translation) }
    }
    /// Composition: `(a_from_b * b_from_c) = a_from_c`.
    pub fn mul(&self, other: &Pose) -> Pose {
        Pose::new(self.rotation * other.rotation, self.rotation * other.translation + self.translation)
    }
    /// Maps a point.
    pub fn transform_point(&self, p: Vec3) -> Vec3 {
        self.rotation * p + self.translation
    }
    /// Maps a direction (no translation).
    pub fn transform_vector(&self, v: Vec3) -> Vec3 {
        self.rotation * v
    }
    /// Checks a pose read from a file: a finite translation within 100 m of the origin and a
    /// finite rotation quaternion whose norm is at least [`MIN_QUATERNION_NORM`] (so that it can
    /// be normalised; [`Pose::normalized`] does). `field` names the pose in errors.
    pub fn validate(&self, field: &str) -> Result<()> {
        let t = self.translation;
        if !(t.is_finite() && t.abs().max_element() <= 100.0) {
            return Err(SceneError::invalid(
                format!("{field}.translation"),
                format!("{:?}", t.to_array()),
                "must be finite and within 100 m of the origin",
            ));
        }
        let q = self.rotation;
        if !(q.is_finite() && q.length() >= MIN_QUATERNION_NORM) {
            return Err(SceneError::invalid(
                format!("{field}.rotation"),
                format!("{:?}", q.to_array()),
                format!("must be a finite quaternion [x, y, z, w] with norm ≥ {MIN_QUATERNION_NORM} (it is normalised)"),
            ));
        }
        Ok(())
    }
    /// The same pose with its rotation quaternion scaled to unit norm, when its norm is off by
    /// more than 1e-5 (a unit quaternion written and read back keeps its exact bits).
    pub fn normalized(&self) -> Pose {
        if (self.rotation.length() - 1.0).abs() > 1e-5 { Pose::new(self.rotation, self.translation) } else { *self }
    }
}

/// Smallest norm of a rotation quaternion read from a file that is normalised rather than
/// rejected (a zero quaternion is no rotation at all).
pub const MIN_QUATERNION_NORM: f32 = 1e-3;
