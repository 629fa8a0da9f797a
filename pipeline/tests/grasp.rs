//! The grasp predictor on clouds sampled from true meshes (`scenes`), with answers known from
//! geometry: antipodal grasps across a cup, collisions with the desk and a neighbour, empty and
//! too-wide grasps, the `.npy` output, bad inputs and thread-count determinism.
use glam::{Vec2, Vec3};
use pipeline::PointCloud;
use pipeline::grasp::{self, GraspConfig, GraspScene, Rejection, evaluate_candidate, rotation_from_approach};
use scenes::glassware::{CylindricalCup, Glassware};

/// Radius of the test cup, m: 60 mm across, so a grasp across it (70 mm with the 10 mm width
/// margin) opens to 80 mm on the approach, within the 2F-85's 85 mm stroke.
const R: f32 = 0.030;
const H: f32 = 0.1;

fn cup_mesh() -> scenes::TriMesh {
    Glassware::CylindricalCup(CylindricalCup { radius_bottom: R, radius_top: R, height: H, wall: 0.003, base: 0.008 }).mesh()
}

fn sampled(mesh: &scenes::TriMesh, n: usize, seed: u64) -> PointCloud {
    let (points, normals) = mesh.sample_surface(n, seed).into_iter().unzip();
    PointCloud { points, normals, colors: Vec::new() }
}

/// Desk-top points on a 4 mm grid within `half` of the origin, outside the disc of radius `hole`.
fn desk(half: f32, hole: f32) -> PointCloud {
    let n = (2.0 * half / 0.004) as i32;
    let mut pts = Vec::new();
    for i in 0..=n {
        for j in 0..=n {
            let p = Vec2::new(-half + 0.004 * i as f32, -half + 0.004 * j as f32);
            if p.length() > hole {
                pts.push(p.extend(0.0));
            }
        }
    }
    PointCloud::from_points(pts)
}

fn fast_config() -> GraspConfig {
    GraspConfig { seeds_per_object: 16, ..GraspConfig::default() }
}

#[test]
fn cup_gets_antipodal_grasps_across_the_diameter() {
    let cup = sampled(&cup_mesh(), 3000, 7);
    let scene = GraspScene::new(&[(1, &cup)], &desk(0.15, R)).unwrap();
    let pred = grasp::predict(&scene, &fast_config()).unwrap();
    assert!(pred.reason.is_none(), "{:?}", pred.reason);
    // The file is in rank order; the best score is among the first.
    let best = pred.grasps.iter().max_by(|a, b| a.score.total_cmp(&b.score)).unwrap();
    assert!(best.score >= 0.9, "best score {}", best.score);
    let good: Vec<_> = pred.grasps.iter().filter(|g| g.score >= 0.9).collect();
    assert!(good.len() >= 3, "{} grasps with score ≥ 0.9", good.len());
    assert!((best.mu_min - 0.1).abs() < 1e-6, "the best grasp needs μ = {}", best.mu_min);
    for g in &good {
        // μ_min ≤ 0.2: tan θ ≤ μ_min for both contacts, so the normals lie within atan μ_min
        // (≤ 11.3°) of the contact line, which runs along the closing axis.
        assert!((g.score - (1.1 - g.mu_min)).abs() < 1e-6 && g.mu_min <= 0.2 + 1e-6);
        let line = (g.contacts[1] - g.contacts[0]).normalize();
        let cone = g.mu_min.atan() + 0.1f32.to_radians();
        for n in g.contact_normals {
            assert!(n.dot(line).abs() >= cone.cos(), "normal {n} vs line {line}, μ_min {}", g.mu_min);
            // The contact line itself tilts off the closing axis within the 4 mm contact radius
            // of the fingertip line (up to atan(4 mm / 30 mm) ≈ 8° at this width), so the normal
            // stays within 32°.
            assert!(n.dot(g.closing()).abs() >= 32f32.to_radians().cos(), "normal {n} vs closing {}", g.closing());
        }
        assert!(g.width <= 0.085 + 1e-6);
    }
    // Some of them hold the cup across its diameter: width = 2r + margin, contacts either side of
    // the axis, closing horizontally.
    let across = good.iter().filter(|g| {
        (g.width - (2.0 * R + 0.01)).abs() < 0.004
            && (0.5 * (g.contacts[0] + g.contacts[1])).truncate().length() < 0.006
            && g.closing().z.abs() < 0.15
    });
    assert!(
        across.count() >= 1,
        "no diameter grasp among {:?}",
        good.iter().map(|g| (g.width, g.translation)).collect::<Vec<_>>()
    );
    // NMS: no two kept grasps within 3 cm and 30°.
    for (i, a) in pred.grasps.iter().enumerate() {
        for b in &pred.grasps[i + 1..] {
            let close = a.translation.distance(b.translation) < 0.03 && grasp::nms::rotation_angle(a, b) < 30f32.to_radians();
            assert!(!close, "near-duplicates survived NMS");
        }
    }
    let rep = &pred.objects[0];
    assert_eq!(rep.kept, pred.grasps.len());
    assert!(rep.candidates > rep.feasible && rep.feasible >= rep.kept as u64);
}

/// A horizontal grasp from −x through the cup's axis at height `z`: closing along y, fingertips
/// on the axis, so that graspnetAPI's fingertip line is a diameter.
fn side_grasp(scene: &GraspScene, z: f32, cfg: &GraspConfig) -> Result<grasp::Grasp, Rejection> {
    evaluate_candidate(scene, 1, Vec3::new(-R, 0.0, z), rotation_from_approach(Vec3::X, 0.0), R, cfg)
}

#[test]
fn collisions_with_desk_and_neighbours_and_empty_grasps_are_rejected() {
    let cfg = fast_config();
    let cup = sampled(&cup_mesh(), 3000, 3);
    let table = desk(0.15, R);
    let scene = GraspScene::new(&[(1, &cup)], &table).unwrap();
    let ok = side_grasp(&scene, 0.05, &cfg).expect("a grasp across the middle of the cup is feasible");
    assert!((ok.width - (2.0 * R + 0.01)).abs() < 0.003, "width {}", ok.width);
    assert!(ok.score >= 0.9);
    assert!(ok.translation.y.abs() < 0.003 && ok.translation.x == -R, "centred on the axis along y only: {}", ok.translation);
    // The fingers reach 10 mm below the grasp point: at z = 4 mm they pass through the desk.
    assert_eq!(side_grasp(&scene, 0.004, &cfg), Err(Rejection::Collision));
    // A box standing where the right finger goes (y ∈ [39, 60] mm) is hit.
    let obstacle = scenes::scene::box_mesh(Vec3::new(0.0, 0.05, 0.05), Vec3::new(0.02, 0.011, 0.05));
    let boxc = sampled(&obstacle, 2000, 5);
    let crowded = GraspScene::new(&[(1, &cup), (2, &boxc)], &table).unwrap();
    assert_eq!(side_grasp(&crowded, 0.05, &cfg), Err(Rejection::Collision));
    // In empty space there is nothing between the fingers.
    let far = evaluate_candidate(&scene, 1, Vec3::new(0.5, 0.5, 0.3), rotation_from_approach(Vec3::NEG_Z, 0.3), 0.02, &cfg);
    assert_eq!(far, Err(Rejection::Empty));
    // A 10 cm box across is wider than the 2F-85 opens.
    let wide = sampled(&scenes::scene::box_mesh(Vec3::new(0.0, 0.0, 0.05), Vec3::new(0.05, 0.05, 0.05)), 3000, 9);
    let wscene = GraspScene::new(&[(1, &wide)], &table).unwrap();
    let r = evaluate_candidate(&wscene, 1, Vec3::new(-0.05, 0.0, 0.05), rotation_from_approach(Vec3::X, 0.0), 0.03, &cfg);
    assert_eq!(r, Err(Rejection::TooWide));
}

#[test]
fn grasp_files_parse_as_17_columns_with_orthonormal_rotations() {
    let cup = sampled(&cup_mesh(), 2000, 11);
    let scene = GraspScene::new(&[(4, &cup)], &desk(0.12, R)).unwrap();
    let cfg = GraspConfig { seeds_per_object: 8, top_k: 10, ..GraspConfig::default() };
    let pred = grasp::predict(&scene, &cfg).unwrap();
    assert!(!pred.grasps.is_empty());
    let dir = std::env::temp_dir().join(format!("gg-grasp-io-{}", std::process::id()));
    grasp::io::write_prediction(&dir, &pred).unwrap();
    let arr = grasp::npy::read_npy(&dir.join("grasps.npy")).unwrap();
    assert_eq!((arr.rows, arr.cols), (pred.grasps.len(), 17));
    for i in 0..arr.rows {
        let r = arr.row(i);
        let m = glam::DMat3::from_cols_array(&[r[4], r[7], r[10], r[5], r[8], r[11], r[6], r[9], r[12]]);
        assert!((m.transpose() * m - glam::DMat3::IDENTITY).abs_diff_eq(glam::DMat3::ZERO, 1e-5));
        assert!((m.determinant() - 1.0).abs() < 1e-5);
        assert!(r[0] > 0.0 && r[0] <= 1.0 && r[1] > 0.0 && r[1] <= 0.085 + 1e-9);
        assert_eq!(r[16], 4.0);
    }
    let back = grasp::io::read_grasps_npy(&dir.join("grasps.npy")).unwrap();
    assert_eq!(back.len(), pred.grasps.len());
    assert_eq!(back[0].translation, pred.grasps[0].translation);
    let (json, file) = grasp::io::read_grasps_json(&dir.join("grasps.json")).unwrap();
    assert_eq!(json, pred.grasps);
    assert_eq!(file.columns.len(), 17);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn empty_tiny_and_bad_inputs_give_reasons_or_errors() {
    let cfg = fast_config();
    let nothing = grasp::predict(&GraspScene::new(&[], &desk(0.05, 0.0)).unwrap(), &cfg).unwrap();
    assert!(nothing.grasps.is_empty() && nothing.reason.is_some());
    let few = sampled(&cup_mesh(), 5, 1);
    let p = grasp::predict(&GraspScene::new(&[(1, &few)], &PointCloud::default()).unwrap(), &cfg).unwrap();
    assert!(p.grasps.is_empty());
    assert!(p.objects[0].reason.as_deref().unwrap_or("").contains("only 5 points"));
    assert!(p.reason.is_some());
    let bare = PointCloud::from_points(vec![Vec3::ZERO; 3]);
    assert!(GraspScene::new(&[(grasp::BACKGROUND, &few)], &bare).is_err(), "reserved id");
    // A cloud without normals gets PCA normals.
    let no_normals = PointCloud::from_points(sampled(&cup_mesh(), 200, 2).points);
    let est = GraspScene::new(&[(0, &no_normals)], &bare).unwrap();
    assert!(est.normals[..200].iter().all(|n| (n.length() - 1.0).abs() < 1e-3));
    assert!(GraspScene::new(&[(1, &few), (1, &few)], &bare).is_err(), "duplicate ids");
    let mut nan = few.clone();
    nan.points[2].x = f32::NAN;
    assert!(GraspScene::new(&[(1, &nan)], &bare).is_err());
    let scene = GraspScene::new(&[(1, &few)], &bare).unwrap();
    for bad in [
        GraspConfig { views: 0, ..cfg.clone() },
        GraspConfig { depths: vec![0.07], ..cfg.clone() },
        GraspConfig { mu_grid: vec![0.5, 0.2], ..cfg.clone() },
        GraspConfig { width_margin: -0.01, ..cfg.clone() },
        GraspConfig { gripper: grasp::Gripper { max_width: 0.0, ..grasp::Gripper::default() }, ..cfg.clone() },
    ] {
        assert!(grasp::predict(&scene, &bad).is_err(), "{bad:?} accepted");
    }
}

#[test]
fn prediction_does_not_depend_on_thread_count() {
    let cup = sampled(&cup_mesh(), 1500, 21);
    let scene = GraspScene::new(&[(1, &cup)], &desk(0.1, R)).unwrap();
    let cfg = GraspConfig { seeds_per_object: 6, ..GraspConfig::default() };
    let run = |threads| {
        rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap().install(|| grasp::predict(&scene, &cfg).unwrap())
    };
    assert_eq!(run(1), run(3));
}

#[test]
fn the_executed_gripper_must_pass_its_whole_approach() {
    let cfg = fast_config();
    let cup = sampled(&cup_mesh(), 3000, 3);
    let table = desk(0.15, R);
    // A 2 cm cube 16–18 cm behind the grasp point, on the approach line at z = 4 cm: clear of
    // the row's fingers and palm (which end 3 cm behind it), but in the path of the 2F-85's
    // Ø 75 mm base on its 10 cm approach.
    let cube = sampled(&scenes::scene::box_mesh(Vec3::new(-0.2, 0.0, 0.04), Vec3::splat(0.01)), 600, 5);
    let scene = GraspScene::new(&[(1, &cup), (2, &cube)], &table).unwrap();
    assert_eq!(side_grasp(&scene, 0.05, &cfg), Err(Rejection::ApproachCollision));
    let clear = GraspScene::new(&[(1, &cup)], &table).unwrap();
    let ok = side_grasp(&clear, 0.05, &cfg).expect("nothing on the approach");
    assert!(grasp::executable(&clear, &ok, &cfg));
    // Low on the cup (z = 3 cm) the base (radius 37.5 mm + 3 mm clearance) would scrape the
    // desk: rejected by the desk plane even where the cloud has no desk points.
    let bare = GraspScene::new(&[(1, &cup)], &PointCloud::default()).unwrap();
    assert!(side_grasp(&bare, 0.03, &cfg).is_ok());
    let on_desk = bare.with_support(Vec3::Z, 0.0).unwrap();
    assert_eq!(side_grasp(&on_desk, 0.03, &cfg), Err(Rejection::ApproachCollision));
    assert!(side_grasp(&on_desk, 0.05, &cfg).is_ok());
    // Every predicted grasp is executable, and the wide preshape is never beyond the stroke.
    let pred = grasp::predict(&scene, &cfg).unwrap();
    assert!(!pred.grasps.is_empty());
    for g in &pred.grasps {
        assert!(grasp::executable(&scene, g, &cfg));
        assert!(g.width as f64 + grasp::robotiq::PRESHAPE_MARGIN <= grasp::robotiq::STROKE + 1e-9);
    }
    assert!(pred.objects[0].rejected.approach_collision > 0, "{:?}", pred.objects[0].rejected);
}
