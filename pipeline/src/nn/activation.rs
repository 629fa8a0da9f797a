//! Element-wise activations and their derivatives.
use serde::{Deserialize, Serialize};

/// Clamp of the exponent in [`Activation::TruncExp`]'s backward pass (instant-ngp's value).
pub const TRUNC_EXP_CLAMP: f32 = 15.0;

/// An element-wise activation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[non_exhaustive]
pub enum Activation {
    /// Identity.
    None,
    /// max(0, x).
    Relu,
    /// 1 / (1 + e^−x).
    Sigmoid,
    /// Truncated exponential of instant-ngp: e^x forward, e^clamp(x, −15, 15) as derivative, so a
    /// large pre-activation cannot blow the gradient up.
    TruncExp,
    /// ln(1 + e^x).
    Softplus,
}

impl Activation {
    /// f(x).
    #[inline]
    pub fn value(self, x: f32) -> f32 {
        match self {
            Activation::None => x,
            Activation::Relu => x.max(0.0),
            Activation::Sigmoid => 1.0 / (1.0 + (-x).exp()),
            Activation::TruncExp => x.exp(),
            Activation::Softplus => {
                if x > 20.0 {
                    x
                } else {
                    x.exp().ln_1p()
                }
            }
        }
    }

    /// f'(x), given the pre-activation `x` and the output `y = f(x)`.
    #[inline]
    pub fn derivative(self, x: f32, y: f32) -> f32 {
        match self {
            Activation::None => 1.0,
            Activation::Relu => {
                if x > 0.0 {
                    1.0
                } else {
                    0.0
                }
            }
            Activation::Sigmoid => y * (1.0 - y),
            Activation::TruncExp => x.clamp(-TRUNC_EXP_CLAMP, TRUNC_EXP_CLAMP).exp(),
            Activation::Softplus => 1.0 / (1.0 + (-x).exp()),
        }
    }

    /// Writes `y[i] = f(x[i])` (sequential: the MLP calls it per chunk of rows).
    pub fn forward(self, x: &[f32], y: &mut [f32]) {
        assert_eq!(x.len(), y.len(), "Activation::forward sizes");
        forward_kernel(self, x, y);
    }

    /// Turns `dy` (∂L/∂y) into ∂L/∂x in place, from the pre-activations `x` and outputs `y`.
    pub fn backward(self, x: &[f32], y: &[f32], dy: &mut [f32]) {
        assert!(x.len() == dy.len() && y.len() == dy.len(), "Activation::backward sizes");
        backward_kernel(self, x, y, dy);
    }
}

// The kernels run one loop per variant (not a `match` per element) so that each loop vectorises;
// they are CPU-dispatched (the exponential is the C library's call in every version).

cpu_dispatched! {
    fn forward_kernel(act: Activation, x: &[f32], y: &mut [f32]) {
        match act {
            Activation::None => y.copy_from_slice(x),
            Activation::Relu => y.iter_mut().zip(x).for_each(|(y, &x)| *y = x.max(0.0)),
            _ => y.iter_mut().zip(x).for_each(|(y, &x)| *y = act.value(x)),
        }
    }
}

cpu_dispatched! {
    fn backward_kernel(act: Activation, x: &[f32], y: &[f32], dy: &mut [f32]) {
        match act {
            Activation::None => {}
            Activation::Relu => dy.iter_mut().zip(x).for_each(|(d, &x)| *d = if x > 0.0 { *d } else { 0.0 }),
            Activation::Sigmoid => dy.iter_mut().zip(y).for_each(|(d, &y)| *d *= y * (1.0 - y)),
            _ => {
                for ((d, &x), &y) in dy.iter_mut().zip(x).zip(y) {
                    *d *= act.derivative(x, y);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn derivatives_match_finite_differences() {
        for act in [Activation::None, Activation::Relu, Activation::Sigmoid, Activation::TruncExp, Activation::Softplus] {
            for i in 0..200 {
                let x = -4.0 + 8.0 * scenes::rng::uniform(5, &[i]) as f64;
                if act == Activation::Relu && x.abs() < 1e-2 {
                    continue; // the kink
                }
                let h = 1e-3;
                let f = |x: f64| act.value(x as f32) as f64;
                let fd = (f(x + h) - f(x - h)) / (2.0 * h);
                let an = act.derivative(x as f32, act.value(x as f32)) as f64;
                assert!((fd - an).abs() < 2e-3 * (1.0 + an.abs()), "{act:?} at {x}: fd {fd} vs {an}");
            }
        }
    }
    #[test]
    fn trunc_exp_gradient_is_clamped() {
        let x = 40.0;
        assert_eq!(Activation::TruncExp.derivative(x, x.exp()), TRUNC_EXP_CLAMP.exp());
    }
}
