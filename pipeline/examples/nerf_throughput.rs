//! Throughput of the NeRF network alone (no marching or compositing): forward and backward of
//! the default model on batches of samples spread over the default scene's bound, split into
//! hash encoding and MLPs.
//!
//! `cargo run --release -p pipeline --example nerf_throughput [samples per batch] [batches]`
use glam::Vec3;
use pipeline::nerf::model::SampleCache;
use pipeline::nerf::{Aabb, NerfConfig, NerfModel};
use std::time::Instant;

fn main() {
    let mut args = std::env::args().skip(1).map(|a| a.parse::<usize>().expect("arguments are counts"));
    let n = args.next().unwrap_or(1 << 14);
    let batches = args.next().unwrap_or(40);
    let bound = Aabb { min: Vec3::new(-0.28, -0.23, -0.02), max: Vec3::new(0.28, 0.26, 0.2) };
    let model = NerfModel::new(NerfConfig::default(), bound, &[]);
    // Samples along rays, as the trainer produces them: runs of 3 mm steps.
    let u = |k: u64, d: u64| scenes::rng::uniform(5, &[k, d]);
    let mut points = Vec::with_capacity(n);
    let mut dirs = Vec::with_capacity(n);
    let dt = model.step_size();
    while points.len() < n {
        let k = points.len() as u64;
        let o = bound.min + (bound.max - bound.min) * Vec3::new(u(k, 0), u(k, 1), u(k, 2));
        let d = Vec3::new(u(k, 3) - 0.5, u(k, 4) - 0.5, u(k, 5) - 0.5).normalize();
        for i in 0..64.min(n - points.len()) {
            points.push((o + d * dt * i as f32).clamp(bound.min, bound.max));
            dirs.push(d.to_array());
        }
    }
    let dsigma: Vec<f32> = (0..n).map(|i| u(i as u64, 9) - 0.5).collect();
    let drgb: Vec<f32> = (0..3 * n).map(|i| u(i as u64, 10) - 0.5).collect();
    let mut cache = SampleCache::default();
    let mut grads = model.zero_grad();
    // Warm-up batch (allocations), then timed batches.
    model.forward(&points, &dirs, &mut cache);
    model.backward(&mut cache, &dsigma, &drgb, &mut grads);
    cache.t_encoding = 0.0;
    cache.t_mlp = 0.0;
    let t = Instant::now();
    for _ in 0..batches {
        model.forward(&points, &dirs, &mut cache);
        model.backward(&mut cache, &dsigma, &drgb, &mut grads);
    }
    let s = t.elapsed().as_secs_f64();
    let total = (n * batches) as f64;
    println!(
        "{n} samples x {batches} batches on {} threads: {:.0} k samples/s (forward + backward); encoding {:.2} us/sample, MLPs {:.2} us/sample (wall)",
        rayon::current_num_threads(),
        total / s / 1e3,
        cache.t_encoding / total * 1e6,
        cache.t_mlp / total * 1e6
    );
}
