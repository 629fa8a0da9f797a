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
use crate::network::{GpuNerf, Kernels, ModelMoments};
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
            _buffers: vec![camera_buf, pixel_buf, rays],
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
