// Multiresolution hash encoding, forward and backward (pipeline::nn::hash): one thread per
// (level, sample), level-major so that a workgroup reads one level's table.

struct HashDims {
    capacity: u32,   // rows the buffers hold; live rows = min(count[0], capacity)
    levels: u32,
    features: u32,   // F, at most 8
    width: u32,      // L·F
}

struct Level {
    res: u32,
    dense: u32,
    size: u32,       // entries
    offset: u32,     // first entry of the level
}

@group(0) @binding(0) var<uniform> dims: HashDims;
@group(0) @binding(1) var<storage, read> levels: array<Level>;
@group(0) @binding(2) var<storage, read> count: array<u32>;
@group(0) @binding(3) var<storage, read> samples: array<Sample>;
@group(0) @binding(4) var<storage, read> table: array<f32>;
@group(0) @binding(5) var<storage, read_write> encoded: array<f32>;
@group(0) @binding(6) var<storage, read> dencoded: array<f32>;
@group(0) @binding(7) var<storage, read_write> table_grad: array<atomic<u32>>;

fn corner_entry(lv: Level, i: vec3<u32>) -> u32 {
    if (lv.dense != 0u) {
        let n1 = lv.res + 1u;
        return i.x + n1 * (i.y + n1 * i.z);
    }
    return (i.x ^ (i.y * 2654435761u) ^ (i.z * 805459861u)) & (lv.size - 1u);
}

// The cell's lower vertex and the fractional position in it, on level `lv`.
fn cell(lv: Level, p: vec3<f32>, frac: ptr<function, vec3<f32>>) -> vec3<u32> {
    let pos = clamp(p, vec3<f32>(0.0), vec3<f32>(1.0)) * f32(lv.res);
    let i = min(vec3<u32>(pos), vec3<u32>(lv.res - 1u));
    *frac = pos - vec3<f32>(i);
    return i;
}

fn corner_weight(frac: vec3<f32>, c: vec3<u32>) -> f32 {
    let w = select(vec3<f32>(1.0) - frac, frac, c == vec3<u32>(1u));
    return w.x * w.y * w.z;
}

fn add_table_grad(i: u32, v: f32) {
    var old = atomicLoad(&table_grad[i]);
    loop {
        let r = atomicCompareExchangeWeak(&table_grad[i], old, bitcast<u32>(bitcast<f32>(old) + v));
        if (r.exchanged) { break; }
        old = r.old_value;
    }
}

@compute @workgroup_size(64)
fn encode(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let n = min(count[0], dims.capacity);
    let idx = flat_index(gid, nwg);
    if (idx >= n * dims.levels) { return; }
    let l = idx / n;
    let s = idx % n;
    let lv = levels[l];
    var frac: vec3<f32>;
    let i = cell(lv, samples[s].pos.xyz, &frac);
    let nf = dims.features;
    var acc: array<f32, 8>;
    for (var c = 0u; c < 8u; c++) {
        let o = vec3<u32>(c & 1u, (c >> 1u) & 1u, c >> 2u);
        let w = corner_weight(frac, o);
        let e = (lv.offset + corner_entry(lv, i + o)) * nf;
        for (var f = 0u; f < nf; f++) { acc[f] += w * table[e + f]; }
    }
    for (var f = 0u; f < nf; f++) { encoded[s * dims.width + l * nf + f] = acc[f]; }
}

@compute @workgroup_size(64)
fn encode_backward(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let n = min(count[0], dims.capacity);
    let idx = flat_index(gid, nwg);
    if (idx >= n * dims.levels) { return; }
    let l = idx / n;
    let s = idx % n;
    let nf = dims.features;
    var d: array<f32, 8>;
    var any = false;
    for (var f = 0u; f < nf; f++) {
        d[f] = dencoded[s * dims.width + l * nf + f];
        any = any || d[f] != 0.0;
    }
    if (!any) { return; }
    let lv = levels[l];
    var frac: vec3<f32>;
    let i = cell(lv, samples[s].pos.xyz, &frac);
    for (var c = 0u; c < 8u; c++) {
        let o = vec3<u32>(c & 1u, (c >> 1u) & 1u, c >> 2u);
        let w = corner_weight(frac, o);
        let e = (lv.offset + corner_entry(lv, i + o)) * nf;
        for (var f = 0u; f < nf; f++) { add_table_grad(e + f, w * d[f]); }
    }
}
