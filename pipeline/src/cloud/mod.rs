//! Point sets in a stated frame (world unless said otherwise, metres), with optional colours and
//! normals; PLY files ([`ply`]), k-nearest and radius neighbours ([`neighbours`], a `kiddo`
//! kd-tree), voxel down-sampling, statistical outlier removal and PCA normals ([`normals`]).
pub mod metrics;
pub mod neighbours;
pub mod normals;
pub mod ply;

pub use neighbours::{Neighbour, NeighbourIndex, knn_graph};
pub use normals::{NormalOrientation, estimate_normals, local_pca};
pub use ply::{PlyEncoding, read_ply, write_ply};

use crate::error::{PipelineError, Result};
use glam::{IVec3, Vec3};
use std::collections::HashMap;

/// A point cloud. `colors` and `normals` are either empty or as long as `points`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PointCloud {
    /// Positions, m.
    pub points: Vec<Vec3>,
    /// Linear RGB colours in [0, 1], or empty.
    pub colors: Vec<Vec3>,
    /// Unit normals, or empty.
    pub normals: Vec<Vec3>,
}

impl PointCloud {
    /// A cloud of bare points.
    pub fn from_points(points: Vec<Vec3>) -> Self {
        PointCloud { points, ..Default::default() }
    }
    /// Number of points.
    pub fn len(&self) -> usize {
        self.points.len()
    }
    /// True when there are no points.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }
    /// True when every point has a normal.
    pub fn has_normals(&self) -> bool {
        !self.points.is_empty() && self.normals.len() == self.points.len()
    }
    /// True when every point has a colour.
    pub fn has_colors(&self) -> bool {
        !self.points.is_empty() && self.colors.len() == self.points.len()
    }
    /// The sub-cloud of the given point indices (attributes follow).
    pub fn select(&self, indices: &[usize]) -> PointCloud {
        PointCloud {
            points: indices.iter().map(|&i| self.points[i]).collect(),
            colors: if self.has_colors() { indices.iter().map(|&i| self.colors[i]).collect() } else { Vec::new() },
            normals: if self.has_normals() { indices.iter().map(|&i| self.normals[i]).collect() } else { Vec::new() },
        }
    }
    /// Appends another cloud; attributes are kept only when both clouds have them.
    pub fn extend(&mut self, other: &PointCloud) {
        let colors = self.has_colors() && other.has_colors() || self.is_empty() && other.has_colors();
        let normals = self.has_normals() && other.has_normals() || self.is_empty() && other.has_normals();
        self.points.extend_from_slice(&other.points);
        if colors {
            self.colors.extend_from_slice(&other.colors)
        } else {
            self.colors.clear()
        }
        if normals { self.normals.extend_from_slice(&other.normals) } else { self.normals.clear() }
    }

    /// Axis-aligned bounds `(min, max)` of the points, m; `None` when empty.
    pub fn bounds(&self) -> Option<(Vec3, Vec3)> {
        let first = *self.points.first()?;
        Some(self.points.iter().fold((first, first), |(lo, hi), &p| (lo.min(p), hi.max(p))))
    }

    /// Voxel down-sampling: one point per occupied cube of side `voxel` (m) of a grid anchored
    /// at the origin, at the mean of the points in it (colours averaged, normals averaged and
    /// renormalised). Returns the new cloud and, per new point, the input indices it merges.
    /// Voxels are emitted in ascending order of their integer coordinates (deterministic).
    pub fn voxel_down_sample(&self, voxel: f32) -> Result<(PointCloud, Vec<Vec<usize>>)> {
        if !(voxel.is_finite() && voxel > 0.0) {
            return Err(PipelineError::invalid("voxel_size", format!("{voxel} m must be positive and finite")));
        }
        let mut cells: HashMap<IVec3, Vec<usize>> = HashMap::new();
        for (i, p) in self.points.iter().enumerate() {
            if !p.is_finite() {
                return Err(PipelineError::invalid(format!("cloud point {i}"), format!("non-finite coordinate {p:?}")));
            }
            cells.entry((*p / voxel).floor().as_ivec3()).or_default().push(i);
        }
        let mut keys: Vec<IVec3> = cells.keys().copied().collect();
        keys.sort_by_key(|k| (k.x, k.y, k.z));
        let mut out = PointCloud::default();
        let mut members = Vec::with_capacity(keys.len());
        for k in keys {
            let idx = cells.remove(&k).unwrap_or_default();
            let mean = |v: &[Vec3]| idx.iter().map(|&i| v[i]).sum::<Vec3>() / idx.len() as f32;
            out.points.push(mean(&self.points));
            if self.has_colors() {
                out.colors.push(mean(&self.colors));
            }
            if self.has_normals() {
                // Sign-aware average: flip members against the first one before summing.
                let n0 = self.normals[idx[0]];
                let s: Vec3 =
                    idx.iter().map(|&i| if self.normals[i].dot(n0) < 0.0 { -self.normals[i] } else { self.normals[i] }).sum();
                out.normals.push(s.try_normalize().unwrap_or(n0));
            }
            members.push(idx);
        }
        Ok((out, members))
    }

    /// Statistical outlier removal (as PCL's `StatisticalOutlierRemoval`): for each point the
    /// mean distance to its `k` nearest neighbours; points whose mean exceeds the global mean
    /// plus `std_ratio` standard deviations are outliers. Returns the indices of the inliers,
    /// ascending.
    pub fn statistical_outliers(&self, k: usize, std_ratio: f32) -> Result<Vec<usize>> {
        if k == 0 {
            return Err(PipelineError::invalid("outlier k", "must be at least 1"));
        }
        if self.len() <= k {
            return Ok((0..self.len()).collect());
        }
        let index = NeighbourIndex::build(&self.points)?;
        let mean_d: Vec<f32> = self
            .points
            .iter()
            .map(|&p| {
                let nn = index.knn(p, k + 1);
                nn.iter().skip(1).map(|n| n.distance).sum::<f32>() / k as f32
            })
            .collect();
        let n = mean_d.len() as f64;
        let mu = mean_d.iter().map(|&d| d as f64).sum::<f64>() / n;
        let sd = (mean_d.iter().map(|&d| (d as f64 - mu).powi(2)).sum::<f64>() / (n - 1.0).max(1.0)).sqrt();
        let limit = (mu + std_ratio as f64 * sd) as f32;
        Ok((0..self.len()).filter(|&i| mean_d[i] <= limit).collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn voxel_grid_merges_points_per_cell_at_their_mean() {
        let c = PointCloud {
            points: vec![Vec3::new(0.001, 0.001, 0.001), Vec3::new(0.003, 0.003, 0.003), Vec3::new(0.012, 0.0, 0.0)],
            colors: vec![Vec3::ZERO, Vec3::ONE, Vec3::X],
            normals: vec![Vec3::Z, -Vec3::Z, Vec3::Y],
        };
        let (d, members) = c.voxel_down_sample(0.01).unwrap();
        assert_eq!(d.len(), 2);
        assert!((d.points[0] - Vec3::splat(0.002)).length() < 1e-7);
        assert_eq!(d.colors[0], Vec3::splat(0.5));
        assert_eq!(d.normals[0], Vec3::Z);
        assert_eq!(members, vec![vec![0, 1], vec![2]]);
        assert!(c.voxel_down_sample(0.0).is_err());
    }

    #[test]
    fn statistical_outlier_removal_drops_isolated_points() {
        let mut pts = Vec::new();
        for i in 0..30 {
            for j in 0..30 {
                pts.push(Vec3::new(i as f32 * 0.002, j as f32 * 0.002, 0.0));
            }
        }
        pts.push(Vec3::new(0.03, 0.03, 0.05));
        pts.push(Vec3::new(-0.04, 0.01, -0.02));
        let c = PointCloud::from_points(pts);
        let keep = c.statistical_outliers(8, 2.0).unwrap();
        assert_eq!(keep.len(), 900);
        assert!(keep.iter().all(|&i| i < 900));
    }
}
