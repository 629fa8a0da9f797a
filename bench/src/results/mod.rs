//! `results.json`: the benchmark's versioned results schema, its aggregation into the paper's
//! tables, and the merge of shards. Every number carries its unit in its name (`_mm`, `_deg`,
//! `_s`, `_mb`, `_m`) or is a share in [0, 1]; the file's `units` block says so too.
use crate::config::BenchConfig;
use crate::grasp_eval::TableStats;
use crate::metrics::ReconstructionMetrics;
use anyhow::{Context, bail};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

mod compare;
mod summary;
pub use compare::{Change, FIGURES, Figure, compare, tolerances};
pub use summary::{PAPER_TABLE1, PAPER_TABLE2, summarise_scenes};

/// Version of the schema below; bumped on any change a reader must know about.
pub const SCHEMA_VERSION: u32 = 1;

/// The whole results file of a run (or of a merge of shards).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Results {
    /// [`SCHEMA_VERSION`] of the writer.
    pub schema_version: u32,
    /// Version of the `glassgrasp` binary that wrote the file.
    pub glassgrasp_version: String,
    /// The git commit the binary was built from (`+dirty`: with uncommitted changes; `unknown`
    /// outside a git checkout).
    #[serde(default)]
    pub revision: String,
    /// Hash of the binary's source, which every stage's cache key includes (see `bench/build.rs`).
    #[serde(default)]
    pub source_hash: String,
    /// What the unit suffixes mean.
    pub units: BTreeMap<String, String>,
    /// The config, as run.
    pub config: BenchConfig,
    /// FNV-1a hash of the config: shards merge only with the same hash.
    pub config_hash: String,
    /// The shards this file holds, e.g. `["0/2", "1/2"]`; `["0/1"]` for a whole run.
    pub shards: Vec<String>,
    /// Worker threads of the run (the rayon pool).
    pub threads: usize,
    /// Wall time of this run (sum over merged shards), s: short where stages were cached.
    pub wall_s: f64,
    /// Peak resident memory, MB: the maximum of this run's process and of the processes that ran
    /// the cached stages when they ran (maximum over merged shards).
    pub peak_memory_mb: f64,
    /// One entry per scene, in config order.
    pub scenes: Vec<SceneResult>,
    /// The aggregate tables, recomputed from `scenes`.
    pub summary: Summary,
}

/// A true object of a scene, as the benchmark reports it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrueObject {
    /// Instance id (mask value, grasp `object_id`).
    pub id: u16,
    /// Name in the scene.
    pub name: String,
    /// Kind: a glass family (`cylindrical_cup`, `prismatic_cup`, `mug`, `wine_glass`) or `box` / `can`.
    pub kind: String,
    /// Transparent (a dielectric)?
    pub transparent: bool,
}

/// One scene's results.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SceneResult {
    /// `<preset>-<seed>`: the scene's folder under `scenes/` and its identity across shards.
    pub key: String,
    /// Preset name or spec path.
    pub preset: String,
    /// Seed.
    pub seed: u64,
    /// The true objects.
    pub objects: Vec<TrueObject>,
    /// Wall time of each shared stage (scene, render, nerf, …), s; cached stages report the time
    /// they took when they ran.
    pub stage_s: BTreeMap<String, f64>,
    /// The stages of this scene (shared and `methods/<method>/<stage>`) whose cached output this
    /// run reused instead of running them.
    #[serde(default)]
    pub cached_stages: Vec<String>,
    /// Peak resident memory of the process at the end of this scene's stages, as measured when
    /// each ran, MB.
    #[serde(default)]
    pub peak_memory_mb: f64,
    /// NeRF held-out view quality (None without a NeRF method or when training failed).
    pub nerf_views: Option<NerfViews>,
    /// Completeness of the glass objects vs the density threshold (the `nerf.sigma_sweep`).
    pub sigma_sweep: Vec<SigmaPoint>,
    /// Per method, in config order.
    pub methods: Vec<MethodResult>,
    /// A failure of a shared stage (scene, render): then `methods` is empty.
    pub error: Option<String>,
}

/// Held-out view quality of the NeRF.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NerfViews {
    /// Held-out views scored.
    pub views: usize,
    /// Mean PSNR, dB.
    pub psnr_db: Option<f64>,
    /// Mean SSIM.
    pub ssim: Option<f64>,
    /// Mean absolute expected-depth error on glass pixels, mm.
    pub depth_mae_glass_mm: Option<f64>,
    /// Mean absolute expected-depth error on opaque pixels, mm.
    pub depth_mae_opaque_mm: Option<f64>,
    /// Mean absolute median-depth error (where the opacity reaches ½) on glass pixels, mm.
    #[serde(default)]
    pub median_depth_mae_glass_mm: Option<f64>,
    /// Mean absolute median-depth error on opaque pixels, mm.
    #[serde(default)]
    pub median_depth_mae_opaque_mm: Option<f64>,
    /// Mean PSNR against clean references of the held-out views (`[render] reference_spp`), dB.
    #[serde(default)]
    pub psnr_reference_db: Option<f64>,
    /// Mean PSNR of the data set's held-out images against the same references (the renderer's
    /// noise at the training sample count), dB.
    #[serde(default)]
    pub noise_psnr_db: Option<f64>,
    /// Training steps and samples per second.
    pub steps: u64,
    /// Trained samples per second.
    pub samples_per_s: f64,
    /// What trained (`cpu (2 threads)`, `wgpu on <adapter>`).
    #[serde(default)]
    pub device: String,
}

/// One point of the completeness-vs-σ curve.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SigmaPoint {
    /// How the cloud was taken (absent in results before the per-ray cloud: the grid).
    #[serde(default)]
    pub extraction: crate::config::CloudExtraction,
    /// Density threshold, 1/m.
    pub sigma: f32,
    /// Points in the cloud.
    pub points: usize,
    /// Per object kind (glass only): mean completeness at 5 mm.
    pub completeness_5mm: BTreeMap<String, f64>,
    /// Per object kind (glass only): mean accuracy at 5 mm, the share of the cloud points
    /// attributed to an object (nearest true surface within 2 cm) that lie within 5 mm of it.
    #[serde(default)]
    pub accuracy_5mm: BTreeMap<String, f64>,
}

/// One method on one scene.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct MethodResult {
    /// The method's name ([`crate::registry::MethodSpec::name`]).
    pub method: String,
    /// The first stage that failed, with its error; the figures of the later stages are absent.
    pub error: Option<String>,
    /// Points of the scene cloud the grasp stage saw.
    pub cloud_points: usize,
    /// Segments found that match no true object (floaters, merged desk parts): not grasped.
    pub spurious_segments: usize,
    /// GraspNet-style AP of all grasps of the scene against the true meshes.
    pub scene_ap: Option<f64>,
    /// Wall time of this method's own stages, s.
    pub stage_s: BTreeMap<String, f64>,
    /// Per true object, in scene order.
    pub objects: Vec<ObjectResult>,
}

/// One true object under one method.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ObjectResult {
    /// Instance id.
    pub object_id: u16,
    /// Kind (see [`TrueObject::kind`]).
    pub kind: String,
    /// The cloud's points attributed to this object against its true surface.
    pub reconstruction: Option<ReconstructionMetrics>,
    /// The segment matched to this object (None: missed).
    pub segment: Option<SegmentMatch>,
    /// Pose error of the matched segment (None: missed, or the pose stage failed on it).
    pub pose: Option<PoseError>,
    /// Completed by the shape prior (`nerf+prior` only).
    pub completed: bool,
    /// Predicted grasps of this object (None: none predicted).
    pub grasps: Option<GraspFigures>,
    /// Execution of the top-k grasps in the twin.
    pub execution: Execution,
}

/// The segment matched to a true object.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SegmentMatch {
    /// Segment id in the method's `segmentation.json`.
    pub segment_id: u64,
    /// Points in the segment.
    pub points: usize,
    /// IoU of the segment with the cloud points attributed to the object by the truth.
    pub iou: f64,
}

/// Pose error of one object.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PoseError {
    /// Symmetry class the pose stage gave (`revolute`, `key_region`, `prismatic`, `irregular`).
    pub class: String,
    /// Horizontal distance of the estimated base centre from the true one, mm.
    pub centre_error_mm: f64,
    /// Estimated height d_max minus the true height, mm.
    pub height_error_mm: f64,
    /// Handle direction error of a mug, degrees (None for other kinds or without a yaw).
    pub yaw_error_deg: Option<f64>,
}

/// Predicted grasps of one object: the paper's Table I statistics and AP on the true meshes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GraspFigures {
    /// Table I statistics of the predicted scores.
    pub table: TableStats,
    /// AP against the true meshes.
    pub ap: f64,
    /// Grasps the truth finds in collision.
    pub truth_collision: usize,
    /// Grasps the truth finds closing on nothing.
    pub truth_empty: usize,
}

/// Outcomes of the executed grasps of one object (top-k by score). A method that predicts fewer
/// than k grasps for an object is charged the missing attempts as `no_grasp`, so success rates
/// share the denominator objects × k across methods.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Execution {
    /// Attempts: k per object.
    pub attempts: usize,
    /// Lifted and held.
    pub success: usize,
    /// No inverse-kinematics solution within the arm's limits.
    pub unreachable: usize,
    /// No collision-free transit to the pre-grasp, or a collision on the way there.
    #[serde(default)]
    pub transit_collision: usize,
    /// The robot hit the desk or an object on the approach, before closing.
    pub collision: usize,
    /// Closed on nothing.
    pub empty: usize,
    /// Held at first, lost during the lift or hold.
    pub slipped: usize,
    /// Attempts without a predicted grasp.
    pub no_grasp: usize,
    /// Of the simulated attempts, those in which some object moved faster than the twin's
    /// `[twin.trial] unstable_speed` (default 2 m/s): a failure of the simulation (counted in their outcome above,
    /// but not to be trusted).
    pub unstable: usize,
}

impl Execution {
    fn add(&mut self, o: &Execution) {
        self.attempts += o.attempts;
        self.success += o.success;
        self.unreachable += o.unreachable;
        self.transit_collision += o.transit_collision;
        self.collision += o.collision;
        self.empty += o.empty;
        self.slipped += o.slipped;
        self.no_grasp += o.no_grasp;
        self.unstable += o.unstable;
    }
    /// Share of attempts that succeeded (None without attempts).
    pub fn success_rate(&self) -> Option<f64> {
        (self.attempts > 0).then(|| self.success as f64 / self.attempts as f64)
    }
}

/// Means over the objects of one kind (or of all kinds) under one method.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct KindSummary {
    /// The method's name.
    pub method: String,
    /// Object kind, or `all`.
    pub kind: String,
    /// Objects counted (over all scenes).
    pub objects: usize,
    /// Mean Chamfer distance, mm (over objects with points).
    pub chamfer_mm: Option<f64>,
    /// Mean accuracy at 2 and 5 mm.
    pub accuracy: Vec<f64>,
    /// Mean completeness at 2 and 5 mm.
    pub completeness: Vec<f64>,
    /// Mean F-score at 2 and 5 mm.
    pub fscore: Vec<f64>,
    /// Share of objects matched by a segment.
    pub segmented: f64,
    /// Mean segmentation IoU over matched objects.
    pub iou: Option<f64>,
    /// Mean centre error, mm.
    pub centre_error_mm: Option<f64>,
    /// Mean |height error|, mm.
    pub height_error_mm: Option<f64>,
    /// Mean mug yaw error, degrees.
    pub yaw_error_deg: Option<f64>,
    /// Table I: mean over objects of the best grasp score.
    pub score_max: Option<f64>,
    /// Table I: mean over objects of the top-5 mean score.
    pub score_top5_mean: Option<f64>,
    /// Table I: mean over objects of the top-10 mean score.
    pub score_top10_mean: Option<f64>,
    /// Mean AP over objects with grasps.
    pub ap: Option<f64>,
    /// Table II: executed outcomes summed over objects.
    pub execution: Execution,
    /// `execution.success / execution.attempts`.
    pub success_rate: Option<f64>,
}

/// The text of a results file whose `schema_version` this binary reads; an error naming the
/// file otherwise.
fn read_checked(path: &Path) -> anyhow::Result<String> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    #[derive(Deserialize)]
    struct Version {
        schema_version: Option<serde_json::Number>,
    }
    let v: Version = serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))?;
    match v.schema_version {
        Some(x) if x.as_u64() == Some(SCHEMA_VERSION as u64) => Ok(text),
        Some(x) => bail!(
            "{}: schema_version {x}, but this glassgrasp reads results of schema {SCHEMA_VERSION} only (rerun the benchmark with this binary, or compare with the glassgrasp that wrote it)",
            path.display()
        ),
        None => bail!("{}: no `schema_version` field: not a glassgrasp results file", path.display()),
    }
}

/// What `bench compare` reads of a results file: its summary and its config's name and hash.
/// The config itself is not read, so a baseline written by a version whose config had other
/// keys (renamed or removed since) still compares; its hash differs, and the comparison says so.
#[derive(Debug, Clone, PartialEq)]
pub struct ComparedResults {
    /// The config's `name`.
    pub config_name: String,
    /// FNV-1a hash of the config.
    pub config_hash: String,
    /// The aggregate tables.
    pub summary: Summary,
}

impl ComparedResults {
    /// Reads the summary, config name and hash of a `results.json`.
    pub fn load(path: &Path) -> anyhow::Result<ComparedResults> {
        #[derive(Deserialize)]
        struct Named {
            name: String,
        }
        #[derive(Deserialize)]
        struct File {
            config: Named,
            config_hash: String,
            summary: Summary,
        }
        let f: File = serde_json::from_str(&read_checked(path)?)
            .with_context(|| format!("{}: not a glassgrasp results file", path.display()))?;
        Ok(ComparedResults { config_name: f.config.name, config_hash: f.config_hash, summary: f.summary })
    }
}

/// The aggregate tables.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Scenes that ran, and those that failed.
    pub scenes: usize,
    /// Scenes whose shared stages failed.
    pub failed_scenes: usize,
    /// Method runs that failed at some stage.
    pub failed_methods: usize,
    /// Per method and kind, then per method over `all` kinds.
    pub rows: Vec<KindSummary>,
    /// Total wall time per stage over all scenes, s.
    pub stage_s: BTreeMap<String, f64>,
}

impl Summary {
    /// The methods of the rows, in their order (the config's).
    pub fn methods(&self) -> Vec<&str> {
        let mut out: Vec<&str> = Vec::new();
        for row in &self.rows {
            if !out.contains(&row.method.as_str()) {
                out.push(&row.method);
            }
        }
        out
    }
}

/// The `units` block of every results file.
pub fn units() -> BTreeMap<String, String> {
    [
        ("_mm", "millimetres"),
        ("_m", "metres"),
        ("_deg", "degrees"),
        ("_s", "seconds (wall time)"),
        ("_mb", "megabytes (10^6 bytes)"),
        ("_db", "decibels"),
        ("sigma", "density, 1/m"),
        ("accuracy, completeness, fscore", "shares in [0, 1] at the thresholds in `thresholds_mm` (2 and 5 mm)"),
        ("success_rate, segmented, iou, ap, ssim", "shares in [0, 1]"),
        ("score_*", "grasp quality 1.1 − μ_min of the force-closure test, as the paper's Table I"),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_string(), v.to_string()))
    .collect()
}

impl Results {
    /// Reads a results file, checking its schema version.
    pub fn load(path: &Path) -> anyhow::Result<Results> {
        let text = read_checked(path)?;
        serde_json::from_str(&text).with_context(|| format!("{}: not a glassgrasp results file", path.display()))
    }

    /// Every recorded stage failure, one line each: `<scene>: <error>` for a scene's shared
    /// stages, `<scene> / <method>: <error>` for a method's.
    pub fn failures(&self) -> Vec<String> {
        self.scenes
            .iter()
            .flat_map(|s| {
                s.error.iter().map(move |e| format!("{}: {e}", s.key)).chain(
                    s.methods.iter().filter_map(move |m| m.error.as_ref().map(|e| format!("{} / {}: {e}", s.key, m.method))),
                )
            })
            .collect()
    }

    /// Writes the file atomically.
    pub fn save(&self, path: &Path) -> anyhow::Result<()> {
        scenes::mesh::write_atomic(path, serde_json::to_string_pretty(self)?.as_bytes())?;
        Ok(())
    }

    /// Merges shard results of one config into one file: the scenes in config order, the tables
    /// recomputed. Shards of different configs, or the same scene twice, are errors.
    pub fn merge(parts: Vec<(String, Results)>) -> anyhow::Result<Results> {
        let Some((first_name, first)) = parts.first() else { bail!("nothing to merge") };
        let mut by_key: BTreeMap<String, SceneResult> = BTreeMap::new();
        let mut shards = Vec::new();
        let (mut wall, mut peak) = (0.0f64, 0.0f64);
        for (name, r) in &parts {
            if r.config_hash != first.config_hash {
                bail!(
                    "{name} ran config {} (hash {}), {first_name} ran {} (hash {})",
                    r.config.name,
                    r.config_hash,
                    first.config.name,
                    first.config_hash
                );
            }
            if r.source_hash != first.source_hash {
                bail!(
                    "{name} was run by a glassgrasp built from other source ({} at {}) than {first_name} ({} at {}): shards merge only from one binary",
                    r.source_hash,
                    r.revision,
                    first.source_hash,
                    first.revision
                );
            }
            for s in &r.scenes {
                if by_key.insert(s.key.clone(), s.clone()).is_some() {
                    bail!("scene {} is in more than one input ({name} and another)", s.key);
                }
            }
            shards.extend(r.shards.iter().cloned());
            wall += r.wall_s;
            peak = peak.max(r.peak_memory_mb);
        }
        shards.sort();
        shards.dedup();
        let order: Vec<String> = first.config.scene_list().iter().map(|(p, s)| scene_key(p, *s)).collect();
        let mut scenes: Vec<SceneResult> = order.iter().filter_map(|k| by_key.remove(k)).collect();
        if let Some(k) = by_key.keys().next() {
            bail!("scene {k} is not in config {}", first.config.name);
        }
        scenes.shrink_to_fit();
        let summary = summarise_scenes(&first.config.method_names(), &scenes);
        Ok(Results {
            schema_version: SCHEMA_VERSION,
            glassgrasp_version: first.glassgrasp_version.clone(),
            revision: first.revision.clone(),
            source_hash: first.source_hash.clone(),
            units: units(),
            config: first.config.clone(),
            config_hash: first.config_hash.clone(),
            shards,
            threads: first.threads,
            wall_s: wall,
            peak_memory_mb: peak,
            scenes,
            summary,
        })
    }
}

/// The folder name and identity of a scene: `<preset file stem>-<seed>`.
pub fn scene_key(preset: &str, seed: u64) -> String {
    let stem = Path::new(preset).file_stem().and_then(|s| s.to_str()).unwrap_or(preset);
    format!("{stem}-{seed}")
}

#[cfg(test)]
mod tests {
    use super::summary::summarise;
    use super::*;

    fn object(kind: &str, success: usize, attempts: usize, score: Option<f64>) -> ObjectResult {
        ObjectResult {
            object_id: 1,
            kind: kind.into(),
            reconstruction: None,
            segment: None,
            pose: None,
            completed: false,
            grasps: score.map(|s| GraspFigures {
                table: TableStats {
                    count: 1,
                    max: Some(s),
                    top5_mean: Some(s),
                    top5_var: Some(0.0),
                    top10_mean: Some(s),
                    top10_var: Some(0.0),
                },
                ap: 0.5,
                truth_collision: 0,
                truth_empty: 0,
            }),
            execution: Execution { attempts, success, no_grasp: attempts - success, ..Default::default() },
        }
    }

    #[test]
    fn kind_rows_sum_attempts_and_charge_missing_grasps_zero_score() {
        let objects = [object("mug", 3, 10, Some(0.9)), object("mug", 0, 10, None), object("cup", 10, 10, Some(0.5))];
        let refs: Vec<&ObjectResult> = objects.iter().collect();
        let mug: Vec<&ObjectResult> = refs.iter().copied().filter(|o| o.kind == "mug").collect();
        let row = summarise("nerf", "mug", &mug);
        assert_eq!(row.execution.attempts, 20);
        assert_eq!(row.success_rate, Some(0.15));
        assert!((row.score_max.unwrap() - 0.45).abs() < 1e-12, "the object without grasps scores 0");
        let all = summarise("nerf", "all", &refs);
        assert_eq!(all.success_rate, Some(13.0 / 30.0));
    }

    #[test]
    fn compare_flags_only_changes_worse_than_the_tolerance() {
        let row = |rate: f64| KindSummary { success_rate: Some(rate), ..summarise("truth", "mug", &[]) };
        let results = |rate: f64| Summary { rows: vec![row(rate)], ..Default::default() };
        let defaults = tolerances(&[]).unwrap();
        let c = compare(&results(0.8), &results(0.78), &defaults);
        assert_eq!(c.len(), 1);
        assert!(!c[0].regression, "a 2-point drop is within the default 5-point tolerance");
        let c = compare(&results(0.8), &results(0.7), &defaults);
        assert!(c[0].regression);
        let c = compare(&results(0.7), &results(0.8), &defaults);
        assert!(!c[0].regression, "an improvement is no regression");
        let strict = tolerances(&["success_rate=0.01".into()]).unwrap();
        assert!(compare(&results(0.8), &results(0.78), &strict)[0].regression, "2 points beyond a 1-point tolerance");
        assert!(compare(&results(0.8), &results(0.8), &strict).is_empty());
    }

    #[test]
    fn a_baseline_with_config_keys_of_another_version_still_compares() {
        let config: crate::config::BenchConfig =
            toml::from_str("name = \"t\"\nmethods = [\"truth\"]\n[[scenes]]\npreset = \"tiny\"\nseeds = [1]\n").unwrap();
        let summary = Summary { rows: vec![summarise("truth", "mug", &[])], ..Default::default() };
        let results = Results {
            schema_version: SCHEMA_VERSION,
            glassgrasp_version: "t".into(),
            revision: "r".into(),
            source_hash: "s".into(),
            units: units(),
            config,
            config_hash: "h".into(),
            shards: vec!["0/1".into()],
            threads: 1,
            wall_s: 0.0,
            peak_memory_mb: 0.0,
            scenes: Vec::new(),
            summary: summary.clone(),
        };
        let mut json = serde_json::to_value(&results).unwrap();
        json["config"]["pose"]["polygon_significance"] = serde_json::json!(3.7);
        let path = std::env::temp_dir().join(format!("gg-old-results-{}.json", std::process::id()));
        std::fs::write(&path, serde_json::to_string(&json).unwrap()).unwrap();
        let err = Results::load(&path).unwrap_err();
        assert!(format!("{err:#}").contains("polygon_significance"), "{err:#}");
        let read = ComparedResults::load(&path).unwrap();
        std::fs::remove_file(&path).unwrap();
        assert_eq!((read.config_name.as_str(), read.config_hash.as_str(), &read.summary), ("t", "h", &summary));
    }

    #[test]
    fn each_figure_has_its_own_tolerance_in_its_unit() {
        let t = tolerances(&["chamfer_mm=2".into(), "iou = 0.1".into()]).unwrap();
        assert_eq!((t["chamfer_mm"], t["iou"], t["success_rate"]), (2.0, 0.1, 0.05));
        assert_eq!(FIGURES.iter().find(|f| f.name == "chamfer_mm").unwrap().unit, "mm");
        for (bad, named) in [("speed=1", "speed"), ("chamfer_mm", "<figure>=<value>"), ("iou=-1", "≥ 0"), ("iou=x", "\"x\"")] {
            let e = tolerances(&[bad.into()]).unwrap_err().to_string();
            assert!(e.contains(named), "{bad}: {e}");
        }
    }
}
