//! Training data: a `transforms.json` (instant-ngp / nerfstudio layout) and the images, masks and
//! depth maps it names.
//!
//! Colours are kept in the images' display (sRGB-encoded) space in [0, 1], the space PSNR is
//! usually quoted in; linear EXR images are encoded to sRGB on load. Cameras are OpenCV (the
//! conversion happens in `scenes::frame`).
use crate::error::{PipelineError, Result};
use glam::Vec3;
use scenes::Camera;
use scenes::frame::TransformsJson;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// An axis-aligned box in world coordinates (m).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Aabb {
    /// Minimum corner, world m.
    pub min: Vec3,
    /// Maximum corner, world m.
    pub max: Vec3,
}

impl Aabb {
    /// Size along each axis, m.
    pub fn extent(&self) -> Vec3 {
        self.max - self.min
    }
    /// Length of the diagonal, m.
    pub fn diagonal(&self) -> f32 {
        self.extent().length()
    }
    /// World point → unit-cube coordinates of this box.
    #[inline]
    pub fn to_unit(&self, p: Vec3) -> Vec3 {
        (p - self.min) / self.extent()
    }
    /// The box scaled by `factor` about its centre (exactly itself for 1).
    pub fn scaled(&self, factor: f32) -> Aabb {
        if factor == 1.0 {
            return *self;
        }
        let (c, h) = (0.5 * (self.min + self.max), 0.5 * factor * self.extent());
        Aabb { min: c - h, max: c + h }
    }
    /// Whether `p` lies inside (boundary included).
    pub fn contains(&self, p: Vec3) -> bool {
        p.cmpge(self.min).all() && p.cmple(self.max).all()
    }
    /// Ray parameter interval `[t_near, t_far]` (t ≥ 0) inside the box for `origin + t·dir`, or None.
    pub fn intersect(&self, origin: Vec3, dir: Vec3) -> Option<(f32, f32)> {
        let inv = dir.recip();
        let t0 = (self.min - origin) * inv;
        let t1 = (self.max - origin) * inv;
        let near = t0.min(t1).max_element().max(0.0);
        let far = t0.max(t1).min_element();
        (far > near).then_some((near, far))
    }
}

/// One view: its camera and pixels (row-major, `width × height`).
#[derive(Debug, Clone, PartialEq)]
pub struct View {
    /// The camera (OpenCV axes), named after the image's file stem.
    pub camera: Camera,
    /// RGBA in [0, 1], colour sRGB-encoded; alpha is 1 where the image has none.
    pub rgba: Vec<[f32; 4]>,
    /// Instance ids (16-bit mask PNG), when the frame names a mask that exists.
    pub mask: Option<Vec<u16>>,
    /// Z-depth along the optical axis (m, 0 = no return), when the frame names a depth EXR that
    /// exists. Used only to evaluate renders, never for training.
    pub depth: Option<Vec<f32>>,
}

/// A loaded data set.
#[derive(Debug, Clone)]
pub struct Dataset {
    /// The `transforms.json` it came from.
    pub path: PathBuf,
    /// All views, in file order.
    pub views: Vec<View>,
    /// The scene bound, world m: `scene_aabb` when the file has it, otherwise instant-ngp's
    /// bound for `aabb_scale` mapped back to file units (its default transform scales file
    /// coordinates by 0.33 and centres them at 0.5 in a unit cube scaled by `aabb_scale`), i.e. the
    /// cube centred at the origin with half-side 1.5·`aabb_scale`.
    pub bound: Aabb,
}

/// What to load besides the images.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct LoadOptions {
    /// Load the instance masks named by `mask_path`; a named mask that is missing is an error.
    pub masks: bool,
    /// Load the depth maps named by `depth_file_path` (for evaluation); a named map that is
    /// missing is an error.
    pub depth: bool,
}

fn parse_err(path: &Path, message: String) -> PipelineError {
    PipelineError::Parse { path: path.to_path_buf(), message }
}

/// Reads a `transforms.json` with `scenes::frame::TransformsJson::load`; a file in instant-ngp's
/// original layout (`camera_angle_x` instead of `fl_x`, no `w`/`h`) is normalised first, taking the
/// size from the first image.
pub fn load_transforms(path: &Path) -> Result<TransformsJson> {
    if path.is_dir() {
        let inside = path.join("transforms.json");
        let hint = if inside.is_file() {
            format!("give the file: {}", inside.display())
        } else {
            "give the data set's transforms.json (`glassgrasp render` writes one per rig)".into()
        };
        return Err(parse_err(path, format!("is a folder, not a transforms.json; {hint}")));
    }
    match TransformsJson::load(path) {
        Ok(t) => Ok(t),
        Err(first) => {
            let text = std::fs::read_to_string(path).map_err(|e| PipelineError::io(path, e))?;
            // instant-ngp's original layout is an open format (any extra keys are kept): it is
            // edited as a JSON value into ours, then read as a typed `TransformsJson`.
            let mut v: serde_json::Value = serde_json::from_str(&text).map_err(|e| parse_err(path, e.to_string()))?;
            let Some(obj) = v.as_object_mut() else { return Err(parse_err(path, "top level is not an object".into())) };
            if obj.contains_key("fl_x") || !obj.contains_key("camera_angle_x") {
                return Err(PipelineError::invalid("transforms.json", first.to_string()));
            }
            let dir = path.parent().unwrap_or(Path::new("."));
            let (w, h) = match (obj.get("w").and_then(|x| x.as_u64()), obj.get("h").and_then(|x| x.as_u64())) {
                (Some(w), Some(h)) => (w as f64, h as f64),
                _ => {
                    let file = obj
                        .get("frames")
                        .and_then(|f| f.get(0))
                        .and_then(|f| f.get("file_path"))
                        .and_then(|f| f.as_str())
                        .ok_or_else(|| parse_err(path, "frames[0].file_path: missing".into()))?;
                    let img = resolve_image(dir, file)
                        .ok_or_else(|| parse_err(path, format!("frames[0].file_path: `{file}` not found")))?;
                    let (w, h) = image::image_dimensions(&img).map_err(|e| parse_err(&img, e.to_string()))?;
                    (w as f64, h as f64)
                }
            };
            let ax = obj["camera_angle_x"].as_f64().filter(|a| *a > 0.0 && *a < std::f64::consts::PI);
            let ax = ax.ok_or_else(|| parse_err(path, "camera_angle_x: must be a number in (0, π)".into()))?;
            let fx = 0.5 * w / (0.5 * ax).tan();
            let fy = match obj.get("camera_angle_y").and_then(|a| a.as_f64()) {
                Some(ay) if ay > 0.0 && ay < std::f64::consts::PI => 0.5 * h / (0.5 * ay).tan(),
                _ => fx,
            };
            obj.insert("fl_x".into(), fx.into());
            obj.insert("fl_y".into(), fy.into());
            obj.entry("cx").or_insert((0.5 * w).into());
            obj.entry("cy").or_insert((0.5 * h).into());
            obj.entry("w").or_insert((w as u64).into());
            obj.entry("h").or_insert((h as u64).into());
            let normalised = std::env::temp_dir().join(format!("gg-nerf-transforms-{}-{}.json", std::process::id(), text.len()));
            let t = std::fs::write(&normalised, serde_json::to_string(&v).unwrap_or_default())
                .map_err(|e| PipelineError::io(&normalised, e))
                .and_then(|()| {
                    TransformsJson::load(&normalised)
                        .map_err(|e| parse_err(path, e.to_string().replace(&*normalised.to_string_lossy(), "")))
                });
            std::fs::remove_file(&normalised).ok();
            t
        }
    }
}

/// The image a frame's `file_path` names: as written, or with `.png` / `.exr` / `.jpg` appended
/// (nerf-synthetic leaves the extension out).
fn resolve_image(dir: &Path, file: &str) -> Option<PathBuf> {
    let p = dir.join(file);
    if p.is_file() {
        return Some(p);
    }
    ["png", "exr", "jpg", "jpeg"].iter().map(|e| dir.join(format!("{file}.{e}"))).find(|p| p.is_file())
}

/// Linear → sRGB transfer function.
pub fn linear_to_srgb(c: f32) -> f32 {
    let c = c.clamp(0.0, 1.0);
    if c <= 0.003_130_8 { 12.92 * c } else { 1.055 * c.powf(1.0 / 2.4) - 0.055 }
}

/// sRGB → linear transfer function.
pub fn linear_from_srgb(c: f32) -> f32 {
    let c = c.clamp(0.0, 1.0);
    if c <= 0.040_45 { c / 12.92 } else { ((c + 0.055) / 1.055).powf(2.4) }
}

fn read_rgba(path: &Path) -> Result<(u32, u32, Vec<[f32; 4]>)> {
    let is_exr = path.extension().is_some_and(|e| e.eq_ignore_ascii_case("exr"));
    if is_exr {
        let img = exr::prelude::read_first_rgba_layer_from_file(
            path,
            |res, _| (res.width(), vec![[0f32, 0.0, 0.0, 1.0]; res.width() * res.height()]),
            |px: &mut (usize, Vec<[f32; 4]>), p: exr::prelude::Vec2<usize>, (r, g, b, a): (f32, f32, f32, f32)| {
                px.1[p.y() * px.0 + p.x()] = [linear_to_srgb(r), linear_to_srgb(g), linear_to_srgb(b), a.clamp(0.0, 1.0)];
            },
        )
        .map_err(|e| parse_err(path, e.to_string()))?;
        let size = img.layer_data.size;
        Ok((size.width() as u32, size.height() as u32, img.layer_data.channel_data.pixels.1))
    } else {
        let img = image::open(path).map_err(|e| parse_err(path, e.to_string()))?;
        let (w, h) = (img.width(), img.height());
        let px = img.to_rgba32f().pixels().map(|p| p.0).collect();
        Ok((w, h, px))
    }
}

fn read_mask(path: &Path) -> Result<(u32, u32, Vec<u16>)> {
    let img = image::open(path).map_err(|e| parse_err(path, e.to_string()))?;
    let g = img.to_luma16();
    Ok((g.width(), g.height(), g.into_raw()))
}

fn read_depth(path: &Path) -> Result<(u32, u32, Vec<f32>)> {
    let img = exr::prelude::read_first_flat_layer_from_file(path).map_err(|e| parse_err(path, e.to_string()))?;
    let size = img.layer_data.size;
    let chans = &img.layer_data.channel_data.list;
    let ch =
        chans.iter().find(|c| c.name.eq("Z")).or_else(|| chans.first()).ok_or_else(|| parse_err(path, "no channel".into()))?;
    let z = ch.sample_data.values_as_f32().map(|v| if v.is_finite() && v > 0.0 { v } else { 0.0 }).collect();
    Ok((size.width() as u32, size.height() as u32, z))
}

impl Dataset {
    /// Loads `transforms.json` at `path` and every image it names. Missing or unreadable images,
    /// sizes that differ from the frame's `w`×`h`, and bad poses or intrinsics are errors naming
    /// the frame and field.
    pub fn load(path: &Path, options: LoadOptions) -> Result<Dataset> {
        let tj = load_transforms(path)?;
        let dir = path.parent().unwrap_or(Path::new("."));
        let cameras = tj.cameras();
        let mut views = Vec::with_capacity(cameras.len());
        for (i, (frame, camera)) in tj.frames.iter().zip(cameras).enumerate() {
            let field_err = |field: &str, m: String| parse_err(path, format!("frames[{i}].{field}: {m}"));
            for (name, v) in [("fl_y", camera.fy), ("cx", camera.cx), ("cy", camera.cy)] {
                if !v.is_finite() || (name == "fl_y" && v <= 0.0) {
                    return Err(field_err(name, format!("{v} is not a valid value")));
                }
            }
            let img_path = resolve_image(dir, &frame.file_path)
                .ok_or_else(|| field_err("file_path", format!("image `{}` not found", dir.join(&frame.file_path).display())))?;
            let (w, h, rgba) = read_rgba(&img_path).map_err(|e| field_err("file_path", e.to_string()))?;
            if (w, h) != (camera.width, camera.height) {
                return Err(field_err(
                    "file_path",
                    format!("image is {w}×{h} but the frame says {}×{}", camera.width, camera.height),
                ));
            }
            // A file the frame names must exist: a missing one is an error, not a skipped buffer.
            let named = |field: &str, rel: &str| {
                let path = dir.join(rel);
                if path.is_file() {
                    Ok(path)
                } else {
                    Err(field_err(
                        field,
                        format!("`{}` not found (render the data set again, or remove the field)", path.display()),
                    ))
                }
            };
            let mut mask = None;
            if let (true, Some(m)) = (options.masks, &frame.mask_path) {
                let mp = named("mask_path", m)?;
                let (mw, mh, ids) = read_mask(&mp).map_err(|e| field_err("mask_path", e.to_string()))?;
                if (mw, mh) != (w, h) {
                    return Err(field_err("mask_path", format!("mask is {mw}×{mh} but the image is {w}×{h}")));
                }
                mask = Some(ids);
            }
            let mut depth = None;
            if let (true, Some(d)) = (options.depth, &frame.depth_file_path) {
                let dp = named("depth_file_path", d)?;
                let (dw, dh, z) = read_depth(&dp).map_err(|e| field_err("depth_file_path", e.to_string()))?;
                if (dw, dh) != (w, h) {
                    return Err(field_err("depth_file_path", format!("depth is {dw}×{dh} but the image is {w}×{h}")));
                }
                depth = Some(z);
            }
            views.push(View { camera, rgba, mask, depth });
        }
        let bound = match tj.scene_aabb {
            Some([lo, hi]) => Aabb { min: Vec3::from_array(lo), max: Vec3::from_array(hi) },
            None => {
                let half = 1.5 * tj.aabb_scale.max(1) as f32;
                Aabb { min: Vec3::splat(-half), max: Vec3::splat(half) }
            }
        };
        if !(bound.extent().min_element() > 0.0) || !bound.min.is_finite() || !bound.max.is_finite() {
            return Err(parse_err(path, format!("scene_aabb: {:?}..{:?} is empty", bound.min, bound.max)));
        }
        Ok(Dataset { path: path.to_path_buf(), views, bound })
    }

    /// Splits view indices into (training, held-out): every `every`-th view (starting with view
    /// `every / 2`) is held out; `every = 0` holds out none.
    pub fn split(&self, every: usize) -> (Vec<usize>, Vec<usize>) {
        (0..self.views.len()).partition(|&i| every == 0 || self.views.len() < 2 || i % every != every / 2)
    }
}
