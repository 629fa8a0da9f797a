//! Trainable tensors (parameters, gradient, Adam moments and their dispatches) and MLPs of dense
//! layers over fixed activation buffers, the pieces [`crate::network::GpuNerf`] is made of.
use crate::context::{GpuContext, Kernel, groups};
use crate::error::{GpuError, Result};
use crate::kernels::{Kernels, MAX_LAYER_WIDTH};
use crate::shaders::{Act, AdamDims, DenseDims};
use pipeline::nn::{Activation, AdamConfig, AdamState, Mlp};

/// Rows per workgroup of the weight gradient's first pass (`GRAD_ROWS` of dense.wgsl).
const GRAD_ROWS: usize = 256;

/// One trainable tensor: parameters, gradient, Adam moments, and its Adam and check dispatches.
pub struct Tensor {
    /// Name as the checkpoint names it (`encoding`, `density.0.w`, …).
    pub name: String,
    /// Parameters.
    pub params: wgpu::Buffer,
    /// Gradient accumulated over a step (f32 bits; the kernels add to it atomically).
    pub grad: wgpu::Buffer,
    m: wgpu::Buffer,
    v: wgpu::Buffer,
    /// Entries.
    pub len: usize,
    sparse: bool,
    l2: bool,
    index: u32,
    uniform: wgpu::Buffer,
    adam_group: wgpu::BindGroup,
    check_group: wgpu::BindGroup,
}

impl Tensor {
    pub(crate) fn new(ctx: &GpuContext, k: &Kernels, check: &wgpu::Buffer, spec: TensorSpec) -> Tensor {
        let len = spec.params.len();
        let params = ctx.upload(&spec.name, spec.params);
        let grad = ctx.zeroed("grad", 4 * len as u64);
        let m = ctx.upload("adam.m", &spec.state.m);
        let v = ctx.upload("adam.v", &spec.state.v);
        let uniform = ctx.uniform("adam dims", &AdamDims::zeroed_for(len as u32, spec.index));
        let adam_group = k.adam.bind(ctx, &[(0, &uniform), (1, &params), (2, &grad), (3, &m), (4, &v), (5, check)]);
        let check_group = k.check_finite.bind(ctx, &[(0, &uniform), (2, &grad), (6, check)]);
        Tensor {
            name: spec.name,
            params,
            grad,
            m,
            v,
            len,
            sparse: spec.sparse,
            l2: spec.l2,
            index: spec.index,
            uniform,
            adam_group,
            check_group,
        }
    }

    /// Records the non-finite check of the gradient.
    pub fn record_check(&self, k: &Kernels, enc: &mut wgpu::CommandEncoder) {
        k.check_finite.dispatch(enc, &self.check_group, groups(self.len, 64));
    }

    /// Writes this step's Adam constants and records the update (which also clears the gradient).
    pub fn record_adam(&self, ctx: &GpuContext, k: &Kernels, enc: &mut wgpu::CommandEncoder, adam: &AdamConfig, t: u64, l2: f32) {
        let t = t.max(1);
        let c1 = 1.0 - adam.beta1.powi(t.min(i32::MAX as u64) as i32);
        let c2 = 1.0 - adam.beta2.powi(t.min(i32::MAX as u64) as i32);
        let dims = AdamDims {
            n: self.len as u32,
            sparse: self.sparse as u32,
            tensor: self.index,
            pad: 0,
            beta1: adam.beta1,
            beta2: adam.beta2,
            epsilon: adam.epsilon,
            step: adam.lr_at(t) * c2.sqrt() / c1,
            l2: if self.l2 { l2 } else { 0.0 },
            pad1: [0.0; 3],
        };
        ctx.queue.write_buffer(&self.uniform, 0, bytemuck::bytes_of(&dims));
        k.adam.dispatch(enc, &self.adam_group, groups(self.len, 64));
    }

    /// Parameters and Adam moments back on the host.
    pub fn download(&self, ctx: &GpuContext) -> Result<(Vec<f32>, AdamState)> {
        Ok((
            ctx.download(&self.params, self.len)?,
            AdamState { m: ctx.download(&self.m, self.len)?, v: ctx.download(&self.v, self.len)? },
        ))
    }
}

impl AdamDims {
    fn zeroed_for(n: u32, tensor: u32) -> AdamDims {
        AdamDims { n, sparse: 0, tensor, pad: 0, beta1: 0.0, beta2: 0.0, epsilon: 1.0, step: 0.0, l2: 0.0, pad1: [0.0; 3] }
    }
}

/// What a [`Tensor`] is made from.
pub(crate) struct TensorSpec<'a> {
    pub(crate) name: String,
    pub(crate) params: &'a [f32],
    pub(crate) state: &'a AdamState,
    pub(crate) sparse: bool,
    pub(crate) l2: bool,
    pub(crate) index: u32,
}

/// One dense layer's pipelines and fixed dispatches.
struct LayerPass {
    /// forward, backward, weight_grad, weight_grad_reduce.
    kernels: [Kernel; 4],
    forward: wgpu::BindGroup,
    backward: wgpu::BindGroup,
    weight_grad: wgpu::BindGroup,
    weight_grad_reduce: wgpu::BindGroup,
    /// Workgroups over the rows (64 per workgroup).
    rows: (u32, u32),
    /// Workgroups of the weight gradient's first pass (GRAD_ROWS rows each).
    grad_groups: (u32, u32),
    /// Workgroups over the weights.
    weights: (u32, u32),
    _dims: wgpu::Buffer,
}

/// An MLP over `capacity` rows of a fixed input buffer: each layer's output and its gradient.
pub struct GpuMlp {
    /// The layers' weights (input first).
    pub layers: Vec<Tensor>,
    /// Each layer's outputs (rows × n_out), after its activation.
    pub outputs: Vec<wgpu::Buffer>,
    /// ∂L/∂(each layer's outputs); the kernels turn it into ∂L/∂(pre-activation) in place. The
    /// last one is written by whatever consumes the MLP's output.
    pub output_grads: Vec<wgpu::Buffer>,
    passes: Vec<LayerPass>,
    _partials: wgpu::Buffer,
}

/// How an [`GpuMlp`] is wired: its input rows, where ∂L/∂input goes, and the live-row count.
pub(crate) struct MlpWiring<'a> {
    pub(crate) input: &'a wgpu::Buffer,
    pub(crate) input_grad: Option<&'a wgpu::Buffer>,
    pub(crate) count: &'a wgpu::Buffer,
    pub(crate) capacity: usize,
}

fn act_of(a: Activation, field: &str) -> Result<Act> {
    match a {
        Activation::None => Ok(Act::None),
        Activation::Relu => Ok(Act::Relu),
        Activation::Sigmoid => Ok(Act::Sigmoid),
        other => Err(GpuError::unsupported(field, format!("activation {other:?}: the wgpu backend has none, relu and sigmoid"))),
    }
}

impl GpuMlp {
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn new(
        ctx: &GpuContext,
        k: &Kernels,
        check: &wgpu::Buffer,
        name: &str,
        mlp: &Mlp,
        states: &[AdamState],
        first_index: u32,
        wiring: MlpWiring,
    ) -> Result<GpuMlp> {
        let n = mlp.layers.len();
        let dummy = ctx.zeroed("unused", 4);
        // The weight gradient's per-workgroup partial sums, shared by the layers (their passes run
        // one after the other).
        let grad_groups = wiring.capacity.div_ceil(GRAD_ROWS).max(1);
        let widest = mlp.layers.iter().map(|l| l.n_in * l.n_out).max().unwrap_or(1);
        let partial = ctx.zeroed("weight-gradient partials", 4 * (grad_groups * widest) as u64);
        let mut layers = Vec::with_capacity(n);
        let mut outputs = Vec::with_capacity(n);
        let mut output_grads = Vec::with_capacity(n);
        for (i, layer) in mlp.layers.iter().enumerate() {
            if layer.n_in > MAX_LAYER_WIDTH || layer.n_out > MAX_LAYER_WIDTH {
                return Err(GpuError::unsupported(
                    format!("{name}.{i}"),
                    format!("{} × {}: the wgpu kernels take layers up to {MAX_LAYER_WIDTH} wide", layer.n_in, layer.n_out),
                ));
            }
            if !layer.bias.is_empty() {
                return Err(GpuError::unsupported(format!("{name}.{i}"), "a bias: the NeRF's layers have none"));
            }
            let spec = TensorSpec {
                name: format!("{name}.{i}.w"),
                params: &layer.weights,
                state: &states[i],
                sparse: false,
                l2: true,
                index: first_index + i as u32,
            };
            layers.push(Tensor::new(ctx, k, check, spec));
            outputs.push(ctx.zeroed("mlp out", 4 * (wiring.capacity * layer.n_out) as u64));
            output_grads.push(ctx.zeroed("mlp dout", 4 * (wiring.capacity * layer.n_out) as u64));
        }
        let mut passes = Vec::with_capacity(n);
        for (i, layer) in mlp.layers.iter().enumerate() {
            let act = if i + 1 == n { mlp.config.output_activation } else { mlp.config.hidden_activation };
            let act = act_of(act, &format!("{name}.{i}"))?;
            let dx_target = if i == 0 { wiring.input_grad } else { Some(&output_grads[i - 1]) };
            let dims = DenseDims { capacity: wiring.capacity as u32, write_dx: dx_target.is_some() as u32, pad: [0; 2] };
            let constants = [("N_IN", layer.n_in as f64), ("N_OUT", layer.n_out as f64), ("ACT", act as u32 as f64)];
            let kernels = ["forward", "backward", "weight_grad", "weight_grad_reduce"]
                .map(|e| Kernel::with_constants(ctx, &k.dense, e, &constants));
            let dims_buf = ctx.uniform("dense dims", &dims);
            let x = if i == 0 { wiring.input } else { &outputs[i - 1] };
            let (w, y, dy) = (&layers[i].params, &outputs[i], &output_grads[i]);
            let count = wiring.count;
            let forward = kernels[0].bind(ctx, &[(0, &dims_buf), (1, count), (2, w), (3, x), (4, y)]);
            // Without a ∂L/∂x target the kernel stops before writing it; the binding still needs a buffer.
            let dx = dx_target.unwrap_or(&dummy);
            let backward = kernels[1].bind(ctx, &[(0, &dims_buf), (1, count), (2, w), (4, y), (5, dy), (6, dx)]);
            let weight_grad = kernels[2].bind(ctx, &[(0, &dims_buf), (1, count), (3, x), (5, dy), (8, &partial)]);
            let weight_grad_reduce = kernels[3].bind(ctx, &[(0, &dims_buf), (1, count), (7, &layers[i].grad), (8, &partial)]);
            passes.push(LayerPass {
                kernels,
                forward,
                backward,
                weight_grad,
                weight_grad_reduce,
                rows: groups(wiring.capacity, 64),
                grad_groups: groups(grad_groups, 1),
                weights: groups(layer.n_in * layer.n_out, 64),
                _dims: dims_buf,
            });
        }
        Ok(GpuMlp { layers, outputs, output_grads, passes, _partials: partial })
    }

    /// Records the forward pass.
    pub fn record_forward(&self, enc: &mut wgpu::CommandEncoder) {
        for p in &self.passes {
            p.kernels[0].dispatch(enc, &p.forward, p.rows);
        }
    }

    /// Records the backward pass from `output_grads.last()`: weight gradients added into each
    /// layer's `grad`, ∂L/∂input written where the wiring says.
    pub fn record_backward(&self, enc: &mut wgpu::CommandEncoder) {
        for p in self.passes.iter().rev() {
            p.kernels[1].dispatch(enc, &p.backward, p.rows);
            p.kernels[2].dispatch(enc, &p.weight_grad, p.grad_groups);
            p.kernels[3].dispatch(enc, &p.weight_grad_reduce, p.weights);
        }
    }

    /// The MLP's output rows.
    pub fn output(&self) -> &wgpu::Buffer {
        self.outputs.last().expect("an MLP has a layer")
    }

    /// ∂L/∂output, to be written before [`Self::record_backward`].
    pub fn output_grad(&self) -> &wgpu::Buffer {
        self.output_grads.last().expect("an MLP has a layer")
    }
}
