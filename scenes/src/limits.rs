//! The limits every spec, `scene.json` and render override is checked against, and the range
//! checks whose errors name the field.
use crate::error::{Result, SceneError};

/// Smallest image side a spec, a `scene.json` or a render override may ask for, px.
pub const MIN_IMAGE_SIDE: u32 = 8;
/// Largest image side a spec, a `scene.json` or a render override may ask for, px.
pub const MAX_IMAGE_SIDE: u32 = 8192;
/// Most samples per pixel a spec, a `scene.json` or a render override may ask for.
pub const MAX_SPP: u32 = 1 << 16;
/// Longest path (scattering events) a spec, a `scene.json` or a render override may ask for.
pub const MAX_DEPTH: u32 = 1024;
/// Most memory, bytes, the buffers of one rendered view (image, ground truth, tiles and encoder,
/// as estimated by the renderer) may take: 4 GiB.
pub const MAX_VIEW_MEMORY_BYTES: u64 = 4 << 30;

/// Checks `value` lies in `[lo, hi]`, naming `field` otherwise.
pub fn check_range(field: &str, value: f32, lo: f32, hi: f32) -> Result<()> {
    if value.is_finite() && (lo..=hi).contains(&value) {
        Ok(())
    } else {
        Err(SceneError::invalid(field, value, format!("must be within [{lo}, {hi}]")))
    }
}

/// Checks an image size against [`MIN_IMAGE_SIDE`] … [`MAX_IMAGE_SIDE`]; `prefix` names the
/// fields (`<prefix>.width`, `<prefix>.height`).
pub fn check_image(prefix: &str, w: u32, h: u32) -> Result<()> {
    for (name, v) in [("width", w), ("height", h)] {
        if !(MIN_IMAGE_SIDE..=MAX_IMAGE_SIDE).contains(&v) {
            return Err(SceneError::invalid(
                format!("{prefix}.{name}"),
                v,
                format!("must be within [{MIN_IMAGE_SIDE}, {MAX_IMAGE_SIDE}] pixels"),
            ));
        }
    }
    Ok(())
}
