//! The GPU radiance field against the CPU model it was uploaded from: σ at random points, and
//! whole held-out renders (colour, depth, opacity) and the density cloud, which read the model
//! only through `RadianceField`. Skips without an adapter as `kernels.rs` does.
#[path = "../../pipeline/tests/nerf_support/mod.rs"]
mod nerf_support;
use glam::Vec3;
use gpu::{GpuContext, GpuField};
use nerf_support::{small_config, tmp, write_scene};
use pipeline::nerf::{BackgroundMode, Dataset, DensityCloudConfig, LoadOptions, NerfConfig, RadianceField, Trainer};

#[test]
fn the_gpu_field_renders_and_extracts_what_the_cpu_model_does() {
    let Some(ctx) = GpuContext::for_tests() else { return };
    let dir = tmp("gpu-field");
    let (path, _) = write_scene(&dir, 8, 48, 36);
    let data = Dataset::load(&path, LoadOptions::default()).unwrap();
    let (train, held_out) = data.split(4);
    // A briefly trained model (surfaces begun, the grid culling), with a learned background.
    let cfg = NerfConfig { background: BackgroundMode::Learned, ..small_config(3) };
    let mut t = Trainer::new(cfg, &data, train).unwrap();
    for _ in 0..150 {
        t.step(&data).unwrap();
    }
    let gpu = GpuField::on(ctx, &t.model).unwrap();
    assert_eq!(gpu.model(), &t.model);

    let b = t.model.region;
    let points: Vec<Vec3> = (0..5000u64)
        .map(|i| b.min + b.extent() * Vec3::from_array(std::array::from_fn(|d| scenes::rng::uniform(9, &[i, d as u64]))))
        .collect();
    let (cpu_s, gpu_s) = (t.model.density(&points), gpu.density(&points));
    let scale = cpu_s.iter().fold(0.0f32, |m, v| m.max(*v));
    let worst = cpu_s.iter().zip(&gpu_s).map(|(a, b)| (a - b).abs() / (1e-3 + a.abs())).fold(0.0f32, f32::max);
    assert!(worst < 1e-3, "σ differs by {worst} relative (largest σ {scale})");

    for &v in &held_out {
        let cam = &data.views[v].camera;
        let (a, g) = (
            pipeline::nerf::render_view_bg(&t.model, &t.grid, cam, None),
            pipeline::nerf::render_view_bg(&gpu, &t.grid, cam, None),
        );
        let diff: Vec<f32> = a.rgb.iter().flatten().zip(g.rgb.iter().flatten()).map(|(x, y)| (x - y).abs()).collect();
        let mean = diff.iter().sum::<f32>() / diff.len() as f32;
        let max = diff.iter().fold(0.0f32, |m, d| m.max(*d));
        // Early termination can flip on a sample whose transmittance sits at the threshold.
        assert!(mean < 1e-4 && max < 1e-2, "view {v}: colour differs by {mean} on average, {max} at most");
        let depth = a.depth_z.iter().zip(&g.depth_z).map(|(x, y)| (x - y).abs()).sum::<f32>() / a.depth_z.len() as f32;
        assert!(depth < 1e-4, "view {v}: mean depth difference {depth} m");
    }

    let cloud_cfg = DensityCloudConfig { resolution: 64, sigma: 10.0, ..Default::default() };
    let (a, g) = (
        pipeline::nerf::density_cloud(&t.model, &t.grid, &t.cameras, &cloud_cfg).unwrap(),
        pipeline::nerf::density_cloud(&gpu, &t.grid, &t.cameras, &cloud_cfg).unwrap(),
    );
    let (na, ng) = (a.len() as f32, g.len() as f32);
    assert!(na > 100.0, "the trained model's cloud has {na} points");
    assert!((na - ng).abs() <= 0.002 * na + 2.0, "clouds of {na} and {ng} points");
    std::fs::remove_dir_all(dir).ok();
}
