//! The occupancy grid of instant-ngp: a decayed maximum of the density over each cell of a
//! regular grid on the scene bound, thresholded into a bitfield that lets ray marching skip
//! empty space.
//!
//! Conservative by construction: the bitfield is the thresholded grid dilated by one cell, so a
//! cell whose density samples happen to miss a thin surface near its face is still marched when a
//! neighbour saw it.
use super::data::Aabb;
use super::model::{NerfModel, OccupancyConfig};
use glam::Vec3;

/// Occupancy grid over a scene bound.
#[derive(Debug, Clone, PartialEq)]
pub struct OccupancyGrid {
    /// Cells per axis.
    pub resolution: usize,
    /// The bound it covers, world m.
    pub bound: Aabb,
    /// Decayed maximum of σ (1/m) per cell, x fastest.
    pub density: Vec<f32>,
    /// Occupied cells (after thresholding and dilation), x fastest.
    pub occupied: Vec<bool>,
    /// Number of updates done.
    pub updates: u64,
}

impl OccupancyGrid {
    /// A grid with every cell occupied and zero density.
    pub fn new(resolution: usize, bound: Aabb) -> Self {
        let n = resolution.max(1).pow(3);
        OccupancyGrid { resolution: resolution.max(1), bound, density: vec![0.0; n], occupied: vec![true; n], updates: 0 }
    }

    /// Cell index of a world point, or None outside the bound.
    #[inline]
    pub fn cell_of(&self, p: Vec3) -> Option<usize> {
        let u = self.bound.to_unit(p);
        if !(u.cmpge(Vec3::ZERO).all() && u.cmple(Vec3::ONE).all()) {
            return None;
        }
        let r = self.resolution;
        let c = (u * r as f32).as_uvec3().min(glam::UVec3::splat(r as u32 - 1));
        Some(c.x as usize + r * (c.y as usize + r * c.z as usize))
    }

    /// Whether the cell holding `p` is occupied (false outside the bound).
    #[inline]
    pub fn is_occupied(&self, p: Vec3) -> bool {
        self.cell_of(p).is_some_and(|c| self.occupied[c])
    }

    /// Parameter t at which the ray `origin + t·dir` leaves the cell holding `origin + t·dir`.
    #[inline]
    pub fn cell_exit(&self, origin: Vec3, dir: Vec3, t: f32) -> f32 {
        let r = self.resolution as f32;
        let size = self.bound.extent() / r;
        let p = origin + t * dir;
        let c = ((p - self.bound.min) / size).floor().clamp(Vec3::ZERO, Vec3::splat(r - 1.0));
        let lo = self.bound.min + c * size;
        let hi = lo + size;
        let inv = dir.recip();
        let t_hi = (hi - origin) * inv;
        let t_lo = (lo - origin) * inv;
        t_hi.max(t_lo).min_element()
    }

    /// Fraction of occupied cells.
    pub fn occupancy(&self) -> f32 {
        self.occupied.iter().filter(|o| **o).count() as f32 / self.occupied.len() as f32
    }

    /// One update at training step `step`: decays every cell, takes the maximum with σ at one
    /// random point per cell ([`Self::update_points`]), then rethresholds. While
    /// `step < warmup_steps` every cell stays occupied.
    pub fn update(&mut self, model: &NerfModel, config: &OccupancyConfig, step: u64, seed: u64) {
        let sigma = model.query_density(&self.update_points(step, seed));
        self.apply_update(&sigma, config, model.step_size(), step);
    }

    /// The points (world m) an update at `step` queries: one per cell, uniformly inside it,
    /// drawn from `seed`, `step` and the cell; cell order.
    pub fn update_points(&self, step: u64, seed: u64) -> Vec<Vec3> {
        let r = self.resolution;
        let size = self.bound.extent() / r as f32;
        (0..self.density.len())
            .map(|c| {
                let (x, y, z) = (c % r, (c / r) % r, c / (r * r));
                let j = Vec3::from_array(std::array::from_fn(|d| scenes::rng::uniform(seed, &[0x0cc, step, c as u64, d as u64])));
                self.bound.min + (Vec3::new(x as f32, y as f32, z as f32) + j) * size
            })
            .collect()
    }

    /// The rest of an update from σ (1/m) at [`Self::update_points`]: decay, maximum, rethreshold
    /// (`step_size` in m: the model's marching step).
    pub fn apply_update(&mut self, sigma: &[f32], config: &OccupancyConfig, step_size: f32, step: u64) {
        assert_eq!(sigma.len(), self.density.len(), "OccupancyGrid::apply_update: one σ per cell");
        for (d, s) in self.density.iter_mut().zip(sigma) {
            *d = (*d * config.decay).max(*s);
        }
        self.updates += 1;
        self.rethreshold(config, step_size, step);
    }

    /// Recomputes the bitfield from the densities: occupied where σ·Δt > min(threshold, mean σ·Δt),
    /// dilated by one cell; all occupied during warm-up.
    pub fn rethreshold(&mut self, config: &OccupancyConfig, step_size: f32, step: u64) {
        if step < config.warmup_steps {
            self.occupied.iter_mut().for_each(|o| *o = true);
            return;
        }
        let r = self.resolution;
        let mean = self.density.iter().map(|d| (*d * step_size) as f64).sum::<f64>() / self.density.len() as f64;
        let thr = (config.min_optical_thickness as f64).min(mean) as f32;
        let raw: Vec<bool> = self.density.iter().map(|d| d * step_size > thr).collect();
        for z in 0..r {
            for y in 0..r {
                for x in 0..r {
                    let mut any = false;
                    'n: for dz in z.saturating_sub(1)..=(z + 1).min(r - 1) {
                        for dy in y.saturating_sub(1)..=(y + 1).min(r - 1) {
                            for dx in x.saturating_sub(1)..=(x + 1).min(r - 1) {
                                if raw[dx + r * (dy + r * dz)] {
                                    any = true;
                                    break 'n;
                                }
                            }
                        }
                    }
                    self.occupied[x + r * (y + r * z)] = any;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cell_lookup_and_exit_agree() {
        let g = OccupancyGrid::new(4, Aabb { min: Vec3::ZERO, max: Vec3::new(4.0, 2.0, 1.0) });
        assert_eq!(g.cell_of(Vec3::new(0.5, 0.25, 0.1)), Some(0));
        assert_eq!(g.cell_of(Vec3::new(3.9, 1.9, 0.9)), Some(63));
        assert_eq!(g.cell_of(Vec3::new(4.1, 0.0, 0.0)), None);
        let t = g.cell_exit(Vec3::new(0.5, 0.25, 0.1), Vec3::X, 0.0);
        assert!((t - 0.5).abs() < 1e-6, "{t}");
    }

    #[test]
    fn threshold_keeps_dense_cells_and_their_neighbours() {
        let mut g = OccupancyGrid::new(8, Aabb { min: Vec3::ZERO, max: Vec3::ONE });
        g.density[3 + 8 * (3 + 8 * 3)] = 100.0;
        let cfg = OccupancyConfig { warmup_steps: 0, ..Default::default() };
        g.rethreshold(&cfg, 0.01, 10);
        let count = g.occupied.iter().filter(|o| **o).count();
        assert_eq!(count, 27);
        assert!(g.occupied[4 + 8 * (4 + 8 * 4)] && !g.occupied[5 + 8 * (5 + 8 * 5)]);
    }
}
