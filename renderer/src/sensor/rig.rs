//! The sensor's camera and projector ([`SensorRig`]) and the decoder's triangulation.
use super::SensorConfig;
use crate::error::{RenderError, Result};
use glam::{Vec2, Vec3};
use scenes::{Camera, Pose};
use serde::{Deserialize, Serialize};

/// The camera and projector of the sensor, both pinholes in the OpenCV convention, world frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SensorRig {
    /// The camera (a rig camera: its intrinsics and `world_from_camera`).
    pub camera: Camera,
    /// The projector as a pinhole "camera": its pixels are projector pixels.
    pub projector: Camera,
}

impl SensorRig {
    /// The sensor built around `camera`: the projector `cfg.baseline_m` along the camera's +x
    /// axis, same orientation, focal length covering the camera's field with
    /// `cfg.projector_field_margin`, lens shifted so its image centre lies on the camera's axis at
    /// the middle of the working range.
    pub fn new(camera: &Camera, cfg: &SensorConfig) -> Result<Self> {
        cfg.validate()?;
        if camera.width == 0 || camera.height == 0 || !(camera.fx > 0.0 && camera.fy > 0.0) {
            return Err(RenderError::InvalidScene(format!("camera `{}` has an empty image or focal length", camera.name)));
        }
        let tan_x = (camera.cx.max(camera.width as f32 - camera.cx) / camera.fx).max(1e-3);
        let tan_y = (camera.cy.max(camera.height as f32 - camera.cy) / camera.fy).max(1e-3);
        let width = ((camera.width as f32 * cfg.projector_scale).round() as u32).max(16);
        let height = ((camera.height as f32 * cfg.projector_scale).round() as u32).max(16);
        let (wp, hp) = (width as f32, height as f32);
        let f = (0.5 * wp / (cfg.projector_field_margin * tan_x)).min(0.5 * hp / (cfg.projector_field_margin * tan_y));
        let z_mid = 0.5 * (cfg.working_range_m[0] + cfg.working_range_m[1]);
        let x_axis = camera.world_from_camera.transform_vector(Vec3::X);
        let projector = Camera {
            name: format!("{}_projector", camera.name),
            width,
            height,
            fx: f,
            fy: f,
            cx: 0.5 * wp + f * cfg.baseline_m / z_mid,
            cy: 0.5 * hp,
            world_from_camera: Pose::new(camera.world_from_camera.rotation, camera.centre() + cfg.baseline_m * x_axis),
        };
        Ok(SensorRig { camera: camera.clone(), projector })
    }

    /// Z-depth (m, camera frame) of the camera's straight ray through image point `pixel` cut by
    /// the plane of projector column `column`, as the decoder triangulates; `None` when the ray is
    /// parallel to the plane or the point is behind the camera.
    pub fn triangulate(&self, pixel: Vec2, column: f32) -> Option<f32> {
        let d = self.camera.world_from_camera.transform_vector(self.camera.direction_camera(pixel));
        let x = (column - self.projector.cx) / self.projector.fx;
        // Every projector direction (x, y, 1) of that column is orthogonal to (1, 0, −x).
        let n = self.projector.world_from_camera.transform_vector(Vec3::new(1.0, 0.0, -x));
        let denom = n.dot(d);
        if !(denom.abs() > 1e-12) {
            return None;
        }
        // The camera-frame direction has z = 1, so the ray parameter is the z-depth.
        let z = n.dot(self.projector.centre() - self.camera.centre()) / denom;
        (z > 0.0 && z.is_finite()).then_some(z)
    }
}
