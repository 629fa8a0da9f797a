//! The stages every method shares after its cloud source: voxel down-sampling and segmentation
//! (per source: methods of one source share them), completion (where the method completes), the
//! `match` with the truth, grasp prediction (the method's [`crate::registry::GraspPredictor`]) and
//! execution in the twin; then the evaluation ([`crate::join::evaluate_method`]). The built-in
//! stages run typed `glassgrasp` commands ([`crate::job::StageCall`]) a user can rerun by hand.
use crate::cache;
use crate::cmd_twin::OutcomesFile;
use crate::grasp_eval::{GraspEval, GraspEvalFile};
use crate::job::{SceneJob, StageCall, path_arg};
use crate::join::{MatchFile, evaluate_method, executable_top_k, match_segments, reference_surfaces};
use crate::layout;
use crate::registry::{Completion, GraspInputs, MethodSpec, SceneInputs};
use crate::results::MethodResult;
use crate::{cmd_complete, cmd_segment, cmd_twin};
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
        let grasp = GraspInputs { cloud: &grasp_cloud, segments: &match_dir, match_key: &match_key };
        let grasp_key = spec.predictor.run(job, &grasp_name, inputs, &grasp)?;
        record_time(job, &grasp_name, stage_s);
        let grasp_dir = job.dir.join(&grasp_name);
        grasp_eval = Some(grasp_evaluation(&grasp_dir, scene)?);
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

/// The grasp stage's evaluation on the true meshes: its `grasp_eval.json`, or, for a predictor
/// that writes none, its grasps scored here (graspnetAPI's gripper and AP@50).
fn grasp_evaluation(grasp_dir: &Path, scene: &scenes::ResolvedScene) -> anyhow::Result<GraspEval> {
    if GraspEvalFile::path_in(grasp_dir).is_file() {
        return Ok(GraspEvalFile::read_from(grasp_dir)?.evaluation);
    }
    let grasps = pipeline::grasp::io::read_grasps(&grasp_dir.join("grasps.npy"))?;
    crate::grasp_eval::evaluate(scene, &grasps, &pipeline::grasp::Gripper::graspnet(), crate::grasp_eval::AP_TOP_K)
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
    let dir = job.stage_dir(&name);
    let call = StageCall::Segment(cmd_segment::Args {
        cloud: cloud_path.to_path_buf(),
        out: dir.clone(),
        seed: inputs.scene.seed,
        config: Some(dir.join("segment_config.json")),
        pose_config: Some(dir.join("pose_config.json")),
        ..Default::default()
    });
    let write_configs = |dir: &Path| {
        scenes::mesh::write_atomic(&dir.join("segment_config.json"), configs.0.as_bytes())?;
        scenes::mesh::write_atomic(&dir.join("pose_config.json"), configs.1.as_bytes())?;
        Ok(())
    };
    let key = job.commands_with(
        &name,
        &["bench::cmd_segment"],
        &format!("{cloud_key}|{configs:?}"),
        vec![call],
        write_configs,
        |_| Ok(()),
    )?;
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
    let call = StageCall::Complete(cmd_complete::Args {
        segments: seg_dir.to_path_buf(),
        prior: completion.prior.clone(),
        out: job.stage_dir(&name),
        cloud: Some(cloud_path.to_path_buf()),
        classes: completion.classes.clone(),
        ..Default::default()
    });
    let key =
        job.commands(&name, &["bench::cmd_complete"], &format!("{seg_key}|{}", cache::key_of_bytes(&prior_bytes)), vec![call])?;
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
    let dir = job.stage_dir(&name);
    let run = cmd_twin::RunArgs {
        common: cmd_twin::Common { scene: path_arg(&inputs.scene_json)?, mode, vhacd: false },
        grasps: dir.join("grasps.npy"),
        trial_config: Some(dir.join("trial_config.json")),
        out: dir.join("outcomes.json"),
        ..Default::default()
    };
    let line = crate::job::shell_line(&crate::argv::ToArgv::to_argv(&run));
    let inputs_key = format!("{grasp_key}|{top_k}|{max_z}|{trial_json}|{line}");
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
        StageCall::Twin(run).run()?;
        crate::job::write_commands(dir, std::slice::from_ref(&line))
    })?;
    Ok(name)
}
