//! Running the `colmap` program end to end on a `transforms.json` capture with known poses.
//!
//! Steps (each one `colmap` subcommand, its whole output kept in `<out>/logs/<step>.log`):
//! 1. `feature_extractor` (SIFT on the CPU) into a fresh `<out>/database.db`, with our `PINHOLE`
//!    intrinsics;
//! 2. our cameras are written as a COLMAP model (`<out>/known_poses/`) using the image ids COLMAP
//!    assigned in the database (read back with SQLite, see [`super::database`]);
//! 3. `exhaustive_matcher` (CPU) with geometric verification;
//! 4. `point_triangulator` over the known-pose model: triangulation and a bundle adjustment of the
//!    points only (poses and intrinsics fixed), into `<out>/sparse/` (binary model);
//! 5. only where the `colmap` build has CUDA (it prints "with CUDA"): `image_undistorter`,
//!    `patch_match_stereo` and `stereo_fusion` into `<out>/dense/fused.ply`.
//!
//! The comparison is thus about reconstruction, not pose estimation: every cloud is in our world
//! frame (metres) because the model's poses are ours.
mod capture;
mod options;
mod program;

pub use options::{ColmapOptions, ColmapRun, DenseMode, Progress, StepReport};
pub use program::{ColmapInfo, INSTALL_HINT, present_for_test, probe};

use super::database::{self, DatabaseStats};
use super::model::{ColmapModel, points_to_cloud, read_points3d, srgb_to_linear, write_atomic};
use crate::cloud::PointCloud;
use crate::error::{PipelineError, Result};
use capture::{Capture, check_database_cameras};
use glam::Vec3;
use program::{Runner, read_tail, remove_if_present, triangulated_nothing};
use std::ffi::OsString;
use std::path::{Path, PathBuf};

/// Runs COLMAP on the views of `transforms_json` with their known poses, writing everything into
/// `out` (see the module docs for the layout). Earlier outputs of ours in `out` (database, models,
/// dense folder) are removed first, so nothing stale is reused.
pub fn run(transforms_json: &Path, out: &Path, options: &ColmapOptions, progress: &mut dyn FnMut(Progress)) -> Result<ColmapRun> {
    let info = probe(&options.program)?;
    progress(Progress::Note(format!(
        "COLMAP {} ({}), {} thread(s)",
        info.version,
        if info.cuda { "with CUDA" } else { "without CUDA" },
        options.num_threads
    )));
    let capture = Capture::load(transforms_json)?;
    let mut dense_skipped = match (options.dense, info.cuda) {
        (DenseMode::Off, _) => Some("dense stereo was turned off".to_string()),
        (DenseMode::Auto, false) => {
            Some("this COLMAP build has no CUDA, and patch_match_stereo needs it: sparse triangulation only".to_string())
        }
        (DenseMode::Auto, true) => None,
    };
    let total = if dense_skipped.is_none() { 6 } else { 3 };

    let (logs, db, list) = prepare_out(out, &capture)?;
    let mut runner = Runner { program: &options.program, logs: &logs, steps: Vec::new(), total, progress };
    let threads = options.num_threads.max(1).to_string();

    // 1. Features; 2. our model with the ids COLMAP assigned; 3. matching; 4. triangulation.
    let extract_log = extract_features(&mut runner, options, &capture, &db, &list, &threads)?;
    let model = write_known_poses(options, &capture, &db, out, &extract_log)?;
    let stats = match_features(&mut runner, options, &db, &threads)?;
    let sparse_dir = triangulate(&mut runner, options, &capture, &db, out, &model, &threads)?;
    let sparse_points = read_points3d(&sparse_dir)?;
    let sparse_cloud = points_to_cloud(&sparse_points);
    (runner.progress)(Progress::Note(format!("{} points triangulated", sparse_points.len())));

    // 5. Dense stereo where CUDA is there.
    if dense_skipped.is_none() && sparse_points.is_empty() {
        dense_skipped = Some("no sparse points to undistort and match densely".into());
    }
    let dense_cloud = if dense_skipped.is_none() {
        Some(dense_stereo(&mut runner, options, &capture, &sparse_dir, out, &threads)?)
    } else {
        if let Some(why) = &dense_skipped {
            (runner.progress)(Progress::Note(format!("dense stereo skipped: {why}")));
        }
        None
    };

    Ok(ColmapRun {
        info,
        images: capture.cameras.len(),
        database: stats,
        sparse_points,
        sparse_cloud,
        dense_cloud,
        dense_skipped,
        steps: runner.steps,
        out: out.to_path_buf(),
    })
}

/// Creates `out` and its log folder, removes our stale outputs and writes the image list; returns
/// the log folder, the database path and the image list path.
fn prepare_out(out: &Path, capture: &Capture) -> Result<(PathBuf, PathBuf, PathBuf)> {
    std::fs::create_dir_all(out).map_err(|e| PipelineError::io(out, e))?;
    let logs = out.join("logs");
    std::fs::create_dir_all(&logs).map_err(|e| PipelineError::io(&logs, e))?;
    let db = out.join("database.db");
    for stale in ["database.db", "database.db-wal", "database.db-shm", "database.db-journal"] {
        remove_if_present(&out.join(stale))?;
    }
    for stale in ["known_poses", "sparse", "sparse.partial", "dense"] {
        remove_if_present(&out.join(stale))?;
    }
    let list = out.join("image_list.txt");
    let list_text: String = capture.names.iter().map(|n| format!("{n}\n")).collect();
    write_atomic(&list, list_text.as_bytes())?;
    Ok((logs, db, list))
}

/// Step 1, `feature_extractor`: one shared camera when all intrinsics agree, else one per image
/// (fixed in step 2); returns its log.
fn extract_features(
    runner: &mut Runner<'_>,
    options: &ColmapOptions,
    capture: &Capture,
    db: &Path,
    list: &Path,
    threads: &str,
) -> Result<PathBuf> {
    let first = &capture.cameras[0];
    let shared_intrinsics = capture.cameras.iter().all(|c| {
        (c.width, c.height, c.fx, c.fy, c.cx, c.cy) == (first.width, first.height, first.fx, first.fy, first.cx, first.cy)
    });
    let params = format!("{},{},{},{}", first.fx as f64, first.fy as f64, first.cx as f64, first.cy as f64);
    let mut args: Vec<OsString> = vec![
        "--database_path".into(),
        db.into(),
        "--image_path".into(),
        capture.image_dir.clone().into(),
        "--image_list_path".into(),
        list.into(),
        "--ImageReader.camera_model".into(),
        "PINHOLE".into(),
        "--ImageReader.camera_params".into(),
        params.into(),
        "--SiftExtraction.use_gpu".into(),
        "0".into(),
        "--SiftExtraction.num_threads".into(),
        threads.into(),
        "--SiftExtraction.max_image_size".into(),
        options.max_image_size.to_string().into(),
        "--SiftExtraction.max_num_features".into(),
        options.max_num_features.to_string().into(),
    ];
    args.extend(if shared_intrinsics {
        ["--ImageReader.single_camera".into(), "1".into()]
    } else {
        ["--ImageReader.single_camera_per_image".into(), "1".into()]
    });
    runner.step("feature_extractor", &args, options.seed)
}

/// Step 2: our cameras as a COLMAP model with the image ids COLMAP assigned, written to
/// `<out>/known_poses/`, and our intrinsics into the database.
fn write_known_poses(
    options: &ColmapOptions,
    capture: &Capture,
    db: &Path,
    out: &Path,
    extract_log: &Path,
) -> Result<ColmapModel> {
    let ids = database::read_images(db)?;
    let ordered = capture.ids_in_order(&ids).map_err(|missing| PipelineError::ToolFailed {
        program: options.program.display().to_string(),
        step: "feature_extractor".into(),
        status: format!("it exited cleanly but did not register {missing} in {}", db.display()),
        log: extract_log.to_path_buf(),
        tail: read_tail(extract_log, 20),
    })?;
    let model = ColmapModel::from_cameras(&capture.cameras, &ordered)?;
    for camera in &model.cameras {
        database::set_pinhole_camera(db, camera)?;
    }
    check_database_cameras(db, &model.cameras)?;
    model.write_text(&out.join("known_poses"))?;
    Ok(model)
}

/// Step 3, `exhaustive_matcher` with geometric verification; returns the database's counts.
fn match_features(runner: &mut Runner<'_>, options: &ColmapOptions, db: &Path, threads: &str) -> Result<DatabaseStats> {
    let args: Vec<OsString> = vec![
        "--database_path".into(),
        db.into(),
        "--SiftMatching.use_gpu".into(),
        "0".into(),
        "--SiftMatching.num_threads".into(),
        threads.into(),
    ];
    runner.step("exhaustive_matcher", &args, options.seed)?;
    let stats = database::stats(db)?;
    (runner.progress)(Progress::Note(format!(
        "{} keypoints in {} images; {} verified pairs with {} inlier matches",
        stats.keypoints, stats.images, stats.verified_pairs, stats.inlier_matches
    )));
    Ok(stats)
}

/// Step 4, `point_triangulator` with the known poses, into a partial folder renamed to
/// `<out>/sparse/` when complete; returns that folder.
fn triangulate(
    runner: &mut Runner<'_>,
    options: &ColmapOptions,
    capture: &Capture,
    db: &Path,
    out: &Path,
    model: &ColmapModel,
    threads: &str,
) -> Result<PathBuf> {
    let partial = out.join("sparse.partial");
    std::fs::create_dir_all(&partial).map_err(|e| PipelineError::io(&partial, e))?;
    let args: Vec<OsString> = vec![
        "--database_path".into(),
        db.into(),
        "--image_path".into(),
        capture.image_dir.clone().into(),
        "--input_path".into(),
        out.join("known_poses").into(),
        "--output_path".into(),
        partial.clone().into(),
        "--Mapper.num_threads".into(),
        threads.into(),
        "--Mapper.ba_refine_focal_length".into(),
        "0".into(),
        "--Mapper.ba_refine_principal_point".into(),
        "0".into(),
        "--Mapper.ba_refine_extra_params".into(),
        "0".into(),
    ];
    let tri_log = match runner.step("point_triangulator", &args, options.seed) {
        Ok(log) => log,
        // COLMAP 3.8 aborts in its final bundle adjustment when it triangulated nothing (no
        // residuals): that is an empty reconstruction, not a broken run. Keep our model, no points.
        Err(PipelineError::ToolFailed { log, .. }) if triangulated_nothing(&log) => {
            (runner.progress)(Progress::Note("point_triangulator found no point to triangulate (COLMAP aborts then)".into()));
            model.write_text(&partial)?;
            log
        }
        Err(e) => return Err(e),
    };
    if !partial.join("points3D.bin").is_file() && !partial.join("points3D.txt").is_file() {
        return Err(PipelineError::ToolFailed {
            program: options.program.display().to_string(),
            step: "point_triangulator".into(),
            status: format!("it exited cleanly but wrote no points3D file in {}", partial.display()),
            log: tri_log.clone(),
            tail: read_tail(&tri_log, 20),
        });
    }
    let sparse_dir = out.join("sparse");
    std::fs::rename(&partial, &sparse_dir).map_err(|e| PipelineError::io(&sparse_dir, e))?;
    Ok(sparse_dir)
}

/// Step 5, `image_undistorter`, `patch_match_stereo` and `stereo_fusion` into
/// `<out>/dense/fused.ply`; returns the fused cloud in linear RGB.
fn dense_stereo(
    runner: &mut Runner<'_>,
    options: &ColmapOptions,
    capture: &Capture,
    sparse_dir: &Path,
    out: &Path,
    threads: &str,
) -> Result<PointCloud> {
    let dense = out.join("dense");
    let args: Vec<OsString> = vec![
        "--image_path".into(),
        capture.image_dir.clone().into(),
        "--input_path".into(),
        sparse_dir.into(),
        "--output_path".into(),
        dense.clone().into(),
        "--output_type".into(),
        "COLMAP".into(),
    ];
    runner.step("image_undistorter", &args, options.seed)?;
    let args: Vec<OsString> = vec![
        "--workspace_path".into(),
        dense.clone().into(),
        "--workspace_format".into(),
        "COLMAP".into(),
        "--PatchMatchStereo.geom_consistency".into(),
        "true".into(),
    ];
    runner.step("patch_match_stereo", &args, options.seed)?;
    let fused = dense.join("fused.ply");
    let args: Vec<OsString> = vec![
        "--workspace_path".into(),
        dense.clone().into(),
        "--workspace_format".into(),
        "COLMAP".into(),
        "--input_type".into(),
        "geometric".into(),
        "--output_path".into(),
        fused.clone().into(),
        "--StereoFusion.num_threads".into(),
        threads.into(),
    ];
    runner.step("stereo_fusion", &args, options.seed)?;
    // COLMAP writes 8-bit sRGB colours; our clouds hold linear RGB.
    let mut cloud = crate::cloud::read_ply(&fused)?;
    for c in &mut cloud.colors {
        *c = Vec3::new(srgb_to_linear(c.x), srgb_to_linear(c.y), srgb_to_linear(c.z));
    }
    (runner.progress)(Progress::Note(format!("{} points after dense fusion", cloud.len())));
    Ok(cloud)
}
