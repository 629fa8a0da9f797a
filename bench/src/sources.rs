//! The built-in methods ([`builtin`]) and their cloud sources ([`CloudSource`]): the truth's surface sample, the structured-light
//! sensor, the NeRF's density cloud and COLMAP; and the NeRF's own figures (held-out views, the σ
//! sweep), which the driver adds to the scene's result.
use crate::cmd_nerf::TrainReport;
use crate::config::CloudExtraction;
use crate::config::{BenchConfig, Method};
use crate::job::{SceneJob, StageCall, path_arg};
use crate::layout;
use crate::metrics;
use crate::registry::{CloudSource, Completion, GraspInputs, GraspPredictor, MethodSpec, SceneInputs, SourceNeeds};
use crate::results::{NerfViews, SigmaPoint};
use crate::{cmd_colmap, cmd_grasp, cmd_nerf, cmd_sensor};
use anyhow::Context;
use glam::Vec3;
use pipeline::PointCloud;
use pipeline::cloud::{PlyEncoding, read_ply, write_ply};
use pipeline::stage_file::StageFile;
use scenes::ResolvedScene;
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Arc;

/// The built-in method `m` with the config's settings.
pub fn builtin(m: Method, config: &BenchConfig) -> MethodSpec {
    let source: Arc<dyn CloudSource> = match m {
        Method::Truth => Arc::new(Truth),
        Method::Sensor => Arc::new(Sensor),
        Method::Nerf | Method::NerfPrior => Arc::new(Nerf),
        Method::Colmap => Arc::new(Colmap),
    };
    let completion =
        (m == Method::NerfPrior).then(|| Completion { prior: config.prior.path.clone(), classes: config.prior.classes.clone() });
    MethodSpec { name: m.name().to_string(), source, completion, predictor: Arc::new(AntipodalGrasps) }
}

/// The config's methods, in config order.
pub fn methods_of(config: &BenchConfig) -> Vec<MethodSpec> {
    config.methods.iter().map(|&m| builtin(m, config)).collect()
}

/// The name of the NeRF source's stage, whose training the driver also scores.
pub const NERF: &str = "nerf";

/// A dense sample of the true meshes and the desk around them: the ceiling.
pub struct Truth;

impl CloudSource for Truth {
    fn name(&self) -> &str {
        "truth"
    }

    fn run(&self, job: &mut SceneJob, inputs: &SceneInputs) -> anyhow::Result<String> {
        let scene = &inputs.scene;
        let inputs_key =
            format!("{}|{}|{}", inputs.scene_key, crate::truth::TRUTH_SAMPLE_SEED, crate::truth::TRUTH_DESK_MARGIN_M);
        job.stage(self.name(), &["bench::truth"], &inputs_key, |dir| {
            // An independent sample from the reference's, so its figures measure sampling, not identity.
            let cloud = crate::truth::method_cloud(scene);
            write_ply(&dir.join("cloud.ply"), &cloud, PlyEncoding::BinaryLittleEndian)?;
            Ok(())
        })
    }
}

/// The simulated structured-light camera at the top-down rig: its per-camera clouds, joined.
pub struct Sensor;

impl CloudSource for Sensor {
    fn name(&self) -> &str {
        "sensor"
    }

    fn run(&self, job: &mut SceneJob, inputs: &SceneInputs) -> anyhow::Result<String> {
        let call = StageCall::Sensor(cmd_sensor::Args {
            scene: path_arg(&inputs.scene_json)?,
            out: job.stage_dir(self.name()).join("raw"),
            rig: "top_down".into(),
            no_eval: true,
            ..Default::default()
        });
        let join_clouds = |dir: &std::path::Path| {
            let raw = dir.join("raw");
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
        };
        job.commands_with(self.name(), &["bench::cmd_sensor"], &inputs.scene_key, vec![call], |_| Ok(()), join_clouds)
    }
}

/// The NeRF trained on the panoramic views (`[nerf]`) and its density cloud.
pub struct Nerf;

impl CloudSource for Nerf {
    fn name(&self) -> &str {
        NERF
    }

    fn needs(&self) -> SourceNeeds {
        SourceNeeds { panoramic_views: true, references: true }
    }

    fn run(&self, job: &mut SceneJob, inputs: &SceneInputs) -> anyhow::Result<String> {
        let n = &job.config.nerf;
        let scene = &inputs.scene;
        let glass: Vec<u16> = scene.objects.iter().filter(|o| o.is_transparent()).map(|o| o.id).collect();
        let dir = job.stage_dir(self.name());
        let model_json = n.model.as_ref().map(serde_json::to_string).transpose()?;
        let train = cmd_nerf::TrainArgs {
            data: layout::panoramic_transforms(&job.dir),
            out: dir.join("train"),
            holdout_every: n.holdout_every,
            seed: scene.seed,
            backend: n.backend,
            steps: n.steps,
            budget_s: n.steps.is_none().then_some(n.budget_s),
            glass_ids: glass,
            reference: inputs.references.then(|| layout::reference_transforms(&job.dir)),
            config: model_json.is_some().then(|| dir.join("model.json")),
            ..Default::default()
        };
        let cloud = cmd_nerf::CloudArgs {
            model: dir.join("train/model.ggnerf"),
            sigma: vec![n.sigma],
            resolution: n.resolution,
            visible: true,
            extraction: n.extraction,
            backend: n.backend,
            out: path_arg(&dir.join("cloud.ply"))?,
            ..Default::default()
        };
        let write_model = |dir: &std::path::Path| match &model_json {
            Some(m) => Ok(scenes::mesh::write_atomic(&dir.join("model.json"), m.as_bytes())?),
            None => Ok(()),
        };
        job.commands_with(
            self.name(),
            &["bench::cmd_nerf"],
            &format!("{}|{model_json:?}", inputs.render_key),
            vec![StageCall::NerfTrain(train), StageCall::NerfCloud(cloud)],
            write_model,
            |_| Ok(()),
        )
    }
}

/// COLMAP on the panoramic views with their known poses (`[colmap]`).
pub struct Colmap;

impl CloudSource for Colmap {
    fn name(&self) -> &str {
        "colmap"
    }

    fn needs(&self) -> SourceNeeds {
        SourceNeeds { panoramic_views: true, references: false }
    }

    fn run(&self, job: &mut SceneJob, inputs: &SceneInputs) -> anyhow::Result<String> {
        let call = StageCall::Colmap(cmd_colmap::Args {
            data: layout::panoramic_transforms(&job.dir),
            out: job.stage_dir(self.name()).join("run"),
            max_features: job.config.colmap.max_features,
            ..Default::default()
        });
        let copy_points = |dir: &std::path::Path| {
            std::fs::copy(dir.join("run/points.ply"), dir.join("cloud.ply")).context("copying COLMAP's points.ply")?;
            Ok(())
        };
        job.commands_with(self.name(), &["bench::cmd_colmap"], &inputs.render_key, vec![call], |_| Ok(()), copy_points)
    }
}

/// The NeRF's held-out view figures from its training report.
pub fn nerf_views(train_dir: &std::path::Path) -> anyhow::Result<NerfViews> {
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
        median_depth_mae_glass_mm: mean_of(&|m| m.median_depth_glass.as_ref().map(|d| 1e3 * d.mae as f64)),
        median_depth_mae_opaque_mm: mean_of(&|m| m.median_depth_opaque.as_ref().map(|d| 1e3 * d.mae as f64)),
        psnr_reference_db: r.mean_psnr_reference.map(f64::from),
        noise_psnr_db: r.mean_noise_psnr.map(f64::from),
        steps: r.steps,
        samples_per_s: r.samples_per_second,
        device: r.device,
    })
}

/// Clouds of the trained NeRF (stage key `nerf_key`) by both extractions at the sweep's
/// thresholds (stage `nerf_sweep`), and the glass objects' completeness and accuracy at 5 mm.
pub fn sigma_sweep(job: &mut SceneJob, nerf_key: &str, scene: &ResolvedScene) -> anyhow::Result<Vec<SigmaPoint>> {
    let n = job.config.nerf.clone();
    let model = layout::nerf_train_dir(&job.dir).join("model.ggnerf");
    let dir = job.stage_dir("nerf_sweep");
    // One call per extraction: the grid is queried and the visibility images rendered once for
    // every σ.
    let calls = [CloudExtraction::Grid, CloudExtraction::Rays]
        .into_iter()
        .map(|e| {
            Ok(StageCall::NerfCloud(cmd_nerf::CloudArgs {
                model: model.clone(),
                sigma: n.sigma_sweep.clone(),
                resolution: n.resolution,
                visible: true,
                extraction: e,
                backend: n.backend,
                out: path_arg(&dir.join(format!("{}_sigma_{{sigma}}.ply", e.name())))?,
                ..Default::default()
            }))
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    job.commands("nerf_sweep", &["bench::cmd_nerf"], nerf_key, calls)?;
    let sigmas: Vec<String> = n.sigma_sweep.iter().map(|s| s.to_string()).collect();
    let surfaces = crate::join::reference_surfaces(scene);
    let mut points = Vec::new();
    for e in [CloudExtraction::Grid, CloudExtraction::Rays] {
        for (s, name) in n.sigma_sweep.iter().zip(&sigmas) {
            let raw = read_ply(&job.dir.join(format!("nerf_sweep/{}_sigma_{name}.ply", e.name())))?;
            // Scored as the methods' clouds are: after the same voxel down-sampling.
            let voxel = job.config.cloud.voxel_m;
            let cloud = if voxel > 0.0 { raw.voxel_down_sample(voxel)?.0 } else { raw };
            let labels = crate::join::attribute(&cloud.points, &surfaces)?;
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

/// The pipeline's GraspNet-style prediction (`glassgrasp grasp`, `[grasp]`): antipodal
/// candidates on each matched segment, scored by force closure, checked against the cloud for
/// collisions, and scored on the true meshes (`grasp_eval.json`).
pub struct AntipodalGrasps;

impl GraspPredictor for AntipodalGrasps {
    fn run(&self, job: &mut SceneJob, stage: &str, scene: &SceneInputs, grasp: &GraspInputs) -> anyhow::Result<String> {
        let call = StageCall::Grasp(cmd_grasp::Args {
            cloud: Some(grasp.cloud.to_path_buf()),
            segments: Some(grasp.segments.to_path_buf()),
            truth: Some(path_arg(&scene.scene_json)?),
            seeds_per_object: job.config.grasp.seeds_per_object,
            out: job.stage_dir(stage),
            ..Default::default()
        });
        job.commands(stage, &["bench::cmd_grasp"], grasp.match_key, vec![call])
    }
}
