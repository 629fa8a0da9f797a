//! The auto-decoder: f(z, x) → signed distance, DeepSDF's MLP with the input (latent code and
//! encoded position) re-injected halfway, built on [`crate::nn::Mlp`].
//!
//! ```text
//! in  = [z, γ(x)]                         z: latent (latent_dim), γ(x): x and sin/cos of 2^k π x
//! h   = head(in)                          layers_before dense layers, ReLU after each
//! sdf = tail([h, z, γ(x)])                layers_after dense layers, ReLU between, linear output
//! ```
//!
//! Positions `x` are in the prior's unit-height frame (see [`super::UnitFrame`]) and the output
//! is a signed distance in the same unit. DeepSDF uses 8 layers of 512 with weight norm and
//! dropout; this decoder is narrower and shallower, has no weight norm or dropout, and adds a
//! small frequency encoding of x so that a narrow network resolves the thin walls of glassware
//! (about 0.04 unit-height thick) within the training time of a 2-core machine.
//!
//! # Shapes
//! Batches are row-major: `codes` is `batch × latent_dim`, `points` has `batch` entries, the
//! output has `batch` values.
use crate::error::{PipelineError, Result};
use crate::nn::{Activation, DenseGrad, Mlp, MlpCache, MlpConfig};
use glam::Vec3;
use serde::{Deserialize, Serialize};

/// Shape of the decoder.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DecoderConfig {
    /// Length of a latent code (DeepSDF: 256).
    pub latent_dim: usize,
    /// Width of every hidden layer (DeepSDF: 512).
    pub hidden: usize,
    /// Dense layers before the re-injection (DeepSDF: 4).
    pub layers_before: usize,
    /// Dense layers after the re-injection, the linear output layer included (DeepSDF: 5).
    pub layers_after: usize,
    /// Octaves k = 0..octaves of the sin/cos(2^k π x) encoding of each coordinate (0: raw x only,
    /// as in DeepSDF).
    pub octaves: usize,
}

impl Default for DecoderConfig {
    fn default() -> Self {
        DecoderConfig { latent_dim: 16, hidden: 96, layers_before: 3, layers_after: 3, octaves: 4 }
    }
}

impl DecoderConfig {
    /// Width of γ(x).
    pub fn encoded_dim(&self) -> usize {
        3 + 6 * self.octaves
    }
    /// Checks that every size is usable.
    pub fn validate(&self) -> Result<()> {
        let bad = |what: &str, reason: &str| Err(PipelineError::invalid(format!("decoder.{what}"), reason.to_string()));
        if self.latent_dim == 0 || self.latent_dim > 1024 {
            return bad("latent_dim", "must be within [1, 1024]");
        }
        if self.hidden == 0 || self.hidden > 2048 {
            return bad("hidden", "must be within [1, 2048]");
        }
        if self.layers_before == 0 || self.layers_after == 0 || self.layers_before + self.layers_after > 32 {
            return bad("layers_before/layers_after", "each must be ≥ 1 and together ≤ 32");
        }
        if self.octaves > 12 {
            return bad("octaves", "must be at most 12");
        }
        Ok(())
    }
}

/// The decoder's weights.
#[derive(Debug, Clone, PartialEq)]
pub struct SdfDecoder {
    /// Its shape.
    pub config: DecoderConfig,
    /// Layers before the re-injection.
    pub head: Mlp,
    /// Layers after the re-injection, ending in the one linear output.
    pub tail: Mlp,
}

/// What a forward pass keeps for its backward pass.
#[derive(Debug, Clone, Default)]
pub struct DecoderCache {
    head: MlpCache,
    tail: MlpCache,
    /// The head's input rows `[z, γ(x)]`.
    input: Vec<f32>,
}

impl DecoderCache {
    /// The decoder's outputs of the last forward pass (signed distances, unit-height frame).
    pub fn output(&self) -> &[f32] {
        &self.tail.output
    }
}

/// Gradients of the decoder's parameters, one entry per layer.
#[derive(Debug, Clone, PartialEq)]
pub struct DecoderGrad {
    /// Of the head's layers.
    pub head: Vec<DenseGrad>,
    /// Of the tail's layers.
    pub tail: Vec<DenseGrad>,
}

impl SdfDecoder {
    /// A decoder with Glorot-initialised weights from `seed`.
    pub fn new(config: &DecoderConfig, seed: u64) -> Result<Self> {
        config.validate()?;
        let n_in = config.latent_dim + config.encoded_dim();
        let head = MlpConfig {
            n_in,
            hidden: config.hidden,
            hidden_layers: config.layers_before - 1,
            n_out: config.hidden,
            hidden_activation: Activation::Relu,
            output_activation: Activation::Relu,
            bias: true,
        }
        .init(scenes::rng::hash(seed, &[1]));
        let tail = MlpConfig {
            n_in: config.hidden + n_in,
            hidden: config.hidden,
            hidden_layers: config.layers_after - 1,
            n_out: 1,
            hidden_activation: Activation::Relu,
            output_activation: Activation::None,
            bias: true,
        }
        .init(scenes::rng::hash(seed, &[2]));
        Ok(SdfDecoder { config: config.clone(), head, tail })
    }

    /// Number of trainable parameters.
    pub fn n_params(&self) -> usize {
        self.head.n_params() + self.tail.n_params()
    }

    /// Zeroed parameter gradients.
    pub fn zero_grad(&self) -> DecoderGrad {
        DecoderGrad { head: self.head.zero_grad(), tail: self.tail.zero_grad() }
    }

    /// Writes γ(x) (x, then sin and cos of 2^k π x for each octave and coordinate) into `out`.
    pub fn encode(&self, x: Vec3, out: &mut [f32]) {
        let x = x.to_array();
        out[..3].copy_from_slice(&x);
        let mut o = 3;
        for k in 0..self.config.octaves {
            let f = std::f32::consts::PI * (1u32 << k) as f32;
            for c in x {
                let (s, co) = (f * c).sin_cos();
                out[o] = s;
                out[o + 1] = co;
                o += 2;
            }
        }
    }

    /// Forward pass for rows `(codes[b], points[b])`; the distances are `cache.output()`.
    pub fn forward(&self, codes: &[f32], points: &[Vec3], cache: &mut DecoderCache) {
        let (l, e) = (self.config.latent_dim, self.config.encoded_dim());
        let n_in = l + e;
        let batch = points.len();
        assert_eq!(codes.len(), batch * l, "SdfDecoder::forward code rows");
        cache.input.resize(batch * n_in, 0.0);
        for (b, row) in cache.input.chunks_mut(n_in).enumerate() {
            row[..l].copy_from_slice(&codes[b * l..(b + 1) * l]);
            self.encode(points[b], &mut row[l..]);
        }
        self.head.forward(&cache.input, &mut cache.head);
        let h = self.config.hidden;
        let mut concat = vec![0.0f32; batch * (h + n_in)];
        for (b, row) in concat.chunks_mut(h + n_in).enumerate() {
            row[..h].copy_from_slice(&cache.head.output[b * h..(b + 1) * h]);
            row[h..].copy_from_slice(&cache.input[b * n_in..(b + 1) * n_in]);
        }
        self.tail.forward(&concat, &mut cache.tail);
    }

    /// Backward pass of the last [`forward`](Self::forward): `dout` is ∂L/∂sdf per row. Adds the
    /// parameter gradients into `grad` and, when `dcodes` is given (`batch × latent_dim`), writes
    /// ∂L/∂z of each row into it.
    pub fn backward(&self, cache: &mut DecoderCache, dout: &[f32], grad: &mut DecoderGrad, dcodes: Option<&mut [f32]>) {
        let (l, h) = (self.config.latent_dim, self.config.hidden);
        let n_in = l + self.config.encoded_dim();
        let batch = dout.len();
        let mut dconcat = vec![0.0f32; batch * (h + n_in)];
        self.tail.backward(&mut cache.tail, dout, &mut grad.tail, Some(&mut dconcat));
        let dh: Vec<f32> = dconcat.chunks(h + n_in).flat_map(|row| row[..h].iter().copied()).collect();
        let mut dinput = vec![0.0f32; if dcodes.is_some() { batch * n_in } else { 0 }];
        self.head.backward(
            &mut cache.head,
            &dh,
            &mut grad.head,
            if dcodes.is_some() { Some(dinput.as_mut_slice()) } else { None },
        );
        if let Some(dz) = dcodes {
            assert_eq!(dz.len(), batch * l, "SdfDecoder::backward code-gradient rows");
            for b in 0..batch {
                for j in 0..l {
                    dz[b * l + j] = dinput[b * n_in + j] + dconcat[b * (h + n_in) + h + j];
                }
            }
        }
    }

    /// Signed distances at `points` for one latent code `z`, evaluated in chunks (inference).
    pub fn eval(&self, z: &[f32], points: &[Vec3]) -> Vec<f32> {
        const CHUNK: usize = 8192;
        let mut out = Vec::with_capacity(points.len());
        let mut cache = DecoderCache::default();
        let mut codes = Vec::new();
        for chunk in points.chunks(CHUNK) {
            codes.clear();
            for _ in 0..chunk.len() {
                codes.extend_from_slice(z);
            }
            self.forward(&codes, chunk, &mut cache);
            out.extend_from_slice(cache.output());
        }
        out
    }

    /// All parameters in a fixed order (head layers then tail layers; weights then biases).
    pub fn params(&self) -> Vec<&[f32]> {
        let mut v: Vec<&[f32]> = Vec::new();
        for layer in self.head.layers.iter().chain(&self.tail.layers) {
            v.push(&layer.weights);
            v.push(&layer.bias);
        }
        v
    }

    /// Mutable parameters paired with their gradients, in [`params`](Self::params) order.
    pub fn params_and_grads<'a>(&'a mut self, grad: &'a mut DecoderGrad) -> Vec<(&'a mut [f32], &'a mut [f32])> {
        let mut v: Vec<(&mut [f32], &mut [f32])> = Vec::new();
        for (layer, g) in self.head.layers.iter_mut().zip(&mut grad.head).chain(self.tail.layers.iter_mut().zip(&mut grad.tail)) {
            v.push((&mut layer.weights, &mut g.weights));
            v.push((&mut layer.bias, &mut g.bias));
        }
        v
    }

    /// Mutable parameters in [`params`](Self::params) order (for loading).
    pub fn params_mut(&mut self) -> Vec<&mut Vec<f32>> {
        let mut v = Vec::new();
        for layer in self.head.layers.iter_mut().chain(self.tail.layers.iter_mut()) {
            v.push(&mut layer.weights);
            v.push(&mut layer.bias);
        }
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn small() -> SdfDecoder {
        let cfg = DecoderConfig { latent_dim: 3, hidden: 8, layers_before: 2, layers_after: 2, octaves: 1 };
        let mut d = SdfDecoder::new(&cfg, 4).unwrap();
        // Non-zero biases so that ReLU kinks are away from the test points.
        for (i, p) in d.params_mut().into_iter().enumerate() {
            if i % 2 == 1 {
                p.iter_mut().enumerate().for_each(|(j, b)| *b = 0.05 * ((i + j) % 5) as f32 - 0.05);
            }
        }
        d
    }

    fn rows() -> (Vec<f32>, Vec<Vec3>) {
        let n = 7;
        let codes = (0..n * 3).map(|i| scenes::rng::uniform(1, &[i as u64]) - 0.5).collect();
        let pts = (0..n as u64)
            .map(|i| Vec3::new(scenes::rng::uniform(2, &[i]), scenes::rng::uniform(3, &[i]), scenes::rng::uniform(4, &[i])) - 0.5)
            .collect();
        (codes, pts)
    }

    fn loss(d: &SdfDecoder, codes: &[f32], pts: &[Vec3]) -> f64 {
        let mut c = DecoderCache::default();
        d.forward(codes, pts, &mut c);
        c.output().iter().enumerate().map(|(i, v)| (i as f64 + 1.0) * *v as f64).sum()
    }

    #[test]
    fn latent_and_weight_gradients_match_finite_differences() {
        let d = small();
        let (codes, pts) = rows();
        let mut cache = DecoderCache::default();
        d.forward(&codes, &pts, &mut cache);
        let dout: Vec<f32> = (0..pts.len()).map(|i| i as f32 + 1.0).collect();
        let mut grad = d.zero_grad();
        let mut dz = vec![0.0; codes.len()];
        d.backward(&mut cache, &dout, &mut grad, Some(&mut dz));
        let h = 1e-3f32;
        for i in 0..codes.len() {
            let (mut p, mut m) = (codes.clone(), codes.clone());
            p[i] += h;
            m[i] -= h;
            let fd = (loss(&d, &p, &pts) - loss(&d, &m, &pts)) / (2.0 * h as f64);
            assert!((fd - dz[i] as f64).abs() < 2e-3 + 1e-2 * fd.abs(), "dz[{i}]: fd {fd} vs {}", dz[i]);
        }
        // Spot-check weights of the first head layer and the last tail layer.
        for (which, idx) in [(0usize, 5usize), (0, 17), (1, 3), (1, 7)] {
            let an = if which == 0 { grad.head[0].weights[idx] } else { grad.tail.last().unwrap().weights[idx] };
            let nudge = |delta: f32| {
                let mut x = d.clone();
                let w = if which == 0 { &mut x.head.layers[0].weights } else { &mut x.tail.layers.last_mut().unwrap().weights };
                w[idx] += delta;
                x
            };
            let (p, m) = (nudge(h), nudge(-h));
            let fd = (loss(&p, &codes, &pts) - loss(&m, &codes, &pts)) / (2.0 * h as f64);
            assert!((fd - an as f64).abs() < 2e-3 + 1e-2 * fd.abs(), "layer {which} w[{idx}]: fd {fd} vs {an}");
        }
    }

    #[test]
    fn eval_matches_forward_and_is_deterministic() {
        let d = small();
        let z = [0.1, -0.2, 0.3];
        let (_, pts) = rows();
        let codes: Vec<f32> = pts.iter().flat_map(|_| z).collect();
        let mut c = DecoderCache::default();
        d.forward(&codes, &pts, &mut c);
        assert_eq!(d.eval(&z, &pts), c.output());
        assert_eq!(SdfDecoder::new(&d.config, 9).unwrap(), SdfDecoder::new(&d.config, 9).unwrap());
        assert_ne!(SdfDecoder::new(&d.config, 9).unwrap(), SdfDecoder::new(&d.config, 10).unwrap());
    }

    #[test]
    fn bad_config_is_rejected() {
        let cfg = DecoderConfig { layers_before: 0, ..Default::default() };
        assert!(SdfDecoder::new(&cfg, 1).is_err());
    }
}
