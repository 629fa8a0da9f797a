//! The benchmark driver: one scene through the shared stages (scene, render, the truth cloud,
//! the depth sensor, the NeRF, COLMAP) and every method through segmentation, completion
//! (`nerf+prior`), grasp prediction and execution in the twin, then the join with the truth.
//!
//! Each stage runs the `glassgrasp` command a user would type ([`crate::run_cli`]) in its own
//! folder, cached by [`cache::run_stage`] under a key that chains the keys of its inputs, so a
//! rerun redoes exactly the stages whose inputs changed or that never finished. Layout of one
//! scene's folder:
//!
//! ```text
//! scene/ render/ truth/ sensor/ nerf/ nerf_sweep/ colmap/     shared stages (cloud.ply in each method's)
//! methods/<method>/{segment,complete,match,grasp,twin}/       per method (nerf+prior: `nerf_prior`)
//! figures/                                                    the report's images of this scene
//! ```
//!
//! Truth joins predictions only in [`evaluate_method`] and in the `match` stage (which renames
//! segments to the instance ids of the objects they cover, so the grasp and twin stages can be
//! scored per object); the pipeline stages never see it.
use crate::cache;
use crate::cmd_nerf::TrainReport;
use crate::config::{BenchConfig, CloudExtraction, Method};
use crate::grasp_eval::{GraspEval, GraspEvalFile};
use crate::metrics;
use crate::results::{
    Execution, GraspFigures, MethodResult, NerfViews, ObjectResult, PoseError, SceneResult, SegmentMatch, SigmaPoint, TrueObject,
};
use crate::truth;
use anyhow::{Context, bail};
use glam::Vec3;
use pipeline::PointCloud;
use pipeline::cloud::{PlyEncoding, read_ply, write_ply};
use pipeline::complete::CompletionFile;
use pipeline::pose::ObjectPose;
use pipeline::segment::{PoseEstimate, SegmentEntry, SegmentIds, SegmentationFile};
use pipeline::stage_file::StageFile;
use scenes::ResolvedScene;
use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

/// Points within this height above the desk top (m) are not attributed to objects, and true
/// surface samples below it (the desk-contact faces no camera sees) are left out of the reference:
/// the same rule for every method.
pub const DESK_BAND_M: f32 = 0.003;
/// A cloud point belongs to the object whose true surface is nearest, if within this distance, m.
pub const ATTRIBUTION_M: f32 = 0.02;
/// A segment matches an object when their IoU is at least this.
pub const MATCH_IOU: f64 = 0.05;
/// Samples per pixel of the top-down ground-truth render (depth, masks and the report's figure;
/// the depth and masks come from the pixel-centre ray and do not depend on it).
const TOP_DOWN_SPP: u32 = 16;
/// Margin of the truth cloud's desk patch around the objects, m.
const TRUTH_DESK_MARGIN_M: f32 = 0.08;

/// Mixed into the scene seed for the clean references' random numbers.
const REFERENCE_SEED: u64 = 0x5EF0_5EED;
/// Mixed into the scene seed for the `truth` method's surface sample.
const TRUTH_SAMPLE_SEED: u64 = 0x7275_7468;

/// The hash of the binary's source (`bench/build.rs`), which every cache key includes: a binary
/// built from other source redoes every stage.
pub const SOURCE_HASH: &str = env!("GLASSGRASP_SOURCE_HASH");

/// The folder of a method under `methods/`.
pub fn method_dir(m: Method) -> &'static str {
    match m {
        Method::NerfPrior => "nerf_prior",
        other => other.name(),
    }
}

fn path_arg(p: &Path) -> anyhow::Result<String> {
    p.to_str().map(str::to_string).with_context(|| format!("path {} is not UTF-8", p.display()))
}

/// One scene's run: its folder, the config and the stage times.
pub struct SceneJob<'a> {
    config: &'a BenchConfig,
    /// `<out>/scenes/<key>`.
    pub dir: PathBuf,
    label: String,
    force: bool,
    stage_s: BTreeMap<String, f64>,
    cached: Vec<String>,
    peak_memory_mb: f64,
}

impl<'a> SceneJob<'a> {
    /// A job for scene `key` under `out`.
    pub fn new(config: &'a BenchConfig, out: &Path, key: &str, force: bool) -> Self {
        SceneJob {
            config,
            dir: out.join("scenes").join(key),
            label: key.to_string(),
            force,
            stage_s: BTreeMap::new(),
            cached: Vec::new(),
            peak_memory_mb: 0.0,
        }
    }

    /// Runs `produce` as stage `name` (folder `self.dir/name`) unless cached; returns its key.
    fn stage(&mut self, name: &str, inputs: &str, produce: impl FnOnce(&Path) -> anyhow::Result<()>) -> anyhow::Result<String> {
        let key = cache::key_of(&format!("{SOURCE_HASH}|{name}|{inputs}"));
        let dir = self.dir.join(name);
        eprintln!("[{}] {name} …", self.label);
        let run = cache::run_stage(&dir, name, &key, self.force, produce)?;
        let how = if run.ran { "done" } else { "cached, when it ran" };
        eprintln!("[{}] {name}: {how} ({:.1} s)", self.label, run.seconds);
        // A stage this run already ran (nerf+prior shares nerf's cloud and segment stages) is not
        // a reuse of an earlier run's output.
        let earlier_in_this_run = self.stage_s.insert(name.to_string(), run.seconds).is_some();
        self.peak_memory_mb = self.peak_memory_mb.max(run.peak_memory_mb);
        if !run.ran && !earlier_in_this_run {
            self.cached.push(name.to_string());
        }
        Ok(key)
    }

    /// Runs a `glassgrasp` command line as stage `name`; `{dir}` in an argument is the stage folder.
    fn command(&mut self, name: &str, inputs: &str, args: &[String]) -> anyhow::Result<String> {
        let line = args.join(" ");
        self.stage(name, &format!("{inputs}|{line}"), |dir| {
            let dir = path_arg(dir)?;
            let args: Vec<String> = args.iter().map(|a| a.replace("{dir}", &dir)).collect();
            crate::run_cli(&args)
        })
    }
}

/// Shared-stage products a method needs.
struct Shared {
    scene: ResolvedScene,
    scene_json: PathBuf,
    scene_key: String,
    /// Per method: (cloud path, its key) or the error of the stage that should have made it.
    clouds: HashMap<Method, Result<(PathBuf, String), String>>,
    nerf_views: Option<NerfViews>,
    sigma_sweep: Vec<SigmaPoint>,
}

/// Runs one scene through everything; failures of a method are recorded in its result, a
/// failure of the shared scene/render stages in the scene's.
pub fn run_scene(config: &BenchConfig, out: &Path, preset: &str, seed: u64, force: bool) -> SceneResult {
    let key = crate::results::scene_key(preset, seed);
    let mut job = SceneJob::new(config, out, &key, force);
    let mut result = SceneResult {
        key,
        preset: preset.to_string(),
        seed,
        objects: Vec::new(),
        stage_s: BTreeMap::new(),
        cached_stages: Vec::new(),
        peak_memory_mb: 0.0,
        nerf_views: None,
        sigma_sweep: Vec::new(),
        methods: Vec::new(),
        error: None,
    };
    match shared_stages(&mut job, preset, seed) {
        Err(e) => result.error = Some(format!("{e:#}")),
        Ok(shared) => {
            result.objects = shared
                .scene
                .objects
                .iter()
                .map(|o| TrueObject {
                    id: o.id,
                    name: o.name.clone(),
                    kind: o.shape.kind().to_string(),
                    transparent: o.is_transparent(),
                })
                .collect();
            result.nerf_views = shared.nerf_views.clone();
            result.sigma_sweep = shared.sigma_sweep.clone();
            for &m in &config.methods {
                let mut method_stages = BTreeMap::new();
                let r = run_method(&mut job, &shared, m, &mut method_stages);
                result.methods.push(match r {
                    Ok(mut r) => {
                        r.stage_s = method_stages;
                        r
                    }
                    Err(e) => {
                        eprintln!("[{}] method {}: {e:#}", job.label, m.name());
                        MethodResult {
                            method: m,
                            error: Some(format!("{e:#}")),
                            cloud_points: 0,
                            spurious_segments: 0,
                            scene_ap: None,
                            stage_s: method_stages,
                            objects: Vec::new(),
                        }
                    }
                });
            }
            if let Err(e) = crate::figures::scene_figures(&job.dir, &shared.scene, &result) {
                eprintln!("[{}] figures: {e:#}", job.label);
            }
        }
    }
    result.stage_s = job.stage_s.iter().filter(|(k, _)| !k.starts_with("methods/")).map(|(k, v)| (k.clone(), *v)).collect();
    result.cached_stages = job.cached;
    result.peak_memory_mb = job.peak_memory_mb;
    result
}

fn shared_stages(job: &mut SceneJob, preset: &str, seed: u64) -> anyhow::Result<Shared> {
    let config = job.config;
    let spec = config.scene_spec(preset, seed)?;
    let spec_text = serde_json::to_string(&spec).context("serialising the scene spec")?;
    let scene_key = job.stage("scene", &spec_text, |dir| {
        spec.resolve().with_context(|| format!("resolving `{preset}` with seed {seed}"))?.export(dir)?;
        Ok(())
    })?;
    let scene_json = job.dir.join("scene/scene.json");
    let scene = ResolvedScene::load(&scene_json)?;
    let sj = path_arg(&scene_json)?;
    // The panoramic views feed the image methods (NeRF, COLMAP); without them only the top-down
    // ground truth (depth and masks for the report) is rendered.
    let views = config.methods.iter().any(|m| matches!(m, Method::Nerf | Method::NerfPrior | Method::Colmap));
    let nerf = config.methods.iter().any(|m| matches!(m, Method::Nerf | Method::NerfPrior));
    let reference_spp = config.render.reference_spp.filter(|_| nerf && config.nerf.holdout_every > 0);
    let render_key = job.stage("render", &format!("{scene_key}|panoramic={views}|reference={reference_spp:?}"), |dir| {
        let d = path_arg(dir)?;
        if views {
            crate::run_cli(&args(&["render", "--scene", &sj, "--out", &d, "--rig", "panoramic"]))?;
        }
        if let Some(spp) = reference_spp {
            // Independent random numbers: a reference sharing the training image's first samples
            // would flatter its noise PSNR.
            let seed = (scene.seed ^ REFERENCE_SEED).to_string();
            let reference = path_arg(&dir.join("reference"))?;
            let every = config.nerf.holdout_every.to_string();
            crate::run_cli(&args(&[
                "render",
                "--scene",
                &sj,
                "--out",
                &reference,
                "--rig",
                "panoramic",
                "--holdout-every",
                &every,
                "--spp",
                &spp.to_string(),
                "--seed",
                &seed,
            ]))?;
        }
        if scene.rig("top_down").is_some() {
            let spp = TOP_DOWN_SPP.to_string();
            crate::run_cli(&args(&["render", "--scene", &sj, "--out", &d, "--rig", "top_down", "--spp", &spp]))?;
        }
        Ok(())
    })?;
    let methods = &config.methods;
    let mut clouds = HashMap::new();
    let mut record = |m: Method, r: anyhow::Result<(PathBuf, String)>| {
        clouds.insert(m, r.map_err(|e| format!("{e:#}")));
    };
    if methods.contains(&Method::Truth) {
        let r = job
            .stage("truth", &scene_key, |dir| {
                // An independent sample from the reference's, so its figures measure sampling, not identity.
                let cloud = truth::truth_cloud(&scene, scene.seed ^ TRUTH_SAMPLE_SEED, TRUTH_DESK_MARGIN_M);
                write_ply(&dir.join("cloud.ply"), &cloud, PlyEncoding::BinaryLittleEndian)?;
                Ok(())
            })
            .map(|k| (job.dir.join("truth/cloud.ply"), k));
        record(Method::Truth, r);
    }
    if methods.contains(&Method::Sensor) {
        let r = job
            .stage("sensor", &scene_key, |dir| {
                let raw = dir.join("raw");
                crate::run_cli(&args(&["sensor", "--scene", &sj, "--out", &path_arg(&raw)?, "--rig", "top_down", "--no-eval"]))?;
                let mut cloud = PointCloud::default();
                let cloud_dir = raw.join("top_down/structured_light/cloud");
                let mut files: Vec<PathBuf> = std::fs::read_dir(&cloud_dir)
                    .with_context(|| format!("reading {}", cloud_dir.display()))?
                    .filter_map(|e| e.ok().map(|e| e.path()))
                    .filter(|p| p.extension().is_some_and(|x| x == "ply"))
                    .collect();
                files.sort();
                for f in files {
                    cloud.extend(&read_ply(&f)?);
                }
                write_ply(&dir.join("cloud.ply"), &cloud, PlyEncoding::BinaryLittleEndian)?;
                Ok(())
            })
            .map(|k| (job.dir.join("sensor/cloud.ply"), k));
        record(Method::Sensor, r);
    }
    let transforms = path_arg(&job.dir.join("render/panoramic/transforms.json"))?;
    let mut nerf_views = None;
    let mut sigma_sweep = Vec::new();
    if methods.contains(&Method::Nerf) || methods.contains(&Method::NerfPrior) {
        let n = &config.nerf;
        let glass: Vec<String> = scene.objects.iter().filter(|o| o.is_transparent()).map(|o| o.id.to_string()).collect();
        let mut train = args(&[
            "nerf",
            "train",
            "--data",
            &transforms,
            "--out",
            "{dir}/train",
            "--holdout-every",
            &n.holdout_every.to_string(),
            "--seed",
            &scene.seed.to_string(),
            "--backend",
            n.backend.name(),
        ]);
        match n.steps {
            Some(steps) => train.extend(args(&["--steps", &steps.to_string()])),
            None => train.extend(args(&["--budget-s", &n.budget_s.to_string()])),
        }
        if !glass.is_empty() {
            train.extend(args(&["--glass-ids", &glass.join(",")]));
        }
        if reference_spp.is_some() {
            train.extend(args(&["--reference", &path_arg(&job.dir.join("render/reference/panoramic/transforms.json"))?]));
        }
        let model_json = n.model.as_ref().map(serde_json::to_string).transpose()?;
        if model_json.is_some() {
            train.extend(args(&["--config", "{dir}/model.json"]));
        }
        let cloud = args(&[
            "nerf",
            "cloud",
            "--model",
            "{dir}/train/model.ggnerf",
            "--sigma",
            &n.sigma.to_string(),
            "--resolution",
            &n.resolution.to_string(),
            "--visible",
            "--extraction",
            n.extraction.name(),
            "--backend",
            n.backend.name(),
            "--out",
            "{dir}/cloud.ply",
        ]);
        let r = job
            .stage("nerf", &format!("{render_key}|{}|{}|{model_json:?}", train.join(" "), cloud.join(" ")), |dir| {
                let d = path_arg(dir)?;
                if let Some(m) = &model_json {
                    scenes::mesh::write_atomic(&dir.join("model.json"), m.as_bytes())?;
                }
                for a in [&train, &cloud] {
                    crate::run_cli(&a.iter().map(|x| x.replace("{dir}", &d)).collect::<Vec<_>>())?;
                }
                Ok(())
            })
            .map(|k| (job.dir.join("nerf/cloud.ply"), k));
        if let Ok((_, key)) = &r {
            nerf_views = read_nerf_views(&job.dir.join("nerf/train")).ok();
            if !n.sigma_sweep.is_empty() {
                match sweep(job, key, &scene) {
                    Ok(s) => sigma_sweep = s,
                    Err(e) => eprintln!("[{}] σ sweep: {e:#}", job.label),
                }
            }
        }
        if methods.contains(&Method::NerfPrior) {
            record(Method::NerfPrior, r.as_ref().map(|x| x.clone()).map_err(|e| anyhow::anyhow!("{e:#}")));
        }
        record(Method::Nerf, r);
    }
    if methods.contains(&Method::Colmap) {
        let a = args(&[
            "colmap",
            "--data",
            &transforms,
            "--out",
            "{dir}/run",
            "--max-features",
            &config.colmap.max_features.to_string(),
        ]);
        let r = job
            .stage("colmap", &format!("{render_key}|{}", a.join(" ")), |dir| {
                let d = path_arg(dir)?;
                crate::run_cli(&a.iter().map(|x| x.replace("{dir}", &d)).collect::<Vec<_>>())?;
                std::fs::copy(dir.join("run/points.ply"), dir.join("cloud.ply")).context("copying COLMAP's points.ply")?;
                Ok(())
            })
            .map(|k| (job.dir.join("colmap/cloud.ply"), k));
        record(Method::Colmap, r);
    }
    Ok(Shared { scene, scene_json, scene_key, clouds, nerf_views, sigma_sweep })
}

fn args(a: &[&str]) -> Vec<String> {
    a.iter().map(|s| s.to_string()).collect()
}

fn read_nerf_views(train_dir: &Path) -> anyhow::Result<NerfViews> {
    let r = TrainReport::read_from(train_dir)?;
    let mean_of = |f: &dyn Fn(&pipeline::nerf::ViewMetrics) -> Option<f64>| {
        let xs: Vec<f64> = r.held_out.iter().filter_map(f).collect();
        (!xs.is_empty()).then(|| xs.iter().sum::<f64>() / xs.len() as f64)
    };
    Ok(NerfViews {
        views: r.held_out.len(),
        psnr_db: r.mean_psnr.map(f64::from),
        ssim: r.mean_ssim.map(f64::from),
        depth_mae_glass_mm: mean_of(&|m| m.depth_glass.as_ref().map(|d| 1e3 * d.mae as f64)),
        depth_mae_opaque_mm: mean_of(&|m| m.depth_opaque.as_ref().map(|d| 1e3 * d.mae as f64)),
        psnr_reference_db: r.mean_psnr_reference.map(f64::from),
        noise_psnr_db: r.mean_noise_psnr.map(f64::from),
        steps: r.steps,
        samples_per_s: r.samples_per_second,
        device: r.device,
    })
}

/// The true surfaces of the objects without their desk-contact band (scene order, world, m).
pub(crate) fn reference_surfaces(scene: &ResolvedScene) -> Vec<Vec<Vec3>> {
    truth::object_surfaces(scene, scene.seed)
        .into_iter()
        .map(|(points, _)| points.into_iter().filter(|p| p.z > DESK_BAND_M).collect())
        .collect()
}

/// Object index (scene order) of each point, or None (desk band, background, floaters).
fn attribute(points: &[Vec3], surfaces: &[Vec<Vec3>]) -> anyhow::Result<Vec<Option<usize>>> {
    let mut labels = metrics::label_points(points, surfaces, ATTRIBUTION_M)?;
    for (l, p) in labels.iter_mut().zip(points) {
        if p.z <= DESK_BAND_M {
            *l = None;
        }
    }
    Ok(labels)
}

/// Clouds by both extractions at the sweep's thresholds and the glass objects' completeness and
/// accuracy at 5 mm.
fn sweep(job: &mut SceneJob, nerf_key: &str, scene: &ResolvedScene) -> anyhow::Result<Vec<SigmaPoint>> {
    let n = job.config.nerf.clone();
    let model = path_arg(&job.dir.join("nerf/train/model.ggnerf"))?;
    let sigmas: Vec<String> = n.sigma_sweep.iter().map(|s| s.to_string()).collect();
    job.stage("nerf_sweep", &format!("{nerf_key}|{}|{}|grid,rays", sigmas.join(","), n.resolution), |dir| {
        // One call per extraction: the grid is queried and the visibility images rendered once
        // for every σ.
        for e in [CloudExtraction::Grid, CloudExtraction::Rays] {
            let out = path_arg(&dir.join(format!("{}_sigma_{{sigma}}.ply", e.name())))?;
            crate::run_cli(&args(&[
                "nerf",
                "cloud",
                "--model",
                &model,
                "--sigma",
                &sigmas.join(","),
                "--resolution",
                &n.resolution.to_string(),
                "--visible",
                "--extraction",
                e.name(),
                "--backend",
                n.backend.name(),
                "--out",
                &out,
            ]))?;
        }
        Ok(())
    })?;
    let surfaces = reference_surfaces(scene);
    let mut points = Vec::new();
    for e in [CloudExtraction::Grid, CloudExtraction::Rays] {
        for (s, name) in n.sigma_sweep.iter().zip(&sigmas) {
            let raw = read_ply(&job.dir.join(format!("nerf_sweep/{}_sigma_{name}.ply", e.name())))?;
            // Scored as the methods' clouds are: after the same voxel down-sampling.
            let voxel = job.config.cloud.voxel_m;
            let cloud = if voxel > 0.0 { raw.voxel_down_sample(voxel)?.0 } else { raw };
            let labels = attribute(&cloud.points, &surfaces)?;
            let mut per_kind: BTreeMap<String, Vec<(f64, f64)>> = BTreeMap::new();
            for (i, o) in scene.objects.iter().enumerate() {
                if !o.is_transparent() {
                    continue;
                }
                let mine: Vec<Vec3> = cloud.points.iter().zip(&labels).filter(|(_, l)| **l == Some(i)).map(|(p, _)| *p).collect();
                let m = metrics::reconstruction(&mine, &surfaces[i])?;
                per_kind.entry(o.shape.kind().to_string()).or_default().push((m.completeness[1], m.accuracy[1]));
            }
            let mean = |v: &[(f64, f64)], f: fn(&(f64, f64)) -> f64| v.iter().map(f).sum::<f64>() / v.len() as f64;
            let completeness_5mm = per_kind.iter().map(|(k, v)| (k.clone(), mean(v, |x| x.0))).collect();
            let accuracy_5mm = per_kind.iter().map(|(k, v)| (k.clone(), mean(v, |x| x.1))).collect();
            points.push(SigmaPoint { extraction: e, sigma: *s, points: cloud.len(), completeness_5mm, accuracy_5mm });
        }
    }
    Ok(points)
}

/// What the `match` stage writes beside the renamed segmentation.
#[derive(serde::Serialize, serde::Deserialize)]
pub(crate) struct MatchFile {
    /// Per object (scene order): the matched segment, its pose error, whether it was completed.
    objects: Vec<(Option<SegmentMatch>, Option<PoseError>, bool)>,
    /// Segments matched to no object.
    spurious: usize,
}

fn run_method(
    job: &mut SceneJob,
    shared: &Shared,
    m: Method,
    stage_s: &mut BTreeMap<String, f64>,
) -> anyhow::Result<MethodResult> {
    let (cloud_path, cloud_key) = match shared.clouds.get(&m) {
        Some(Ok(c)) => c.clone(),
        Some(Err(e)) => bail!("{e}"),
        None => bail!("no cloud stage ran for method `{}`", m.name()),
    };
    // `nerf+prior` preprocesses and segments the NeRF cloud as `nerf` does (the same stage folders).
    let config = job.config;
    let owner = method_dir(if m == Method::NerfPrior { Method::Nerf } else { m });
    let voxel = config.cloud.voxel_m;
    let cloud_name = format!("methods/{owner}/cloud");
    let raw_cloud = cloud_path.clone();
    let cloud_key = job.stage(&cloud_name, &format!("{cloud_key}|{voxel}"), |dir| {
        let raw = read_ply(&raw_cloud)?;
        let cloud = if voxel > 0.0 { raw.voxel_down_sample(voxel)?.0 } else { raw };
        write_ply(&dir.join("cloud.ply"), &cloud, PlyEncoding::BinaryLittleEndian)?;
        Ok(())
    })?;
    let cloud_path = job.dir.join(&cloud_name).join("cloud.ply");
    let surfaces = reference_surfaces(&shared.scene);
    match method_stages(job, shared, m, stage_s, &cloud_name, &cloud_path, &cloud_key, &surfaces) {
        Ok(r) => Ok(r),
        // The cloud itself is scored even when a later stage fails on it.
        Err(e) => {
            let cloud = read_ply(&cloud_path)?;
            let unmatched = MatchFile { objects: vec![(None, None, false); shared.scene.objects.len()], spurious: 0 };
            let mut r = evaluate_method(m, &shared.scene, &surfaces, &cloud, &unmatched, None, &[], job.config.grasp.top_k)?;
            r.error = Some(format!("{e:#}"));
            Ok(r)
        }
    }
}

/// The stages of method `m` after its cloud (segmentation, completion, match, grasp, twin) and
/// the evaluation.
#[allow(clippy::too_many_arguments)]
fn method_stages(
    job: &mut SceneJob,
    shared: &Shared,
    m: Method,
    stage_s: &mut BTreeMap<String, f64>,
    cloud_name: &str,
    cloud_path: &Path,
    cloud_key: &str,
    surfaces: &[Vec<Vec3>],
) -> anyhow::Result<MethodResult> {
    let config = job.config;
    let owner = method_dir(if m == Method::NerfPrior { Method::Nerf } else { m });
    let seg_name = format!("methods/{owner}/segment");
    let cp = path_arg(cloud_path)?;
    let seg_configs = (serde_json::to_string(&config.segment)?, serde_json::to_string(&config.pose)?);
    let seg_args = args(&[
        "segment",
        "--cloud",
        &cp,
        "--out",
        "{dir}",
        "--seed",
        &job_seed(shared),
        "--config",
        "{dir}/segment_config.json",
        "--pose-config",
        "{dir}/pose_config.json",
    ]);
    let seg_key = job.stage(&seg_name, &format!("{cloud_key}|{}|{seg_configs:?}", seg_args.join(" ")), |dir| {
        scenes::mesh::write_atomic(&dir.join("segment_config.json"), seg_configs.0.as_bytes())?;
        scenes::mesh::write_atomic(&dir.join("pose_config.json"), seg_configs.1.as_bytes())?;
        let d = path_arg(dir)?;
        crate::run_cli(&seg_args.iter().map(|a| a.replace("{dir}", &d)).collect::<Vec<_>>())
    })?;
    let seg_dir = job.dir.join(&seg_name);
    let base = format!("methods/{}", method_dir(m));
    let (grasp_cloud, completed_key, completed) = if m == Method::NerfPrior {
        let prior = path_arg(&config.prior.path)?;
        let name = format!("{base}/complete");
        let prior_bytes =
            std::fs::read(&config.prior.path).with_context(|| format!("reading {}", config.prior.path.display()))?;
        let key = job.command(
            &name,
            &format!("{seg_key}|{}", cache::key_of_bytes(&prior_bytes)),
            &args(&[
                "complete",
                "--segments",
                &path_arg(&seg_dir)?,
                "--prior",
                &prior,
                "--out",
                "{dir}",
                "--cloud",
                &cp,
                "--classes",
                &config.prior.classes.iter().map(|c| c.name()).collect::<Vec<_>>().join(","),
            ]),
        )?;
        let dir = job.dir.join(&name);
        (dir.join("scene.ply"), key, completed_objects(&dir)?)
    } else {
        (cloud_path.to_path_buf(), seg_key.clone(), HashMap::new())
    };
    let time = |job: &SceneJob, name: &str, stage_s: &mut BTreeMap<String, f64>| {
        if let Some(s) = job.stage_s.get(name) {
            stage_s.insert(name.rsplit('/').next().unwrap_or(name).to_string(), *s);
        }
    };
    time(job, cloud_name, stage_s);
    time(job, &seg_name, stage_s);
    time(job, &format!("{base}/complete"), stage_s);

    let scene = &shared.scene;
    let match_name = format!("{base}/match");
    let match_key = job.stage(&match_name, &format!("{completed_key}|{}", shared.scene_key), |dir| {
        let segmented = read_ply(cloud_path)?;
        let file = match_segments(scene, &segmented, surfaces, &seg_dir, &completed, dir)?;
        scenes::mesh::write_atomic(&dir.join("match.json"), serde_json::to_string_pretty(&file)?.as_bytes())?;
        Ok(())
    })?;
    time(job, &match_name, stage_s);
    let match_dir = job.dir.join(&match_name);
    let matched: MatchFile = read_json(&match_dir.join("match.json"))?;
    let any_matched = matched.objects.iter().any(|(s, _, _)| s.is_some());

    let gc = path_arg(&grasp_cloud)?;
    let grasp_name = format!("{base}/grasp");
    let twin_name = format!("{base}/twin");
    let mut grasp_eval = None;
    let mut outcomes = Vec::new();
    if any_matched {
        let mut a = args(&[
            "grasp",
            "--cloud",
            &gc,
            "--segments",
            &path_arg(&match_dir)?,
            "--truth",
            &path_arg(&shared.scene_json)?,
            "--out",
            "{dir}",
        ]);
        if let Some(s) = config.grasp.seeds_per_object {
            a.extend(args(&["--seeds-per-object", &s.to_string()]));
        }
        let grasp_key = job.command(&grasp_name, &match_key, &a)?;
        time(job, &grasp_name, stage_s);
        let grasp_dir = job.dir.join(&grasp_name);
        grasp_eval = Some(GraspEvalFile::read_from(&grasp_dir)?.evaluation);
        let top_k = config.grasp.top_k;
        let mode = config.twin.mode;
        let max_z = config.twin.approach_max_z;
        let sj = path_arg(&shared.scene_json)?;
        job.stage(&twin_name, &format!("{grasp_key}|{top_k}|{}|{max_z}", mode.name()), |dir| {
            let all = twin::grasp::read_grasps(&grasp_dir.join("grasps.npy"))?;
            let arm = (mode == twin::Mode::Arm).then(|| twin::ArmKinematics::new(&twin::ArmPlacement::default()));
            let chosen = executable_top_k(all, top_k, max_z, arm.as_ref());
            if chosen.is_empty() {
                return Ok(());
            }
            let npy = dir.join("grasps.npy");
            twin::grasp::write_grasps_npy(&npy, &chosen)?;
            let out = path_arg(&dir.join("outcomes.json"))?;
            crate::run_cli(&args(&[
                "twin",
                "run",
                "--scene",
                &sj,
                "--grasps",
                &path_arg(&npy)?,
                "--mode",
                mode.name(),
                "--out",
                &out,
            ]))
        })?;
        time(job, &twin_name, stage_s);
        let outcomes_path = job.dir.join(&twin_name).join("outcomes.json");
        if outcomes_path.is_file() {
            outcomes = crate::cmd_twin::OutcomesFile::read(&outcomes_path)?.trials;
        }
    }
    let grasp_points = read_ply(&grasp_cloud)?;
    evaluate_method(m, scene, surfaces, &grasp_points, &matched, grasp_eval.as_ref(), &outcomes, config.grasp.top_k)
}

fn job_seed(shared: &Shared) -> String {
    shared.scene.seed.to_string()
}

/// Reads a JSON file into `T`; errors name the file.
pub(crate) fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> anyhow::Result<T> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))
}

/// Segment id → completed object PLY, from a `complete` folder's `completion.json`.
fn completed_objects(dir: &Path) -> anyhow::Result<HashMap<usize, PathBuf>> {
    Ok(CompletionFile::read_from(dir)?.completed().map(|o| (o.segment, dir.join(&o.ply))).collect())
}

/// The `k` grasps of each object the twin executes (objects in id order): those whose approach
/// has a world z component of at most `approach_max_z` and, with an arm, that the arm's own
/// kinematics reach (an IK plan for approach, grasp and lift; the robot knows this without the
/// truth), in the grasp file's order, which is the grasp stage's rank within each object (its
/// scores saturate, so they are not re-sorted).
fn executable_top_k(
    mut grasps: Vec<twin::Grasp>,
    k: usize,
    approach_max_z: f64,
    arm: Option<&twin::ArmKinematics>,
) -> Vec<twin::Grasp> {
    grasps.retain(|g| g.rotation.x_axis.z <= approach_max_z && arm.is_none_or(|a| a.reaches(g)));
    grasps.sort_by_key(|g| g.object_id);
    let mut out: Vec<twin::Grasp> = Vec::new();
    for g in grasps {
        if out.iter().filter(|x| x.object_id == g.object_id).count() < k {
            out.push(g);
        }
    }
    out
}

/// Matches the segments of `seg_dir` (subsets of `segmented`) to the true objects by IoU with
/// the truth's attribution of the cloud points, writes the matched ones into `out` as a
/// segmentation folder whose ids are the objects' instance ids (completed objects' surfaces in
/// place of their partial segments), and measures their pose errors.
pub(crate) fn match_segments(
    scene: &ResolvedScene,
    segmented: &PointCloud,
    surfaces: &[Vec<Vec3>],
    seg_dir: &Path,
    completed: &HashMap<usize, PathBuf>,
    out: &Path,
) -> anyhow::Result<MatchFile> {
    let seg = SegmentationFile::read_from(seg_dir)?;
    if seg.ids != SegmentIds::Discovery || seg.input_points != segmented.len() {
        bail!(
            "{}: not the segmentation of this {}-point cloud ({:?} ids over {} points)",
            SegmentationFile::path_in(seg_dir).display(),
            segmented.len(),
            seg.ids,
            seg.input_points
        );
    }
    let labels = attribute(&segmented.points, surfaces)?;
    let truth_sets: Vec<Vec<usize>> = (0..scene.objects.len())
        .map(|i| labels.iter().enumerate().filter(|(_, l)| **l == Some(i)).map(|(j, _)| j).collect())
        .collect();
    let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
    for (si, s) in seg.segments.iter().enumerate() {
        for (oi, t) in truth_sets.iter().enumerate() {
            let iou = metrics::iou(&s.indices, t);
            if iou >= MATCH_IOU {
                pairs.push((iou, si, oi));
            }
        }
    }
    pairs.sort_by(|a, b| b.0.total_cmp(&a.0));
    let mut object_of_segment = vec![None; seg.segments.len()];
    let mut segment_of_object = vec![None; scene.objects.len()];
    for (iou, si, oi) in pairs {
        if object_of_segment[si].is_none() && segment_of_object[oi].is_none() {
            object_of_segment[si] = Some(oi);
            segment_of_object[oi] = Some((si, iou));
        }
    }
    let mut objects = Vec::new();
    let mut listed = Vec::new();
    let mut poses = Vec::new();
    for (oi, o) in scene.objects.iter().enumerate() {
        let Some((si, iou)) = segment_of_object[oi] else {
            objects.push((None, None, false));
            continue;
        };
        let s = &seg.segments[si];
        let done = completed.get(&s.id);
        let ply = seg_dir.join(&s.ply);
        let name = format!("objects/object_{:02}.ply", o.id);
        std::fs::create_dir_all(out.join("objects"))?;
        let source = done.unwrap_or(&ply);
        std::fs::copy(source, out.join(&name)).with_context(|| format!("copying {}", source.display()))?;
        let points = if done.is_some() { read_ply(source)?.len() } else { s.points };
        listed.push(SegmentEntry {
            id: o.id as usize,
            ply: name,
            points,
            indices: s.indices.clone(),
            features: s.features,
            source_segment: Some(s.id),
            completed: done.is_some(),
        });
        let pose = seg.pose_of(s.id);
        if let Some(p) = pose {
            poses.push(PoseEstimate::Estimated(ObjectPose { segment: o.id as usize, ..p.clone() }));
        }
        objects.push((
            Some(SegmentMatch { segment_id: s.id as u64, points: s.indices.len(), iou }),
            pose.map(|p| pose_error(o, p)),
            done.is_some(),
        ));
    }
    let spurious = object_of_segment.iter().filter(|o| o.is_none()).count();
    let file = SegmentationFile {
        ids: SegmentIds::Instance,
        note: Some(
            "segments of the method renamed to the instance ids of the true objects they match (bench `match` stage); unmatched segments are left out".into(),
        ),
        segments: listed,
        poses,
        dropped: Vec::new(),
        unassigned_points: 0,
        timings_s: None,
        config: None,
        ..seg
    };
    file.write_to(out)?;
    Ok(MatchFile { objects, spurious })
}

/// The pose error of an estimated pose against the object.
fn pose_error(o: &scenes::SceneObject, p: &ObjectPose) -> PoseError {
    let t = o.world_from_object.translation;
    let (dx, dy) = ((p.position.x - t.x) as f64, (p.position.y - t.y) as f64);
    let yaw_error_deg = (o.shape.kind() == "mug").then_some(p.yaw).flatten().map(|yaw| {
        let x = o.world_from_object.rotation * Vec3::X;
        let truth = x.y.atan2(x.x);
        metrics::angle_error(yaw, truth, std::f32::consts::TAU).to_degrees() as f64
    });
    PoseError {
        class: p.class.name().to_string(),
        centre_error_mm: 1e3 * (dx * dx + dy * dy).sqrt(),
        height_error_mm: 1e3 * (p.height as f64 - o.shape.height() as f64),
        yaw_error_deg,
    }
}

/// Joins one method's outputs with the truth: per object reconstruction (the points of the cloud
/// the grasp stage saw, attributed to their nearest true surface), segmentation and pose (from
/// the match stage), grasp figures (from `grasp --truth`) and the twin's outcomes.
#[allow(clippy::too_many_arguments)]
fn evaluate_method(
    method: Method,
    scene: &ResolvedScene,
    surfaces: &[Vec<Vec3>],
    cloud: &PointCloud,
    matched: &MatchFile,
    grasp_eval: Option<&GraspEval>,
    outcomes: &[twin::TrialResult],
    top_k: usize,
) -> anyhow::Result<MethodResult> {
    let labels = attribute(&cloud.points, surfaces)?;
    let mut objects = Vec::new();
    for (i, o) in scene.objects.iter().enumerate() {
        let mine: Vec<Vec3> = cloud.points.iter().zip(&labels).filter(|(_, l)| **l == Some(i)).map(|(p, _)| *p).collect();
        let reconstruction = Some(metrics::reconstruction(&mine, &surfaces[i])?);
        let (segment, pose, completed) = matched.objects.get(i).cloned().unwrap_or((None, None, false));
        let grasps = grasp_eval
            .and_then(|e| e.objects.iter().find(|g| g.object_id == o.id as u32))
            .filter(|g| g.table.count > 0)
            .map(|g| GraspFigures { table: g.table, ap: g.ap.ap, truth_collision: g.collision, truth_empty: g.empty });
        let mut execution = Execution { attempts: top_k, ..Default::default() };
        let trials: Vec<&twin::TrialResult> = outcomes.iter().filter(|t| t.object_id == o.id).collect();
        for t in &trials {
            match t.outcome {
                twin::Outcome::Success => execution.success += 1,
                twin::Outcome::Unreachable => execution.unreachable += 1,
                twin::Outcome::TransitCollision => execution.transit_collision += 1,
                twin::Outcome::Collision => execution.collision += 1,
                twin::Outcome::Empty => execution.empty += 1,
                twin::Outcome::Slipped => execution.slipped += 1,
            }
        }
        execution.no_grasp = top_k.saturating_sub(trials.len());
        execution.unstable = trials.iter().filter(|t| t.unstable).count();
        objects.push(ObjectResult {
            object_id: o.id,
            kind: o.shape.kind().to_string(),
            reconstruction,
            segment,
            pose,
            completed,
            grasps,
            execution,
        });
    }
    Ok(MethodResult {
        method,
        error: None,
        cloud_points: cloud.len(),
        spurious_segments: matched.spurious,
        scene_ap: grasp_eval.map(|e| e.scene_ap.ap),
        stage_s: BTreeMap::new(),
        objects,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::{DMat3, DVec3};

    /// A grasp approaching along `approach` (world) at `at`.
    fn grasp(object_id: i64, score: f64, approach: DVec3, at: DVec3) -> twin::Grasp {
        let x = approach.normalize();
        let y = x.any_orthonormal_vector();
        twin::Grasp {
            score,
            width: 0.05,
            height: 0.02,
            depth: 0.02,
            rotation: DMat3::from_cols(x, y, x.cross(y)),
            translation: at,
            object_id,
        }
    }

    #[test]
    fn the_executed_grasps_are_the_first_reachable_ones_of_each_object_in_rank_order() {
        let (down, o) = (-DVec3::Z, DVec3::new(0.0, 0.0, 0.05));
        let g = vec![
            grasp(2, 0.1, down, o),
            grasp(1, 0.5, down, o),
            grasp(2, 0.9, down, o),
            grasp(1, 0.7, down, o),
            grasp(2, 0.4, down, o),
        ];
        let k = executable_top_k(g, 2, 0.0, None);
        let got: Vec<(i64, f64)> = k.iter().map(|g| (g.object_id, g.score)).collect();
        assert_eq!(got, vec![(1, 0.5), (1, 0.7), (2, 0.1), (2, 0.9)]);
        // From below is never executed.
        let side = DVec3::new(1.0, 0.0, -0.2);
        let k = executable_top_k(vec![grasp(1, 1.0, DVec3::Z, o), grasp(1, 1.0, side, o), grasp(1, 1.0, down, o)], 3, 0.0, None);
        assert_eq!(k.len(), 2);
        assert!(k[1].rotation.x_axis.z < -0.99);
        // The arm (base at x = -0.3 m, 0.5 m reach) cannot reach 1.5 m away, but reaches 0.3 m in front of it.
        let arm = twin::ArmKinematics::new(&twin::ArmPlacement::default());
        let far = grasp(1, 1.0, down, DVec3::new(1.2, 0.0, 0.05));
        let near = grasp(1, 0.5, down, DVec3::new(0.0, 0.0, 0.05));
        let k = executable_top_k(vec![far, near], 2, 0.0, Some(&arm));
        assert_eq!(k.len(), 1);
        assert_eq!(k[0].score, 0.5);
    }

    #[test]
    fn a_mug_pose_error_measures_centre_height_and_handle_direction() {
        let spec = scenes::SceneSpec::load("default").unwrap();
        let scene = spec.resolve().unwrap();
        let mug = scene.objects.iter().find(|o| o.shape.kind() == "mug").unwrap();
        let t = mug.world_from_object.translation;
        let x = mug.world_from_object.rotation * Vec3::X;
        let yaw = x.y.atan2(x.x) + 0.1;
        let p = ObjectPose {
            segment: 0,
            class: pipeline::pose::SymmetryClass::KeyRegion,
            ring: pipeline::pose::circle::Circle { centre: glam::Vec2::ZERO, radius: 0.04, rms: 0.0, inliers: 0 },
            position: Vec3::new(t.x + 0.003, t.y - 0.004, 0.0),
            up: Vec3::Z,
            height: mug.shape.height() + 0.002,
            yaw: Some(yaw.rem_euclid(std::f32::consts::TAU)),
            yaw_period: std::f32::consts::TAU,
            protrusion_points: 0,
            cloud_from_object: scenes::Pose::IDENTITY,
            h_std: 0.1,
            alpha: 1.0,
        };
        let e = pose_error(mug, &p);
        assert!((e.centre_error_mm - 5.0).abs() < 1e-3, "{e:?}");
        assert!((e.height_error_mm - 2.0).abs() < 1e-3, "{e:?}");
        assert!((e.yaw_error_deg.unwrap() - 0.1f64.to_degrees()).abs() < 1e-3, "{e:?}");
        assert_eq!(e.class, "key_region");
    }
}
