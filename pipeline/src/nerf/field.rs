//! The boundary between a trained NeRF and what reads it: rendering, evaluation and cloud
//! extraction query a [`RadianceField`]. The CPU [`NerfModel`] is one; the wgpu backend's
//! `gpu::GpuField` evaluates the same parameters on a GPU.
use super::model::{NerfModel, SampleCache};
use crate::nn::MlpCache;
use glam::Vec3;
use std::cell::RefCell;

/// A radiance field: σ and colour at world points, and the learned background.
pub trait RadianceField: Sync {
    /// The model whose parameters the field evaluates: its configuration, the bound it is
    /// marched in (`bound`) and the region it is scored in (`region`), world m.
    fn model(&self) -> &NerfModel;
    /// σ (1/m) at world points.
    fn density(&self, points: &[Vec3]) -> Vec<f32>;
    /// σ (1/m) and RGB (three per sample, [0, 1]) at world points seen along unit directions.
    fn radiance(&self, points: &[Vec3], dirs: &[[f32; 3]]) -> (Vec<f32>, Vec<f32>);
    /// The learned background's RGB (three per direction) along unit directions (world).
    fn background(&self, dirs: &[[f32; 3]]) -> Vec<f32>;
}

thread_local! {
    /// Each thread's forward buffers, reused across calls (fresh multi-megabyte buffers on every
    /// call cost page faults).
    static CACHE: RefCell<SampleCache> = RefCell::new(SampleCache::default());
}

impl RadianceField for NerfModel {
    fn model(&self) -> &NerfModel {
        self
    }
    fn density(&self, points: &[Vec3]) -> Vec<f32> {
        self.query_density(points)
    }
    fn radiance(&self, points: &[Vec3], dirs: &[[f32; 3]]) -> (Vec<f32>, Vec<f32>) {
        if points.is_empty() {
            return (Vec::new(), Vec::new());
        }
        CACHE.with_borrow_mut(|cache| {
            self.forward(points, dirs, cache);
            (cache.sigma[..points.len()].to_vec(), cache.color.output[..3 * points.len()].to_vec())
        })
    }
    fn background(&self, dirs: &[[f32; 3]]) -> Vec<f32> {
        let mut c = MlpCache::default();
        self.background_forward(dirs, &mut c);
        c.output
    }
}
