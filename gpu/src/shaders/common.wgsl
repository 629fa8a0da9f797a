// Shared by every module: row indexing over 2-D dispatches, float atomics, activations.
// Prepended to each module's source (see `shaders.rs`).

// The flat thread index of a dispatch of 64-thread workgroups laid out (x, y).
fn flat_index(gid: vec3<u32>, nwg: vec3<u32>) -> u32 {
    return gid.x + gid.y * nwg.x * 64u;
}

// Activation codes, as `Act` in shaders.rs.
const ACT_NONE: u32 = 0u;
const ACT_RELU: u32 = 1u;
const ACT_SIGMOID: u32 = 2u;

fn activate(act: u32, x: f32) -> f32 {
    if (act == ACT_RELU) { return max(x, 0.0); }
    if (act == ACT_SIGMOID) { return 1.0 / (1.0 + exp(-x)); }
    return x;
}

// f'(x) from the output y = f(x) (ReLU: y > 0 exactly where x > 0).
fn activation_derivative(act: u32, y: f32) -> f32 {
    if (act == ACT_RELU) { return select(0.0, 1.0, y > 0.0); }
    if (act == ACT_SIGMOID) { return y * (1.0 - y); }
    return 1.0;
}

// Whether x is NaN or ±∞ (exponent bits all set).
fn non_finite(x: f32) -> bool {
    return (bitcast<u32>(x) & 0x7f800000u) == 0x7f800000u;
}

// Degree-3 real spherical harmonics (16 values) of a unit direction, as pipeline::nn::sh_basis.
fn sh_basis(d: vec3<f32>, out_row: ptr<function, array<f32, 16>>) {
    let x = d.x; let y = d.y; let z = d.z;
    let x2 = x * x; let y2 = y * y; let z2 = z * z;
    (*out_row)[0] = 0.2820948;
    (*out_row)[1] = -0.4886025 * y;
    (*out_row)[2] = 0.4886025 * z;
    (*out_row)[3] = -0.4886025 * x;
    (*out_row)[4] = 1.0925484 * x * y;
    (*out_row)[5] = -1.0925484 * y * z;
    (*out_row)[6] = 0.9461747 * z2 - 0.31539157;
    (*out_row)[7] = -1.0925484 * x * z;
    (*out_row)[8] = 0.5462742 * (x2 - y2);
    (*out_row)[9] = 0.5900436 * y * (3.0 * x2 - y2);
    (*out_row)[10] = 2.8906114 * x * y * z;
    (*out_row)[11] = 0.4570458 * y * (5.0 * z2 - 1.0);
    (*out_row)[12] = 0.37317633 * z * (5.0 * z2 - 3.0);
    (*out_row)[13] = 0.4570458 * x * (5.0 * z2 - 1.0);
    (*out_row)[14] = 1.4453057 * z * (x2 - y2);
    (*out_row)[15] = 0.5900436 * x * (x2 - 3.0 * y2);
}

// One sample of the network: unit-cube position (w: ray parameter t, m) and unit direction
// (w: the ray's index, as bits).
struct Sample {
    pos: vec4<f32>,
    dir: vec4<f32>,
}
