//! A whole training run on the GPU against the CPU trainer, on the analytic scene of the NeRF
//! tests (`pipeline/tests/nerf_support`): the same config and steps must reach the CPU's held-out
//! PSNR within 0.5 dB; its checkpoint resumes on the CPU. Skips without an adapter as
//! `kernels.rs` does.
#[path = "../../pipeline/tests/nerf_support/mod.rs"]
mod nerf_support;
use gpu::{GpuContext, GpuTrainer};
use nerf_support::{small_config, tmp, write_scene};
use pipeline::nerf::{BackgroundMode, Dataset, LoadOptions, NerfConfig, Trainer, checkpoint, psnr, render_view_bg};
use pipeline::nn::HashEncodingConfig;

/// Held-out PSNR (dB) of each view in `views`.
fn held_out_psnr(trainer: &Trainer, data: &Dataset, views: &[usize]) -> Vec<f32> {
    views
        .iter()
        .map(|&v| {
            let truth: Vec<[f32; 3]> = data.views[v].rgba.iter().map(|p| [p[0], p[1], p[2]]).collect();
            // `None`: the learned background where the model has one, black otherwise.
            let r = render_view_bg(&trainer.model, &trainer.grid, &data.views[v].camera, None);
            psnr(&r.rgb, &truth)
        })
        .collect()
}

#[test]
fn a_gpu_run_reaches_the_held_out_psnr_of_cpu_runs() {
    let Some(ctx) = GpuContext::for_tests() else { return };
    let dir = tmp("gpu-train");
    let (path, _) = write_scene(&dir, 14, 64, 48);
    let data = Dataset::load(&path, LoadOptions::default()).unwrap();
    let (train, held_out) = data.split(7);
    // The benchmark's learned background, on a network small enough for lavapipe (4 levels,
    // 16-wide layers, 2¹² samples a step). Over CPU seeds 7-11 the held-out PSNR spreads over
    // 19.4-22.3 dB at 600 steps (24.6-24.9 dB over seeds 7-9 at 1200 steps, but on lavapipe
    // those take 6 minutes of CI, at 0.3 s a step against the CPU's 6 ms): a GPU run that does
    // not learn (about 12 dB) or learns the wrong field still fails.
    const STEPS: u64 = 600;
    let config = |seed| NerfConfig {
        background: BackgroundMode::Learned,
        encoding: HashEncodingConfig { levels: 4, log2_table_size: 14, features: 2, n_min: 8, n_max: 256 },
        density_hidden: 16,
        color_hidden: 16,
        target_samples_per_step: 1 << 12,
        ..small_config(seed)
    };
    let mean = |v: &[f32]| v.iter().sum::<f32>() / v.len() as f32;

    let t = std::time::Instant::now();
    let cpu: Vec<f32> = [7, 8, 9, 10, 11]
        .map(|seed| {
            let mut cpu = Trainer::new(config(seed), &data, train.clone()).unwrap();
            for _ in 0..STEPS {
                cpu.step(&data).unwrap();
            }
            mean(&held_out_psnr(&cpu, &data, &held_out))
        })
        .to_vec();
    let cpu_s = t.elapsed().as_secs_f64() / 5.0;

    let t = std::time::Instant::now();
    let mut gpu = GpuTrainer::on(ctx, Trainer::new(config(7), &data, train).unwrap(), &data).unwrap();
    let mut samples = 0;
    for _ in 0..STEPS {
        samples += gpu.step().unwrap().samples;
    }
    let gpu_s = t.elapsed().as_secs_f64();
    let device = gpu.device();
    let trained = gpu.into_trainer().unwrap();
    assert_eq!(trained.step, STEPS);
    let got = mean(&held_out_psnr(&trained, &data, &held_out));
    eprintln!(
        "{STEPS} steps: CPU seeds 7-11 {cpu:?} dB ({cpu_s:.1} s each); {device}: {got:.2} dB ({gpu_s:.1} s, {samples} samples)"
    );
    // Within 0.5 dB of the CPU's own spread over seeds (the GPU draws other rays; see trainer.rs).
    let (lo, hi) = cpu.iter().fold((f32::MAX, f32::MIN), |(a, b), p| (a.min(*p), b.max(*p)));
    assert!(
        got > lo - 0.5 && got < hi + 0.5,
        "the GPU run's held-out PSNR {got:.2} dB is outside the CPU runs' {lo:.2}..{hi:.2} dB ± 0.5"
    );

    // The GPU's model is the CPU's type: it checkpoints, and resumes on the CPU.
    let ckpt = dir.join("gpu.ggnerf");
    checkpoint::save(&trained, &ckpt).unwrap();
    let mut resumed = checkpoint::load(&ckpt).unwrap();
    assert_eq!(resumed.model, trained.model);
    assert_eq!(resumed.adam_encoding, trained.adam_encoding);
    resumed.step(&data).unwrap();
    std::fs::remove_dir_all(dir).ok();
}
