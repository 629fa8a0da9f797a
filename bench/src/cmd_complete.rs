//! `glassgrasp complete`: shape completion of the objects found by `glassgrasp segment`.
//!
//! Reads `<segments>/segmentation.json` and its `objects/object_NN.ply`; for every object with a
//! pose of a class the prior covers (default: `key_region`, the mugs) fits the prior and writes
//! into `--out`: `objects/object_NN.ply` (the completed dense surface: points and outward
//! normals, the cloud's frame, m) and `completion.json` (per object: class, d_max, α, code,
//! residual, point counts, seconds, or why it was skipped). With `--cloud <scene.ply>` it also
//! writes `scene.ply`: the scene cloud with each completed object's partial points replaced by
//! its completed surface (the segment's point indices in the segmented cloud, which `--cloud`
//! must be; colours follow the scene).
use anyhow::{Context, bail};
use pipeline::PointCloud;
use pipeline::cloud::{PlyEncoding, read_ply, write_ply};
use pipeline::complete::{
    CompletedObject, CompletionConfig, CompletionEntry, CompletionFile, Observation, Prior, complete, substitute,
};
use pipeline::pose::ClassKind;
use pipeline::segmentation::{PoseEstimate, SegmentationFile};
use pipeline::stage_file::StageFile;
use scenes::Pose;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Arguments of `glassgrasp complete`.
#[derive(clap::Args, Debug, Clone, PartialEq)]
pub struct Args {
    /// Output folder of `glassgrasp segment` (segmentation.json, objects/).
    #[arg(long)]
    pub segments: PathBuf,
    /// Shape prior file (e.g. priors/mug.prior).
    #[arg(long)]
    pub prior: PathBuf,
    /// Output folder.
    #[arg(long)]
    pub out: PathBuf,
    /// The scene cloud the segments came from; when given, `scene.ply` is written with the
    /// completed objects substituted.
    #[arg(long)]
    pub cloud: Option<PathBuf>,
    /// Symmetry classes to complete (`key_region`, `revolute`, `prismatic`, `irregular`).
    #[arg(long, value_delimiter = ',', default_value = "key_region")]
    pub classes: Vec<ClassKind>,
    /// Adam iterations of the latent fit.
    #[arg(long, default_value_t = CompletionConfig::default().iterations)]
    pub iterations: usize,
}

/// Runs the subcommand.
pub fn run(args: Args) -> anyhow::Result<()> {
    if args.iterations == 0 {
        bail!("invalid value for `--iterations`: 0 (must be at least 1)");
    }
    let seg = SegmentationFile::read_from(&args.segments)?;
    let seg_path = SegmentationFile::path_in(&args.segments);
    let scene = args.cloud.as_deref().map(|p| segmented_cloud(p, &seg, &seg_path)).transpose()?;
    pipeline::cloud::ply::check_output_folder(&args.out)?;
    let prior = Prior::load(&args.prior)?;
    let cfg = CompletionConfig { iterations: args.iterations, ..Default::default() };
    let mut scene_out = scene.clone();
    // Scene points removed so far (indices of the input cloud), to map later segments' indices
    // into the cloud that has earlier completions substituted.
    let mut removed = vec![false; seg.input_points];
    let mut report = Vec::new();
    for estimate in &seg.poses {
        let id = estimate.segment();
        let where_ = format!("{} segment {id}", seg_path.display());
        let pose = match estimate {
            PoseEstimate::Failed { error, .. } => {
                report.push(CompletionEntry::Skipped { segment: id, class: None, skipped: format!("no pose: {error}") });
                continue;
            }
            PoseEstimate::Estimated(p) => p,
        };
        if !args.classes.contains(&pose.class.kind()) {
            report.push(CompletionEntry::Skipped { segment: id, class: Some(pose.class), skipped: "class not completed".into() });
            continue;
        }
        let entry = seg.segments.iter().find(|s| s.id == id).with_context(|| format!("{where_}: no segment entry"))?;
        let cloud = read_ply(&args.segments.join(&entry.ply))?;
        let obs = Observation {
            cloud: PointCloud::from_points(cloud.points.clone()),
            world_from_object: Pose::new(pose.cloud_from_object.rotation, pose.cloud_from_object.translation),
            d_max: pose.height,
        };
        let t0 = Instant::now();
        let done = complete(&prior, &obs, &cfg).with_context(|| format!("completing {where_}"))?;
        let seconds = t0.elapsed().as_secs_f64();
        let name = format!("objects/object_{id:02}.ply");
        write_ply(&args.out.join(&name), &done.cloud, PlyEncoding::BinaryLittleEndian)?;
        eprintln!("segment {id} ({}): {} → {} points in {seconds:.2} s", pose.class.name(), cloud.len(), done.cloud.len());
        if let Some(out) = &mut scene_out {
            substitute_segment(out, &mut removed, &entry.indices, &done.cloud).with_context(|| where_.clone())?;
        }
        report.push(CompletionEntry::Completed(CompletedObject {
            segment: id,
            class: pose.class,
            ply: name,
            partial_points: cloud.len(),
            completed_points: done.cloud.len(),
            d_max: pose.height,
            alpha: done.alpha,
            residual_m: done.residual,
            code: done.code,
            seconds,
        }));
    }
    if let Some(out) = &scene_out {
        write_ply(&args.out.join("scene.ply"), out, PlyEncoding::BinaryLittleEndian)?;
    }
    let file = CompletionFile {
        format_version: CompletionFile::FORMAT_VERSION,
        segments: args.segments.display().to_string(),
        prior: args.prior.display().to_string(),
        frames: CompletionFile::FRAMES.into(),
        completion: cfg,
        objects: report,
    };
    file.write_to(&args.out)?;
    Ok(())
}

/// The cloud `--cloud` names, checked to be the one `seg` (read from `seg_path`) segmented.
fn segmented_cloud(path: &Path, seg: &SegmentationFile, seg_path: &Path) -> anyhow::Result<PointCloud> {
    let scene = read_ply(path)?;
    if scene.len() != seg.input_points {
        bail!(
            "{}: {} points, but {} segmented a cloud of {} ({}): give --cloud the cloud that was segmented",
            path.display(),
            scene.len(),
            seg_path.display(),
            seg.input_points,
            seg.input
        );
    }
    Ok(scene)
}

/// Replaces a segment's points (`indices` into the segmented cloud) in `out` by its completed
/// cloud; `removed` marks the input points earlier completions replaced (and is updated).
fn substitute_segment(
    out: &mut PointCloud,
    removed: &mut [bool],
    indices: &[usize],
    completed: &PointCloud,
) -> anyhow::Result<()> {
    if let Some(&bad) = indices.iter().find(|&&i| i >= removed.len() || removed[i]) {
        bail!("point index {bad} is outside the segmented cloud or in another segment");
    }
    // The kept points stay in order and completions are appended, so an input index i sits at i
    // minus the removed indices below it.
    let mut below = 0usize;
    let shift: Vec<usize> = removed
        .iter()
        .map(|&r| {
            let s = below;
            below += usize::from(r);
            s
        })
        .collect();
    let shifted: Vec<usize> = indices.iter().map(|&i| i - shift[i]).collect();
    *out = substitute(out, &shifted, completed)?;
    for &i in indices {
        removed[i] = true;
    }
    Ok(())
}

/// Every option at its command-line default, the paths empty (the stage sets them).
impl Default for Args {
    fn default() -> Self {
        Args {
            segments: PathBuf::new(),
            prior: PathBuf::new(),
            out: PathBuf::new(),
            cloud: None,
            classes: vec![ClassKind::KeyRegion],
            iterations: CompletionConfig::default().iterations,
        }
    }
}

impl crate::argv::ToArgv for Args {
    fn to_argv(&self) -> Vec<String> {
        let Args { segments, prior, out, cloud, classes, iterations } = self;
        let classes: Vec<&str> = classes.iter().map(|c| c.name()).collect();
        crate::argv::Argv::new(&["complete"])
            .path("--segments", segments)
            .path("--prior", prior)
            .path("--out", out)
            .some_path("--cloud", cloud.as_deref())
            .list("--classes", &classes)
            .value("--iterations", iterations)
            .done()
    }
}
