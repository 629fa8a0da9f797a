// A bias-free dense layer y = f(W·x) on row-major batches (pipeline::nn::Dense with an
// activation): one thread per row, the layer's weights (at most 64 × 64) in workgroup memory;
// backward, ∂L/∂y becomes ∂L/∂(W·x) in place and ∂L/∂x is written, and ∂L/∂W is summed over
// rows in two passes (per workgroup of rows, then over the workgroups in order).

// The layer's shape and activation are pipeline constants, so that loops have fixed trip counts
// the driver can unroll (and the row arrays stay in registers).
override N_IN: u32 = 64u;
override N_OUT: u32 = 64u;
override ACT: u32 = 0u;

struct DenseDims {
    capacity: u32,   // rows the buffers hold; live rows = min(count[0], capacity)
    write_dx: u32,
    _pad0: u32,
    _pad1: u32,
}

@group(0) @binding(0) var<uniform> dims: DenseDims;
@group(0) @binding(1) var<storage, read> count: array<u32>;
@group(0) @binding(2) var<storage, read> weights: array<f32>;
@group(0) @binding(3) var<storage, read> x: array<f32>;
@group(0) @binding(4) var<storage, read_write> y: array<f32>;
@group(0) @binding(5) var<storage, read_write> dy: array<f32>;
@group(0) @binding(6) var<storage, read_write> dx: array<f32>;
@group(0) @binding(7) var<storage, read_write> dw: array<f32>;
@group(0) @binding(8) var<storage, read_write> partial: array<f32>;   // workgroups × N_IN·N_OUT

// The weights in workgroup memory, `W[o][i]` at `o·N_IN + i`.
var<workgroup> tile: array<f32, 4096>;

// One thread per row: every thread of a workgroup reads the same weight at the same time (a
// broadcast from workgroup memory), and the row's inputs sit in registers.
@compute @workgroup_size(64)
fn forward(@builtin(local_invocation_index) li: u32, @builtin(workgroup_id) wg: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    for (var k = li; k < N_IN * N_OUT; k += 64u) { tile[k] = weights[k]; }
    workgroupBarrier();
    let row = (wg.x + wg.y * nwg.x) * 64u + li;
    if (row >= min(count[0], dims.capacity)) { return; }
    var xin: array<f32, 64>;
    for (var i = 0u; i < N_IN; i++) { xin[i] = x[row * N_IN + i]; }
    for (var o = 0u; o < N_OUT; o++) {
        var s = 0.0;
        for (var i = 0u; i < N_IN; i++) { s += tile[o * N_IN + i] * xin[i]; }
        y[row * N_OUT + o] = activate(ACT, s);
    }
}

// ∂L/∂y → ∂L/∂(W·x) in place, then ∂L/∂x = ∂L/∂(W·x) · W (when `write_dx`), one thread per row.
@compute @workgroup_size(64)
fn backward(@builtin(local_invocation_index) li: u32, @builtin(workgroup_id) wg: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    for (var k = li; k < N_IN * N_OUT; k += 64u) { tile[k] = weights[k]; }
    workgroupBarrier();
    let row = (wg.x + wg.y * nwg.x) * 64u + li;
    if (row >= min(count[0], dims.capacity)) { return; }
    var d: array<f32, 64>;
    for (var o = 0u; o < N_OUT; o++) {
        let k = row * N_OUT + o;
        d[o] = dy[k] * activation_derivative(ACT, y[k]);
        dy[k] = d[o];
    }
    if (dims.write_dx == 0u) { return; }
    for (var i = 0u; i < N_IN; i++) {
        var s = 0.0;
        for (var o = 0u; o < N_OUT; o++) { s += d[o] * tile[o * N_IN + i]; }
        dx[row * N_IN + i] = s;
    }
}

// Workgroups of the weight gradient's first pass each sum GRAD_ROWS rows, staged through
// workgroup memory STAGE_ROWS rows at a time.
const GRAD_ROWS: u32 = 256u;
const STAGE_ROWS: u32 = 32u;
// Weights per thread (at most 64 × 64 / 64).
override WEIGHTS_PER_THREAD: u32 = (N_IN * N_OUT + 63u) / 64u;

var<workgroup> stage_x: array<f32, 2048>;
var<workgroup> stage_dy: array<f32, 2048>;

// ∂L/∂W, first pass: workgroup g writes Σ over its rows of ∂L/∂(W·x) ⊗ x into `partial[g]`.
@compute @workgroup_size(64)
fn weight_grad(@builtin(local_invocation_index) li: u32, @builtin(workgroup_id) wg: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let g = wg.x + wg.y * nwg.x;
    let rows = min(count[0], dims.capacity);
    let first = g * GRAD_ROWS;
    var acc: array<f32, 64>;
    for (var base = first; base < first + GRAD_ROWS; base += STAGE_ROWS) {
        for (var k = li; k < STAGE_ROWS * N_IN; k += 64u) {
            let r = base + k / N_IN;
            var v = 0.0;
            if (r < rows) { v = x[r * N_IN + k % N_IN]; }
            stage_x[k] = v;
        }
        for (var k = li; k < STAGE_ROWS * N_OUT; k += 64u) {
            let r = base + k / N_OUT;
            var v = 0.0;
            if (r < rows) { v = dy[r * N_OUT + k % N_OUT]; }
            stage_dy[k] = v;
        }
        workgroupBarrier();
        for (var j = 0u; j < WEIGHTS_PER_THREAD; j++) {
            let k = li + 64u * j;
            if (k < N_IN * N_OUT) {
                let o = k / N_IN;
                let i = k % N_IN;
                var s = acc[j];
                for (var r = 0u; r < STAGE_ROWS; r++) { s += stage_dy[r * N_OUT + o] * stage_x[r * N_IN + i]; }
                acc[j] = s;
            }
        }
        workgroupBarrier();
    }
    for (var j = 0u; j < WEIGHTS_PER_THREAD; j++) {
        let k = li + 64u * j;
        if (k < N_IN * N_OUT) { partial[g * N_IN * N_OUT + k] = acc[j]; }
    }
}

// ∂L/∂W, second pass: one thread per weight adds the live workgroups' partials, in order, to the
// gradient (so the sum does not depend on scheduling).
@compute @workgroup_size(64)
fn weight_grad_reduce(@builtin(global_invocation_id) gid: vec3<u32>) {
    let k = gid.x;
    if (k >= N_IN * N_OUT) { return; }
    let live = (min(count[0], dims.capacity) + GRAD_ROWS - 1u) / GRAD_ROWS;
    var s = 0.0;
    for (var g = 0u; g < live; g++) { s += partial[g * N_IN * N_OUT + k]; }
    dw[k] += s;
}
