//! NeRF API tests on the small analytic scene of `nerf_support` (two coloured solids over a
//! checkered plane), so the tests do not depend on the renderer.
mod nerf_support;
use glam::{Vec2, Vec3};
use nerf_support::*;
use pipeline::nerf::checkpoint;
use pipeline::nerf::{
    BackgroundMode, Dataset, DensityCloudConfig, LoadOptions, NerfConfig, Ray, Trainer, density_cloud, density_clouds, psnr,
    render_view_bg,
};
use scenes::frame::TransformsJson;

#[test]
fn transforms_json_round_trips_to_the_same_cameras() {
    let dir = tmp("roundtrip");
    let (path, cams) = write_scene(&dir, 3, 16, 12);
    let data = Dataset::load(&path, LoadOptions::default()).unwrap();
    assert_eq!(data.views.len(), 3);
    for (v, c) in data.views.iter().zip(&cams) {
        assert_eq!((v.camera.name.as_str(), v.camera.width, v.camera.height), (c.name.as_str(), c.width, c.height));
        assert!((v.camera.fx - c.fx).abs() < 1e-4 && (v.camera.cy - c.cy).abs() < 1e-4);
        let (a, b) = (v.camera.world_from_camera.to_mat4(), c.world_from_camera.to_mat4());
        assert!(a.abs_diff_eq(b, 1e-5), "{a:?} vs {b:?}");
        // The image came back too: the pixel through which the sphere centre is seen is green.
        if let Some((px, _)) = c.project(SPHERE_C) {
            let p = v.rgba[px.y as usize * 16 + px.x as usize];
            assert!(p[1] > p[0] && p[1] > p[2], "{p:?}");
        }
    }
    assert_eq!((data.bound.min, data.bound.max), (BOUND[0], BOUND[1]));

    // instant-ngp's original layout: camera_angle_x and no size.
    let fx = cams[0].fx;
    let angle = 2.0 * (0.5 * 16.0 / fx).atan();
    let tj: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    let frames: Vec<serde_json::Value> = tj["frames"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| serde_json::json!({"file_path": f["file_path"].as_str().unwrap().trim_end_matches(".png"), "transform_matrix": f["transform_matrix"]}))
        .collect();
    let ngp = dir.join("ngp.json");
    std::fs::write(&ngp, serde_json::json!({"camera_angle_x": angle, "aabb_scale": 2, "frames": frames}).to_string()).unwrap();
    let data = Dataset::load(&ngp, LoadOptions::default()).unwrap();
    assert!((data.views[1].camera.fx - fx).abs() < 1e-3 && data.views[1].camera.width == 16);
    assert_eq!(data.bound.max, Vec3::splat(3.0));
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn bad_frames_are_errors_naming_frame_and_field() {
    let dir = tmp("bad");
    let (path, _) = write_scene(&dir, 3, 16, 12);
    let mut tj = TransformsJson::load(&path).unwrap();
    tj.frames[2].file_path = "images/missing.png".into();
    tj.write(&path).unwrap();
    let e = Dataset::load(&path, LoadOptions::default()).unwrap_err().to_string();
    assert!(e.contains("frames[2].file_path") && e.contains("not found"), "{e}");
    let mut tj = TransformsJson::load(&path).unwrap();
    tj.frames[2].file_path = "images/view_000.png".into();
    tj.frames[1].w = Some(20);
    tj.write(&path).unwrap();
    let e = Dataset::load(&path, LoadOptions::default()).unwrap_err().to_string();
    assert!(e.contains("frames[1].file_path") && e.contains("16×12"), "{e}");
    tj.frames[1].w = None;
    tj.frames[0].transform_matrix[0][0] = 3.0;
    std::fs::write(&path, serde_json::to_string(&tj).unwrap()).unwrap();
    let e = Dataset::load(&path, LoadOptions::default()).unwrap_err().to_string();
    assert!(e.contains("frames[0].transform_matrix"), "{e}");
    std::fs::remove_dir_all(dir).ok();
}

/// Was: a mask or depth map named in `transforms.json` but missing was skipped without a word,
/// and `--data <folder>` failed with a bare "Is a directory" (issue 22 items 5 and 14).
#[test]
fn missing_named_masks_and_depths_and_a_folder_are_errors_saying_what_to_do() {
    let dir = tmp("named");
    let (path, _) = write_scene(&dir, 3, 16, 12);
    let all = LoadOptions { masks: true, depth: true };
    assert!(Dataset::load(&path, all).is_ok());
    let mut tj = TransformsJson::load(&path).unwrap();
    tj.frames[1].mask_path = Some("mask/view_001.png".into());
    tj.write(&path).unwrap();
    let e = Dataset::load(&path, all).unwrap_err().to_string();
    assert!(e.contains("frames[1].mask_path") && e.contains("view_001.png") && e.contains("not found"), "{e}");
    // Not asked for: not read, so not missed.
    assert!(Dataset::load(&path, LoadOptions { masks: false, depth: true }).is_ok());
    tj.frames[1].mask_path = None;
    tj.frames[2].depth_file_path = Some("depth/view_002.exr".into());
    tj.write(&path).unwrap();
    let e = Dataset::load(&path, all).unwrap_err().to_string();
    assert!(e.contains("frames[2].depth_file_path") && e.contains("view_002.exr") && e.contains("not found"), "{e}");
    let e = Dataset::load(&dir, all).unwrap_err().to_string();
    assert!(e.contains("is a folder") && e.contains(&*path.to_string_lossy()), "{e}");
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn training_reaches_a_psnr_floor_and_the_grid_keeps_every_surface() {
    let dir = tmp("train");
    let (w, h) = (64, 48);
    let (path, _) = write_scene(&dir, 14, w, h);
    let data = Dataset::load(&path, LoadOptions::default()).unwrap();
    let (train, held_out) = data.split(7);
    assert_eq!(held_out, vec![3, 10]);
    let mut trainer = Trainer::new(small_config(7), &data, train.clone()).unwrap();
    // Rendered in front of black (what `None` gives a model trained with a random background).
    let bg = None;
    let truth = |v: usize| -> Vec<[f32; 3]> { data.views[v].rgba.iter().map(|p| [p[0], p[1], p[2]]).collect() };
    let sky = data
        .views
        .iter()
        .flat_map(|v| v.rgba.iter())
        .filter(|p| (Vec3::new(p[0], p[1], p[2]) - SKY).abs().max_element() < 0.01)
        .count();
    eprintln!("sky pixels: {sky}");
    let before =
        psnr(&render_view_bg(&trainer.model, &trainer.grid, &data.views[held_out[0]].camera, bg).rgb, &truth(held_out[0]));
    // Floor of the test: the mean colour of the held-out image scores this.
    let t0 = truth(held_out[0]);
    let mean = t0.iter().fold([0.0f32; 3], |a, p| [a[0] + p[0], a[1] + p[1], a[2] + p[2]]).map(|v| v / t0.len() as f32);
    let flat = psnr(&vec![mean; t0.len()], &t0);
    const STEPS: u64 = 400;
    let t0 = std::time::Instant::now();
    let mut samples = 0;
    for _ in 0..STEPS {
        let st = trainer.step(&data).unwrap();
        samples += st.samples;
        if st.step.is_multiple_of(50) {
            eprintln!("step {} rays {} samples {} loss {:.4} psnr {:.2}", st.step, st.rays, st.samples, st.loss, st.psnr);
        }
    }
    let dt = trainer.model.step_size();
    let mut od: Vec<f32> = trainer.grid.density.iter().map(|d| d * dt).collect();
    od.sort_by(|a, b| a.total_cmp(b));
    eprintln!(
        "optical thickness quantiles 10/50/90/99 %: {} {} {} {}",
        od[od.len() / 10],
        od[od.len() / 2],
        od[od.len() * 9 / 10],
        od[od.len() * 99 / 100]
    );
    eprintln!(
        "{STEPS} steps, {samples} samples in {:.1} s, occupancy {:.3}",
        t0.elapsed().as_secs_f64(),
        trainer.grid.occupancy()
    );
    let after: Vec<f32> = held_out
        .iter()
        .map(|&v| psnr(&render_view_bg(&trainer.model, &trainer.grid, &data.views[v].camera, bg).rgb, &truth(v)))
        .collect();
    eprintln!("held-out PSNR before {before:.1} dB, flat {flat:.1} dB, after {STEPS} steps {after:?}");
    for p in &after {
        assert!(*p > 20.0, "held-out PSNR {p:.2} dB after {STEPS} steps is below the 20 dB floor (mean colour: {flat:.1} dB)");
    }

    // Every surface point seen by a training pixel lies in an occupied cell.
    let mut checked = 0;
    for &v in &train {
        let cam = &data.views[v].camera;
        for j in 0..h {
            for i in 0..w {
                let ray = Ray::through_pixel(cam, Vec2::new(i as f32 + 0.5, j as f32 + 0.5));
                if let Some((t, _)) = trace(ray.origin, ray.dir) {
                    let p = ray.origin + t * ray.dir;
                    if let Some(c) = trainer.grid.cell_of(p) {
                        assert!(trainer.grid.occupied[c], "surface point {p} (view {v}, pixel {i},{j}) lies in an empty cell");
                        checked += 1;
                    }
                }
            }
        }
    }
    assert!(checked > 25_000, "{checked}");
    assert!(trainer.grid.occupancy() < 0.5, "the grid skips little: {}", trainer.grid.occupancy());

    // Density clouds at two thresholds from one query equal the clouds made one at a time, the
    // higher threshold's is a subset, and the dense cloud lies on the solids.
    let cfg = DensityCloudConfig { resolution: 96, visible_only: true, ..Default::default() };
    let both = density_clouds(&trainer.model, &trainer.grid, &trainer.cameras, &cfg, &[10.0, 30.0]).unwrap();
    for (sigma, cloud) in [10.0, 30.0].into_iter().zip(&both) {
        let one =
            density_cloud(&trainer.model, &trainer.grid, &trainer.cameras, &DensityCloudConfig { sigma, ..cfg.clone() }).unwrap();
        assert_eq!(one.points, cloud.points, "σ = {sigma}: points");
        assert_eq!(one.colors, cloud.colors, "σ = {sigma}: colours");
    }
    let lower: std::collections::HashSet<[u32; 3]> = both[0].points.iter().map(|p| p.to_array().map(f32::to_bits)).collect();
    assert!(both[1].len() < both[0].len() && both[1].points.iter().all(|p| lower.contains(&p.to_array().map(f32::to_bits))));
    // Above the plane (below it nothing is observed, and the density there is whatever the
    // initialisation left), the dense cloud lies on the solids.
    let near_solid = |p: &Vec3| {
        let to_box = (p.clamp(BOX_MIN, BOX_MAX) - *p).length();
        let to_sphere = ((*p - SPHERE_C).length() - SPHERE_R).abs();
        to_box.min(to_sphere).min(p.z.abs()) < 0.03
    };
    let above: Vec<&Vec3> = both[1].points.iter().filter(|p| p.z > 0.0).collect();
    let on = above.iter().filter(|p| near_solid(p)).count();
    eprintln!("σ > 30: {} points, {} above the plane, {on} of them within 3 cm of a surface", both[1].len(), above.len());
    assert!(above.len() > 50 && on as f32 > 0.8 * above.len() as f32, "{on} of {} points near a surface", above.len());
    assert!(density_clouds(&trainer.model, &trainer.grid, &trainer.cameras, &cfg, &[]).is_err());
    assert!(density_clouds(&trainer.model, &trainer.grid, &trainer.cameras, &cfg, &[10.0, f32::NAN]).is_err());
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn a_learned_background_reaches_a_higher_floor() {
    let dir = tmp("learned-bg");
    let (w, h) = (64, 48);
    let (path, _) = write_scene(&dir, 14, w, h);
    let data = Dataset::load(&path, LoadOptions::default()).unwrap();
    let (train, held_out) = data.split(7);
    let cfg = NerfConfig { background: BackgroundMode::Learned, ..small_config(7) };
    let mut trainer = Trainer::new(cfg, &data, train).unwrap();
    const STEPS: u64 = 400;
    for _ in 0..STEPS {
        trainer.step(&data).unwrap();
    }
    let truth = |v: usize| -> Vec<[f32; 3]> { data.views[v].rgba.iter().map(|p| [p[0], p[1], p[2]]).collect() };
    let after: Vec<f32> = held_out
        .iter()
        .map(|&v| psnr(&render_view_bg(&trainer.model, &trainer.grid, &data.views[v].camera, None).rgb, &truth(v)))
        .collect();
    eprintln!("held-out PSNR after {STEPS} steps with a learned background {after:?}");
    // Higher than the 20 dB floor of a random background: the light a ray's samples leave over
    // need not be made up by more density.
    for p in &after {
        assert!(*p > 22.0, "held-out PSNR {p:.2} dB after {STEPS} steps is below the 22 dB floor");
    }
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn training_is_deterministic_across_thread_counts_and_resumes_from_a_checkpoint() {
    let dir = tmp("det");
    let (path, _) = write_scene(&dir, 4, 24, 18);
    let data = Dataset::load(&path, LoadOptions::default()).unwrap();
    let mut cfg = small_config(3);
    cfg.background = BackgroundMode::Learned; // so the background and its moments go through the checkpoint
    cfg.occupancy.warmup_steps = 0;
    cfg.occupancy.update_interval = 2;
    let run = |threads: usize, steps: u64| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            let mut t = Trainer::new(cfg.clone(), &data, vec![0, 1, 2, 3]).unwrap();
            for _ in 0..steps {
                t.step(&data).unwrap();
            }
            t
        })
    };
    let a = run(1, 6);
    let b = run(2, 6);
    assert_eq!(a.model.encoding.params, b.model.encoding.params);
    assert_eq!(a.model.color.layers, b.model.color.layers);
    assert_eq!(a.model.background.layers, b.model.background.layers);
    assert_eq!(a.grid.density, b.grid.density);

    let mut half = run(2, 3);
    let ckpt = dir.join("model.ggnerf");
    checkpoint::save(&half, &ckpt).unwrap();
    let mut resumed = checkpoint::load(&ckpt).unwrap();
    assert_eq!(resumed.model, half.model);
    assert_eq!(resumed.grid.occupied, half.grid.occupied);
    for _ in 0..3 {
        resumed.step(&data).unwrap();
        half.step(&data).unwrap();
    }
    assert_eq!(resumed.model.encoding.params, a.model.encoding.params);
    assert_eq!(resumed.model.density.layers, a.model.density.layers);
    // A truncated file is an error, not a panic: its checksum no longer matches.
    let bytes = std::fs::read(&ckpt).unwrap();
    std::fs::write(&ckpt, &bytes[..bytes.len() - 10]).unwrap();
    let e = checkpoint::load(&ckpt).unwrap_err().to_string();
    assert!(e.contains("checksum mismatch") && e.contains("truncated"), "{e}");
    std::fs::remove_dir_all(dir).ok();
}
