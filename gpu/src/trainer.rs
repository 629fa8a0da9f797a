//! Training a [`pipeline::nerf::Trainer`]'s model on the GPU, end to end: rays, marching,
//! network, compositing, loss, backward and Adam run as kernels of one command buffer per step;
//! what comes back to the host each step is the per-ray loss, the sample count and the
//! non-finite check, and every `update_interval` steps σ at the occupancy grid's cell points
//! (the host thresholds the grid with the CPU code and uploads the bitfield).
//!
//! The host keeps the CPU [`Trainer`] as the mirror of everything but the parameters: config,
//! step, occupancy grid, cameras, rays per step. [`GpuTrainer::sync`] copies parameters and Adam
//! moments back, so checkpoints, rendering, evaluation and clouds are the CPU code's.
//!
//! Same method as the CPU trainer, not the same random numbers: rays, jitter and background
//! colours come from a PCG hash of (seed, step, ray, dimension) on the GPU, and gradients are
//! summed with float atomics in no fixed order, so a run is not bit-reproducible; it is the same
//! estimator, and reaches the CPU's held-out PSNR (`gpu/tests/train.rs`).
use crate::context::{AdapterChoice, GpuContext, groups};
use crate::error::{GpuError, Result};
use crate::kernels::Kernels;
use crate::network::{GpuNerf, ModelMoments};
use crate::shaders::{CameraRecord, LOSS_TENSOR, RayRecord, StepDims};
use pipeline::nerf::model::ColorLoss;
use pipeline::nerf::{BackgroundMode, Dataset, StepStats, Trainer};
use std::time::Instant;

/// A NeRF trained on the GPU; see the module documentation.
pub struct GpuTrainer {
    ctx: GpuContext,
    kernels: Kernels,
    net: GpuNerf,
    trainer: Trainer,
    in_sync: bool,
    check: wgpu::Buffer,
    occupied: wgpu::Buffer,
    step_dims: wgpu::Buffer,
    ray_loss: wgpu::Buffer,
    generate: wgpu::BindGroup,
    composite: wgpu::BindGroup,
    total_pixels: u32,
    n_views: u32,
    /// This step's rays (`RayRecord`s): bound in `generate` and `composite`, read back only by the
    /// tests.
    #[cfg_attr(not(test), allow(dead_code))]
    rays: wgpu::Buffer,
    _buffers: Vec<wgpu::Buffer>,
}

impl GpuTrainer {
    /// Moves `trainer` (fresh or resumed from a checkpoint: its parameters, Adam moments and
    /// grid are uploaded) and the training views of `data` onto the adapter `choice` picks.
    pub fn new(trainer: Trainer, data: &Dataset, choice: AdapterChoice) -> Result<GpuTrainer> {
        let ctx = GpuContext::new(choice)?;
        Self::on(ctx, trainer, data)
    }

    /// As [`Self::new`] on an opened device.
    // Long on purpose: the backend's checks and then the wiring of its ray, loss and grid buffers
    // into bind groups, each naming buffers made just above.
    pub fn on(ctx: GpuContext, trainer: Trainer, data: &Dataset) -> Result<GpuTrainer> {
        let cfg = &trainer.model.config;
        if cfg.distortion_weight != 0.0 {
            return Err(GpuError::unsupported(
                "config.distortion_weight",
                format!(
                    "{}: the distortion loss runs on the CPU backend only (its default, 0, turns it off)",
                    cfg.distortion_weight
                ),
            ));
        }
        trainer.check_data(data).map_err(|e| GpuError::unsupported("data", e.to_string()))?;
        let kernels = Kernels::new(&ctx)?;
        // Room for twice the samples aimed at (rays adapt to the target, a step can overshoot),
        // and for at least a few full rays.
        let capacity = (2 * cfg.target_samples_per_step).max(4 * cfg.max_samples_per_ray).max(1024);
        let ray_capacity = cfg.max_rays_per_step.max(64);
        let check = ctx.upload("check", &[0u32, u32::MAX]);
        let moments = ModelMoments {
            encoding: &trainer.adam_encoding,
            density: &trainer.adam_density,
            color: &trainer.adam_color,
            background: &trainer.adam_background,
        };
        let net = GpuNerf::new(&ctx, &kernels, &check, &trainer.model, Some(moments), capacity, ray_capacity)?;

        // The training views: cameras and pixels, view after view.
        let mut cameras = Vec::with_capacity(trainer.train_views.len());
        let mut pixels: Vec<[f32; 4]> = Vec::new();
        for &v in &trainer.train_views {
            let view = &data.views[v];
            let c = &view.camera;
            let rot = glam::Mat3::from_quat(c.world_from_camera.rotation);
            let t = c.world_from_camera.translation;
            let row = |i: usize| {
                let r = rot.row(i);
                [r.x, r.y, r.z, t[i]]
            };
            if pixels.len() + view.rgba.len() > u32::MAX as usize {
                return Err(GpuError::unsupported("data", "more than 2³² training pixels"));
            }
            cameras.push(CameraRecord {
                rot: [row(0), row(1), row(2)],
                intrinsics: [c.fx, c.fy, c.cx, c.cy],
                size: [c.width, c.height, pixels.len() as u32, 0],
            });
            pixels.extend_from_slice(&view.rgba);
        }
        let limit = ctx.device.limits().max_storage_buffer_binding_size as usize;
        if 16 * pixels.len() > limit {
            return Err(GpuError::unsupported(
                "data",
                format!(
                    "{} training pixels take {} MB, over the adapter's {} MB storage binding",
                    pixels.len(),
                    (16 * pixels.len()) >> 20,
                    limit >> 20
                ),
            ));
        }
        let camera_buf = ctx.upload("cameras", &cameras);
        let pixel_buf = ctx.upload("pixels", &pixels);
        let occupied = ctx.upload("occupied", &occupancy_bits(&trainer.grid.occupied));
        let step_dims = ctx.uniform("step dims", &StepDims::zeroed());
        let rays = ctx.zeroed("rays", (ray_capacity * std::mem::size_of::<RayRecord>()) as u64);
        let ray_loss = ctx.zeroed("ray loss", 4 * ray_capacity as u64);
        let k = &kernels;
        let generate = k.generate.bind(
            &ctx,
            &[
                (0, &step_dims),
                (1, &camera_buf),
                (2, &pixel_buf),
                (3, &occupied),
                (4, &net.sample_count),
                (5, &net.ray_rows),
                (6, &rays),
                (14, &net.samples),
            ],
        );
        let composite = k.composite.bind(
            &ctx,
            &[
                (0, &step_dims),
                (6, &rays),
                (7, &net.sigma),
                (8, net.color.output()),
                (9, net.background.output()),
                (10, &net.dsigma),
                (11, net.color.output_grad()),
                (12, net.background.output_grad()),
                (13, &ray_loss),
                (15, &check),
            ],
        );
        Ok(GpuTrainer {
            total_pixels: pixels.len() as u32,
            n_views: cameras.len() as u32,
            ctx,
            kernels,
            net,
            trainer,
            in_sync: true,
            check,
            occupied,
            step_dims,
            ray_loss,
            generate,
            composite,
            rays,
            _buffers: vec![camera_buf, pixel_buf],
        })
    }

    /// The adapter, as "name (type, driver, backend)".
    pub fn device(&self) -> String {
        self.ctx.describe()
    }

    /// Steps done.
    pub fn steps(&self) -> u64 {
        self.trainer.step
    }

    /// The CPU mirror with the GPU's parameters and Adam moments copied back (a read-back of
    /// every tensor when a step ran since the last call).
    pub fn sync(&mut self) -> Result<&Trainer> {
        if !self.in_sync {
            let moments = self.net.download_into(&self.ctx, &mut self.trainer.model)?;
            let mut it = moments.into_iter();
            let mut next = || it.next().ok_or_else(|| GpuError::Device("fewer tensors came back than were uploaded".into()));
            self.trainer.adam_encoding = next()?;
            for s in self.trainer.adam_density.iter_mut() {
                *s = next()?;
            }
            for s in self.trainer.adam_color.iter_mut() {
                *s = next()?;
            }
            for s in self.trainer.adam_background.iter_mut() {
                *s = next()?;
            }
            self.in_sync = true;
        }
        Ok(&self.trainer)
    }

    /// Hands back the CPU trainer, synchronised.
    pub fn into_trainer(mut self) -> Result<Trainer> {
        self.sync()?;
        Ok(self.trainer)
    }

    /// One training step; as [`Trainer::step`], a non-finite loss or gradient is an error naming
    /// the step and the tensor, and that update is not applied. Only `seconds`, `t_grid` and the
    /// batch figures of the stats are filled (the kernels are not timed one by one).
    pub fn step(&mut self) -> Result<StepStats> {
        let t_start = Instant::now();
        self.trainer.step += 1;
        self.in_sync = false;
        let step = self.trainer.step;
        let cfg = self.trainer.model.config.clone();
        let mut stats = StepStats { step, ..Default::default() };
        let (ctx, k) = (&self.ctx, &self.kernels);

        if step == 1 || step.is_multiple_of(cfg.occupancy.update_interval.max(1)) {
            let t = Instant::now();
            let bound = self.trainer.model.bound;
            let unit: Vec<[f32; 3]> =
                self.trainer.grid.update_points(step, cfg.seed).iter().map(|p| bound.to_unit(*p).to_array()).collect();
            let sigma = self.net.query_density(ctx, k, &unit)?;
            self.trainer.grid.apply_update(&sigma, &cfg.occupancy, self.trainer.model.step_size(), step);
            ctx.queue.write_buffer(&self.occupied, 0, bytemuck::cast_slice(&occupancy_bits(&self.trainer.grid.occupied)));
            stats.t_grid = t.elapsed().as_secs_f64();
        }

        let n_rays = self.trainer.rays_per_step.min(self.net.ray_capacity);
        let bound = self.trainer.model.bound;
        let dims = StepDims {
            n_rays: n_rays as u32,
            capacity: self.net.capacity as u32,
            max_samples: cfg.max_samples_per_ray as u32,
            n_views: self.n_views,
            total_pixels: self.total_pixels,
            seed: (cfg.seed ^ (cfg.seed >> 32)) as u32,
            step: step as u32,
            learned_bg: (cfg.background == BackgroundMode::Learned && step > cfg.background_warmup_steps) as u32,
            grid_res: self.trainer.grid.resolution as u32,
            huber: (cfg.loss == ColorLoss::Huber) as u32,
            pad0: [0; 2],
            bound_min: bound.min.extend(0.0).to_array(),
            bound_max: bound.max.extend(0.0).to_array(),
            dt: self.trainer.model.step_size(),
            min_transmittance: cfg.min_transmittance,
            loss_scale: 2.0 / (3.0 * n_rays as f32),
            pad2: 0.0,
        };
        ctx.queue.write_buffer(&self.step_dims, 0, bytemuck::bytes_of(&dims));
        ctx.queue.write_buffer(&self.net.ray_count, 0, bytemuck::bytes_of(&(n_rays as u32)));
        ctx.queue.write_buffer(&self.net.sample_count, 0, bytemuck::bytes_of(&0u32));
        ctx.queue.write_buffer(&self.check, 0, bytemuck::cast_slice(&[0u32, u32::MAX]));

        let mut enc = ctx.device.create_command_encoder(&Default::default());
        k.generate.dispatch(&mut enc, &self.generate, groups(n_rays, 64));
        self.net.record_forward(k, &mut enc);
        k.composite.dispatch(&mut enc, &self.composite, groups(n_rays, 64));
        self.net.record_backward(k, &mut enc);
        for t in self.net.tensors() {
            t.record_check(k, &mut enc);
        }
        for t in self.net.tensors() {
            t.record_adam(ctx, k, &mut enc, &cfg.adam, step, cfg.mlp_l2);
        }
        ctx.queue.submit([enc.finish()]);

        let losses: Vec<f32> = ctx.download(&self.ray_loss, n_rays)?;
        let count: Vec<u32> = ctx.download(&self.net.sample_count, 1)?;
        let check: Vec<u32> = ctx.download(&self.check, 2)?;
        let sq: f64 = losses.iter().map(|v| *v as f64).sum();
        stats.loss = (sq / (3.0 * n_rays as f64)) as f32;
        stats.psnr = -10.0 * stats.loss.max(1e-10).log10();
        stats.rays = n_rays;
        stats.samples = (count[0] as usize).min(self.net.capacity);
        stats.seconds = t_start.elapsed().as_secs_f64();
        if check[0] > 0 {
            let what = if check[1] == LOSS_TENSOR {
                format!("the loss of {} rays is not finite (a NaN pixel in the data, or a diverged model)", check[0])
            } else {
                let name = self.net.tensors().nth(check[1] as usize).map_or("?", |t| t.name.as_str());
                format!("the gradient of `{name}` has {} non-finite entries", check[0])
            };
            return Err(GpuError::Training(format!("training step {step}: {what}; the step was not applied")));
        }
        let per_ray = (stats.samples as f64 / n_rays.max(1) as f64).max(1.0);
        let want = (cfg.target_samples_per_step as f64 / per_ray) as usize;
        self.trainer.rays_per_step = want.clamp(64, cfg.max_rays_per_step.max(64));
        Ok(stats)
    }
}

impl StepDims {
    fn zeroed() -> StepDims {
        bytemuck::Zeroable::zeroed()
    }
}

/// The occupancy bitfield as 32-bit words (cell k at bit k % 32 of word k / 32).
fn occupancy_bits(occupied: &[bool]) -> Vec<u32> {
    let mut bits = vec![0u32; occupied.len().div_ceil(32)];
    for (k, _) in occupied.iter().enumerate().filter(|(_, o)| **o) {
        bits[k / 32] |= 1 << (k % 32);
    }
    bits
}

impl pipeline::nerf::TrainingBackend for GpuTrainer {
    fn describe(&self) -> String {
        format!("wgpu on {}", self.device())
    }
    fn step(&mut self, _data: &Dataset) -> pipeline::Result<StepStats> {
        // The training views were uploaded by `new`; `data` is the same set (the CPU trainer's
        // `check_data` ran there).
        GpuTrainer::step(self).map_err(backend_error)
    }
    fn grid(&self) -> &pipeline::nerf::OccupancyGrid {
        &self.trainer.grid
    }
    fn synced(&mut self) -> pipeline::Result<&Trainer> {
        self.sync().map_err(backend_error)
    }
}

fn backend_error(e: GpuError) -> pipeline::PipelineError {
    pipeline::PipelineError::Backend { backend: "wgpu".into(), message: e.to_string() }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;
    use pipeline::nerf::render::{Ray, composite, composite_backward, march};
    use pipeline::nerf::{Aabb, NerfConfig, OccupancyConfig, View};
    use scenes::Camera;

    /// Two small views of random colours (a quarter of the pixels half transparent) looking at a
    /// box-shaped bound from opposite sides.
    fn data() -> Dataset {
        let bound = Aabb { min: Vec3::new(-0.3, -0.2, 0.0), max: Vec3::new(0.3, 0.2, 0.25) };
        let views = [Vec3::new(0.9, 0.3, 0.5), Vec3::new(-0.8, -0.5, 0.6)]
            .iter()
            .enumerate()
            .map(|(i, eye)| {
                let camera = Camera::look_at(format!("v{i}"), 24, 18, 0.9, *eye, Vec3::new(0.0, 0.0, 0.1));
                let rgba = (0..24 * 18u64)
                    .map(|k| {
                        let u = |d| scenes::rng::uniform(31, &[i as u64, k, d]);
                        [u(0), u(1), u(2), if k % 4 == 0 { 0.5 } else { 1.0 }]
                    })
                    .collect();
                View { camera, rgba, mask: None, depth: None }
            })
            .collect();
        Dataset { path: "memory".into(), views, bound }
    }

    /// One step's rays, samples and gradients, read back and recomputed with the CPU's march,
    /// composite and composite_backward.
    #[test]
    fn marching_and_compositing_match_the_cpu_code() {
        let Some(ctx) = GpuContext::for_tests() else { return };
        let data = data();
        let occupancy = OccupancyConfig { resolution: 16, warmup_steps: 0, update_interval: 1000, ..Default::default() };
        let config = NerfConfig { occupancy, floor_coverage: 0.0, target_samples_per_step: 4096, ..Default::default() };
        let mut trainer = Trainer::new(config, &data, vec![0, 1]).unwrap();
        // Tables of order one: σ large enough that some rays terminate early.
        trainer
            .model
            .encoding
            .params
            .iter_mut()
            .enumerate()
            .for_each(|(i, v)| *v = 4.0 * (scenes::rng::uniform(5, &[i as u64]) - 0.5));
        // The next step is 2, which updates no grid; two cells in three occupied, in runs along x.
        trainer.step = 1;
        trainer.grid.occupied.iter_mut().enumerate().for_each(|(k, o)| *o = (k / 5) % 3 != 0);
        let mut gpu = GpuTrainer::on(ctx, trainer, &data).unwrap();
        let stats = gpu.step().unwrap();
        let grid = &gpu.trainer.grid;

        let n = stats.rays;
        let ctx = &gpu.ctx;
        let rays: Vec<RayRecord> = ctx.download(&gpu.rays, n).unwrap();
        let samples: Vec<crate::shaders::SampleRecord> = ctx.download(&gpu.net.samples, stats.samples).unwrap();
        let sigma: Vec<f32> = ctx.download(&gpu.net.sigma, stats.samples).unwrap();
        let rgb: Vec<f32> = ctx.download(gpu.net.color.output(), 3 * stats.samples).unwrap();
        let dsigma: Vec<f32> = ctx.download(&gpu.net.dsigma, stats.samples).unwrap();
        let dpre_rgb: Vec<f32> = ctx.download(gpu.net.color.output_grad(), 3 * stats.samples).unwrap();
        let losses: Vec<f32> = ctx.download(&gpu.ray_loss, n).unwrap();
        let model = &gpu.trainer.model;
        let dt = model.step_size();
        let cfg = &model.config;
        let (mut checked, mut skipped_cells) = (0, 0);
        for (r, rec) in rays.iter().enumerate() {
            let [first, count, valid, _] = rec.span;
            assert_eq!(valid, 1, "ray {r} did not fit the buffers");
            let ray = Ray { origin: Vec3::from_slice(&rec.origin[..3]), dir: Vec3::from_slice(&rec.dir[..3]) };
            assert!(data.views.iter().any(|v| v.camera.centre().distance(ray.origin) < 1e-6), "ray {r} starts at no camera");
            let (a, b) = (first as usize, (first + count) as usize);
            let ts: Vec<f32> = samples[a..b].iter().map(|s| s.pos[3]).collect();
            if let (Some(&t0), Some((_, far))) = (ts.first(), model.bound.intersect(ray.origin, ray.dir)) {
                // Marching on from the first sample reproduces the rest (the start's jitter is the GPU's).
                let mut cpu_ts = Vec::new();
                march(&ray, grid, t0, far, dt, cfg.max_samples_per_ray, &mut cpu_ts);
                assert_eq!(cpu_ts.len(), ts.len(), "ray {r}: samples");
                for (g, c) in ts.iter().zip(&cpu_ts) {
                    assert!((g - c).abs() < 1e-4, "ray {r}: t {g} vs {c}");
                }
                skipped_cells += ts.windows(2).filter(|w| w[1] - w[0] > 1.5 * dt).count();
                for (s, t) in samples[a..b].iter().zip(&ts) {
                    let unit = model.bound.to_unit(ray.origin + *t * ray.dir);
                    assert!((Vec3::from_slice(&s.pos[..3]) - unit).abs().max_element() < 1e-4, "ray {r}: sample position");
                }
            }
            // Compositing and its gradient, in front of this ray's background.
            let colours: Vec<[f32; 3]> = rgb[3 * a..3 * b].chunks(3).map(|c| [c[0], c[1], c[2]]).collect();
            let bg = Vec3::from_slice(&rec.bg[..3]);
            assert_eq!(rec.target[3], 0.0, "no learned background in the first steps");
            let res = composite(&sigma[a..b], &colours, &ts, dt, bg, cfg.min_transmittance);
            let err = res.color - Vec3::from_slice(&rec.target[..3]);
            assert!(
                (losses[r] - err.length_squared()).abs() < 1e-5 + 1e-4 * losses[r],
                "ray {r}: loss {} vs {}",
                losses[r],
                err.length_squared()
            );
            let derr = cfg.loss.half_gradient(err) * (2.0 / (3.0 * n as f32));
            let (mut ds, mut dc) = (vec![0.0; b - a], vec![[0.0; 3]; b - a]);
            composite_backward(&sigma[a..b], &colours, dt, &res, derr, &mut ds, &mut dc);
            let scale = ds.iter().fold(1e-9f32, |m, v| m.max(v.abs()));
            for i in 0..b - a {
                assert!(
                    (dsigma[a + i] - ds[i]).abs() < 1e-4 * scale + 1e-9,
                    "ray {r} sample {i}: ∂σ {} vs {}",
                    dsigma[a + i],
                    ds[i]
                );
                // The colour MLP's backward pass has turned ∂L/∂rgb into ∂L/∂(pre-sigmoid) in place.
                for c in 0..3 {
                    let y = colours[i][c];
                    let want = dc[i][c] * y * (1.0 - y);
                    assert!((dpre_rgb[3 * (a + i) + c] - want).abs() < 1e-7 + 1e-4 * want.abs(), "ray {r} sample {i}: ∂rgb");
                }
            }
            checked += 1;
        }
        assert!(checked == n && n >= 16, "{checked} of {n} rays checked");
        assert!(skipped_cells > 0, "no ray skipped an empty cell");
    }
}
