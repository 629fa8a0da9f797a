//! Segmentation and pose estimation on synthetic clouds sampled from the true meshes of resolved
//! scenes, with noise, outliers and holes (see `segment_support`).
mod segment_support;

use glam::{Vec2, Vec3};
use pipeline::PipelineError;
use pipeline::pose::{PoseConfig, SymmetryClass, angle_difference, estimate_pose};
use pipeline::segment::{DropReason, SegmentConfig, segment_scene};
use scenes::spec::ObjectSpec;
use scenes::{Glassware, ResolvedScene, SceneSpec, Shape};
use segment_support::{SynthConfig, iou_per_object, synthesize};
use std::f32::consts::TAU;

fn object_spec(kind: &str, position: [f32; 2], yaw_deg: f32) -> ObjectSpec {
    ObjectSpec {
        kind: kind.into(),
        count: 1,
        ior: None,
        absorption: None,
        position: Some(position),
        yaw_deg: Some(yaw_deg),
        liquid: None,
    }
}

fn default_scene() -> ResolvedScene {
    SceneSpec::load("default").unwrap().resolve().unwrap()
}

#[test]
fn default_scene_plane_objects_and_classes() {
    let scene = default_scene();
    let synth = synthesize(&scene, &SynthConfig::default(), &|_, _, _| true);
    let seg = segment_scene(&synth.cloud, &SegmentConfig::default()).unwrap();
    // Desk plane z = 0 with normal +z.
    let angle = seg.plane.normal.dot(Vec3::Z).clamp(-1.0, 1.0).acos().to_degrees();
    assert!(angle < 0.5, "normal off by {angle}°");
    assert!(seg.plane.offset.abs() < 0.001, "offset {}", seg.plane.offset);
    // Every object found once, with IoU ≥ 0.9.
    assert_eq!(seg.segments.len(), scene.objects.len(), "dropped: {:?}", seg.dropped);
    let ious = iou_per_object(&scene, &synth, &seg);
    let mut used = Vec::new();
    for (obj, (id, s, iou)) in scene.objects.iter().zip(&ious) {
        assert!(*iou >= 0.9, "{} (id {id}): IoU {iou}", obj.name);
        used.push(s.unwrap());
    }
    used.sort();
    used.dedup();
    assert_eq!(used.len(), scene.objects.len());
    // Classes and poses of the glass objects.
    let pc = PoseConfig::default();
    for (obj, (_, s, _)) in scene.objects.iter().zip(&ious) {
        let segment = &seg.segments[s.unwrap()];
        let pose = estimate_pose(segment, &seg.plane, &pc).unwrap();
        let centre_err = pose.position.truncate().distance(obj.world_from_object.translation.truncate());
        let yaw_true = {
            let x = obj.world_from_object.rotation * Vec3::X;
            x.y.atan2(x.x)
        };
        match obj.shape {
            Shape::Glass { glass: Glassware::CylindricalCup(_) } | Shape::Glass { glass: Glassware::WineGlass(_) } => {
                assert_eq!(pose.class, SymmetryClass::Revolute, "{}", obj.name);
                assert!(centre_err < 0.003, "{}: centre off by {centre_err}", obj.name);
            }
            Shape::Glass { glass: Glassware::Mug(m) } => {
                assert_eq!(pose.class, SymmetryClass::KeyRegion, "{}", obj.name);
                let err = angle_difference(pose.yaw.unwrap(), yaw_true, TAU).to_degrees();
                assert!(err < 5.0, "mug yaw off by {err}°");
                assert!((pose.height - m.height).abs() < 0.002);
            }
            Shape::Glass { glass: Glassware::PrismaticCup(c) } => {
                assert_eq!(pose.class, SymmetryClass::Prismatic { sides: c.sides }, "{}", obj.name);
                let period = TAU / c.sides as f32;
                let err = angle_difference(pose.yaw.unwrap(), yaw_true, period).to_degrees();
                assert!(err < 5.0, "prismatic yaw off by {err}° (mod {}°)", period.to_degrees());
            }
            Shape::Box { half_extents } if (half_extents.x - half_extents.y).abs() > 0.005 => {
                // An elongated rectangle is neither round nor a regular polygon.
                assert_eq!(pose.class, SymmetryClass::Irregular, "{}", obj.name);
            }
            _ => {}
        }
        // Canonical frame: the base centre maps to the origin, the top to h_std on z.
        let top = pose.position + pose.up * pose.height;
        assert!((pose.to_canonical(top) - Vec3::Z * pc.h_std).length() < 1e-4);
        assert!(pose.to_canonical(pose.position).length() < 1e-5);
    }
}

#[test]
fn mug_pose_with_thirty_percent_of_the_body_removed() {
    for (k, yaw_deg) in [17.0f32, 133.0, 251.0].into_iter().enumerate() {
        let mut spec = SceneSpec::load("tiny").unwrap();
        spec.objects = vec![object_spec("mug", [0.02, -0.01], yaw_deg), object_spec("cylindrical_cup", [-0.1, 0.07], 0.0)];
        spec.seed = 40 + k as u64;
        let scene = spec.resolve().unwrap();
        let mug = &scene.objects[0];
        let Shape::Glass { glass: Glassware::Mug(m) } = mug.shape else { panic!("not a mug") };
        // Remove a 108° sector of the body (walls, rim and bottom: 30 % of its surface), away
        // from the handle.
        let hole = |o: &scenes::SceneObject, p: Vec3, _n: Vec3| {
            if o.id != mug.id || p.truncate().length() > m.radius + 1e-4 {
                return true;
            }
            let a = p.y.atan2(p.x);
            angle_difference(a, 150f32.to_radians(), TAU) > 54f32.to_radians()
        };
        let cfg = SynthConfig { desk_half: Vec2::new(0.2, 0.18), seed: 100 + k as u64, ..Default::default() };
        let synth = synthesize(&scene, &cfg, &hole);
        let seg = segment_scene(&synth.cloud, &SegmentConfig::default()).unwrap();
        let ious = iou_per_object(&scene, &synth, &seg);
        assert!(ious[0].2 >= 0.9, "mug IoU {}", ious[0].2);
        let pose = estimate_pose(&seg.segments[ious[0].1.unwrap()], &seg.plane, &PoseConfig::default()).unwrap();
        assert_eq!(pose.class, SymmetryClass::KeyRegion);
        let err = angle_difference(pose.yaw.unwrap(), yaw_deg.to_radians(), TAU).to_degrees();
        assert!(err < 5.0, "yaw {yaw_deg}°: off by {err}°");
        let centre_err = pose.position.truncate().distance(mug.world_from_object.translation.truncate());
        assert!(centre_err < 0.003, "yaw {yaw_deg}°: centre off by {centre_err} m");
        assert!((pose.height - m.height).abs() < 0.002, "height {} vs {}", pose.height, m.height);
        assert!((pose.alpha - 0.1 / pose.height).abs() < 1e-6);
        // The canonical frame puts the handle along +x: the mean protrusion has positive x.
        let handle: Vec<Vec3> = seg.segments[ious[0].1.unwrap()]
            .cloud
            .points
            .iter()
            .map(|p| pose.to_canonical(*p))
            .filter(|q| q.truncate().length() > pose.alpha * (m.radius + 0.008))
            .collect();
        let mean = handle.iter().copied().sum::<Vec3>() / handle.len() as f32;
        assert!(mean.x > 0.0 && mean.y.abs() < 0.2 * mean.x, "{mean}");
    }
}

/// A glass whose cloud has a 16 mm gap through its axis (a NeRF's glass often shows only two
/// arcs of its wall) grows as two halves whose centroids lie far apart; they stand on one ring,
/// so they are merged, and its neighbour 10 cm away is not.
#[test]
fn a_glass_split_into_two_halves_is_one_segment_and_its_neighbour_another() {
    let mut spec = SceneSpec::load("tiny").unwrap();
    spec.objects = vec![object_spec("cylindrical_cup", [-0.05, 0.0], 0.0), object_spec("cylindrical_cup", [0.05, 0.0], 0.0)];
    let scene = spec.resolve().unwrap();
    let split = scene.objects[0].id;
    let gap = |o: &scenes::SceneObject, p: Vec3, _n: Vec3| o.id != split || p.x.abs() > 0.008;
    let cfg = SynthConfig { desk_half: Vec2::new(0.2, 0.15), ..Default::default() };
    let synth = synthesize(&scene, &cfg, &gap);
    let seg = segment_scene(&synth.cloud, &SegmentConfig::default()).unwrap();
    let ious = iou_per_object(&scene, &synth, &seg);
    for (obj, (_, s, iou)) in scene.objects.iter().zip(&ious) {
        assert!(s.is_some() && *iou >= 0.9, "{}: IoU {iou}", obj.name);
    }
    assert_eq!(seg.segments.len(), 2, "segments {:?}", seg.segments.iter().map(|s| s.features.points).collect::<Vec<_>>());
}

#[test]
fn bad_inputs_give_typed_results() {
    let cfg = SegmentConfig::default();
    assert!(matches!(segment_scene(&pipeline::PointCloud::default(), &cfg), Err(PipelineError::EmptyCloud { .. })));
    // A uniformly filled box holds no plane.
    let volume: Vec<Vec3> = (0..20_000u64)
        .map(|i| {
            Vec3::new(scenes::rng::uniform(1, &[i, 0]), scenes::rng::uniform(1, &[i, 1]), scenes::rng::uniform(1, &[i, 2])) * 0.3
        })
        .collect();
    assert!(matches!(segment_scene(&pipeline::PointCloud::from_points(volume), &cfg), Err(PipelineError::NoPlane { .. })));
    // A bare desk, with outliers: a plane and no objects.
    let mut spec = SceneSpec::load("tiny").unwrap();
    spec.objects.clear();
    let scene = spec.resolve().unwrap();
    let synth = synthesize(&scene, &SynthConfig { desk_half: Vec2::new(0.15, 0.1), ..Default::default() }, &|_, _, _| true);
    let seg = segment_scene(&synth.cloud, &cfg).unwrap();
    assert!(seg.segments.is_empty());
    assert!(seg.plane.normal.z > 0.9999);
    // A floating ball above the desk is dropped for lack of desk contact.
    let mut cloud = synth.cloud.clone();
    for i in 0..3000u64 {
        let z = scenes::rng::uniform(2, &[i, 0]) * 2.0 - 1.0;
        let t = scenes::rng::uniform(2, &[i, 1]) * TAU;
        let s = (1.0 - z * z).sqrt();
        cloud.points.push(Vec3::new(0.02 + 0.03 * s * t.cos(), 0.03 * s * t.sin(), 0.12 + 0.03 * z));
    }
    let seg = segment_scene(&cloud, &cfg).unwrap();
    assert!(seg.segments.is_empty());
    assert!(seg.dropped.iter().any(|d| d.reason == DropReason::NoDeskContact && d.points >= 2900), "{:?}", seg.dropped);
    // Too few points for a pose.
    let tiny = pipeline::segment::Segment {
        id: 0,
        indices: vec![0, 1],
        cloud: pipeline::PointCloud::from_points(vec![Vec3::ZERO, Vec3::X]),
        footprint: vec![Vec2::ZERO, Vec2::X],
        heights: vec![0.01, 0.02],
        features: pipeline::segment::shape_features(&[Vec2::ZERO, Vec2::X], &[0.01, 0.02], 0.0),
    };
    assert!(matches!(estimate_pose(&tiny, &seg.plane, &PoseConfig::default()), Err(PipelineError::TooFewPoints { .. })));
}

#[test]
fn an_object_seen_only_from_above_stands_in_its_shadow() {
    // A top-down camera sees a box's lid 8 cm above the desk and no walls; under the lid the
    // desk is hidden. The lid is an object; the same lid over visible desk (fog) is dropped.
    let mut spec = SceneSpec::load("tiny").unwrap();
    spec.objects.clear();
    let scene = spec.resolve().unwrap();
    let synth = synthesize(&scene, &SynthConfig { desk_half: Vec2::new(0.15, 0.1), ..Default::default() }, &|_, _, _| true);
    let (lo, hi) = (Vec2::new(-0.03, -0.02), Vec2::new(0.03, 0.02));
    let under = |p: Vec3| p.x >= lo.x && p.x <= hi.x && p.y >= lo.y && p.y <= hi.y;
    let lid: Vec<Vec3> =
        (0..=60).flat_map(|i| (0..=40).map(move |j| Vec3::new(lo.x + 0.001 * i as f32, lo.y + 0.001 * j as f32, 0.08))).collect();
    let cfg = SegmentConfig::default();
    let mut shadowed = pipeline::PointCloud::from_points(synth.cloud.points.iter().copied().filter(|p| !under(*p)).collect());
    shadowed.points.extend(&lid);
    let seg = segment_scene(&shadowed, &cfg).unwrap();
    assert_eq!(seg.segments.len(), 1, "dropped: {:?}", seg.dropped);
    assert_eq!(seg.segments[0].indices.len(), lid.len());
    let mut fog = synth.cloud.clone();
    fog.points.extend(&lid);
    let seg = segment_scene(&fog, &cfg).unwrap();
    assert!(seg.segments.is_empty());
    assert!(seg.dropped.iter().any(|d| d.reason == DropReason::NoDeskContact && d.points == lid.len()), "{:?}", seg.dropped);
}

/// A NeRF's haze over the desk (points from 5 to 14 mm above it, everywhere) joins every object
/// through its base when the bases take part in the growth; kept out of it (the default
/// `base_height` of 15 mm), every object is found alone, the haze under its footprint joining it
/// (under a box's lid too).
#[test]
fn haze_over_the_desk_does_not_join_the_objects() {
    let scene = default_scene();
    let mut synth = synthesize(&scene, &SynthConfig { outlier_fraction: 0.0, ..Default::default() }, &|_, _, _| true);
    let half = SynthConfig::default().desk_half;
    for i in 0..20_000u64 {
        let u = |d: u64| scenes::rng::uniform(77, &[i, d]);
        synth.cloud.points.push(Vec3::new((2.0 * u(0) - 1.0) * half.x, (2.0 * u(1) - 1.0) * half.y, 0.005 + 0.009 * u(2)));
        synth.labels.push(0);
    }
    let old = SegmentConfig { base_height: 0.0, contact_height: 0.02, ..Default::default() };
    let merged = segment_scene(&synth.cloud, &old).unwrap();
    let worst = |seg: &pipeline::segment::Segmentation| {
        iou_per_object(&scene, &synth, seg).iter().map(|(_, _, iou)| *iou).fold(1.0f32, f32::min)
    };
    assert!(worst(&merged) < 0.5, "the haze joined objects: worst IoU {}", worst(&merged));
    let seg = segment_scene(&synth.cloud, &SegmentConfig::default()).unwrap();
    let ious = iou_per_object(&scene, &synth, &seg);
    for (obj, (_, s, iou)) in scene.objects.iter().zip(&ious) {
        assert!(s.is_some() && *iou >= 0.8, "{}: IoU {iou}", obj.name);
    }
    let mut used: Vec<usize> = ious.iter().filter_map(|(_, s, _)| *s).collect();
    used.sort();
    used.dedup();
    assert_eq!(used.len(), scene.objects.len(), "one segment per object");
}
