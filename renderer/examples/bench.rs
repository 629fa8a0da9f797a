//! Speed benchmark of the path tracer (in memory, no files written).
//!
//! ```text
//! cargo run --release -p renderer --example bench -- default [VIEWS] [SPP]   # default scene, panoramic rig, 320×240
//! cargo run --release -p renderer --example bench -- tumbler [SPP]           # Mitsuba-like reference scene
//! cargo run --release -p renderer --example bench -- shadows default|tumbler [SPP]  # glass-shadow bias
//! cargo run --release -p renderer --example bench -- noise default|studio|tumbler [SPP]  # noise per time
//! cargo run --release -p renderer --example bench -- depth default|tumbler [SPP] [D1,D2,…]  # radiance per max depth
//! ```
//! The reference scene is a hollow glass tumbler on a checkered desk, one area light and the sky
//! environment, 320×240, 64 spp, max depth 16 (the issue's Mitsuba 3 comparison).
//! Prints rays per second (camera + continuation + shadow rays), per thread, and camera samples
//! per second, with the thread count (set RAYON_NUM_THREADS to change it). With `GG_PNG_DIR` set,
//! each view's sRGB image is also written there as `<which>_<camera>.png`.
//!
//! `shadows` measures the bias of the default transparent glass shadows against exact caustics on
//! the first view of a scene (default: 1024 spp): the glass-shadow region is the desk pixels where
//! the glass takes at least 10 % of the light (a transparent render against one without the glass,
//! both at 512 spp with their own seeds), and the means of two renders per mode over that region are compared
//! per RGB channel, with their standard errors and each mode's per-pixel noise at that spp.
//!
//! `noise` renders the first view twice with independent seeds (default: 64 spp) and reports the
//! relative MSE of one render, estimated without a reference as the mean over pixels of
//! (a − b)² / 2 / (mean² + 0.01), its seconds, and the efficiency 1 / (relMSE × seconds) (higher is
//! better; comparable between builds on the same machine). `studio` is the default scene under
//! `Lighting::Studio`.
//!
//! `depth` renders the first view at each max depth (default: 512 spp; 24, 64, 256, 1024) and
//! prints each object's mean radiance over its pixels: what path truncation takes from the glass.
use glam::Vec3;
use renderer::render::{RenderOptions, camera_key, render_view};
use renderer::{CausticMode, RenderScene, integrator::RayCounts};
use scenes::glassware::CylindricalCup;
use scenes::{AreaLight, Camera, Glassware, Material, Pose, Rig, SceneObject, SceneSpec, Shape, Texture};
use std::time::Instant;

type Bench = (scenes::ResolvedScene, Vec<Camera>, u32, u32);

/// The benchmark scene `which` with its cameras, spp and max depth (`args` after the scene name).
fn bench_scene(which: &str, args: &[String]) -> Result<Bench, Box<dyn std::error::Error>> {
    let num = |i: usize, d: u32| args.get(i).and_then(|s| s.parse().ok()).unwrap_or(d);
    Ok(match which {
        "default" => {
            let r = SceneSpec::load("default")?.resolve()?;
            let rig = r.rig("panoramic").ok_or("no panoramic rig")?.clone();
            let views = num(0, 4) as usize;
            let spp = num(1, r.render.spp);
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
            (r, vec![cam], num(0, 64), 16)
        }
        "studio" => {
            let (mut r, cams, spp, depth) = bench_scene("default", args)?;
            (r.lights, r.environment) = scenes::spec::Lighting::Studio.apply(&r.lights, &r.environment);
            (r, cams, spp, depth)
        }
        other => {
            return Err(
                format!("unknown benchmark `{other}` (default | tumbler | studio | shadows <scene> | noise <scene>)").into()
            );
        }
    })
}

/// Samples per pixel of the two renders that select the glass-shadow region (the same region at
/// any compared spp).
const REGION_SPP: u32 = 512;

/// Transparent-shadow bias against exact caustics over the glass-shadow region (module doc).
fn shadow_bias(which: &str, spp: u32) -> Result<(), Box<dyn std::error::Error>> {
    let (resolved, cameras, _, max_depth) = bench_scene(which, &["1".into()])?;
    let cam = &cameras[0];
    let mut bare = resolved.clone();
    bare.objects.retain(|o| !o.material.is_transparent());
    let render_at = |r: &scenes::ResolvedScene,
                     caustics: CausticMode,
                     seed: u64,
                     spp: u32|
     -> Result<Vec<Vec3>, Box<dyn std::error::Error>> {
        let scene = RenderScene::from_resolved(r)?;
        let mut o = RenderOptions::from_settings(&r.render, seed);
        (o.spp, o.max_depth, o.caustics, o.clamp) = (spp, max_depth, caustics, 0.0);
        Ok(render_view(&scene, cam, camera_key("shadows", &cam.name), &o).0.rgb)
    };
    let t0 = Instant::now();
    let lum = |v: Vec3| 0.2126 * v.x + 0.7152 * v.y + 0.0722 * v.z;
    let render = |r: &scenes::ResolvedScene, caustics: CausticMode, seed: u64| render_at(r, caustics, seed, spp);
    let without = render_at(&bare, CausticMode::Transparent, 1, REGION_SPP)?;
    let shaded = render_at(&resolved, CausticMode::Transparent, 2, REGION_SPP)?;
    let scene = RenderScene::from_resolved(&resolved)?;
    let mut o = RenderOptions::from_settings(&resolved.render, 0);
    o.spp = 1;
    let mask = render_view(&scene, cam, 0, &o).0.mask;
    let region: Vec<usize> =
        (0..mask.len()).filter(|&i| mask[i] == 0 && lum(without[i]) > 0.0 && lum(shaded[i]) < 0.9 * lum(without[i])).collect();
    if region.is_empty() {
        return Err(format!("{which}: no desk pixel is shaded by glass in view {}", cam.name).into());
    }
    let mean = |img: &[Vec3]| region.iter().map(|&i| img[i]).sum::<Vec3>() / region.len() as f32;
    // The mean of two renders per mode over the region, its standard error, and the relative RMS
    // noise of one render's pixel (from the per-pixel differences of the two).
    let stats = |mode: CausticMode, seeds: [u64; 2]| -> Result<(Vec3, Vec3, f32), Box<dyn std::error::Error>> {
        let [a, b] = seeds.map(|s| render(&resolved, mode, s));
        let (a, b) = (a?, b?);
        let n = region.len() as f32;
        let m = 0.5 * (mean(&a) + mean(&b));
        let var = region.iter().map(|&i| (a[i] - b[i]) * (a[i] - b[i]) / 2.0).sum::<Vec3>() / n;
        Ok((m, (var / (2.0 * n)).powf(0.5), (lum(var) / lum(m * m)).sqrt()))
    };
    let (e, se, noise_e) = stats(CausticMode::Exact, [3, 4])?;
    let (t, st, noise_t) = stats(CausticMode::Transparent, [5, 6])?;
    println!(
        "{which} view {}: {} glass-shadow pixels at {spp} spp ({:.0} s): exact {e:.4} ± {se:.4}, transparent {t:.4} ± {st:.4}, \
         relative {:+.4}; pixel noise (relative RMS) exact {noise_e:.3}, transparent {noise_t:.3}",
        cam.name,
        region.len(),
        t0.elapsed().as_secs_f64(),
        (t - e) / e
    );
    Ok(())
}

/// Relative MSE of one render of the first view of `which` at `spp`, from two seeds (module doc).
fn noise(which: &str, spp: u32) -> Result<(), Box<dyn std::error::Error>> {
    let (resolved, cameras, _, max_depth) = bench_scene(which, &["1".into()])?;
    let cam = &cameras[0];
    let scene = RenderScene::from_resolved(&resolved)?;
    let mut secs = 0.0;
    let mut renders = Vec::new();
    for seed in [1u64, 2] {
        let mut o = RenderOptions::from_settings(&resolved.render, seed);
        (o.spp, o.max_depth) = (spp, max_depth);
        let t = Instant::now();
        renders.push(render_view(&scene, cam, camera_key("noise", &cam.name), &o).0.rgb);
        secs += t.elapsed().as_secs_f64() / 2.0;
    }
    let (a, b) = (&renders[0], &renders[1]);
    let rel_mse = a
        .iter()
        .zip(b)
        .map(|(x, y)| {
            let (d, m) = (*x - *y, 0.5 * (*x + *y));
            (d * d / 2.0 / (m * m + Vec3::splat(0.01))).element_sum() as f64 / 3.0
        })
        .sum::<f64>()
        / a.len() as f64;
    println!(
        "{which} view {} at {spp} spp: relMSE {rel_mse:.5}, {secs:.2} s per render, efficiency {:.1}",
        cam.name,
        1.0 / (rel_mse * secs)
    );
    Ok(())
}

/// Mean linear radiance (RGB average) of each object's pixels in the first view of `which` at
/// each max depth of `depths`, transparent shadows, `spp` samples (module doc).
fn depth_series(which: &str, spp: u32, depths: &[u32]) -> Result<(), Box<dyn std::error::Error>> {
    let (resolved, cameras, _, _) = bench_scene(which, &["1".into()])?;
    let cam = &cameras[0];
    let scene = RenderScene::from_resolved(&resolved)?;
    for &depth in depths {
        let mut o = RenderOptions::from_settings(&resolved.render, 7);
        (o.spp, o.max_depth, o.clamp) = (spp, depth, 0.0);
        let t = Instant::now();
        let (view, rays) = render_view(&scene, cam, camera_key("depth", &cam.name), &o);
        let secs = t.elapsed().as_secs_f64();
        let means: Vec<String> = resolved
            .objects
            .iter()
            .map(|obj| {
                let px: Vec<Vec3> = view.rgb.iter().zip(&view.mask).filter(|(_, m)| **m == obj.id).map(|(c, _)| *c).collect();
                format!("{} {:.4}", obj.name, px.iter().sum::<Vec3>().element_sum() / (3.0 * px.len().max(1) as f32))
            })
            .collect();
        println!(
            "{which} view {} at {spp} spp, max depth {depth}: {:.1} s, {} rays; {}",
            cam.name,
            secs,
            rays.closest + rays.shadow,
            means.join(", ")
        );
    }
    Ok(())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let which = args.first().map(String::as_str).unwrap_or("default");
    if which == "shadows" {
        let scene = args.get(1).map(String::as_str).unwrap_or("default");
        let spp = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(1024);
        return shadow_bias(scene, spp);
    }
    if which == "depth" {
        let scene = args.get(1).map(String::as_str).unwrap_or("default");
        let spp = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(512);
        let depths = args.get(3).map_or("24,64,256,1024", String::as_str);
        let depths = depths.split(',').map(str::parse).collect::<Result<Vec<u32>, _>>()?;
        return depth_series(scene, spp, &depths);
    }
    if which == "noise" {
        let scene = args.get(1).map(String::as_str).unwrap_or("default");
        let spp = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(64);
        return noise(scene, spp);
    }
    let (resolved, cameras, spp, max_depth) = bench_scene(which, args.get(1..).unwrap_or(&[]))?;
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
