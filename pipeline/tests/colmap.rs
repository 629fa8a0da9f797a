//! The COLMAP baseline's file formats and runner: camera model round trip, points3D parsing (text
//! and binary, written here per COLMAP's documented format), the missing-program and failing-program
//! errors (with a stand-in script), and one end-to-end run of the real `colmap` on a synthetic
//! textured scene, skipped with a printed reason when `colmap` is not installed (set
//! `GLASSGRASP_REQUIRE_COLMAP=1` to make its absence a failure, as CI should where it installs it).
use glam::{DVec3, Mat3, Vec3};
use pipeline::PipelineError;
use pipeline::colmap::{self, ColmapModel, ColmapOptions, ImageIds, Progress};
use scenes::frame::TransformsJson;
use scenes::{Camera, Rig};
use std::path::{Path, PathBuf};

fn temp_dir(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("gg-colmap-{tag}-{}", std::process::id()));
    std::fs::remove_dir_all(&dir).ok();
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn rig() -> Vec<Camera> {
    let mut cams: Vec<Camera> = scenes::camera::orbit_positions(5, 0.6, 0.3, 1.2, Vec3::new(0.0, 0.0, 0.05), 0.4)
        .iter()
        .enumerate()
        .map(|(i, &eye)| Camera::look_at(format!("view_{i:03}"), 320, 240, 0.8, eye, Vec3::new(0.02, -0.01, 0.05)))
        .collect();
    // One camera with its own intrinsics and one looking straight down.
    cams[3].fx = 301.25;
    cams[3].cy = 118.5;
    cams.push(Camera::look_at("top", 320, 240, 0.8, Vec3::new(0.0, 0.0, 1.0), Vec3::ZERO));
    cams
}

fn ids_for(cams: &[Camera]) -> Vec<ImageIds> {
    // Ids as COLMAP might assign them: not in our order; camera 2 shared by all but view_003.
    cams.iter()
        .enumerate()
        .map(|(i, c)| ImageIds {
            image_id: (cams.len() - i) as u32 + 10,
            camera_id: if c.name == "view_003" { 7 } else { 2 },
            name: format!("images/{}.png", c.name),
        })
        .collect()
}

fn assert_same_camera(a: &Camera, b: &Camera) {
    assert_eq!((a.name.as_str(), a.width, a.height), (b.name.as_str(), b.width, b.height));
    assert_eq!((a.fx, a.fy, a.cx, a.cy), (b.fx, b.fy, b.cx, b.cy), "{}", a.name);
    let ra = Mat3::from_quat(a.world_from_camera.rotation);
    let rb = Mat3::from_quat(b.world_from_camera.rotation);
    assert!(ra.abs_diff_eq(rb, 1e-6), "{}: rotation {ra:?} vs {rb:?}", a.name);
    let dt = (a.world_from_camera.translation - b.world_from_camera.translation).abs().max_element();
    assert!(dt <= 1e-6, "{}: translation differs by {dt}", a.name);
}

#[test]
fn camera_model_round_trip_is_the_identity() {
    let dir = temp_dir("roundtrip");
    // Through transforms.json first, as the runner does: OpenGL file → OpenCV cameras → COLMAP.
    let aabb = [Vec3::splat(-0.3), Vec3::splat(0.3)];
    let tj_path = dir.join("transforms.json");
    TransformsJson::from_rig(&Rig { name: "r".into(), cameras: rig() }, aabb).write(&tj_path).unwrap();
    let cams = TransformsJson::load(&tj_path).unwrap().cameras();
    let ids = ids_for(&cams);
    let model = ColmapModel::from_cameras(&cams, &ids).unwrap();
    assert_eq!(model.cameras.len(), 2, "two distinct intrinsics → two COLMAP cameras");
    model.write_text(&dir.join("model")).unwrap();
    for f in ["cameras.txt", "images.txt", "points3D.txt"] {
        assert!(dir.join("model").join(f).is_file(), "{f} written");
    }
    let back = ColmapModel::read_text(&dir.join("model")).unwrap();
    assert_eq!(back.cameras, model.cameras);
    assert_eq!(back.images.len(), model.images.len());
    for (a, b) in back.images.iter().zip(&model.images) {
        assert_eq!((a.image_id, a.camera_id, &a.name), (b.image_id, b.camera_id, &b.name));
    }
    let round = back.to_cameras().unwrap();
    assert_eq!(round.len(), cams.len());
    for (a, b) in round.iter().zip(&cams) {
        assert_same_camera(a, b);
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn images_txt_holds_the_world_to_camera_pose_colmap_expects() {
    // A camera 1 m above the origin looking straight down: OpenCV axes x = +x, y = −y, z = −z, i.e.
    // a half turn about x. COLMAP stores world→camera: q = ±(w 0, x 1, y 0, z 0), t = −R·C = (0, 0, 1).
    let dir = temp_dir("known-pose");
    let cam = Camera::look_at("top", 64, 48, 0.8, Vec3::new(0.0, 0.0, 1.0), Vec3::ZERO);
    let ids = [ImageIds { image_id: 1, camera_id: 1, name: "top.png".into() }];
    ColmapModel::from_cameras(&[cam], &ids).unwrap().write_text(&dir).unwrap();
    let text = std::fs::read_to_string(dir.join("images.txt")).unwrap();
    let lines: Vec<&str> = text.lines().filter(|l| !l.starts_with('#')).collect();
    assert_eq!(lines.len(), 2, "one pose line and one empty POINTS2D line: {text:?}");
    assert_eq!(lines[1], "");
    let f: Vec<&str> = lines[0].split_whitespace().collect();
    assert_eq!((f[0], f[8], f[9]), ("1", "1", "top.png"));
    let v: Vec<f64> = f[1..8].iter().map(|s| s.parse().unwrap()).collect();
    assert!(v[0].abs() < 1e-6 && (v[1].abs() - 1.0).abs() < 1e-6 && v[2].abs() < 1e-6 && v[3].abs() < 1e-6, "{v:?}");
    assert!((DVec3::new(v[4], v[5], v[6]) - DVec3::new(0.0, 0.0, 1.0)).length() < 1e-6, "{v:?}");
    let cams = std::fs::read_to_string(dir.join("cameras.txt")).unwrap();
    let line = cams.lines().find(|l| !l.starts_with('#')).unwrap();
    let f: Vec<&str> = line.split_whitespace().collect();
    assert_eq!(&f[..4], &["1", "PINHOLE", "64", "48"]);
    assert_eq!(f[6..].iter().map(|s| s.parse::<f64>().unwrap()).collect::<Vec<_>>(), vec![32.0, 24.0]);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn inconsistent_ids_are_rejected() {
    let cams = rig();
    let mut ids = ids_for(&cams);
    ids[3].camera_id = 2; // view_003 has other intrinsics than the other users of camera 2
    let err = ColmapModel::from_cameras(&cams, &ids).unwrap_err();
    assert!(matches!(err, PipelineError::Invalid { .. }) && err.to_string().contains("camera id 2"), "{err}");
    let mut ids = ids_for(&cams);
    ids[1].image_id = ids[0].image_id;
    assert!(ColmapModel::from_cameras(&cams, &ids).is_err(), "duplicate image id");
    assert!(ColmapModel::from_cameras(&cams, &ids_for(&cams)[1..]).is_err(), "one id entry missing");
}

const POINTS3D_TXT: &str = "# 3D point list with one line of data per point:
#   POINT3D_ID, X, Y, Z, R, G, B, ERROR, TRACK[] as (IMAGE_ID, POINT2D_IDX)
# Number of points: 2, mean track length: 2.5
7 0.125 -0.5 0.03125 255 0 188 0.75 1 12 2 40 5 3
12 -1.5 2 3.25 10 20 30 1.25 3 0 4 9
";

#[test]
fn points3d_text_is_parsed_into_a_world_cloud() {
    let dir = temp_dir("points-txt");
    std::fs::write(dir.join("points3D.txt"), POINTS3D_TXT).unwrap();
    let pts = colmap::read_points3d(&dir).unwrap();
    assert_eq!(pts.len(), 2);
    assert_eq!((pts[0].id, pts[0].track_length, pts[0].color), (7, 3, [255, 0, 188]));
    assert_eq!(pts[0].position, DVec3::new(0.125, -0.5, 0.03125));
    assert_eq!((pts[1].id, pts[1].track_length, pts[1].error), (12, 2, 1.25));
    let cloud = colmap::points_to_cloud(&pts);
    assert_eq!(cloud.points, vec![Vec3::new(0.125, -0.5, 0.03125), Vec3::new(-1.5, 2.0, 3.25)]);
    // sRGB 255 → 1, 0 → 0, 188 → ≈ 0.5 linear.
    let c = cloud.colors[0];
    assert!((c.x - 1.0).abs() < 1e-6 && c.y == 0.0 && (c.z - 0.5).abs() < 0.005, "{c:?}");

    std::fs::write(dir.join("points3D.txt"), "3 0 0 0 1 2 3 0.5 1\n").unwrap();
    let err = colmap::read_points3d(&dir).unwrap_err();
    assert!(err.to_string().contains("line 1"), "odd track entries: {err}");
    std::fs::write(dir.join("points3D.txt"), "3 0 zero 0 1 2 3 0.5\n").unwrap();
    assert!(colmap::read_points3d(&dir).unwrap_err().to_string().contains("zero"));
    std::fs::remove_dir_all(&dir).ok();
}

/// A COLMAP 3D point: id, position, colour, error, track of (image id, point2D index).
type Point3d = (u64, [f64; 3], [u8; 3], f64, Vec<(u32, u32)>);

/// Encodes points as COLMAP's `points3D.bin` (little endian; `u64` count, then per point `u64`
/// id, 3 `f64`, 3 `u8`, `f64` error, `u64` track length, (`u32`, `u32`) pairs).
fn points3d_bin(points: &[Point3d]) -> Vec<u8> {
    let mut b = (points.len() as u64).to_le_bytes().to_vec();
    for (id, xyz, rgb, err, track) in points {
        b.extend(id.to_le_bytes());
        xyz.iter().for_each(|v| b.extend(v.to_le_bytes()));
        b.extend(rgb);
        b.extend(err.to_le_bytes());
        b.extend((track.len() as u64).to_le_bytes());
        for (img, idx) in track {
            b.extend(img.to_le_bytes());
            b.extend(idx.to_le_bytes());
        }
    }
    b
}

#[test]
fn points3d_binary_is_parsed_and_preferred_over_text() {
    let dir = temp_dir("points-bin");
    std::fs::write(dir.join("points3D.txt"), POINTS3D_TXT).unwrap();
    let bytes = points3d_bin(&[
        (1, [0.1, 0.2, 0.3], [1, 2, 3], 0.5, vec![(1, 0), (2, 5)]),
        (9, [-0.25, 0.0, 1e-3], [200, 100, 0], 2.0, vec![(1, 1), (3, 7), (4, 2), (5, 8)]),
        (10, [4.0, 5.0, 6.0], [0, 0, 0], 0.0, vec![]),
    ]);
    std::fs::write(dir.join("points3D.bin"), &bytes).unwrap();
    let pts = colmap::read_points3d(&dir).unwrap();
    assert_eq!(pts.iter().map(|p| p.id).collect::<Vec<_>>(), vec![1, 9, 10], "binary file wins over text");
    assert_eq!(pts[1].position, DVec3::new(-0.25, 0.0, 1e-3));
    assert_eq!((pts[1].color, pts[1].error, pts[1].track_length), ([200, 100, 0], 2.0, 4));
    assert_eq!(pts[2].track_length, 0);

    // Truncated inside the last point, and a count the file cannot hold.
    let path = dir.join("points3D.bin");
    std::fs::write(&path, &bytes[..bytes.len() - 3]).unwrap();
    assert!(matches!(colmap::read_points3d_binary(&path), Err(PipelineError::Parse { .. })));
    let mut huge = bytes.clone();
    huge[..8].copy_from_slice(&u64::MAX.to_le_bytes());
    std::fs::write(&path, &huge).unwrap();
    assert!(colmap::read_points3d_binary(&path).unwrap_err().to_string().contains("does not fit"));
    let mut long_track = bytes.clone();
    long_track[8 + 8 + 24 + 3 + 8..8 + 8 + 24 + 3 + 8 + 8].copy_from_slice(&1_000_000u64.to_le_bytes());
    std::fs::write(&path, &long_track).unwrap();
    assert!(colmap::read_points3d_binary(&path).unwrap_err().to_string().contains("track length"));
    std::fs::remove_dir_all(&dir).ok();
}

/// A tiny capture: transforms.json plus two images, enough for the runner's input checks.
fn write_capture(dir: &Path, size: (u32, u32)) -> PathBuf {
    let cams: Vec<Camera> = [Vec3::new(0.5, 0.0, 0.4), Vec3::new(0.0, 0.5, 0.4)]
        .iter()
        .enumerate()
        .map(|(i, &eye)| Camera::look_at(format!("view_{i:03}"), size.0, size.1, 0.8, eye, Vec3::ZERO))
        .collect();
    std::fs::create_dir_all(dir.join("images")).unwrap();
    for c in &cams {
        image::RgbImage::from_fn(size.0, size.1, |x, y| image::Rgb([(x * 7 % 256) as u8, (y * 5 % 256) as u8, 128]))
            .save(dir.join("images").join(format!("{}.png", c.name)))
            .unwrap();
    }
    let path = dir.join("transforms.json");
    TransformsJson::from_rig(&Rig { name: "r".into(), cameras: cams }, [Vec3::splat(-0.2), Vec3::splat(0.2)])
        .write(&path)
        .unwrap();
    path
}

#[test]
fn a_missing_colmap_says_how_to_install_it() {
    let dir = temp_dir("missing");
    let tj = write_capture(&dir, (32, 24));
    let options = ColmapOptions { program: dir.join("no-such-colmap"), ..Default::default() };
    let err = colmap::run(&tj, &dir.join("out"), &options, &mut |_| {}).unwrap_err();
    assert!(matches!(err, PipelineError::ToolMissing { .. }), "{err:?}");
    let msg = err.to_string();
    assert!(msg.contains("no-such-colmap") && msg.contains("apt-get install colmap"), "{msg}");
    std::fs::remove_dir_all(&dir).ok();
}

#[cfg(unix)]
#[test]
fn a_failing_colmap_step_reports_its_log_tail() {
    use std::os::unix::fs::PermissionsExt;
    let dir = temp_dir("failing");
    let tj = write_capture(&dir, (32, 24));
    // A stand-in that answers `help` like COLMAP 3.8 and fails in feature extraction.
    let fake = dir.join("fake-colmap");
    std::fs::write(
        &fake,
        "#!/bin/sh\nif [ \"$1\" = help ]; then echo 'COLMAP 3.8 -- Structure-from-Motion and Multi-View Stereo'; \
         echo '(Commit Unknown on Unknown without CUDA)'; exit 0; fi\n\
         echo \"step $1 starting\"\necho 'F1213 database.cc:42] Check failed: image exists' >&2\nexit 3\n",
    )
    .unwrap();
    std::fs::set_permissions(&fake, std::fs::Permissions::from_mode(0o755)).unwrap();
    let out = dir.join("out");
    let mut events = Vec::new();
    let options = ColmapOptions { program: fake.clone(), ..Default::default() };
    let err = colmap::run(&tj, &out, &options, &mut |p| events.push(p)).unwrap_err();
    match &err {
        PipelineError::ToolFailed { step, status, log, tail, .. } => {
            assert_eq!(step, "feature_extractor");
            assert!(status.contains('3'), "{status}");
            assert_eq!(log, &out.join("logs/feature_extractor.log"));
            assert!(tail.contains("Check failed: image exists") && tail.contains("step feature_extractor starting"), "{tail}");
            let kept = std::fs::read_to_string(log).unwrap();
            assert!(kept.starts_with("$ ") && kept.contains("--SiftExtraction.use_gpu 0"), "{kept}");
        }
        other => panic!("expected ToolFailed, got {other:?}"),
    }
    assert!(err.to_string().contains("Check failed"), "the message carries the tail: {err}");
    assert!(events.iter().any(|e| matches!(e, Progress::Start { step, .. } if step == "feature_extractor")));
    std::fs::remove_dir_all(&dir).ok();
}

// ---------------------------------------------------------------------------------------------
// End to end with the real COLMAP on a synthetic textured scene with a known answer.

/// Hash of an integer lattice point → [0, 1).
fn lattice(i: i64, j: i64, k: i64) -> f32 {
    let mut h = (i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (j as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F)
        ^ (k as u64).wrapping_mul(0x1656_67B1_9E37_79F9);
    h ^= h >> 31;
    h = h.wrapping_mul(0xBF58_476D_1CE4_E5B9);
    h ^= h >> 29;
    (h >> 40) as f32 / (1u64 << 24) as f32
}

/// Trilinear value noise at `p` (lattice units).
fn value_noise(p: Vec3) -> f32 {
    let f = p.floor();
    let t = p - f;
    let s = t * t * (Vec3::splat(3.0) - 2.0 * t);
    let (i, j, k) = (f.x as i64, f.y as i64, f.z as i64);
    let mut v = 0.0;
    for (di, wx) in [(0, 1.0 - s.x), (1, s.x)] {
        for (dj, wy) in [(0, 1.0 - s.y), (1, s.y)] {
            for (dk, wz) in [(0, 1.0 - s.z), (1, s.z)] {
                v += wx * wy * wz * lattice(i + di, j + dj, k + dk);
            }
        }
    }
    v
}

/// A blotchy grey texture defined on world points (m), so any surface carries it.
fn albedo(p: Vec3) -> f32 {
    let n = 0.5 * value_noise(p * 60.0) + 0.3 * value_noise(p * 130.0 + 7.0) + 0.2 * value_noise(p * 260.0 + 3.0);
    (0.5 + 2.2 * (n - 0.5)).clamp(0.03, 0.97)
}

const DESK_HALF: f32 = 0.2;
const BOX_MIN: Vec3 = Vec3::new(-0.07, -0.06, 0.0);
const BOX_MAX: Vec3 = Vec3::new(0.07, 0.06, 0.1);

/// Nearest hit of a ray with the textured desk square (z = 0) and box: (distance, point, normal).
fn trace(o: Vec3, d: Vec3) -> Option<(f32, Vec3, Vec3)> {
    let mut best: Option<(f32, Vec3, Vec3)> = None;
    if d.z < 0.0 {
        let t = -o.z / d.z;
        let p = o + t * d;
        if p.x.abs() <= DESK_HALF && p.y.abs() <= DESK_HALF {
            best = Some((t, p, Vec3::Z));
        }
    }
    // Slab test for the box.
    let inv = d.recip();
    let t0 = (BOX_MIN - o) * inv;
    let t1 = (BOX_MAX - o) * inv;
    let (tmin, tmax) = (t0.min(t1), t0.max(t1));
    let (enter, exit) = (tmin.max_element(), tmax.min_element());
    if enter <= exit && enter > 0.0 && best.is_none_or(|b| enter < b.0) {
        let axis = if enter == tmin.x {
            0
        } else if enter == tmin.y {
            1
        } else {
            2
        };
        let mut n = Vec3::ZERO;
        n[axis] = -d[axis].signum();
        best = Some((enter, o + enter * d, n));
    }
    best
}

/// Distance from a point to the nearest true surface (desk square or box), m.
fn distance_to_truth(p: Vec3) -> f32 {
    let desk = Vec3::new((p.x.abs() - DESK_HALF).max(0.0), (p.y.abs() - DESK_HALF).max(0.0), p.z).length();
    let c = 0.5 * (BOX_MIN + BOX_MAX);
    let h = 0.5 * (BOX_MAX - BOX_MIN);
    let q = (p - c).abs() - h;
    let boxd = if q.max_element() > 0.0 { q.max(Vec3::ZERO).length() } else { -q.max_element() };
    desk.min(boxd)
}

fn render(cam: &Camera) -> image::RgbImage {
    let light = Vec3::new(0.3, -0.4, 1.0).normalize();
    image::RgbImage::from_fn(cam.width, cam.height, |x, y| {
        let mut sum = 0.0;
        for (sx, sy) in [(0.25, 0.25), (0.75, 0.25), (0.25, 0.75), (0.75, 0.75)] {
            let d = cam
                .world_from_camera
                .transform_vector(cam.direction_camera(glam::Vec2::new(x as f32 + sx, y as f32 + sy)))
                .normalize();
            sum += match trace(cam.centre(), d) {
                Some((_, p, n)) => albedo(p) * (0.45 + 0.55 * n.dot(light).max(0.0)),
                None => 0.0,
            };
        }
        let v = (sum / 4.0).clamp(0.0, 1.0);
        let g = (255.0 * v.powf(1.0 / 2.2)).round() as u8;
        image::Rgb([g, g, g])
    })
}

#[test]
fn colmap_triangulates_a_textured_scene_onto_its_true_surfaces() {
    if !pipeline::colmap::present_for_test("colmap_triangulates_a_textured_scene_onto_its_true_surfaces") {
        return;
    }
    let dir = temp_dir("e2e");
    let target = Vec3::new(0.0, 0.0, 0.03);
    let cams: Vec<Camera> = scenes::camera::orbit_positions(8, 0.45, 0.5, 1.0, target, 0.3)
        .iter()
        .enumerate()
        .map(|(i, &eye)| Camera::look_at(format!("view_{i:03}"), 320, 240, 0.9, eye, target))
        .collect();
    std::fs::create_dir_all(dir.join("images")).unwrap();
    for c in &cams {
        render(c).save(dir.join("images").join(format!("{}.png", c.name))).unwrap();
    }
    let tj = dir.join("transforms.json");
    TransformsJson::from_rig(&Rig { name: "synthetic".into(), cameras: cams.clone() }, [Vec3::splat(-0.25), Vec3::splat(0.25)])
        .write(&tj)
        .unwrap();

    let out = dir.join("colmap");
    // Few features keep matching fast (the 28 pairs dominate the run time).
    let options = ColmapOptions { num_threads: 1, max_num_features: 1000, ..Default::default() };
    let mut log = Vec::new();
    let result = colmap::run(&tj, &out, &options, &mut |p| log.push(format!("{p:?}"))).unwrap();
    eprintln!("{}", log.join("\n"));
    assert_eq!(result.images, 8);
    assert!(result.database.verified_pairs >= 8, "{:?}", result.database);
    for step in ["feature_extractor", "exhaustive_matcher", "point_triangulator"] {
        assert!(out.join("logs").join(format!("{step}.log")).is_file(), "{step} log kept");
    }
    assert!(out.join("sparse/points3D.bin").is_file() && out.join("known_poses/images.txt").is_file());
    let pts = &result.sparse_points;
    assert!(pts.len() >= 200, "only {} points triangulated", pts.len());
    assert!(pts.iter().all(|p| p.track_length >= 2));
    let d: Vec<f32> = result.sparse_cloud.points.iter().map(|&p| distance_to_truth(p)).collect();
    let within = |tol: f32| d.iter().filter(|&&x| x <= tol).count() as f32 / d.len() as f32;
    eprintln!("{} points; within 1 mm {:.3}, 2 mm {:.3}, 5 mm {:.3}", d.len(), within(1e-3), within(2e-3), within(5e-3));
    // Triangulation with exact poses and ≤ 4 px reprojection error at ~0.45 m and f ≈ 250 px:
    // the bulk lies within a few millimetres of the true surfaces.
    assert!(within(5e-3) >= 0.95, "only {:.3} of the points within 5 mm", within(5e-3));
    // Both surfaces are found: points on the box (above the desk) and on the desk around it.
    let on_box = result.sparse_cloud.points.iter().filter(|p| p.z > 0.01).count();
    let on_desk =
        result.sparse_cloud.points.iter().filter(|p| p.z.abs() < 0.005 && (p.x.abs() > 0.08 || p.y.abs() > 0.07)).count();
    assert!(on_box >= 10 && on_desk >= 50, "box {on_box}, desk {on_desk}");
    assert!(result.dense_cloud.is_none() == result.dense_skipped.is_some());
    std::fs::remove_dir_all(&dir).ok();
}
