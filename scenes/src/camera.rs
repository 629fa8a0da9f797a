//! Pinhole cameras in the OpenCV convention (x right, y down, z forward) and camera rigs.
use crate::error::{Result, SceneError};
use crate::pose::Pose;
use glam::{Vec2, Vec3};
use serde::{Deserialize, Serialize};

/// A pinhole camera. Pixel (i, j) covers [i, i+1) × [j, j+1); its centre is (i + 0.5, j + 0.5).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Camera {
    /// Name, unique within its rig; also the stem of the view's file names.
    pub name: String,
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Focal length along x, pixels.
    pub fx: f32,
    /// Focal length along y, pixels.
    pub fy: f32,
    /// Principal point x, pixels (image left edge = 0).
    pub cx: f32,
    /// Principal point y, pixels (image top edge = 0).
    pub cy: f32,
    /// Camera→world transform, OpenCV camera axes.
    pub world_from_camera: Pose,
}

impl Camera {
    /// A camera with square pixels, the principal point at the image centre and vertical field of
    /// view `fov_y` (radians).
    pub fn from_fov(name: impl Into<String>, width: u32, height: u32, fov_y: f32, world_from_camera: Pose) -> Self {
        let f = 0.5 * height as f32 / (0.5 * fov_y).tan();
        Camera {
            name: name.into(),
            width,
            height,
            fx: f,
            fy: f,
            cx: 0.5 * width as f32,
            cy: 0.5 * height as f32,
            world_from_camera,
        }
    }

    /// A camera at `eye` looking at `target`, with the image's "up" (−y) as close to world +z as
    /// possible (world +y when looking straight down).
    pub fn look_at(name: impl Into<String>, width: u32, height: u32, fov_y: f32, eye: Vec3, target: Vec3) -> Self {
        let z = (target - eye).normalize();
        let up = if z.cross(Vec3::Z).length() < 1e-4 { Vec3::Y } else { Vec3::Z };
        let x = z.cross(up).normalize();
        let y = z.cross(x);
        Camera::from_fov(name, width, height, fov_y, Pose::from_axes(x, y, z, eye))
    }

    /// Direction (not normalised, z = 1) in the camera frame through image point `pixel` (pixels).
    pub fn direction_camera(&self, pixel: Vec2) -> Vec3 {
        Vec3::new((pixel.x - self.cx) / self.fx, (pixel.y - self.cy) / self.fy, 1.0)
    }

    /// Projects a world point; returns the image point (pixels) and its z-depth (m), or `None` behind
    /// the camera.
    pub fn project(&self, p_world: Vec3) -> Option<(Vec2, f32)> {
        let p = self.world_from_camera.inverse().transform_point(p_world);
        if p.z <= 0.0 {
            return None;
        }
        Some((Vec2::new(self.fx * p.x / p.z + self.cx, self.fy * p.y / p.z + self.cy), p.z))
    }

    /// Camera centre in world coordinates (m).
    pub fn centre(&self) -> Vec3 {
        self.world_from_camera.translation
    }

    /// Checks a camera read from a file: its name (a file stem), image size within the limits of
    /// [`crate::limits::check_image`], finite positive focal lengths, a finite principal point and a
    /// valid pose; `field` names the camera (`rigs[0].cameras[3]`) in errors.
    pub fn validate(&self, field: &str) -> Result<()> {
        check_file_stem(&format!("{field}.name"), &self.name)?;
        crate::limits::check_image(field, self.width, self.height)?;
        for (name, v) in [("fx", self.fx), ("fy", self.fy)] {
            if !(v.is_finite() && v > 0.0 && v <= 1e6) {
                return Err(SceneError::invalid(format!("{field}.{name}"), v, "must be a focal length within (0, 1e6] px"));
            }
        }
        for (name, v) in [("cx", self.cx), ("cy", self.cy)] {
            if !(v.is_finite() && v.abs() <= 1e6) {
                return Err(SceneError::invalid(format!("{field}.{name}"), v, "must be finite, within ±1e6 px"));
            }
        }
        self.world_from_camera.validate(&format!("{field}.world_from_camera"))
    }
}

/// Checks that `name` can be a file or folder name on its own: 1 … 100 characters of ASCII
/// letters, digits, `_`, `-` and `.`, not starting with `.`.
pub fn check_file_stem(field: &str, name: &str) -> Result<()> {
    let ok = !name.is_empty()
        && name.len() <= 100
        && !name.starts_with('.')
        && name.chars().all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.'));
    if ok {
        Ok(())
    } else {
        Err(SceneError::invalid(
            field,
            format!("{name:?}"),
            "must be 1 … 100 ASCII letters, digits, `_`, `-` or `.`, not starting with `.` (it names a file)",
        ))
    }
}

/// A named set of cameras rendered together and written to one `transforms.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Rig {
    /// Rig name (`panoramic`, `top_down`, …): the name of its output folder.
    pub name: String,
    /// The cameras.
    pub cameras: Vec<Camera>,
}

/// `n` viewpoints on a hemisphere band around `target`: azimuths follow the golden angle, elevations
/// are spread evenly over `[elevation_min, elevation_max]` (radians above the desk plane), so any
/// prefix of the sequence covers the band evenly.
pub fn orbit_positions(n: usize, radius: f32, elevation_min: f32, elevation_max: f32, target: Vec3, azimuth0: f32) -> Vec<Vec3> {
    let golden = std::f32::consts::PI * (3.0 - 5f32.sqrt());
    (0..n)
        .map(|i| {
            let s = if n > 1 { (i as f32 + 0.5) / n as f32 } else { 0.5 };
            let elevation = elevation_min + (elevation_max - elevation_min) * s;
            let azimuth = azimuth0 + golden * i as f32;
            target + radius * Vec3::new(elevation.cos() * azimuth.cos(), elevation.cos() * azimuth.sin(), elevation.sin())
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn projection_inverts_back_projection() {
        let cam = Camera::look_at("c", 320, 240, 0.9, Vec3::new(0.5, -0.3, 0.4), Vec3::ZERO);
        let px = Vec2::new(100.5, 30.5);
        let d_world = cam.world_from_camera.transform_vector(cam.direction_camera(px));
        let p = cam.centre() + 0.7 * d_world;
        let (back, z) = cam.project(p).unwrap();
        assert!((back - px).length() < 1e-3);
        assert!((z - 0.7).abs() < 1e-5);
    }
    #[test]
    fn look_at_centres_the_target_with_up_above() {
        let cam = Camera::look_at("c", 320, 240, 0.9, Vec3::new(0.6, 0.0, 0.3), Vec3::ZERO);
        let (c, _) = cam.project(Vec3::ZERO).unwrap();
        assert!((c - Vec2::new(160.0, 120.0)).length() < 1e-3);
        let (above, _) = cam.project(Vec3::new(0.0, 0.0, 0.1)).unwrap();
        assert!(above.y < c.y, "world up must appear towards the top of the image");
    }
}
