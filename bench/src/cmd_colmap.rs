//! `glassgrasp colmap`: the COLMAP baseline on a capture with known poses (a `transforms.json`).
//!
//! Runs the real `colmap` (CPU feature extraction and matching, triangulation with our poses;
//! dense stereo and fusion where COLMAP has CUDA) through [`pipeline::colmap::run`], keeps
//! COLMAP's logs in `<out>/logs/`, and writes the cloud as `<out>/points.ply` (world frame, m;
//! the dense cloud when dense stereo ran, else the sparse one; the sparse one is always also in
//! `<out>/sparse.ply`) and a summary `<out>/colmap.json`.
//!
//! With `--truth <render dir>` (the folder holding `scene.json`), the cloud is also compared with
//! the true surfaces: per object, completeness at 2 and 5 mm (share of the object's true surface
//! within that distance of a COLMAP point) and accuracy (share of the points near the object, i.e.
//! whose nearest object surface is within 2 cm and which are not on the desk top, that lie within
//! that distance of its surface); and how many points lie within 5 mm of glass, of opaque objects,
//! of the desk top, or of none.
use anyhow::Context;
use glam::Vec3;
use pipeline::cloud::{NeighbourIndex, PlyEncoding, write_ply};
use pipeline::colmap::{self, ColmapOptions, DenseMode, Progress};
use scenes::ResolvedScene;
use serde::Serialize;
use std::path::{Path, PathBuf};

/// The distance the placement counts use, m.
const FIVE_MM: f32 = 0.005;
/// Distance thresholds (m) of the per-object accuracy and completeness.
const THRESHOLDS_M: [f32; 2] = [0.002, 0.005];
/// True-surface samples per square metre (one per 1.5 mm × 1.5 mm), as the other methods' figures use.
const SURFACE_DENSITY: f64 = 1.0 / (0.0015 * 0.0015);

/// The entry of a per-threshold list at `t` metres, if the metrics report that threshold.
fn at<T: Copy>(list: &[T], t: f32) -> Option<T> {
    THRESHOLDS_M.iter().position(|&x| x == t).and_then(|i| list.get(i).copied())
}

/// Arguments of `glassgrasp colmap`.
#[derive(clap::Args, Debug, Clone, PartialEq)]
pub struct Args {
    /// The capture: a `transforms.json` whose `file_path`s point at the images.
    #[arg(long)]
    pub data: PathBuf,
    /// Output folder (database, models, logs, points.ply, colmap.json).
    #[arg(long)]
    pub out: PathBuf,
    /// The `colmap` program.
    #[arg(long, default_value = "colmap")]
    pub colmap: PathBuf,
    /// Threads for COLMAP's CPU steps.
    #[arg(long, default_value_t = 2)]
    pub threads: usize,
    /// Longest image side COLMAP extracts features at, px.
    #[arg(long, default_value_t = 3200)]
    pub max_image_size: u32,
    /// SIFT features per image.
    #[arg(long, default_value_t = 8192)]
    pub max_features: u32,
    /// Never run dense stereo, even where COLMAP has CUDA.
    #[arg(long)]
    pub no_dense: bool,
    /// Render folder with `scene.json` (and `meshes/`): compare the cloud with the true surfaces.
    #[arg(long)]
    pub truth: Option<PathBuf>,
}

/// One COLMAP step in the summary.
#[derive(Serialize)]
struct StepSummary {
    step: String,
    seconds: f64,
    log: PathBuf,
}

/// Reconstruction figures of one object against COLMAP's cloud.
#[derive(Serialize)]
struct ObjectSummary {
    name: String,
    kind: String,
    glass: bool,
    /// Points whose nearest object surface is this one's, within 2 cm, off the desk top.
    points_near: usize,
    /// Thresholds, mm.
    thresholds_mm: Vec<f64>,
    /// Share of `points_near` within each threshold of the object's surface.
    accuracy: Vec<Option<f64>>,
    /// Share of the object's true surface within each threshold of a COLMAP point.
    completeness: Vec<f64>,
}

/// Where the cloud's points lie, within 5 mm.
#[derive(Serialize, Default)]
struct Placement {
    glass: usize,
    opaque: usize,
    desk: usize,
    none: usize,
}

#[derive(Serialize)]
struct Evaluation {
    scene: PathBuf,
    within_5mm: Placement,
    objects: Vec<ObjectSummary>,
}

#[derive(Serialize)]
struct Summary<'a> {
    colmap_version: &'a str,
    colmap_cuda: bool,
    data: &'a Path,
    images: usize,
    keypoints: usize,
    verified_pairs: usize,
    inlier_matches: usize,
    sparse_points: usize,
    mean_track_length: f64,
    mean_reprojection_error_px: f64,
    dense_points: Option<usize>,
    dense_skipped: Option<&'a str>,
    cloud: &'a str,
    seconds: f64,
    steps: Vec<StepSummary>,
    evaluation: Option<Evaluation>,
}

/// Runs the subcommand.
pub fn run(args: Args) -> anyhow::Result<()> {
    let options = ColmapOptions {
        program: args.colmap.clone(),
        num_threads: args.threads,
        max_image_size: args.max_image_size,
        max_num_features: args.max_features,
        seed: 0,
        dense: if args.no_dense { DenseMode::Off } else { DenseMode::Auto },
    };
    // Load the truth first so that a wrong path fails before COLMAP runs for minutes.
    let truth = match &args.truth {
        Some(dir) => {
            let path = if dir.extension().is_some_and(|e| e == "json") { dir.clone() } else { dir.join("scene.json") };
            Some((ResolvedScene::load(&path).with_context(|| format!("loading the truth {}", path.display()))?, path))
        }
        None => None,
    };
    let mut progress = |p: Progress| match p {
        Progress::Start { index, total, step } => eprintln!("[{index}/{total}] colmap {step} …"),
        Progress::Done { step, seconds } => eprintln!("      {step} done in {seconds:.1} s"),
        Progress::Note(note) => eprintln!("      {note}"),
    };
    let result = colmap::run(&args.data, &args.out, &options, &mut progress)?;

    write_ply(&args.out.join("sparse.ply"), &result.sparse_cloud, PlyEncoding::BinaryLittleEndian)?;
    let cloud = result.cloud();
    write_ply(&args.out.join("points.ply"), cloud, PlyEncoding::BinaryLittleEndian)?;
    let n = result.sparse_points.len().max(1) as f64;
    let evaluation = match &truth {
        Some((scene, path)) => Some(evaluate(scene, path, &cloud.points)?),
        None => None,
    };
    let summary = Summary {
        colmap_version: &result.info.version,
        colmap_cuda: result.info.cuda,
        data: &args.data,
        images: result.images,
        keypoints: result.database.keypoints,
        verified_pairs: result.database.verified_pairs,
        inlier_matches: result.database.inlier_matches,
        sparse_points: result.sparse_points.len(),
        mean_track_length: result.sparse_points.iter().map(|p| p.track_length as f64).sum::<f64>() / n,
        mean_reprojection_error_px: result.sparse_points.iter().map(|p| p.error).sum::<f64>() / n,
        dense_points: result.dense_cloud.as_ref().map(|c| c.len()),
        dense_skipped: result.dense_skipped.as_deref(),
        cloud: if result.dense_cloud.is_some() { "dense" } else { "sparse" },
        seconds: result.seconds(),
        steps: result
            .steps
            .iter()
            .map(|s| StepSummary { step: s.step.clone(), seconds: s.seconds, log: s.log.clone() })
            .collect(),
        evaluation,
    };
    let json = serde_json::to_string_pretty(&summary)?;
    scenes::mesh::write_atomic(&args.out.join("colmap.json"), json.as_bytes())?;
    print_summary(&summary);
    println!("wrote {} (logs in {})", args.out.join("points.ply").display(), args.out.join("logs").display());
    Ok(())
}

/// Prints a run's counts, timing and evaluation.
fn print_summary(summary: &Summary) {
    println!(
        "COLMAP {}: {} images, {} keypoints, {} verified pairs; {} sparse points (mean track {:.2}, error {:.2} px){} in {:.1} s",
        summary.colmap_version,
        summary.images,
        summary.keypoints,
        summary.verified_pairs,
        summary.sparse_points,
        summary.mean_track_length,
        summary.mean_reprojection_error_px,
        summary.dense_points.map_or(String::new(), |d| format!(", {d} dense points")),
        summary.seconds
    );
    if let Some(why) = summary.dense_skipped {
        println!("dense stereo not run: {why}");
    }
    if let Some(ev) = &summary.evaluation {
        let w = &ev.within_5mm;
        println!("points within 5 mm of: glass {}, opaque objects {}, desk {}, none {}", w.glass, w.opaque, w.desk, w.none);
        for o in &ev.objects {
            let pct = |v: Option<f64>| v.map_or("   -".to_string(), |v| format!("{:5.1}", 100.0 * v));
            println!(
                "  {:<18} {:<8} {:<6} near {:>5}  accuracy@5mm {} %  completeness@5mm {} %  @2mm {} %",
                o.name,
                o.kind,
                if o.glass { "glass" } else { "opaque" },
                o.points_near,
                pct(at(&o.accuracy, 0.005).flatten()),
                pct(at(&o.completeness, 0.005)),
                pct(at(&o.completeness, 0.002))
            );
        }
    }
}

/// Compares the points (world, m) with the scene's true surfaces (see the module docs).
fn evaluate(scene: &ResolvedScene, path: &Path, points: &[Vec3]) -> anyhow::Result<Evaluation> {
    let surfaces: Vec<Vec<Vec3>> = scene
        .objects
        .iter()
        .map(|o| {
            let mesh = o.world_mesh();
            let n = (mesh.area() * SURFACE_DENSITY).ceil() as usize;
            mesh.sample_surface(n, scenes::rng::hash(scene.seed, &[o.id as u64])).into_iter().map(|(p, _)| p).collect()
        })
        .collect();
    // Owner of each truth sample, for labelling points by their nearest object surface.
    let all: Vec<Vec3> = surfaces.iter().flatten().copied().collect();
    let owner: Vec<usize> = surfaces.iter().enumerate().flat_map(|(i, s)| std::iter::repeat_n(i, s.len())).collect();
    let all_index = if all.is_empty() { None } else { Some(NeighbourIndex::build(&all)?) };
    let label_points = |points: &[Vec3], max: f32| -> Vec<Option<usize>> {
        points
            .iter()
            .map(|&p| all_index.as_ref()?.knn(p, 1).first().filter(|n| n.distance <= max).map(|n| owner[n.index]))
            .collect()
    };
    let half = glam::Vec2::new(scene.desk.size[0], scene.desk.size[1]) * 0.5;
    let on_desk = |p: &Vec3| p.z.abs() <= 0.005 && p.x.abs() <= half.x + 0.005 && p.y.abs() <= half.y + 0.005;
    let within5 = label_points(points, FIVE_MM);
    let near = label_points(points, 0.02);
    let mut placement = Placement::default();
    for (p, label) in points.iter().zip(&within5) {
        match label {
            Some(i) if scene.objects[*i].is_transparent() => placement.glass += 1,
            Some(_) => placement.opaque += 1,
            None if on_desk(p) => placement.desk += 1,
            None => placement.none += 1,
        }
    }
    let index = if points.is_empty() { None } else { Some(NeighbourIndex::build(points)?) };
    let mut objects = Vec::new();
    for (i, o) in scene.objects.iter().enumerate() {
        let truth = &surfaces[i];
        let truth_index = if truth.is_empty() { None } else { Some(NeighbourIndex::build(truth)?) };
        let near_points: Vec<Vec3> =
            points.iter().zip(&near).filter(|(p, l)| **l == Some(i) && !on_desk(p)).map(|(p, _)| *p).collect();
        let accuracy = THRESHOLDS_M
            .iter()
            .map(|&t| {
                let ix = truth_index.as_ref()?;
                (!near_points.is_empty()).then(|| {
                    near_points.iter().filter(|p| ix.knn(**p, 1).first().is_some_and(|nb| nb.distance <= t)).count() as f64
                        / near_points.len() as f64
                })
            })
            .collect();
        let completeness = THRESHOLDS_M
            .iter()
            .map(|&t| match &index {
                Some(ix) if !truth.is_empty() => {
                    truth.iter().filter(|p| ix.knn(**p, 1).first().is_some_and(|nb| nb.distance <= t)).count() as f64
                        / truth.len() as f64
                }
                _ => 0.0,
            })
            .collect();
        objects.push(ObjectSummary {
            name: o.name.clone(),
            kind: o.shape.kind().to_string(),
            glass: o.is_transparent(),
            points_near: near_points.len(),
            thresholds_mm: THRESHOLDS_M.iter().map(|t| *t as f64 * 1e3).collect(),
            accuracy,
            completeness,
        });
    }
    Ok(Evaluation { scene: path.to_path_buf(), within_5mm: placement, objects })
}

/// Every option at its command-line default, the data and output empty (the stage sets them).
impl Default for Args {
    fn default() -> Self {
        Args {
            data: PathBuf::new(),
            out: PathBuf::new(),
            colmap: "colmap".into(),
            threads: 2,
            max_image_size: 3200,
            max_features: 8192,
            no_dense: false,
            truth: None,
        }
    }
}

impl crate::argv::ToArgv for Args {
    fn to_argv(&self) -> Vec<String> {
        let Args { data, out, colmap, threads, max_image_size, max_features, no_dense, truth } = self;
        crate::argv::Argv::new(&["colmap"])
            .path("--data", data)
            .path("--out", out)
            .path("--colmap", colmap)
            .value("--threads", threads)
            .value("--max-image-size", max_image_size)
            .value("--max-features", max_features)
            .flag("--no-dense", *no_dense)
            .some_path("--truth", truth.as_deref())
            .done()
    }
}
