//! Shape-prior completion: exact SDF samples, a small prior trained here, the shipped prior on
//! held-out partial mugs, pose invariance, and the errors on bad inputs and bad prior files.
use glam::{Quat, Vec2, Vec3};
use pipeline::PointCloud;
use pipeline::cloud::metrics::compare_surfaces;
use pipeline::complete::decoder::DecoderConfig;
use pipeline::complete::evaluate::{PartialViewConfig, compare_to_surface, synthetic_observation};
use pipeline::complete::sdf::{MeshSdf, SampleConfig, sample_sdf};
use pipeline::complete::shapes::ShapeSetConfig;
use pipeline::complete::surface::GridConfig;
use pipeline::complete::train::{TrainingSet, eval_points, sample_error};
use pipeline::complete::{
    CompletionConfig, Observation, Prior, PriorConfig, TrainConfig, UnitFrame, complete, mean_shape, substitute, train_prior,
    training_set,
};
use pipeline::nn::fnv1a64;
use scenes::Pose;
use scenes::glassware::{CylindricalCup, Glassware};
use std::path::Path;
use std::sync::OnceLock;

/// Distance from `p` to segment `ab` in the plane.
fn segment_distance(p: Vec2, a: Vec2, b: Vec2) -> f32 {
    let t = ((p - a).dot(b - a) / (b - a).length_squared()).clamp(0.0, 1.0);
    (p - (a + t * (b - a))).length()
}

/// Analytic signed distance of a straight cup (a revolved L-shaped profile) at a 3-D point.
fn cup_sdf(c: &CylindricalCup, p: Vec3) -> f32 {
    let (r, h, w, b) = (c.radius_bottom, c.height, c.wall, c.base);
    let q = Vec2::new(p.truncate().length(), p.z);
    let profile =
        [Vec2::new(0.0, 0.0), Vec2::new(r, 0.0), Vec2::new(r, h), Vec2::new(r - w, h), Vec2::new(r - w, b), Vec2::new(0.0, b)];
    // The axis edge (last → first) is not part of the surface of revolution.
    let d = (0..5).map(|i| segment_distance(q, profile[i], profile[i + 1])).fold(f32::INFINITY, f32::min);
    let inside = (q.y >= 0.0 && q.y < b && q.x < r) || (q.y >= b && q.y < h && q.x > r - w && q.x < r);
    if inside { -d } else { d }
}

#[test]
fn sdf_samples_of_a_cup_shell_match_the_analytic_distance() {
    let cup = CylindricalCup { radius_bottom: 0.04, radius_top: 0.04, height: 0.1, wall: 0.004, base: 0.008 };
    let sdf = MeshSdf::new(&Glassware::CylindricalCup(cup).mesh(), "cup").unwrap();
    let cfg = SampleConfig { per_shape: 4000, uniform_fraction: 0.3, sigmas: vec![0.002, 0.0004] };
    let s = sample_sdf(&sdf, &cfg, Vec3::new(-0.06, -0.06, -0.02), Vec3::new(0.06, 0.06, 0.12), 3).unwrap();
    assert_eq!(s.points.len(), 4000);
    let mut near = 0;
    for (p, d) in s.points.iter().zip(&s.sdf) {
        let a = cup_sdf(&cup, *p);
        // 96 facets: the polygon lies within r (1 − cos(π/96)) ≈ 21 µm of the circle.
        assert!((a - d).abs() < 5e-5, "at {p}: mesh {d} vs analytic {a}");
        if a.abs() > 5e-5 {
            assert_eq!(a < 0.0, *d < 0.0, "sign at {p}");
        }
        near += (a.abs() < 0.004) as usize;
    }
    // Most samples lie near the surface (DeepSDF's recipe).
    assert!(near > 2500, "{near} of 4000 within 4 mm");
}

#[test]
fn mug_union_sdf_is_negative_in_the_handle_and_positive_in_the_cavity() {
    let mug = ShapeSetConfig::default().training_shapes(1).unwrap().remove(0).glassware;
    let Glassware::Mug(m) = mug else { panic!("not a mug") };
    let sdf = MeshSdf::new(&mug.mesh(), "mug").unwrap();
    assert_eq!(sdf.n_parts(), 2);
    // The outermost point of the handle's centre line is inside the tube by its radius.
    let tip = Vec3::new(m.radius + m.handle_reach, 0.0, m.handle_centre_z());
    assert!((sdf.distance(tip) + m.handle_radius).abs() < 3e-4, "{}", sdf.distance(tip));
    // Where the handle enters the wall the union is solid: inside.
    let joint = Vec3::new(m.radius - 0.5 * m.wall, 0.0, m.handle_centre_z() + 0.5 * m.handle_span);
    assert!(sdf.distance(joint) < 0.0);
    // The cavity's centre is outside, at the distance to the inner wall or the inner base.
    let c = Vec3::new(0.0, 0.0, 0.5 * (m.base + m.height));
    let expect = (m.radius - m.wall).min(c.z - m.base);
    assert!((sdf.distance(c) - expect).abs() < 2e-4, "{} vs {expect}", sdf.distance(c));
    // Surface samples never lie on the handle's embedded ends.
    for (p, _) in sdf.surface_samples(2000, 1).unwrap() {
        assert!(sdf.distance(p).abs() < 1e-4, "surface sample {p} is off the union's surface");
    }
}

fn small_config() -> PriorConfig {
    PriorConfig {
        seed: 5,
        shapes: ShapeSetConfig { count: 3, ..Default::default() },
        samples: SampleConfig { per_shape: 6000, ..Default::default() },
        decoder: DecoderConfig { latent_dim: 8, hidden: 48, layers_before: 2, layers_after: 2, octaves: 3 },
        train: TrainConfig { epochs: 300, shapes_per_batch: 3, samples_per_shape: 1024, ..Default::default() },
        ..Default::default()
    }
}

/// One small prior for the tests of this file, trained once (seconds).
fn small_prior() -> &'static (Prior, TrainingSet) {
    static PRIOR: OnceLock<(Prior, TrainingSet)> = OnceLock::new();
    PRIOR.get_or_init(|| {
        let cfg = small_config();
        let set = training_set(&cfg).unwrap();
        let prior = train_prior(&cfg, &set, |_| {}).unwrap();
        (prior, set)
    })
}

#[test]
fn a_small_training_run_lowers_its_loss() {
    let (prior, set) = small_prior();
    let r = prior.report.as_ref().unwrap();
    assert!(r.final_loss < 0.5 * r.first_loss, "loss {} → {}", r.first_loss, r.final_loss);
    // The codes fit their own shapes better than they fit another shape's samples.
    let own = sample_error(prior, prior.code(0).unwrap(), &set.samples[0]);
    let other = sample_error(prior, prior.code(1).unwrap(), &set.samples[0]);
    assert!(own < other, "own code {own} vs another's {other}");
}

fn shipped_prior() -> &'static Prior {
    static PRIOR: OnceLock<Prior> = OnceLock::new();
    PRIOR.get_or_init(|| Prior::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../priors/mug.prior")).unwrap())
}

/// The shipped prior with a training shape's own code: the SDF sign at clearly inside and
/// outside points, and the decoder's surface against the shape's.
///
/// Bounds: every "clearly" point is at least 4.5 mm (the smallest handle-tube radius of the
/// family) from the true surface, so a decoder that reproduces the shape has their sign right;
/// the handle's centre line is the thinnest solid of a mug and the part the old, underfit prior
/// (600 Adam steps) got wrong (f ≈ 0 in the tube's core). The surface is extracted on a grid of
/// h/60 (1.6 mm here), and surface nets put a vertex within the cell the surface crosses, so a
/// reproduced shape has both mean distances below one cell; 1.6 mm is also under half the
/// wall's thickness (3.5–5 mm), so a surface that merged or lost the wall's two sides, or the
/// handle, would not pass.
#[test]
fn the_prior_reproduces_a_training_shape_and_its_signs() {
    let prior = shipped_prior();
    let shape = prior.config.shapes.training_shapes(prior.config.seed).unwrap().remove(0);
    let Glassware::Mug(m) = shape.glassware else { panic!("not a mug") };
    let h = m.height;
    let u = |p: Vec3| UnitFrame::from_object(p, h);
    let z = prior.code(0).unwrap();
    // Clearly inside: the handle tube's centre line where it is clear of the body wall (by 1 mm,
    // so the point is ≥ handle_radius deep); clearly outside: 2 cm beside the body, the cavity's
    // centre, 5 mm above the opening (all within the prior's domain box).
    let inside: Vec<Vec3> = m.handle_centre_line().into_iter().filter(|p| p.x > m.radius + 0.001).map(u).collect();
    assert!(inside.len() > 20, "{} centre-line points", inside.len());
    let outside = [
        u(Vec3::new(-m.radius - 0.02, 0.0, 0.5 * h)),
        u(Vec3::new(0.0, 0.0, 0.55 * h)),
        u(Vec3::new(0.0, 0.0, h + 0.005)),
        u(Vec3::new(0.0, -m.radius - 0.02, 0.3 * h)),
    ];
    for (p, f) in inside.iter().zip(eval_points(prior, z, &inside)) {
        assert!(f < 0.0, "handle centre-line point {p} (unit-height frame) has f = {f}");
    }
    for (p, f) in outside.iter().zip(eval_points(prior, z, &outside)) {
        assert!(f > 0.0, "outside point {p} (unit-height frame) has f = {f}");
    }
    let obs = Observation { cloud: PointCloud::from_points(vec![Vec3::Z]), world_from_object: Pose::IDENTITY, d_max: h };
    let grid = GridConfig::default();
    let (cloud, _) = pipeline::complete::completion::surface_for_code(prior, &obs, z, &grid).unwrap();
    let sdf = MeshSdf::new(&shape.glassware.mesh(), "mug").unwrap();
    let truth: Vec<Vec3> = sdf.surface_samples(20_000, 2).unwrap().iter().map(|s| s.0).collect();
    let c = compare_to_surface(&cloud.points, &sdf, &Pose::IDENTITY, &truth, &[0.002, 0.005]).unwrap();
    eprintln!(
        "training shape 0: accuracy {:.3} mm, completeness {:.3} mm, F@2mm {:?}, F@5mm {:?}",
        1e3 * c.pred_to_truth,
        1e3 * c.truth_to_pred,
        c.fscore_at(0.002),
        c.fscore_at(0.005)
    );
    let cell = grid.cell * h;
    assert!(
        c.pred_to_truth < cell && c.truth_to_pred < cell,
        "mean distances {:.3} mm (decoder → truth) and {:.3} mm (truth → decoder) exceed a grid cell, {:.2} mm",
        1e3 * c.pred_to_truth,
        1e3 * c.truth_to_pred,
        1e3 * cell
    );
}

#[test]
fn training_is_deterministic() {
    let mut cfg = small_config();
    cfg.train.epochs = 3;
    cfg.samples.per_shape = 1000;
    let set = training_set(&cfg).unwrap();
    let a = train_prior(&cfg, &set, |_| {}).unwrap().to_bytes().unwrap();
    let b = train_prior(&cfg, &training_set(&cfg).unwrap(), |_| {}).unwrap().to_bytes().unwrap();
    assert_eq!(fnv1a64(&a), fnv1a64(&b));
    cfg.seed += 1;
    let c = train_prior(&cfg, &training_set(&cfg).unwrap(), |_| {}).unwrap().to_bytes().unwrap();
    assert_ne!(a, c);
}

#[test]
fn prior_files_round_trip_and_bad_files_are_clear_errors() {
    let (prior, _) = small_prior();
    let dir = std::env::temp_dir().join(format!("glassgrasp-prior-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("small.prior");
    prior.save(&path).unwrap();
    assert_eq!(&Prior::load(&path).unwrap(), prior);
    let bytes = std::fs::read(&path).unwrap();

    let missing = Prior::load(&dir.join("nope.prior")).unwrap_err().to_string();
    assert!(missing.contains("nope.prior"), "{missing}");

    let mut flipped = bytes.clone();
    let mid = flipped.len() / 2;
    flipped[mid] ^= 0x40;
    let e = Prior::from_bytes(&flipped, Path::new("x.prior")).unwrap_err().to_string();
    assert!(e.contains("checksum"), "{e}");

    let e = Prior::from_bytes(&bytes[..bytes.len() - 100], Path::new("x.prior")).unwrap_err().to_string();
    assert!(e.contains("x.prior"), "{e}");

    let e = Prior::from_bytes(b"PK\x03\x04 not a prior at all", Path::new("x.prior")).unwrap_err().to_string();
    assert!(e.contains("magic"), "{e}");

    // A header whose decoder shape does not match the payload (re-checksummed, so only the
    // mismatch is wrong).
    let mut other = prior.clone();
    other.config.decoder.hidden += 1;
    other.decoder = pipeline::complete::SdfDecoder::new(&other.config.decoder, 1).unwrap();
    let other_bytes = other.to_bytes().unwrap();
    let header_len = u32::from_le_bytes(other_bytes[8..12].try_into().unwrap()) as usize;
    let mut mismatched = other_bytes[..12 + header_len].to_vec();
    mismatched.extend_from_slice(&bytes[12 + u32::from_le_bytes(bytes[8..12].try_into().unwrap()) as usize..bytes.len() - 8]);
    let sum = fnv1a64(&mismatched);
    mismatched.extend_from_slice(&sum.to_le_bytes());
    let e = Prior::from_bytes(&mismatched, Path::new("x.prior")).unwrap_err().to_string();
    assert!(e.contains("payload"), "{e}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_observations_are_errors() {
    let (prior, _) = small_prior();
    let cfg = CompletionConfig { iterations: 5, ..Default::default() };
    let good = Observation {
        cloud: PointCloud::from_points(vec![Vec3::new(0.0, 0.0, 0.05)]),
        world_from_object: Pose::IDENTITY,
        d_max: 0.1,
    };
    let empty = Observation { cloud: PointCloud::default(), ..good.clone() };
    assert!(complete(prior, &empty, &cfg).unwrap_err().to_string().contains("empty"));
    for d_max in [0.0, -0.1, f32::NAN, f32::INFINITY] {
        let e = complete(prior, &Observation { d_max, ..good.clone() }, &cfg).unwrap_err().to_string();
        assert!(e.contains("α"), "{e}");
    }
    let nan = Observation { cloud: PointCloud::from_points(vec![Vec3::new(f32::NAN, 0.0, 0.0)]), ..good.clone() };
    assert!(complete(prior, &nan, &cfg).is_err());
}

#[test]
fn completion_is_invariant_to_the_world_pose() {
    let (prior, set) = small_prior();
    let cfg = CompletionConfig { iterations: 60, grid: GridConfig { cell: 0.02, coarse: 2 }, ..Default::default() };
    let view = PartialViewConfig { points: 800, truth_points: 100, ..Default::default() };
    let a = synthetic_observation(&set.shapes[1], Pose::IDENTITY, &view, 4).unwrap();
    let moved = Pose::new(Quat::from_rotation_z(1.1), Vec3::new(0.3, -0.2, 0.0));
    let b = Observation {
        cloud: PointCloud::from_points(a.observation.cloud.points.iter().map(|&p| moved.transform_point(p)).collect()),
        world_from_object: moved.mul(&a.observation.world_from_object),
        d_max: a.observation.d_max,
    };
    let ca = complete(prior, &a.observation, &cfg).unwrap();
    let cb = complete(prior, &b, &cfg).unwrap();
    for (x, y) in ca.code.iter().zip(&cb.code) {
        assert!((x - y).abs() < 1e-3, "codes differ: {:?} vs {:?}", ca.code, cb.code);
    }
    let mapped: Vec<Vec3> = ca.cloud.points.iter().map(|&p| moved.transform_point(p)).collect();
    let c = compare_surfaces(&mapped, &cb.cloud.points, &[]).unwrap();
    assert!(c.chamfer() < 1e-4, "Chamfer between the two completions {} mm", 1e3 * c.chamfer());
}

#[test]
fn completion_replaces_the_object_in_the_scene_cloud() {
    let scene = PointCloud {
        points: vec![Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::Z],
        colors: vec![Vec3::ONE, Vec3::new(0.2, 0.4, 0.6), Vec3::new(0.4, 0.6, 0.8), Vec3::ONE],
        normals: Vec::new(),
    };
    let done = PointCloud { points: vec![Vec3::splat(2.0); 5], normals: vec![Vec3::Z; 5], colors: Vec::new() };
    let out = substitute(&scene, &[1, 2], &done).unwrap();
    assert_eq!(out.len(), 2 + 5);
    assert!(out.has_colors());
    assert!((out.colors[2] - Vec3::new(0.3, 0.5, 0.7)).length() < 1e-6);
    assert!(substitute(&scene, &[9], &done).is_err());
}

/// The shipped prior (priors/mug.prior) on held-out mugs with 30 % and 60 % of the surface
/// removed: completion beats both the partial input and the mean shape.
#[test]
fn shipped_prior_completes_held_out_mugs() {
    let prior = shipped_prior();
    let shapes = prior.config.shapes.held_out_shapes("mug", 2, 11).unwrap();
    let cfg = CompletionConfig::default();
    for (i, (shape, removed)) in shapes.iter().zip([0.3, 0.6]).enumerate() {
        let view = PartialViewConfig { removed_fraction: removed, truth_points: 8000, ..Default::default() };
        let obj = synthetic_observation(shape, Pose::from_yaw(0.7 * i as f32, Vec3::new(0.1, 0.05, 0.0)), &view, 20 + i as u64)
            .unwrap();
        let taus = [0.005];
        let partial = obj.compare(&obj.observation.cloud.points, &taus).unwrap();
        let mean = obj.compare(&mean_shape(prior, &obj.observation, &cfg.grid).unwrap().cloud.points, &taus).unwrap();
        let done = obj.compare(&complete(prior, &obj.observation, &cfg).unwrap().cloud.points, &taus).unwrap();
        assert!(
            done.chamfer() < partial.chamfer() && done.chamfer() < mean.chamfer(),
            "{removed}: completed {} mm vs partial {} mm and mean shape {} mm",
            1e3 * done.chamfer(),
            1e3 * partial.chamfer(),
            1e3 * mean.chamfer()
        );
    }
}
