//! Held-out evaluation: PSNR and SSIM of rendered colour against the view's image, and the error
//! of the expected and the median depth against the view's depth map, separately on glass pixels
//! (mask id in a given list) and on all other pixels with a depth return whose surface lies inside
//! the model's scene bound (what lies beyond the bound is background to the model, not geometry).
use super::checkpoint::write_atomic;
use super::data::{Aabb, Dataset, View};
use super::field::RadianceField;
use super::occupancy::OccupancyGrid;
use super::render::{Ray, RenderedView, render_view_bg};
use crate::error::{PipelineError, Result};
use glam::Vec3;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Peak signal-to-noise ratio (dB) of two equally long colour buffers in [0, 1].
pub fn psnr(a: &[[f32; 3]], b: &[[f32; 3]]) -> f32 {
    let mse = a.iter().zip(b).map(|(x, y)| (0..3).map(|c| ((x[c] - y[c]) as f64).powi(2)).sum::<f64>()).sum::<f64>()
        / (3.0 * a.len().max(1) as f64);
    (-10.0 * mse.max(1e-12).log10()) as f32
}

/// Separable Gaussian blur (σ = 1.5, 11 taps) keeping only the positions where the window fits
/// ("valid"); returns the blurred image and its size.
fn blur_valid(img: &[f64], w: usize, h: usize) -> (Vec<f64>, usize, usize) {
    const R: usize = 5;
    let k: Vec<f64> = (0..=2 * R).map(|i| (-((i as f64 - R as f64).powi(2)) / (2.0 * 1.5 * 1.5)).exp()).collect();
    let s: f64 = k.iter().sum();
    let k: Vec<f64> = k.iter().map(|v| v / s).collect();
    if w <= 2 * R || h <= 2 * R {
        return (Vec::new(), 0, 0);
    }
    let (w2, h2) = (w - 2 * R, h - 2 * R);
    let mut tmp = vec![0.0; w2 * h];
    for y in 0..h {
        for x in 0..w2 {
            tmp[y * w2 + x] = (0..=2 * R).map(|i| k[i] * img[y * w + x + i]).sum();
        }
    }
    let mut out = vec![0.0; w2 * h2];
    for y in 0..h2 {
        for x in 0..w2 {
            out[y * w2 + x] = (0..=2 * R).map(|i| k[i] * tmp[(y + i) * w2 + x]).sum();
        }
    }
    (out, w2, h2)
}

/// Structural similarity (Wang et al. 2004: Gaussian window σ 1.5 of 11 px, K₁ 0.01, K₂ 0.03,
/// dynamic range 1) of two `w × h` colour images in [0, 1], averaged over channels and the
/// positions where the window fits. Images smaller than the window give 1 if equal, else the
/// global SSIM.
pub fn ssim(a: &[[f32; 3]], b: &[[f32; 3]], w: usize, h: usize) -> f32 {
    let (c1, c2) = (0.01f64.powi(2), 0.03f64.powi(2));
    let mut total = 0.0;
    for c in 0..3 {
        let x: Vec<f64> = a.iter().map(|p| p[c] as f64).collect();
        let y: Vec<f64> = b.iter().map(|p| p[c] as f64).collect();
        let xx: Vec<f64> = x.iter().map(|v| v * v).collect();
        let yy: Vec<f64> = y.iter().map(|v| v * v).collect();
        let xy: Vec<f64> = x.iter().zip(&y).map(|(p, q)| p * q).collect();
        let (mx, w2, h2) = blur_valid(&x, w, h);
        if w2 * h2 == 0 {
            let n = x.len().max(1) as f64;
            let (ux, uy) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
            let vx = xx.iter().sum::<f64>() / n - ux * ux;
            let vy = yy.iter().sum::<f64>() / n - uy * uy;
            let cxy = xy.iter().sum::<f64>() / n - ux * uy;
            total += ((2.0 * ux * uy + c1) * (2.0 * cxy + c2)) / ((ux * ux + uy * uy + c1) * (vx + vy + c2));
            continue;
        }
        let (my, _, _) = blur_valid(&y, w, h);
        let (mxx, _, _) = blur_valid(&xx, w, h);
        let (myy, _, _) = blur_valid(&yy, w, h);
        let (mxy, _, _) = blur_valid(&xy, w, h);
        let mut sum = 0.0;
        for i in 0..mx.len() {
            let (ux, uy) = (mx[i], my[i]);
            let (vx, vy, cxy) = (mxx[i] - ux * ux, myy[i] - uy * uy, mxy[i] - ux * uy);
            sum += ((2.0 * ux * uy + c1) * (2.0 * cxy + c2)) / ((ux * ux + uy * uy + c1) * (vx + vy + c2));
        }
        total += sum / mx.len() as f64;
    }
    (total / 3.0) as f32
}

/// Depth error over a set of pixels, m.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DepthError {
    /// Pixels counted.
    pub pixels: usize,
    /// Mean absolute z-depth error, m.
    pub mae: f32,
    /// Root-mean-square z-depth error, m.
    pub rmse: f32,
    /// Median absolute error, m.
    pub median: f32,
}

impl DepthError {
    fn of(mut errors: Vec<f32>) -> Option<DepthError> {
        if errors.is_empty() {
            return None;
        }
        let n = errors.len();
        let mae = errors.iter().map(|e| *e as f64).sum::<f64>() / n as f64;
        let rmse = (errors.iter().map(|e| (*e as f64).powi(2)).sum::<f64>() / n as f64).sqrt();
        errors.sort_by(|a, b| a.total_cmp(b));
        Some(DepthError { pixels: n, mae: mae as f32, rmse: rmse as f32, median: errors[n / 2] })
    }
}

/// Metrics of one held-out view.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ViewMetrics {
    /// Camera (image stem) name.
    pub view: String,
    /// PSNR of the colour render, dB.
    pub psnr: f32,
    /// SSIM of the colour render.
    pub ssim: f32,
    /// Depth error on pixels whose mask id is one of the glass ids (needs mask and depth).
    pub depth_glass: Option<DepthError>,
    /// Depth error on the other pixels with a depth return (all of them when there is no mask).
    pub depth_opaque: Option<DepthError>,
    /// Error of the median depth (where the opacity reaches ½, nerfstudio's `depth`) on the
    /// glass pixels; `depth_glass` scores the expected depth.
    #[serde(default)]
    pub median_depth_glass: Option<DepthError>,
    /// Error of the median depth on the other pixels, as `depth_opaque`.
    #[serde(default)]
    pub median_depth_opaque: Option<DepthError>,
    /// Pixels with a depth return left out of both depth errors because their surface lies
    /// outside the model's bound.
    #[serde(default)]
    pub depth_outside_bound: usize,
}

/// Compares a render with its view. `glass_ids` are the mask ids of glass objects (the caller
/// knows them; the pipeline does not read scene files). `bg` is the colour that transparent image
/// pixels are composited onto. Depth is scored only where the true surface (the view's depth
/// along the pixel centre's ray) lies inside `bound` (world m, 1 mm tolerance).
pub fn evaluate(render: &RenderedView, view: &View, glass_ids: &[u16], bg: Vec3, bound: &Aabb) -> Result<ViewMetrics> {
    let n = (render.width * render.height) as usize;
    if view.rgba.len() != n {
        return Err(PipelineError::invalid(
            "render",
            format!("view `{}` has {} pixels, render {n}", view.camera.name, view.rgba.len()),
        ));
    }
    let truth: Vec<[f32; 3]> = view.rgba.iter().map(|p| std::array::from_fn(|c| p[c] * p[3] + bg[c] * (1.0 - p[3]))).collect();
    let (mut glass, mut opaque) = (Vec::new(), Vec::new());
    let (mut glass_median, mut opaque_median) = (Vec::new(), Vec::new());
    let mut outside = 0;
    let cam = &view.camera;
    let forward = cam.world_from_camera.transform_vector(Vec3::Z);
    let grown = Aabb { min: bound.min - Vec3::splat(1e-3), max: bound.max + Vec3::splat(1e-3) };
    if let Some(depth) = &view.depth {
        for i in 0..n {
            if depth[i] <= 0.0 {
                continue;
            }
            let (px, py) = ((i as u32 % cam.width) as f32 + 0.5, (i as u32 / cam.width) as f32 + 0.5);
            let ray = Ray::through_pixel(cam, glam::Vec2::new(px, py));
            if !grown.contains(ray.origin + depth[i] / ray.dir.dot(forward) * ray.dir) {
                outside += 1;
                continue;
            }
            let e = (render.depth_z[i] - depth[i]).abs();
            let e_median = (render.median_depth_z[i] - depth[i]).abs();
            let is_glass = view.mask.as_ref().is_some_and(|m| glass_ids.contains(&m[i]));
            if is_glass {
                glass.push(e);
                glass_median.push(e_median);
            } else {
                opaque.push(e);
                opaque_median.push(e_median);
            }
        }
    }
    Ok(ViewMetrics {
        view: view.camera.name.clone(),
        psnr: psnr(&render.rgb, &truth),
        ssim: ssim(&render.rgb, &truth, render.width as usize, render.height as usize),
        depth_glass: DepthError::of(glass),
        depth_opaque: DepthError::of(opaque),
        median_depth_glass: DepthError::of(glass_median),
        median_depth_opaque: DepthError::of(opaque_median),
        depth_outside_bound: outside,
    })
}

/// Renders view `v` of `data` through its camera's pixel centres and scores it ([`evaluate`]).
/// A data set whose images have transparency is scored on black (the NeRF-synthetic convention);
/// opaque images against the model's own background beyond the bound (the learned one, or black).
pub fn render_and_evaluate(
    field: &dyn RadianceField,
    grid: &OccupancyGrid,
    data: &Dataset,
    v: usize,
    glass_ids: &[u16],
) -> Result<(RenderedView, ViewMetrics)> {
    let view = data
        .views
        .get(v)
        .ok_or_else(|| PipelineError::invalid("view", format!("{v} is not in a data set of {}", data.views.len())))?;
    let bg = Vec3::ZERO;
    let transparent = data.views.iter().any(|w| w.rgba.iter().any(|p| p[3] < 1.0));
    let render = render_view_bg(field, grid, &view.camera, transparent.then_some(bg));
    let metrics = evaluate(&render, view, glass_ids, bg, &field.model().region)?;
    Ok((render, metrics))
}

/// Writes a colour buffer (display values in [0, 1]) as an 8-bit RGB PNG.
pub fn write_png(path: &Path, width: u32, height: u32, rgb: &[[f32; 3]]) -> Result<()> {
    let bytes: Vec<u8> = rgb.iter().flat_map(|p| p.map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8)).collect();
    let mut out = Vec::new();
    image::ImageEncoder::write_image(
        image::codecs::png::PngEncoder::new(&mut out),
        &bytes,
        width,
        height,
        image::ExtendedColorType::Rgb8,
    )
    .map_err(|e| PipelineError::invalid("png", format!("{}: {e}", path.display())))?;
    write_atomic(path, &out)
}

/// Writes a z-depth buffer (m, 0 = none) as a single-channel f32 EXR with channel `Z`.
pub fn write_depth_exr(path: &Path, width: u32, height: u32, depth: &[f32]) -> Result<()> {
    use exr::prelude::*;
    let ch = AnyChannel::new("Z", FlatSamples::F32(depth.to_vec()));
    let img = Image::from_channels((width as usize, height as usize), AnyChannels::sort(SmallVec::from_vec(vec![ch])));
    let mut buf = std::io::Cursor::new(Vec::new());
    img.write().to_buffered(&mut buf).map_err(|e| PipelineError::invalid("exr", format!("{}: {e}", path.display())))?;
    write_atomic(path, &buf.into_inner())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn noise(seed: u64, n: usize) -> Vec<[f32; 3]> {
        (0..n).map(|i| std::array::from_fn(|c| scenes::rng::uniform(seed, &[i as u64, c as u64]))).collect()
    }

    #[test]
    fn psnr_of_a_known_error() {
        let a = vec![[0.5f32; 3]; 100];
        let b = vec![[0.6f32; 3]; 100];
        assert!((psnr(&a, &b) - 20.0).abs() < 1e-3); // mse 0.01
    }

    #[test]
    fn ssim_is_one_for_equal_images_and_drops_with_noise() {
        let (w, h) = (32, 24);
        let a = noise(1, w * h);
        assert!((ssim(&a, &a, w, h) - 1.0).abs() < 1e-6);
        let b = noise(2, w * h);
        assert!(ssim(&a, &b, w, h) < 0.1);
        // A constant offset keeps structure: SSIM stays high.
        let c: Vec<[f32; 3]> = a.iter().map(|p| p.map(|v| v * 0.9 + 0.05)).collect();
        assert!(ssim(&a, &c, w, h) > 0.9);
    }
}
