//! `glassgrasp segment`: desk plane, object segments and geometric poses of a scene cloud.
//!
//! Writes into `--out`: `objects/object_NN.ply` (one per segment: points, estimated normals and
//! any input colours, cloud frame, m), `desk.ply` (the desk plane's inliers) and
//! `segmentation.json` (plane, segments with features, poses with classes, yaws and scales,
//! dropped clusters, stage timings, the configuration, and a statement of every frame).
use crate::read_json;
use anyhow::Context;
use pipeline::cloud::{PlyEncoding, read_ply, write_ply};
use pipeline::pose::{PoseConfig, estimate_pose};
use pipeline::segment::{SegmentConfig, segment_scene};
use pipeline::segmentation::{
    Frames, PoseEstimate, SegmentEntry, SegmentIds, SegmentTimings, SegmentationFile, SegmentationSettings,
};
use pipeline::stage_file::StageFile;
use std::path::PathBuf;
use std::time::Instant;

/// Arguments of `glassgrasp segment`.
#[derive(clap::Args, Debug, Clone, PartialEq)]
pub struct Args {
    /// Scene point cloud (PLY, any encoding; metres).
    #[arg(long)]
    pub cloud: PathBuf,
    /// Output folder.
    #[arg(long)]
    pub out: PathBuf,
    /// Seed of the RANSAC plane fit.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Standard height of the shape prior, m (scale α = h_std / d_max); overrides
    /// `--pose-config`'s (default 0.1).
    #[arg(long)]
    pub h_std: Option<f32>,
    /// Write the per-object PLY files as ASCII instead of binary little endian.
    #[arg(long)]
    pub ascii: bool,
    /// Segmentation parameters as JSON (fields of `pipeline::segment::SegmentConfig`, lengths in m;
    /// missing fields take their defaults; `--seed` sets `plane.seed`).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Pose-estimation parameters as JSON (fields of `pipeline::pose::PoseConfig`; missing fields
    /// take their defaults).
    #[arg(long)]
    pub pose_config: Option<PathBuf>,
}

/// Runs the subcommand.
pub fn run(args: Args) -> anyhow::Result<()> {
    let t0 = Instant::now();
    let cloud = read_ply(&args.cloud)?;
    let read_s = t0.elapsed().as_secs_f64();
    let mut config: SegmentConfig = args.config.as_deref().map(read_json).transpose()?.unwrap_or_default();
    config.plane.seed = args.seed;
    let mut pose_config: PoseConfig = args.pose_config.as_deref().map(read_json).transpose()?.unwrap_or_default();
    if let Some(h) = args.h_std {
        pose_config.h_std = h;
    }
    pipeline::cloud::ply::check_output_folder(&args.out)?;
    let t1 = Instant::now();
    let seg = segment_scene(&cloud, &config).with_context(|| format!("segmenting {}", args.cloud.display()))?;
    let segment_s = t1.elapsed().as_secs_f64();
    let t2 = Instant::now();
    let poses: Vec<PoseEstimate> = seg
        .segments
        .iter()
        .map(|s| match estimate_pose(s, &seg.plane, &pose_config) {
            Ok(p) => PoseEstimate::Estimated(p),
            Err(e) => PoseEstimate::Failed { segment: s.id, error: e.to_string() },
        })
        .collect();
    let pose_s = t2.elapsed().as_secs_f64();
    let encoding = if args.ascii { PlyEncoding::Ascii } else { PlyEncoding::BinaryLittleEndian };
    let mut segments = Vec::new();
    for s in &seg.segments {
        let name = format!("objects/object_{:02}.ply", s.id);
        write_ply(&args.out.join(&name), &s.cloud, encoding)?;
        segments.push(SegmentEntry {
            id: s.id,
            ply: name,
            points: s.cloud.len(),
            indices: s.indices.clone(),
            features: Some(s.features),
            source_segment: None,
            completed: false,
        });
    }
    write_ply(&args.out.join("desk.ply"), &cloud.select(&seg.desk_indices), encoding)?;
    let file = SegmentationFile {
        format_version: SegmentationFile::FORMAT_VERSION,
        ids: SegmentIds::Discovery,
        input: args.cloud.display().to_string(),
        input_points: cloud.len(),
        note: None,
        frames: Frames::default(),
        plane: seg.plane,
        segments,
        poses,
        dropped: seg.dropped.clone(),
        unassigned_points: seg.unassigned_points,
        timings_s: Some(SegmentTimings { read: read_s, segment: seg.timings, segment_total: segment_s, pose: pose_s }),
        config: Some(SegmentationSettings { segment: config, pose: pose_config }),
    };
    file.write_to(&args.out)?;
    println!(
        "desk plane: normal {:.4?}, offset {:.4} m, {} inliers",
        seg.plane.normal.to_array(),
        seg.plane.offset,
        seg.plane.inliers
    );
    for (s, p) in seg.segments.iter().zip(&file.poses) {
        let line = match p {
            PoseEstimate::Estimated(p) => format!(
                "class {}  centre {:.4?}  height {:.4} m  yaw {}  alpha {:.3}",
                p.class.name(),
                p.position.to_array(),
                p.height,
                p.yaw.map_or("-".into(), |y| format!("{y:.4} rad")),
                p.alpha
            ),
            PoseEstimate::Failed { error, .. } => format!("no pose: {error}"),
        };
        println!("segment {:>2}: {:>6} points  {line}", s.id, s.indices.len());
    }
    println!("wrote {}", SegmentationFile::path_in(&args.out).display());
    Ok(())
}

/// Every option at its command-line default, the cloud and output empty (the stage sets them).
impl Default for Args {
    fn default() -> Self {
        Args { cloud: PathBuf::new(), out: PathBuf::new(), seed: 0, h_std: None, ascii: false, config: None, pose_config: None }
    }
}

impl crate::argv::ToArgv for Args {
    fn to_argv(&self) -> Vec<String> {
        let Args { cloud, out, seed, h_std, ascii, config, pose_config } = self;
        crate::argv::Argv::new(&["segment"])
            .path("--cloud", cloud)
            .path("--out", out)
            .value("--seed", seed)
            .some("--h-std", *h_std)
            .flag("--ascii", *ascii)
            .some_path("--config", config.as_deref())
            .some_path("--pose-config", pose_config.as_deref())
            .done()
    }
}
