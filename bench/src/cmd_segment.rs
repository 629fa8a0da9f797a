//! `glassgrasp segment`: desk plane, object segments and geometric poses of a scene cloud.
//!
//! Writes into `--out`: `objects/object_NN.ply` (one per segment: points, estimated normals and
//! any input colours, cloud frame, m), `desk.ply` (the desk plane's inliers) and
//! `segmentation.json` (plane, segments with features, poses with classes, yaws and scales,
//! dropped clusters, stage timings, the configuration, and a statement of every frame).
use crate::driver::read_json;
use anyhow::Context;
use pipeline::cloud::{PlyEncoding, read_ply, write_ply};
use pipeline::pose::{PoseConfig, estimate_pose};
use pipeline::segment::{SegmentConfig, segment_scene};
use std::path::PathBuf;
use std::time::Instant;

/// Arguments of `glassgrasp segment`.
#[derive(clap::Args)]
pub struct Args {
    /// Scene point cloud (PLY, any encoding; metres).
    #[arg(long)]
    cloud: PathBuf,
    /// Output folder.
    #[arg(long)]
    out: PathBuf,
    /// Seed of the RANSAC plane fit.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Standard height of the shape prior, m (scale α = h_std / d_max); overrides
    /// `--pose-config`'s (default 0.1).
    #[arg(long)]
    h_std: Option<f32>,
    /// Write the per-object PLY files as ASCII instead of binary little endian.
    #[arg(long)]
    ascii: bool,
    /// Segmentation parameters as JSON (fields of `pipeline::segment::SegmentConfig`, lengths in m;
    /// missing fields take their defaults; `--seed` sets `plane.seed`).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Pose-estimation parameters as JSON (fields of `pipeline::pose::PoseConfig`; missing fields
    /// take their defaults).
    #[arg(long)]
    pose_config: Option<PathBuf>,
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
    let mut poses = Vec::new();
    for s in &seg.segments {
        match estimate_pose(s, &seg.plane, &pose_config) {
            Ok(p) => poses.push(serde_json::to_value(&p)?),
            Err(e) => poses.push(serde_json::json!({ "segment": s.id, "error": e.to_string() })),
        }
    }
    let pose_s = t2.elapsed().as_secs_f64();
    let encoding = if args.ascii { PlyEncoding::Ascii } else { PlyEncoding::BinaryLittleEndian };
    let mut segments = Vec::new();
    for s in &seg.segments {
        let name = format!("objects/object_{:02}.ply", s.id);
        write_ply(&args.out.join(&name), &s.cloud, encoding)?;
        segments.push(serde_json::json!({ "id": s.id, "ply": name, "points": s.indices.len(), "features": s.features }));
    }
    write_ply(&args.out.join("desk.ply"), &cloud.select(&seg.desk_indices), encoding)?;
    let report = serde_json::json!({
        "format_version": 1,
        "input": args.cloud.display().to_string(),
        "input_points": cloud.len(),
        "frames": {
            "cloud": "the input cloud's frame; all points, positions and the plane are in it, metres",
            "desk": "origin at the foot of the perpendicular from the cloud origin onto P_desk, z = plane normal (up, towards the objects), x = cloud x projected onto the plane; footprints and ring centres are desk (x, y), metres",
            "object": "canonical frame of the shape prior without scale: origin at the base centre on P_desk, z up, x along the handle (key_region) or a polygon vertex (prismatic) or the desk x (revolute, irregular); cloud_from_object maps it to the cloud frame; canonical = alpha * object_from_cloud(p)",
            "yaw": "radians about the desk normal from the desk x axis, in [0, yaw_period)",
        },
        "plane": seg.plane,
        "segments": segments,
        "poses": poses,
        "dropped": seg.dropped,
        "unassigned_points": seg.unassigned_points,
        "timings_s": { "read": read_s, "segment": seg.timings, "segment_total": segment_s, "pose": pose_s },
        "config": { "segment": config, "pose": pose_config },
    });
    pipeline::cloud::ply::write_atomic(&args.out.join("segmentation.json"), serde_json::to_string_pretty(&report)?.as_bytes())?;
    println!(
        "desk plane: normal {:.4?}, offset {:.4} m, {} inliers",
        seg.plane.normal.to_array(),
        seg.plane.offset,
        seg.plane.inliers
    );
    for (s, p) in seg.segments.iter().zip(&poses) {
        let class = p.get("class").and_then(|c| c.get("class")).map_or("-".into(), |c| c.to_string());
        let f = |k: &str| p.get(k).map_or("-".into(), |v| v.to_string());
        println!(
            "segment {:>2}: {:>6} points  class {class}  centre {}  height {} m  yaw {} rad  alpha {}",
            s.id,
            s.indices.len(),
            f("position"),
            f("height"),
            f("yaw"),
            f("alpha")
        );
    }
    println!("wrote {}", args.out.join("segmentation.json").display());
    Ok(())
}
