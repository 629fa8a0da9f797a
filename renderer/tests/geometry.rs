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
    assert!(misses.is_empty(), "{} of {rays} rays leaked through the mesh, e.g. {:?}", misses.len(), &misses[..misses.len().min(5)]);
}
