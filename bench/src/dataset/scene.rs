//! Making one dataset scene: draw it from the randomisation with its own seed, render it (the
//! `render` command's output), capture every view with the depth sensor, convert to the requested
//! layouts, all inside `<out>/.staging/<index>/`; then move every piece into place and write the
//! scene's record last. A scene whose record is missing is redone from scratch (its staging folder
//! and any piece already moved are replaced), so an interrupted scene is never half kept.
use super::config::{DatasetConfig, Layout, scene_seed};
use super::{bop, read_png_l16, transcg, write_json};
use anyhow::Context;
use renderer::render::planned_rigs;
use renderer::sensor::{PixelStatus, SensorRig, capture};
use renderer::{RenderOptions, RenderScene};
use scenes::{AreaLight, Environment, Liquid, ResolvedScene, Texture};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Folder name of scene `index` (`native/`, `bop/train_pbr/`, `scenes/`, `.staging/`).
pub fn folder(index: usize) -> String {
    format!("{index:06}")
}

/// Path of scene `index`'s record, the marker of a finished scene.
pub fn record_path(out: &Path, index: usize) -> PathBuf {
    out.join("scenes").join(format!("{}.json", folder(index)))
}

/// What was drawn for one object.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObjectRecord {
    /// Instance id (mask value).
    pub id: u16,
    /// Object name (mesh file stem).
    pub name: String,
    /// Glass family or `box` / `can`.
    pub kind: String,
    /// Transparent (glass)?
    pub transparent: bool,
    /// IOR of glass.
    pub ior: Option<f32>,
    /// Beer–Lambert absorption of glass, 1/m (RGB).
    pub absorption: Option<[f32; 3]>,
    /// Liquid inside, if any.
    pub liquid: Option<Liquid>,
    /// Its BOP obj_id.
    pub bop_obj_id: u64,
}

/// Sensor pixel counts of a scene over all views.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SensorRecord {
    /// Pixels.
    pub pixels: usize,
    /// Pixels with a valid raw depth.
    pub valid: usize,
    /// Pixels whose first surface is glass (mask).
    pub glass_pixels: usize,
    /// Glass pixels with a valid raw depth.
    pub glass_valid: usize,
}

/// The record of a finished scene (`scenes/<index>.json`): its seed and what was drawn. It holds
/// no timing, so it is the same whichever run or shard made the scene.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SceneRecord {
    /// Index in the dataset.
    pub index: usize,
    /// The scene's seed.
    pub seed: u64,
    /// Scene name.
    pub name: String,
    /// Hash of the dataset config that made it.
    pub config_hash: String,
    /// Rendered views.
    pub views: usize,
    /// Orbit radius, m.
    pub camera_radius: f32,
    /// Objects dropped because the desk was too crowded.
    pub dropped_objects: usize,
    /// Objects.
    pub objects: Vec<ObjectRecord>,
    /// Area lights (world frame).
    pub lights: Vec<AreaLight>,
    /// Environment.
    pub environment: Environment,
    /// Desk texture.
    pub desk_texture: Texture,
    /// Raw-depth validity of the simulated sensor.
    pub sensor: SensorRecord,
    /// BOP `models_info.json` entries of its objects, by obj_id (layout `bop` only).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub bop_models: BTreeMap<String, bop::ModelInfo>,
}

/// Removes a file or folder if it exists.
fn remove(path: &Path) -> anyhow::Result<()> {
    match std::fs::symlink_metadata(path) {
        Ok(m) if m.is_dir() => std::fs::remove_dir_all(path).with_context(|| format!("removing {}", path.display())),
        Ok(_) => std::fs::remove_file(path).with_context(|| format!("removing {}", path.display())),
        Err(_) => Ok(()),
    }
}

/// Moves `from` to `to`, replacing what is there.
fn place(from: &Path, to: &Path) -> anyhow::Result<()> {
    remove(to)?;
    if let Some(dir) = to.parent() {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    std::fs::rename(from, to).with_context(|| format!("moving {} to {}", from.display(), to.display()))
}

/// Sensor captures of every camera, written beside the render as `depth_raw/<cam>.exr` (z-depth,
/// m, 0 = no return) and `depth_raw_status/<cam>.png` (`PixelStatus` codes).
fn capture_views(
    cfg: &DatasetConfig,
    resolved: &ResolvedScene,
    rig_dir: &Path,
    cameras: &[scenes::Camera],
    seed: u64,
) -> anyhow::Result<SensorRecord> {
    let scene = RenderScene::from_resolved(resolved)?;
    let mut sensor = cfg.sensor.clone();
    sensor.seed = seed;
    let glass: Vec<u16> = resolved.objects.iter().filter(|o| o.is_transparent()).map(|o| o.id).collect();
    let mut rec = SensorRecord::default();
    for cam in cameras {
        let frame = capture(&scene, &SensorRig::new(cam, &sensor)?, &sensor)?;
        frame.write_depth(&rig_dir.join("depth_raw").join(format!("{}.exr", cam.name)))?;
        frame.write_status(&rig_dir.join("depth_raw_status").join(format!("{}.png", cam.name)))?;
        let (_, _, ids) = read_png_l16(&rig_dir.join("mask").join(format!("{}.png", cam.name)))?;
        for (id, s) in ids.iter().zip(&frame.status) {
            let valid = *s == PixelStatus::Valid;
            rec.pixels += 1;
            rec.valid += usize::from(valid);
            if glass.contains(id) {
                rec.glass_pixels += 1;
                rec.glass_valid += usize::from(valid);
            }
        }
    }
    Ok(rec)
}

/// Makes scene `index` of the dataset into `out` and returns its record (also written to
/// [`record_path`]).
pub fn generate(cfg: &DatasetConfig, config_hash: &str, out: &Path, index: usize) -> anyhow::Result<SceneRecord> {
    let staging = out.join(".staging").join(folder(index));
    remove(&staging)?;
    let made = make(cfg, config_hash, out, index, &staging);
    if made.is_err() {
        // A failed scene (a full disk, a bad draw) leaves no staging files; it is redone from scratch.
        remove(&staging).ok();
    }
    made
}

/// [`generate`]'s work, in `staging` (an empty folder) and then moved into `out`.
fn make(cfg: &DatasetConfig, config_hash: &str, out: &Path, index: usize, staging: &Path) -> anyhow::Result<SceneRecord> {
    let seed = scene_seed(cfg.seed, index);
    let name = format!("{}_{}", cfg.name, folder(index));
    let drawn = cfg.randomization.draw_scene(&name, seed)?;
    let resolved = &drawn.resolved;
    let native = staging.join("native");
    let opts = RenderOptions::from_settings(&resolved.render, seed);
    renderer::render_scene(resolved, &native, &opts, &|_, _, _| {})?;
    let rig = planned_rigs(resolved, &opts)?.into_iter().next().context("the drawn scene has no camera rig")?;
    let rig_dir = native.join(&rig.name);
    let sensor = capture_views(cfg, resolved, &rig_dir, &rig.cameras, seed)?;

    let mut moves: Vec<(PathBuf, PathBuf)> = Vec::new();
    let mut bop_models = BTreeMap::new();
    if cfg.has(Layout::Bop) {
        let scene_dir = Path::new("bop").join("train_pbr").join(folder(index));
        let infos = bop::write_scene(
            resolved,
            &rig_dir,
            &rig.cameras,
            index,
            cfg.bop.depth_scale,
            &staging.join(&scene_dir),
            &staging.join("bop").join("models"),
        )?;
        moves.push((staging.join(&scene_dir), out.join(&scene_dir)));
        for id in infos.keys() {
            let model = Path::new("bop").join("models").join(format!("obj_{id:06}.ply"));
            moves.push((staging.join(&model), out.join(&model)));
        }
        bop_models = infos.into_iter().map(|(k, v)| (k.to_string(), v)).collect();
    }
    if cfg.has(Layout::DepthCompletion) {
        let scene_dir = Path::new("depth_completion").join(transcg::scene_folder(index));
        transcg::write_scene(resolved, &rig_dir, &rig.cameras, &staging.join(&scene_dir))?;
        moves.push((staging.join(&scene_dir), out.join(&scene_dir)));
    }
    if cfg.has(Layout::Native) {
        moves.push((native, out.join("native").join(folder(index))));
    }
    for (from, to) in &moves {
        place(from, to)?;
    }
    let record = SceneRecord {
        index,
        seed,
        name,
        config_hash: config_hash.to_string(),
        views: rig.cameras.len(),
        camera_radius: drawn.spec.rigs.panoramic.as_ref().map_or(0.0, |p| p.radius),
        dropped_objects: drawn.dropped,
        objects: resolved
            .objects
            .iter()
            .map(|o| {
                let (ior, absorption) = match o.material {
                    scenes::Material::Dielectric { ior, absorption, .. } => {
                        (Some(ior), absorption.iter().any(|a| *a > 0.0).then_some(absorption))
                    }
                    _ => (None, None),
                };
                ObjectRecord {
                    id: o.id,
                    name: o.name.clone(),
                    kind: o.shape.kind().to_string(),
                    transparent: o.is_transparent(),
                    ior,
                    absorption,
                    liquid: o.liquid.clone(),
                    bop_obj_id: bop::obj_id(index, o.id),
                }
            })
            .collect(),
        lights: resolved.lights.clone(),
        environment: resolved.environment.clone(),
        desk_texture: resolved.desk.texture.clone(),
        sensor,
        bop_models,
    };
    write_json(&record_path(out, index), &record)?;
    remove(staging)?;
    Ok(record)
}
