//! Rays, ray marching through the occupancy grid, and volume rendering with its exact gradient.
//!
//! Volume rendering of samples i at ray parameters tᵢ with step δ: αᵢ = 1 − e^(−σᵢδ),
//! Tᵢ = Πⱼ<ᵢ (1 − αⱼ), wᵢ = Tᵢαᵢ, C = Σ wᵢcᵢ + T_end·bg, D = Σ wᵢtᵢ. The sum stops after the
//! first sample that brings T below `min_transmittance` (early ray termination); the gradient is
//! the exact gradient of that truncated sum:
//! ∂C/∂cᵢ = wᵢ and ∂C/∂σᵢ = δ·(Tᵢ₊₁cᵢ − Sᵢ) with Sᵢ = Σₖ>ᵢ wₖcₖ + T_end·bg.
use super::field::RadianceField;
use super::model::BackgroundMode;
use super::occupancy::OccupancyGrid;
use glam::{Vec2, Vec3};
use rayon::prelude::*;
use scenes::Camera;

/// A ray in world coordinates; `dir` is unit length.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ray {
    /// Origin, world m.
    pub origin: Vec3,
    /// Unit direction, world.
    pub dir: Vec3,
}

impl Ray {
    /// The ray through image point `pixel` (pixels; pixel (i, j) has its centre at (i + ½, j + ½))
    /// of `camera`.
    pub fn through_pixel(camera: &Camera, pixel: Vec2) -> Ray {
        let d = camera.world_from_camera.transform_vector(camera.direction_camera(pixel)).normalize();
        Ray { origin: camera.centre(), dir: d }
    }
}

/// Ray parameters t (m along the unit direction) of the samples marched on one ray, starting at
/// `t_start` and stepping by `dt`, skipping cells the grid marks empty, until `t_end` or `max`
/// samples. Returns the samples and the parameter where marching stopped.
pub fn march(ray: &Ray, grid: &OccupancyGrid, t_start: f32, t_end: f32, dt: f32, max: usize, out: &mut Vec<f32>) -> f32 {
    let mut t = t_start;
    let mut n = 0;
    while t < t_end && n < max {
        let p = ray.origin + t * ray.dir;
        match grid.cell_of(p) {
            Some(c) if !grid.occupied[c] => {
                let exit = grid.cell_exit(ray.origin, ray.dir, t);
                t += ((exit - t) / dt).ceil().max(1.0) * dt;
            }
            _ => {
                out.push(t);
                n += 1;
                t += dt;
            }
        }
    }
    t
}

/// Result of compositing one ray.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Composite {
    /// Colour including the background term.
    pub color: Vec3,
    /// Expected ray parameter Σ wᵢtᵢ (m along the unit direction; not normalised by opacity).
    pub depth: f32,
    /// Opacity Σ wᵢ = 1 − T_end.
    pub opacity: f32,
    /// Transmittance left after the used samples.
    pub transmittance: f32,
    /// Samples that entered the sum (the rest lie beyond early termination).
    pub used: usize,
}

/// Composites samples (σ in 1/m, colours, parameters `ts`, step `dt`) in front of `bg`.
pub fn composite(sigma: &[f32], rgb: &[[f32; 3]], ts: &[f32], dt: f32, bg: Vec3, min_transmittance: f32) -> Composite {
    let mut trans = 1.0f32;
    let mut color = Vec3::ZERO;
    let mut depth = 0.0;
    let mut used = 0;
    for i in 0..sigma.len() {
        let alpha = 1.0 - (-sigma[i] * dt).exp();
        let w = trans * alpha;
        color += w * Vec3::from_array(rgb[i]);
        depth += w * ts[i];
        trans *= 1.0 - alpha;
        used = i + 1;
        if trans < min_transmittance {
            break;
        }
    }
    Composite { color: color + trans * bg, depth, opacity: 1.0 - trans, transmittance: trans, used }
}

/// Gradient of the composited colour: given ∂L/∂C, writes ∂L/∂σᵢ into `dsigma` and ∂L/∂cᵢ into
/// `drgb` for the used samples (zero for the rest).
#[allow(clippy::too_many_arguments)]
pub fn composite_backward(
    sigma: &[f32],
    rgb: &[[f32; 3]],
    dt: f32,
    result: &Composite,
    dl_dc: Vec3,
    dsigma: &mut [f32],
    drgb: &mut [[f32; 3]],
) {
    let mut trans = 1.0f32;
    let mut prefix = Vec3::ZERO;
    dsigma.iter_mut().for_each(|v| *v = 0.0);
    drgb.iter_mut().for_each(|v| *v = [0.0; 3]);
    for i in 0..result.used {
        let alpha = 1.0 - (-sigma[i] * dt).exp();
        let w = trans * alpha;
        let c = Vec3::from_array(rgb[i]);
        prefix += w * c;
        let t_next = trans * (1.0 - alpha);
        let suffix = result.color - prefix;
        dsigma[i] = dt * dl_dc.dot(t_next * c - suffix);
        drgb[i] = (w * dl_dc).to_array();
        trans = t_next;
    }
}

/// The distortion loss of Mip-NeRF 360 (Barron et al. 2022) on one ray's sample weights, and
/// its gradient: L = Σᵢ Σⱼ wᵢwⱼ|sᵢ − sⱼ| + δ/3 · Σᵢ wᵢ², with sᵢ = tᵢ / `length` and δ = dt / `length`
/// (ray parameters in units of `length`, the bound's diagonal, so the weight of the loss does not
/// depend on the scene's scale). It is small when a ray's weight sits in one short interval (a
/// surface) and large when it is spread along the ray (fog, floaters in front of a surface).
///
/// The light that passes the bound counts as one more weight, T_end at the point `t_far` (where
/// the ray leaves the bound; no self term): Mip-NeRF 360 spans the whole ray, and without this term the loss is
/// smallest for an empty bound whose background explains every pixel.
///
/// Adds `scale`·∂L/∂σᵢ to `dsigma` for the `used` samples and returns L. With
/// gᵢ = ∂L/∂wᵢ = 2·Σⱼ wⱼ|sᵢ − sⱼ| + 2δ/3·wᵢ (prefix sums make it O(n)) and wᵢ = Tᵢ(1 − e^(−σᵢ dt)),
/// ∂L/∂σᵢ = dt·(Tᵢ₊₁gᵢ − Σₖ>ᵢ gₖwₖ), the sum including the background weight.
#[allow(clippy::too_many_arguments)]
pub fn distortion_backward(
    sigma: &[f32],
    ts: &[f32],
    t_far: f32,
    dt: f32,
    length: f32,
    used: usize,
    scale: f32,
    dsigma: &mut [f32],
) -> f32 {
    let n = used.min(sigma.len());
    let (inv, delta) = (1.0 / length, dt / length);
    // Weights, ray parameters (units of `length`) and T after each sample; the background last.
    let mut w = Vec::with_capacity(n + 1);
    let mut s = Vec::with_capacity(n + 1);
    let mut t_next = Vec::with_capacity(n);
    let mut trans = 1.0f32;
    for (&sig, &t) in sigma[..n].iter().zip(ts) {
        let keep = (-sig * dt).exp();
        w.push(trans * (1.0 - keep));
        s.push(t * inv);
        trans *= keep;
        t_next.push(trans);
    }
    w.push(trans);
    s.push(t_far * inv);
    // Σⱼ wⱼ|sᵢ − sⱼ| = sᵢ·W<ᵢ − S<ᵢ + S>ᵢ − sᵢ·W>ᵢ, with W and S the sums of w and w·s.
    let (w_all, s_all) = w.iter().zip(&s).fold((0.0f32, 0.0f32), |(a, b), (wi, si)| (a + wi, b + wi * si));
    let (mut w_before, mut s_before) = (0.0f32, 0.0f32);
    let mut loss = 0.0f32;
    let mut g = Vec::with_capacity(n + 1);
    for (i, (&wi, &si)) in w.iter().zip(&s).enumerate() {
        let (w_after, s_after) = (w_all - w_before - wi, s_all - s_before - wi * si);
        let spread = si * w_before - s_before + s_after - si * w_after;
        // The background is a point at the far end: no interval, no self term.
        let own = if i < n { delta / 3.0 } else { 0.0 };
        loss += wi * spread + own * wi * wi;
        g.push(2.0 * spread + 2.0 * own * wi);
        w_before += wi;
        s_before += wi * si;
    }
    let mut suffix = g[n] * w[n]; // Σₖ>ᵢ gₖwₖ, starting with the background's
    for i in (0..n).rev() {
        dsigma[i] += scale * dt * (t_next[i] * g[i] - suffix);
        suffix += g[i] * w[i];
    }
    loss
}

/// What an inference render of one ray gives.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RayRender {
    /// Colour, including the background term.
    pub color: Vec3,
    /// Expected ray parameter (m along the unit direction), normalised by opacity; 0 when the ray
    /// saw nothing.
    pub depth: f32,
    /// Opacity 1 − T_end.
    pub opacity: f32,
    /// Median depth (nerfstudio's `depth`): the ray parameter (m along the unit direction) at
    /// which the opacity reaches ½, exact for the constant σ of each sample's step; the bound's
    /// exit when it never does (the model then sees the background); 0 when the ray misses the bound.
    pub median_depth: f32,
    /// Ray parameter of the first sample whose weight exceeds the given threshold, if any.
    pub first_hit: Option<f32>,
}

/// Renders rays without gradients, marching `round` occupied samples per active ray at a time so
/// that early termination also saves network evaluations. `bg` is the colour behind the bound:
/// a fixed colour, or with `None` the model's learned background along each ray (black for a
/// model trained with [`BackgroundMode::Random`]). `first_hit_weight` is the weight a sample
/// needs to count as the ray's first high-weight sample.
pub fn render_rays(
    field: &dyn RadianceField,
    grid: &OccupancyGrid,
    rays: &[Ray],
    bg: Option<Vec3>,
    first_hit_weight: f32,
) -> Vec<RayRender> {
    let mut out = vec![RayRender { color: Vec3::ZERO, depth: 0.0, opacity: 0.0, median_depth: 0.0, first_hit: None }; rays.len()];
    for (chunk_rays, chunk_out) in rays.chunks(8192).zip(out.chunks_mut(8192)) {
        let bgs = chunk_backgrounds(field, chunk_rays, bg);
        let states = march_chunk(field, grid, chunk_rays, first_hit_weight);
        for ((o, s), bg) in chunk_out.iter_mut().zip(&states).zip(&bgs) {
            let opacity = 1.0 - s.trans;
            *o = RayRender {
                color: s.color + s.trans * *bg,
                depth: if opacity > 1e-6 { s.depth / opacity } else { 0.0 },
                opacity,
                median_depth: s.median.unwrap_or(s.t_end),
                first_hit: s.first,
            };
        }
    }
    out
}

/// The colour behind the bound along each ray of a chunk: `bg`, or without it the learned
/// background (black for a model trained with a random one).
fn chunk_backgrounds(field: &dyn RadianceField, chunk_rays: &[Ray], bg: Option<Vec3>) -> Vec<Vec3> {
    match bg {
        Some(c) => vec![c; chunk_rays.len()],
        None if field.model().config.background == BackgroundMode::Learned => {
            let dirs: Vec<[f32; 3]> = chunk_rays.iter().map(|r| r.dir.to_array()).collect();
            field.background(&dirs).chunks(3).map(Vec3::from_slice).collect()
        }
        None => vec![Vec3::ZERO; chunk_rays.len()],
    }
}

/// Per ray of an inference render: (t, transmittance, colour, depth sum, samples taken, median
/// depth, first hit, done).
struct MarchState {
    t: f32,
    t_end: f32,
    trans: f32,
    color: Vec3,
    depth: f32,
    taken: usize,
    median: Option<f32>,
    first: Option<f32>,
    done: bool,
}

impl MarchState {
    /// A ray that starts marching at `t` and leaves the bound at `t_end` (m along its direction).
    fn new(t: f32, t_end: f32, done: bool) -> MarchState {
        MarchState { t, t_end, trans: 1.0, color: Vec3::ZERO, depth: 0.0, taken: 0, median: None, first: None, done }
    }

    /// Composites the sample at `t` (step `dt`, density `sigma` 1/m, colour `rgb`) behind the
    /// ones added before it.
    fn add(&mut self, t: f32, dt: f32, sigma: f32, rgb: Vec3, first_hit_weight: f32) {
        let alpha = 1.0 - (-sigma * dt).exp();
        let w = self.trans * alpha;
        if self.first.is_none() && w > first_hit_weight {
            self.first = Some(t);
        }
        self.color += w * rgb;
        self.depth += w * t;
        if self.median.is_none() && self.trans * (1.0 - alpha) <= 0.5 {
            self.median = Some(median_in_step(t, dt, sigma, self.trans));
        }
        self.trans *= 1.0 - alpha;
    }
}

/// Marches and composites a chunk of rays, `round` occupied samples per active ray at a time,
/// until each one terminates; returns their final states.
fn march_chunk(field: &dyn RadianceField, grid: &OccupancyGrid, chunk_rays: &[Ray], first_hit_weight: f32) -> Vec<MarchState> {
    let model = field.model();
    let dt = model.step_size();
    let min_t = model.config.min_transmittance;
    let max = model.config.max_samples_per_ray;
    let round = 32usize;
    let mut states: Vec<MarchState> = chunk_rays
        .iter()
        .map(|r| match model.bound.intersect(r.origin, r.dir) {
            Some((a, b)) => MarchState::new(a + 0.5 * dt, b, false),
            None => MarchState::new(0.0, 0.0, true),
        })
        .collect();
    loop {
        let active: Vec<usize> = (0..states.len()).filter(|&i| !states[i].done).collect();
        if active.is_empty() {
            break;
        }
        let marched: Vec<(Vec<f32>, f32)> = active
            .par_iter()
            .map(|&i| {
                let s = &states[i];
                let mut ts = Vec::with_capacity(round);
                let t = march(&chunk_rays[i], grid, s.t, s.t_end, dt, round.min(max - s.taken), &mut ts);
                (ts, t)
            })
            .collect();
        let mut points = Vec::new();
        let mut dirs = Vec::new();
        for (&i, (ts, _)) in active.iter().zip(&marched) {
            let r = &chunk_rays[i];
            for &t in ts {
                points.push(r.origin + t * r.dir);
                dirs.push(r.dir.to_array());
            }
        }
        let (sigma, rgb) = field.radiance(&points, &dirs);
        let mut k = 0;
        for (&i, (ts, t_next)) in active.iter().zip(&marched) {
            let s = &mut states[i];
            for &t in ts {
                if s.trans >= min_t {
                    s.add(t, dt, sigma[k], Vec3::from_slice(&rgb[3 * k..3 * k + 3]), first_hit_weight);
                }
                k += 1;
            }
            s.taken += ts.len();
            s.t = *t_next;
            s.done = s.trans < min_t || s.t >= s.t_end || s.taken >= max || ts.is_empty();
        }
    }
    states
}

/// Where in the step of length `dt` centred on `t`, with constant density `sigma` (1/m), the
/// transmittance falls from `trans` (> ½ on entry) to ½: T(s) = trans·e^(−σ s).
fn median_in_step(t: f32, dt: f32, sigma: f32, trans: f32) -> f32 {
    let into = if sigma > 0.0 { (2.0 * trans).ln() / sigma } else { dt };
    t - 0.5 * dt + into.clamp(0.0, dt)
}

/// A rendered image: colour (display space, [0, 1]) and expected z-depth (m along the optical
/// axis, 0 where the ray saw nothing), row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct RenderedView {
    /// Width, px.
    pub width: u32,
    /// Height, px.
    pub height: u32,
    /// Colours.
    pub rgb: Vec<[f32; 3]>,
    /// Expected z-depth, m.
    pub depth_z: Vec<f32>,
    /// Median z-depth (see [`RayRender::median_depth`]), m.
    pub median_depth_z: Vec<f32>,
    /// Opacity per pixel.
    pub opacity: Vec<f32>,
}

/// Renders a whole camera image through the pixel centres in front of the fixed colour `bg`.
pub fn render_view(field: &dyn RadianceField, grid: &OccupancyGrid, camera: &Camera, bg: Vec3) -> RenderedView {
    render_view_bg(field, grid, camera, Some(bg))
}

/// Renders a whole camera image through the pixel centres; `bg` as in [`render_rays`].
pub fn render_view_bg(field: &dyn RadianceField, grid: &OccupancyGrid, camera: &Camera, bg: Option<Vec3>) -> RenderedView {
    let (w, h) = (camera.width, camera.height);
    let forward = camera.world_from_camera.transform_vector(Vec3::Z);
    let rays: Vec<Ray> =
        (0..w * h).map(|i| Ray::through_pixel(camera, Vec2::new((i % w) as f32 + 0.5, (i / w) as f32 + 0.5))).collect();
    let res = render_rays(field, grid, &rays, bg, 0.5);
    RenderedView {
        width: w,
        height: h,
        rgb: res.iter().map(|r| r.color.clamp(Vec3::ZERO, Vec3::ONE).to_array()).collect(),
        depth_z: res.iter().zip(&rays).map(|(r, ray)| r.depth * ray.dir.dot(forward)).collect(),
        median_depth_z: res.iter().zip(&rays).map(|(r, ray)| r.median_depth * ray.dir.dot(forward)).collect(),
        opacity: res.iter().map(|r| r.opacity).collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn composite_gradient_matches_finite_differences() {
        let n = 12;
        let sigma: Vec<f32> = (0..n).map(|i| 5.0 + 40.0 * scenes::rng::uniform(1, &[i])).collect();
        let rgb: Vec<[f32; 3]> = (0..n).map(|i| std::array::from_fn(|c| scenes::rng::uniform(2, &[i, c as u64]))).collect();
        let ts: Vec<f32> = (0..n).map(|i| 0.1 + 0.01 * i as f32).collect();
        let (dt, bg) = (0.01, Vec3::new(0.2, 0.7, 0.4));
        let g = Vec3::new(0.3, -1.0, 0.6);
        let loss = |s: &[f32], c: &[[f32; 3]]| composite(s, c, &ts, dt, bg, 0.0).color.dot(g) as f64;
        let res = composite(&sigma, &rgb, &ts, dt, bg, 0.0);
        assert_eq!(res.used, n as usize);
        let mut ds = vec![0.0; n as usize];
        let mut dc = vec![[0.0; 3]; n as usize];
        composite_backward(&sigma, &rgb, dt, &res, g, &mut ds, &mut dc);
        for i in 0..n as usize {
            let h = 1e-2;
            let (mut p, mut m) = (sigma.clone(), sigma.clone());
            p[i] += h;
            m[i] -= h;
            let fd = (loss(&p, &rgb) - loss(&m, &rgb)) / (2.0 * h as f64);
            assert!((fd - ds[i] as f64).abs() < 1e-4 + 1e-2 * fd.abs(), "dσ[{i}]: fd {fd} vs {}", ds[i]);
            for c in 0..3 {
                let (mut p, mut m) = (rgb.clone(), rgb.clone());
                p[i][c] += 1e-2;
                m[i][c] -= 1e-2;
                let fd = (loss(&sigma, &p) - loss(&sigma, &m)) / 2e-2;
                assert!((fd - dc[i][c] as f64).abs() < 1e-4 + 1e-2 * fd.abs(), "dc[{i}][{c}]: fd {fd} vs {}", dc[i][c]);
            }
        }
    }

    #[test]
    fn distortion_gradient_matches_finite_differences() {
        let n = 10;
        let sigma: Vec<f32> = (0..n).map(|i| 2.0 + 30.0 * scenes::rng::uniform(3, &[i])).collect();
        let ts: Vec<f32> = (0..n).map(|i| 0.2 + 0.01 * i as f32).collect();
        let (dt, length, far) = (0.01, 0.8, 0.5);
        let loss = |s: &[f32]| distortion_backward(s, &ts, far, dt, length, n as usize, 0.0, &mut vec![0.0; n as usize]) as f64;
        let mut ds = vec![0.0; n as usize];
        distortion_backward(&sigma, &ts, far, dt, length, n as usize, 1.0, &mut ds);
        for i in 0..n as usize {
            let h = 1e-2;
            let (mut p, mut m) = (sigma.clone(), sigma.clone());
            p[i] += h;
            m[i] -= h;
            let fd = (loss(&p) - loss(&m)) / (2.0 * h as f64);
            assert!((fd - ds[i] as f64).abs() < 1e-6 + 1e-2 * fd.abs(), "dσ[{i}]: fd {fd} vs {}", ds[i]);
        }
        // Known values, δ = dt/length: an opaque sample leaves only its self term δ/3; half the
        // light stopped at s = 0.1/length and half passing to the far end 0.5/length adds 2·¼·0.4/length.
        let one = distortion_backward(&[1e4], &[0.5], 0.9, dt, length, 1, 0.0, &mut [0.0]);
        assert!((one - dt / length / 3.0).abs() < 1e-6, "{one}");
        let k = (0.5f32).ln().abs() / dt; // α = ½
        let half = distortion_backward(&[k], &[0.1], 0.5, dt, length, 1, 0.0, &mut [0.0]);
        let want = 2.0 * 0.25 * (0.4 / length) + dt / length / 3.0 * 0.25;
        assert!((half - want).abs() < 1e-5, "{half} vs {want}");
        // An empty bound costs nothing: all the light reaches the background.
        assert!(distortion_backward(&[0.0; 3], &[0.1, 0.2, 0.3], 0.5, dt, length, 3, 0.0, &mut [0.0; 3]) < 1e-6);
    }

    #[test]
    fn background_enters_the_colour_with_the_remaining_transmittance() {
        // The trainer's background gradient is ∂C/∂bg = T_end: check it by finite differences.
        let sigma = [3.0, 20.0, 8.0];
        let rgb = [[0.1, 0.5, 0.9], [0.7, 0.2, 0.3], [0.4, 0.4, 0.1]];
        let ts = [0.1, 0.11, 0.12];
        let bg = Vec3::new(0.3, 0.6, 0.2);
        let res = composite(&sigma, &rgb, &ts, 0.01, bg, 1e-4);
        let h = 1e-2;
        for c in 0..3 {
            let mut d = Vec3::ZERO;
            d[c] = h;
            let fd = (composite(&sigma, &rgb, &ts, 0.01, bg + d, 1e-4).color[c]
                - composite(&sigma, &rgb, &ts, 0.01, bg - d, 1e-4).color[c])
                / (2.0 * h);
            assert!((fd - res.transmittance).abs() < 1e-4, "channel {c}: fd {fd} vs T {}", res.transmittance);
        }
        assert!(res.transmittance > 0.5 && res.transmittance < 1.0);
    }

    #[test]
    fn the_median_depth_of_a_uniform_slab_is_where_half_the_light_is_stopped() {
        // A slab of σ = 40 /m from t = 0.3 m: T(t) = exp(−σ (t − 0.3)) is ½ at 0.3 + ln 2 / σ,
        // whatever the step; the expected depth lies deeper, at 0.3 + 1/σ for a thick slab.
        let sigma = 40.0f32;
        for dt in [0.001f32, 0.003, 0.01] {
            let mut s = MarchState::new(0.3 + 0.5 * dt, 1.0, false);
            let mut t = s.t;
            while t < 1.0 {
                s.add(t, dt, sigma, Vec3::ONE, 0.5);
                t += dt;
            }
            let want = 0.3 + std::f32::consts::LN_2 / sigma;
            let median = s.median.expect("the slab stops half the light");
            assert!((median - want).abs() < 1e-5, "dt {dt}: median {median} vs {want}");
            assert!((s.depth / (1.0 - s.trans) - (0.3 + 1.0 / sigma)).abs() < dt, "dt {dt}: expected {}", s.depth);
        }
        // A ray that stops less than half the light has no median of its own.
        let mut thin = MarchState::new(0.3, 1.0, false);
        thin.add(0.3, 0.01, 10.0, Vec3::ONE, 0.5);
        assert_eq!(thin.median, None);
    }

    #[test]
    fn opaque_sample_terminates_the_ray_and_hides_the_background() {
        let res = composite(&[0.0, 1e4, 3.0], &[[1.0; 3], [0.2, 0.4, 0.6], [1.0; 3]], &[0.0, 0.5, 0.6], 0.01, Vec3::ONE, 1e-4);
        assert_eq!(res.used, 2);
        assert!((res.color - Vec3::new(0.2, 0.4, 0.6)).length() < 1e-3);
        assert!((res.depth - 0.5).abs() < 1e-3);
    }
}
