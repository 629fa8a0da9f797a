//! COLMAP's sparse model files: our cameras ↔ `cameras.txt` / `images.txt`, and `points3D.txt` /
//! `points3D.bin` → [`PointCloud`].
//!
//! COLMAP's conventions (documented in its "Output format" page, checked against 3.8):
//! - Cameras: one line `CAMERA_ID MODEL WIDTH HEIGHT PARAMS[]`; we write `PINHOLE fx fy cx cy`
//!   (pixels). COLMAP, like us, puts the centre of the top-left pixel at (0.5, 0.5), so the
//!   principal point needs no shift.
//! - Images: two lines each. The first is `IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME`, where the
//!   Hamilton quaternion (w first) and the translation map *world to camera*
//!   (`x_cam = R x_world + t`) with OpenCV camera axes, the same axes as ours; the camera centre is
//!   `−Rᵀ t`. The second line lists `POINTS2D[]` as `(X, Y, POINT3D_ID)`; a model written from
//!   known poses leaves it empty so that COLMAP takes the keypoints from its database.
//! - Points: `POINT3D_ID X Y Z R G B ERROR TRACK[]` with `TRACK[]` as `(IMAGE_ID, POINT2D_IDX)`
//!   pairs; the binary file holds the same fields little-endian (see [`read_points3d_binary`]).
//!   Coordinates are in the frame of the model's poses, which for a model written by
//!   [`ColmapModel::write_text`] from our cameras is our world frame (metres).
use crate::cloud::PointCloud;
use crate::error::{PipelineError, Result};
use glam::{DQuat, DVec3, Vec3};
use scenes::{Camera, Pose};
use std::fmt::Write as _;
use std::path::Path;

/// COLMAP's number for the `PINHOLE` camera model (in its database and binary files).
pub const PINHOLE_MODEL_ID: i64 = 1;

/// A COLMAP `PINHOLE` camera: image size and intrinsics in pixels.
#[derive(Debug, Clone, PartialEq)]
pub struct ColmapCamera {
    /// COLMAP's camera id (positive).
    pub camera_id: u32,
    /// Width, px.
    pub width: u32,
    /// Height, px.
    pub height: u32,
    /// Focal length x, px.
    pub fx: f64,
    /// Focal length y, px.
    pub fy: f64,
    /// Principal point x, px (top-left pixel centre at 0.5).
    pub cx: f64,
    /// Principal point y, px.
    pub cy: f64,
}

impl ColmapCamera {
    /// The `PINHOLE` parameters in COLMAP's order `[fx, fy, cx, cy]`.
    pub fn params(&self) -> [f64; 4] {
        [self.fx, self.fy, self.cx, self.cy]
    }
    fn same_intrinsics(&self, other: &ColmapCamera) -> bool {
        self.width == other.width && self.height == other.height && self.params() == other.params()
    }
}

/// One registered COLMAP image: its ids, name and world→camera pose.
#[derive(Debug, Clone, PartialEq)]
pub struct ColmapImage {
    /// COLMAP's image id (positive); must equal the id in the database the model is used with.
    pub image_id: u32,
    /// The [`ColmapCamera::camera_id`] it was taken with.
    pub camera_id: u32,
    /// Image path relative to COLMAP's `--image_path` (e.g. `images/view_000.png`).
    pub name: String,
    /// Rotation world → camera (OpenCV camera axes), unit Hamilton quaternion.
    pub rotation_camera_from_world: DQuat,
    /// Translation world → camera, m: `x_cam = R x_world + t`.
    pub translation_camera_from_world: DVec3,
}

impl ColmapImage {
    /// Camera centre in the world frame, m (`−Rᵀ t`).
    pub fn centre_world(&self) -> DVec3 {
        -(self.rotation_camera_from_world.inverse() * self.translation_camera_from_world)
    }
}

/// The ids COLMAP gave one image (read from its database), used to write a model that matches it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ImageIds {
    /// COLMAP's image id.
    pub image_id: u32,
    /// COLMAP's camera id of the image.
    pub camera_id: u32,
    /// The image name as stored by COLMAP (path relative to its `--image_path`).
    pub name: String,
}

/// A COLMAP sparse model without points: cameras and registered images with known poses.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ColmapModel {
    /// Cameras, sorted by id.
    pub cameras: Vec<ColmapCamera>,
    /// Images, in the order of the cameras they were made from.
    pub images: Vec<ColmapImage>,
}

impl ColmapModel {
    /// Converts our cameras (OpenCV, `world_from_camera`) into a COLMAP model. `ids[i]` gives the
    /// image id, camera id and name COLMAP uses for `cameras[i]`; images that share a camera id
    /// must have identical intrinsics. Poses are inverted in f64, so writing and reading back
    /// loses only the final rounding to our f32 poses.
    pub fn from_cameras(cameras: &[Camera], ids: &[ImageIds]) -> Result<Self> {
        if cameras.len() != ids.len() {
            return Err(PipelineError::invalid(
                "colmap image ids",
                format!("{} cameras but {} id entries", cameras.len(), ids.len()),
            ));
        }
        let mut model = ColmapModel::default();
        for (cam, id) in cameras.iter().zip(ids) {
            if id.image_id == 0 || id.camera_id == 0 {
                return Err(PipelineError::invalid(
                    "colmap image ids",
                    format!("image `{}`: ids must be positive (image {}, camera {})", id.name, id.image_id, id.camera_id),
                ));
            }
            if id.name.is_empty() || id.name.chars().any(char::is_whitespace) {
                return Err(PipelineError::invalid(
                    "colmap image name",
                    format!("`{}` (camera `{}`) must be non-empty and without spaces", id.name, cam.name),
                ));
            }
            if model.images.iter().any(|i| i.image_id == id.image_id || i.name == id.name) {
                return Err(PipelineError::invalid(
                    "colmap image ids",
                    format!("image id {} or name `{}` appears twice", id.image_id, id.name),
                ));
            }
            let colmap_cam = ColmapCamera {
                camera_id: id.camera_id,
                width: cam.width,
                height: cam.height,
                fx: cam.fx as f64,
                fy: cam.fy as f64,
                cx: cam.cx as f64,
                cy: cam.cy as f64,
            };
            match model.cameras.iter().find(|c| c.camera_id == id.camera_id) {
                Some(existing) if !existing.same_intrinsics(&colmap_cam) => {
                    return Err(PipelineError::invalid(
                        "colmap camera ids",
                        format!(
                            "camera id {} is shared by images with different intrinsics ({existing:?} vs camera `{}`)",
                            id.camera_id, cam.name
                        ),
                    ));
                }
                Some(_) => {}
                None => model.cameras.push(colmap_cam),
            }
            let (rotation, translation) = camera_from_world_f64(&cam.world_from_camera);
            model.images.push(ColmapImage {
                image_id: id.image_id,
                camera_id: id.camera_id,
                name: id.name.clone(),
                rotation_camera_from_world: rotation,
                translation_camera_from_world: translation,
            });
        }
        model.cameras.sort_by_key(|c| c.camera_id);
        Ok(model)
    }

    /// Back to our cameras (OpenCV, `world_from_camera`), named after the image file stem as
    /// `scenes::frame::TransformsJson::cameras` names them.
    pub fn to_cameras(&self) -> Result<Vec<Camera>> {
        self.images
            .iter()
            .map(|img| {
                let cam = self.cameras.iter().find(|c| c.camera_id == img.camera_id).ok_or_else(|| {
                    PipelineError::invalid(
                        "colmap model",
                        format!("image {} `{}` uses camera {} which is not in the model", img.image_id, img.name, img.camera_id),
                    )
                })?;
                let r = img.rotation_camera_from_world.inverse();
                let centre = -(r * img.translation_camera_from_world);
                Ok(Camera {
                    name: Path::new(&img.name).file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default(),
                    width: cam.width,
                    height: cam.height,
                    fx: cam.fx as f32,
                    fy: cam.fy as f32,
                    cx: cam.cx as f32,
                    cy: cam.cy as f32,
                    world_from_camera: Pose::new(r.as_quat(), centre.as_vec3()),
                })
            })
            .collect()
    }

    /// Writes `cameras.txt`, `images.txt` (with empty POINTS2D lines) and an empty `points3D.txt`
    /// into `dir` (created if missing), each through a temporary name and a rename.
    pub fn write_text(&self, dir: &Path) -> Result<()> {
        std::fs::create_dir_all(dir).map_err(|e| PipelineError::io(dir, e))?;
        let mut cameras = String::from("# Camera list with one line of data per camera:\n");
        cameras.push_str("#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n");
        let _ = writeln!(cameras, "# Number of cameras: {}", self.cameras.len());
        for c in &self.cameras {
            let _ = writeln!(cameras, "{} PINHOLE {} {} {} {} {} {}", c.camera_id, c.width, c.height, c.fx, c.fy, c.cx, c.cy);
        }
        let mut images = String::from("# Image list with two lines of data per image:\n");
        images.push_str("#   IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME\n");
        images.push_str("#   POINTS2D[] as (X, Y, POINT3D_ID)\n");
        let _ = writeln!(images, "# Number of images: {}, mean observations per image: 0", self.images.len());
        for i in &self.images {
            let (q, t) = (i.rotation_camera_from_world, i.translation_camera_from_world);
            let _ = writeln!(
                images,
                "{} {} {} {} {} {} {} {} {} {}",
                i.image_id, q.w, q.x, q.y, q.z, t.x, t.y, t.z, i.camera_id, i.name
            );
            images.push('\n'); // POINTS2D: none, COLMAP takes the keypoints from the database.
        }
        let points = "# 3D point list with one line of data per point:\n\
                      #   POINT3D_ID, X, Y, Z, R, G, B, ERROR, TRACK[] as (IMAGE_ID, POINT2D_IDX)\n\
                      # Number of points: 0, mean track length: 0\n";
        write_atomic(&dir.join("cameras.txt"), cameras.as_bytes())?;
        write_atomic(&dir.join("images.txt"), images.as_bytes())?;
        write_atomic(&dir.join("points3D.txt"), points.as_bytes())
    }

    /// Reads `cameras.txt` and `images.txt` from `dir` (POINTS2D lines are checked and skipped).
    /// Only the `PINHOLE` and `SIMPLE_PINHOLE` models are accepted.
    pub fn read_text(dir: &Path) -> Result<Self> {
        let cameras_path = dir.join("cameras.txt");
        let text = read_text_file(&cameras_path)?;
        let mut model = ColmapModel::default();
        for (n, line) in text.lines().enumerate() {
            let line = line.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            let err = |m: String| PipelineError::Parse { path: cameras_path.clone(), message: format!("line {}: {m}", n + 1) };
            let f: Vec<&str> = line.split_whitespace().collect();
            if f.len() < 4 {
                return Err(err(format!("expected CAMERA_ID MODEL WIDTH HEIGHT PARAMS[], got `{line}`")));
            }
            let params: Vec<f64> =
                f[4..].iter().map(|s| parse_num::<f64>(s, "PARAMS")).collect::<std::result::Result<_, _>>().map_err(err)?;
            let (fx, fy, cx, cy) = match (f[1], params.as_slice()) {
                ("PINHOLE", [fx, fy, cx, cy]) => (*fx, *fy, *cx, *cy),
                ("SIMPLE_PINHOLE", [f, cx, cy]) => (*f, *f, *cx, *cy),
                (m, p) => {
                    return Err(err(format!(
                        "camera model {m} with {} parameters is not supported (PINHOLE or SIMPLE_PINHOLE)",
                        p.len()
                    )));
                }
            };
            model.cameras.push(ColmapCamera {
                camera_id: parse_num(f[0], "CAMERA_ID").map_err(err)?,
                width: parse_num(f[2], "WIDTH").map_err(err)?,
                height: parse_num(f[3], "HEIGHT").map_err(err)?,
                fx,
                fy,
                cx,
                cy,
            });
        }
        model.cameras.sort_by_key(|c| c.camera_id);

        let images_path = dir.join("images.txt");
        let text = read_text_file(&images_path)?;
        let mut lines = text.lines().enumerate();
        while let Some((n, line)) = lines.next() {
            let line = line.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            let err = |m: String| PipelineError::Parse { path: images_path.clone(), message: format!("line {}: {m}", n + 1) };
            let f: Vec<&str> = line.split_whitespace().collect();
            if f.len() != 10 {
                return Err(err(format!("expected IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME, got `{line}`")));
            }
            let v: Vec<f64> =
                f[1..8].iter().map(|s| parse_num::<f64>(s, "pose")).collect::<std::result::Result<_, _>>().map_err(err)?;
            let q = DQuat::from_xyzw(v[1], v[2], v[3], v[0]);
            let unit = (q.length() - 1.0).abs() < 1e-3; // false for NaN too
            if !unit {
                return Err(err(format!("quaternion {:?} is not unit length", &v[..4])));
            }
            model.images.push(ColmapImage {
                image_id: parse_num(f[0], "IMAGE_ID").map_err(err)?,
                camera_id: parse_num(f[8], "CAMERA_ID").map_err(err)?,
                name: f[9].to_string(),
                rotation_camera_from_world: q.normalize(),
                translation_camera_from_world: DVec3::new(v[4], v[5], v[6]),
            });
            // The POINTS2D line always follows (possibly empty), as COLMAP reads it.
            if let Some((m, points)) = lines.next() {
                let count = points.split_whitespace().count();
                if count % 3 != 0 {
                    return Err(PipelineError::Parse {
                        path: images_path.clone(),
                        message: format!("line {}: POINTS2D has {count} numbers, not a multiple of 3", m + 1),
                    });
                }
            }
        }
        Ok(model)
    }
}

/// `world_from_camera` (f32) → COLMAP's world→camera rotation and translation, computed in f64.
fn camera_from_world_f64(world_from_camera: &Pose) -> (DQuat, DVec3) {
    let r = world_from_camera.rotation.as_dquat().normalize().inverse();
    let t = -(r * world_from_camera.translation.as_dvec3());
    (r, t)
}

/// One point of a COLMAP sparse model.
#[derive(Debug, Clone, PartialEq)]
pub struct ColmapPoint {
    /// COLMAP's point id.
    pub id: u64,
    /// Position in the model's frame (our world frame for models written from our cameras), m.
    pub position: DVec3,
    /// Colour as COLMAP stores it: 8-bit sRGB sampled from the images.
    pub color: [u8; 3],
    /// Mean reprojection error, px.
    pub error: f64,
    /// Number of image observations in the point's track.
    pub track_length: usize,
}

/// Reads a `points3D.txt`.
pub fn read_points3d_text(path: &Path) -> Result<Vec<ColmapPoint>> {
    let text = read_text_file(path)?;
    let mut points = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let err = |m: String| PipelineError::Parse { path: path.into(), message: format!("line {}: {m}", n + 1) };
        let f: Vec<&str> = line.split_whitespace().collect();
        if f.len() < 8 || !(f.len() - 8).is_multiple_of(2) {
            return Err(err(format!(
                "expected POINT3D_ID X Y Z R G B ERROR then (IMAGE_ID, POINT2D_IDX) pairs, got {} fields",
                f.len()
            )));
        }
        let xyz: Vec<f64> =
            f[1..4].iter().map(|s| parse_num::<f64>(s, "X/Y/Z")).collect::<std::result::Result<_, _>>().map_err(err)?;
        for pair in f[8..].chunks(2) {
            parse_num::<u32>(pair[0], "IMAGE_ID").map_err(err)?;
            parse_num::<u32>(pair[1], "POINT2D_IDX").map_err(err)?;
        }
        points.push(ColmapPoint {
            id: parse_num(f[0], "POINT3D_ID").map_err(err)?,
            position: DVec3::new(xyz[0], xyz[1], xyz[2]),
            color: [parse_num(f[4], "R").map_err(err)?, parse_num(f[5], "G").map_err(err)?, parse_num(f[6], "B").map_err(err)?],
            error: parse_num(f[7], "ERROR").map_err(err)?,
            track_length: (f.len() - 8) / 2,
        });
    }
    Ok(points)
}

/// Reads a `points3D.bin`: little-endian `u64` point count, then per point `u64` id, 3 × `f64`
/// position, 3 × `u8` colour, `f64` error, `u64` track length and that many
/// (`u32` image id, `u32` point2D index) pairs.
pub fn read_points3d_binary(path: &Path) -> Result<Vec<ColmapPoint>> {
    let bytes = std::fs::read(path).map_err(|e| PipelineError::io(path, e))?;
    let mut r = ByteReader { bytes: &bytes, pos: 0, path };
    let count = r.u64()?;
    // Each point takes at least 51 bytes: refuse counts the file cannot hold before allocating.
    if count > (bytes.len() as u64) / 51 {
        return Err(r.error(format!("point count {count} does not fit in a file of {} bytes", bytes.len())));
    }
    let mut points = Vec::with_capacity(count as usize);
    for _ in 0..count {
        let id = r.u64()?;
        let position = DVec3::new(r.f64()?, r.f64()?, r.f64()?);
        let color = [r.u8()?, r.u8()?, r.u8()?];
        let error = r.f64()?;
        let track = r.u64()?;
        let remaining = (bytes.len() - r.pos) as u64;
        if track > remaining / 8 {
            return Err(r.error(format!("point {id}: track length {track} runs past the end of the file")));
        }
        r.pos += track as usize * 8; // (image id, point2D index) pairs: not needed for the cloud.
        points.push(ColmapPoint { id, position, color, error, track_length: track as usize });
    }
    if r.pos != bytes.len() {
        return Err(r.error(format!("{} bytes left after {count} points", bytes.len() - r.pos)));
    }
    Ok(points)
}

/// Reads the points of a sparse model folder: `points3D.bin` when present, else `points3D.txt`.
pub fn read_points3d(model_dir: &Path) -> Result<Vec<ColmapPoint>> {
    let bin = model_dir.join("points3D.bin");
    if bin.exists() { read_points3d_binary(&bin) } else { read_points3d_text(&model_dir.join("points3D.txt")) }
}

/// The points as a cloud in the model's frame (our world frame, m), colours converted from
/// COLMAP's 8-bit sRGB to linear RGB in [0, 1].
pub fn points_to_cloud(points: &[ColmapPoint]) -> PointCloud {
    PointCloud {
        points: points.iter().map(|p| p.position.as_vec3()).collect(),
        colors: points.iter().map(|p| Vec3::from_array(p.color.map(|c| srgb_to_linear(c as f32 / 255.0)))).collect(),
        normals: Vec::new(),
    }
}

/// The sRGB transfer function inverted: sRGB value in [0, 1] → linear value in [0, 1].
pub(crate) fn srgb_to_linear(c: f32) -> f32 {
    if c <= 0.04045 { c / 12.92 } else { ((c + 0.055) / 1.055).powf(2.4) }
}

struct ByteReader<'a> {
    bytes: &'a [u8],
    pos: usize,
    path: &'a Path,
}

impl ByteReader<'_> {
    fn error(&self, message: String) -> PipelineError {
        PipelineError::Parse { path: self.path.into(), message: format!("byte {}: {message}", self.pos) }
    }
    fn take<const N: usize>(&mut self) -> Result<[u8; N]> {
        let slice =
            self.bytes.get(self.pos..self.pos + N).ok_or_else(|| self.error(format!("file ends inside a {N}-byte field")))?;
        self.pos += N;
        Ok(slice.try_into().expect("slice of length N"))
    }
    fn u8(&mut self) -> Result<u8> {
        Ok(self.take::<1>()?[0])
    }
    fn u64(&mut self) -> Result<u64> {
        Ok(u64::from_le_bytes(self.take()?))
    }
    fn f64(&mut self) -> Result<f64> {
        Ok(f64::from_le_bytes(self.take()?))
    }
}

fn parse_num<T: std::str::FromStr>(s: &str, field: &str) -> std::result::Result<T, String> {
    s.parse().map_err(|_| format!("{field}: `{s}` is not a valid number"))
}

fn read_text_file(path: &Path) -> Result<String> {
    std::fs::read_to_string(path).map_err(|e| PipelineError::io(path, e))
}

/// The crate's one atomic writer (temporary sibling + rename).
pub(crate) use crate::cloud::ply::write_atomic;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn srgb_decoding_hits_its_anchor_points() {
        assert_eq!(srgb_to_linear(0.0), 0.0);
        assert!((srgb_to_linear(1.0) - 1.0).abs() < 1e-6);
        // sRGB 188/255 ≈ 0.737 is linear 0.5 (within one 8-bit step).
        assert!((srgb_to_linear(188.0 / 255.0) - 0.5).abs() < 0.005);
        // Both branches meet at the threshold.
        assert!((srgb_to_linear(0.04045) - 0.04045 / 12.92).abs() < 1e-6);
    }

    #[test]
    fn camera_centre_is_minus_r_transpose_t() {
        let cam = Camera::look_at("c", 64, 48, 0.9, Vec3::new(0.3, -0.4, 0.5), Vec3::ZERO);
        let (r, t) = camera_from_world_f64(&cam.world_from_camera);
        let img = ColmapImage {
            image_id: 1,
            camera_id: 1,
            name: "c.png".into(),
            rotation_camera_from_world: r,
            translation_camera_from_world: t,
        };
        assert!((img.centre_world() - DVec3::new(0.3, -0.4, 0.5)).length() < 1e-6);
        // The target is straight ahead: on the camera's +z axis.
        let p = r * DVec3::ZERO + t;
        assert!(p.x.abs() < 1e-6 && p.y.abs() < 1e-6 && p.z > 0.0, "{p:?}");
    }
}
