//! A liquid in a glass: a second dielectric (water, IOR 1.333) of higher priority than the glass,
//! resolved from a spec. Rays see both interfaces (glass–water and water–air) with the relative
//! IORs the nested-dielectric code gives, and a white furnace with the filled glass conserves
//! energy.
use glam::Vec3;
use renderer::render::{camera_key, render_view};
use renderer::{EnvironmentLight, Instance, RenderOptions, RenderScene, SpecularBranch, VertexKind, trace_specular};
use scenes::{Camera, ResolvedScene, SceneSpec};
use std::path::Path;

const SPEC: &str = r#"
name = "liquid"
seed = 3
[desk]
size = [0.6, 0.5]
thickness = 0.02
texture = { type = "constant", color = [1.0, 1.0, 1.0] }
[[objects]]
kind = "cylindrical_cup"
position = [0.0, 0.0]
yaw_deg = 0.0
liquid = { fill = 0.6 }
[environment]
type = "uniform"
radiance = [1.0, 1.0, 1.0]
[rigs.panoramic]
views = 1
width = 48
height = 32
[render]
spp = 64
max_depth = 64
"#;

fn filled_cup(fill: Option<f32>) -> ResolvedScene {
    let text = match fill {
        Some(f) => SPEC.replace("fill = 0.6", &format!("fill = {f}")),
        None => SPEC.replace("liquid = { fill = 0.6 }\n", ""),
    };
    SceneSpec::from_toml(&text, Path::new("liquid.toml")).unwrap().resolve().unwrap()
}

/// The (n1, n2) of every refraction along the transmitted specular path.
fn refractions(scene: &RenderScene, origin: Vec3, dir: Vec3) -> Vec<(f32, f32)> {
    let path = trace_specular(scene, origin, dir, SpecularBranch::Transmit, 32);
    path.vertices.iter().filter(|v| v.kind == VertexKind::Refraction).map(|v| (v.n1, v.n2)).collect()
}

fn assert_pairs(got: &[(f32, f32)], want: &[(f32, f32)]) {
    assert_eq!(got.len(), want.len(), "refractions {got:?}, expected {want:?}");
    for (g, w) in got.iter().zip(want) {
        assert!((g.0 - w.0).abs() < 1e-6 && (g.1 - w.1).abs() < 1e-6, "refractions {got:?}, expected {want:?}");
    }
}

#[test]
fn liquid_has_a_glass_water_and_a_water_air_interface() {
    let resolved = filled_cup(Some(0.6));
    let cup = &resolved.objects[0];
    let liquid = cup.liquid.as_ref().expect("the spec fills the cup");
    let scenes::Shape::Glass { glass } = cup.shape else { panic!("a cup is glass") };
    let [lo, hi] = glass.cavity();
    assert!((liquid.level - (lo + 0.6 * (hi - lo))).abs() < 1e-6);
    let scene = RenderScene::from_resolved(&resolved).unwrap();
    let (g, w) = (1.5, scenes::material::IOR_WATER);
    // Straight down the axis: air → water at the free surface, water → glass at the liquid's
    // bottom inside the base (the base's top face, inside the water, is no interface), glass → air.
    let down = refractions(&scene, Vec3::new(0.0, 0.0, 0.5), -Vec3::Z);
    assert_pairs(&down, &[(1.0, w), (w, g), (g, 1.0)]);
    // Sideways through the wall below the level, through the axis (normal incidence, no bending):
    // air → glass, glass → water, water → glass, glass → air.
    let z = 0.5 * (lo + liquid.level);
    let side = refractions(&scene, Vec3::new(-0.3, 0.0, z), Vec3::X);
    assert_pairs(&side, &[(1.0, g), (g, w), (w, g), (g, 1.0)]);
    // Above the level the same ray crosses two glass walls with air between them.
    let above = refractions(&scene, Vec3::new(-0.3, 0.0, 0.5 * (liquid.level + hi)), Vec3::X);
    assert_pairs(&above, &[(1.0, g), (g, 1.0), (1.0, g), (g, 1.0)]);
    // Without the liquid the path below the level is glass/air only.
    let empty = RenderScene::from_resolved(&filled_cup(None)).unwrap();
    assert_pairs(&refractions(&empty, Vec3::new(-0.3, 0.0, z), Vec3::X), &[(1.0, g), (g, 1.0), (1.0, g), (g, 1.0)]);
}

/// The cup of [`SPEC`] with (or without) its liquid, floating 5 cm above where the desk would be,
/// as bare instances: no desk, so nothing but the glass and the liquid scatters.
fn floating(resolved: &ResolvedScene, with_liquid: bool) -> RenderScene {
    let cup = &resolved.objects[0];
    let lift = scenes::Pose::new(glam::Quat::IDENTITY, Vec3::new(0.0, 0.0, 0.05));
    let mut instances = vec![Instance { id: 1, mesh: cup.world_mesh().transformed(&lift), material: cup.material.clone() }];
    if with_liquid {
        let l = cup.liquid.as_ref().unwrap();
        let mesh = cup.liquid_mesh().unwrap().transformed(&cup.world_from_object).transformed(&lift);
        instances.push(Instance { id: 1, mesh, material: l.material() });
    }
    RenderScene::new(instances, &[], EnvironmentLight::Procedural(resolved.environment.clone())).unwrap()
}

#[test]
fn white_furnace_with_a_filled_glass_renders_the_environment_radiance() {
    let resolved = filled_cup(Some(0.7));
    let cam = Camera::look_at("furnace", 48, 32, 0.6, Vec3::new(0.0, -0.3, 0.27), Vec3::new(0.0, 0.0, 0.1));
    let mut opts = RenderOptions::from_settings(&resolved.render, 5);
    opts.clamp = 0.0;
    for with_liquid in [true, false] {
        let scene = floating(&resolved, with_liquid);
        // The camera really sees through the water (otherwise the test would be vacuous).
        let towards = (Vec3::new(0.0, 0.0, 0.08) - cam.centre()).normalize();
        let through = refractions(&scene, cam.centre(), towards);
        assert_eq!(through.iter().any(|&(_, n2)| n2 == scenes::material::IOR_WATER), with_liquid, "{through:?}");
        let (view, _) = render_view(&scene, &cam, camera_key("furnace", "furnace"), &opts);
        let glass: Vec<Vec3> = view.rgb.iter().zip(&view.mask).filter(|(_, m)| **m == 1).map(|(p, _)| *p).collect();
        assert!(glass.len() > 100, "the glass is in view: {} px", glass.len());
        let mean = glass.iter().copied().sum::<Vec3>() / glass.len() as f32;
        assert!((mean - Vec3::ONE).abs().max_element() < 0.01, "liquid {with_liquid}: mean over the glass {mean}");
    }
}
