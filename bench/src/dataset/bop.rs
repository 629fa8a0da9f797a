//! The BOP layout (BOP challenge format, as `bop_toolkit` reads it), units millimetres:
//!
//! ```text
//! bop/camera.json                                 cx, cy, fx, fy, width, height, depth_scale
//! bop/models/obj_<obj_id:06>.ply                  model in mm, object frame (binary PLY: x y z, faces)
//! bop/models/models_info.json                     per obj_id: diameter, min_*, size_* (mm), symmetries
//! bop/train_pbr/<scene:06>/scene_camera.json      per image: cam_K, cam_R_w2c, cam_t_w2c (mm), depth_scale
//! bop/train_pbr/<scene:06>/scene_gt.json          per image: [{cam_R_m2c, cam_t_m2c (mm), obj_id}]
//! bop/train_pbr/<scene:06>/scene_gt_info.json     per image: [{bbox_obj, bbox_visib, px_count_all,
//!                                                   px_count_valid, px_count_visib, visib_fract}]
//! bop/train_pbr/<scene:06>/rgb/<im:06>.png        sRGB image
//! bop/train_pbr/<scene:06>/depth/<im:06>.png      16-bit first-surface z-depth; mm = value × depth_scale
//! bop/train_pbr/<scene:06>/mask/<im:06>_<gt:06>.png        silhouette of the object alone (255)
//! bop/train_pbr/<scene:06>/mask_visib/<im:06>_<gt:06>.png  its visible part (255)
//! ```
//! Every scene's objects are unique shapes, so every object gets its own model: obj_id =
//! scene index × [`OBJ_IDS_PER_SCENE`] + its instance id. Rotations are row-major, translations in
//! mm, cameras OpenCV (as BOP). Boxes are `[x, y, w, h]` in pixels, `[-1, -1, -1, -1]` when empty.
use super::{copy_atomic, quantise_depth, read_depth, read_png_l16, write_json, write_png_l8, write_png_l16};
use glam::{Mat3, Vec2, Vec3};
use rayon::prelude::*;
use renderer::integrator::ground_truth;
use renderer::{EnvironmentLight, Instance, RenderScene};
use scenes::{Camera, Environment, Pose, ResolvedScene, SceneObject, Shape};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::io::Write;
use std::path::Path;

/// Object ids reserved per scene (instance ids are below it).
pub const OBJ_IDS_PER_SCENE: u64 = 100;

/// BOP obj_id of instance `id` of scene `index`.
pub fn obj_id(index: usize, id: u16) -> u64 {
    index as u64 * OBJ_IDS_PER_SCENE + id as u64
}

/// A continuous rotational symmetry of a model (BOP `symmetries_continuous`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ContinuousSymmetry {
    /// Unit axis, model frame.
    pub axis: [f32; 3],
    /// A point on the axis, mm.
    pub offset: [f32; 3],
}

/// One entry of `models_info.json` (mm).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelInfo {
    /// Largest distance between two model vertices, mm.
    pub diameter: f64,
    /// Bounding-box minimum x, mm.
    pub min_x: f64,
    /// Bounding-box minimum y, mm.
    pub min_y: f64,
    /// Bounding-box minimum z, mm.
    pub min_z: f64,
    /// Bounding-box extent along x, mm.
    pub size_x: f64,
    /// Bounding-box extent along y, mm.
    pub size_y: f64,
    /// Bounding-box extent along z, mm.
    pub size_z: f64,
    /// Continuous symmetries (surfaces of revolution).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub symmetries_continuous: Vec<ContinuousSymmetry>,
    /// Discrete symmetries as row-major 4×4 transforms (translation in mm).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub symmetries_discrete: Vec<[f32; 16]>,
}

/// Row-major entries of a 3×3 matrix.
fn row_major(m: Mat3) -> [f32; 9] {
    m.transpose().to_cols_array()
}

/// A row-major 4×4 transform: rotation by `angle` about `axis`, then translation `t_mm`.
fn transform4(axis: Vec3, angle: f32, t_mm: Vec3) -> [f32; 16] {
    let r = row_major(Mat3::from_axis_angle(axis, angle)).map(|v| if v.abs() < 1e-7 { 0.0 } else { v });
    [r[0], r[1], r[2], t_mm.x, r[3], r[4], r[5], t_mm.y, r[6], r[7], r[8], t_mm.z, 0.0, 0.0, 0.0, 1.0]
}

/// The object's `models_info.json` entry from its mesh (object frame) and shape.
pub fn model_info(object: &SceneObject) -> ModelInfo {
    let mesh = object.shape.mesh();
    let pts: Vec<Vec3> = mesh.positions.iter().map(|p| *p * 1000.0).collect();
    let (lo, hi) = mesh.bounds().map(|(a, b)| (a * 1000.0, b * 1000.0)).unwrap_or((Vec3::ZERO, Vec3::ZERO));
    let diameter = pts
        .par_iter()
        .enumerate()
        .map(|(i, a)| pts[i + 1..].iter().map(|b| a.distance_squared(*b)).fold(0.0f32, f32::max))
        .reduce(|| 0.0, f32::max)
        .sqrt() as f64;
    let z_axis = ContinuousSymmetry { axis: [0.0, 0.0, 1.0], offset: [0.0, 0.0, 0.0] };
    let (continuous, discrete) = match object.shape {
        Shape::Glass { glass: scenes::Glassware::PrismaticCup(c) } => (
            vec![],
            (1..c.sides).map(|k| transform4(Vec3::Z, std::f32::consts::TAU * k as f32 / c.sides as f32, Vec3::ZERO)).collect(),
        ),
        Shape::Glass { glass: scenes::Glassware::Mug(_) } => (vec![], vec![]),
        Shape::Glass { .. } | Shape::Can { .. } => (vec![z_axis], vec![]),
        Shape::Box { half_extents } => {
            let up = Vec3::new(0.0, 0.0, 2000.0 * half_extents.z);
            (
                vec![],
                vec![
                    transform4(Vec3::Z, std::f32::consts::PI, Vec3::ZERO),
                    transform4(Vec3::X, std::f32::consts::PI, up),
                    transform4(Vec3::Y, std::f32::consts::PI, up),
                ],
            )
        }
    };
    let r = |v: f32| v as f64;
    ModelInfo {
        diameter,
        min_x: r(lo.x),
        min_y: r(lo.y),
        min_z: r(lo.z),
        size_x: r(hi.x - lo.x),
        size_y: r(hi.y - lo.y),
        size_z: r(hi.z - lo.z),
        symmetries_continuous: continuous,
        symmetries_discrete: discrete,
    }
}

/// Writes the object's model (object frame, mm) as a binary little-endian PLY with float
/// `x y z` vertices and `list uchar int vertex_indices` faces, the property types `bop_toolkit`
/// reads.
pub fn write_model(object: &SceneObject, path: &Path) -> anyhow::Result<()> {
    let mesh = object.shape.mesh();
    let mut out = Vec::with_capacity(256 + mesh.positions.len() * 12 + mesh.len() * 13);
    write!(
        out,
        "ply\nformat binary_little_endian 1.0\ncomment glassgrasp {} model, millimetres, object frame\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\nelement face {}\nproperty list uchar int vertex_indices\nend_header\n",
        object.shape.kind(),
        mesh.positions.len(),
        mesh.len()
    )?;
    for p in &mesh.positions {
        for c in (*p * 1000.0).to_array() {
            out.extend_from_slice(&c.to_le_bytes());
        }
    }
    for t in &mesh.indices {
        out.push(3);
        for i in t {
            out.extend_from_slice(&(*i as i32).to_le_bytes());
        }
    }
    scenes::mesh::write_atomic(path, &out)?;
    Ok(())
}

/// BOP's per-image camera entry.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CameraEntry {
    /// Intrinsics, row-major 3×3.
    #[serde(rename = "cam_K")]
    pub cam_k: [f32; 9],
    /// World→camera rotation, row-major.
    #[serde(rename = "cam_R_w2c")]
    pub cam_r_w2c: [f32; 9],
    /// World→camera translation, mm.
    pub cam_t_w2c: [f32; 3],
    /// Depth unit of the image's depth PNG, mm.
    pub depth_scale: f32,
}

/// BOP's per-object pose entry.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GtEntry {
    /// Model→camera rotation, row-major.
    #[serde(rename = "cam_R_m2c")]
    pub cam_r_m2c: [f32; 9],
    /// Model→camera translation, mm.
    pub cam_t_m2c: [f32; 3],
    /// The model's obj_id.
    pub obj_id: u64,
}

/// BOP's per-object visibility entry.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GtInfoEntry {
    /// Box of the object's full silhouette, `[x, y, w, h]` px.
    pub bbox_obj: [i64; 4],
    /// Box of its visible part.
    pub bbox_visib: [i64; 4],
    /// Pixels of the full silhouette.
    pub px_count_all: usize,
    /// Silhouette pixels with a depth value.
    pub px_count_valid: usize,
    /// Visible pixels.
    pub px_count_visib: usize,
    /// px_count_visib / px_count_all (0 when not in view).
    pub visib_fract: f64,
}

/// `[x, y, w, h]` of the set pixels of a `width`-wide mask, or -1s.
fn bbox(mask: &[bool], width: usize) -> [i64; 4] {
    let (mut x0, mut y0, mut x1, mut y1) = (usize::MAX, usize::MAX, 0, 0);
    for (i, _) in mask.iter().enumerate().filter(|(_, m)| **m) {
        let (x, y) = (i % width, i / width);
        (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x), y1.max(y));
    }
    if x0 == usize::MAX { [-1; 4] } else { [x0 as i64, y0 as i64, (x1 - x0 + 1) as i64, (y1 - y0 + 1) as i64] }
}

/// Silhouette of `object` alone seen by `cam`: the pixels whose centre ray hits its mesh (the
/// rays of the renderer's ground-truth buffers).
fn silhouette(object_scene: &RenderScene, cam: &Camera) -> Vec<bool> {
    let rot = cam.world_from_camera.matrix3();
    let w = cam.width as usize;
    (0..w * cam.height as usize)
        .into_par_iter()
        .map(|i| {
            let dc = cam.direction_camera(Vec2::new((i % w) as f32 + 0.5, (i / w) as f32 + 0.5));
            ground_truth(object_scene, cam.centre(), (rot * dc).normalize()).first_t.is_some()
        })
        .collect()
}

/// The BOP camera intrinsics `cam_K` of a camera.
pub fn cam_k(c: &Camera) -> [f32; 9] {
    [c.fx, 0.0, c.cx, 0.0, c.fy, c.cy, 0.0, 0.0, 1.0]
}

/// Writes scene `index` in the BOP layout into `scene_dir` (`train_pbr/<index>`) and its models
/// into `models_dir`, from the native render in `native_rig` (`<native>/<rig>`, rendered with
/// `cameras`). Returns the models' `models_info.json` entries by obj_id.
pub fn write_scene(
    resolved: &ResolvedScene,
    native_rig: &Path,
    cameras: &[Camera],
    index: usize,
    depth_scale: f32,
    scene_dir: &Path,
    models_dir: &Path,
) -> anyhow::Result<BTreeMap<u64, ModelInfo>> {
    let mut infos = BTreeMap::new();
    let mut alone = Vec::new();
    for o in &resolved.objects {
        let id = obj_id(index, o.id);
        write_model(o, &models_dir.join(format!("obj_{id:06}.ply")))?;
        infos.insert(id, model_info(o));
        let inst = Instance { id: o.id, mesh: o.world_mesh(), material: o.material.clone() };
        alone.push(RenderScene::new(vec![inst], &[], EnvironmentLight::Procedural(Environment::Uniform { radiance: [0.0; 3] }))?);
    }
    let mut scene_camera = BTreeMap::new();
    let mut scene_gt = BTreeMap::new();
    let mut scene_gt_info = BTreeMap::new();
    for (im, cam) in cameras.iter().enumerate() {
        let (w, h) = (cam.width, cam.height);
        let src = |dir: &str, ext: &str| native_rig.join(dir).join(format!("{}.{ext}", cam.name));
        copy_atomic(&src("images", "png"), &scene_dir.join("rgb").join(format!("{im:06}.png")))?;
        let depth = read_depth(&src("depth", "exr"))?;
        let stored = quantise_depth(&depth, depth_scale as f64 * 1e-3);
        write_png_l16(&scene_dir.join("depth").join(format!("{im:06}.png")), &stored, w, h)?;
        let (_, _, ids) = read_png_l16(&src("mask", "png"))?;
        let w2c = cam.world_from_camera.inverse();
        scene_camera.insert(
            im.to_string(),
            CameraEntry {
                cam_k: cam_k(cam),
                cam_r_w2c: row_major(w2c.matrix3()),
                cam_t_w2c: (w2c.translation * 1000.0).to_array(),
                depth_scale,
            },
        );
        let mut gts = Vec::new();
        let mut gt_infos = Vec::new();
        for (gt, o) in resolved.objects.iter().enumerate() {
            let m2c: Pose = w2c.mul(&o.world_from_object);
            gts.push(GtEntry {
                cam_r_m2c: row_major(m2c.matrix3()),
                cam_t_m2c: (m2c.translation * 1000.0).to_array(),
                obj_id: obj_id(index, o.id),
            });
            let full = silhouette(&alone[gt], cam);
            let visib: Vec<bool> = ids.iter().map(|&v| v == o.id).collect();
            let to_png = |m: &[bool]| m.iter().map(|&b| if b { 255u8 } else { 0 }).collect::<Vec<u8>>();
            write_png_l8(&scene_dir.join("mask").join(format!("{im:06}_{gt:06}.png")), &to_png(&full), w, h)?;
            write_png_l8(&scene_dir.join("mask_visib").join(format!("{im:06}_{gt:06}.png")), &to_png(&visib), w, h)?;
            let all = full.iter().filter(|b| **b).count();
            let visible = visib.iter().filter(|b| **b).count();
            gt_infos.push(GtInfoEntry {
                bbox_obj: bbox(&full, w as usize),
                bbox_visib: bbox(&visib, w as usize),
                px_count_all: all,
                px_count_valid: full.iter().zip(&stored).filter(|(m, d)| **m && **d > 0).count(),
                px_count_visib: visible,
                visib_fract: if all > 0 { visible as f64 / all as f64 } else { 0.0 },
            });
        }
        scene_gt.insert(im.to_string(), gts);
        scene_gt_info.insert(im.to_string(), gt_infos);
    }
    write_json(&scene_dir.join("scene_camera.json"), &scene_camera)?;
    write_json(&scene_dir.join("scene_gt.json"), &scene_gt)?;
    write_json(&scene_dir.join("scene_gt_info.json"), &scene_gt_info)?;
    Ok(infos)
}

/// BOP's dataset-level `camera.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DatasetCamera {
    /// Principal point x, px.
    pub cx: f32,
    /// Principal point y, px.
    pub cy: f32,
    /// Focal length x, px.
    pub fx: f32,
    /// Focal length y, px.
    pub fy: f32,
    /// Image width, px.
    pub width: u32,
    /// Image height, px.
    pub height: u32,
    /// Depth unit, mm.
    pub depth_scale: f32,
}

/// Writes `bop/camera.json` for the dataset's shared intrinsics.
pub fn write_camera(bop_dir: &Path, c: &Camera, depth_scale: f32) -> anyhow::Result<()> {
    let cam = DatasetCamera { cx: c.cx, cy: c.cy, fx: c.fx, fy: c.fy, width: c.width, height: c.height, depth_scale };
    write_json(&bop_dir.join("camera.json"), &cam)
}

/// Writes `bop/models/models_info.json` from every finished scene's entries.
pub fn write_models_info(bop_dir: &Path, infos: &BTreeMap<u64, ModelInfo>) -> anyhow::Result<()> {
    let keyed: BTreeMap<String, &ModelInfo> = infos.iter().map(|(k, v)| (k.to_string(), v)).collect();
    write_json(&bop_dir.join("models").join("models_info.json"), &keyed)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn boxes_and_symmetries_have_their_known_values() {
        let m = [false, false, false, false, true, true, false, true, false];
        assert_eq!(bbox(&m, 3), [1, 1, 2, 2]);
        assert_eq!(bbox(&[false; 4], 2), [-1; 4]);
        // A quarter turn about z maps x to y.
        let t = transform4(Vec3::Z, std::f32::consts::FRAC_PI_2, Vec3::new(0.0, 0.0, 5.0));
        let want = [0.0, -1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 5.0, 0.0, 0.0, 0.0, 1.0];
        assert!(t.iter().zip(want).all(|(a, b)| (a - b).abs() < 1e-6), "{t:?}");
    }

    #[test]
    fn model_info_of_a_box_is_its_extent_and_diagonal_in_mm() {
        let half = Vec3::new(0.03, 0.02, 0.04);
        let o = SceneObject {
            id: 1,
            name: "box_0".into(),
            shape: Shape::Box { half_extents: half },
            material: scenes::Material::Glossy { specular: [0.5; 3], roughness: 0.3 },
            world_from_object: Pose::IDENTITY,
            liquid: None,
        };
        let info = model_info(&o);
        assert!((info.size_x - 60.0).abs() < 1e-3 && (info.size_y - 40.0).abs() < 1e-3 && (info.size_z - 80.0).abs() < 1e-3);
        assert!((info.min_x + 30.0).abs() < 1e-3 && info.min_z.abs() < 1e-3);
        let diag = (60.0f64 * 60.0 + 40.0 * 40.0 + 80.0 * 80.0).sqrt();
        assert!((info.diameter - diag).abs() < 1e-3, "{} vs {diag}", info.diameter);
        assert_eq!(info.symmetries_discrete.len(), 3);
    }
}
