//! Adam (Kingma & Ba) with instant-ngp's settings and an exponential step decay of the learning
//! rate.
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Adam hyper-parameters. Defaults are instant-ngp's NeRF settings: lr 1e-2, β₁ 0.9, β₂ 0.99,
/// ε 1e-15; the learning rate is multiplied by `decay_factor` every `decay_interval` steps after
/// `decay_start` (instant-ngp: ×0.33 every 10 000 steps after 20 000; scaled here to the shorter
/// CPU runs: ×0.33 every 2 000 steps after 4 000).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AdamConfig {
    /// Base learning rate.
    pub lr: f32,
    /// First-moment decay β₁.
    pub beta1: f32,
    /// Second-moment decay β₂.
    pub beta2: f32,
    /// ε added to the root of the second moment.
    pub epsilon: f32,
    /// Step after which the learning rate starts to decay.
    pub decay_start: u64,
    /// Steps between two decays.
    pub decay_interval: u64,
    /// Factor applied at each decay.
    pub decay_factor: f32,
}

impl Default for AdamConfig {
    fn default() -> Self {
        AdamConfig {
            lr: 1e-2,
            beta1: 0.9,
            beta2: 0.99,
            epsilon: 1e-15,
            decay_start: 4000,
            decay_interval: 2000,
            decay_factor: 0.33,
        }
    }
}

impl AdamConfig {
    /// Checks the ranges Adam stays finite in: `lr` finite and > 0, 0 ≤ `beta1` < 1 (at 1 the
    /// bias correction divides by zero), 0 ≤ `beta2` < 1, `epsilon` finite and > 0, `decay_factor`
    /// in (0, 1]. Names the first bad field (prefixed with `what`, e.g. `config.adam`) and its value.
    pub fn validate(&self, what: &str) -> crate::error::Result<()> {
        let bad = |field: &str, value: f32, reason: &str| {
            Err(crate::error::PipelineError::invalid(format!("{what}.{field}"), format!("{value}: {reason}")))
        };
        if !(self.lr.is_finite() && self.lr > 0.0) {
            return bad("lr", self.lr, "must be finite and positive");
        }
        if !(0.0..1.0).contains(&self.beta1) {
            return bad("beta1", self.beta1, "must be in [0, 1)");
        }
        if !(0.0..1.0).contains(&self.beta2) {
            return bad("beta2", self.beta2, "must be in [0, 1)");
        }
        if !(self.epsilon.is_finite() && self.epsilon > 0.0) {
            return bad("epsilon", self.epsilon, "must be finite and positive");
        }
        if !(self.decay_factor > 0.0 && self.decay_factor <= 1.0) {
            return bad("decay_factor", self.decay_factor, "must be in (0, 1]");
        }
        Ok(())
    }

    /// Learning rate at (1-based) step `t` under the decay schedule.
    pub fn lr_at(&self, t: u64) -> f32 {
        if t <= self.decay_start || self.decay_interval == 0 {
            return self.lr;
        }
        self.lr * self.decay_factor.powi(((t - self.decay_start) / self.decay_interval) as i32 + 1)
    }
}

/// Adam's moment estimates for one parameter tensor.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct AdamState {
    /// First moments.
    pub m: Vec<f32>,
    /// Second moments.
    pub v: Vec<f32>,
}

impl AdamState {
    /// Zero moments for `n` parameters.
    pub fn new(n: usize) -> Self {
        AdamState { m: vec![0.0; n], v: vec![0.0; n] }
    }
}

impl AdamConfig {
    /// One Adam update at (1-based) step `t` of `params` from `grads`, with L2 regularisation
    /// `l2` (added to the gradient as `l2·θ`). With `sparse`, entries whose gradient is exactly
    /// zero are left alone, moments included (for hash tables, where a step touches few entries).
    /// The gradient is consumed: `grads` is left at zero, ready for the next step's accumulation
    /// (the sweep is over the same memory, so this costs nothing beside a separate clear).
    pub fn update(&self, t: u64, params: &mut [f32], grads: &mut [f32], state: &mut AdamState, l2: f32, sparse: bool) {
        assert!(params.len() == grads.len() && state.m.len() == params.len() && state.v.len() == params.len(), "Adam sizes");
        let t = t.max(1);
        let lr = self.lr_at(t);
        let c1 = 1.0 - self.beta1.powi(t.min(i32::MAX as u64) as i32);
        let c2 = 1.0 - self.beta2.powi(t.min(i32::MAX as u64) as i32);
        let k = AdamStep { b1: self.beta1, b2: self.beta2, eps: self.epsilon, step: lr * c2.sqrt() / c1, l2, sparse };
        const CH: usize = 16_384;
        params
            .par_chunks_mut(CH)
            .zip(grads.par_chunks_mut(CH))
            .zip(state.m.par_chunks_mut(CH).zip(state.v.par_chunks_mut(CH)))
            .for_each(|((p, g), (m, v))| adam_chunk(&k, p, g, m, v));
    }
}

/// The constants of one Adam step (`step`: the bias-corrected learning rate).
struct AdamStep {
    b1: f32,
    b2: f32,
    eps: f32,
    step: f32,
    l2: f32,
    sparse: bool,
}

cpu_dispatched! {
    /// Adam on one chunk of parameters; zeroes the chunk's gradient. Dispatched (its square roots
    /// and divisions dominate, and vectorise).
    fn adam_chunk(k: &AdamStep, p: &mut [f32], g: &mut [f32], m: &mut [f32], v: &mut [f32]) {
        let n = p.len();
        let (g, m, v) = (&mut g[..n], &mut m[..n], &mut v[..n]);
        // Branch-free (the skip is a select), so the loop vectorises.
        for i in 0..n {
            let gi = g[i] + k.l2 * p[i];
            let mi = k.b1 * m[i] + (1.0 - k.b1) * gi;
            let vi = k.b2 * v[i] + (1.0 - k.b2) * gi * gi;
            let pi = p[i] - k.step * mi / (vi.sqrt() + k.eps);
            let skip = k.sparse && g[i] == 0.0;
            m[i] = if skip { m[i] } else { mi };
            v[i] = if skip { v[i] } else { vi };
            p[i] = if skip { p[i] } else { pi };
            g[i] = 0.0;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn first_step_moves_each_parameter_by_the_learning_rate() {
        // With bias correction, step 1 is lr·g/|g| for every non-zero gradient.
        let cfg = AdamConfig::default();
        let mut p = vec![1.0, 2.0, 3.0];
        let mut s = AdamState::new(3);
        let mut g = [0.5, -4.0, 0.0];
        cfg.update(1, &mut p, &mut g, &mut s, 0.0, true);
        assert_eq!(g, [0.0; 3], "the gradient is consumed");
        assert!((p[0] - (1.0 - 1e-2)).abs() < 1e-6 && (p[1] - (2.0 + 1e-2)).abs() < 1e-6);
        assert_eq!(p[2], 3.0);
        assert_eq!(s.m[2], 0.0);
    }

    #[test]
    fn minimises_a_quadratic() {
        let cfg = AdamConfig { lr: 0.05, decay_start: 500, decay_interval: 250, decay_factor: 0.5, ..Default::default() };
        let target = [3.0f32, -1.0, 0.5];
        let mut p = vec![0.0f32; 3];
        let mut s = AdamState::new(3);
        for t in 1..=2000 {
            let mut g: Vec<f32> = p.iter().zip(&target).map(|(a, b)| 2.0 * (a - b)).collect();
            cfg.update(t, &mut p, &mut g, &mut s, 0.0, false);
        }
        for (a, b) in p.iter().zip(&target) {
            assert!((a - b).abs() < 1e-2, "{a} vs {b}");
        }
    }

    #[test]
    fn out_of_range_settings_are_refused_naming_field_and_value() {
        assert!(AdamConfig::default().validate("adam").is_ok());
        let err = |c: AdamConfig| c.validate("config.adam").unwrap_err().to_string();
        let e = err(AdamConfig { beta1: 1.0, ..Default::default() });
        assert!(e.contains("config.adam.beta1") && e.contains("1:"), "{e}");
        assert!(err(AdamConfig { beta2: 1.0, ..Default::default() }).contains("config.adam.beta2"));
        assert!(err(AdamConfig { beta2: -0.1, ..Default::default() }).contains("config.adam.beta2"));
        assert!(err(AdamConfig { lr: 0.0, ..Default::default() }).contains("config.adam.lr"));
        assert!(err(AdamConfig { lr: f32::NAN, ..Default::default() }).contains("config.adam.lr"));
        assert!(err(AdamConfig { lr: f32::INFINITY, ..Default::default() }).contains("config.adam.lr"));
        assert!(err(AdamConfig { epsilon: 0.0, ..Default::default() }).contains("config.adam.epsilon"));
        assert!(err(AdamConfig { decay_factor: 0.0, ..Default::default() }).contains("config.adam.decay_factor"));
        // What β₁ = 1 does unchecked: the bias correction 1 − β₁ᵗ is 0 and the step is NaN.
        let mut p = vec![1.0f32];
        AdamConfig { beta1: 1.0, ..Default::default() }.update(1, &mut p, &mut [0.5], &mut AdamState::new(1), 0.0, false);
        assert!(p[0].is_nan());
    }

    #[test]
    fn schedule_decays_in_steps() {
        let cfg = AdamConfig::default();
        assert_eq!(cfg.lr_at(4000), 1e-2);
        assert!((cfg.lr_at(4001) - 3.3e-3).abs() < 1e-7);
        assert!((cfg.lr_at(6001) - 1e-2 * 0.33 * 0.33).abs() < 1e-7);
    }
}
