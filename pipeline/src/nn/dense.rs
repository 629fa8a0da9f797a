//! Fully connected layers on row-major batches, with the products done by `matrixmultiply`'s
//! SGEMM and the batch split across rayon workers in fixed-size chunks (so results do not depend
//! on the thread count).
use rayon::prelude::*;

/// Rows of a batch handled by one rayon task. Fixed, so that the summation order of weight
/// gradients (chunk partials added in chunk order) is the same for every thread count.
pub const BATCH_CHUNK: usize = 1024;

/// C (m×n) ← α·A (m×k)·B (k×n) + β·C, all row-major unless the strides say otherwise.
/// `a_t`/`b_t` read A/B transposed from row-major storage of the transposed matrix.
#[allow(clippy::too_many_arguments)]
fn gemm(m: usize, k: usize, n: usize, a: &[f32], a_t: bool, b: &[f32], b_t: bool, beta: f32, c: &mut [f32]) {
    if m == 0 || n == 0 {
        return;
    }
    assert!(a.len() >= m * k && b.len() >= k * n && c.len() >= m * n, "gemm operand sizes");
    let (rsa, csa) = if a_t { (1, m as isize) } else { (k as isize, 1) };
    let (rsb, csb) = if b_t { (1, k as isize) } else { (n as isize, 1) };
    // SAFETY: the asserts above guarantee every element addressed by the strides lies inside the
    // slices; C's strides (n, 1) never alias.
    unsafe {
        matrixmultiply::sgemm(m, k, n, 1.0, a.as_ptr(), rsa, csa, b.as_ptr(), rsb, csb, beta, c.as_mut_ptr(), n as isize, 1);
    }
}

/// A dense layer `y = W·x + b` on a batch of row vectors (`x`: batch × `n_in`, `y`: batch × `n_out`).
#[derive(Debug, Clone, PartialEq)]
pub struct Dense {
    /// Inputs per row.
    pub n_in: usize,
    /// Outputs per row.
    pub n_out: usize,
    /// Weights, `n_out × n_in` row-major (`W[o][i]` at `o * n_in + i`).
    pub weights: Vec<f32>,
    /// Biases (`n_out`), or empty for a layer without bias (as in instant-ngp's fused MLPs).
    pub bias: Vec<f32>,
}

/// Gradients of a [`Dense`] layer's parameters, laid out like the layer.
#[derive(Debug, Clone, PartialEq)]
pub struct DenseGrad {
    /// ∂L/∂W, `n_out × n_in` row-major.
    pub weights: Vec<f32>,
    /// ∂L/∂b (`n_out`), or empty.
    pub bias: Vec<f32>,
}

impl Dense {
    /// A layer with uniform Glorot ("Xavier") weights drawn from `seed` and zero biases.
    pub fn new(n_in: usize, n_out: usize, with_bias: bool, seed: u64) -> Self {
        let limit = (6.0 / (n_in + n_out) as f32).sqrt();
        let weights = (0..n_in * n_out).map(|i| limit * (2.0 * scenes::rng::uniform(seed, &[i as u64]) - 1.0)).collect();
        Dense { n_in, n_out, weights, bias: if with_bias { vec![0.0; n_out] } else { Vec::new() } }
    }

    /// Number of trainable parameters.
    pub fn n_params(&self) -> usize {
        self.weights.len() + self.bias.len()
    }

    /// Zeroed gradient buffers for this layer.
    pub fn zero_grad(&self) -> DenseGrad {
        DenseGrad { weights: vec![0.0; self.weights.len()], bias: vec![0.0; self.bias.len()] }
    }

    /// Forward pass: `y[b] = W·x[b] + bias` for each of `x.len() / n_in` rows.
    pub fn forward(&self, x: &[f32], y: &mut [f32]) {
        let batch = x.len() / self.n_in;
        assert_eq!(y.len(), batch * self.n_out, "Dense::forward output size");
        y.par_chunks_mut(BATCH_CHUNK * self.n_out).zip(x.par_chunks(BATCH_CHUNK * self.n_in)).for_each(|(yc, xc)| {
            let rows = xc.len() / self.n_in;
            gemm(rows, self.n_in, self.n_out, xc, false, &self.weights, true, 0.0, yc);
            if !self.bias.is_empty() {
                for row in yc.chunks_mut(self.n_out) {
                    row.iter_mut().zip(&self.bias).for_each(|(v, b)| *v += b);
                }
            }
        });
    }

    /// Backward pass for input rows `x` and output gradients `dy`: adds ∂L/∂W and ∂L/∂b into
    /// `grad` and, when `dx` is given, writes ∂L/∂x into it (overwriting).
    pub fn backward(&self, x: &[f32], dy: &[f32], dx: Option<&mut [f32]>, grad: &mut DenseGrad) {
        let batch = x.len() / self.n_in;
        assert_eq!(dy.len(), batch * self.n_out, "Dense::backward gradient size");
        if let Some(dx) = dx {
            assert_eq!(dx.len(), x.len(), "Dense::backward input-gradient size");
            dx.par_chunks_mut(BATCH_CHUNK * self.n_in).zip(dy.par_chunks(BATCH_CHUNK * self.n_out)).for_each(|(dxc, dyc)| {
                let rows = dyc.len() / self.n_out;
                gemm(rows, self.n_out, self.n_in, dyc, false, &self.weights, false, 0.0, dxc);
            });
        }
        let with_bias = !self.bias.is_empty();
        let partials: Vec<(Vec<f32>, Vec<f32>)> = x
            .par_chunks(BATCH_CHUNK * self.n_in)
            .zip(dy.par_chunks(BATCH_CHUNK * self.n_out))
            .map(|(xc, dyc)| {
                let rows = xc.len() / self.n_in;
                let mut gw = vec![0.0f32; self.n_out * self.n_in];
                gemm(self.n_out, rows, self.n_in, dyc, true, xc, false, 0.0, &mut gw);
                let mut gb = vec![0.0f32; if with_bias { self.n_out } else { 0 }];
                if with_bias {
                    for row in dyc.chunks(self.n_out) {
                        gb.iter_mut().zip(row).for_each(|(g, d)| *g += d);
                    }
                }
                (gw, gb)
            })
            .collect();
        for (gw, gb) in partials {
            grad.weights.iter_mut().zip(&gw).for_each(|(g, p)| *g += p);
            grad.bias.iter_mut().zip(&gb).for_each(|(g, p)| *g += p);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn loss(layer: &Dense, x: &[f32], r: &[f32]) -> f64 {
        let mut y = vec![0.0; r.len()];
        layer.forward(x, &mut y);
        y.iter().zip(r).map(|(a, b)| (*a as f64) * (*b as f64)).sum()
    }

    #[test]
    fn forward_matches_a_hand_product() {
        let layer = Dense { n_in: 2, n_out: 3, weights: vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0], bias: vec![0.5, 0.0, -1.0] };
        let mut y = vec![0.0; 6];
        layer.forward(&[1.0, -1.0, 2.0, 0.5], &mut y);
        assert_eq!(y, vec![-0.5, -1.0, -2.0, 3.5, 8.0, 12.0]);
    }

    #[test]
    fn gradients_match_finite_differences() {
        // Batch larger than one chunk so the chunked reduction is exercised.
        let (n_in, n_out, batch) = (5, 4, BATCH_CHUNK + 37);
        let mut layer = Dense::new(n_in, n_out, true, 3);
        layer.bias.iter_mut().enumerate().for_each(|(i, b)| *b = 0.1 * i as f32);
        let x: Vec<f32> = (0..batch * n_in).map(|i| 2.0 * scenes::rng::uniform(9, &[i as u64]) - 1.0).collect();
        let r: Vec<f32> = (0..batch * n_out).map(|i| 2.0 * scenes::rng::uniform(10, &[i as u64]) - 1.0).collect();
        let mut grad = layer.zero_grad();
        let mut dx = vec![0.0; x.len()];
        layer.backward(&x, &r, Some(&mut dx), &mut grad);
        let h = 1e-2f32; // the loss is linear in every parameter, so the central difference is exact up to rounding
        for i in 0..layer.weights.len() {
            let mut p = layer.clone();
            p.weights[i] += h;
            let mut m = layer.clone();
            m.weights[i] -= h;
            let fd = (loss(&p, &x, &r) - loss(&m, &x, &r)) / (2.0 * h as f64);
            assert!((fd - grad.weights[i] as f64).abs() < 1e-2 * (1.0 + fd.abs()), "dW[{i}]: fd {fd} vs {}", grad.weights[i]);
        }
        for i in 0..n_out {
            let mut p = layer.clone();
            p.bias[i] += h;
            let mut m = layer.clone();
            m.bias[i] -= h;
            let fd = (loss(&p, &x, &r) - loss(&m, &x, &r)) / (2.0 * h as f64);
            assert!((fd - grad.bias[i] as f64).abs() < 1e-2 * (1.0 + fd.abs()), "db[{i}]: fd {fd} vs {}", grad.bias[i]);
        }
        for i in (0..x.len()).step_by(97) {
            let mut xp = x.clone();
            xp[i] += h;
            let mut xm = x.clone();
            xm[i] -= h;
            let fd = (loss(&layer, &xp, &r) - loss(&layer, &xm, &r)) / (2.0 * h as f64);
            assert!((fd - dx[i] as f64).abs() < 1e-3 * (1.0 + fd.abs()), "dx[{i}]: fd {fd} vs {}", dx[i]);
        }
    }
}
