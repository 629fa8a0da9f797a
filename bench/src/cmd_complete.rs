//! `glassgrasp complete`: shape completion of the objects found by `glassgrasp segment`.
//!
//! Reads `<segments>/segmentation.json` and its `objects/object_NN.ply`; for every object with a
//! pose of a class the prior covers (default: `key_region`, the mugs) fits the prior and writes
//! into `--out`: `objects/object_NN.ply` (the completed dense surface: points and outward
//! normals, the cloud's frame, m) and `completion.json` (per object: class, d_max, α, code,
//! residual, point counts, seconds, or why it was skipped). With `--cloud <scene.ply>` it also
//! writes `scene.ply`: the scene cloud with each completed object's partial points replaced by
//! its completed surface (points matched by exact position; colours follow the scene).
use anyhow::{Context, bail};
use pipeline::PointCloud;
use pipeline::cloud::{PlyEncoding, read_ply, write_ply};
use pipeline::complete::{CompletionConfig, Observation, Prior, complete, substitute};
use scenes::Pose;
use std::collections::HashMap;
use std::path::PathBuf;
use std::time::Instant;

/// Arguments of `glassgrasp complete`.
#[derive(clap::Args)]
pub struct Args {
    /// Output folder of `glassgrasp segment` (segmentation.json, objects/).
    #[arg(long)]
    segments: PathBuf,
    /// Shape prior file (e.g. priors/mug.prior).
    #[arg(long)]
    prior: PathBuf,
    /// Output folder.
    #[arg(long)]
    out: PathBuf,
    /// The scene cloud the segments came from; when given, `scene.ply` is written with the
    /// completed objects substituted.
    #[arg(long)]
    cloud: Option<PathBuf>,
    /// Symmetry classes to complete (`key_region`, `revolute`, `prismatic`, `irregular`).
    #[arg(long, value_delimiter = ',', default_value = "key_region")]
    classes: Vec<String>,
    /// Adam iterations of the latent fit.
    #[arg(long, default_value_t = CompletionConfig::default().iterations)]
    iterations: usize,
}

fn floats<const N: usize>(v: &serde_json::Value, what: &str) -> anyhow::Result<[f32; N]> {
    let arr = v.as_array().with_context(|| format!("{what} is not an array"))?;
    if arr.len() != N {
        bail!("{what} has {} values, expected {N}", arr.len());
    }
    let mut out = [0.0f32; N];
    for (o, x) in out.iter_mut().zip(arr) {
        *o = x.as_f64().with_context(|| format!("{what} holds a non-number"))? as f32;
    }
    Ok(out)
}

/// Runs the subcommand.
pub fn run(args: Args) -> anyhow::Result<()> {
    // Checked before any completion: a misspelt class would skip every object without a word.
    let names = pipeline::pose::SYMMETRY_CLASS_NAMES;
    if let Some(c) = args.classes.iter().find(|c| !names.contains(&c.as_str())) {
        bail!("invalid value for `--classes`: `{c}` (the symmetry classes are {})", names.join(", "));
    }
    if args.iterations == 0 {
        bail!("invalid value for `--iterations`: 0 (must be at least 1)");
    }
    pipeline::cloud::ply::check_output_folder(&args.out)?;
    let prior = Prior::load(&args.prior)?;
    let seg_path = args.segments.join("segmentation.json");
    let text = std::fs::read_to_string(&seg_path).with_context(|| format!("reading {}", seg_path.display()))?;
    let seg: serde_json::Value = serde_json::from_str(&text).with_context(|| format!("parsing {}", seg_path.display()))?;
    let segments = seg["segments"].as_array().with_context(|| format!("{}: no segments array", seg_path.display()))?;
    let poses = seg["poses"].as_array().with_context(|| format!("{}: no poses array", seg_path.display()))?;
    let cfg = CompletionConfig { iterations: args.iterations, ..Default::default() };
    let scene = match &args.cloud {
        Some(p) => Some(read_ply(p)?),
        None => None,
    };
    let mut scene_out = scene.clone();
    let mut report = Vec::new();
    for pose in poses {
        let id = pose["segment"].as_u64().with_context(|| format!("{}: a pose without a segment id", seg_path.display()))?;
        let where_ = format!("{} segment {id}", seg_path.display());
        if let Some(e) = pose.get("error") {
            report.push(serde_json::json!({ "segment": id, "skipped": format!("no pose: {e}") }));
            continue;
        }
        let class = pose["class"]["class"].as_str().unwrap_or("unknown").to_string();
        if !args.classes.contains(&class) {
            report.push(serde_json::json!({ "segment": id, "class": class, "skipped": "class not completed" }));
            continue;
        }
        let entry =
            segments.iter().find(|s| s["id"].as_u64() == Some(id)).with_context(|| format!("{where_}: no segment entry"))?;
        let ply = args.segments.join(entry["ply"].as_str().with_context(|| format!("{where_}: no ply path"))?);
        let cloud = read_ply(&ply)?;
        let r = floats::<4>(&pose["cloud_from_object"]["rotation"], &format!("{where_}: cloud_from_object.rotation"))?;
        let t = floats::<3>(&pose["cloud_from_object"]["translation"], &format!("{where_}: cloud_from_object.translation"))?;
        let d_max = pose["height"].as_f64().with_context(|| format!("{where_}: no height"))? as f32;
        let world_from_object = Pose::new(glam::Quat::from_array(r), glam::Vec3::from_array(t));
        let obs = Observation { cloud: PointCloud::from_points(cloud.points.clone()), world_from_object, d_max };
        let t0 = Instant::now();
        let done = complete(&prior, &obs, &cfg).with_context(|| format!("completing {where_}"))?;
        let seconds = t0.elapsed().as_secs_f64();
        let name = format!("objects/object_{id:02}.ply");
        write_ply(&args.out.join(&name), &done.cloud, PlyEncoding::BinaryLittleEndian)?;
        eprintln!("segment {id} ({class}): {} → {} points in {seconds:.2} s", cloud.len(), done.cloud.len());
        if let (Some(scene), Some(out)) = (&scene, &mut scene_out) {
            // The segment's points are copies of scene points: match them by bit pattern.
            let key = |p: &glam::Vec3| p.to_array().map(f32::to_bits);
            let wanted: HashMap<[u32; 3], ()> = cloud.points.iter().map(|p| (key(p), ())).collect();
            let current = out.clone();
            let indices: Vec<usize> = (0..current.len()).filter(|&i| wanted.contains_key(&key(&current.points[i]))).collect();
            if indices.is_empty() && !scene.is_empty() {
                eprintln!("warning: segment {id}: none of its points are in the scene cloud; appending the completion only");
            }
            *out = substitute(&current, &indices, &done.cloud)?;
        }
        report.push(serde_json::json!({
            "segment": id,
            "class": class,
            "ply": name,
            "partial_points": cloud.len(),
            "completed_points": done.cloud.len(),
            "d_max": d_max,
            "alpha": done.alpha,
            "residual_m": done.residual,
            "code": done.code,
            "seconds": seconds,
        }));
    }
    if let Some(out) = &scene_out {
        write_ply(&args.out.join("scene.ply"), out, PlyEncoding::BinaryLittleEndian)?;
    }
    let doc = serde_json::json!({
        "format_version": 1,
        "segments": args.segments.display().to_string(),
        "prior": args.prior.display().to_string(),
        "frames": { "points": "the segmented cloud's frame (world), metres; normals outward unit vectors" },
        "completion": cfg,
        "objects": report,
    });
    pipeline::cloud::ply::write_atomic(&args.out.join("completion.json"), serde_json::to_string_pretty(&doc)?.as_bytes())?;
    Ok(())
}
