//! Multilayer perceptrons: a stack of [`Dense`] layers with one hidden activation and one output
//! activation, forward with a cache and backward into per-layer gradients.
//!
//! A batch runs in chunks of [`BATCH_CHUNK`] rows, one rayon task per chunk taking its rows
//! through every layer (as tiny-cuda-nn's fused MLPs keep a block of rows on chip): a chunk's
//! intermediate rows stay in the core's cache instead of each layer streaming the whole batch
//! through memory. Weight gradients are summed over chunks in chunk order, so results do not
//! depend on the thread count.
use super::activation::Activation;
use super::dense::{BATCH_CHUNK, Dense, DenseGrad};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Shape of an MLP.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MlpConfig {
    /// Inputs per row.
    pub n_in: usize,
    /// Width of each hidden layer.
    pub hidden: usize,
    /// Number of hidden layers (0 = one linear map from input to output).
    pub hidden_layers: usize,
    /// Outputs per row.
    pub n_out: usize,
    /// Activation after every hidden layer.
    pub hidden_activation: Activation,
    /// Activation after the last layer.
    pub output_activation: Activation,
    /// Whether the layers have biases (instant-ngp's fused MLPs have none).
    pub bias: bool,
}

impl MlpConfig {
    /// Checks the sizes an MLP can be built with: `n_in` and `n_out` ≥ 1, `hidden` ≥ 1 when there
    /// are hidden layers; names the first bad field (prefixed with `what`, e.g. `config.density`).
    pub fn validate(&self, what: &str) -> crate::error::Result<()> {
        let bad = |field: &str, value: usize, reason: &str| {
            Err(crate::error::PipelineError::invalid(format!("{what}.{field}"), format!("{value}: {reason}")))
        };
        if self.n_in == 0 {
            return bad("n_in", self.n_in, "an MLP needs at least one input");
        }
        if self.n_out == 0 {
            return bad("n_out", self.n_out, "an MLP needs at least one output");
        }
        if self.hidden_layers > 0 && self.hidden == 0 {
            return bad("hidden", self.hidden, "hidden layers need a width of at least 1");
        }
        Ok(())
    }

    /// The MLP with weights drawn from `seed` (layer `i` uses `seed + i`).
    ///
    /// Panics on sizes [`Self::validate`] refuses; the configs that build MLPs (NeRF, SDF decoder)
    /// are validated first, so user input cannot reach the panic.
    pub fn init(&self, seed: u64) -> Mlp {
        if let Err(e) = self.validate("mlp") {
            panic!("MlpConfig::init on an unvalidated config: {e}");
        }
        let mut dims = vec![self.n_in];
        dims.extend(std::iter::repeat_n(self.hidden, self.hidden_layers));
        dims.push(self.n_out);
        let layers =
            dims.windows(2).enumerate().map(|(i, d)| Dense::new(d[0], d[1], self.bias, seed.wrapping_add(i as u64))).collect();
        Mlp { config: self.clone(), layers }
    }
}

/// A multilayer perceptron.
#[derive(Debug, Clone, PartialEq)]
pub struct Mlp {
    /// Its shape.
    pub config: MlpConfig,
    /// The layers, input first.
    pub layers: Vec<Dense>,
}

/// What the forward pass keeps for the backward pass: for each layer its input rows, its
/// pre-activations and the final outputs. Reusing one cache across batches reuses its buffers.
#[derive(Debug, Clone, Default)]
pub struct MlpCache {
    /// `inputs[i]`: rows entering layer i (batch × layer.n_in).
    pub inputs: Vec<Vec<f32>>,
    /// `pre[i]`: W·x + b of layer i (batch × layer.n_out).
    pub pre: Vec<Vec<f32>>,
    /// Final outputs after the output activation (batch × n_out).
    pub output: Vec<f32>,
    /// Scratch of the backward pass (gradients between layers).
    pub scratch: Vec<f32>,
}

impl Mlp {
    /// Number of trainable parameters.
    pub fn n_params(&self) -> usize {
        self.layers.iter().map(Dense::n_params).sum()
    }

    /// Zeroed gradients, one per layer.
    pub fn zero_grad(&self) -> Vec<DenseGrad> {
        self.layers.iter().map(Dense::zero_grad).collect()
    }

    fn activation_of(&self, i: usize) -> Activation {
        if i + 1 == self.layers.len() { self.config.output_activation } else { self.config.hidden_activation }
    }

    /// Forward pass of `x` (batch × n_in, row-major); the result is `cache.output`.
    pub fn forward(&self, x: &[f32], cache: &mut MlpCache) {
        let n = self.layers.len();
        let batch = x.len() / self.config.n_in;
        cache.inputs.resize(n, Vec::new());
        cache.pre.resize(n, Vec::new());
        cache.inputs[0].resize(x.len(), 0.0);
        cache.inputs[0]
            .par_chunks_mut(BATCH_CHUNK * self.config.n_in)
            .zip(x.par_chunks(BATCH_CHUNK * self.config.n_in))
            .for_each(|(a, b)| a.copy_from_slice(b));
        for (i, layer) in self.layers.iter().enumerate() {
            cache.pre[i].resize(batch * layer.n_out, 0.0);
            if i + 1 < n {
                cache.inputs[i + 1].resize(batch * layer.n_out, 0.0);
            }
        }
        cache.output.resize(batch * self.config.n_out, 0.0);
        // Per chunk: the rows of every layer's pre-activation and output.
        let n_chunks = batch.div_ceil(BATCH_CHUNK);
        let mut chunks: Vec<ChunkRows> = (0..n_chunks).map(|_| (Vec::new(), Vec::new())).collect();
        let (first, rest) = cache.inputs.split_first_mut().expect("an MLP has at least one layer");
        let outputs = rest.iter_mut().chain(std::iter::once(&mut cache.output));
        for ((layer, pre), out) in self.layers.iter().zip(cache.pre.iter_mut()).zip(outputs) {
            for (c, rows) in pre.chunks_mut(BATCH_CHUNK * layer.n_out).enumerate() {
                chunks[c].0.push(rows);
            }
            for (c, rows) in out.chunks_mut(BATCH_CHUNK * layer.n_out).enumerate() {
                chunks[c].1.push(rows);
            }
        }
        let x0: &[f32] = first;
        chunks.into_par_iter().enumerate().for_each(|(c, (mut pre, mut out))| {
            for i in 0..n {
                let (done, todo) = out.split_at_mut(i);
                let input: &[f32] = if i == 0 { chunk_rows(x0, c, self.config.n_in) } else { done[i - 1] };
                self.layers[i].forward(input, pre[i]);
                self.activation_of(i).forward(pre[i], todo[0]);
            }
        });
    }

    /// Backward pass: `dout` is ∂L/∂output (batch × n_out). Adds parameter gradients into
    /// `grads` and, when `dx` is given, writes ∂L/∂x into it.
    pub fn backward(&self, cache: &mut MlpCache, dout: &[f32], grads: &mut [DenseGrad], dx: Option<&mut [f32]>) {
        let n = self.layers.len();
        let batch = dout.len() / self.config.n_out;
        let width = self.layers.iter().map(|l| l.n_in.max(l.n_out)).max().unwrap_or(0);
        cache.scratch.resize(2 * batch * width, 0.0);
        let n_chunks = batch.div_ceil(BATCH_CHUNK);
        let mut dx_chunks: Vec<Option<&mut [f32]>> = match dx {
            Some(dx) => dx.chunks_mut(BATCH_CHUNK * self.config.n_in).map(Some).collect(),
            None => (0..n_chunks).map(|_| None).collect(),
        };
        dx_chunks.resize_with(n_chunks, || None);
        let (inputs, pre, output) = (&cache.inputs, &cache.pre, &cache.output);
        let scratch = cache.scratch.as_mut_slice();
        let partials: Vec<Vec<DenseGrad>> = scratch
            .par_chunks_mut(2 * BATCH_CHUNK * width)
            .zip(dx_chunks)
            .enumerate()
            .map(|(c, (buf, mut dx_c))| {
                let rows = chunk_rows(dout, c, self.config.n_out).len() / self.config.n_out;
                let mut g = self.zero_grad();
                let (mut cur, mut next) = buf.split_at_mut(rows * width);
                let mut len = rows * self.config.n_out;
                cur[..len].copy_from_slice(chunk_rows(dout, c, self.config.n_out));
                for i in (0..n).rev() {
                    let layer = &self.layers[i];
                    let y = if i + 1 < n { &inputs[i + 1] } else { output };
                    let pre_c = chunk_rows(&pre[i], c, layer.n_out);
                    self.activation_of(i).backward(pre_c, chunk_rows(y, c, layer.n_out), &mut cur[..len]);
                    let x_c = chunk_rows(&inputs[i], c, layer.n_in);
                    if i > 0 {
                        let prev = rows * layer.n_in;
                        layer.backward(x_c, &cur[..len], Some(&mut next[..prev]), &mut g[i]);
                        std::mem::swap(&mut cur, &mut next);
                        len = prev;
                    } else {
                        layer.backward(x_c, &cur[..len], dx_c.take(), &mut g[0]);
                    }
                }
                g
            })
            .collect();
        for g in partials {
            for (total, part) in grads.iter_mut().zip(&g) {
                total.weights.iter_mut().zip(&part.weights).for_each(|(t, p)| *t += p);
                total.bias.iter_mut().zip(&part.bias).for_each(|(t, p)| *t += p);
            }
        }
    }
}

/// One chunk's rows of every layer: (pre-activations, outputs), layer by layer.
type ChunkRows<'a> = (Vec<&'a mut [f32]>, Vec<&'a mut [f32]>);

/// Rows `c·BATCH_CHUNK ..` (at most `BATCH_CHUNK` of them) of a row-major batch of `width` columns.
fn chunk_rows(v: &[f32], c: usize, width: usize) -> &[f32] {
    let start = (c * BATCH_CHUNK * width).min(v.len());
    &v[start..((c + 1) * BATCH_CHUNK * width).min(v.len())]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shape(n_in: usize, hidden: usize, hidden_layers: usize, n_out: usize) -> MlpConfig {
        MlpConfig {
            n_in,
            hidden,
            hidden_layers,
            n_out,
            hidden_activation: Activation::Relu,
            output_activation: Activation::None,
            bias: false,
        }
    }

    #[test]
    fn zero_sizes_are_refused_naming_the_field() {
        let err = |c: MlpConfig| c.validate("config.density").unwrap_err().to_string();
        assert!(err(shape(4, 0, 1, 3)).contains("config.density.hidden"), "{}", err(shape(4, 0, 1, 3)));
        assert!(err(shape(0, 8, 1, 3)).contains("config.density.n_in"));
        assert!(err(shape(4, 8, 1, 0)).contains("config.density.n_out"));
        // No hidden layers: the width is unused, so 0 is fine (the NeRF's background layer).
        assert!(shape(4, 0, 0, 3).validate("bg").is_ok());
        assert_eq!(shape(4, 0, 0, 3).init(1).layers.len(), 1);
    }

    #[test]
    #[should_panic(expected = "mlp.hidden")]
    fn init_refuses_a_zero_width() {
        shape(4, 0, 2, 3).init(1);
    }

    #[test]
    fn a_batch_of_several_chunks_equals_its_parts() {
        // 2.5 chunks through the chunked passes vs the same rows as three separate batches of at
        // most one chunk each: same outputs, same input gradients, summed weight gradients.
        let cfg = MlpConfig {
            n_in: 6,
            hidden: 16,
            hidden_layers: 2,
            n_out: 3,
            hidden_activation: Activation::Relu,
            output_activation: Activation::Sigmoid,
            bias: true,
        };
        let mlp = cfg.init(4);
        let batch = 2 * BATCH_CHUNK + BATCH_CHUNK / 2;
        let x: Vec<f32> = (0..batch * 6).map(|i| 2.0 * scenes::rng::uniform(5, &[i as u64]) - 1.0).collect();
        let r: Vec<f32> = (0..batch * 3).map(|i| 2.0 * scenes::rng::uniform(6, &[i as u64]) - 1.0).collect();
        let mut whole = MlpCache::default();
        mlp.forward(&x, &mut whole);
        let mut g_whole = mlp.zero_grad();
        let mut dx_whole = vec![0.0; x.len()];
        mlp.backward(&mut whole, &r, &mut g_whole, Some(&mut dx_whole));
        let mut g_parts = mlp.zero_grad();
        let mut row = 0;
        for rows in [BATCH_CHUNK, BATCH_CHUNK / 2, BATCH_CHUNK] {
            let (xs, rs) = (&x[row * 6..(row + rows) * 6], &r[row * 3..(row + rows) * 3]);
            let mut part = MlpCache::default();
            mlp.forward(xs, &mut part);
            let mut dx = vec![0.0; xs.len()];
            mlp.backward(&mut part, rs, &mut g_parts, Some(&mut dx));
            let close = |a: &[f32], b: &[f32]| a.iter().zip(b).all(|(p, q)| (p - q).abs() <= 1e-5 * (1.0 + q.abs()));
            assert!(close(&part.output, &whole.output[row * 3..(row + rows) * 3]), "outputs of rows {row}..");
            assert!(close(&dx, &dx_whole[row * 6..(row + rows) * 6]), "input gradients of rows {row}..");
            row += rows;
        }
        for (a, b) in g_whole.iter().zip(&g_parts) {
            for (p, q) in a.weights.iter().chain(&a.bias).zip(b.weights.iter().chain(&b.bias)) {
                assert!((p - q).abs() <= 1e-4 * (1.0 + q.abs()), "weight gradient {p} vs {q}");
            }
        }
    }

    #[test]
    fn gradients_match_finite_differences() {
        let cfg = MlpConfig {
            n_in: 4,
            hidden: 8,
            hidden_layers: 2,
            n_out: 3,
            hidden_activation: Activation::Softplus, // smooth, so differences are clean
            output_activation: Activation::Sigmoid,
            bias: true,
        };
        let mlp = cfg.init(1);
        let batch = 20;
        let x: Vec<f32> = (0..batch * 4).map(|i| 2.0 * scenes::rng::uniform(2, &[i as u64]) - 1.0).collect();
        let r: Vec<f32> = (0..batch * 3).map(|i| 2.0 * scenes::rng::uniform(3, &[i as u64]) - 1.0).collect();
        let loss = |m: &Mlp, x: &[f32]| -> f64 {
            let mut c = MlpCache::default();
            m.forward(x, &mut c);
            c.output.iter().zip(&r).map(|(a, b)| *a as f64 * *b as f64).sum()
        };
        let mut cache = MlpCache::default();
        mlp.forward(&x, &mut cache);
        let mut grads = mlp.zero_grad();
        let dout = r.clone();
        let mut dx = vec![0.0; x.len()];
        mlp.backward(&mut cache, &dout, &mut grads, Some(&mut dx));
        let h = 1e-2f32;
        for l in 0..mlp.layers.len() {
            for i in 0..mlp.layers[l].weights.len() {
                let (mut p, mut m) = (mlp.clone(), mlp.clone());
                p.layers[l].weights[i] += h;
                m.layers[l].weights[i] -= h;
                let fd = (loss(&p, &x) - loss(&m, &x)) / (2.0 * h as f64);
                let an = grads[l].weights[i] as f64;
                assert!((fd - an).abs() < 2e-3 + 1e-2 * an.abs(), "layer {l} W[{i}]: fd {fd} vs {an}");
            }
            for i in 0..mlp.layers[l].bias.len() {
                let (mut p, mut m) = (mlp.clone(), mlp.clone());
                p.layers[l].bias[i] += h;
                m.layers[l].bias[i] -= h;
                let fd = (loss(&p, &x) - loss(&m, &x)) / (2.0 * h as f64);
                let an = grads[l].bias[i] as f64;
                assert!((fd - an).abs() < 2e-3 + 1e-2 * an.abs(), "layer {l} b[{i}]: fd {fd} vs {an}");
            }
        }
        for i in 0..x.len() {
            let (mut xp, mut xm) = (x.clone(), x.clone());
            xp[i] += h;
            xm[i] -= h;
            let fd = (loss(&mlp, &xp) - loss(&mlp, &xm)) / (2.0 * h as f64);
            assert!((fd - dx[i] as f64).abs() < 2e-3 + 1e-2 * fd.abs(), "dx[{i}]: fd {fd} vs {}", dx[i]);
        }
    }
}
