//! The buffers of one rendered view and their files.
//!
//! | buffer | file | content |
//! |---|---|---|
//! | `rgb` | `images/<cam>.png` (sRGB, 8 bit) and `images/<cam>.exr` (linear, f32 R G B, on request) | tent-filtered radiance |
//! | `depth` | `depth/<cam>.exr` (f32 channel `Z`) | z-depth (m, along the optical axis) of the first surface of any kind, glass included; 0 = no return |
//! | `depth_opaque` | `depth_opaque/<cam>.exr` (f32 `Z`) | z-depth of the first non-glass surface along the straight pixel-centre ray (what a depth sensor would see if the glass were not there); 0 = no return |
//! | `normals` | `normals/<cam>.exr` (f32 R G B = world x y z) | unit shading normal of the first surface, world frame, facing the camera; 0 = no return |
//! | `mask` | `mask/<cam>.png` (16-bit grey) | object id (`SceneObject.id`) of the first surface; 0 = background and desk |
//!
//! Depth, normals and mask come from the single ray through the pixel centre (never filtered).
//! Rows are stored top row first; pixel (x, y) is at index `y * width + x`.
use crate::error::{RenderError, Result};
use glam::Vec3;
use image::{ExtendedColorType, ImageEncoder, codecs::png::PngEncoder};
use scenes::mesh::write_atomic;
use std::path::Path;

/// The buffers of one view (see the module documentation for units and conventions).
#[derive(Debug, Clone, PartialEq)]
pub struct ViewBuffers {
    /// Width, px.
    pub width: u32,
    /// Height, px.
    pub height: u32,
    /// Linear RGB radiance per pixel.
    pub rgb: Vec<Vec3>,
    /// First-surface z-depth, m (0 = no return).
    pub depth: Vec<f32>,
    /// First-opaque-surface z-depth, m (0 = no return).
    pub depth_opaque: Vec<f32>,
    /// First-surface unit normal, world frame (0 = no return).
    pub normals: Vec<Vec3>,
    /// Object id of the first surface (0 = background/desk).
    pub mask: Vec<u16>,
}

/// Linear → sRGB transfer function, input clamped to [0, 1].
pub fn linear_to_srgb(x: f32) -> f32 {
    let x = if x.is_nan() { 0.0 } else { x.clamp(0.0, 1.0) };
    if x <= 0.003_130_8 { 12.92 * x } else { 1.055 * x.powf(1.0 / 2.4) - 0.055 }
}

impl ViewBuffers {
    /// An all-zero view of `width × height`.
    pub fn new(width: u32, height: u32) -> Self {
        let n = width as usize * height as usize;
        ViewBuffers {
            width,
            height,
            rgb: vec![Vec3::ZERO; n],
            depth: vec![0.0; n],
            depth_opaque: vec![0.0; n],
            normals: vec![Vec3::ZERO; n],
            mask: vec![0; n],
        }
    }

    /// The RGB image as 8-bit sRGB bytes (R, G, B per pixel, row-major).
    pub fn srgb8(&self) -> Vec<u8> {
        self.rgb.iter().flat_map(|c| c.to_array().map(|x| (linear_to_srgb(x) * 255.0 + 0.5) as u8)).collect()
    }

    /// Writes the RGB image as an sRGB PNG.
    pub fn write_png(&self, path: &Path) -> Result<()> {
        write_png(path, &self.srgb8(), self.width, self.height, ExtendedColorType::Rgb8)
    }
    /// Writes the instance mask as a 16-bit greyscale PNG.
    pub fn write_mask(&self, path: &Path) -> Result<()> {
        let bytes: Vec<u8> = self.mask.iter().flat_map(|m| m.to_ne_bytes()).collect();
        write_png(path, &bytes, self.width, self.height, ExtendedColorType::L16)
    }
    /// Writes the linear RGB image as an f32 EXR (channels R, G, B).
    pub fn write_linear_exr(&self, path: &Path) -> Result<()> {
        write_rgb_exr(path, self.width, self.height, &self.rgb)
    }
    /// Writes the normals as an f32 EXR (channels R, G, B = world x, y, z).
    pub fn write_normals(&self, path: &Path) -> Result<()> {
        write_exr(path, self.width, self.height, &[("R", &self.normals, 0), ("G", &self.normals, 1), ("B", &self.normals, 2)])
    }
    /// Writes the first-surface depth as an f32 EXR (channel Z, m, 0 = no return).
    pub fn write_depth(&self, path: &Path) -> Result<()> {
        write_exr_scalar(path, self.width, self.height, "Z", &self.depth)
    }
    /// Writes the first-opaque-surface depth as an f32 EXR (channel Z, m, 0 = no return).
    pub fn write_depth_opaque(&self, path: &Path) -> Result<()> {
        write_exr_scalar(path, self.width, self.height, "Z", &self.depth_opaque)
    }
}

/// Writes `pixels` (row-major, row 0 at the top, linear RGB) as an f32 EXR (channels R, G, B),
/// atomically.
pub fn write_rgb_exr(path: &Path, width: u32, height: u32, pixels: &[Vec3]) -> Result<()> {
    write_exr(path, width, height, &[("R", pixels, 0), ("G", pixels, 1), ("B", pixels, 2)])
}

fn encode_err(path: &Path, e: impl std::fmt::Display) -> RenderError {
    RenderError::Encode { path: path.into(), message: e.to_string() }
}

fn write_png(path: &Path, bytes: &[u8], w: u32, h: u32, color: ExtendedColorType) -> Result<()> {
    let mut buf = Vec::new();
    PngEncoder::new(&mut buf).write_image(bytes, w, h, color).map_err(|e| encode_err(path, e))?;
    Ok(write_atomic(path, &buf)?)
}

fn write_exr(path: &Path, w: u32, h: u32, channels: &[(&str, &[Vec3], usize)]) -> Result<()> {
    use exr::prelude::*;
    let list: Vec<AnyChannel<FlatSamples>> = channels
        .iter()
        .map(|(name, data, k)| AnyChannel::new(*name, FlatSamples::F32(data.iter().map(|v| v[*k]).collect())))
        .collect();
    encode_exr(path, w, h, list)
}

fn write_exr_scalar(path: &Path, w: u32, h: u32, name: &str, data: &[f32]) -> Result<()> {
    use exr::prelude::*;
    encode_exr(path, w, h, vec![AnyChannel::new(name, FlatSamples::F32(data.to_vec()))])
}

fn encode_exr(path: &Path, w: u32, h: u32, list: Vec<exr::prelude::AnyChannel<exr::prelude::FlatSamples>>) -> Result<()> {
    use exr::prelude::*;
    let image = Image::from_channels((w as usize, h as usize), AnyChannels::sort(SmallVec::from_vec(list)));
    let mut cursor = std::io::Cursor::new(Vec::new());
    image.write().non_parallel().to_buffered(&mut cursor).map_err(|e| encode_err(path, e))?;
    Ok(write_atomic(path, &cursor.into_inner())?)
}

/// Reads a single-channel f32 EXR written by this module (channel `name`); returns
/// (width, height, row-major values).
pub fn read_exr_channel(path: &Path, name: &str) -> Result<(usize, usize, Vec<f32>)> {
    use exr::prelude::*;
    let img = read_first_flat_layer_from_file(path).map_err(|e| encode_err(path, e))?;
    let size = img.layer_data.size;
    let ch = img
        .layer_data
        .channel_data
        .list
        .iter()
        .find(|c| c.name.eq(name))
        .ok_or_else(|| encode_err(path, format!("no channel `{name}`")))?;
    Ok((size.width(), size.height(), ch.sample_data.values_as_f32().collect()))
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn buffers_round_trip_through_their_files() {
        let (w, h) = (5u32, 3u32);
        let mut v = ViewBuffers::new(w, h);
        for i in 0..(w * h) as usize {
            v.depth[i] = 0.25 * i as f32;
            v.mask[i] = (i * 1000) as u16;
            v.normals[i] = Vec3::new(i as f32, -1.0, 0.5);
        }
        let dir = std::env::temp_dir().join(format!("gg-film-{}", std::process::id()));
        v.write_depth(&dir.join("d.exr")).unwrap();
        v.write_mask(&dir.join("m.png")).unwrap();
        v.write_normals(&dir.join("n.exr")).unwrap();
        let (rw, rh, d) = read_exr_channel(&dir.join("d.exr"), "Z").unwrap();
        assert_eq!((rw, rh), (5, 3));
        assert_eq!(d, v.depth);
        let (_, _, g) = read_exr_channel(&dir.join("n.exr"), "G").unwrap();
        assert!(g.iter().all(|&x| x == -1.0));
        let m = image::open(dir.join("m.png")).unwrap().into_luma16();
        assert_eq!(m.as_raw(), &v.mask);
        std::fs::remove_dir_all(dir).ok();
    }
    #[test]
    fn srgb_transfer_hits_its_anchor_points() {
        assert_eq!(linear_to_srgb(0.0), 0.0);
        assert!((linear_to_srgb(1.0) - 1.0).abs() < 1e-6);
        assert!((linear_to_srgb(0.214_041) - 0.5).abs() < 1e-4, "mid grey");
    }
}
