//! The benchmark driver: one scene through the shared stages (scene, render), every method's
//! cloud source (each source once), the NeRF's figures where a method trains one, and every method
//! through [`crate::chain`]; then the scene's figures. Folder layout: [`crate::layout`].
use crate::cmd_render;
use crate::code::CodeVersions;
use crate::job::{SceneJob, StageCall, path_arg};
use crate::layout;
use crate::registry::{MethodSpec, SceneInputs};
use crate::results::{SceneResult, TrueObject};
use anyhow::Context;
use scenes::ResolvedScene;
use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

/// Samples per pixel of the top-down ground-truth render (depth, masks and the report's figure;
/// the depth and masks come from the pixel-centre ray and do not depend on it).
const TOP_DOWN_SPP: u32 = 16;
/// Mixed into the scene seed for the clean references' random numbers.
const REFERENCE_SEED: u64 = 0x5EF0_5EED;

/// Runs one scene of `config` through its methods ([`crate::sources::methods_of`]).
pub fn run_scene(config: &crate::config::BenchConfig, out: &Path, preset: &str, seed: u64, force: bool) -> SceneResult {
    run_scene_with(config, out, preset, seed, force, &crate::sources::methods_of(config), CodeVersions::built())
}

/// Runs one scene through `methods`, keying the stages by `code` (the binary's:
/// [`CodeVersions::built`]); failures of a method are recorded in its result, a failure of the
/// shared scene/render stages in the scene's.
pub fn run_scene_with(
    config: &crate::config::BenchConfig,
    out: &Path,
    preset: &str,
    seed: u64,
    force: bool,
    methods: &[MethodSpec],
    code: CodeVersions,
) -> SceneResult {
    let key = crate::results::scene_key(preset, seed);
    let mut job = SceneJob::new(config, out, &key, force).with_code(code);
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
    match scene_and_render(&mut job, preset, seed, methods) {
        Err(e) => result.error = Some(format!("{e:#}")),
        Ok(inputs) => {
            result.objects = inputs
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
            let source_keys = run_sources(&mut job, &inputs, methods, &mut result);
            for spec in methods {
                let key = source_keys[spec.source.name()].as_deref().map_err(String::as_str);
                result.methods.push(crate::chain::run_method(&mut job, &inputs, spec, key));
            }
            if let Err(e) = crate::figures::scene_figures(&job.dir, &inputs.scene, methods) {
                eprintln!("[{}] figures: {e:#}", job.label);
            }
        }
    }
    result.stage_s = job.stage_s.iter().filter(|(k, _)| !k.starts_with("methods/")).map(|(k, v)| (k.clone(), *v)).collect();
    result.cached_stages = job.cached;
    result.peak_memory_mb = job.peak_memory_mb;
    result
}

/// Each method's source once (by name): its stage key or the error that stopped it. Where the
/// NeRF source ran, its held-out figures and the σ sweep go into `result`.
fn run_sources(
    job: &mut SceneJob,
    inputs: &SceneInputs,
    methods: &[MethodSpec],
    result: &mut SceneResult,
) -> HashMap<String, Result<String, String>> {
    let mut keys = HashMap::new();
    for spec in methods {
        let source = &spec.source;
        if keys.contains_key(source.name()) {
            continue;
        }
        let key = source.run(job, inputs).map_err(|e| format!("{e:#}"));
        if let (crate::sources::NERF, Ok(k)) = (source.name(), &key) {
            result.nerf_views = crate::sources::nerf_views(&layout::nerf_train_dir(&job.dir)).ok();
            if !job.config.nerf.sigma_sweep.is_empty() {
                match crate::sources::sigma_sweep(job, k, &inputs.scene) {
                    Ok(s) => result.sigma_sweep = s,
                    Err(e) => eprintln!("[{}] σ sweep: {e:#}", job.label),
                }
            }
        }
        keys.insert(source.name().to_string(), key);
    }
    keys
}

/// The scene stage and the render stage: the panoramic views where a source reads them, their
/// high-spp references where one scores against them, and the top-down ground truth.
fn scene_and_render(job: &mut SceneJob, preset: &str, seed: u64, methods: &[MethodSpec]) -> anyhow::Result<SceneInputs> {
    let config = job.config;
    let spec = config.scene_spec(preset, seed)?;
    let spec_text = serde_json::to_string(&spec).context("serialising the scene spec")?;
    let scene_key = job.stage("scene", &["scenes"], &spec_text, |dir| {
        spec.resolve().with_context(|| format!("resolving `{preset}` with seed {seed}"))?.export(dir)?;
        Ok(())
    })?;
    let scene_json = layout::scene_json(&job.dir);
    let scene = ResolvedScene::load(&scene_json)?;
    let sj = path_arg(&scene_json)?;
    let views = methods.iter().any(|m| m.source.needs().panoramic_views);
    let wants_references = methods.iter().any(|m| m.source.needs().references);
    let reference_spp = config.render.reference_spp.filter(|_| wants_references && config.nerf.holdout_every > 0);
    let dir = job.stage_dir("render");
    let render = |rig: &str, out: PathBuf| cmd_render::Args { scene: sj.clone(), out, rig: rig.into(), ..Default::default() };
    let mut calls = Vec::new();
    if views {
        calls.push(StageCall::Render(render("panoramic", dir.clone())));
    }
    if let Some(spp) = reference_spp {
        // Independent random numbers: a reference sharing the training image's first samples
        // would flatter its noise PSNR.
        calls.push(StageCall::Render(cmd_render::Args {
            holdout_every: Some(config.nerf.holdout_every),
            spp: Some(spp),
            seed: Some(scene.seed ^ REFERENCE_SEED),
            ..render("panoramic", dir.join("reference"))
        }));
    }
    if scene.rig("top_down").is_some() {
        calls.push(StageCall::Render(cmd_render::Args { spp: Some(TOP_DOWN_SPP), ..render("top_down", dir.clone()) }));
    }
    let render_key = job.commands("render", &["bench::cmd_render"], &scene_key, calls)?;
    Ok(SceneInputs { scene, scene_json, scene_key, render_key, references: reference_spp.is_some() })
}
