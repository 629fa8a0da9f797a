//! The NeRF's network on the GPU (its tensors and MLPs in [`crate::mlp`]): the hash encoding, the density, colour and background MLPs of a
//! [`pipeline::nerf::NerfModel`] with their gradients and Adam moments, over activation buffers
//! of a fixed number of rows. Layouts are the CPU model's (tables entry-major, weights
//! `n_out × n_in` row-major), so parameters move between the two by plain copies.
use crate::context::{GpuContext, groups};
use crate::error::{GpuError, Result};
use crate::kernels::{Kernels, MAX_FEATURES, MAX_LAYER_WIDTH};
use crate::mlp::{GpuMlp, MlpWiring, Tensor, TensorSpec};
use crate::shaders::{GlueDims, HashDims, LevelInfo, SampleRecord};
use pipeline::nerf::NerfModel;
use pipeline::nn::{AdamState, Mlp, SH_OUTPUTS};

/// Adam moments of a model, in [`GpuNerf`]'s tensor order.
pub struct ModelMoments<'a> {
    /// Hash tables.
    pub encoding: &'a AdamState,
    /// Density layers.
    pub density: &'a [AdamState],
    /// Colour layers.
    pub color: &'a [AdamState],
    /// Background layer.
    pub background: &'a [AdamState],
}

/// A [`NerfModel`]'s network on the GPU, with activation buffers for `capacity` samples and
/// `ray_capacity` rays (the background's rows).
pub struct GpuNerf {
    /// Hash tables.
    pub encoding: Tensor,
    /// Encoding → [log σ, geometric features].
    pub density: GpuMlp,
    /// [features, SH(direction)] → RGB.
    pub color: GpuMlp,
    /// SH(ray direction) → background RGB.
    pub background: GpuMlp,
    /// Samples the buffers hold.
    pub capacity: usize,
    /// Rays the background buffers hold.
    pub ray_capacity: usize,
    /// The samples (unit-cube positions and directions).
    pub samples: wgpu::Buffer,
    /// Live samples (`[0]`; the marching kernel adds to it atomically; more than `capacity`
    /// counts as `capacity`).
    pub sample_count: wgpu::Buffer,
    /// σ per sample, 1/m.
    pub sigma: wgpu::Buffer,
    /// ∂L/∂σ per sample.
    pub dsigma: wgpu::Buffer,
    /// One row per ray: its direction (the background's input).
    pub ray_rows: wgpu::Buffer,
    /// Live rays (`[0]`).
    pub ray_count: wgpu::Buffer,
    encode: (wgpu::BindGroup, wgpu::BindGroup, (u32, u32)),
    glue: (wgpu::BindGroup, wgpu::BindGroup, wgpu::BindGroup),
    _buffers: Vec<wgpu::Buffer>,
    /// Model constants the host needs: L·F, g.
    width: usize,
    geo: usize,
}

impl GpuNerf {
    /// Uploads `model` (and Adam moments, zero where `moments` is None); `check` is the
    /// non-finite check's buffer the Adam kernels read.
    // Long on purpose: one list of the activation buffers and the bind groups that wire them;
    // every binding names buffers made a few lines above, which a split would pass around.
    pub fn new(
        ctx: &GpuContext,
        k: &Kernels,
        check: &wgpu::Buffer,
        model: &NerfModel,
        moments: Option<ModelMoments>,
        capacity: usize,
        ray_capacity: usize,
    ) -> Result<GpuNerf> {
        let enc_cfg = &model.encoding.config;
        if enc_cfg.features > MAX_FEATURES {
            return Err(GpuError::unsupported(
                "config.encoding.features",
                format!("{}: at most {MAX_FEATURES}", enc_cfg.features),
            ));
        }
        let width = model.encoding.n_outputs();
        let geo = model.config.geo_features;
        if geo + SH_OUTPUTS > MAX_LAYER_WIDTH {
            return Err(GpuError::unsupported(
                "config.geo_features",
                format!("{geo}: with the 16 SH inputs the colour MLP's input must stay within {MAX_LAYER_WIDTH}"),
            ));
        }
        let zero = |n: usize| AdamState::new(n);
        let owned_enc = zero(model.encoding.params.len());
        let owned = |m: &Mlp| -> Vec<AdamState> { m.layers.iter().map(|l| zero(l.weights.len())).collect() };
        let (od, oc, ob) = (owned(&model.density), owned(&model.color), owned(&model.background));
        let mom = moments.unwrap_or(ModelMoments { encoding: &owned_enc, density: &od, color: &oc, background: &ob });

        let f32s = |n: usize| 4 * n as u64;
        let samples = ctx.zeroed("samples", (capacity * std::mem::size_of::<SampleRecord>()) as u64);
        let sample_count = ctx.zeroed("sample count", 4);
        let encoded = ctx.zeroed("encoded", f32s(capacity * width));
        let dencoded = ctx.zeroed("d encoded", f32s(capacity * width));
        let sigma = ctx.zeroed("sigma", f32s(capacity));
        let dsigma = ctx.zeroed("d sigma", f32s(capacity));
        let color_in = ctx.zeroed("colour input", f32s(capacity * (geo + SH_OUTPUTS)));
        let dcolor_in = ctx.zeroed("d colour input", f32s(capacity * (geo + SH_OUTPUTS)));
        let ray_rows = ctx.zeroed("ray rows", (ray_capacity * std::mem::size_of::<SampleRecord>()) as u64);
        let ray_count = ctx.zeroed("ray count", 4);
        let bg_in = ctx.zeroed("background input", f32s(ray_capacity * SH_OUTPUTS));

        let encoding = Tensor::new(
            ctx,
            k,
            check,
            TensorSpec {
                name: "encoding".into(),
                params: &model.encoding.params,
                state: mom.encoding,
                sparse: true,
                l2: false,
                index: 0,
            },
        );
        let e = &model.encoding;
        let levels: Vec<LevelInfo> = (0..e.resolutions.len())
            .map(|l| LevelInfo {
                res: e.resolutions[l],
                dense: e.dense[l] as u32,
                size: e.level_sizes[l] as u32,
                offset: e.offsets[l] as u32,
            })
            .collect();
        let levels_buf = ctx.upload("levels", &levels);
        let hash_dims = ctx.uniform(
            "hash dims",
            &HashDims {
                capacity: capacity as u32,
                levels: levels.len() as u32,
                features: enc_cfg.features as u32,
                width: width as u32,
            },
        );
        let encode_fwd = k.encode.bind(
            ctx,
            &[(0, &hash_dims), (1, &levels_buf), (2, &sample_count), (3, &samples), (4, &encoding.params), (5, &encoded)],
        );
        let encode_bwd = k.encode_backward.bind(
            ctx,
            &[(0, &hash_dims), (1, &levels_buf), (2, &sample_count), (3, &samples), (6, &dencoded), (7, &encoding.grad)],
        );
        let n_density = model.density.layers.len() as u32;
        let n_color = model.color.layers.len() as u32;
        let density = GpuMlp::new(
            ctx,
            k,
            check,
            "density",
            &model.density,
            mom.density,
            1,
            MlpWiring { input: &encoded, input_grad: Some(&dencoded), count: &sample_count, capacity },
        )?;
        let color = GpuMlp::new(
            ctx,
            k,
            check,
            "color",
            &model.color,
            mom.color,
            1 + n_density,
            MlpWiring { input: &color_in, input_grad: Some(&dcolor_in), count: &sample_count, capacity },
        )?;
        let background = GpuMlp::new(
            ctx,
            k,
            check,
            "background",
            &model.background,
            mom.background,
            1 + n_density + n_color,
            MlpWiring { input: &bg_in, input_grad: None, count: &ray_count, capacity: ray_capacity },
        )?;
        let glue_dims = ctx.uniform(
            "glue dims",
            &GlueDims { capacity: capacity as u32, geo: geo as u32, density_scale: model.density_scale(), pad: 0 },
        );
        let ray_glue_dims =
            ctx.uniform("ray glue dims", &GlueDims { capacity: ray_capacity as u32, geo: 0, density_scale: 0.0, pad: 0 });
        let geo_out = density.output();
        let glue_fwd = k
            .glue_forward
            .bind(ctx, &[(0, &glue_dims), (1, &sample_count), (2, &samples), (3, geo_out), (4, &sigma), (5, &color_in)]);
        let glue_bwd = k.density_backward.bind(
            ctx,
            &[(0, &glue_dims), (1, &sample_count), (3, geo_out), (6, &dsigma), (7, &dcolor_in), (8, density.output_grad())],
        );
        let sh_rows = k.sh_rows.bind(ctx, &[(0, &ray_glue_dims), (1, &ray_count), (2, &ray_rows), (5, &bg_in)]);
        let levels_n = levels.len();
        Ok(GpuNerf {
            encoding,
            density,
            color,
            background,
            capacity,
            ray_capacity,
            samples,
            sample_count,
            sigma,
            dsigma,
            ray_rows,
            ray_count,
            encode: (encode_fwd, encode_bwd, groups(capacity * levels_n, 64)),
            glue: (glue_fwd, glue_bwd, sh_rows),
            _buffers: vec![encoded, dencoded, color_in, dcolor_in, bg_in, levels_buf, hash_dims, glue_dims, ray_glue_dims],
            width,
            geo,
        })
    }

    /// Every tensor in checkpoint order: encoding, density layers, colour layers, background.
    pub fn tensors(&self) -> impl Iterator<Item = &Tensor> {
        std::iter::once(&self.encoding).chain(&self.density.layers).chain(&self.color.layers).chain(&self.background.layers)
    }

    /// Records σ (`sigma`) for the live samples: encoding and density MLP only.
    pub fn record_density(&self, k: &Kernels, enc: &mut wgpu::CommandEncoder) {
        k.encode.dispatch(enc, &self.encode.0, self.encode.2);
        self.density.record_forward(enc);
        k.glue_forward.dispatch(enc, &self.glue.0, groups(self.capacity, 64));
    }

    /// Records the colour MLP's forward pass (after [`Self::record_density`]): RGB in
    /// `color.output()`.
    pub fn record_color(&self, enc: &mut wgpu::CommandEncoder) {
        self.color.record_forward(enc);
    }

    /// Records the learned background of the live rays (`background.output()`).
    pub fn record_background(&self, k: &Kernels, enc: &mut wgpu::CommandEncoder) {
        k.sh_rows.dispatch(enc, &self.glue.2, groups(self.ray_capacity, 64));
        self.background.record_forward(enc);
    }

    /// Records the forward pass of the live samples (σ in `sigma`, RGB in `color.output()`) and
    /// of the live rays' background (`background.output()`).
    pub fn record_forward(&self, k: &Kernels, enc: &mut wgpu::CommandEncoder) {
        self.record_density(k, enc);
        self.record_color(enc);
        self.record_background(k, enc);
    }

    /// Records the backward pass from ∂L/∂σ (`dsigma`), ∂L/∂RGB (`color.output_grad()`) and
    /// ∂L/∂background (`background.output_grad()`) into every tensor's gradient.
    pub fn record_backward(&self, k: &Kernels, enc: &mut wgpu::CommandEncoder) {
        self.color.record_backward(enc);
        k.density_backward.dispatch(enc, &self.glue.1, groups(self.capacity, 64));
        self.density.record_backward(enc);
        k.encode_backward.dispatch(enc, &self.encode.1, self.encode.2);
        self.background.record_backward(enc);
    }

    /// Writes `samples` into the sample buffer and sets the live count (at most `capacity`).
    pub fn set_samples(&self, ctx: &GpuContext, samples: &[SampleRecord]) -> Result<()> {
        if samples.len() > self.capacity {
            return Err(GpuError::unsupported("samples", format!("{} exceed the buffers' {}", samples.len(), self.capacity)));
        }
        ctx.queue.write_buffer(&self.samples, 0, bytemuck::cast_slice(samples));
        ctx.queue.write_buffer(&self.sample_count, 0, bytemuck::bytes_of(&(samples.len() as u32)));
        Ok(())
    }

    /// Sets the live ray rows (their directions, for the background).
    pub fn set_ray_rows(&self, ctx: &GpuContext, rows: &[SampleRecord]) -> Result<()> {
        if rows.len() > self.ray_capacity {
            return Err(GpuError::unsupported("rays", format!("{} exceed the buffers' {}", rows.len(), self.ray_capacity)));
        }
        ctx.queue.write_buffer(&self.ray_rows, 0, bytemuck::cast_slice(rows));
        ctx.queue.write_buffer(&self.ray_count, 0, bytemuck::bytes_of(&(rows.len() as u32)));
        Ok(())
    }

    /// σ (1/m) at points in the model's unit cube, in chunks of `capacity`.
    pub fn query_density(&self, ctx: &GpuContext, k: &Kernels, unit_points: &[[f32; 3]]) -> Result<Vec<f32>> {
        let mut out = Vec::with_capacity(unit_points.len());
        for chunk in unit_points.chunks(self.capacity) {
            let rows: Vec<SampleRecord> =
                chunk.iter().map(|p| SampleRecord { pos: [p[0], p[1], p[2], 0.0], dir: [0.0, 0.0, 1.0, 0.0] }).collect();
            self.set_samples(ctx, &rows)?;
            let mut enc = ctx.device.create_command_encoder(&Default::default());
            self.record_density(k, &mut enc);
            ctx.queue.submit([enc.finish()]);
            out.extend(ctx.download::<f32>(&self.sigma, chunk.len())?);
        }
        Ok(out)
    }

    /// Copies every parameter back into `model` (same shapes as the one uploaded), returning the
    /// Adam moments in [`Self::tensors`] order.
    pub fn download_into(&self, ctx: &GpuContext, model: &mut NerfModel) -> Result<Vec<AdamState>> {
        let mut moments = Vec::new();
        let (p, s) = self.encoding.download(ctx)?;
        model.encoding.params = p;
        moments.push(s);
        for (gpu, cpu) in
            [(&self.density, &mut model.density), (&self.color, &mut model.color), (&self.background, &mut model.background)]
        {
            for (t, layer) in gpu.layers.iter().zip(cpu.layers.iter_mut()) {
                let (p, s) = t.download(ctx)?;
                layer.weights = p;
                moments.push(s);
            }
        }
        Ok(moments)
    }

    /// Encoding width L·F and geometric features g.
    pub fn widths(&self) -> (usize, usize) {
        (self.width, self.geo)
    }
}
