//! Ray queries where a naive tracer fails (issue 21, defects 1 and 3): surfaces closer to the
//! ray origin than obvhs's box-entry floor, and rays through the shared edges and vertices of a
//! closed mesh.
use glam::{Quat, Vec2, Vec3};
use renderer::geometry::{Geometry, NO_PRIM, OBVHS_BOX_FLOOR};
use scenes::lathe::{Azimuth, revolve};
use scenes::{Pose, TriMesh};

/// A unit-ish closed glass-like mesh: a revolved sphere (shared edges along every meridian and
/// parallel, a vertex fan at each pole), centred at `centre`.
fn sphere(centre: Vec3, r: f32, steps: usize) -> TriMesh {
    let profile: Vec<Vec2> = (0..=steps)
        .map(|i| {
            let phi = std::f32::consts::PI * i as f32 / steps as f32;
            Vec2::new(if i == 0 || i == steps { 0.0 } else { r * phi.sin() }, -r * phi.cos())
        })
        .collect();
    revolve(&profile, Azimuth::Faceted(steps as u32 * 2)).transformed(&Pose::new(Quat::from_rotation_x(0.3), centre))
}

/// A square of side 2 `half` in the plane z = `z`, facing +z.
fn square(z: f32, half: f32) -> TriMesh {
    let mut m = TriMesh::default();
    for (x, y) in [(-half, -half), (half, -half), (half, half), (-half, half)] {
        m.push_vertex(Vec3::new(x, y, z));
    }
    m.push_flat_triangle([0, 1, 2]);
    m.push_flat_triangle([0, 2, 3]);
    m
}

#[test]
fn a_surface_10_um_in_front_of_the_origin_is_hit_and_blocks() {
    // A desk top 10 µm under a glass bottom: the ray leaving the desk upwards must see the glass.
    for gap in [1e-5f32, 5e-5, OBVHS_BOX_FLOOR, 2e-4] {
        let g = Geometry::build(&[&square(0.5 + gap, 0.05)]).unwrap();
        let origin = Vec3::new(0.01, -0.02, 0.5);
        let h = g.intersect(origin, Vec3::Z, f32::INFINITY, NO_PRIM).unwrap_or_else(|| panic!("gap {gap}: missed"));
        assert!((h.t - gap).abs() < 1e-6, "gap {gap}: t = {}", h.t);
        assert!(!g.unoccluded(origin, Vec3::Z, 1.0, NO_PRIM), "gap {gap}: the shadow ray passed");
        // Slanted rays too (the setback is along the ray).
        let dir = Vec3::new(0.3, 0.2, 1.0).normalize();
        let h = g.intersect(origin, dir, f32::INFINITY, NO_PRIM).unwrap_or_else(|| panic!("gap {gap}: slanted missed"));
        assert!((h.t - gap / dir.z).abs() < 2e-6, "gap {gap}: slanted t = {}", h.t);
        // Behind the origin is not a hit, and tmax short of the surface is no occlusion.
        assert!(g.intersect(origin, -Vec3::Z, f32::INFINITY, NO_PRIM).is_none());
        assert!(g.unoccluded(origin, Vec3::Z, 0.5 * gap, NO_PRIM));
    }
}

#[test]
fn rays_through_shared_edges_and_vertices_of_a_closed_mesh_never_leak() {
    // From points inside a closed mesh, aim at its vertices and at points on its edges: with a
    // watertight test every ray hits the mesh (Möller–Trumbore misses some along shared edges).
    let centre = Vec3::new(0.31, -0.17, 0.08);
    let mesh = sphere(centre, 0.04, 24);
    let g = Geometry::build(&[&mesh]).unwrap();
    let insides = [centre, centre + Vec3::new(0.011, -0.007, 0.013), centre + Vec3::new(-0.02, 0.015, -0.009)];
    let (mut rays, mut misses) = (0usize, Vec::new());
    for t in 0..mesh.len() {
        let [a, b, c] = mesh.triangle(t);
        let targets = [a, b, c, 0.5 * (a + b), 0.5 * (b + c), 0.5 * (c + a), a.lerp(b, 0.3), b.lerp(c, 0.71), c.lerp(a, 0.137)];
        for &o in &insides {
            for &p in &targets {
                rays += 1;
                let dir = (p - o).normalize();
                if g.intersect(o, dir, f32::INFINITY, NO_PRIM).is_none() {
                    misses.push((o, p));
                }
                if g.unoccluded(o, dir, 1.0, NO_PRIM) {
                    misses.push((o, p));
                }
            }
        }
    }
    assert!(
        misses.is_empty(),
        "{} of {rays} rays leaked through the mesh, e.g. {:?}",
        misses.len(),
        &misses[..misses.len().min(5)]
    );
}

/// Mean radiance (luminance) over the lower third of the cup's pixels, and its standard error from
/// two renders with independent seeds.
fn base_radiance(resolved: &scenes::ResolvedScene, cup: u16, camera: &scenes::Camera) -> (f64, f64) {
    use renderer::{RenderOptions, RenderScene, render_view};
    let scene = RenderScene::from_resolved(resolved).unwrap();
    let renders: Vec<_> = [5u64, 6]
        .iter()
        .map(|&seed| {
            let mut o = RenderOptions::from_settings(&resolved.render, seed);
            o.spp = 64;
            render_view(&scene, camera, 1, &o).0
        })
        .collect();
    let w = camera.width as usize;
    let rows: Vec<usize> = renders[0].mask.iter().enumerate().filter(|(_, m)| **m == cup).map(|(i, _)| i / w).collect();
    let (top, bottom) = (*rows.iter().min().unwrap(), *rows.iter().max().unwrap());
    let cut = bottom - (bottom - top) / 3;
    let pixels: Vec<usize> = (0..renders[0].mask.len()).filter(|&i| renders[0].mask[i] == cup && i / w >= cut).collect();
    let lum = |v: Vec3| (0.2126 * v.x + 0.7152 * v.y + 0.0722 * v.z) as f64;
    let n = pixels.len() as f64;
    let mean = pixels.iter().map(|&i| 0.5 * (lum(renders[0].rgb[i]) + lum(renders[1].rgb[i]))).sum::<f64>() / n;
    // Var of one pixel's estimate from the difference of the two renders; the mean of n pixels
    // of two renders each has variance var / (2n).
    let var = pixels.iter().map(|&i| (lum(renders[0].rgb[i]) - lum(renders[1].rgb[i])).powi(2) / 2.0).sum::<f64>() / n;
    (mean, (var / (2.0 * n)).sqrt())
}

#[test]
fn a_glass_standing_on_the_desk_renders_as_one_lifted_a_fifth_of_a_millimetre() {
    // The desk sits 10 µm under every object; before the setback, rays leaving the desk under a
    // glass skipped its bottom and the base rendered 6–13 % too bright.
    let resolved = scenes::SceneSpec::load("tiny").unwrap().resolve().unwrap();
    let cup = resolved.objects.iter().find(|o| o.shape.kind() == "cylindrical_cup").unwrap();
    let base = cup.world_from_object.translation;
    let eye = base + Vec3::new(0.0, -0.22, 0.045);
    let camera = scenes::Camera::look_at("base", 64, 48, 0.35, eye, base + Vec3::new(0.0, 0.0, 0.012));
    let standing = base_radiance(&resolved, cup.id, &camera);
    let mut lifted_scene = resolved.clone();
    for o in &mut lifted_scene.objects {
        o.world_from_object.translation.z += 2e-4;
    }
    let lifted = base_radiance(&lifted_scene, cup.id, &camera);
    let sigma = (standing.1.powi(2) + lifted.1.powi(2)).sqrt();
    let diff = standing.0 - lifted.0;
    assert!(
        diff.abs() < 4.0 * sigma + 0.01 * lifted.0,
        "the base standing on the desk {:.4} vs lifted 0.2 mm {:.4} (difference {:+.1} %, σ {:.4})",
        standing.0,
        lifted.0,
        100.0 * diff / lifted.0,
        sigma
    );
}
