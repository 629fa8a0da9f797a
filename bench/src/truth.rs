//! Ground-truth point sets: dense samples of the true surfaces (the `truth` method's cloud and
//! the reference the metrics compare against). World frame, metres.
use glam::Vec3;
use pipeline::PointCloud;
use scenes::ResolvedScene;

/// Surface points per square metre of true surface (one per 1.5 mm × 1.5 mm).
pub const SURFACE_DENSITY: f64 = 1.0 / (0.0015 * 0.0015);

/// A dense sample of each object's true surface (world frame), in `scene.objects` order, with
/// the sample's outward normals.
pub fn object_surfaces(scene: &ResolvedScene, seed: u64) -> Vec<(Vec<Vec3>, Vec<Vec3>)> {
    scene
        .objects
        .iter()
        .map(|o| {
            let mesh = o.world_mesh();
            let n = (mesh.area() * SURFACE_DENSITY).ceil() as usize;
            mesh.sample_surface(n, scenes::rng::hash(seed, &[o.id as u64])).into_iter().unzip()
        })
        .collect()
}

/// Mixed into the scene seed for the `truth` method's surface sample.
pub const TRUTH_SAMPLE_SEED: u64 = 0x7275_7468;
/// Margin of the `truth` method's desk patch around the objects, m.
pub const TRUTH_DESK_MARGIN_M: f32 = 0.08;

/// The `truth` method's cloud of a scene, as the benchmark samples it ([`truth_cloud`] with the
/// scene's seed mixed with [`TRUTH_SAMPLE_SEED`], the desk [`TRUTH_DESK_MARGIN_M`] around the
/// objects); world frame, m.
pub fn method_cloud(scene: &ResolvedScene) -> PointCloud {
    truth_cloud(scene, scene.seed ^ TRUTH_SAMPLE_SEED, TRUTH_DESK_MARGIN_M)
}

/// A scene cloud of every object's surface plus the desk top inside `margin`
/// (m) of the objects' layout, with normals, as a perfect reconstruction would give.
pub fn truth_cloud(scene: &ResolvedScene, seed: u64, margin: f32) -> PointCloud {
    let mut cloud = PointCloud::default();
    for (points, normals) in object_surfaces(scene, seed) {
        cloud.points.extend(points);
        cloud.normals.extend(normals);
    }
    let (mut lo, mut hi) = (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN));
    for o in &scene.objects {
        let c = o.world_from_object.translation;
        let r = o.shape.bounding_radius();
        lo = lo.min(c - Vec3::splat(r));
        hi = hi.max(c + Vec3::splat(r));
    }
    let half = glam::Vec2::new(scene.desk.size[0], scene.desk.size[1]) * 0.5;
    let x0 = (lo.x - margin).max(-half.x);
    let x1 = (hi.x + margin).min(half.x);
    let y0 = (lo.y - margin).max(-half.y);
    let y1 = (hi.y + margin).min(half.y);
    let step = 0.003;
    let mut y = y0;
    while y <= y1 {
        let mut x = x0;
        while x <= x1 {
            let p = Vec3::new(x, y, 0.0);
            // Desk points under an object's base are not visible to anyone: leave them out.
            let covered = scene.objects.iter().any(|o| {
                let local = o.world_from_object.inverse().transform_point(p);
                local.truncate().length() < 0.9 * o.shape.bounding_radius().min(footprint_radius(&o.shape))
            });
            if !covered {
                cloud.points.push(p);
                cloud.normals.push(Vec3::Z);
            }
            x += step;
        }
        y += step;
    }
    cloud
}

/// Radius of the part of an object's base that touches the desk, m.
fn footprint_radius(shape: &scenes::Shape) -> f32 {
    use scenes::glassware::Glassware;
    match shape {
        scenes::Shape::Glass { glass } => match glass {
            Glassware::CylindricalCup(c) => c.radius_bottom,
            Glassware::PrismaticCup(c) => c.radius_bottom * (std::f32::consts::PI / c.sides as f32).cos(),
            Glassware::Mug(m) => m.radius,
            Glassware::WineGlass(w) => w.foot_radius,
        },
        scenes::Shape::Box { half_extents } => half_extents.x.min(half_extents.y),
        scenes::Shape::Can { radius, .. } => *radius,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use pipeline::pose::{PoseConfig, SymmetryClass, estimate_pose};
    use pipeline::segment::{SegmentConfig, segment_scene};
    use scenes::SceneSpec;
    use scenes::glassware::Glassware;

    /// The `truth` method's cloud, as the benchmark makes it (the surface sample, then the
    /// chain's voxel filter), segments into every object of the default preset's scenes, each
    /// mug a key region with its handle.
    #[test]
    fn the_truth_cloud_of_seeds_1_to_4_segments_into_every_object_and_the_mug_keeps_its_handle() {
        for seed in 1..=4 {
            let mut spec = SceneSpec::load("default").unwrap();
            spec.seed = seed;
            let scene = spec.resolve().unwrap();
            // The sample holds the objects' points first, in scene order, then the desk's.
            let sizes: Vec<usize> =
                object_surfaces(&scene, scene.seed ^ TRUTH_SAMPLE_SEED).iter().map(|(p, _)| p.len()).collect();
            let object_of = |i: usize| {
                let mut end = 0;
                sizes.iter().position(|n| {
                    end += n;
                    i < end
                })
            };
            let (cloud, merged) =
                method_cloud(&scene).voxel_down_sample(crate::config::CloudSettings::default().voxel_m).unwrap();
            // A voxel belongs to the object that most of its merged samples come from.
            let label: Vec<Option<usize>> = merged
                .iter()
                .map(|m| {
                    let mut counts = vec![0usize; sizes.len() + 1];
                    for &i in m {
                        counts[object_of(i).unwrap_or(sizes.len())] += 1;
                    }
                    let best = (0..counts.len()).max_by_key(|&k| counts[k]).unwrap();
                    (best < sizes.len()).then_some(best)
                })
                .collect();
            let seg = segment_scene(&cloud, &SegmentConfig::default()).unwrap();
            let points: Vec<usize> = seg.segments.iter().map(|s| s.features.points).collect();
            assert_eq!(seg.segments.len(), scene.objects.len(), "seed {seed}: segments of {points:?} points");
            for (k, object) in scene.objects.iter().enumerate() {
                let truth = label.iter().filter(|l| **l == Some(k)).count();
                let (best, iou) = seg
                    .segments
                    .iter()
                    .map(|s| {
                        let inside = s.indices.iter().filter(|&&i| label[i] == Some(k)).count();
                        (s, inside as f32 / (s.indices.len() + truth - inside) as f32)
                    })
                    .max_by(|a, b| a.1.total_cmp(&b.1))
                    .unwrap();
                // The voxels within the desk band (4 mm) are the desk's: a thick glass base loses
                // its lowest ring to it.
                assert!(iou >= 0.8, "seed {seed}, {}: IoU {iou}", object.name);
                if let scenes::Shape::Glass { glass: Glassware::Mug(_) } = object.shape {
                    let pose = estimate_pose(best, &seg.plane, &PoseConfig::default()).unwrap();
                    assert_eq!(pose.class, SymmetryClass::KeyRegion, "seed {seed}: the mug (IoU {iou})");
                }
            }
        }
    }
}
