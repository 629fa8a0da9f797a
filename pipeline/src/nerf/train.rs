//! Training: rays drawn uniformly over the pixels of all training views, marched through the
//! occupancy grid, rendered in front of a random or learned background colour (see
//! [`BackgroundMode`]), instant-ngp's Huber loss (or L2, [`super::model::ColorLoss`]), the exact
//! backward pass and Adam. [`Trainer::step`] stops with an error naming the step on a
//! non-finite loss or gradient; [`Trainer::check_finite`] is the test that
//! [`super::checkpoint::save`] runs before a checkpoint is written.
//!
//! Every random choice is `scenes::rng` of (seed, step, ray, dimension) and every parallel
//! reduction runs over fixed chunks in a fixed order, so a run is reproducible for a seed at any
//! thread count.
use super::data::{Aabb, Dataset};
use super::model::{BackgroundMode, NerfConfig, NerfGrads, NerfModel, SampleCache};
use super::occupancy::OccupancyGrid;
use super::render::{Ray, composite, composite_backward, distortion_backward, march};
use crate::error::{PipelineError, Result};
use crate::nn::AdamState;
use glam::{Vec2, Vec3};
use rayon::prelude::*;
use scenes::Camera;
use std::time::Instant;

/// Statistics of one training step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StepStats {
    /// Step number (1-based).
    pub step: u64,
    /// Mean squared colour error of the batch (whatever the training loss).
    pub loss: f32,
    /// Mean distortion loss of the batch's rays (before its weight).
    pub distortion: f32,
    /// PSNR of the batch, dB.
    pub psnr: f32,
    /// Rays in the batch.
    pub rays: usize,
    /// Samples in the batch (forward and backward through the network).
    pub samples: usize,
    /// Seconds in ray generation and marching.
    pub t_march: f64,
    /// Seconds in the hash encoding (forward and backward).
    pub t_encoding: f64,
    /// Seconds in the MLPs and SH encoding (forward and backward).
    pub t_mlp: f64,
    /// Seconds in compositing and its gradient.
    pub t_composite: f64,
    /// Seconds in Adam.
    pub t_adam: f64,
    /// Seconds in the occupancy-grid update.
    pub t_grid: f64,
    /// Wall seconds of the whole step.
    pub seconds: f64,
}

/// A NeRF being trained: model, occupancy grid, optimiser state and the training cameras.
#[derive(Debug, Clone)]
pub struct Trainer {
    /// The model.
    pub model: NerfModel,
    /// The occupancy grid.
    pub grid: OccupancyGrid,
    /// Adam moments of the hash tables.
    pub adam_encoding: AdamState,
    /// Adam moments of each density-MLP layer's weights.
    pub adam_density: Vec<AdamState>,
    /// Adam moments of each colour-MLP layer's weights.
    pub adam_color: Vec<AdamState>,
    /// Adam moments of the background layer's weights.
    pub adam_background: Vec<AdamState>,
    /// Steps done.
    pub step: u64,
    /// Rays per step, adapted to reach `target_samples_per_step`.
    pub rays_per_step: usize,
    /// Indices of the training views in the data set.
    pub train_views: Vec<usize>,
    /// Cameras of the training views (kept with the model, for the density cloud's visibility test).
    pub cameras: Vec<Camera>,
    grads: Option<NerfGrads>,
    buffers: StepBuffers,
}

/// Buffers one step fills and the next reuses.
#[derive(Debug, Clone, Default)]
struct StepBuffers {
    samples: SampleCache,
    background: crate::nn::MlpCache,
    points: Vec<Vec3>,
    dirs: Vec<[f32; 3]>,
    dsigma: Vec<f32>,
    drgb: Vec<f32>,
}

impl Trainer {
    /// A fresh trainer on the views `train_views` of `data`, with the bound of the data set.
    pub fn new(config: NerfConfig, data: &Dataset, train_views: Vec<usize>) -> Result<Trainer> {
        Self::with_bound(config, data.bound, data, train_views)
    }

    /// A fresh trainer with an explicit scene bound (world m).
    pub fn with_bound(config: NerfConfig, bound: Aabb, data: &Dataset, train_views: Vec<usize>) -> Result<Trainer> {
        if train_views.is_empty() {
            return Err(PipelineError::invalid("train_views", "no training views"));
        }
        if let Some(&bad) = train_views.iter().find(|&&v| v >= data.views.len()) {
            return Err(PipelineError::invalid("train_views", format!("view {bad} not in a data set of {}", data.views.len())));
        }
        config.validate()?;
        let cameras: Vec<Camera> = train_views.iter().map(|&v| data.views[v].camera.clone()).collect();
        let model = NerfModel::new(config, bound, &cameras);
        let grid = OccupancyGrid::new(model.config.occupancy.resolution, model.bound);
        Ok(Trainer::from_parts(model, grid, 0, train_views, cameras))
    }

    /// A trainer around an existing model and grid, with zero optimiser moments.
    pub fn from_parts(
        model: NerfModel,
        grid: OccupancyGrid,
        step: u64,
        train_views: Vec<usize>,
        cameras: Vec<Camera>,
    ) -> Trainer {
        Trainer {
            adam_encoding: AdamState::new(model.encoding.params.len()),
            adam_density: model.density.layers.iter().map(|l| AdamState::new(l.weights.len())).collect(),
            adam_color: model.color.layers.iter().map(|l| AdamState::new(l.weights.len())).collect(),
            adam_background: model.background.layers.iter().map(|l| AdamState::new(l.weights.len())).collect(),
            rays_per_step: (model.config.target_samples_per_step / 256).clamp(64, model.config.max_rays_per_step.max(64)),
            model,
            grid,
            step,
            train_views,
            cameras,
            grads: None,
            buffers: StepBuffers::default(),
        }
    }

    /// Whether `data` still matches the training cameras (used when resuming).
    pub fn check_data(&self, data: &Dataset) -> Result<()> {
        for (k, &v) in self.train_views.iter().enumerate() {
            let view = data.views.get(v).ok_or_else(|| PipelineError::invalid("data", format!("view {v} missing")))?;
            if view.camera.width != self.cameras[k].width || view.camera.height != self.cameras[k].height {
                return Err(PipelineError::invalid(
                    "data",
                    format!("view {v} (`{}`) changed size since the checkpoint", view.camera.name),
                ));
            }
        }
        Ok(())
    }

    /// One training step. Stops with an error naming the step when the batch's loss or a
    /// gradient is not finite (NaN or ±∞); that update is not applied, so the parameters stay
    /// those before the step (the step counter and the occupancy grid have moved on). Finite
    /// gradients keep finite parameters; [`Self::check_finite`] is the full test before a
    /// checkpoint is written.
    pub fn step(&mut self, data: &Dataset) -> Result<StepStats> {
        let (stats, refused) = self.advance(data);
        refused.map_or(Ok(stats), Err)
    }

    /// Whether every parameter, Adam moment and grid density is finite; else an error naming the
    /// step, the tensor (as the checkpoint names it) and the first bad entry. Run it before
    /// writing a checkpoint: a non-finite model must not be saved.
    pub fn check_finite(&self) -> Result<()> {
        let m = &self.model;
        let mut tensors: Vec<(String, &[f32])> = vec![("encoding".into(), &m.encoding.params)];
        for (part, layers) in [("density", &m.density.layers), ("color", &m.color.layers), ("background", &m.background.layers)] {
            for (i, l) in layers.iter().enumerate() {
                tensors.push((format!("{part}.{i}.w"), &l.weights));
                tensors.push((format!("{part}.{i}.b"), &l.bias));
            }
        }
        tensors.push(("adam.encoding.m".into(), &self.adam_encoding.m));
        tensors.push(("adam.encoding.v".into(), &self.adam_encoding.v));
        for (part, states) in
            [("density", &self.adam_density), ("color", &self.adam_color), ("background", &self.adam_background)]
        {
            for (i, st) in states.iter().enumerate() {
                tensors.push((format!("adam.{part}.{i}.w.m"), &st.m));
                tensors.push((format!("adam.{part}.{i}.w.v"), &st.v));
            }
        }
        tensors.push(("grid.density".into(), &self.grid.density));
        match first_non_finite(tensors.iter().map(|(n, t)| (n.as_str(), *t))) {
            Some((name, i, v)) => Err(PipelineError::invalid(
                format!("NeRF after step {}", self.step),
                format!("`{name}`[{i}] is {v}: a non-finite model is neither trained on nor saved"),
            )),
            None => Ok(()),
        }
    }

    /// One training step; a non-finite loss or gradient is not applied and comes back as the
    /// error beside the stats.
    fn advance(&mut self, data: &Dataset) -> (StepStats, Option<PipelineError>) {
        let t_start = Instant::now();
        self.step += 1;
        let step = self.step;
        let cfg = self.model.config.clone();
        let seed = cfg.seed;
        let mut stats = StepStats { step, ..Default::default() };

        // Occupancy grid.
        if step == 1 || step.is_multiple_of(cfg.occupancy.update_interval.max(1)) {
            let t = Instant::now();
            self.grid.update(&self.model, &cfg.occupancy, step, seed);
            stats.t_grid = t.elapsed().as_secs_f64();
        }

        // Rays across all training views, uniformly over their pixels.
        let t = Instant::now();
        let n_rays = self.rays_per_step;
        let dt = self.model.step_size();
        let bound = self.model.bound;
        let rays = self.draw_rays(data, &cfg, step, dt);
        let buf = &mut self.buffers;
        let offsets = buf.gather_samples(&rays);
        let n_samples = *offsets.last().unwrap_or(&0);
        stats.t_march = t.elapsed().as_secs_f64();

        // Network forward.
        buf.samples.t_encoding = 0.0;
        buf.samples.t_mlp = 0.0;
        if n_samples > 0 {
            self.model.forward(&buf.points, &buf.dirs, &mut buf.samples);
        }

        // Learned background along every ray (used where `learned_bg`).
        let ray_dirs: Vec<[f32; 3]> = rays.iter().map(|r| r.ray.dir.to_array()).collect();
        self.model.background_forward(&ray_dirs, &mut buf.background);

        // Composite and its gradient, per ray.
        let t = Instant::now();
        let per_ray = ray_gradients(&rays, &offsets, &buf.samples, &buf.background, &cfg, dt, bound);
        let (dbg, sq, dist) = buf.gather_gradients(&per_ray, n_rays);
        stats.loss = (sq / (3.0 * n_rays as f64)) as f32;
        stats.distortion = (dist / n_rays as f64) as f32;
        stats.psnr = -10.0 * stats.loss.max(1e-10).log10();
        stats.t_composite = t.elapsed().as_secs_f64();
        if let Some(e) = non_finite_loss(&stats) {
            stats.seconds = t_start.elapsed().as_secs_f64();
            return (stats, Some(e));
        }

        // Backward and Adam.
        // Zero on the first step; Adam leaves every gradient it consumes at zero (the NeRF's
        // layers have no biases), so no clear is needed between steps.
        let mut grads = self.grads.take().unwrap_or_else(|| self.model.zero_grad());
        debug_assert!(grads.density.iter().chain(&grads.color).chain(&grads.background).all(|g| g.bias.is_empty()));
        if n_samples > 0 {
            self.model.backward(&mut buf.samples, &buf.dsigma, &buf.drgb, &mut grads);
        }
        self.model.background_backward(&mut buf.background, &dbg, &mut grads.background);
        if let Some(e) = non_finite_gradient(&grads, step) {
            // `grads` is dropped here (Adam did not consume it): the next step starts from zeros.
            stats.seconds = t_start.elapsed().as_secs_f64();
            return (stats, Some(e));
        }
        let t = Instant::now();
        self.apply_adam(&cfg, step, &mut grads);
        self.grads = Some(grads);
        stats.t_adam = t.elapsed().as_secs_f64();
        stats.t_encoding = self.buffers.samples.t_encoding;
        stats.t_mlp = self.buffers.samples.t_mlp;

        // Adapt the batch to the sample target.
        stats.rays = n_rays;
        stats.samples = n_samples;
        self.adapt_batch(&cfg, n_samples, n_rays);
        stats.seconds = t_start.elapsed().as_secs_f64();
        (stats, None)
    }

    /// Draws this step's rays uniformly over the pixels of all training views, with their targets
    /// in front of a random background, and marches them through the occupancy grid.
    fn draw_rays(&self, data: &Dataset, cfg: &NerfConfig, step: u64, dt: f32) -> Vec<TrainRay> {
        let seed = cfg.seed;
        let sizes: Vec<u64> = self.train_views.iter().map(|&v| data.views[v].rgba.len() as u64).collect();
        let total: u64 = sizes.iter().sum();
        let n_rays = self.rays_per_step;
        let bound = self.model.bound;
        let max = cfg.max_samples_per_ray;
        (0..n_rays)
            .into_par_iter()
            .map(|r| {
                let u = |d: u64| scenes::rng::uniform(seed, &[0x7a1, step, r as u64, d]);
                let mut k = scenes::rng::hash(seed, &[0x7a1, step, r as u64, 0]) % total;
                let mut vi = 0;
                while k >= sizes[vi] {
                    k -= sizes[vi];
                    vi += 1;
                }
                let view = &data.views[self.train_views[vi]];
                let w = view.camera.width as u64;
                let (px, py) = ((k % w) as f32, (k / w) as f32);
                let ray = Ray::through_pixel(&view.camera, Vec2::new(px + u(1), py + u(2)));
                let bg = Vec3::new(u(3), u(4), u(5));
                let c = view.rgba[k as usize];
                let target = Vec3::new(c[0], c[1], c[2]) * c[3] + bg * (1.0 - c[3]);
                let learned_bg = cfg.background == BackgroundMode::Learned && step > cfg.background_warmup_steps && c[3] >= 1.0;
                let mut ts = Vec::new();
                let mut t_far = 0.0;
                if let Some((a, b)) = bound.intersect(ray.origin, ray.dir) {
                    march(&ray, &self.grid, a + u(6) * dt, b, dt, max, &mut ts);
                    t_far = b;
                }
                TrainRay { ray, target, bg, learned_bg, ts, t_far }
            })
            .collect()
    }

    /// Sets the next step's ray count so that its samples come near the target, from this step's
    /// samples per ray.
    fn adapt_batch(&mut self, cfg: &NerfConfig, n_samples: usize, n_rays: usize) {
        let per_ray = (n_samples as f64 / n_rays.max(1) as f64).max(1.0);
        let want = (cfg.target_samples_per_step as f64 / per_ray) as usize;
        self.rays_per_step = want.clamp(64, cfg.max_rays_per_step.max(64));
    }

    /// Adam on every parameter tensor with its gradient (which Adam leaves at zero).
    fn apply_adam(&mut self, cfg: &NerfConfig, step: u64, grads: &mut NerfGrads) {
        let adam = &cfg.adam;
        adam.update(step, &mut self.model.encoding.params, &mut grads.encoding, &mut self.adam_encoding, 0.0, true);
        for ((layer, g), s) in self.model.density.layers.iter_mut().zip(&mut grads.density).zip(&mut self.adam_density) {
            adam.update(step, &mut layer.weights, &mut g.weights, s, cfg.mlp_l2, false);
        }
        for ((layer, g), s) in self.model.color.layers.iter_mut().zip(&mut grads.color).zip(&mut self.adam_color) {
            adam.update(step, &mut layer.weights, &mut g.weights, s, cfg.mlp_l2, false);
        }
        for ((layer, g), s) in self.model.background.layers.iter_mut().zip(&mut grads.background).zip(&mut self.adam_background) {
            adam.update(step, &mut layer.weights, &mut g.weights, s, cfg.mlp_l2, false);
        }
    }
}

/// One training ray: its target colour in front of its random background, and its samples.
struct TrainRay {
    ray: Ray,
    target: Vec3,
    bg: Vec3,
    learned_bg: bool,
    ts: Vec<f32>,
    t_far: f32,
}

/// One ray's losses and gradients w.r.t. its samples' σ and colours and its background.
struct RayGrad {
    sq_err: f32,
    distortion: f32,
    dsigma: Vec<f32>,
    drgb: Vec<[f32; 3]>,
    dbg: Vec3,
}

impl StepBuffers {
    /// Fills the sample points and directions of `rays`; returns each ray's first sample index
    /// (and the total last).
    fn gather_samples(&mut self, rays: &[TrainRay]) -> Vec<usize> {
        let mut offsets = Vec::with_capacity(rays.len() + 1);
        offsets.push(0usize);
        for r in rays {
            offsets.push(offsets.last().copied().unwrap_or(0) + r.ts.len());
        }
        self.points.clear();
        self.dirs.clear();
        self.points.par_extend(rays.par_iter().flat_map_iter(|r| r.ts.iter().map(|&t| r.ray.origin + t * r.ray.dir)));
        self.dirs.par_extend(rays.par_iter().flat_map_iter(|r| r.ts.iter().map(|_| r.ray.dir.to_array())));
        offsets
    }

    /// Fills the per-sample σ and colour gradients of `per_ray`; returns the background gradients
    /// and the batch's summed squared error and distortion.
    fn gather_gradients(&mut self, per_ray: &[RayGrad], n_rays: usize) -> (Vec<f32>, f64, f64) {
        self.dsigma.clear();
        self.drgb.clear();
        self.dsigma.par_extend(per_ray.par_iter().flat_map_iter(|g| g.dsigma.iter().copied()));
        self.drgb.par_extend(per_ray.par_iter().flat_map_iter(|g| g.drgb.iter().flatten().copied()));
        let mut dbg = Vec::with_capacity(n_rays * 3);
        let (mut sq, mut dist) = (0.0f64, 0.0f64);
        for g in per_ray {
            sq += g.sq_err as f64;
            dist += g.distortion as f64;
            dbg.extend_from_slice(&g.dbg.to_array());
        }
        (dbg, sq, dist)
    }
}

/// Composites every ray over its samples and backpropagates its colour and distortion losses.
fn ray_gradients(
    rays: &[TrainRay],
    offsets: &[usize],
    cache: &SampleCache,
    bg_cache: &crate::nn::MlpCache,
    cfg: &NerfConfig,
    dt: f32,
    bound: Aabb,
) -> Vec<RayGrad> {
    let n_samples = *offsets.last().unwrap_or(&0);
    let n_rays = rays.len();
    let (rgb, _) = cache.color.output[..3 * n_samples].as_chunks::<3>();
    let scale = 2.0 / (3.0 * n_rays as f32);
    let (diagonal, lambda) = (bound.diagonal(), cfg.distortion_weight / n_rays as f32);
    rays.par_iter()
        .enumerate()
        .map(|(i, r)| {
            let (a, b) = (offsets[i], offsets[i + 1]);
            let bg = if r.learned_bg { Vec3::from_slice(&bg_cache.output[3 * i..3 * i + 3]) } else { r.bg };
            let res = composite(&cache.sigma[a..b], &rgb[a..b], &r.ts, dt, bg, cfg.min_transmittance);
            let err = res.color - r.target;
            let derr = cfg.loss.half_gradient(err) * scale;
            let mut ds = vec![0.0; b - a];
            let mut dc = vec![[0.0; 3]; b - a];
            composite_backward(&cache.sigma[a..b], &rgb[a..b], dt, &res, derr, &mut ds, &mut dc);
            let distortion = if lambda > 0.0 {
                distortion_backward(&cache.sigma[a..b], &r.ts, r.t_far, dt, diagonal, res.used, lambda, &mut ds)
            } else {
                0.0
            };
            let dbg = if r.learned_bg { derr * res.transmittance } else { Vec3::ZERO };
            RayGrad { sq_err: err.length_squared(), distortion, dsigma: ds, drgb: dc, dbg }
        })
        .collect()
}

/// The error of a step whose batch loss or distortion (in `stats`) is not finite, if it is not.
fn non_finite_loss(stats: &StepStats) -> Option<PipelineError> {
    if stats.loss.is_finite() && stats.distortion.is_finite() {
        return None;
    }
    Some(PipelineError::invalid(
        format!("training step {}", stats.step),
        format!(
            "loss {} (distortion {}) is not finite; the step was not applied (a NaN pixel in the data, or a diverged model)",
            stats.loss, stats.distortion
        ),
    ))
}

/// The error naming the first non-finite gradient entry of `grads`, if any.
fn non_finite_gradient(grads: &NerfGrads, step: u64) -> Option<PipelineError> {
    let mut named: Vec<(String, &[f32])> = vec![("encoding".into(), &grads.encoding)];
    for (part, layers) in [("density", &grads.density), ("color", &grads.color), ("background", &grads.background)] {
        named.extend(layers.iter().enumerate().map(|(i, g)| (format!("{part}.{i}.w"), g.weights.as_slice())));
    }
    let (name, i, v) = first_non_finite(named.iter().map(|(n, t)| (n.as_str(), *t)))?;
    Some(PipelineError::invalid(
        format!("training step {step}"),
        format!("the gradient of `{name}`[{i}] is {v}; the step was not applied"),
    ))
}

/// Where a NeRF trains: `auto` takes a real GPU through wgpu where there is one and the CPU
/// otherwise; `wgpu` also takes a CPU Vulkan device (lavapipe), which is how CI tests it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Backend {
    /// A GPU if there is one, else the CPU.
    #[default]
    Auto,
    /// This crate's [`Trainer`] on the CPU's threads.
    Cpu,
    /// The wgpu compute backend (the `gpu` crate) on any Vulkan adapter.
    Wgpu,
}

impl Backend {
    /// Every backend, in the order of their names in messages.
    pub const ALL: [Backend; 3] = [Backend::Auto, Backend::Cpu, Backend::Wgpu];

    /// The name in configs and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Backend::Auto => "auto",
            Backend::Cpu => "cpu",
            Backend::Wgpu => "wgpu",
        }
    }
}

impl std::str::FromStr for Backend {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Backend, String> {
        Backend::ALL
            .into_iter()
            .find(|b| b.name() == s)
            .ok_or_else(|| format!("unknown NeRF backend `{s}` (one of {})", Backend::ALL.map(Backend::name).join(", ")))
    }
}

/// What trains a NeRF step by step: the CPU [`Trainer`] itself, or a backend that keeps one as
/// the mirror of its state (the wgpu trainer of the `gpu` crate). Evaluation, checkpoints and
/// clouds read the mirror after [`Self::synced`].
pub trait TrainingBackend {
    /// The device, e.g. `cpu (2 threads)` or the GPU adapter's name.
    fn describe(&self) -> String;
    /// One training step (see [`Trainer::step`] for the error contract).
    fn step(&mut self, data: &Dataset) -> Result<StepStats>;
    /// The occupancy grid after the last step (cheap: no parameters are read back).
    fn grid(&self) -> &OccupancyGrid;
    /// The trainer with the backend's current parameters and optimiser state.
    fn synced(&mut self) -> Result<&Trainer>;
}

impl TrainingBackend for Trainer {
    fn describe(&self) -> String {
        format!("cpu ({} threads)", rayon::current_num_threads())
    }
    fn step(&mut self, data: &Dataset) -> Result<StepStats> {
        Trainer::step(self, data)
    }
    fn grid(&self) -> &OccupancyGrid {
        &self.grid
    }
    fn synced(&mut self) -> Result<&Trainer> {
        Ok(self)
    }
}

/// The first entry that is NaN or ±∞ among named tensors: (name, index, value).
fn first_non_finite<'a>(tensors: impl Iterator<Item = (&'a str, &'a [f32])>) -> Option<(&'a str, usize, f32)> {
    const CH: usize = 4096;
    for (name, t) in tensors {
        for (c, chunk) in t.chunks(CH).enumerate() {
            // Branch-free over the chunk (it vectorises); searched only when it holds a bad entry.
            if !chunk.iter().fold(true, |ok, v| ok & v.is_finite()) {
                let i = chunk.iter().position(|v| !v.is_finite()).unwrap_or(0);
                return Some((name, c * CH + i, chunk[i]));
            }
        }
    }
    None
}
