//! Multiresolution hash encoding (Müller et al. 2022, "instant-ngp"): L levels of grids whose
//! resolutions grow geometrically from N_min to N_max; each level stores F features per vertex in
//! a table of at most T entries (dense indexing where the level's grid fits, spatial hash
//! otherwise); a point's encoding is the trilinear interpolation of the 8 corner features of its
//! cell on every level, concatenated (level-major: output `l·F + f`).
//!
//! Inputs are points in the unit cube [0, 1]³ (callers normalise their bound); values outside are
//! clamped onto the cube.
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Hash encoding hyper-parameters.
///
/// Defaults, sized for a 2-core CPU, next to instant-ngp's (NeRF config `base.json`):
///
/// | field | here | instant-ngp |
/// |---|---|---|
/// | `levels` (L) | 16 | 16 |
/// | `log2_table_size` (log₂ T) | 15 | 19 |
/// | `features` (F) | 2 | 2 |
/// | `n_min` (N_min) | 16 | 16 |
/// | `n_max` (N_max) | 1024 | 2048 · aabb_scale |
///
/// T = 2¹⁵ keeps the tables at 0.93 M parameters (3.7 MB, with Adam's moments 11 MB): Adam
/// sweeps (and clears the gradient of) the whole table every step, and at 2¹⁷ (3.3 M) that sweep
/// and the cache misses of the lookups cost more than the finer levels gained in a run of a few
/// minutes on 2 cores.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HashEncodingConfig {
    /// Number of levels L.
    pub levels: usize,
    /// log₂ of the maximum number of entries per level, T.
    pub log2_table_size: u32,
    /// Features per entry F.
    pub features: usize,
    /// Coarsest resolution N_min (cells per unit length).
    pub n_min: u32,
    /// Finest resolution N_max (cells per unit length).
    pub n_max: u32,
}

impl Default for HashEncodingConfig {
    fn default() -> Self {
        HashEncodingConfig { levels: 16, log2_table_size: 15, features: 2, n_min: 16, n_max: 1024 }
    }
}

impl HashEncodingConfig {
    /// The encoding with table entries drawn uniformly from [−1e-4, 1e-4] (instant-ngp's init).
    pub fn init(&self, seed: u64) -> HashEncoding {
        let l = self.levels.max(1);
        let growth = if l > 1 {
            ((self.n_max.max(self.n_min) as f64).ln() - (self.n_min.max(1) as f64).ln()) / (l - 1) as f64
        } else {
            0.0
        };
        let mut resolutions = Vec::with_capacity(l);
        let mut level_sizes = Vec::with_capacity(l);
        let mut dense = Vec::with_capacity(l);
        let mut offsets = Vec::with_capacity(l + 1);
        let t = 1usize << self.log2_table_size;
        let mut offset = 0usize;
        for level in 0..l {
            let res = ((self.n_min.max(1) as f64 * (growth * level as f64).exp()) + 1e-6).floor().max(1.0) as u32;
            let vertices = (res as usize + 1).pow(3);
            resolutions.push(res);
            dense.push(vertices <= t);
            level_sizes.push(vertices.min(t));
            offsets.push(offset);
            offset += vertices.min(t);
        }
        offsets.push(offset);
        let params = (0..offset * self.features).map(|i| 1e-4 * (2.0 * scenes::rng::uniform(seed, &[i as u64]) - 1.0)).collect();
        HashEncoding { config: self.clone(), resolutions, level_sizes, dense, offsets, params }
    }
}

/// A multiresolution hash encoding with its tables.
#[derive(Debug, Clone, PartialEq)]
pub struct HashEncoding {
    /// Its hyper-parameters.
    pub config: HashEncodingConfig,
    /// Grid resolution (cells per unit length) of each level.
    pub resolutions: Vec<u32>,
    /// Entries in each level's table.
    pub level_sizes: Vec<usize>,
    /// Whether a level is indexed densely (its grid fits in T entries) rather than hashed.
    pub dense: Vec<bool>,
    /// First entry of each level in `params` (in entries, ×F for floats); one more at the end.
    pub offsets: Vec<usize>,
    /// All tables, entry-major: entry `e`'s features at `e·F .. e·F + F`.
    pub params: Vec<f32>,
}

/// Feature counts per entry the encoding supports (as tiny-cuda-nn's grid encoding).
pub const SUPPORTED_FEATURES: [usize; 4] = [1, 2, 4, 8];

/// Points whose corners are computed together, lane by lane, so that the index and weight
/// arithmetic vectorises (one SIMD lane per point; 16 = one AVX-512 register of f32).
const LANES: usize = 16;

/// The 8 corners of the cells of up to [`LANES`] points on one level, lane by lane: table
/// entries (relative to the level) in `idx[corner][lane]` and trilinear weights in
/// `w[corner][lane]`. Lanes past `points.len()` hold the corners of the origin.
#[inline(always)]
fn block_corners(level: &Level, points: &[[f32; 3]], idx: &mut [[u32; LANES]; 8], w: &mut [[f32; LANES]; 8]) {
    let res = level.res;
    let n1 = res + 1;
    // Per axis and lane: the two vertex coordinates' contributions to the index, and their weights.
    let mut part = [[[0u32; LANES]; 2]; 3];
    let mut wt = [[[0f32; LANES]; 2]; 3];
    for d in 0..3 {
        let (stride, prime) = ([1, n1, n1 * n1][d], [1u32, 2_654_435_761, 805_459_861][d]);
        let mut coord = [0f32; LANES];
        for (k, p) in points.iter().enumerate() {
            coord[k] = p[d];
        }
        for k in 0..LANES {
            let pos = coord[k].clamp(0.0, 1.0) * res as f32;
            // pos ≥ 0, so truncation is the floor (and avoids a libm call on baseline x86-64).
            let i = (pos as u32).min(res - 1);
            let frac = pos - i as f32;
            wt[d][0][k] = 1.0 - frac;
            wt[d][1][k] = frac;
            if level.dense {
                part[d][0][k] = i * stride;
                part[d][1][k] = (i + 1) * stride;
            } else {
                part[d][0][k] = i.wrapping_mul(prime);
                part[d][1][k] = (i + 1).wrapping_mul(prime);
            }
        }
    }
    // Table sizes are powers of two (hashed levels) or at most 2²⁶ entries (dense ones).
    let mask = (level.size as u32).wrapping_sub(1);
    for c in 0..8 {
        let (x, y, z) = (c & 1, c >> 1 & 1, c >> 2);
        for k in 0..LANES {
            idx[c][k] = if level.dense {
                part[0][x][k] + part[1][y][k] + part[2][z][k]
            } else {
                (part[0][x][k] ^ part[1][y][k] ^ part[2][z][k]) & mask
            };
            w[c][k] = wt[0][x][k] * wt[1][y][k] * wt[2][z][k];
        }
    }
}

/// Most points encoded together by one rayon task, level by level: a task looks one level up
/// for all its points before the next, so the level's table (≤ 2¹⁵ entries × F floats: 256 KB
/// at F = 2) is read into the core's cache once per task. 8192 points × 16 levels × 2 features
/// fill 1 MB of output rows, half this machine's L2.
const MAX_POINT_CHUNK: usize = 8192;

impl HashEncoding {
    /// Level `l`'s lookup parameters for F features per entry.
    fn level<const F: usize>(&self, l: usize) -> Level {
        Level { res: self.resolutions[l], dense: self.dense[l], size: self.level_sizes[l], column: l * F }
    }

    /// Output width L·F.
    pub fn n_outputs(&self) -> usize {
        self.resolutions.len() * self.config.features
    }

    /// Encodes `points` (unit-cube coordinates) into `out` (points × L·F, row-major).
    pub fn forward(&self, points: &[[f32; 3]], out: &mut [f32]) {
        assert_eq!(out.len(), points.len() * self.n_outputs(), "HashEncoding::forward output size");
        match self.config.features {
            1 => self.forward_f::<1>(points, out),
            2 => self.forward_f::<2>(points, out),
            4 => self.forward_f::<4>(points, out),
            8 => self.forward_f::<8>(points, out),
            f => panic!("HashEncoding: {f} features per entry (supported: {SUPPORTED_FEATURES:?})"),
        }
    }

    fn forward_f<const F: usize>(&self, points: &[[f32; 3]], out: &mut [f32]) {
        let width = self.n_outputs();
        // As few tasks as there are threads, within [256, MAX_POINT_CHUNK] points each (each
        // point's encoding is independent of the split).
        let chunk = points.len().div_ceil(rayon::current_num_threads()).clamp(256, MAX_POINT_CHUNK);
        out.par_chunks_mut(chunk * width).zip(points.par_chunks(chunk)).for_each(|(oc, pc)| {
            for l in 0..self.resolutions.len() {
                encode_level::<F>(&self.level::<F>(l), &self.params[self.offsets[l] * F..self.offsets[l + 1] * F], pc, oc, width);
            }
        });
    }

    /// Backward pass into the tables: adds ∂L/∂params to `grad` (same layout as `params`) given
    /// ∂L/∂out `dout` (points × L·F). Levels run in parallel, each summing its points in order, so
    /// the result does not depend on the thread count.
    pub fn backward(&self, points: &[[f32; 3]], dout: &[f32], grad: &mut [f32]) {
        assert_eq!(dout.len(), points.len() * self.n_outputs(), "HashEncoding::backward gradient size");
        assert_eq!(grad.len(), self.params.len(), "HashEncoding::backward table-gradient size");
        match self.config.features {
            1 => self.backward_f::<1>(points, dout, grad),
            2 => self.backward_f::<2>(points, dout, grad),
            4 => self.backward_f::<4>(points, dout, grad),
            8 => self.backward_f::<8>(points, dout, grad),
            f => panic!("HashEncoding: {f} features per entry (supported: {SUPPORTED_FEATURES:?})"),
        }
    }

    fn backward_f<const F: usize>(&self, points: &[[f32; 3]], dout: &[f32], grad: &mut [f32]) {
        let width = self.n_outputs();
        let mut levels: Vec<(usize, &mut [f32])> = Vec::with_capacity(self.resolutions.len());
        let mut rest = grad;
        for l in 0..self.resolutions.len() {
            let (head, tail) = rest.split_at_mut(self.level_sizes[l] * F);
            levels.push((l, head));
            rest = tail;
        }
        levels.into_par_iter().for_each(|(l, g)| {
            backward_level::<F>(&self.level::<F>(l), g, points, dout, width);
        });
    }
}

/// One level's lookup parameters: resolution, dense or hashed, table entries, and its first
/// column in the encoded rows.
struct Level {
    res: u32,
    dense: bool,
    size: usize,
    column: usize,
}

// The two kernels below are CPU-dispatched: the index and weight arithmetic vectorises.

cpu_dispatched! {
    /// Encodes `points` on one level into columns `column .. column + F` of `rows` (`width` wide).
    fn encode_level<const F: usize>(level: &Level, table: &[f32], points: &[[f32; 3]], rows: &mut [f32], width: usize) {
        assert_eq!(table.len(), level.size * F, "encode_level: table size");
        let (mut idx, mut w) = ([[0u32; LANES]; 8], [[0f32; LANES]; 8]);
        for (block, block_rows) in points.chunks(LANES).zip(rows.chunks_mut(LANES * width)) {
            block_corners(level, block, &mut idx, &mut w);
            let mut acc = [[0.0f32; LANES]; F];
            for c in 0..8 {
                for f in 0..F {
                    for k in 0..LANES {
                        let e = idx[c][k] as usize * F + f;
                        debug_assert!(e < table.len());
                        // SAFETY: `block_corners` returns entries below `level.size` (masked by
                        // size − 1 on hashed levels, whose size is a power of two; at most
                        // (res + 1)³ − 1 < size on dense ones), and `table` holds size × F floats
                        // (asserted above). Unchecked, the loop has no panic
                        // branch: 9 % faster in a single-thread probe.
                        acc[f][k] += w[c][k] * unsafe { *table.get_unchecked(e) };
                    }
                }
            }
            for (k, row) in block_rows.chunks_exact_mut(width).enumerate() {
                for f in 0..F {
                    row[level.column + f] = acc[f][k];
                }
            }
        }
    }
}

cpu_dispatched! {
    /// Adds one level's table gradient into `grad` (the level's entries × F) from ∂L/∂rows `dout`,
    /// point by point in order (so the sums do not depend on the blocking).
    fn backward_level<const F: usize>(level: &Level, grad: &mut [f32], points: &[[f32; 3]], dout: &[f32], width: usize) {
        let (mut idx, mut w) = ([[0u32; LANES]; 8], [[0f32; LANES]; 8]);
        for (block, block_rows) in points.chunks(LANES).zip(dout.chunks(LANES * width)) {
            block_corners(level, block, &mut idx, &mut w);
            for (k, row) in block_rows.chunks_exact(width).enumerate() {
                let d: [f32; F] = std::array::from_fn(|f| row[level.column + f]);
                if d.iter().all(|v| *v == 0.0) {
                    continue;
                }
                for c in 0..8 {
                    let e = &mut grad[idx[c][k] as usize * F..idx[c][k] as usize * F + F];
                    for f in 0..F {
                        e[f] += w[c][k] * d[f];
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn small() -> HashEncoding {
        let mut enc = HashEncodingConfig { levels: 4, log2_table_size: 10, features: 2, n_min: 4, n_max: 32 }.init(1);
        // Values of order one so that interpolation errors are visible.
        enc.params.iter_mut().enumerate().for_each(|(i, v)| *v = 2.0 * scenes::rng::uniform(7, &[i as u64]) - 1.0);
        enc
    }

    #[test]
    fn levels_grow_geometrically_and_hash_only_when_needed() {
        let enc = small();
        assert_eq!(enc.resolutions, vec![4, 8, 16, 32]);
        assert_eq!(enc.dense, vec![true, true, false, false]); // 17³ > 1024
        assert_eq!(enc.level_sizes, vec![125, 729, 1024, 1024]);
    }

    #[test]
    fn interpolates_exactly_at_grid_vertices() {
        let enc = small();
        let nf = 2;
        for (l, &res) in enc.resolutions.iter().enumerate() {
            for k in 0..50u64 {
                let v: [u32; 3] =
                    std::array::from_fn(|d| (scenes::rng::hash(11, &[l as u64, k, d as u64]) % (res as u64 + 1)) as u32);
                let p = v.map(|i| i as f32 / res as f32);
                let mut out = vec![0.0; enc.n_outputs()];
                enc.forward(&[p], &mut out);
                let n1 = res as usize + 1;
                let e = if enc.dense[l] {
                    v[0] as usize + n1 * (v[1] as usize + n1 * v[2] as usize)
                } else {
                    (v[0] ^ v[1].wrapping_mul(2_654_435_761) ^ v[2].wrapping_mul(805_459_861)) as usize & 1023
                };
                for f in 0..nf {
                    let want = enc.params[(enc.offsets[l] + e) * nf + f];
                    let got = out[l * nf + f];
                    assert!((want - got).abs() < 1e-5, "level {l} vertex {v:?}: {got} vs table {want}");
                }
            }
        }
    }

    #[test]
    fn is_continuous_across_cell_faces() {
        let enc = small();
        let mut worst = 0.0f32;
        for k in 0..200u64 {
            // A point on a face of the finest grid (which is also a face of every coarser level
            // that shares it, or an interior point there), approached from both sides.
            let mut p: [f32; 3] = std::array::from_fn(|d| scenes::rng::uniform(3, &[k, d as u64]));
            let axis = (k % 3) as usize;
            p[axis] = (1 + scenes::rng::hash(4, &[k]) % 31) as f32 / 32.0;
            let (mut a, mut b) = (p, p);
            a[axis] -= 1e-5;
            b[axis] += 1e-5;
            let mut oa = vec![0.0; enc.n_outputs()];
            let mut ob = vec![0.0; enc.n_outputs()];
            enc.forward(&[a], &mut oa);
            enc.forward(&[b], &mut ob);
            for (x, y) in oa.iter().zip(&ob) {
                worst = worst.max((x - y).abs());
            }
        }
        // Gradient magnitude ≤ 2·N_max·max|entry| = 64, so a 2e-5 step moves an output < 1.3e-3.
        assert!(worst < 1.5e-3, "jump of {worst} across a cell face");
    }

    #[test]
    fn table_gradients_match_finite_differences() {
        let enc = small();
        let pts: Vec<[f32; 3]> = (0..64u64).map(|k| std::array::from_fn(|d| scenes::rng::uniform(8, &[k, d as u64]))).collect();
        let r: Vec<f32> = (0..pts.len() * enc.n_outputs()).map(|i| 2.0 * scenes::rng::uniform(9, &[i as u64]) - 1.0).collect();
        let loss = |e: &HashEncoding| -> f64 {
            let mut out = vec![0.0; pts.len() * e.n_outputs()];
            e.forward(&pts, &mut out);
            out.iter().zip(&r).map(|(a, b)| *a as f64 * *b as f64).sum()
        };
        let mut grad = vec![0.0; enc.params.len()];
        enc.backward(&pts, &r, &mut grad);
        let h = 1e-2f32;
        let mut checked_nonzero = 0;
        for i in (0..enc.params.len()).step_by(7) {
            let (mut p, mut m) = (enc.clone(), enc.clone());
            p.params[i] += h;
            m.params[i] -= h;
            let fd = (loss(&p) - loss(&m)) / (2.0 * h as f64);
            assert!((fd - grad[i] as f64).abs() < 2e-3 + 1e-3 * fd.abs(), "entry {i}: fd {fd} vs {}", grad[i]);
            checked_nonzero += (grad[i] != 0.0) as usize;
        }
        assert!(checked_nonzero > 50, "too few touched entries checked: {checked_nonzero}");
    }
}
