// Adam on one tensor (pipeline::nn::AdamConfig::update): consumes the gradient (leaves it at
// zero). Where the step's gradient check found a non-finite value (`flag[0] != 0`), nothing is
// updated and the gradient is cleared, as the CPU trainer drops that step's gradient.
// Also: the non-finite check itself.

struct AdamDims {
    n: u32,
    sparse: u32,
    tensor: u32,     // index of the tensor, for the check's report
    _pad: u32,
    beta1: f32,
    beta2: f32,
    epsilon: f32,
    step: f32,       // bias-corrected learning rate lr·√(1 − β₂ᵗ)/(1 − β₁ᵗ)
    l2: f32,
    _pad1: f32,
    _pad2: f32,
    _pad3: f32,
}

@group(0) @binding(0) var<uniform> dims: AdamDims;
@group(0) @binding(1) var<storage, read_write> params: array<f32>;
@group(0) @binding(2) var<storage, read_write> grads: array<f32>;
@group(0) @binding(3) var<storage, read_write> m: array<f32>;
@group(0) @binding(4) var<storage, read_write> v: array<f32>;
@group(0) @binding(5) var<storage, read> flag: array<u32>;
@group(0) @binding(6) var<storage, read_write> check: array<atomic<u32>>;

@compute @workgroup_size(64)
fn adam(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = flat_index(gid, nwg);
    if (i >= dims.n) { return; }
    let g0 = grads[i];
    grads[i] = 0.0;
    if (flag[0] != 0u) { return; }
    if (dims.sparse != 0u && g0 == 0.0) { return; }
    let g = g0 + dims.l2 * params[i];
    let mi = dims.beta1 * m[i] + (1.0 - dims.beta1) * g;
    let vi = dims.beta2 * v[i] + (1.0 - dims.beta2) * g * g;
    m[i] = mi;
    v[i] = vi;
    params[i] = params[i] - dims.step * mi / (sqrt(vi) + dims.epsilon);
}

// check[0]: non-finite entries seen; check[1]: the lowest tensor index holding one.
@compute @workgroup_size(64)
fn check_finite(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = flat_index(gid, nwg);
    if (i >= dims.n) { return; }
    if (non_finite(grads[i])) {
        atomicAdd(&check[0], 1u);
        atomicMin(&check[1], dims.tensor);
    }
}
