// One training step's rays (pipeline::nerf::train): a pixel drawn uniformly over all training
// views, its ray marched through the occupancy grid into samples; then, per ray, compositing in
// front of the random or learned background, the loss and its gradient w.r.t. each sample's σ
// and colour.

// The tensor index the loss reports as in the non-finite check (after every parameter tensor).
const LOSS_TENSOR: u32 = 1000u;

struct StepDims {
    n_rays: u32,
    capacity: u32,           // samples the buffers hold
    max_samples: u32,        // per ray
    n_views: u32,
    total_pixels: u32,
    seed: u32,
    step: u32,
    learned_bg: u32,         // 1: opaque pixels use the learned background this step
    grid_res: u32,
    huber: u32,              // 1: Huber (δ 0.1), 0: L2
    _pad0: u32,
    _pad1: u32,
    bound_min: vec4<f32>,
    bound_max: vec4<f32>,
    dt: f32,                 // m
    min_transmittance: f32,
    loss_scale: f32,         // 2 / (3 · rays)
    _pad2: f32,
}

struct Camera {
    rot0: vec4<f32>,         // rows of world_from_camera's rotation; w: translation
    rot1: vec4<f32>,
    rot2: vec4<f32>,
    intrinsics: vec4<f32>,   // fx, fy, cx, cy (px)
    size: vec4<u32>,         // width, height, first pixel in `pixels`, 0
}

struct RayRecord {
    origin: vec4<f32>,
    dir: vec4<f32>,
    target_rgb: vec4<f32>,   // w: 1 where the learned background is used
    bg: vec4<f32>,           // the random background colour
    span: vec4<u32>,         // first sample, samples, valid (fitted in the buffers), 0
}

@group(0) @binding(0) var<uniform> dims: StepDims;
@group(0) @binding(1) var<storage, read> cameras: array<Camera>;
@group(0) @binding(2) var<storage, read> pixels: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read> occupied: array<u32>;
@group(0) @binding(4) var<storage, read_write> counter: array<atomic<u32>>;
@group(0) @binding(5) var<storage, read_write> bg_rows: array<Sample>;   // one row per ray: its direction, for the background
@group(0) @binding(6) var<storage, read_write> rays: array<RayRecord>;
// Compositing.
@group(0) @binding(7) var<storage, read> sigma: array<f32>;
@group(0) @binding(8) var<storage, read> rgb: array<f32>;
@group(0) @binding(9) var<storage, read> bg_rgb: array<f32>;
@group(0) @binding(10) var<storage, read_write> dsigma: array<f32>;
@group(0) @binding(11) var<storage, read_write> drgb: array<f32>;
@group(0) @binding(12) var<storage, read_write> dbg: array<f32>;
@group(0) @binding(13) var<storage, read_write> ray_loss: array<f32>;
@group(0) @binding(14) var<storage, read_write> marched: array<Sample>;
@group(0) @binding(15) var<storage, read_write> check: array<atomic<u32>>;   // as adam.wgsl's check_finite

fn pcg(v: u32) -> u32 {
    let s = v * 747796405u + 2891336453u;
    let w = ((s >> ((s >> 28u) + 4u)) ^ s) * 277803737u;
    return (w >> 22u) ^ w;
}

fn random_bits(ray: u32, d: u32) -> u32 {
    return pcg(pcg(pcg(pcg(dims.seed) ^ dims.step) ^ ray) ^ d);
}

fn random01(ray: u32, d: u32) -> f32 {
    return f32(random_bits(ray, d) >> 8u) / 16777216.0;
}

fn occupied_at(p: vec3<f32>) -> bool {
    let ext = dims.bound_max.xyz - dims.bound_min.xyz;
    let u = (p - dims.bound_min.xyz) / ext;
    if (any(u < vec3<f32>(0.0)) || any(u > vec3<f32>(1.0))) { return true; }
    let r = dims.grid_res;
    let c = min(vec3<u32>(u * f32(r)), vec3<u32>(r - 1u));
    let k = c.x + r * (c.y + r * c.z);
    return (occupied[k >> 5u] & (1u << (k & 31u))) != 0u;
}

fn cell_exit(o: vec3<f32>, d: vec3<f32>, t: f32) -> f32 {
    let r = f32(dims.grid_res);
    let size = (dims.bound_max.xyz - dims.bound_min.xyz) / r;
    let p = o + t * d;
    let c = clamp(floor((p - dims.bound_min.xyz) / size), vec3<f32>(0.0), vec3<f32>(r - 1.0));
    let lo = dims.bound_min.xyz + c * size;
    let hi = lo + size;
    let inv = 1.0 / d;
    let a = (hi - o) * inv;
    let b = (lo - o) * inv;
    let m = max(a, b);
    return min(m.x, min(m.y, m.z));
}

// The next sample's parameter from t: t itself where the cell is occupied, else past the empty
// cell in whole steps (pipeline::nerf::render::march).
fn advance(o: vec3<f32>, d: vec3<f32>, t: f32) -> f32 {
    var tt = t;
    for (var guard = 0u; guard < 4096u; guard++) {
        if (occupied_at(o + tt * d)) { return tt; }
        let exit = cell_exit(o, d, tt);
        tt += max(ceil((exit - tt) / dims.dt), 1.0) * dims.dt;
    }
    return tt;
}

@compute @workgroup_size(64)
fn generate(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let r = flat_index(gid, nwg);
    if (r >= dims.n_rays) { return; }
    // The pixel, uniformly over all views' pixels.
    var k = random_bits(r, 0u) % dims.total_pixels;
    var v = 0u;
    for (; v + 1u < dims.n_views; v++) {
        if (k < cameras[v + 1u].size.z) { break; }
    }
    let cam = cameras[v];
    let local = k - cam.size.z;
    let px = f32(local % cam.size.x) + random01(r, 1u);
    let py = f32(local / cam.size.x) + random01(r, 2u);
    let dc = vec3<f32>((px - cam.intrinsics.z) / cam.intrinsics.x, (py - cam.intrinsics.w) / cam.intrinsics.y, 1.0);
    let d = normalize(vec3<f32>(dot(cam.rot0.xyz, dc), dot(cam.rot1.xyz, dc), dot(cam.rot2.xyz, dc)));
    let o = vec3<f32>(cam.rot0.w, cam.rot1.w, cam.rot2.w);
    let bg = vec3<f32>(random01(r, 3u), random01(r, 4u), random01(r, 5u));
    let c = pixels[k];
    let target_rgb = c.rgb * c.a + bg * (1.0 - c.a);
    let learned = dims.learned_bg != 0u && c.a >= 1.0;
    // The bound's slab test.
    let inv = 1.0 / d;
    let t0 = (dims.bound_min.xyz - o) * inv;
    let t1 = (dims.bound_max.xyz - o) * inv;
    let lo = min(t0, t1);
    let hi = max(t0, t1);
    let near = max(max(lo.x, max(lo.y, lo.z)), 0.0);
    let far = min(hi.x, min(hi.y, hi.z));
    var n = 0u;
    let start = near + random01(r, 6u) * dims.dt;
    if (far > near) {
        var t = advance(o, d, start);
        while (t < far && n < dims.max_samples) {
            n += 1u;
            t = advance(o, d, t + dims.dt);
        }
    }
    let base = atomicAdd(&counter[0], n);
    var valid = 1u;
    if (base + n > dims.capacity) {
        valid = 0u;
        n = 0u;
    }
    let ext = dims.bound_max.xyz - dims.bound_min.xyz;
    if (n > 0u) {
        var t = advance(o, d, start);
        for (var j = 0u; j < n; j++) {
            marched[base + j] = Sample(vec4<f32>((o + t * d - dims.bound_min.xyz) / ext, t), vec4<f32>(d, bitcast<f32>(r)));
            t = advance(o, d, t + dims.dt);
        }
    }
    rays[r] = RayRecord(vec4<f32>(o, 0.0), vec4<f32>(d, 0.0), vec4<f32>(target_rgb, select(0.0, 1.0, learned)),
        vec4<f32>(bg, 0.0), vec4<u32>(base, n, valid, 0u));
    // The background layer's input row for this ray.
    bg_rows[r] = Sample(vec4<f32>(0.0), vec4<f32>(d, bitcast<f32>(r)));
}

@compute @workgroup_size(64)
fn composite(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let r = flat_index(gid, nwg);
    if (r >= dims.n_rays) { return; }
    let rec = rays[r];
    let learned = rec.target_rgb.w > 0.5;
    if (rec.span.z == 0u) {
        ray_loss[r] = 0.0;
        dbg[3u * r] = 0.0; dbg[3u * r + 1u] = 0.0; dbg[3u * r + 2u] = 0.0;
        return;
    }
    let base = rec.span.x;
    let n = rec.span.y;
    var bg = rec.bg.xyz;
    if (learned) { bg = vec3<f32>(bg_rgb[3u * r], bg_rgb[3u * r + 1u], bg_rgb[3u * r + 2u]); }
    var trans = 1.0;
    var color = vec3<f32>(0.0);
    var used = 0u;
    for (var j = 0u; j < n; j++) {
        let s = base + j;
        let alpha = 1.0 - exp(-sigma[s] * dims.dt);
        color += trans * alpha * vec3<f32>(rgb[3u * s], rgb[3u * s + 1u], rgb[3u * s + 2u]);
        trans *= 1.0 - alpha;
        used = j + 1u;
        if (trans < dims.min_transmittance) { break; }
    }
    let final_color = color + trans * bg;
    let err = final_color - rec.target_rgb.xyz;
    var half_grad = err;
    if (dims.huber != 0u) { half_grad = clamp(err, vec3<f32>(-0.1), vec3<f32>(0.1)); }
    let derr = half_grad * dims.loss_scale;
    var t_acc = 1.0;
    var prefix = vec3<f32>(0.0);
    for (var j = 0u; j < n; j++) {
        let s = base + j;
        if (j >= used) {
            dsigma[s] = 0.0;
            drgb[3u * s] = 0.0; drgb[3u * s + 1u] = 0.0; drgb[3u * s + 2u] = 0.0;
            continue;
        }
        let alpha = 1.0 - exp(-sigma[s] * dims.dt);
        let w = t_acc * alpha;
        let c = vec3<f32>(rgb[3u * s], rgb[3u * s + 1u], rgb[3u * s + 2u]);
        prefix += w * c;
        let t_next = t_acc * (1.0 - alpha);
        dsigma[s] = dims.dt * dot(derr, t_next * c - (final_color - prefix));
        let dc = w * derr;
        drgb[3u * s] = dc.x; drgb[3u * s + 1u] = dc.y; drgb[3u * s + 2u] = dc.z;
        t_acc = t_next;
    }
    var db = vec3<f32>(0.0);
    if (learned) { db = derr * trans; }
    dbg[3u * r] = db.x; dbg[3u * r + 1u] = db.y; dbg[3u * r + 2u] = db.z;
    ray_loss[r] = dot(err, err);
    if (non_finite(ray_loss[r])) {
        atomicAdd(&check[0], 1u);
        atomicMin(&check[1], LOSS_TENSOR);
    }
}
