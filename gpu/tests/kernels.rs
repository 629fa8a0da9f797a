//! Each kernel against the CPU code it mirrors, on random inputs: the network's forward pass
//! (σ, colour, background), its backward pass into every tensor's gradient, Adam, and the
//! non-finite check. They run on whatever Vulkan adapter exists (lavapipe in CI); without one
//! they print why and pass, unless `GLASSGRASP_REQUIRE_GPU=1` (set by CI) makes that a failure.
use glam::Vec3;
use gpu::shaders::SampleRecord;
use gpu::{GpuContext, GpuNerf, Kernels};
use pipeline::nerf::model::SampleCache;
use pipeline::nerf::{Aabb, NerfConfig, NerfModel};
use pipeline::nn::{AdamConfig, HashEncodingConfig, MlpCache};

fn u(seed: u64, i: u64) -> f32 {
    scenes::rng::uniform(seed, &[i])
}

/// A model with tables of order one (so that interpolation shows) on a bound that is not a cube.
fn model(config: NerfConfig) -> NerfModel {
    let bound = Aabb { min: Vec3::new(-0.4, -0.3, 0.0), max: Vec3::new(0.5, 0.3, 0.25) };
    let mut m = NerfModel::new(config, bound, &[]);
    m.encoding.params.iter_mut().enumerate().for_each(|(i, v)| *v = u(11, i as u64) - 0.5);
    m
}

fn small() -> NerfConfig {
    NerfConfig {
        encoding: HashEncodingConfig { levels: 6, log2_table_size: 10, features: 2, n_min: 4, n_max: 96 },
        density_hidden: 16,
        color_hidden: 24,
        geo_features: 8,
        floor_coverage: 0.0,
        ..Default::default()
    }
}

/// Random samples: unit-cube positions (with a few just outside, which the encoding clamps) and
/// unit directions; with their world positions for the CPU model.
fn samples(m: &NerfModel, n: usize) -> (Vec<SampleRecord>, Vec<Vec3>, Vec<[f32; 3]>) {
    let mut recs = Vec::with_capacity(n);
    let (mut world, mut dirs) = (Vec::new(), Vec::new());
    for i in 0..n as u64 {
        let p = Vec3::new(1.04 * u(1, 3 * i) - 0.02, 1.04 * u(1, 3 * i + 1) - 0.02, 1.04 * u(1, 3 * i + 2) - 0.02);
        let d = Vec3::new(u(2, 3 * i) - 0.5, u(2, 3 * i + 1) - 0.5, u(2, 3 * i + 2) - 0.5).normalize();
        recs.push(SampleRecord { pos: [p.x, p.y, p.z, 0.0], dir: [d.x, d.y, d.z, 0.0] });
        world.push(m.bound.min + p * m.bound.extent());
        dirs.push(d.to_array());
    }
    (recs, world, dirs)
}

/// max |a − b| / (atol + rtol · max|b|) over the whole tensor, which must stay ≤ 1.
fn assert_close(what: &str, gpu: &[f32], cpu: &[f32], atol: f32, rtol: f32) {
    assert_eq!(gpu.len(), cpu.len(), "{what}: lengths");
    let scale = cpu.iter().fold(0.0f32, |m, v| m.max(v.abs()));
    let (i, err) = gpu
        .iter()
        .zip(cpu)
        .map(|(a, b)| (a - b).abs())
        .enumerate()
        .fold((0, 0.0f32), |b, (i, e)| if e > b.1 { (i, e) } else { b });
    assert!(err <= atol + rtol * scale, "{what}: |gpu − cpu| = {err} at {i} ({} vs {}), scale {scale}", gpu[i], cpu[i]);
}

fn check_buffer(ctx: &GpuContext) -> wgpu::Buffer {
    ctx.upload("check", &[0u32, u32::MAX])
}

fn forward_on_both(config: NerfConfig, n: usize) {
    let Some(ctx) = GpuContext::for_tests() else { return };
    let k = Kernels::new(&ctx).unwrap();
    let check = check_buffer(&ctx);
    let m = model(config);
    let net = GpuNerf::new(&ctx, &k, &check, &m, None, n, n).unwrap();
    let (recs, world, dirs) = samples(&m, n);
    net.set_samples(&ctx, &recs).unwrap();
    net.set_ray_rows(&ctx, &recs).unwrap();
    let mut enc = ctx.device.create_command_encoder(&Default::default());
    net.record_forward(&k, &mut enc);
    ctx.queue.submit([enc.finish()]);
    let sigma: Vec<f32> = ctx.download(&net.sigma, n).unwrap();
    let rgb: Vec<f32> = ctx.download(net.color.output(), 3 * n).unwrap();
    let bg: Vec<f32> = ctx.download(net.background.output(), 3 * n).unwrap();

    let mut cache = SampleCache::default();
    m.forward(&world, &dirs, &mut cache);
    let mut bg_cache = MlpCache::default();
    m.background_forward(&dirs, &mut bg_cache);
    // σ is an exponential of the network: compare its logarithm's scale relatively.
    assert_close("sigma", &sigma, &cache.sigma, 1e-6, 1e-4);
    assert_close("rgb", &rgb, &cache.color.output, 1e-6, 1e-4);
    assert_close("background", &bg, &bg_cache.output, 1e-6, 1e-5);
}

#[test]
fn the_network_forward_pass_matches_the_cpu_model() {
    forward_on_both(small(), 777);
}

#[test]
fn the_default_network_forward_pass_matches_the_cpu_model() {
    // The benchmark's shapes: 16 levels of 2¹⁵ entries, 64-wide layers, 16 features.
    forward_on_both(NerfConfig { floor_coverage: 0.0, ..Default::default() }, 1500);
}

#[test]
fn gradients_and_adam_match_the_cpu_model() {
    let Some(ctx) = GpuContext::for_tests() else { return };
    let k = Kernels::new(&ctx).unwrap();
    let check = check_buffer(&ctx);
    let mut m = model(small());
    let n = 900;
    let net = GpuNerf::new(&ctx, &k, &check, &m, None, n, n).unwrap();
    let (recs, world, dirs) = samples(&m, n);
    let dsigma: Vec<f32> = (0..n as u64).map(|i| 0.01 * (u(5, i) - 0.5)).collect();
    let drgb: Vec<f32> = (0..3 * n as u64).map(|i| u(6, i) - 0.5).collect();
    let dbg: Vec<f32> = (0..3 * n as u64).map(|i| u(7, i) - 0.5).collect();
    net.set_samples(&ctx, &recs).unwrap();
    net.set_ray_rows(&ctx, &recs).unwrap();
    ctx.queue.write_buffer(&net.dsigma, 0, bytemuck::cast_slice(&dsigma));
    ctx.queue.write_buffer(net.color.output_grad(), 0, bytemuck::cast_slice(&drgb));
    ctx.queue.write_buffer(net.background.output_grad(), 0, bytemuck::cast_slice(&dbg));
    let mut enc = ctx.device.create_command_encoder(&Default::default());
    net.record_forward(&k, &mut enc);
    net.record_backward(&k, &mut enc);
    ctx.queue.submit([enc.finish()]);
    let gpu_grads: Vec<Vec<f32>> = net.tensors().map(|t| ctx.download(&t.grad, t.len).unwrap()).collect();

    let mut cache = SampleCache::default();
    m.forward(&world, &dirs, &mut cache);
    let mut grads = m.zero_grad();
    m.backward(&mut cache, &dsigma, &drgb, &mut grads);
    let mut bg_cache = MlpCache::default();
    m.background_forward(&dirs, &mut bg_cache);
    m.background_backward(&mut bg_cache, &dbg, &mut grads.background);
    let mut cpu_grads = vec![grads.encoding.clone()];
    cpu_grads.extend(grads.density.iter().chain(&grads.color).chain(&grads.background).map(|g| g.weights.clone()));
    let names: Vec<String> = net.tensors().map(|t| t.name.clone()).collect();
    assert_eq!(names.len(), cpu_grads.len());
    for ((name, g), c) in names.iter().zip(&gpu_grads).zip(&cpu_grads) {
        assert_close(&format!("∂L/∂{name}"), g, c, 1e-7, 2e-4);
    }

    // One Adam step (t = 3, with L2 on the MLPs) of every tensor from those gradients.
    let adam = AdamConfig { lr: 2e-2, ..Default::default() };
    let (t, l2) = (3, 1e-3);
    let mut enc = ctx.device.create_command_encoder(&Default::default());
    for tensor in net.tensors() {
        tensor.record_check(&k, &mut enc);
    }
    for tensor in net.tensors() {
        tensor.record_adam(&ctx, &k, &mut enc, &adam, t, l2);
    }
    ctx.queue.submit([enc.finish()]);
    assert_eq!(ctx.download::<u32>(&check, 2).unwrap(), vec![0, u32::MAX], "finite gradients are not flagged");
    let mut state = pipeline::nn::AdamState::new(m.encoding.params.len());
    adam.update(t, &mut m.encoding.params, &mut grads.encoding, &mut state, 0.0, true);
    for (layer, g) in m
        .density
        .layers
        .iter_mut()
        .zip(&mut grads.density)
        .chain(m.color.layers.iter_mut().zip(&mut grads.color))
        .chain(m.background.layers.iter_mut().zip(&mut grads.background))
    {
        let mut s = pipeline::nn::AdamState::new(layer.weights.len());
        adam.update(t, &mut layer.weights, &mut g.weights, &mut s, l2, false);
    }
    let mut back = model(small());
    net.download_into(&ctx, &mut back).unwrap();
    assert_close("encoding after Adam", &back.encoding.params, &m.encoding.params, 1e-6, 1e-5);
    for (a, b) in back.color.layers.iter().zip(&m.color.layers) {
        assert_close("colour weights after Adam", &a.weights, &b.weights, 1e-6, 1e-5);
    }
    for tensor in net.tensors() {
        assert!(ctx.download::<f32>(&tensor.grad, tensor.len).unwrap().iter().all(|g| *g == 0.0), "Adam clears {}", tensor.name);
    }
}

#[test]
fn a_non_finite_gradient_is_reported_by_tensor_and_not_applied() {
    let Some(ctx) = GpuContext::for_tests() else { return };
    let k = Kernels::new(&ctx).unwrap();
    let check = check_buffer(&ctx);
    let m = model(small());
    let net = GpuNerf::new(&ctx, &k, &check, &m, None, 64, 64).unwrap();
    let target = &net.color.layers[1];
    let mut g = vec![0.5f32; target.len];
    g[7] = f32::NAN;
    ctx.queue.write_buffer(&target.grad, 0, bytemuck::cast_slice(&g));
    let mut enc = ctx.device.create_command_encoder(&Default::default());
    for t in net.tensors() {
        t.record_check(&k, &mut enc);
    }
    for t in net.tensors() {
        t.record_adam(&ctx, &k, &mut enc, &AdamConfig::default(), 1, 0.0);
    }
    ctx.queue.submit([enc.finish()]);
    let flags: Vec<u32> = ctx.download(&check, 2).unwrap();
    let index = net.tensors().position(|t| t.name == "color.1.w").unwrap() as u32;
    assert_eq!(flags, vec![1, index]);
    let mut back = model(small());
    net.download_into(&ctx, &mut back).unwrap();
    assert_eq!(back.color.layers[1].weights, m.color.layers[1].weights, "no update where the check failed");
    assert!(ctx.download::<f32>(&target.grad, target.len).unwrap().iter().all(|v| *v == 0.0), "the bad gradient is dropped");
}
