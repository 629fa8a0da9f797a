//! `glassgrasp sensor`: capture a scene with the simulated depth camera (structured light, the
//! paper's baseline, or ideal time of flight), write depth, validity, status and the world-frame
//! cloud, and evaluate them against the ground truth (which only this command sees, never the
//! sensor model).
//!
//! ```text
//! <out>/scene.json, <out>/meshes/            the resolved scene (ground truth)
//! <out>/<rig>/<model>/depth/<cam>.exr        z-depth, m, f32 channel Z, 0 = no return
//! <out>/<rig>/<model>/valid/<cam>.png        8-bit: 255 = valid depth, 0 = none
//! <out>/<rig>/<model>/status/<cam>.png       8-bit status codes (renderer::sensor::PixelStatus)
//! <out>/<rig>/<model>/cloud/<cam>.ply        back-projected valid pixels, world frame, m
//! <out>/<rig>/<model>/sensor.json            config, camera + projector, per-view stats and evaluation
//! ```
use anyhow::Context;
use glam::{Mat3, Vec2, Vec3};
use pipeline::cloud::NeighbourIndex;
use renderer::RenderScene;
use renderer::integrator::ground_truth;
use renderer::sensor::{PixelStatus, SensorConfig, SensorFrame, SensorModel, SensorRig, capture};
use scenes::{Camera, ResolvedScene};
use serde::Serialize;
use std::path::PathBuf;
use std::time::Instant;

/// Samples per square metre of true surface for the completeness figure (one per 1.5 mm × 1.5 mm).
const SURFACE_DENSITY: f64 = 1.0 / (0.0015 * 0.0015);

/// The sensor model on the command line.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum ModelArg {
    /// Projector + camera structured light (the paper's Mech-Eye class).
    StructuredLight,
    /// Ideal time of flight (first opaque surface, with noise).
    Tof,
}

/// Arguments of `glassgrasp sensor`.
#[derive(clap::Args, Debug, Clone, PartialEq)]
pub struct Args {
    /// Scene spec: a TOML file, a preset name (`default`, `tiny`), or a `scene.json`.
    #[arg(long)]
    pub scene: String,
    /// Output folder.
    #[arg(long)]
    pub out: PathBuf,
    /// Sensor model.
    #[arg(long, value_enum, default_value = "structured-light")]
    pub model: ModelArg,
    /// Rig whose cameras the sensor is placed at (the paper's camera is the fixed `top_down`).
    #[arg(long, default_value = "top_down")]
    pub rig: String,
    /// Capture only the first N cameras of the rig.
    #[arg(long)]
    pub views: Option<usize>,
    /// Override the spec's seed (also the sensor noise seed).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Projector–camera baseline, m (default 0.2).
    #[arg(long)]
    pub baseline: Option<f32>,
    /// Exposure time, ms (default 8).
    #[arg(long)]
    pub exposure_ms: Option<f32>,
    /// Skip the evaluation against the ground truth.
    #[arg(long)]
    pub no_eval: bool,
    /// Also path-trace one RGB view of the first camera (scene's spp) and report both times.
    #[arg(long)]
    pub time_rgb: bool,
}

/// Pixel and error statistics of one class of pixels (by what the straight ray sees first).
#[derive(Debug, Clone, Default, Serialize)]
pub struct ClassStats {
    /// Pixels whose first surface is of this class.
    pub pixels: usize,
    /// Share of them with a valid depth.
    pub valid_share: f64,
    /// Mean |measured − true first-surface z-depth| over the valid ones, mm (None when none is valid).
    pub mae_mm: Option<f64>,
    /// Share of the valid ones within 5 mm of the true first surface.
    pub within_5mm_share: Option<f64>,
}

#[derive(Default)]
struct ClassAcc {
    pixels: usize,
    valid: usize,
    abs_err: f64,
    near: usize,
}

impl ClassAcc {
    fn finish(&self) -> ClassStats {
        let v = self.valid as f64;
        ClassStats {
            pixels: self.pixels,
            valid_share: if self.pixels > 0 { v / self.pixels as f64 } else { 0.0 },
            mae_mm: (self.valid > 0).then(|| 1e3 * self.abs_err / v),
            within_5mm_share: (self.valid > 0).then(|| self.near as f64 / v),
        }
    }
}

/// One captured view.
#[derive(Debug, Clone, Serialize)]
pub struct ViewReport {
    /// Camera name.
    pub camera: String,
    /// Capture time, s (tracing and decoding, file writing excluded).
    pub seconds: f64,
    /// Pixel count per status name.
    pub status: Vec<(String, usize)>,
    /// Valid points written to the cloud.
    pub points: usize,
    /// Per class of first surface: `glass`, `opaque` (objects) and `desk`.
    pub classes: Option<Vec<(String, ClassStats)>>,
}

/// Completeness of one glass object's cloud.
#[derive(Debug, Clone, Serialize)]
pub struct ObjectReport {
    /// Object name.
    pub name: String,
    /// Object kind (glass family or `box` / `can`).
    pub kind: String,
    /// Transparent?
    pub glass: bool,
    /// Share of its true surface within 5 mm of a sensor point (all views together).
    pub completeness_5mm: f64,
    /// Share of its true surface within 2 mm.
    pub completeness_2mm: f64,
}

#[derive(Serialize)]
struct Report<'a> {
    model: SensorModel,
    scene: &'a str,
    seed: u64,
    config: &'a SensorConfig,
    rigs: Vec<SensorRig>,
    views: Vec<ViewReport>,
    objects: Option<Vec<ObjectReport>>,
    rgb_view_seconds: Option<f64>,
}

/// Evaluates one frame against the straight-ray ground truth, per class of first surface.
fn classify(scene: &RenderScene, resolved: &ResolvedScene, frame: &SensorFrame) -> Vec<(String, ClassStats)> {
    let cam = &frame.rig.camera;
    let rot = Mat3::from_quat(cam.world_from_camera.rotation);
    let w = cam.width as usize;
    let mut acc = [ClassAcc::default(), ClassAcc::default(), ClassAcc::default()];
    for i in 0..frame.depth.len() {
        let dc = cam.direction_camera(Vec2::new((i % w) as f32 + 0.5, (i / w) as f32 + 0.5));
        let gt = ground_truth(scene, cam.centre(), (rot * dc).normalize());
        let Some(t) = gt.first_t else { continue };
        let class = match resolved.object(gt.first_id) {
            Some(o) if o.is_transparent() => 0,
            Some(_) => 1,
            None => 2,
        };
        let a = &mut acc[class];
        a.pixels += 1;
        if frame.status[i] == PixelStatus::Valid {
            let err = (frame.depth[i] - t / dc.length()).abs() as f64;
            a.valid += 1;
            a.abs_err += err;
            a.near += usize::from(err <= 0.005);
        }
    }
    ["glass", "opaque", "desk"].iter().zip(acc.iter()).map(|(n, a)| (n.to_string(), a.finish())).collect()
}

/// Runs the subcommand.
pub fn run(args: Args) -> anyhow::Result<()> {
    let resolved = scenes::load_scene(&args.scene, args.seed)?;
    let cfg = sensor_config(&args, resolved.seed)?;
    let rig = resolved.rig(&args.rig).with_context(|| {
        let names: Vec<&str> = resolved.rigs.iter().map(|r| r.name.as_str()).collect();
        format!("the scene has no rig `{}` (it has: {})", args.rig, names.join(", "))
    })?;
    if args.views == Some(0) {
        anyhow::bail!("--views must be at least 1");
    }
    let cameras: Vec<Camera> = rig.cameras.iter().take(args.views.unwrap_or(usize::MAX)).cloned().collect();
    anyhow::ensure!(!cameras.is_empty(), "rig `{}` has no camera", args.rig);
    let rigs: Vec<SensorRig> = cameras.iter().map(|c| SensorRig::new(c, &cfg)).collect::<renderer::Result<_>>()?;
    let scene = RenderScene::from_resolved(&resolved)?;
    resolved.export(&args.out)?;
    let model_dir = match cfg.model {
        SensorModel::StructuredLight => "structured_light",
        SensorModel::TimeOfFlight => "tof",
    };
    let dir = args.out.join(&rig.name).join(model_dir);
    let mut views = Vec::new();
    let mut all_points: Vec<Vec3> = Vec::new();
    for srig in &rigs {
        let name = &srig.camera.name;
        let t0 = Instant::now();
        let frame = capture(&scene, srig, &cfg)?;
        let seconds = t0.elapsed().as_secs_f64();
        frame.write_depth(&dir.join("depth").join(format!("{name}.exr")))?;
        frame.write_validity(&dir.join("valid").join(format!("{name}.png")))?;
        frame.write_status(&dir.join("status").join(format!("{name}.png")))?;
        let (points, _) = frame.cloud_world();
        let cloud = pipeline::PointCloud::from_points(points.clone());
        pipeline::cloud::write_ply(
            &dir.join("cloud").join(format!("{name}.ply")),
            &cloud,
            pipeline::cloud::PlyEncoding::BinaryLittleEndian,
        )?;
        let counts = frame.status_counts();
        let status = PixelStatus::ALL.iter().zip(counts).map(|(s, c)| (s.name().to_string(), c)).collect();
        let classes = (!args.no_eval).then(|| classify(&scene, &resolved, &frame));
        println!("{}/{name}: {:.3} s, {} of {} pixels valid", rig.name, seconds, counts[0], frame.depth.len());
        if let Some(cl) = &classes {
            for (n, c) in cl {
                let mm = |x: Option<f64>| x.map_or("-".to_string(), |v| format!("{v:.2}"));
                println!(
                    "  {n:<7} {:>7} px  valid {:>5.1} %  MAE {:>7} mm  within 5 mm {:>5} %",
                    c.pixels,
                    100.0 * c.valid_share,
                    mm(c.mae_mm),
                    c.within_5mm_share.map_or("-".into(), |v| format!("{:.1}", 100.0 * v))
                );
            }
        }
        views.push(ViewReport { camera: name.clone(), seconds, status, points: points.len(), classes });
        all_points.extend(points);
    }
    let objects = if args.no_eval { None } else { Some(object_completeness(&resolved, &all_points)?) };
    let rgb_view_seconds = if args.time_rgb {
        let opts = renderer::RenderOptions::from_settings(&resolved.render, resolved.seed);
        let cam = &cameras[0];
        let t0 = Instant::now();
        let _ = renderer::render_view(&scene, cam, renderer::render::camera_key(&rig.name, &cam.name), &opts);
        let s = t0.elapsed().as_secs_f64();
        println!("one RGB view of {} ({}×{}, {} spp): {s:.3} s", cam.name, cam.width, cam.height, opts.spp);
        Some(s)
    } else {
        None
    };
    let report = Report {
        model: cfg.model,
        scene: &args.scene,
        seed: resolved.seed,
        config: &cfg,
        rigs,
        views,
        objects,
        rgb_view_seconds,
    };
    let json = serde_json::to_string_pretty(&report)?;
    scenes::mesh::write_atomic(&dir.join("sensor.json"), json.as_bytes())?;
    println!("wrote {}", dir.display());
    Ok(())
}

/// The sensor's config from the arguments (model, baseline, exposure), validated.
fn sensor_config(args: &Args, seed: u64) -> anyhow::Result<SensorConfig> {
    let mut cfg = SensorConfig {
        model: match args.model {
            ModelArg::StructuredLight => SensorModel::StructuredLight,
            ModelArg::Tof => SensorModel::TimeOfFlight,
        },
        seed,
        ..SensorConfig::default()
    };
    if let Some(b) = args.baseline {
        cfg.baseline_m = b;
    }
    if let Some(e) = args.exposure_ms {
        cfg.exposure_ms = e;
    }
    cfg.validate()?;
    Ok(cfg)
}

/// Per object, the share of a dense sample of its true surface within 5 and 2 mm of the
/// sensor's points (world frame, m).
fn object_completeness(resolved: &ResolvedScene, all_points: &[Vec3]) -> anyhow::Result<Vec<ObjectReport>> {
    let index = if all_points.is_empty() { None } else { Some(NeighbourIndex::build(all_points)?) };
    let mut out = Vec::new();
    for o in &resolved.objects {
        let mesh = o.world_mesh();
        let n = (mesh.area() * SURFACE_DENSITY).ceil() as usize;
        let truth: Vec<Vec3> =
            mesh.sample_surface(n, scenes::rng::hash(resolved.seed, &[o.id as u64])).into_iter().map(|s| s.0).collect();
        let share = |t: f32| match &index {
            Some(ix) if !truth.is_empty() => {
                truth.iter().filter(|p| ix.knn(**p, 1).first().is_some_and(|nb| nb.distance <= t)).count() as f64
                    / truth.len() as f64
            }
            _ => 0.0,
        };
        let r = ObjectReport {
            name: o.name.clone(),
            kind: o.shape.kind().to_string(),
            glass: o.is_transparent(),
            completeness_5mm: share(0.005),
            completeness_2mm: share(0.002),
        };
        println!(
            "  {:<18} completeness@5mm {:>5.1} %  @2mm {:>5.1} %",
            r.name,
            100.0 * r.completeness_5mm,
            100.0 * r.completeness_2mm
        );
        out.push(r);
    }
    Ok(out)
}

/// Every option at its command-line default, the scene and output empty (the stage sets them).
impl Default for Args {
    fn default() -> Self {
        Args {
            scene: String::new(),
            out: PathBuf::new(),
            model: ModelArg::StructuredLight,
            rig: "top_down".into(),
            views: None,
            seed: None,
            baseline: None,
            exposure_ms: None,
            no_eval: false,
            time_rgb: false,
        }
    }
}

impl crate::argv::ToArgv for Args {
    fn to_argv(&self) -> Vec<String> {
        let Args { scene, out, model, rig, views, seed, baseline, exposure_ms, no_eval, time_rgb } = self;
        crate::argv::Argv::new(&["sensor"])
            .value("--scene", scene)
            .path("--out", out)
            .choice("--model", model)
            .value("--rig", rig)
            .some("--views", *views)
            .some("--seed", *seed)
            .some("--baseline", *baseline)
            .some("--exposure-ms", *exposure_ms)
            .flag("--no-eval", *no_eval)
            .flag("--time-rgb", *time_rgb)
            .done()
    }
}
