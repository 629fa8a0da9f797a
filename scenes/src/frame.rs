//! Camera conventions at the file boundary, and the `transforms.json` of instant-ngp / nerfstudio.
//!
//! Inside the code cameras are OpenCV (x right, y down, z forward). `transforms.json` stores
//! camera→world matrices in the OpenGL/Blender convention (x right, y up, looking down −z). The
//! two differ by a rotation of π about the camera's x axis: `gl = cv · diag(1, −1, −1)`.
//! [`opencv_to_opengl`] and [`opengl_to_opencv`] are the only place this conversion happens.
use crate::camera::{Camera, Rig};
use crate::error::{Result, SceneError};
use crate::mesh::write_atomic;
use crate::pose::Pose;
use glam::{Mat4, Vec3, Vec4};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// `world_from_camera` (OpenCV axes) → row-major 4×4 camera→world matrix in OpenGL axes.
pub fn opencv_to_opengl(world_from_camera: &Pose) -> [[f32; 4]; 4] {
    let m = world_from_camera.to_mat4() * Mat4::from_diagonal(Vec4::new(1.0, -1.0, -1.0, 1.0));
    let t = m.transpose(); // columns of the transpose are rows of m
    [t.x_axis.to_array(), t.y_axis.to_array(), t.z_axis.to_array(), t.w_axis.to_array()]
}

/// Row-major 4×4 camera→world matrix in OpenGL axes → `world_from_camera` (OpenCV axes).
/// Fails when the rotation part is not orthonormal within 1e-3 or the last row is not (0,0,0,1).
pub fn opengl_to_opencv(matrix: &[[f32; 4]; 4]) -> std::result::Result<Pose, String> {
    let m = Mat4::from_cols_array_2d(matrix).transpose();
    if (m.row(3) - Vec4::new(0.0, 0.0, 0.0, 1.0)).abs().max_element() > 1e-5 {
        return Err(format!("last row {:?} is not [0, 0, 0, 1]", m.row(3)));
    }
    let cv = m * Mat4::from_diagonal(Vec4::new(1.0, -1.0, -1.0, 1.0));
    let r = glam::Mat3::from_mat4(cv);
    let err = (r.transpose() * r - glam::Mat3::IDENTITY).to_cols_array().iter().fold(0.0f32, |a, b| a.max(b.abs()));
    if err > 1e-3 {
        return Err(format!(
            "the rotation part is not orthonormal: max |RᵀR − I| = {err:.2e}, allowed 1e-3 (scale or shear in the matrix?)"
        ));
    }
    let det = r.determinant();
    if det < 0.0 {
        return Err(format!(
            "the rotation part is a reflection (determinant {det:.4}, expected +1): a left-handed camera frame; flip one axis of the matrix"
        ));
    }
    Ok(Pose::new(glam::Quat::from_mat3(&r), cv.w_axis.truncate()))
}

/// One frame of a `transforms.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TransformsFrame {
    /// Image path relative to the `transforms.json` folder.
    pub file_path: String,
    /// Camera→world, row-major, OpenGL camera axes.
    pub transform_matrix: [[f32; 4]; 4],
    /// Per-frame intrinsics (we always write them; nerfstudio and instant-ngp accept them).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fl_x: Option<f32>,
    /// Focal length y, px.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fl_y: Option<f32>,
    /// Principal point x, px.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cx: Option<f32>,
    /// Principal point y, px.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cy: Option<f32>,
    /// Width, px.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub w: Option<u32>,
    /// Height, px.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub h: Option<u32>,
    /// Ground-truth z-depth EXR (first surface), relative path; ours, ignored by other tools.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub depth_file_path: Option<String>,
    /// Instance mask (16-bit PNG), relative path.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mask_path: Option<String>,
}

/// A `transforms.json` in the instant-ngp / nerfstudio layout.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TransformsJson {
    /// nerfstudio's camera model name.
    #[serde(default = "pinhole")]
    pub camera_model: String,
    /// Shared focal length x, px.
    pub fl_x: f32,
    /// Shared focal length y, px.
    pub fl_y: f32,
    /// Shared principal point x, px.
    pub cx: f32,
    /// Shared principal point y, px.
    pub cy: f32,
    /// Shared width, px.
    pub w: u32,
    /// Shared height, px.
    pub h: u32,
    /// instant-ngp's scene scale hint: the unit cube is scaled by this to bound the scene.
    #[serde(default = "one")]
    pub aabb_scale: u32,
    /// Our explicit scene bound in world metres, `[[min x, y, z], [max x, y, z]]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scene_aabb: Option<[[f32; 3]; 2]>,
    /// The frames.
    pub frames: Vec<TransformsFrame>,
}
fn pinhole() -> String {
    "OPENCV".into()
}
fn one() -> u32 {
    1
}

impl TransformsJson {
    /// The `transforms.json` of a rig whose views are written as `images/<camera>.png` (and
    /// `depth/<camera>.exr`, `mask/<camera>.png`), with the scene bound `aabb` (world m).
    pub fn from_rig(rig: &Rig, aabb: [Vec3; 2]) -> Self {
        let first = &rig.cameras[0];
        let extent = (aabb[1] - aabb[0]).max_element();
        let aabb_scale = (extent.max(1e-3)).log2().ceil().exp2().max(1.0) as u32;
        TransformsJson {
            camera_model: pinhole(),
            fl_x: first.fx,
            fl_y: first.fy,
            cx: first.cx,
            cy: first.cy,
            w: first.width,
            h: first.height,
            aabb_scale: aabb_scale.next_power_of_two().min(128),
            scene_aabb: Some([aabb[0].to_array(), aabb[1].to_array()]),
            frames: rig
                .cameras
                .iter()
                .map(|c| TransformsFrame {
                    file_path: format!("images/{}.png", c.name),
                    transform_matrix: opencv_to_opengl(&c.world_from_camera),
                    fl_x: Some(c.fx),
                    fl_y: Some(c.fy),
                    cx: Some(c.cx),
                    cy: Some(c.cy),
                    w: Some(c.width),
                    h: Some(c.height),
                    depth_file_path: Some(format!("depth/{}.exr", c.name)),
                    mask_path: Some(format!("mask/{}.png", c.name)),
                })
                .collect(),
        }
    }

    /// Reads and checks a `transforms.json`; errors name the frame and field.
    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| SceneError::io(path, e))?;
        let t: TransformsJson =
            serde_json::from_str(&text).map_err(|e| SceneError::Parse { path: path.into(), message: e.to_string() })?;
        let err = |message: String| SceneError::Parse { path: path.into(), message };
        if t.frames.is_empty() {
            return Err(err("`frames` is empty".into()));
        }
        for (i, f) in t.frames.iter().enumerate() {
            opengl_to_opencv(&f.transform_matrix).map_err(|m| err(format!("frames[{i}].transform_matrix: {m}")))?;
            let (w, h) = (f.w.unwrap_or(t.w), f.h.unwrap_or(t.h));
            if w == 0 || h == 0 {
                return Err(err(format!("frames[{i}]: image size {w}×{h} is empty")));
            }
            let fx = f.fl_x.unwrap_or(t.fl_x);
            if !(fx.is_finite() && fx > 0.0) {
                return Err(err(format!("frames[{i}].fl_x: {fx} must be positive")));
            }
        }
        Ok(t)
    }

    /// Cameras (OpenCV) of every frame, named after the image file stem.
    pub fn cameras(&self) -> Vec<Camera> {
        self.frames
            .iter()
            .map(|f| Camera {
                name: Path::new(&f.file_path).file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default(),
                width: f.w.unwrap_or(self.w),
                height: f.h.unwrap_or(self.h),
                fx: f.fl_x.unwrap_or(self.fl_x),
                fy: f.fl_y.unwrap_or(self.fl_y),
                cx: f.cx.unwrap_or(self.cx),
                cy: f.cy.unwrap_or(self.cy),
                world_from_camera: opengl_to_opencv(&f.transform_matrix).expect("checked by load"),
            })
            .collect()
    }

    /// Writes the file atomically.
    pub fn write(&self, path: &Path) -> Result<()> {
        write_atomic(path, serde_json::to_string_pretty(self).expect("serialisable").as_bytes())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn opencv_pose_round_trips_through_transforms_json() {
        let cam = Camera::look_at("view_000", 320, 240, 0.8, Vec3::new(0.4, -0.3, 0.35), Vec3::new(0.0, 0.0, 0.04));
        let rig = Rig { name: "r".into(), cameras: vec![cam.clone()] };
        let dir = std::env::temp_dir().join(format!("gg-tj-{}", std::process::id()));
        let path = dir.join("transforms.json");
        TransformsJson::from_rig(&rig, [Vec3::splat(-0.3), Vec3::splat(0.3)]).write(&path).unwrap();
        let back = TransformsJson::load(&path).unwrap().cameras().remove(0);
        let a = cam.world_from_camera.to_mat4();
        let b = back.world_from_camera.to_mat4();
        assert!((a * b.inverse()).abs_diff_eq(Mat4::IDENTITY, 1e-5));
        assert_eq!((back.width, back.height, back.name.as_str()), (320, 240, "view_000"));
        std::fs::remove_dir_all(dir).ok();
    }
    #[test]
    fn opengl_camera_looks_down_minus_z() {
        let cam = Camera::look_at("c", 64, 48, 0.8, Vec3::new(0.0, -1.0, 0.0), Vec3::ZERO);
        let m = opencv_to_opengl(&cam.world_from_camera);
        // Third column of the rotation is the camera's +z (backwards) in world: must point to the eye side (−y).
        assert!((m[1][2] - (-1.0)).abs() < 1e-5, "{m:?}");
        // Second column (camera up) must be world +z.
        assert!((m[2][1] - 1.0).abs() < 1e-5, "{m:?}");
    }
    #[test]
    fn non_rigid_matrix_is_rejected() {
        let mut m = opencv_to_opengl(&Pose::IDENTITY);
        m[0][0] = 2.0;
        let e = opengl_to_opencv(&m).unwrap_err();
        assert!(e.contains("not orthonormal") && e.contains("allowed 1e-3"), "{e}");
    }
    #[test]
    fn left_handed_matrix_is_rejected_as_a_reflection() {
        let mut m = opencv_to_opengl(&Pose::IDENTITY);
        for row in &mut m[..3] {
            row[0] = -row[0];
        }
        let e = opengl_to_opencv(&m).unwrap_err();
        assert!(e.contains("left-handed") && e.contains("determinant -1") && !e.contains("e-"), "{e}");
    }
}
