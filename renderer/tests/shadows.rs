//! Transparent glass shadows against exact caustics: a tinted glass pane stands upright on a white
//! floor beside an area light, so one patch of floor sees the light only through the pane (at
//! incidences on both sides of the critical angle, 30–48°) and another sees it directly and by
//! its reflection in the pane. `CausticMode::Transparent` (straight shadow rays with slab Fresnel
//! and Beer–Lambert) must give both patches within 2 % of `CausticMode::Exact` (BSDF-sampled
//! refraction and reflection chains), per RGB channel.
use glam::Vec3;
use renderer::{CausticMode, EnvironmentLight, Instance, RenderOptions, RenderScene, render_view};
use scenes::scene::box_mesh;
use scenes::{AreaLight, Camera, Environment, Material, RenderSettings, Texture};

/// Pane thickness, m (a cup wall is 2–3 mm).
const PANE: f32 = 0.003;

fn scene() -> RenderScene {
    let floor = Instance {
        id: 1,
        mesh: box_mesh(Vec3::new(0.0, 0.0, -0.01), Vec3::new(0.5, 0.5, 0.01)),
        material: Material::Diffuse { texture: Texture::Constant { color: [0.8; 3] } },
    };
    // Tinted: over ~4 mm of glass, red passes, green loses ~8 %, blue ~25 %.
    let pane = Instance {
        id: 2,
        mesh: box_mesh(Vec3::new(0.0, 0.0, 0.075 + 1e-4), Vec3::new(0.5 * PANE, 0.15, 0.075)),
        material: Material::Dielectric { ior: 1.5, absorption: [0.0, 20.0, 70.0], priority: 1 },
    };
    let light = AreaLight::facing_down(Vec3::new(0.09, 0.0, 0.10), 0.08, 0.08, [20.0; 3]);
    let black = EnvironmentLight::Procedural(Environment::Uniform { radiance: [0.0; 3] });
    RenderScene::new(vec![floor, pane], &[light], black).unwrap()
}

/// Mean RGB of a 16 mm patch of floor centred at `x` (m), seen from straight above, and the
/// standard error of that mean from two renders with independent seeds.
fn patch(scene: &RenderScene, x: f32, caustics: CausticMode) -> (Vec3, Vec3) {
    let camera = Camera::look_at("patch", 24, 24, 0.04, Vec3::new(x, -0.02, 0.4), Vec3::new(x, 0.0, 0.0));
    let renders: Vec<Vec<Vec3>> = [21u64, 22]
        .iter()
        .map(|&seed| {
            let mut o = RenderOptions::from_settings(&RenderSettings::default(), seed);
            o.spp = if caustics == CausticMode::Exact { 4096 } else { 512 };
            o.clamp = 0.0;
            o.caustics = caustics;
            let (view, _) = render_view(scene, &camera, 1, &o);
            assert!(view.mask.iter().all(|&m| m == 1), "the patch at x = {x} must show only floor");
            view.rgb
        })
        .collect();
    let n = renders[0].len() as f32;
    let mean = renders.iter().flatten().copied().sum::<Vec3>() / (2.0 * n);
    let var = renders[0].iter().zip(&renders[1]).map(|(a, b)| (*a - *b) * (*a - *b) / 2.0).sum::<Vec3>() / n;
    (mean, (var / (2.0 * n)).powf(0.5))
}

#[test]
fn transparent_glass_shadows_match_exact_caustics_within_two_percent() {
    let scene = scene();
    for (what, x) in [("behind the pane (light only through it)", -0.04f32), ("in front (direct + reflection)", 0.025)] {
        let (exact, se_exact) = patch(&scene, x, CausticMode::Exact);
        let (transparent, se_transparent) = patch(&scene, x, CausticMode::Transparent);
        let rel = (transparent - exact) / exact;
        let noise = (se_exact * se_exact + se_transparent * se_transparent).powf(0.5) / exact;
        eprintln!("{what}: exact {exact:.4} ± {se_exact:.4}, transparent {transparent:.4} ± {se_transparent:.4}, rel {rel:+.4}");
        // The exact estimate must be precise enough for a 2 % comparison to mean something.
        assert!(noise.max_element() < 0.006, "{what}: relative noise {noise} too large for the comparison");
        assert!(
            rel.abs().max_element() < 0.02,
            "{what}: transparent {transparent} vs exact {exact} (relative {rel}, noise {noise})"
        );
    }
}
