//! Synthetic transparent-object datasets (`glassgrasp generate`): the config, one scene's
//! generation and commit, the output layouts (native, BOP, TransCG-style depth completion) and
//! the manifest.
//!
//! ```text
//! <out>/dataset.json                         manifest: config, hash, seeds, statistics (rebuilt every run)
//! <out>/scenes/<index>.json                  per-scene record; written last, so it marks a finished scene
//! <out>/.staging/<index>/                    a scene being made (removed when done; redone when found)
//! <out>/native/<index>/                      layout `native`
//! <out>/bop/{camera.json, models/, train_pbr/<index>/}                  layout `bop`
//! <out>/depth_completion/{metadata.json, camera_intrinsics/, scene<index+1>/}   layout `depth_completion`
//! ```
pub mod bop;
pub mod config;
pub mod manifest;
pub mod scene;
pub mod transcg;

use anyhow::Context;
use image::{ExtendedColorType, ImageEncoder, codecs::png::PngEncoder};
use std::path::Path;

/// Writes an 8- or 16-bit grey PNG atomically (`bytes` in native endianness for 16 bit).
fn write_png(path: &Path, bytes: &[u8], w: u32, h: u32, color: ExtendedColorType) -> anyhow::Result<()> {
    let mut buf = Vec::new();
    PngEncoder::new(&mut buf).write_image(bytes, w, h, color).with_context(|| format!("encoding {}", path.display()))?;
    scenes::mesh::write_atomic(path, &buf)?;
    Ok(())
}

/// Writes an 8-bit grey PNG atomically.
pub fn write_png_l8(path: &Path, values: &[u8], w: u32, h: u32) -> anyhow::Result<()> {
    write_png(path, values, w, h, ExtendedColorType::L8)
}

/// Writes a 16-bit grey PNG atomically.
pub fn write_png_l16(path: &Path, values: &[u16], w: u32, h: u32) -> anyhow::Result<()> {
    let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_ne_bytes()).collect();
    write_png(path, &bytes, w, h, ExtendedColorType::L16)
}

/// Reads a 16-bit grey PNG (an instance mask): (width, height, row-major values).
pub fn read_png_l16(path: &Path) -> anyhow::Result<(u32, u32, Vec<u16>)> {
    let img = image::open(path).with_context(|| format!("reading {}", path.display()))?.into_luma16();
    Ok((img.width(), img.height(), img.into_raw()))
}

/// Reads a single-channel depth EXR (channel `Z`, m, 0 = no return).
pub fn read_depth(path: &Path) -> anyhow::Result<Vec<f32>> {
    Ok(renderer::film::read_exr_channel(path, "Z")?.2)
}

/// Depth in m to an integer image: `round(z / unit_m)`, 0 for no return (0, NaN, ≤ 0) and for
/// depths beyond the 16-bit range.
pub fn quantise_depth(z: &[f32], unit_m: f64) -> Vec<u16> {
    z.iter()
        .map(|&z| {
            let q = (z as f64 / unit_m).round();
            if z > 0.0 && q.is_finite() && q <= u16::MAX as f64 { q as u16 } else { 0 }
        })
        .collect()
}

/// Copies a file atomically (read, then temp + rename).
pub fn copy_atomic(from: &Path, to: &Path) -> anyhow::Result<()> {
    let bytes = std::fs::read(from).with_context(|| format!("reading {}", from.display()))?;
    scenes::mesh::write_atomic(to, &bytes)?;
    Ok(())
}

/// Writes a value as pretty JSON atomically.
pub fn write_json<T: serde::Serialize>(path: &Path, value: &T) -> anyhow::Result<()> {
    let text = serde_json::to_string_pretty(value).with_context(|| format!("serialising {}", path.display()))?;
    scenes::mesh::write_atomic(path, text.as_bytes())?;
    Ok(())
}
