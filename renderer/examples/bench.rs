//! Speed benchmark of the path tracer (in memory, no files written).
//!
//! ```text
//! cargo run --release -p renderer --example bench -- default [VIEWS] [SPP]   # default scene, panoramic rig, 320×240
//! cargo run --release -p renderer --example bench -- tumbler [SPP]           # Mitsuba-like reference scene
//! ```
//! The reference scene is a hollow glass tumbler on a checkered desk, one area light and the sky
//! environment, 320×240, 64 spp, max depth 16 (the issue's Mitsuba 3 comparison).
//! Prints rays per second (camera + continuation + shadow rays), per thread, and camera samples
//! per second, with the thread count (set RAYON_NUM_THREADS to change it). With `GG_PNG_DIR` set,
//! each view's sRGB image is also written there as `<which>_<camera>.png`.
use glam::Vec3;
use renderer::render::{RenderOptions, camera_key, render_view};
use renderer::{RenderScene, integrator::RayCounts};
use scenes::glassware::CylindricalCup;
use scenes::{AreaLight, Camera, Glassware, Material, Pose, Rig, SceneObject, SceneSpec, Shape, Texture};
use std::time::Instant;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let which = args.first().map(String::as_str).unwrap_or("default");
    let num = |i: usize, d: u32| args.get(i).and_then(|s| s.parse().ok()).unwrap_or(d);
    let (resolved, cameras, spp, max_depth) = match which {
        "default" => {
            let r = SceneSpec::load("default")?.resolve()?;
            let rig = r.rig("panoramic").ok_or("no panoramic rig")?.clone();
            let views = num(1, 4) as usize;
            let spp = num(2, r.render.spp);
            let cams = rig.cameras.into_iter().take(views).collect::<Vec<_>>();
            let depth = r.render.max_depth;
            (r, cams, spp, depth)
        }
        "tumbler" => {
            let mut r = SceneSpec::load("tiny")?.resolve()?;
            r.desk.texture = Texture::Checker { a: [0.8, 0.8, 0.8], b: [0.1, 0.1, 0.1], size: 0.02 };
            let cup = Glassware::CylindricalCup(CylindricalCup {
                radius_bottom: 0.032,
                radius_top: 0.038,
                height: 0.11,
                wall: 0.003,
                base: 0.01,
            });
            r.objects = vec![SceneObject {
                id: 1,
                name: "tumbler".into(),
                shape: Shape::Glass { glass: cup },
                material: Material::glass(1.5),
                world_from_object: Pose::IDENTITY,
                liquid: None,
            }];
            r.lights = vec![AreaLight::facing_down(Vec3::new(0.1, -0.1, 0.8), 0.3, 0.3, [12.0; 3])];
            let cam = Camera::look_at("ref", 320, 240, 0.7, Vec3::new(0.0, -0.35, 0.22), Vec3::new(0.0, 0.0, 0.05));
            r.rigs = vec![Rig { name: "ref".into(), cameras: vec![cam.clone()] }];
            (r, vec![cam], num(1, 64), 16)
        }
        other => return Err(format!("unknown benchmark `{other}` (default | tumbler)").into()),
    };
    let t0 = Instant::now();
    let scene = RenderScene::from_resolved(&resolved)?;
    let prep = t0.elapsed().as_secs_f64();
    let mut opts = RenderOptions::from_settings(&resolved.render, resolved.seed);
    opts.spp = spp;
    opts.max_depth = max_depth;
    let threads = rayon::current_num_threads();
    let mut rays = RayCounts::default();
    let mut samples = 0u64;
    let t1 = Instant::now();
    for cam in &cameras {
        let (view, r) = render_view(&scene, cam, camera_key("bench", &cam.name), &opts);
        rays.add(&r);
        if let Ok(dir) = std::env::var("GG_PNG_DIR") {
            view.write_png(&std::path::Path::new(&dir).join(format!("{which}_{}.png", cam.name)))?;
        }
        samples += (cam.width * cam.height * spp) as u64;
    }
    let secs = t1.elapsed().as_secs_f64();
    println!(
        "{which}: {} triangles (BVH + scene {prep:.2} s), {} views {}×{} at {spp} spp, max depth {max_depth}, {threads} threads",
        scene.triangle_count(),
        cameras.len(),
        cameras[0].width,
        cameras[0].height
    );
    println!("time {secs:.2} s = {:.2} s per view", secs / cameras.len() as f64);
    println!(
        "rays {} ({} closest-hit, {} shadow; {:.2} per camera sample): {:.2} M rays/s, {:.2} M rays/s per thread",
        rays.total(),
        rays.closest,
        rays.shadow,
        rays.total() as f64 / samples as f64,
        rays.total() as f64 / secs / 1e6,
        rays.total() as f64 / secs / 1e6 / threads as f64
    );
    println!("camera samples {:.3} M/s", samples as f64 / secs / 1e6);
    Ok(())
}
