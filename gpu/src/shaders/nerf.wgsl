// The glue of pipeline::nerf::NerfModel between its layers: σ from the density MLP's first
// output, the colour MLP's input rows [geometric features, SH(direction)], the background's SH
// rows, and the density MLP's output gradient.

struct GlueDims {
    capacity: u32,       // rows the buffers hold; live rows = min(count[0], capacity)
    geo: u32,            // geometric features g (density MLP outputs)
    density_scale: f32,  // σ = density_scale · exp(log-density), 1/m
    _pad: u32,
}

@group(0) @binding(0) var<uniform> dims: GlueDims;
@group(0) @binding(1) var<storage, read> count: array<u32>;
@group(0) @binding(2) var<storage, read> samples: array<Sample>;
@group(0) @binding(3) var<storage, read> geo: array<f32>;
@group(0) @binding(4) var<storage, read_write> sigma: array<f32>;
@group(0) @binding(5) var<storage, read_write> color_in: array<f32>;
@group(0) @binding(6) var<storage, read> dsigma: array<f32>;
@group(0) @binding(7) var<storage, read> dcolor_in: array<f32>;
@group(0) @binding(8) var<storage, read_write> dgeo: array<f32>;

const TRUNC_EXP_CLAMP: f32 = 15.0;

@compute @workgroup_size(64)
fn density_and_color_input(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let s = flat_index(gid, nwg);
    if (s >= min(count[0], dims.capacity)) { return; }
    let g = dims.geo;
    let w = g + 16u;
    sigma[s] = dims.density_scale * exp(geo[s * g]);
    for (var j = 0u; j < g; j++) { color_in[s * w + j] = geo[s * g + j]; }
    var sh: array<f32, 16>;
    sh_basis(samples[s].dir.xyz, &sh);
    for (var j = 0u; j < 16u; j++) { color_in[s * w + g + j] = sh[j]; }
}

// Background rows: SH of each sample's direction only (the rays' directions).
@compute @workgroup_size(64)
fn sh_rows(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let s = flat_index(gid, nwg);
    if (s >= min(count[0], dims.capacity)) { return; }
    var sh: array<f32, 16>;
    sh_basis(samples[s].dir.xyz, &sh);
    for (var j = 0u; j < 16u; j++) { color_in[s * 16u + j] = sh[j]; }
}

@compute @workgroup_size(64)
fn density_backward(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let s = flat_index(gid, nwg);
    if (s >= min(count[0], dims.capacity)) { return; }
    let g = dims.geo;
    let w = g + 16u;
    for (var j = 0u; j < g; j++) { dgeo[s * g + j] = dcolor_in[s * w + j]; }
    let x = geo[s * g];
    dgeo[s * g] += dsigma[s] * dims.density_scale * exp(clamp(x, -TRUNC_EXP_CLAMP, TRUNC_EXP_CLAMP));
}
