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
use super::database::{self, DatabaseStats};
use super::model::{
    ColmapCamera, ColmapModel, ColmapPoint, ImageIds, points_to_cloud, read_points3d, srgb_to_linear, write_atomic,
};
use crate::cloud::PointCloud;
use crate::error::{PipelineError, Result};
use glam::Vec3;
use scenes::Camera;
use scenes::frame::TransformsJson;
use std::ffi::OsString;
use std::fs::File;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Instant;

/// How to install COLMAP, for error messages.
pub const INSTALL_HINT: &str =
    "install COLMAP with `apt-get install colmap` (Debian/Ubuntu, or run scripts/install-colmap.sh), or give the program's path";

/// Whether to run COLMAP's dense stereo after triangulation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum DenseMode {
    /// Run it when the `colmap` build has CUDA (patch-match stereo exists only there).
    #[default]
    Auto,
    /// Never run it.
    Off,
}

/// Options of a COLMAP run.
#[derive(Debug, Clone, PartialEq)]
pub struct ColmapOptions {
    /// The `colmap` program (name on `PATH` or a path). Default `colmap`.
    pub program: PathBuf,
    /// Threads for extraction, matching and triangulation. Default 2.
    pub num_threads: usize,
    /// Images are downscaled so that their longer side is at most this, px. Default 3200 (COLMAP's).
    pub max_image_size: u32,
    /// SIFT features kept per image. Default 8192 (COLMAP's).
    pub max_num_features: u32,
    /// Seed of COLMAP's random number generator (RANSAC). Default 0.
    pub seed: u64,
    /// Dense stereo. Default [`DenseMode::Auto`].
    pub dense: DenseMode,
}

impl Default for ColmapOptions {
    fn default() -> Self {
        ColmapOptions {
            program: "colmap".into(),
            num_threads: 2,
            max_image_size: 3200,
            max_num_features: 8192,
            seed: 0,
            dense: DenseMode::Auto,
        }
    }
}

/// What the installed `colmap` is.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ColmapInfo {
    /// The version it prints, e.g. `3.8`.
    pub version: String,
    /// Whether it was built with CUDA (needed for `patch_match_stereo`).
    pub cuda: bool,
}

impl ColmapInfo {
    /// Parses the banner `colmap help` prints, e.g.
    /// `COLMAP 3.8 -- Structure-from-Motion and Multi-View Stereo\n (Commit … without CUDA)`.
    pub fn from_banner(banner: &str) -> Option<Self> {
        let line = banner.lines().find(|l| l.trim_start().starts_with("COLMAP "))?;
        let version = line.trim_start()["COLMAP ".len()..].split_whitespace().next()?.to_string();
        let cuda = banner.contains("with CUDA") && !banner.contains("without CUDA");
        Some(ColmapInfo { version, cuda })
    }
}

/// Runs `<program> help` and reads its version and whether it has CUDA. A program that cannot be
/// started is [`PipelineError::ToolMissing`] with [`INSTALL_HINT`].
pub fn probe(program: &Path) -> Result<ColmapInfo> {
    let output = Command::new(program).arg("help").stdin(Stdio::null()).output().map_err(|e| missing(program, &e))?;
    let text = format!("{}{}", String::from_utf8_lossy(&output.stdout), String::from_utf8_lossy(&output.stderr));
    ColmapInfo::from_banner(&text).ok_or_else(|| PipelineError::ToolFailed {
        program: program.display().to_string(),
        step: "help".into(),
        status: format!("{}, and its output has no `COLMAP <version>` banner", output.status),
        log: PathBuf::new(),
        tail: tail_lines(&text, 20),
    })
}

/// For tests that need COLMAP: whether `colmap` on PATH answers [`probe`]. Where it does not,
/// prints a `SKIPPED <test>` line and returns false, unless `GLASSGRASP_REQUIRE_COLMAP=1` (set by
/// `scripts/test.sh`, which installs COLMAP), where it panics: CI must not skip.
pub fn present_for_test(test: &str) -> bool {
    match probe(Path::new("colmap")) {
        Ok(_) => true,
        Err(e) if std::env::var("GLASSGRASP_REQUIRE_COLMAP").is_ok_and(|v| v == "1") => {
            panic!("{test}: GLASSGRASP_REQUIRE_COLMAP=1 but COLMAP is not usable: {e}")
        }
        Err(e) => {
            eprintln!("SKIPPED {test}: {e}");
            false
        }
    }
}

fn missing(program: &Path, e: &std::io::Error) -> PipelineError {
    PipelineError::ToolMissing { program: program.display().to_string(), reason: e.to_string(), install: INSTALL_HINT.into() }
}

/// Progress of a run, reported to the caller's callback.
#[derive(Debug, Clone, PartialEq)]
pub enum Progress {
    /// A step is starting: its number (1-based), the planned number of steps and its name.
    Start {
        /// 1-based step number.
        index: usize,
        /// Steps planned.
        total: usize,
        /// COLMAP subcommand or our own step.
        step: String,
    },
    /// A step finished after `seconds`.
    Done {
        /// The step.
        step: String,
        /// Wall time, s.
        seconds: f64,
    },
    /// Something worth telling (what was found, what is skipped and why).
    Note(String),
}

/// One step that ran.
#[derive(Debug, Clone, PartialEq)]
pub struct StepReport {
    /// COLMAP subcommand.
    pub step: String,
    /// Wall time, s.
    pub seconds: f64,
    /// Its log file (the full command line, then everything it printed).
    pub log: PathBuf,
}

/// The result of [`run`].
#[derive(Debug, Clone, PartialEq)]
pub struct ColmapRun {
    /// The `colmap` that ran.
    pub info: ColmapInfo,
    /// Images given to COLMAP.
    pub images: usize,
    /// Keypoints and matches found.
    pub database: DatabaseStats,
    /// The triangulated sparse points (world frame, m).
    pub sparse_points: Vec<ColmapPoint>,
    /// The same as a cloud: world frame, m; linear RGB colours.
    pub sparse_cloud: PointCloud,
    /// The fused dense cloud (world frame, m) when dense stereo ran.
    pub dense_cloud: Option<PointCloud>,
    /// Why dense stereo did not run, when it did not.
    pub dense_skipped: Option<String>,
    /// The COLMAP steps in the order they ran.
    pub steps: Vec<StepReport>,
    /// The output folder.
    pub out: PathBuf,
}

impl ColmapRun {
    /// The method's cloud: the dense one when it exists, else the sparse one (world frame, m).
    pub fn cloud(&self) -> &PointCloud {
        self.dense_cloud.as_ref().unwrap_or(&self.sparse_cloud)
    }
    /// Total wall time of the COLMAP steps, s.
    pub fn seconds(&self) -> f64 {
        self.steps.iter().map(|s| s.seconds).sum()
    }
}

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

    let mut runner = Runner { program: &options.program, logs: &logs, steps: Vec::new(), total, progress };
    let threads = options.num_threads.max(1).to_string();
    let first = &capture.cameras[0];
    let shared_intrinsics = capture.cameras.iter().all(|c| {
        (c.width, c.height, c.fx, c.fy, c.cx, c.cy) == (first.width, first.height, first.fx, first.fy, first.cx, first.cy)
    });
    let params = format!("{},{},{},{}", first.fx as f64, first.fy as f64, first.cx as f64, first.cy as f64);

    // 1. Features. One shared camera when all intrinsics agree, else one per image (fixed below).
    let mut args: Vec<OsString> = vec![
        "--database_path".into(),
        db.clone().into(),
        "--image_path".into(),
        capture.image_dir.clone().into(),
        "--image_list_path".into(),
        list.clone().into(),
        "--ImageReader.camera_model".into(),
        "PINHOLE".into(),
        "--ImageReader.camera_params".into(),
        params.into(),
        "--SiftExtraction.use_gpu".into(),
        "0".into(),
        "--SiftExtraction.num_threads".into(),
        threads.clone().into(),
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
    let extract_log = runner.step("feature_extractor", &args, options.seed)?;

    // 2. The ids COLMAP assigned → our model with those ids; our intrinsics into the database.
    let ids = database::read_images(&db)?;
    let ordered = capture.ids_in_order(&ids).map_err(|missing| PipelineError::ToolFailed {
        program: options.program.display().to_string(),
        step: "feature_extractor".into(),
        status: format!("it exited cleanly but did not register {missing} in {}", db.display()),
        log: extract_log.clone(),
        tail: read_tail(&extract_log, 20),
    })?;
    let model = ColmapModel::from_cameras(&capture.cameras, &ordered)?;
    for camera in &model.cameras {
        database::set_pinhole_camera(&db, camera)?;
    }
    check_database_cameras(&db, &model.cameras)?;
    model.write_text(&out.join("known_poses"))?;

    // 3. Matching.
    let args: Vec<OsString> = vec![
        "--database_path".into(),
        db.clone().into(),
        "--SiftMatching.use_gpu".into(),
        "0".into(),
        "--SiftMatching.num_threads".into(),
        threads.clone().into(),
    ];
    runner.step("exhaustive_matcher", &args, options.seed)?;
    let stats = database::stats(&db)?;
    (runner.progress)(Progress::Note(format!(
        "{} keypoints in {} images; {} verified pairs with {} inlier matches",
        stats.keypoints, stats.images, stats.verified_pairs, stats.inlier_matches
    )));

    // 4. Triangulation with the known poses, into a partial folder renamed when complete.
    let partial = out.join("sparse.partial");
    std::fs::create_dir_all(&partial).map_err(|e| PipelineError::io(&partial, e))?;
    let args: Vec<OsString> = vec![
        "--database_path".into(),
        db.clone().into(),
        "--image_path".into(),
        capture.image_dir.clone().into(),
        "--input_path".into(),
        out.join("known_poses").into(),
        "--output_path".into(),
        partial.clone().into(),
        "--Mapper.num_threads".into(),
        threads.clone().into(),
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
    let sparse_points = read_points3d(&sparse_dir)?;
    let sparse_cloud = points_to_cloud(&sparse_points);
    (runner.progress)(Progress::Note(format!("{} points triangulated", sparse_points.len())));

    // 5. Dense stereo where CUDA is there.
    if dense_skipped.is_none() && sparse_points.is_empty() {
        dense_skipped = Some("no sparse points to undistort and match densely".into());
    }
    let dense_cloud = if dense_skipped.is_none() {
        let dense = out.join("dense");
        let args: Vec<OsString> = vec![
            "--image_path".into(),
            capture.image_dir.clone().into(),
            "--input_path".into(),
            sparse_dir.clone().into(),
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
            threads.clone().into(),
        ];
        runner.step("stereo_fusion", &args, options.seed)?;
        // COLMAP writes 8-bit sRGB colours; our clouds hold linear RGB.
        let mut cloud = crate::cloud::read_ply(&fused)?;
        for c in &mut cloud.colors {
            *c = Vec3::new(srgb_to_linear(c.x), srgb_to_linear(c.y), srgb_to_linear(c.z));
        }
        (runner.progress)(Progress::Note(format!("{} points after dense fusion", cloud.len())));
        Some(cloud)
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

/// The views of a `transforms.json`: cameras and image names relative to its folder.
struct Capture {
    image_dir: PathBuf,
    cameras: Vec<Camera>,
    names: Vec<String>,
}

impl Capture {
    fn load(transforms_json: &Path) -> Result<Self> {
        let tj = TransformsJson::load(transforms_json)
            .map_err(|e| PipelineError::Parse { path: transforms_json.into(), message: e.to_string() })?;
        let image_dir = transforms_json.parent().map(Path::to_path_buf).unwrap_or_default();
        let image_dir = if image_dir.as_os_str().is_empty() { PathBuf::from(".") } else { image_dir };
        let mut names = Vec::new();
        for (i, frame) in tj.frames.iter().enumerate() {
            let name = frame.file_path.trim_start_matches("./").to_string();
            let bad = |why: &str| PipelineError::Parse {
                path: transforms_json.into(),
                message: format!("frames[{i}].file_path `{}`: {why}", frame.file_path),
            };
            if name.is_empty() || name.chars().any(char::is_whitespace) {
                return Err(bad("COLMAP image names must be non-empty and contain no spaces"));
            }
            if Path::new(&name).is_absolute()
                || Path::new(&name).components().any(|c| matches!(c, std::path::Component::ParentDir))
            {
                return Err(bad("must be a path inside the transforms.json folder"));
            }
            if !image_dir.join(&name).is_file() {
                return Err(bad(&format!("image not found at {}", image_dir.join(&name).display())));
            }
            if names.contains(&name) {
                return Err(bad("the same image appears twice"));
            }
            names.push(name);
        }
        Ok(Capture { image_dir, cameras: tj.cameras(), names })
    }

    /// The database ids of our images in our order; the error names the first image COLMAP lacks.
    fn ids_in_order(&self, ids: &[ImageIds]) -> std::result::Result<Vec<ImageIds>, String> {
        self.names.iter().map(|n| ids.iter().find(|i| &i.name == n).cloned().ok_or_else(|| format!("image `{n}`"))).collect()
    }
}

/// Checks that the database cameras now hold exactly our PINHOLE intrinsics.
fn check_database_cameras(db: &Path, cameras: &[ColmapCamera]) -> Result<()> {
    let rows = database::read_cameras(db)?;
    for c in cameras {
        let row = rows.iter().find(|r| r.camera_id == c.camera_id);
        let ok = row.is_some_and(|r| {
            r.model == super::model::PINHOLE_MODEL_ID && r.width == c.width && r.height == c.height && r.params == c.params()
        });
        if !ok {
            return Err(PipelineError::invalid(
                "COLMAP database camera",
                format!("{}: camera {} is {row:?} after setting it to {c:?}", db.display(), c.camera_id),
            ));
        }
    }
    Ok(())
}

struct Runner<'a> {
    program: &'a Path,
    logs: &'a Path,
    steps: Vec<StepReport>,
    total: usize,
    progress: &'a mut dyn FnMut(Progress),
}

impl Runner<'_> {
    /// Runs `colmap <step> <args>` with its stdout and stderr in `<logs>/<step>.log`; returns the log.
    fn step(&mut self, step: &str, args: &[OsString], seed: u64) -> Result<PathBuf> {
        (self.progress)(Progress::Start { index: self.steps.len() + 1, total: self.total, step: step.into() });
        let log = self.logs.join(format!("{step}.log"));
        let mut file = File::create(&log).map_err(|e| PipelineError::io(&log, e))?;
        let mut all: Vec<OsString> =
            vec![step.into(), "--log_to_stderr".into(), "1".into(), "--random_seed".into(), seed.to_string().into()];
        all.extend_from_slice(args);
        let line: Vec<String> = std::iter::once(self.program.display().to_string())
            .chain(all.iter().map(|a| a.to_string_lossy().into_owned()))
            .collect();
        writeln!(file, "$ {}\n", line.join(" ")).map_err(|e| PipelineError::io(&log, e))?;
        let stderr = file.try_clone().map_err(|e| PipelineError::io(&log, e))?;
        let started = Instant::now();
        let status = Command::new(self.program)
            .args(&all)
            .stdin(Stdio::null())
            .stdout(Stdio::from(file))
            .stderr(Stdio::from(stderr))
            .status()
            .map_err(|e| missing(self.program, &e))?;
        let seconds = started.elapsed().as_secs_f64();
        if !status.success() {
            return Err(PipelineError::ToolFailed {
                program: self.program.display().to_string(),
                step: step.into(),
                status: status.to_string(),
                log: log.clone(),
                tail: read_tail(&log, 20),
            });
        }
        (self.progress)(Progress::Done { step: step.into(), seconds });
        self.steps.push(StepReport { step: step.into(), seconds, log: log.clone() });
        Ok(log)
    }
}

/// True when a failed `point_triangulator` log shows COLMAP 3.8's abort in bundle adjustment after
/// triangulating no point at all.
fn triangulated_nothing(log: &Path) -> bool {
    let Ok(text) = std::fs::read_to_string(log) else { return false };
    let counts: Vec<&str> = text
        .lines()
        .filter_map(|l| l.trim().strip_prefix("=> Triangulated "))
        .filter_map(|r| r.split_whitespace().next())
        .collect();
    text.contains("Check failed: bundle_adjuster.Solve") && !counts.is_empty() && counts.iter().all(|c| *c == "0")
}

fn remove_if_present(path: &Path) -> Result<()> {
    let result = if path.is_dir() { std::fs::remove_dir_all(path) } else { std::fs::remove_file(path) };
    match result {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(PipelineError::io(path, e)),
        _ => Ok(()),
    }
}

fn read_tail(log: &Path, n: usize) -> String {
    match std::fs::read(log) {
        Ok(bytes) => tail_lines(&String::from_utf8_lossy(&bytes), n),
        Err(e) => format!("(log {} unreadable: {e})", log.display()),
    }
}

/// The last `n` non-empty lines of `text`.
fn tail_lines(text: &str, n: usize) -> String {
    let lines: Vec<&str> = text.lines().filter(|l| !l.trim().is_empty()).collect();
    lines[lines.len().saturating_sub(n)..].join("\n")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn banner_gives_version_and_cuda() {
        let cpu =
            "COLMAP 3.8 -- Structure-from-Motion and Multi-View Stereo\n              (Commit Unknown on Unknown without CUDA)\n";
        assert_eq!(ColmapInfo::from_banner(cpu), Some(ColmapInfo { version: "3.8".into(), cuda: false }));
        let gpu = "COLMAP 3.9.1 -- Structure-from-Motion and Multi-View Stereo\n(Commit 0d4a2f9 on 2024-01-01 with CUDA)";
        assert_eq!(ColmapInfo::from_banner(gpu), Some(ColmapInfo { version: "3.9.1".into(), cuda: true }));
        assert_eq!(ColmapInfo::from_banner("usage: something else"), None);
    }

    #[test]
    fn an_abort_after_triangulating_nothing_is_recognised() {
        let dir = std::env::temp_dir().join(format!("gg-colmap-trilog-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let log = dir.join("point_triangulator.log");
        // Lines as COLMAP 3.8 prints them when no match survives triangulation.
        let empty = "Triangulating image #1 (0)\n  => Image sees 0 / 0 points\n  => Triangulated 0 points\n\
                     Triangulating image #3 (2)\n  => Image sees 0 / 25 points\n  => Triangulated 0 points\n\
                     F20261213 12:31:12.352484   988 sfm.cc:473] Check failed: bundle_adjuster.Solve(&reconstruction)\n";
        std::fs::write(&log, empty).unwrap();
        assert!(triangulated_nothing(&log));
        std::fs::write(&log, empty.replace("=> Triangulated 0 points\nF", "=> Triangulated 12 points\nF")).unwrap();
        assert!(!triangulated_nothing(&log), "points were triangulated: a real failure");
        std::fs::write(&log, "  => Triangulated 0 points\nSegmentation fault\n").unwrap();
        assert!(!triangulated_nothing(&log), "another crash is a real failure");
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn tail_keeps_the_last_non_empty_lines() {
        assert_eq!(tail_lines("a\n\nb\nc\n\n", 2), "b\nc");
        assert_eq!(tail_lines("a\n", 5), "a");
    }
}
