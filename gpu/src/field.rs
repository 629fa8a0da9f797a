//! A trained model's [`RadianceField`] on the GPU: rendering, evaluation and cloud extraction
//! query σ and colour through the same kernels as training (forward passes only), in batches of
//! [`FIELD_CAPACITY`] samples.
use crate::context::{AdapterChoice, GpuContext};
use crate::error::Result;
use crate::kernels::Kernels;
use crate::network::GpuNerf;
use crate::shaders::SampleRecord;
use glam::Vec3;
use pipeline::nerf::{NerfModel, RadianceField};
use std::sync::Mutex;

/// Samples per GPU batch (the activation buffers of the default model take about 150 MB).
pub const FIELD_CAPACITY: usize = 1 << 16;

/// A [`NerfModel`]'s parameters on a GPU, queried as a [`RadianceField`]. Queries from several
/// threads take turns (one set of buffers).
pub struct GpuField {
    ctx: GpuContext,
    kernels: Kernels,
    net: Mutex<GpuNerf>,
    model: NerfModel,
    _check: wgpu::Buffer,
}

impl GpuField {
    /// Uploads `model` to the adapter `choice` picks.
    pub fn new(model: &NerfModel, choice: AdapterChoice) -> Result<GpuField> {
        Self::on(GpuContext::new(choice)?, model)
    }

    /// As [`Self::new`] on an opened device.
    pub fn on(ctx: GpuContext, model: &NerfModel) -> Result<GpuField> {
        let kernels = Kernels::new(&ctx)?;
        let check = ctx.upload("check", &[0u32, u32::MAX]);
        let net = GpuNerf::new(&ctx, &kernels, &check, model, None, FIELD_CAPACITY, FIELD_CAPACITY)?;
        Ok(GpuField { ctx, kernels, net: Mutex::new(net), model: model.clone(), _check: check })
    }

    /// The adapter, as "name (type, driver, backend)".
    pub fn device(&self) -> String {
        self.ctx.describe()
    }

    fn net(&self) -> std::sync::MutexGuard<'_, GpuNerf> {
        // A panic while a query held the lock leaves the buffers as they were: still usable.
        self.net.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// σ and RGB rows for one batch of samples (at most FIELD_CAPACITY).
    fn radiance_batch(&self, net: &GpuNerf, rows: &[SampleRecord]) -> Result<(Vec<f32>, Vec<f32>)> {
        net.set_samples(&self.ctx, rows)?;
        let mut enc = self.ctx.device.create_command_encoder(&Default::default());
        net.record_density(&self.kernels, &mut enc);
        net.record_color(&mut enc);
        self.ctx.queue.submit([enc.finish()]);
        Ok((self.ctx.download(&net.sigma, rows.len())?, self.ctx.download(net.color.output(), 3 * rows.len())?))
    }
}

/// The trait has no error path (the CPU field cannot fail); a GPU that fails mid-query (device
/// lost, out of memory) ends the process with the device's message.
fn or_die<T>(r: Result<T>) -> T {
    r.unwrap_or_else(|e| panic!("wgpu radiance field: {e}"))
}

impl RadianceField for GpuField {
    fn model(&self) -> &NerfModel {
        &self.model
    }

    fn density(&self, points: &[Vec3]) -> Vec<f32> {
        let unit: Vec<[f32; 3]> = points.iter().map(|p| self.model.bound.to_unit(*p).to_array()).collect();
        let net = self.net();
        or_die(net.query_density(&self.ctx, &self.kernels, &unit))
    }

    fn radiance(&self, points: &[Vec3], dirs: &[[f32; 3]]) -> (Vec<f32>, Vec<f32>) {
        let net = self.net();
        let (mut sigma, mut rgb) = (Vec::with_capacity(points.len()), Vec::with_capacity(3 * points.len()));
        for (pc, dc) in points.chunks(FIELD_CAPACITY).zip(dirs.chunks(FIELD_CAPACITY)) {
            let rows: Vec<SampleRecord> = pc
                .iter()
                .zip(dc)
                .map(|(p, d)| {
                    let u = self.model.bound.to_unit(*p);
                    SampleRecord { pos: [u.x, u.y, u.z, 0.0], dir: [d[0], d[1], d[2], 0.0] }
                })
                .collect();
            let (s, c) = or_die(self.radiance_batch(&net, &rows));
            sigma.extend(s);
            rgb.extend(c);
        }
        (sigma, rgb)
    }

    fn background(&self, dirs: &[[f32; 3]]) -> Vec<f32> {
        let net = self.net();
        let mut rgb = Vec::with_capacity(3 * dirs.len());
        for dc in dirs.chunks(FIELD_CAPACITY) {
            let rows: Vec<SampleRecord> =
                dc.iter().map(|d| SampleRecord { pos: [0.0; 4], dir: [d[0], d[1], d[2], 0.0] }).collect();
            or_die(net.set_ray_rows(&self.ctx, &rows));
            let mut enc = self.ctx.device.create_command_encoder(&Default::default());
            net.record_background(&self.kernels, &mut enc);
            self.ctx.queue.submit([enc.finish()]);
            rgb.extend(or_die(self.ctx.download::<f32>(net.background.output(), 3 * rows.len())));
        }
        rgb
    }
}
