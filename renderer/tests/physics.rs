//! Physics and geometry checks of the renderer with known answers: Snell and the slab shift,
//! energy conservation in a white furnace, analytic depth and mask projections, determinism
//! across thread counts, request validation and the files of a full (tiny) render.
use glam::{Vec2, Vec3};
use renderer::film::read_exr_channel;
use renderer::render::{camera_key, planned_rigs};
use renderer::{
    EnvironmentLight, Instance, PathEnd, RenderError, RenderOptions, RenderScene, RigSelection, SpecularBranch, VertexKind,
    render_scene, render_view, trace_specular,
};
use scenes::lathe::{Azimuth, revolve};
use scenes::scene::box_mesh;
use scenes::{Camera, Environment, Material, Pose, RenderSettings, SceneSpec, Texture, TriMesh};
use std::path::PathBuf;

fn sphere(centre: Vec3, r: f32, steps: usize) -> TriMesh {
    let profile: Vec<Vec2> = (0..=steps)
        .map(|i| {
            let phi = std::f32::consts::PI * i as f32 / steps as f32;
            Vec2::new(if i == 0 || i == steps { 0.0 } else { r * phi.sin() }, -r * phi.cos())
        })
        .collect();
    revolve(&profile, Azimuth::Smooth(2 * steps as u32)).transformed(&Pose::new(glam::Quat::IDENTITY, centre))
}

fn uniform_env(l: f32) -> EnvironmentLight {
    EnvironmentLight::Procedural(Environment::Uniform { radiance: [l; 3] })
}

fn white() -> Material {
    Material::Diffuse { texture: Texture::Constant { color: [1.0; 3] } }
}

fn options(spp: u32) -> RenderOptions {
    let mut o = RenderOptions::from_settings(&RenderSettings::default(), 11);
    o.spp = spp;
    o.clamp = 0.0;
    o
}

fn temp_dir(tag: &str) -> PathBuf {
    std::env::temp_dir().join(format!("gg-render-{tag}-{}", std::process::id()))
}

#[test]
fn a_ray_through_a_glass_slab_exits_parallel_with_the_analytic_lateral_shift() {
    let thickness = 0.02f32;
    let slab = Instance {
        id: 1,
        mesh: box_mesh(Vec3::new(0.0, 0.0, 0.1), Vec3::new(0.3, 0.3, 0.5 * thickness)),
        material: Material::glass(1.5),
    };
    let scene = RenderScene::new(vec![slab], &[], uniform_env(1.0)).unwrap();
    for deg in [0.0f32, 15.0, 40.0, 70.0] {
        let theta = deg.to_radians();
        let d = Vec3::new(theta.sin(), 0.0, -theta.cos());
        let o = Vec3::new(0.0, 0.01, 0.11) - 0.2 * d;
        let path = trace_specular(&scene, o, d, SpecularBranch::Transmit, 16);
        let kinds: Vec<VertexKind> = path.vertices.iter().map(|v| v.kind).collect();
        assert_eq!(kinds, [VertexKind::Refraction, VertexKind::Refraction], "at {deg}°");
        let PathEnd::Escaped(out) = path.end else { panic!("must leave the slab") };
        assert!((out - d).length() < 2e-5, "exit direction {out} ≠ incident {d} at {deg}°");
        let exit = path.vertices[1].point;
        let rel = exit - o;
        let shift = (rel - rel.dot(d) * d).length();
        let theta_t = (theta.sin() / 1.5).asin();
        let expected = thickness * (theta - theta_t).sin() / theta_t.cos();
        assert!((shift - expected).abs() < 2e-6, "shift {shift} vs analytic {expected} at {deg}°");
        // Transmittance is the product of the two Fresnel transmissions.
        let t = (1.0 - path.vertices[0].fresnel) * (1.0 - path.vertices[1].fresnel);
        assert!((path.throughput.x - t).abs() < 1e-6);
    }
}

#[test]
fn a_ray_through_a_glass_sphere_follows_snell_at_both_interfaces() {
    let (c, r, n) = (Vec3::new(0.1, 0.2, 0.3), 0.05f32, 1.5f32);
    let scene =
        RenderScene::new(vec![Instance { id: 2, mesh: sphere(c, r, 128), material: Material::glass(n) }], &[], uniform_env(1.0))
            .unwrap();
    for b in [0.0f32, 0.01, 0.025, 0.04] {
        let o = c + Vec3::new(-0.5, 0.0, b);
        let path = trace_specular(&scene, o, Vec3::X, SpecularBranch::Transmit, 8);
        assert_eq!(path.vertices.len(), 2, "impact parameter {b}");
        for (k, v) in path.vertices.iter().enumerate() {
            assert_eq!(v.kind, VertexKind::Refraction);
            let (n1, n2) = if k == 0 { (1.0, n) } else { (n, 1.0) };
            assert_eq!((v.n1, v.n2), (n1, n2));
            let sin1 = v.incoming.cross(v.normal).length();
            let sin2 = v.outgoing.cross(v.normal).length();
            assert!((n1 * sin1 - n2 * sin2).abs() < 1e-4, "Snell at vertex {k}, b = {b}");
            assert!(v.outgoing.dot(v.incoming.cross(v.normal)).abs() < 1e-4, "plane of incidence");
            // The normal used is the sphere's (up to tessellation) and the point lies on it.
            let true_n = (v.point - c).normalize() * if k == 0 { 1.0 } else { -1.0 };
            assert!(v.normal.dot(true_n) > 0.9999, "normal at vertex {k}");
            assert!(((v.point - c).length() - r).abs() < 2e-5);
        }
        // Total deviation of a ray through a sphere: 2 (θi − θt).
        let ti = (b / r).asin();
        let tt = (ti.sin() / n).asin();
        let PathEnd::Escaped(out) = path.end else { panic!("must leave the sphere") };
        let deviation = out.dot(Vec3::X).clamp(-1.0, 1.0).acos();
        assert!((deviation - 2.0 * (ti - tt)).abs() < 2e-3, "deviation {deviation} vs {}", 2.0 * (ti - tt));
    }
}

#[test]
fn white_furnace_diffuse_white_and_clear_glass_render_to_the_environment_radiance() {
    let instances = vec![
        Instance { id: 1, mesh: sphere(Vec3::new(-0.055, 0.0, 0.0), 0.05, 32), material: white() },
        Instance { id: 2, mesh: sphere(Vec3::new(0.055, 0.0, 0.0), 0.05, 32), material: Material::glass(1.5) },
    ];
    let scene = RenderScene::new(instances, &[], uniform_env(1.0)).unwrap();
    let cam = Camera::look_at("furnace", 32, 16, 0.6, Vec3::new(0.0, -0.4, 0.05), Vec3::ZERO);
    let (view, _) = render_view(&scene, &cam, 1, &options(64));
    let mean: Vec3 = view.rgb.iter().copied().sum::<Vec3>() / view.rgb.len() as f32;
    assert!((mean - Vec3::ONE).abs().max_element() < 0.01, "mean {mean}");
    for (i, p) in view.rgb.iter().enumerate() {
        assert!((*p - Vec3::ONE).abs().max_element() < 0.15, "pixel {i} = {p}");
    }
    // Both objects are really in view (otherwise the test would be vacuous).
    assert!(view.mask.contains(&1) && view.mask.contains(&2));
}

/// Mean of a render over the pixels whose first surface is one of the glass instances.
fn glass_mean(scene: &RenderScene, cam: &Camera, spp: u32, max_depth: u32) -> f32 {
    let mut o = options(spp);
    (o.max_depth, o.caustics) = (max_depth, renderer::CausticMode::Exact);
    let (view, _) = render_view(scene, cam, 3, &o);
    let glass: Vec<Vec3> = view.rgb.iter().zip(&view.mask).filter(|(_, m)| **m != 0).map(|(c, _)| *c).collect();
    assert!(glass.len() > 500, "the glass must fill the view ({} pixels)", glass.len());
    glass.iter().sum::<Vec3>().element_sum() / (3.0 * glass.len() as f32)
}

#[test]
fn the_default_glassware_in_a_white_furnace_keeps_its_energy_when_paths_are_long_enough() {
    // The default scene's four glasses, clear, alone under a uniform environment of 1: a path
    // through lossless glass leaves with weight 1 whatever it does inside, so each pixel's
    // expectation is 1 unless the path is cut short. Light in thin walls, stems and bases is
    // guided by total internal reflection for dozens of bounces.
    let resolved = SceneSpec::load("default").unwrap().resolve().unwrap();
    let glass = |flat: bool| -> Vec<Instance> {
        let glasses = resolved.objects.iter().filter_map(|o| match o.material {
            Material::Dielectric { ior, .. } => Some((o, ior)),
            _ => None,
        });
        glasses
            .map(|(o, ior)| {
                let mut mesh = o.world_mesh();
                if flat {
                    mesh.corner_normals.clear();
                }
                Instance { id: o.id, mesh, material: Material::glass(ior) }
            })
            .collect()
    };
    let cam = Camera::look_at("furnace", 80, 60, 0.75, Vec3::new(0.44, -0.12, 0.35), Vec3::new(0.0, 0.0, 0.04));
    // Flat facets: exact energy conservation (standard error about 3e-4 here).
    let flat = RenderScene::new(glass(true), &[], uniform_env(1.0)).unwrap();
    let full = glass_mean(&flat, &cam, 256, scenes::limits::MAX_DEPTH);
    assert!((full - 1.0).abs() < 1.5e-3, "flat glass at max depth {}: {full}", scenes::limits::MAX_DEPTH);
    // A cap of 24 bounces (the old default) loses percents.
    let short = glass_mean(&flat, &cam, 256, 24);
    assert!(short < 0.985, "24 bounces: {short}");
    // The default cap with the meshes' shading normals (which do not conserve energy exactly).
    let smooth = RenderScene::new(glass(false), &[], uniform_env(1.0)).unwrap();
    let default = glass_mean(&smooth, &cam, 256, RenderSettings::default().max_depth);
    assert!((default - 1.0).abs() < 5e-3, "default max depth, shading normals: {default}");
}

#[test]
fn depth_of_a_plane_seen_by_a_tilted_camera_is_the_analytic_z_depth() {
    let plane = Instance { id: 0, mesh: box_mesh(Vec3::new(0.0, 0.0, -0.05), Vec3::new(2.0, 2.0, 0.05)), material: white() };
    let scene = RenderScene::new(vec![plane], &[], uniform_env(0.5)).unwrap();
    let cam = Camera::look_at("tilted", 40, 30, 0.9, Vec3::new(0.1, -0.45, 0.5), Vec3::new(0.05, 0.1, 0.0));
    let (view, _) = render_view(&scene, &cam, 1, &options(1));
    let rot = cam.world_from_camera.matrix3();
    for y in 0..cam.height {
        for x in 0..cam.width {
            let dc = cam.direction_camera(Vec2::new(x as f32 + 0.5, y as f32 + 0.5));
            let dw = rot * dc;
            // Plane z = 0: eye.z + s dw.z = 0, and since dc.z = 1 the z-depth is s.
            let s = -cam.centre().z / dw.z;
            let i = (y * cam.width + x) as usize;
            assert!((view.depth[i] - s).abs() < 2e-5 * s, "pixel ({x}, {y}): {} vs {s}", view.depth[i]);
            assert_eq!(view.depth[i], view.depth_opaque[i]);
            assert!((view.normals[i] - Vec3::Z).length() < 1e-5);
            assert_eq!(view.mask[i], 0);
        }
    }
}

#[test]
fn masks_match_the_analytic_projection_of_a_box() {
    let (centre, half) = (Vec3::new(0.02, -0.01, 0.0), Vec3::new(0.05, 0.03, 0.04));
    let bx = Instance { id: 5, mesh: box_mesh(centre + Vec3::Z * half.z, half), material: white() };
    let desk = Instance { id: 0, mesh: box_mesh(Vec3::new(0.0, 0.0, -0.01), Vec3::new(0.5, 0.5, 0.01)), material: white() };
    let scene = RenderScene::new(vec![desk, bx], &[], uniform_env(1.0)).unwrap();
    // Straight down from above a point inside the box's footprint: only the top face is visible.
    let cam = Camera::look_at("top", 64, 48, 0.8, Vec3::new(0.0, 0.0, 0.5), Vec3::ZERO);
    let (view, _) = render_view(&scene, &cam, 1, &options(1));
    let top = 2.0 * half.z;
    let corners = [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
        .map(|(sx, sy)| cam.project(Vec3::new(centre.x + sx * half.x, centre.y + sy * half.y, top)).unwrap().0);
    let (lo, hi) = corners.iter().fold((Vec2::MAX, Vec2::MIN), |(lo, hi), c| (lo.min(*c), hi.max(*c)));
    let mut inside = 0;
    for y in 0..cam.height {
        for x in 0..cam.width {
            let p = Vec2::new(x as f32 + 0.5, y as f32 + 0.5);
            let m = view.mask[(y * cam.width + x) as usize];
            let margin = 1e-3;
            if p.x > lo.x + margin && p.x < hi.x - margin && p.y > lo.y + margin && p.y < hi.y - margin {
                assert_eq!(m, 5, "pixel ({x}, {y}) inside the projection");
                inside += 1;
            } else if p.x < lo.x - margin || p.x > hi.x + margin || p.y < lo.y - margin || p.y > hi.y + margin {
                assert_eq!(m, 0, "pixel ({x}, {y}) outside the projection");
            }
        }
    }
    assert!(inside > 100, "the box covers {inside} pixels");
}

fn tiny() -> scenes::ResolvedScene {
    SceneSpec::load("tiny").unwrap().resolve().unwrap()
}

#[test]
fn images_are_identical_for_one_and_two_threads() {
    let resolved = tiny();
    let scene = RenderScene::from_resolved(&resolved).unwrap();
    let cam = renderer::render::resized(&resolved.rigs[0].cameras[0], Some(24), Some(18));
    let mut opts = options(3);
    opts.tile = 4;
    let key = camera_key(&resolved.rigs[0].name, &cam.name);
    let render = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| render_view(&scene, &cam, key, &opts))
    };
    let (a, ra) = render(1);
    let (b, rb) = render(2);
    assert_eq!(ra, rb);
    assert_eq!(a.srgb8(), b.srgb8());
    assert!(a.rgb.iter().zip(&b.rgb).all(|(x, y)| x.to_array().map(f32::to_bits) == y.to_array().map(f32::to_bits)));
    assert!(a.rgb.iter().any(|c| c.max_element() > 0.0), "not a black image");
}

#[test]
fn invalid_requests_give_named_errors_and_write_nothing() {
    let resolved = tiny();
    let out = temp_dir("invalid");
    let mut opts = RenderOptions::from_settings(&resolved.render, resolved.seed);
    opts.spp = 0;
    match render_scene(&resolved, &out, &opts, &|_, _, _| {}) {
        Err(RenderError::InvalidSetting { field, .. }) => assert_eq!(field, "spp"),
        other => panic!("expected an invalid `spp`, got {other:?}"),
    }
    let mut opts = RenderOptions::from_settings(&resolved.render, resolved.seed);
    opts.rigs = RigSelection::Named("orbit".into());
    match render_scene(&resolved, &out, &opts, &|_, _, _| {}) {
        Err(RenderError::UnknownRig { name, available }) => {
            assert_eq!(name, "orbit");
            assert!(available.contains("panoramic"));
        }
        other => panic!("expected an unknown rig, got {other:?}"),
    }
    assert!(!out.exists(), "nothing may be written");
}

#[test]
fn a_render_of_the_tiny_preset_writes_every_file_and_its_transforms_load_back() {
    let resolved = tiny();
    let out = temp_dir("tiny");
    let mut opts = RenderOptions::from_settings(&resolved.render, resolved.seed);
    opts.spp = 1;
    opts.width = Some(32);
    opts.write_linear_exr = true;
    let planned = planned_rigs(&resolved, &opts).unwrap();
    let summary = render_scene(&resolved, &out, &opts, &|_, _, _| {}).unwrap();
    assert_eq!(summary.views.len(), planned.iter().map(|r| r.cameras.len()).sum::<usize>());
    assert!(summary.rays().total() >= 32 * 24 * summary.views.len() as u64);
    let back = scenes::ResolvedScene::load(&out.join("scene.json")).unwrap();
    assert_eq!(back.objects.len(), resolved.objects.len());
    for o in &resolved.objects {
        assert!(out.join("meshes").join(format!("{}.obj", o.name)).is_file());
    }
    for rig in &planned {
        let dir = out.join(&rig.name);
        for c in &rig.cameras {
            for f in [
                format!("images/{}.png", c.name),
                format!("images/{}.exr", c.name),
                format!("depth/{}.exr", c.name),
                format!("depth_opaque/{}.exr", c.name),
                format!("normals/{}.exr", c.name),
                format!("mask/{}.png", c.name),
            ] {
                assert!(dir.join(&f).is_file(), "{} missing", dir.join(&f).display());
            }
            let (w, h, d) = read_exr_channel(&dir.join(format!("depth/{}.exr", c.name)), "Z").unwrap();
            assert_eq!((w as u32, h as u32), (c.width, c.height));
            assert!(d.iter().all(|z| z.is_finite() && *z >= 0.0) && d.iter().any(|z| *z > 0.0));
        }
        let t = scenes::frame::TransformsJson::load(&dir.join("transforms.json")).unwrap();
        let cams = t.cameras();
        assert_eq!(cams.len(), rig.cameras.len());
        for (a, b) in cams.iter().zip(&rig.cameras) {
            assert_eq!((&a.name, a.width, a.height), (&b.name, b.width, b.height));
            assert!((a.fx - b.fx).abs() < 1e-4 && (a.cy - b.cy).abs() < 1e-4);
            assert!(a.world_from_camera.to_mat4().abs_diff_eq(b.world_from_camera.to_mat4(), 1e-5));
        }
        for fr in &t.frames {
            assert!(dir.join(&fr.file_path).is_file());
        }
    }
    // The ground truth shows the objects: every object id appears in some mask.
    let rig = &planned[0];
    let mut seen = std::collections::BTreeSet::new();
    for c in &rig.cameras {
        let m = image::open(out.join(&rig.name).join(format!("mask/{}.png", c.name))).unwrap().into_luma16();
        seen.extend(m.as_raw().iter().copied());
    }
    for o in &resolved.objects {
        assert!(seen.contains(&o.id), "object {} never in a mask", o.id);
    }
    std::fs::remove_dir_all(&out).ok();
}

/// Under a studio environment (bright softboxes, sampled directly: its luminance varies far more
/// than `EnvironmentSampler::MIN_VARIATION`) a white Lambertian floor seen from above has radiance
/// ∫ L cos θ dω / π over the upper hemisphere, whichever strategy (environment or BSDF sample,
/// weighted by MIS) found the light.
#[test]
fn a_white_floor_under_a_studio_environment_has_the_analytic_radiance() {
    let studio = Environment::Studio { ambient: [0.25; 3], panel: [4.0; 3], panels: 4 };
    let floor = Instance { id: 1, mesh: box_mesh(Vec3::new(0.0, 0.0, -0.01), Vec3::new(50.0, 50.0, 0.01)), material: white() };
    let scene = RenderScene::new(vec![floor], &[], EnvironmentLight::Procedural(studio.clone())).unwrap();
    // ∫ L cos θ dω / π by a midpoint rule in (cos θ, φ) over the upper hemisphere.
    let (nc, np) = (2000, 2000);
    let mut sum = 0.0f64;
    for a in 0..nc {
        let c = (a as f64 + 0.5) / nc as f64;
        let s = (1.0 - c * c).sqrt();
        for b in 0..np {
            let phi = std::f64::consts::TAU * (b as f64 + 0.5) / np as f64;
            let d = Vec3::new((s * phi.cos()) as f32, (s * phi.sin()) as f32, c as f32);
            sum += studio.eval_procedural(d).unwrap().x as f64 * c;
        }
    }
    let expected = sum * std::f64::consts::TAU / (nc * np) as f64 / std::f64::consts::PI;
    let cam = Camera::look_at("floor", 16, 16, 0.2, Vec3::new(0.0, -0.01, 1.0), Vec3::ZERO);
    let (view, _) = render_view(&scene, &cam, 1, &options(256));
    let mean = view.rgb.iter().map(|p| p.x as f64).sum::<f64>() / view.rgb.len() as f64;
    assert!((mean / expected - 1.0).abs() < 0.01, "floor radiance {mean} vs analytic {expected}");
}

#[test]
fn a_sharp_edge_renders_as_the_tent_filtered_step() {
    // A black wall covering the left of the view in front of a uniform environment of radiance 1.
    let cam = Camera::look_at("edge", 32, 8, 0.1, Vec3::new(0.0, -1.0, 0.0), Vec3::ZERO);
    let black = Material::Diffuse { texture: Texture::Constant { color: [0.0; 3] } };
    // The wall's right edge at world x = e_x projects to image column 16, between pixels 15 and 16, where
    // the tent (0.125 and 0.875) differs from a box (0 and 1) and from Mitsuba's Gaussian (0.16, 0.84).
    let (x0, _) = cam.project(Vec3::ZERO).unwrap();
    let (x1, _) = cam.project(Vec3::new(0.01, 0.0, 0.0)).unwrap();
    let per_m = (x1.x - x0.x) / 0.01;
    let e_x = (16.0 - x0.x) / per_m;
    let (near, far) = if per_m > 0.0 { (-1.0, e_x) } else { (e_x, 1.0) };
    let wall = Instance {
        id: 1,
        mesh: box_mesh(Vec3::new(0.5 * (near + far), 0.0, 0.0), Vec3::new(0.5 * (far - near), 0.001, 1.0)),
        material: black,
    };
    let scene = RenderScene::new(vec![wall], &[], uniform_env(1.0)).unwrap();
    let (view, _) = render_view(&scene, &cam, 1, &options(8192));
    // The step's edge at column e: pixel k (centre k + 0.5) sees the tent's share beyond it.
    let edge = cam.project(Vec3::new(e_x, -0.001, 0.0)).unwrap().0.x;
    let bright = |d: f32| match d {
        d if d <= -1.0 => 0.0,
        d if d <= 0.0 => 0.5 * (1.0 + d).powi(2),
        d if d <= 1.0 => 1.0 - 0.5 * (1.0 - d).powi(2),
        _ => 1.0,
    };
    for y in 0..cam.height {
        for x in 0..cam.width {
            let d = x as f32 + 0.5 - edge;
            let want = if per_m > 0.0 { bright(d) } else { bright(-d) };
            let got = view.rgb[(y * cam.width + x) as usize].x;
            // 8192 samples splatted into ≈ 4 pixels: the standard error of a share is below 0.004.
            assert!((got - want).abs() < 0.015, "pixel ({x}, {y}) at {d:+.2} px from the edge: {got} vs {want}");
        }
    }
}
