//! A captured depth frame ([`SensorFrame`]), its pixel statuses, back-projection and files.
use super::{SensorModel, SensorRig};
use crate::error::{RenderError, Result};
use crate::film::ViewBuffers;
use glam::{Vec2, Vec3};
use image::{ExtendedColorType, ImageEncoder, codecs::png::PngEncoder};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Why a pixel has (or has no) depth. The code is the value in `status.png`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[repr(u8)]
pub enum PixelStatus {
    /// A valid depth.
    Valid = 1,
    /// No return carries projector light (shadow, ray left the scene, outside the projector's field).
    Unlit = 2,
    /// Fringe modulation or contrast below threshold (weak signal after Fresnel losses, cancelling paths).
    Weak = 3,
    /// Gray-code bits undecidable: several paths of similar strength with different codes.
    Ambiguous = 4,
    /// The brightest pattern image exceeds the full well (specular highlight).
    Saturated = 5,
    /// Triangulated depth outside the working range (or no intersection).
    OutOfRange = 6,
    /// Removed by the depth-edge filter.
    EdgeDropout = 7,
}

impl PixelStatus {
    /// Every status, in code order.
    pub const ALL: [PixelStatus; 7] = [
        PixelStatus::Valid,
        PixelStatus::Unlit,
        PixelStatus::Weak,
        PixelStatus::Ambiguous,
        PixelStatus::Saturated,
        PixelStatus::OutOfRange,
        PixelStatus::EdgeDropout,
    ];
    /// Lower-case name, as in reports.
    pub fn name(self) -> &'static str {
        match self {
            PixelStatus::Valid => "valid",
            PixelStatus::Unlit => "unlit",
            PixelStatus::Weak => "weak",
            PixelStatus::Ambiguous => "ambiguous",
            PixelStatus::Saturated => "saturated",
            PixelStatus::OutOfRange => "out_of_range",
            PixelStatus::EdgeDropout => "edge_dropout",
        }
    }
}

/// One captured depth frame. Pixel (x, y) is at index `y * width + x`, top row first.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorFrame {
    /// The model that produced it.
    pub model: SensorModel,
    /// The sensor (camera and projector) it was captured with.
    pub rig: SensorRig,
    /// Measured z-depth along the camera axis, m; 0 = no return.
    pub depth: Vec<f32>,
    /// Per-pixel status.
    pub status: Vec<PixelStatus>,
    /// Predicted 1σ depth noise of valid pixels (phase noise and quantisation), m; 0 elsewhere.
    pub sigma: Vec<f32>,
}

impl SensorFrame {
    /// Image width, px.
    pub fn width(&self) -> u32 {
        self.rig.camera.width
    }
    /// Image height, px.
    pub fn height(&self) -> u32 {
        self.rig.camera.height
    }
    /// Number of pixels with each status, in [`PixelStatus::ALL`] order.
    pub fn status_counts(&self) -> [usize; 7] {
        let mut c = [0; 7];
        for s in &self.status {
            c[*s as usize - 1] += 1;
        }
        c
    }
    /// Number of valid pixels.
    pub fn valid_count(&self) -> usize {
        self.status.iter().filter(|s| **s == PixelStatus::Valid).count()
    }
    /// The back-projected point of pixel `index` in the world frame (m), if valid.
    pub fn point_world(&self, index: usize) -> Option<Vec3> {
        let z = *self.depth.get(index)?;
        if self.status[index] != PixelStatus::Valid || !(z > 0.0) {
            return None;
        }
        let w = self.width() as usize;
        let px = Vec2::new((index % w) as f32 + 0.5, (index / w) as f32 + 0.5);
        let cam = &self.rig.camera;
        Some(cam.world_from_camera.transform_point(z * cam.direction_camera(px)))
    }
    /// The cloud of all valid pixels in the world frame (m), with the pixel index of each point.
    pub fn cloud_world(&self) -> (Vec<Vec3>, Vec<usize>) {
        (0..self.depth.len()).filter_map(|i| self.point_world(i).map(|p| (p, i))).unzip()
    }
    /// Writes the depth as an f32 EXR (channel `Z`, z-depth in m, 0 = no return).
    pub fn write_depth(&self, path: &Path) -> Result<()> {
        let mut view = ViewBuffers::new(self.width(), self.height());
        view.depth.clone_from(&self.depth);
        view.write_depth(path)
    }
    /// Writes the validity mask as an 8-bit grey PNG: 255 = valid depth, 0 = none.
    pub fn write_validity(&self, path: &Path) -> Result<()> {
        let bytes: Vec<u8> = self.status.iter().map(|s| if *s == PixelStatus::Valid { 255 } else { 0 }).collect();
        write_png_l8(path, &bytes, self.width(), self.height())
    }
    /// Writes the status codes ([`PixelStatus`] values) as an 8-bit grey PNG.
    pub fn write_status(&self, path: &Path) -> Result<()> {
        let bytes: Vec<u8> = self.status.iter().map(|s| *s as u8).collect();
        write_png_l8(path, &bytes, self.width(), self.height())
    }
}

fn write_png_l8(path: &Path, bytes: &[u8], w: u32, h: u32) -> Result<()> {
    let mut buf = Vec::new();
    PngEncoder::new(&mut buf)
        .write_image(bytes, w, h, ExtendedColorType::L8)
        .map_err(|e| RenderError::Encode { path: path.into(), message: e.to_string() })?;
    Ok(scenes::mesh::write_atomic(path, &buf)?)
}
