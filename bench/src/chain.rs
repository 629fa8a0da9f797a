//! The stages every method shares after its cloud source: voxel down-sampling and segmentation
//! (per source: methods of one source share them), completion (where the method completes), the
//! `match` with the truth, grasp prediction and execution in the twin; then the evaluation
//! ([`crate::join::evaluate_method`]). Each stage is the `glassgrasp` command a user would type.
use crate::cache;
use crate::cmd_twin::OutcomesFile;
use crate::grasp_eval::GraspEvalFile;
use crate::job::{SceneJob, args, path_arg};
use crate::join::{MatchFile, evaluate_method, executable_top_k, match_segments, reference_surfaces};
use crate::layout;
use crate::registry::{Completion, MethodSpec, SceneInputs};
use crate::results::MethodResult;
use anyhow::Context;
use glam::Vec3;
use pipeline::cloud::{PlyEncoding, read_ply, write_ply};
use pipeline::complete::CompletionFile;
use pipeline::stage_file::StageFile;
use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

/// Runs method `spec` on its source's cloud (`source_key`: the source stage's key, or the error
/// that stopped it) and scores it. A failure after the cloud is recorded in the result, and the
/// cloud is still scored.
pub fn run_method(job: &mut SceneJob, inputs: &SceneInputs, spec: &MethodSpec, source_key: Result<&str, &str>) -> MethodResult {
    let mut stage_s = BTreeMap::new();
    let mut result = match source_key {
        Err(e) => Err(anyhow::anyhow!("{e}")),
        Ok(key) => chain(job, inputs, spec, key, &mut stage_s),
    }
    .unwrap_or_else(|e| {
        eprintln!("[{}] method {}: {e:#}", job.label, spec.name);
        MethodResult {
            method: spec.name.clone(),
            error: Some(format!("{e:#}")),
            cloud_points: 0,
            spurious_segments: 0,
            scene_ap: None,
            stage_s: BTreeMap::new(),
            objects: Vec::new(),
        }
    });
    result.stage_s = stage_s;
    result
}

/// The voxel stage, then the rest; a failure after the voxel stage still scores the cloud.
fn chain(
    job: &mut SceneJob,
    inputs: &SceneInputs,
    spec: &MethodSpec,
    source_key: &str,
    stage_s: &mut BTreeMap<String, f64>,
) -> anyhow::Result<MethodResult> {
    let source = spec.source.name();
    let voxel = job.config.cloud.voxel_m;
    let raw_cloud = layout::source_cloud(&job.dir, source);
    let cloud_name = layout::method_stage(source, "cloud");
    let cloud_key = job.stage(&cloud_name, &["pipeline::cloud"], &format!("{source_key}|{voxel}"), |dir| {
        let raw = read_ply(&raw_cloud)?;
        let cloud = if voxel > 0.0 { raw.voxel_down_sample(voxel)?.0 } else { raw };
        write_ply(&dir.join("cloud.ply"), &cloud, PlyEncoding::BinaryLittleEndian)?;
        Ok(())
    })?;
    record_time(job, &cloud_name, stage_s);
    let surfaces = reference_surfaces(&inputs.scene);
    match after_cloud(job, inputs, spec, &cloud_key, &surfaces, stage_s) {
        Ok(r) => Ok(r),
        Err(e) => {
            let cloud = read_ply(&layout::voxel_cloud(&job.dir, source))?;
            let unmatched = MatchFile { objects: vec![(None, None, false); inputs.scene.objects.len()], spurious: 0 };
            let mut r =
                evaluate_method(&spec.name, &inputs.scene, &surfaces, &cloud, &unmatched, None, &[], job.config.grasp.top_k)?;
            r.error = Some(format!("{e:#}"));
            Ok(r)
        }
    }
}

/// Copies stage `name`'s time into the method's stage times (under its last path component).
fn record_time(job: &SceneJob, name: &str, stage_s: &mut BTreeMap<String, f64>) {
    if let Some(s) = job.stage_s.get(name) {
        stage_s.insert(name.rsplit('/').next().unwrap_or(name).to_string(), *s);
    }
}

/// Segmentation, completion, match, grasp and twin stages of a method, and its evaluation.
fn after_cloud(
    job: &mut SceneJob,
    inputs: &SceneInputs,
    spec: &MethodSpec,
    cloud_key: &str,
    surfaces: &[Vec<Vec3>],
    stage_s: &mut BTreeMap<String, f64>,
) -> anyhow::Result<MethodResult> {
    let source = spec.source.name();
    let cloud_path = layout::voxel_cloud(&job.dir, source);
    let (seg_name, seg_key) = segment(job, inputs, source, &cloud_path, cloud_key)?;
    record_time(job, &seg_name, stage_s);
    let seg_dir = job.dir.join(&seg_name);
    let (completed_key, completed) = match &spec.completion {
        Some(c) => {
            let (name, key, completed) = complete(job, &spec.name, c, &seg_dir, &cloud_path, &seg_key)?;
            record_time(job, &name, stage_s);
            (key, completed)
        }
        None => (seg_key, HashMap::new()),
    };
    let grasp_cloud = layout::grasp_cloud(&job.dir, &spec.name, source, spec.completion.is_some());

    let scene = &inputs.scene;
    let match_name = layout::method_stage(&spec.name, "match");
    let match_key = job.stage(&match_name, &["bench::join"], &format!("{completed_key}|{}", inputs.scene_key), |dir| {
        let segmented = read_ply(&cloud_path)?;
        let file = match_segments(scene, &segmented, surfaces, &seg_dir, &completed, dir)?;
        scenes::mesh::write_atomic(&dir.join("match.json"), serde_json::to_string_pretty(&file)?.as_bytes())?;
        Ok(())
    })?;
    record_time(job, &match_name, stage_s);
    let match_dir = job.dir.join(&match_name);
    let matched: MatchFile = crate::read_json(&match_dir.join("match.json"))?;

    let mut grasp_eval = None;
    let mut outcomes = Vec::new();
    if matched.objects.iter().any(|(s, _, _)| s.is_some()) {
        let grasp_name = layout::method_stage(&spec.name, "grasp");
        let mut a = args(&[
            "grasp",
            "--cloud",
            &path_arg(&grasp_cloud)?,
            "--segments",
            &path_arg(&match_dir)?,
            "--truth",
            &path_arg(&inputs.scene_json)?,
            "--out",
            "{dir}",
        ]);
        if let Some(s) = job.config.grasp.seeds_per_object {
            a.extend(args(&["--seeds-per-object", &s.to_string()]));
        }
        let grasp_key = job.commands(&grasp_name, &["bench::cmd_grasp"], &match_key, &[a])?;
        record_time(job, &grasp_name, stage_s);
        let grasp_dir = job.dir.join(&grasp_name);
        grasp_eval = Some(GraspEvalFile::read_from(&grasp_dir)?.evaluation);
        let twin_name = execute(job, inputs, &spec.name, &grasp_dir, &grasp_key)?;
        record_time(job, &twin_name, stage_s);
        let outcomes_path = job.dir.join(&twin_name).join("outcomes.json");
        if outcomes_path.is_file() {
            outcomes = OutcomesFile::read(&outcomes_path)?.trials;
        }
    }
    let grasp_points = read_ply(&grasp_cloud)?;
    evaluate_method(&spec.name, scene, surfaces, &grasp_points, &matched, grasp_eval.as_ref(), &outcomes, job.config.grasp.top_k)
}

/// The segment stage of a source's voxel cloud (`[segment]`, `[pose]`); returns its name and key.
fn segment(
    job: &mut SceneJob,
    inputs: &SceneInputs,
    source: &str,
    cloud_path: &Path,
    cloud_key: &str,
) -> anyhow::Result<(String, String)> {
    let config = job.config;
    let name = layout::method_stage(source, "segment");
    let configs = (serde_json::to_string(&config.segment)?, serde_json::to_string(&config.pose)?);
    let line = args(&[
        "segment",
        "--cloud",
        &path_arg(cloud_path)?,
        "--out",
        "{dir}",
        "--seed",
        &inputs.scene.seed.to_string(),
        "--config",
        "{dir}/segment_config.json",
        "--pose-config",
        "{dir}/pose_config.json",
    ]);
    let key = job.stage(&name, &["bench::cmd_segment"], &format!("{cloud_key}|{}|{configs:?}", line.join(" ")), |dir| {
        scenes::mesh::write_atomic(&dir.join("segment_config.json"), configs.0.as_bytes())?;
        scenes::mesh::write_atomic(&dir.join("pose_config.json"), configs.1.as_bytes())?;
        crate::job::run_in(&line, dir)
    })?;
    Ok((name, key))
}

/// The complete stage of a method: its name, key and the completed objects (segment id → PLY).
fn complete(
    job: &mut SceneJob,
    method: &str,
    completion: &Completion,
    seg_dir: &Path,
    cloud_path: &Path,
    seg_key: &str,
) -> anyhow::Result<(String, String, HashMap<usize, PathBuf>)> {
    let name = layout::method_stage(method, "complete");
    let prior_bytes = std::fs::read(&completion.prior).with_context(|| format!("reading {}", completion.prior.display()))?;
    let classes: Vec<&str> = completion.classes.iter().map(|c| c.name()).collect();
    let line = args(&[
        "complete",
        "--segments",
        &path_arg(seg_dir)?,
        "--prior",
        &path_arg(&completion.prior)?,
        "--out",
        "{dir}",
        "--cloud",
        &path_arg(cloud_path)?,
        "--classes",
        &classes.join(","),
    ]);
    let key =
        job.commands(&name, &["bench::cmd_complete"], &format!("{seg_key}|{}", cache::key_of_bytes(&prior_bytes)), &[line])?;
    let dir = job.dir.join(&name);
    let completed = CompletionFile::read_from(&dir)?.completed().map(|o| (o.segment, dir.join(&o.ply))).collect();
    Ok((name, key, completed))
}

/// The twin stage: the executable top-k of the grasp stage's grasps (`[grasp] top_k`,
/// `[twin] approach_max_z`, the arm's reach) run in the twin (`[twin] mode` and `[twin.trial]`,
/// written beside the outcomes as `trial_config.json`); returns its name. Without an executable
/// grasp it writes no outcomes.
fn execute(job: &mut SceneJob, inputs: &SceneInputs, method: &str, grasp_dir: &Path, grasp_key: &str) -> anyhow::Result<String> {
    let name = layout::method_stage(method, "twin");
    let (top_k, mode, max_z) = (job.config.grasp.top_k, job.config.twin.mode, job.config.twin.approach_max_z);
    let trial = job.config.twin.trial;
    let trial_json = serde_json::to_string_pretty(&trial)?;
    let line = args(&[
        "twin",
        "run",
        "--scene",
        &path_arg(&inputs.scene_json)?,
        "--grasps",
        "{dir}/grasps.npy",
        "--mode",
        mode.name(),
        "--trial-config",
        "{dir}/trial_config.json",
        "--out",
        "{dir}/outcomes.json",
    ]);
    let inputs_key = format!("{grasp_key}|{top_k}|{max_z}|{trial_json}|{}", line.join(" "));
    job.stage(&name, &["bench::cmd_twin", "bench::join"], &inputs_key, |dir| {
        let all = pipeline::grasp::io::read_grasps(&grasp_dir.join("grasps.npy"))?;
        let arm =
            (mode == twin::Mode::Arm).then(|| twin::ArmKinematics::new(&twin::ArmPlacement::default()).with_trial_config(trial));
        let chosen = executable_top_k(all, top_k, max_z, arm.as_ref());
        if chosen.is_empty() {
            return Ok(());
        }
        pipeline::grasp::io::write_grasps_npy(&dir.join("grasps.npy"), &chosen)?;
        scenes::mesh::write_atomic(&dir.join("trial_config.json"), trial_json.as_bytes())?;
        crate::job::run_in(&line, dir)
    })?;
    Ok(name)
}
