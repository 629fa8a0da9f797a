//! Training of the auto-decoder (DeepSDF's recipe): one latent code per training shape, decoder
//! weights and codes optimised jointly with Adam on the clamped L1 loss plus the code
//! regulariser,
//!
//! ```text
//! L = (1/N) Σ_i |clamp(f(z_s(i), x_i), δ) − clamp(s_i, δ)|  +  λ (1/B) Σ_j ‖z_j‖²
//! ```
//!
//! over a batch of B shapes with N samples in all. Deterministic: samples, initial weights and
//! codes, and batches all derive from the config's seed through counter-based hashes, and the
//! dense layers reduce in fixed-size chunks, so the same config gives the same weights for any
//! rayon thread count (on CPUs with the same SIMD kernels: `matrixmultiply` picks an FMA or a
//! non-FMA kernel at run time, which changes the last bits).
use super::decoder::{DecoderCache, SdfDecoder};
use super::prior::{Prior, PriorConfig, TrainConfig, TrainReport};
use super::sdf::{MeshSdf, SdfSamples, gaussian, sample_sdf};
use super::shapes::PriorShape;
use crate::error::{PipelineError, Result};
use crate::nn::{AdamConfig, AdamState};
use glam::Vec3;
use scenes::rng;

/// Progress of a training run, passed to the caller once per epoch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EpochProgress {
    /// Epoch just finished (1-based).
    pub epoch: usize,
    /// Epochs in all.
    pub epochs: usize,
    /// Mean clamped L1 loss over the epoch's batches (unit-height frame).
    pub loss: f32,
    /// Mean ‖z‖² of the training codes.
    pub code_norm2: f32,
}

/// The SDF samples of every training shape, in the unit-height frame.
#[derive(Debug, Clone)]
pub struct TrainingSet {
    /// The shapes, in code order.
    pub shapes: Vec<PriorShape>,
    /// Each shape's samples.
    pub samples: Vec<SdfSamples>,
}

/// Draws the training shapes of `config` and their SDF samples (exact signed distances from the
/// meshes), checking that every shape fits the domain box.
pub fn training_set(config: &PriorConfig) -> Result<TrainingSet> {
    config.validate()?;
    let shapes = config.shapes.training_shapes(config.seed)?;
    let (lo, hi) = config.domain_box();
    let samples = shapes
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let mesh = s.unit_mesh();
            let (mlo, mhi) = mesh.bounds().ok_or_else(|| PipelineError::invalid(format!("training shape {i}"), "empty mesh"))?;
            if mlo.cmplt(lo).any() || mhi.cmpgt(hi).any() {
                return Err(PipelineError::invalid(
                    "domain",
                    format!("training shape {i} ({}) spans {mlo}..{mhi}, outside the domain {lo}..{hi}", s.glassware.family()),
                ));
            }
            let sdf = MeshSdf::new(&mesh, &format!("training shape {i}"))?;
            sample_sdf(&sdf, &config.samples, lo, hi, rng::hash(config.seed, &[0x73616d70, i as u64]))
        })
        .collect::<Result<Vec<_>>>()?;
    Ok(TrainingSet { shapes, samples })
}

/// Clamped L1 loss summed over rows and its gradient ∂/∂f per row (not yet divided by N).
fn clamped_l1(f: &[f32], s: &[f32], delta: f32, grad: &mut [f32]) -> f64 {
    let mut total = 0.0f64;
    for ((g, &fi), &si) in grad.iter_mut().zip(f).zip(s) {
        let (cf, cs) = (fi.clamp(-delta, delta), si.clamp(-delta, delta));
        let r = cf - cs;
        total += r.abs() as f64;
        *g = if fi.abs() < delta && r != 0.0 { r.signum() } else { 0.0 };
    }
    total
}

/// Trains a prior on `set` (from [`training_set`] of the same config), calling `progress` after
/// every epoch.
pub fn train_prior(config: &PriorConfig, set: &TrainingSet, mut progress: impl FnMut(EpochProgress)) -> Result<Prior> {
    config.validate()?;
    let t = &config.train;
    let n_shapes = set.shapes.len();
    if n_shapes != config.shapes.count || set.samples.len() != n_shapes {
        return Err(PipelineError::invalid("training set", format!("{n_shapes} shapes for a config of {}", config.shapes.count)));
    }
    let l = config.decoder.latent_dim;
    let mut decoder = SdfDecoder::new(&config.decoder, rng::hash(config.seed, &[0x646563]))?;
    let code_seed = rng::hash(config.seed, &[0x636f6465]);
    let values: Vec<f32> = (0..n_shapes * l).map(|i| t.code_init_std * gaussian(code_seed, &[i as u64])).collect();
    let mut weight_states: Vec<AdamState> = decoder.params().iter().map(|p| AdamState::new(p.len())).collect();
    let states: Vec<AdamState> = (0..n_shapes).map(|_| AdamState::new(l)).collect();
    let mut codes = Codes { values, states, steps: vec![0u64; n_shapes], dim: l };
    let batch_seed = rng::hash(config.seed, &[0x62617463]);
    let mut step = 0u64;
    let (mut first_loss, mut last_loss) = (f32::NAN, f32::NAN);
    let mut cache = DecoderCache::default();
    let per = t.samples_per_shape;
    for epoch in 0..t.epochs {
        // A fresh shape order per epoch (sort by hash: a deterministic shuffle).
        let mut order: Vec<usize> = (0..n_shapes).collect();
        order.sort_by_key(|&i| rng::hash(batch_seed, &[epoch as u64, i as u64]));
        let (mut epoch_loss, mut epoch_rows) = (0.0f64, 0usize);
        for batch in order.chunks(t.shapes_per_batch) {
            step += 1;
            let rows = batch.len() * per;
            let (points, targets, batch_codes) = codes.draw_batch(set, batch, per, batch_seed, step);
            decoder.forward(&batch_codes, &points, &mut cache);
            let mut dout = vec![0.0f32; rows];
            let loss = clamped_l1(cache.output(), &targets, t.clamp, &mut dout);
            if !loss.is_finite() {
                return Err(PipelineError::invalid("training", format!("loss became non-finite at step {step}")));
            }
            epoch_loss += loss;
            epoch_rows += rows;
            let inv_n = 1.0 / rows as f32;
            dout.iter_mut().for_each(|g| *g *= inv_n);
            let mut grad = decoder.zero_grad();
            let mut dz = vec![0.0f32; rows * l];
            decoder.backward(&mut cache, &dout, &mut grad, Some(&mut dz));
            for ((p, g), st) in decoder.params_and_grads(&mut grad).into_iter().zip(weight_states.iter_mut()) {
                t.adam.update(step, p, g, st, 0.0, false);
            }
            codes.update(t, step, batch, &dz);
        }
        let mean = (epoch_loss / epoch_rows.max(1) as f64) as f32;
        if epoch == 0 {
            first_loss = mean;
        }
        last_loss = mean;
        let code_norm2 = codes.values.chunks(l).map(|z| z.iter().map(|v| v * v).sum::<f32>()).sum::<f32>() / n_shapes as f32;
        progress(EpochProgress { epoch: epoch + 1, epochs: t.epochs, loss: mean, code_norm2 });
    }
    let n_samples = set.samples.iter().map(|s| s.points.len()).sum();
    let report =
        TrainReport { epochs: t.epochs, steps: step, first_loss, final_loss: last_loss, n_params: decoder.n_params(), n_samples };
    Ok(Prior { config: config.clone(), decoder, codes: codes.values, report: Some(report) })
}

/// The training codes (`dim` values per shape, in shape order) with each one's Adam moments and
/// step count.
struct Codes {
    values: Vec<f32>,
    states: Vec<AdamState>,
    steps: Vec<u64>,
    dim: usize,
}

impl Codes {
    /// The rows of one batch: `per` samples of each shape drawn by hash of the step, with their
    /// targets and the shape's code repeated per row.
    fn draw_batch(
        &self,
        set: &TrainingSet,
        batch: &[usize],
        per: usize,
        batch_seed: u64,
        step: u64,
    ) -> (Vec<Vec3>, Vec<f32>, Vec<f32>) {
        let l = self.dim;
        let rows = batch.len() * per;
        let mut points = Vec::with_capacity(rows);
        let mut targets = Vec::with_capacity(rows);
        let mut batch_codes = Vec::with_capacity(rows * l);
        for &s in batch {
            let pool = &set.samples[s];
            for j in 0..per {
                let k = (rng::hash(batch_seed, &[step, s as u64, j as u64]) % pool.points.len() as u64) as usize;
                points.push(pool.points[k]);
                targets.push(pool.sdf[k]);
                batch_codes.extend_from_slice(&self.values[s * l..(s + 1) * l]);
            }
        }
        (points, targets, batch_codes)
    }

    /// Adam on the batch's codes: the summed per-row gradients `dz` of each shape plus the
    /// regulariser.
    fn update(&mut self, t: &TrainConfig, step: u64, batch: &[usize], dz: &[f32]) {
        let (l, per) = (self.dim, t.samples_per_shape);
        let lr_scale = t.adam.lr_at(step) / t.adam.lr;
        let code_adam = AdamConfig { lr: t.code_lr * lr_scale, decay_start: u64::MAX, ..t.adam.clone() };
        for (b, &s) in batch.iter().enumerate() {
            let z = &mut self.values[s * l..(s + 1) * l];
            let mut g = vec![0.0f32; l];
            for j in 0..per {
                let row = b * per + j;
                g.iter_mut().zip(&dz[row * l..(row + 1) * l]).for_each(|(a, d)| *a += d);
            }
            g.iter_mut().zip(z.iter()).for_each(|(a, zi)| *a += 2.0 * t.code_reg * zi / batch.len() as f32);
            self.steps[s] += 1;
            code_adam.update(self.steps[s], z, &mut g, &mut self.states[s], 0.0, false);
        }
    }
}

/// Mean clamped L1 error of `prior` on samples `s` with code `z` (unit-height frame).
pub fn sample_error(prior: &Prior, z: &[f32], s: &SdfSamples) -> f32 {
    let delta = prior.config.train.clamp;
    let f = prior.decoder.eval(z, &s.points);
    let total: f64 = f.iter().zip(&s.sdf).map(|(a, b)| (a.clamp(-delta, delta) - b.clamp(-delta, delta)).abs() as f64).sum();
    (total / s.points.len().max(1) as f64) as f32
}

/// Signed distances of `prior` with code `z` at unit-height points (convenience for tests).
pub fn eval_points(prior: &Prior, z: &[f32], points: &[Vec3]) -> Vec<f32> {
    prior.decoder.eval(z, points)
}
