//! The `truth` method's cloud, as the benchmark makes it (the surface sample, then the chain's
//! voxel filter), segments into every object of the default preset's scenes, each mug a key
//! region with its handle.
use bench::config::CloudSettings;
use bench::truth::{TRUTH_SAMPLE_SEED, method_cloud, object_surfaces};
use pipeline::pose::{PoseConfig, SymmetryClass, estimate_pose};
use pipeline::segment::{SegmentConfig, segment_scene};
use scenes::SceneSpec;
use scenes::glassware::Glassware;

#[test]
fn the_truth_cloud_of_seeds_1_to_4_segments_into_every_object_and_the_mug_keeps_its_handle() {
    for seed in 1..=4 {
        let mut spec = SceneSpec::load("default").unwrap();
        spec.seed = seed;
        let scene = spec.resolve().unwrap();
        // The sample holds the objects' points first, in scene order, then the desk's.
        let sizes: Vec<usize> = object_surfaces(&scene, scene.seed ^ TRUTH_SAMPLE_SEED).iter().map(|(p, _)| p.len()).collect();
        let object_of = |i: usize| {
            let mut end = 0;
            sizes.iter().position(|n| {
                end += n;
                i < end
            })
        };
        let (cloud, merged) = method_cloud(&scene).voxel_down_sample(CloudSettings::default().voxel_m).unwrap();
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
