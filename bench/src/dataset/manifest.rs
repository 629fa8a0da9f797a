//! The dataset manifest `dataset.json` and the dataset-level files of the layouts, rebuilt at the
//! end of every run (of every shard) from the records of the finished scenes.
use super::config::{DatasetConfig, Layout, scene_seed};
use super::scene::{SceneRecord, record_path};
use super::{bop, transcg, write_json};
use anyhow::{Context, bail};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// Version of the `dataset.json` layout.
pub const MANIFEST_VERSION: u32 = 1;

/// Minimum, mean and maximum of a drawn quantity.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Smallest value.
    pub min: f64,
    /// Mean.
    pub mean: f64,
    /// Largest value.
    pub max: f64,
    /// Number of values.
    pub n: usize,
}

impl Summary {
    /// The summary of `values`, `None` when empty.
    pub fn of(values: &[f64]) -> Option<Summary> {
        if values.is_empty() {
            return None;
        }
        let min = values.iter().copied().fold(f64::INFINITY, f64::min);
        let max = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        Some(Summary { min, mean: values.iter().sum::<f64>() / values.len() as f64, max, n: values.len() })
    }
}

/// Statistics of what was drawn over the finished scenes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Statistics {
    /// Finished scenes.
    pub scenes: usize,
    /// Views over all of them.
    pub views: usize,
    /// Objects per kind (glass family, `box`, `can`).
    pub objects_per_kind: BTreeMap<String, usize>,
    /// Glass objects.
    pub glass: usize,
    /// Tinted glass objects.
    pub tinted_glass: usize,
    /// Glass objects holding a liquid.
    pub glass_with_liquid: usize,
    /// Objects dropped from crowded desks.
    pub dropped_objects: usize,
    /// Glass IOR.
    pub glass_ior: Option<Summary>,
    /// Liquid fill fraction.
    pub liquid_fill: Option<Summary>,
    /// Objects per scene.
    pub objects_per_scene: Option<Summary>,
    /// Lights per scene.
    pub lights_per_scene: Option<Summary>,
    /// Light radiance luminance (Rec. 709).
    pub light_luminance: Option<Summary>,
    /// Views per scene.
    pub views_per_scene: Option<Summary>,
    /// Orbit radius, m.
    pub camera_radius: Option<Summary>,
    /// Scenes per environment kind.
    pub environments: BTreeMap<String, usize>,
    /// Scenes per desk texture kind.
    pub desk_textures: BTreeMap<String, usize>,
    /// Share of all pixels with valid raw sensor depth.
    pub sensor_valid_share: Option<f64>,
    /// Share of glass pixels with valid raw sensor depth.
    pub sensor_glass_valid_share: Option<f64>,
}

impl Statistics {
    /// The statistics of `records`.
    pub fn of(records: &[&SceneRecord]) -> Statistics {
        let mut per_kind = BTreeMap::new();
        let mut envs = BTreeMap::new();
        let mut desks = BTreeMap::new();
        let (mut ior, mut fill, mut lum) = (Vec::new(), Vec::new(), Vec::new());
        let (mut glass, mut tinted, mut liquid) = (0, 0, 0);
        let (mut px, mut valid, mut gpx, mut gvalid) = (0usize, 0usize, 0usize, 0usize);
        for r in records {
            for o in &r.objects {
                *per_kind.entry(o.kind.clone()).or_insert(0) += 1;
                if o.transparent {
                    glass += 1;
                    tinted += usize::from(o.absorption.is_some());
                    ior.extend(o.ior.map(f64::from));
                    if let Some(l) = &o.liquid {
                        liquid += 1;
                        fill.push(l.fill_fraction as f64);
                    }
                }
            }
            for l in &r.lights {
                lum.push(0.2126 * l.radiance[0] as f64 + 0.7152 * l.radiance[1] as f64 + 0.0722 * l.radiance[2] as f64);
            }
            let env = match r.environment {
                scenes::Environment::Uniform { .. } => "uniform",
                scenes::Environment::Sky { .. } => "sky",
                scenes::Environment::Studio { .. } => "studio",
                scenes::Environment::Map { .. } => "map",
            };
            *envs.entry(env.to_string()).or_insert(0) += 1;
            let desk = match r.desk_texture {
                scenes::Texture::Constant { .. } => "constant",
                scenes::Texture::Checker { .. } => "checker",
                scenes::Texture::Wood { .. } => "wood",
            };
            *desks.entry(desk.to_string()).or_insert(0) += 1;
            px += r.sensor.pixels;
            valid += r.sensor.valid;
            gpx += r.sensor.glass_pixels;
            gvalid += r.sensor.glass_valid;
        }
        let per_scene = |f: &dyn Fn(&SceneRecord) -> f64| Summary::of(&records.iter().map(|r| f(r)).collect::<Vec<_>>());
        Statistics {
            scenes: records.len(),
            views: records.iter().map(|r| r.views).sum(),
            objects_per_kind: per_kind,
            glass,
            tinted_glass: tinted,
            glass_with_liquid: liquid,
            dropped_objects: records.iter().map(|r| r.dropped_objects).sum(),
            glass_ior: Summary::of(&ior),
            liquid_fill: Summary::of(&fill),
            objects_per_scene: per_scene(&|r| r.objects.len() as f64),
            lights_per_scene: per_scene(&|r| r.lights.len() as f64),
            light_luminance: Summary::of(&lum),
            views_per_scene: per_scene(&|r| r.views as f64),
            camera_radius: per_scene(&|r| r.camera_radius as f64),
            environments: envs,
            desk_textures: desks,
            sensor_valid_share: (px > 0).then(|| valid as f64 / px as f64),
            sensor_glass_valid_share: (gpx > 0).then(|| gvalid as f64 / gpx as f64),
        }
    }
}

/// What the last run (or shard) did.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunSummary {
    /// `i/n` of the shard (`0/1` for a whole run).
    pub shard: String,
    /// Scene only this index (`--scene`), if given.
    pub only_scene: Option<usize>,
    /// Worker threads.
    pub jobs: usize,
    /// Scenes made by this run.
    pub generated: usize,
    /// Scenes of this run's share found finished and skipped.
    pub skipped: usize,
    /// Wall time of the run, s.
    pub seconds: f64,
    /// Scenes made per hour of wall time (None when none was made).
    pub scenes_per_hour: Option<f64>,
}

/// The seed of one scene.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SeedEntry {
    /// Scene index.
    pub index: usize,
    /// Its seed.
    pub seed: u64,
    /// Finished?
    pub done: bool,
}

/// `dataset.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// [`MANIFEST_VERSION`].
    pub format_version: u32,
    /// Dataset name.
    pub name: String,
    /// [`DatasetConfig::hash`].
    pub config_hash: String,
    /// The config, with every default filled in.
    pub config: DatasetConfig,
    /// Scenes asked for (`--count`).
    pub count: usize,
    /// Scenes finished.
    pub finished: usize,
    /// True when every scene is finished.
    pub complete: bool,
    /// Per-scene seeds.
    pub seeds: Vec<SeedEntry>,
    /// Statistics of what was drawn in the finished scenes.
    pub statistics: Statistics,
    /// The run that wrote this file.
    pub last_run: RunSummary,
    /// The finished scenes' records.
    pub scenes: Vec<SceneRecord>,
}

/// Fails when `out` holds a dataset made with another config (nothing is touched).
pub fn check_existing(out: &Path, config_hash: &str) -> anyhow::Result<()> {
    let path = out.join("dataset.json");
    if !path.exists() {
        return Ok(());
    }
    let text = std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    #[derive(serde::Deserialize)]
    struct Stamp {
        config_hash: Option<String>,
    }
    let v: Stamp = serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))?;
    match v.config_hash.as_deref() {
        Some(h) if h == config_hash => Ok(()),
        Some(h) => bail!(
            "{} holds a dataset made with config hash {h}, this config hashes to {config_hash}: use another --out or the same config",
            out.display()
        ),
        None => bail!("{} has no `config_hash`; it is not a glassgrasp dataset", path.display()),
    }
}

/// The records of the finished scenes `0 … count-1` (None where not finished). A record of
/// another config is an error.
pub fn load_records(out: &Path, count: usize, config_hash: &str) -> anyhow::Result<Vec<Option<SceneRecord>>> {
    (0..count)
        .map(|k| {
            let path = record_path(out, k);
            if !path.exists() {
                return Ok(None);
            }
            let text = std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
            let rec: SceneRecord = serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))?;
            if rec.config_hash != config_hash {
                bail!("{} was made with config hash {}, not {config_hash}", path.display(), rec.config_hash);
            }
            Ok(Some(rec))
        })
        .collect()
}

/// Writes the layouts' dataset-level files that depend only on the config (camera files).
pub fn write_static_files(out: &Path, cfg: &DatasetConfig) -> anyhow::Result<()> {
    let k = cfg.intrinsics();
    if cfg.has(Layout::Bop) {
        bop::write_camera(&out.join("bop"), &k, cfg.bop.depth_scale)?;
    }
    if cfg.has(Layout::DepthCompletion) {
        transcg::write_intrinsics(&out.join("depth_completion"), &k)?;
    }
    Ok(())
}

/// Rebuilds `dataset.json` and the layouts' dataset-level files from the finished scenes.
pub fn finish(
    out: &Path,
    cfg: &DatasetConfig,
    config_hash: &str,
    records: &[Option<SceneRecord>],
    run: RunSummary,
) -> anyhow::Result<Manifest> {
    let done: Vec<&SceneRecord> = records.iter().flatten().collect();
    if cfg.has(Layout::Bop) {
        let mut infos = BTreeMap::new();
        for r in &done {
            for (k, v) in &r.bop_models {
                infos.insert(k.parse::<u64>().with_context(|| format!("obj_id `{k}` of scene {}", r.index))?, v.clone());
            }
        }
        bop::write_models_info(&out.join("bop"), &infos)?;
    }
    if cfg.has(Layout::DepthCompletion) {
        let views: Vec<Option<usize>> = records.iter().map(|r| r.as_ref().map(|r| r.views)).collect();
        transcg::write_metadata(&out.join("depth_completion"), &views)?;
    }
    let manifest = Manifest {
        format_version: MANIFEST_VERSION,
        name: cfg.name.clone(),
        config_hash: config_hash.to_string(),
        config: cfg.clone(),
        count: records.len(),
        finished: done.len(),
        complete: done.len() == records.len(),
        seeds: (0..records.len())
            .map(|k| SeedEntry { index: k, seed: scene_seed(cfg.seed, k), done: records[k].is_some() })
            .collect(),
        statistics: Statistics::of(&done),
        last_run: run,
        scenes: done.into_iter().cloned().collect(),
    };
    write_json(&out.join("dataset.json"), &manifest)?;
    Ok(manifest)
}
