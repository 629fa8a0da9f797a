//! Real spherical-harmonics encoding of unit directions, degree 4 (16 outputs), as instant-ngp
//! uses for the view direction; with the derivative for completeness (it has no parameters).
use rayon::prelude::*;

/// Outputs per direction.
pub const SH_OUTPUTS: usize = 16;

/// The 16 real SH basis functions (bands 0–3) at the unit direction `d` (any frame).
#[inline]
pub fn sh_basis(d: [f32; 3]) -> [f32; SH_OUTPUTS] {
    let [x, y, z] = d;
    let (x2, y2, z2) = (x * x, y * y, z * z);
    [
        0.282_094_8,
        -0.488_602_5 * y,
        0.488_602_5 * z,
        -0.488_602_5 * x,
        1.092_548_4 * x * y,
        -1.092_548_4 * y * z,
        0.946_174_7 * z2 - 0.315_391_57,
        -1.092_548_4 * x * z,
        0.546_274_2 * (x2 - y2),
        0.590_043_6 * y * (3.0 * x2 - y2),
        2.890_611_4 * x * y * z,
        0.457_045_8 * y * (5.0 * z2 - 1.0),
        0.373_176_33 * z * (5.0 * z2 - 3.0),
        0.457_045_8 * x * (5.0 * z2 - 1.0),
        1.445_305_7 * z * (x2 - y2),
        0.590_043_6 * x * (x2 - 3.0 * y2),
    ]
}

/// ∂(basis)/∂(x, y, z) at `d`: row k is the gradient of basis function k.
#[inline]
pub fn sh_basis_jacobian(d: [f32; 3]) -> [[f32; 3]; SH_OUTPUTS] {
    let [x, y, z] = d;
    let (x2, y2, z2) = (x * x, y * y, z * z);
    [
        [0.0, 0.0, 0.0],
        [0.0, -0.488_602_5, 0.0],
        [0.0, 0.0, 0.488_602_5],
        [-0.488_602_5, 0.0, 0.0],
        [1.092_548_4 * y, 1.092_548_4 * x, 0.0],
        [0.0, -1.092_548_4 * z, -1.092_548_4 * y],
        [0.0, 0.0, 2.0 * 0.946_174_7 * z],
        [-1.092_548_4 * z, 0.0, -1.092_548_4 * x],
        [2.0 * 0.546_274_2 * x, -2.0 * 0.546_274_2 * y, 0.0],
        [0.590_043_6 * 6.0 * x * y, 0.590_043_6 * (3.0 * x2 - 3.0 * y2), 0.0],
        [2.890_611_4 * y * z, 2.890_611_4 * x * z, 2.890_611_4 * x * y],
        [0.0, 0.457_045_8 * (5.0 * z2 - 1.0), 0.457_045_8 * 10.0 * y * z],
        [0.0, 0.0, 0.373_176_33 * (15.0 * z2 - 3.0)],
        [0.457_045_8 * (5.0 * z2 - 1.0), 0.0, 0.457_045_8 * 10.0 * x * z],
        [1.445_305_7 * 2.0 * x * z, -1.445_305_7 * 2.0 * y * z, 1.445_305_7 * (x2 - y2)],
        [0.590_043_6 * (3.0 * x2 - 3.0 * y2), -0.590_043_6 * 6.0 * x * y, 0.0],
    ]
}

/// Encodes unit directions into `out` (directions × 16, row-major).
pub fn sh_forward(dirs: &[[f32; 3]], out: &mut [f32]) {
    assert_eq!(out.len(), dirs.len() * SH_OUTPUTS, "sh_forward output size");
    out.par_chunks_mut(SH_OUTPUTS)
        .zip(dirs.par_iter())
        .with_min_len(1024)
        .for_each(|(row, d)| row.copy_from_slice(&sh_basis(*d)));
}

/// ∂L/∂direction from ∂L/∂encoding `dout` (directions × 16), written into `ddirs`.
pub fn sh_backward(dirs: &[[f32; 3]], dout: &[f32], ddirs: &mut [[f32; 3]]) {
    assert!(dout.len() == dirs.len() * SH_OUTPUTS && ddirs.len() == dirs.len(), "sh_backward sizes");
    for ((d, g), row) in dirs.iter().zip(ddirs.iter_mut()).zip(dout.chunks(SH_OUTPUTS)) {
        let j = sh_basis_jacobian(*d);
        *g = [0.0; 3];
        for k in 0..SH_OUTPUTS {
            for a in 0..3 {
                g[a] += row[k] * j[k][a];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir(k: u64) -> [f32; 3] {
        let v = glam::Vec3::from_array(std::array::from_fn(|d| 2.0 * scenes::rng::uniform(1, &[k, d as u64]) - 1.0)).normalize();
        v.to_array()
    }

    #[test]
    fn basis_is_orthonormal_on_the_sphere() {
        // Monte-Carlo over a Fibonacci sphere: ∫ Y_i Y_j dω = δ_ij.
        let n = 20_000;
        let mut gram = [[0.0f64; SH_OUTPUTS]; SH_OUTPUTS];
        for k in 0..n {
            let z = 1.0 - 2.0 * (k as f64 + 0.5) / n as f64;
            let phi = k as f64 * std::f64::consts::PI * (3.0 - 5f64.sqrt());
            let r = (1.0 - z * z).sqrt();
            let y = sh_basis([(r * phi.cos()) as f32, (r * phi.sin()) as f32, z as f32]);
            for i in 0..SH_OUTPUTS {
                for j in 0..SH_OUTPUTS {
                    gram[i][j] += y[i] as f64 * y[j] as f64 * 4.0 * std::f64::consts::PI / n as f64;
                }
            }
        }
        for (i, row) in gram.iter().enumerate() {
            for (j, v) in row.iter().enumerate() {
                let want = if i == j { 1.0 } else { 0.0 };
                assert!((v - want).abs() < 1e-2, "<Y{i}, Y{j}> = {v}");
            }
        }
    }

    #[test]
    fn direction_gradients_match_finite_differences() {
        let dirs: Vec<[f32; 3]> = (0..30).map(dir).collect();
        let r: Vec<f32> = (0..dirs.len() * SH_OUTPUTS).map(|i| 2.0 * scenes::rng::uniform(2, &[i as u64]) - 1.0).collect();
        let loss = |ds: &[[f32; 3]]| -> f64 {
            let mut out = vec![0.0; ds.len() * SH_OUTPUTS];
            sh_forward(ds, &mut out);
            out.iter().zip(&r).map(|(a, b)| *a as f64 * *b as f64).sum()
        };
        let mut g = vec![[0.0; 3]; dirs.len()];
        sh_backward(&dirs, &r, &mut g);
        let h = 1e-3f32;
        for i in 0..dirs.len() {
            for a in 0..3 {
                let (mut p, mut m) = (dirs.clone(), dirs.clone());
                p[i][a] += h;
                m[i][a] -= h;
                let fd = (loss(&p) - loss(&m)) / (2.0 * h as f64);
                assert!((fd - g[i][a] as f64).abs() < 5e-3 * (1.0 + fd.abs()), "dir {i} axis {a}: fd {fd} vs {}", g[i][a]);
            }
        }
    }
}
