//! `glassgrasp grasp`: GraspNet-style grasp prediction (`pipeline::grasp`) on a segmented scene
//! cloud, optionally evaluated against the ground truth.
//!
//! Inputs, one of:
//! * `--cloud <scene.ply> --segments <dir>`: a segmentation folder (`segmentation.json`, typed
//!   `pipeline::segmentation::SegmentationFile`, and its per-object PLY files with normals). The
//!   background (desk, unsegmented points) is every point of `--cloud` that is in no object PLY
//!   (matched by exact coordinates, as the object files are subsets of the cloud or, completed,
//!   substituted into it);
//! * `--cloud <scene.ply> --objects <a.ply> <b.ply> …`: per-object clouds, ids 0, 1, … in order;
//! * `--sample <scene spec | scene.json>`: clouds sampled from the true meshes (objects, and the
//!   desk top around them on a 4 mm grid), the ideal reconstruction; object ids are the scene's
//!   instance ids. Also writes them as `<out>/cloud.ply` and `<out>/objects/object_<id>.ply`.
//!
//! With `--truth <scene spec | scene.json>` (implied by `--sample`) the grasps are re-scored on
//! the true meshes (`grasp_eval`) and `<out>/grasp_eval.json` is written; the segments of a
//! `glassgrasp segment` folder (`ids: discovery`) are first matched to the objects they cover, as
//! the benchmark's `match` stage does, into `<out>/match/` (a folder already matched, `ids:
//! instance`, is taken as it is).
//!
//! Writes `<out>/grasps.npy` (graspnetAPI's 17-column float64 array), `<out>/grasps.json`, and
//! prints per-object counts, timings and the paper's Table I statistics.
use crate::grasp_eval;
use anyhow::{Context, bail};
use glam::Vec3;
use pipeline::PointCloud;
use pipeline::cloud::{PlyEncoding, read_ply, write_ply};
use pipeline::grasp::{GraspConfig, GraspScene, io, predict_with_progress};
use pipeline::segmentation::{SegmentIds, SegmentationFile};
use pipeline::stage_file::StageFile;
use scenes::ResolvedScene;
use std::collections::HashSet;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Arguments of `glassgrasp grasp`.
#[derive(clap::Args, Debug, Clone, PartialEq)]
pub struct Args {
    /// Scene point cloud (PLY, world frame, m).
    #[arg(long, conflicts_with = "sample")]
    pub cloud: Option<PathBuf>,
    /// Output folder of `glassgrasp segment` (segmentation.json + objects/*.ply).
    #[arg(long, requires = "cloud", conflicts_with = "objects")]
    pub segments: Option<PathBuf>,
    /// Per-object clouds (PLY), ids 0, 1, … in order.
    #[arg(long, num_args = 1.., requires = "cloud")]
    pub objects: Vec<PathBuf>,
    /// Sample the clouds from a scene's true meshes (spec, preset name or scene.json).
    #[arg(long)]
    pub sample: Option<String>,
    /// Points sampled per object with `--sample`.
    #[arg(long, default_value_t = 3000)]
    pub points_per_object: usize,
    /// Seed of the surface sampling with `--sample`.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Evaluate against this scene's truth (spec, preset name or scene.json).
    #[arg(long)]
    pub truth: Option<String>,
    /// Grasp configuration (JSON, fields of `GraspConfig`; missing fields take defaults).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Seeds per object (overrides the configuration).
    #[arg(long)]
    pub seeds_per_object: Option<usize>,
    /// K of the AP (graspnetAPI: 50).
    #[arg(long, default_value_t = grasp_eval::AP_TOP_K)]
    pub ap_top_k: usize,
    /// Output folder.
    #[arg(long)]
    pub out: PathBuf,
}

/// Object clouds sampled from the true meshes, and the desk top around them (4 mm grid, without
/// the objects' footprints, within 0.12 m of their bounding box).
fn sample_truth(scene: &ResolvedScene, n: usize, seed: u64) -> (Vec<(u32, PointCloud)>, PointCloud) {
    let mut objects = Vec::new();
    let (mut lo, mut hi) = (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN));
    for o in &scene.objects {
        let (points, normals): (Vec<Vec3>, Vec<Vec3>) =
            o.world_mesh().sample_surface(n, scenes::rng::hash(seed, &[o.id as u64])).into_iter().unzip();
        for p in &points {
            lo = lo.min(*p);
            hi = hi.max(*p);
        }
        objects.push((o.id as u32, PointCloud { points, normals, colors: Vec::new() }));
    }
    let mut desk = Vec::new();
    if !scene.objects.is_empty() {
        let step = 0.004;
        let (x0, y0) = (lo.x - 0.12, lo.y - 0.12);
        let (nx, ny) = (((hi.x - lo.x + 0.24) / step) as i32, ((hi.y - lo.y + 0.24) / step) as i32);
        let half = [0.5 * scene.desk.size[0], 0.5 * scene.desk.size[1]];
        for i in 0..=nx {
            for j in 0..=ny {
                let p = Vec3::new(x0 + step * i as f32, y0 + step * j as f32, 0.0);
                let on_desk = p.x.abs() <= half[0] && p.y.abs() <= half[1];
                let under = scene
                    .objects
                    .iter()
                    .any(|o| (p - o.world_from_object.translation).truncate().length() < o.shape.bounding_radius());
                if on_desk && !under {
                    desk.push(p);
                }
            }
        }
    }
    (objects, PointCloud::from_points(desk))
}

fn key(p: Vec3) -> [u32; 3] {
    [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()]
}

/// A segmentation folder's object clouds (ids as `segmentation.json` writes them) and its desk
/// plane (`normal`, `offset`).
type SegmentsAndPlane = (Vec<(u32, PointCloud)>, (Vec3, f32));

/// The object clouds a segmentation folder's `segmentation.json` (`seg`, read from `dir`) lists.
fn read_segments(dir: &Path, seg: &SegmentationFile) -> anyhow::Result<SegmentsAndPlane> {
    let mut out = Vec::new();
    for s in &seg.segments {
        let id = u32::try_from(s.id)
            .ok()
            .filter(|&id| id != pipeline::grasp::BACKGROUND)
            .with_context(|| format!("{}: segment id {} out of range", SegmentationFile::path_in(dir).display(), s.id))?;
        out.push((id, read_ply(&dir.join(&s.ply))?));
    }
    Ok((out, (seg.plane.normal, seg.plane.offset)))
}

/// What a prediction runs on: the object clouds (by id), the background, the desk plane the
/// gripper stays above (`normal`, `offset`), and the truth scene's name when it is scored.
struct Inputs {
    objects: Vec<(u32, PointCloud)>,
    background: PointCloud,
    support: Option<(Vec3, f32)>,
    truth_name: Option<String>,
}

/// Runs the subcommand.
pub fn run(args: Args) -> anyhow::Result<()> {
    let mut config: GraspConfig = args.config.as_deref().map(crate::read_json).transpose()?.unwrap_or_default();
    if let Some(s) = args.seeds_per_object {
        config.seeds_per_object = s;
    }
    config.validate()?;
    // Everything is checked before the prediction: the AP's K, the output folder, the truth scene
    // and whether the segment ids can be compared with it.
    if args.ap_top_k == 0 {
        bail!("invalid value for `--ap-top-k`: 0 (must be at least 1; graspnetAPI uses 50)");
    }
    pipeline::cloud::ply::check_output_folder(&args.out)?;
    let truth_scene = args.truth.as_deref().map(|t| scenes::load_scene(t, None)).transpose()?;
    let t_read = Instant::now();
    let inputs = match &args.sample {
        Some(spec) => sampled_inputs(&args, spec)?,
        None => cloud_inputs(&args, truth_scene.as_ref())?,
    };
    let read_s = t_read.elapsed().as_secs_f64();
    let refs: Vec<(u32, &PointCloud)> = inputs.objects.iter().map(|(id, c)| (*id, c)).collect();
    let mut scene = GraspScene::new(&refs, &inputs.background)?;
    if let Some((n, d)) = inputs.support {
        scene = scene.with_support(n, d)?;
    }
    let t0 = Instant::now();
    let prediction = predict(&scene, &config)?;
    let predict_s = t0.elapsed().as_secs_f64();
    io::write_prediction(&args.out, &prediction)?;
    print_prediction(&inputs, &prediction, predict_s);
    if let Some(truth) = &inputs.truth_name {
        let scene = match truth_scene {
            Some(scene) => scene,
            None => scenes::load_scene(truth, None)?,
        };
        let candidates: u64 = prediction.objects.iter().map(|o| o.candidates).sum();
        let t1 = Instant::now();
        let eval = grasp_eval::evaluate(&scene, &prediction.grasps, &config.gripper, args.ap_top_k)?;
        let eval_s = t1.elapsed().as_secs_f64();
        print_evaluation(&eval, eval_s);
        let report = grasp_eval::GraspEvalFile {
            format_version: grasp_eval::GraspEvalFile::FORMAT_VERSION,
            truth: truth.clone(),
            timings_s: grasp_eval::GraspTimings { read: read_s, predict: predict_s, evaluate: eval_s },
            candidates,
            threads: rayon::current_num_threads(),
            config,
            evaluation: eval,
        };
        report.write_to(&args.out)?;
    }
    println!("wrote {}", args.out.join("grasps.npy").display());
    Ok(())
}

/// `--sample`: clouds sampled from the true meshes, written into the output folder; the desk
/// plane is z = 0, and the scene is the truth.
fn sampled_inputs(args: &Args, spec: &str) -> anyhow::Result<Inputs> {
    let scene = scenes::load_scene(spec, None)?;
    let (objects, desk) = sample_truth(&scene, args.points_per_object, args.seed);
    let mut all = desk.clone();
    for (id, c) in &objects {
        all.extend(c);
        write_ply(&args.out.join(format!("objects/object_{id:02}.ply")), c, PlyEncoding::BinaryLittleEndian)?;
    }
    write_ply(&args.out.join("cloud.ply"), &all, PlyEncoding::BinaryLittleEndian)?;
    let truth_name = Some(args.truth.clone().unwrap_or_else(|| spec.to_string()));
    Ok(Inputs { objects, background: desk, support: Some((Vec3::Z, 0.0)), truth_name })
}

/// `--cloud` with `--segments` (the desk plane is the segmentation's) or `--objects`; the
/// background is every point of the cloud in no object.
fn cloud_inputs(args: &Args, truth_scene: Option<&ResolvedScene>) -> anyhow::Result<Inputs> {
    let Some(cloud_path) = &args.cloud else { bail!("give --cloud with --segments or --objects, or --sample") };
    let cloud = read_ply(cloud_path)?;
    let mut support = None;
    let objects = if let Some(dir) = &args.segments {
        let seg = SegmentationFile::read_from(dir)?;
        // Scored against a scene, segments take the instance ids of the objects they cover,
        // matched as the benchmark's `match` stage does (into `<out>/match/`).
        let (dir, seg) = match truth_scene {
            Some(scene) if seg.ids == SegmentIds::Discovery => {
                let matched = args.out.join("match");
                let surfaces = crate::join::reference_surfaces(scene);
                crate::join::match_segments(scene, &cloud, &surfaces, dir, &Default::default(), &matched)?;
                let seg = SegmentationFile::read_from(&matched)?;
                (matched, seg)
            }
            _ => (dir.clone(), seg),
        };
        let (objects, plane) = read_segments(&dir, &seg)?;
        support = Some(plane);
        objects
    } else if !args.objects.is_empty() {
        args.objects.iter().enumerate().map(|(i, p)| Ok((i as u32, read_ply(p)?))).collect::<anyhow::Result<Vec<_>>>()?
    } else {
        bail!("give --segments <dir> or --objects <ply …> with --cloud");
    };
    let taken: HashSet<[u32; 3]> = objects.iter().flat_map(|(_, c)| c.points.iter().map(|&p| key(p))).collect();
    let rest: Vec<Vec3> = cloud.points.iter().copied().filter(|&p| !taken.contains(&key(p))).collect();
    Ok(Inputs { objects, background: PointCloud::from_points(rest), support, truth_name: args.truth.clone() })
}

/// The prediction, with a progress bar over the seeds.
fn predict(scene: &GraspScene, config: &GraspConfig) -> anyhow::Result<pipeline::grasp::GraspPrediction> {
    let progress = std::sync::OnceLock::new();
    let prediction = predict_with_progress(
        scene,
        config,
        &|seeds| {
            progress.get_or_init(|| {
                crate::progress::Progress::new(
                    "grasp",
                    seeds as u64,
                    "seeds",
                    "{bar:40} {pos}/{len} seeds  {elapsed} (eta {eta})",
                )
            });
        },
        &|| {
            if let Some(p) = progress.get() {
                p.inc(1);
            }
        },
    )?;
    if let Some(p) = progress.get() {
        p.finish();
    }
    Ok(prediction)
}

/// Prints the counts and timings of a prediction, and per object its rejections and Table I
/// statistics.
fn print_prediction(inputs: &Inputs, prediction: &pipeline::grasp::GraspPrediction, predict_s: f64) {
    let candidates: u64 = prediction.objects.iter().map(|o| o.candidates).sum();
    println!(
        "{} objects, {} background points: {} candidates in {:.3} s ({:.0} candidates/s, {} threads), {} grasps kept",
        inputs.objects.len(),
        inputs.background.len(),
        candidates,
        predict_s,
        candidates as f64 / predict_s.max(1e-9),
        rayon::current_num_threads(),
        prediction.grasps.len()
    );
    for o in &prediction.objects {
        let scores: Vec<f32> = prediction.grasps.iter().filter(|g| g.object_id == o.object_id).map(|g| g.score).collect();
        let t = grasp_eval::table_stats(&scores);
        let r = &o.rejected;
        println!(
            "object {:>3}: {:>5} pts {:>3} seeds {:>7} cand, rejected wide {} coll {} empty {} contact {} fc {}, approach {}; feasible {}, kept {:>3}; max {} top5 {} top10 {} var5 {} var10 {}{}",
            o.object_id,
            o.points,
            o.seeds,
            o.candidates,
            r.too_wide,
            r.collision,
            r.empty,
            r.no_contact,
            r.no_force_closure,
            r.approach_collision,
            o.feasible,
            o.kept,
            fmt(t.max),
            fmt(t.top5_mean),
            fmt(t.top10_mean),
            fmt(t.top5_var),
            fmt(t.top10_var),
            o.reason.as_ref().map(|s| format!(" ({s})")).unwrap_or_default()
        );
    }
    if let Some(reason) = &prediction.reason {
        println!("no grasps: {reason}");
    }
}

/// Prints the evaluation against the truth per object and for the scene.
fn print_evaluation(eval: &grasp_eval::GraspEval, eval_s: f64) {
    for o in &eval.objects {
        println!(
            "truth {:>3} {:<16} grasps {:>3}: collision {} empty {} wrong object {} contacts {}; AP {:.3} (AP0.4 {:.3}, AP0.8 {:.3})",
            o.object_id,
            o.name,
            o.table.count,
            o.collision,
            o.empty,
            o.wrong_object,
            o.with_contacts,
            o.ap.ap,
            o.ap.ap_mu[1],
            o.ap.ap_mu[3]
        );
    }
    println!("scene AP@{} {:.3}; truth evaluation {:.3} s", eval.scene_ap.top_k, eval.scene_ap.ap, eval_s);
}

fn fmt(v: Option<f64>) -> String {
    v.map(|v| format!("{v:.4}")).unwrap_or_else(|| "-".into())
}

/// Every option at its command-line default, the output empty (the stage sets it).
impl Default for Args {
    fn default() -> Self {
        Args {
            cloud: None,
            segments: None,
            objects: Vec::new(),
            sample: None,
            points_per_object: 3000,
            seed: 0,
            truth: None,
            config: None,
            seeds_per_object: None,
            ap_top_k: grasp_eval::AP_TOP_K,
            out: PathBuf::new(),
        }
    }
}

impl crate::argv::ToArgv for Args {
    fn to_argv(&self) -> Vec<String> {
        let Args { cloud, segments, objects, sample, points_per_object, seed, truth, config, seeds_per_object, ap_top_k, out } =
            self;
        crate::argv::Argv::new(&["grasp"])
            .some_path("--cloud", cloud.as_deref())
            .some_path("--segments", segments.as_deref())
            .paths("--objects", objects)
            .some("--sample", sample.as_ref())
            .value("--points-per-object", points_per_object)
            .value("--seed", seed)
            .some("--truth", truth.as_ref())
            .some_path("--config", config.as_deref())
            .some("--seeds-per-object", *seeds_per_object)
            .value("--ap-top-k", ap_top_k)
            .path("--out", out)
            .done()
    }
}
