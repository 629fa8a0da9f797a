//! Samples per second of the NeRF on both backends in one run: the network alone (forward and
//! backward of the default model on batches of samples along rays over the default scene's
//! bound), and, with `--data`, whole training steps on a data set.
//!
//! `cargo run --release -p gpu --example nerf_throughput -- [--samples N] [--batches B]
//! [--data <transforms.json> --steps S]`
use glam::Vec3;
use gpu::shaders::SampleRecord;
use gpu::{AdapterChoice, GpuContext, GpuNerf, GpuTrainer, Kernels};
use pipeline::nerf::model::SampleCache;
use pipeline::nerf::{Aabb, Dataset, LoadOptions, NerfConfig, NerfModel, Trainer};
use std::time::Instant;

fn main() {
    let mut args = std::env::args().skip(1);
    let (mut n, mut batches, mut data, mut steps) = (1usize << 14, 20usize, None, 100u64);
    while let Some(a) = args.next() {
        let mut value = || args.next().unwrap_or_else(|| panic!("{a} needs a value"));
        match a.as_str() {
            "--samples" => n = value().parse().expect("--samples: a count"),
            "--batches" => batches = value().parse().expect("--batches: a count"),
            "--data" => data = Some(value()),
            "--steps" => steps = value().parse().expect("--steps: a count"),
            other => panic!("unknown argument {other}"),
        }
    }
    let ctx = match GpuContext::new(AdapterChoice::Any) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(2);
        }
    };
    println!("wgpu adapter: {}", ctx.describe());
    network(&ctx, n, batches);
    if let Some(path) = data {
        training(ctx, &path, steps);
    }
}

fn network(ctx: &GpuContext, n: usize, batches: usize) {
    let bound = Aabb { min: Vec3::new(-0.28, -0.23, -0.02), max: Vec3::new(0.28, 0.26, 0.2) };
    let model = NerfModel::new(NerfConfig { floor_coverage: 0.0, ..Default::default() }, bound, &[]);
    let u = |k: u64, d: u64| scenes::rng::uniform(5, &[k, d]);
    let (mut points, mut dirs, mut recs) = (Vec::with_capacity(n), Vec::with_capacity(n), Vec::with_capacity(n));
    let dt = model.step_size();
    while points.len() < n {
        let k = points.len() as u64;
        let o = bound.min + (bound.max - bound.min) * Vec3::new(u(k, 0), u(k, 1), u(k, 2));
        let d = Vec3::new(u(k, 3) - 0.5, u(k, 4) - 0.5, u(k, 5) - 0.5).normalize();
        for i in 0..64.min(n - points.len()) {
            let p = (o + d * dt * i as f32).clamp(bound.min, bound.max);
            let q = bound.to_unit(p);
            points.push(p);
            dirs.push(d.to_array());
            recs.push(SampleRecord { pos: [q.x, q.y, q.z, 0.0], dir: [d.x, d.y, d.z, 0.0] });
        }
    }
    let dsigma: Vec<f32> = (0..n).map(|i| u(i as u64, 9) - 0.5).collect();
    let drgb: Vec<f32> = (0..3 * n).map(|i| u(i as u64, 10) - 0.5).collect();

    let mut cache = SampleCache::default();
    let mut grads = model.zero_grad();
    model.forward(&points, &dirs, &mut cache);
    model.backward(&mut cache, &dsigma, &drgb, &mut grads);
    let t = Instant::now();
    for _ in 0..batches {
        model.forward(&points, &dirs, &mut cache);
        model.backward(&mut cache, &dsigma, &drgb, &mut grads);
    }
    let cpu = (n * batches) as f64 / t.elapsed().as_secs_f64();

    let k = Kernels::new(ctx).expect("kernels compile");
    let check = ctx.upload("check", &[0u32, u32::MAX]);
    let net = GpuNerf::new(ctx, &k, &check, &model, None, n, 64).expect("the default model fits the wgpu kernels");
    net.set_samples(ctx, &recs).unwrap();
    ctx.queue.write_buffer(&net.dsigma, 0, bytemuck::cast_slice(&dsigma));
    let run = |times: usize| {
        for _ in 0..times {
            ctx.queue.write_buffer(net.color.output_grad(), 0, bytemuck::cast_slice(&drgb));
            let mut enc = ctx.device.create_command_encoder(&Default::default());
            net.record_forward(&k, &mut enc);
            net.record_backward(&k, &mut enc);
            ctx.queue.submit([enc.finish()]);
        }
        ctx.download::<f32>(&net.sigma, 1).unwrap();
    };
    run(1);
    let t = Instant::now();
    run(batches);
    let gpu = (n * batches) as f64 / t.elapsed().as_secs_f64();
    println!(
        "network forward + backward, {n} samples x {batches} batches: CPU ({} threads) {:.0} k samples/s, wgpu {:.0} k samples/s",
        rayon::current_num_threads(),
        cpu / 1e3,
        gpu / 1e3
    );
}

fn training(ctx: GpuContext, path: &str, steps: u64) {
    let data = Dataset::load(std::path::Path::new(path), LoadOptions::default()).expect("the data set loads");
    let (train, _) = data.split(8);
    let cfg = NerfConfig::default();
    let mut cpu = Trainer::new(cfg.clone(), &data, train.clone()).unwrap();
    let t = Instant::now();
    let mut samples = 0;
    for _ in 0..steps {
        samples += cpu.step(&data).unwrap().samples;
    }
    let cpu_rate = samples as f64 / t.elapsed().as_secs_f64();
    let mut gpu = GpuTrainer::on(ctx, Trainer::new(cfg, &data, train).unwrap(), &data).unwrap();
    let t = Instant::now();
    let mut gsamples = 0;
    for _ in 0..steps {
        gsamples += gpu.step().unwrap().samples;
    }
    let gpu_rate = gsamples as f64 / t.elapsed().as_secs_f64();
    println!(
        "training, {steps} steps from scratch: CPU {:.0} k samples/s, wgpu {:.0} k samples/s",
        cpu_rate / 1e3,
        gpu_rate / 1e3
    );
}
