//! Rendering views and whole rigs into the output layout.
//!
//! ```text
//! <out>/scene.json, <out>/meshes/<object>.obj       ResolvedScene::export (cameras as rendered)
//! <out>/<rig>/transforms.json                       instant-ngp / nerfstudio, OpenGL camera axes
//! <out>/<rig>/images/<cam>.png  [images/<cam>.exr]  sRGB image [linear f32 RGB on request]
//! <out>/<rig>/depth/<cam>.exr                       first-surface z-depth, m, 0 = no return
//! <out>/<rig>/depth_opaque/<cam>.exr                first-opaque-surface z-depth, m, 0 = no return
//! <out>/<rig>/normals/<cam>.exr                     first-surface normal, world frame
//! <out>/<rig>/mask/<cam>.png                        16-bit object ids, 0 = background and desk
//! ```
//! (see [`crate::film`] for the buffers). Every file is written to a temporary name and renamed.
use crate::error::{RenderError, Result};
use crate::film::ViewBuffers;
use crate::integrator::{CausticMode, RayCounts, ground_truth, radiance};
use crate::sampling::{Sampler, string_key};
use crate::scene::RenderScene;
use glam::{Mat3, Vec2, Vec3};
use rayon::prelude::*;
use scenes::frame::TransformsJson;
use scenes::limits::{MAX_DEPTH, MAX_IMAGE_SIDE, MAX_SPP, MAX_VIEW_MEMORY_BYTES, MIN_IMAGE_SIDE};
use scenes::{Camera, RenderSettings, ResolvedScene, Rig};
use std::path::Path;
use std::time::Instant;

/// Which rigs to render.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RigSelection {
    /// Every rig of the scene.
    All,
    /// The rig of this name.
    Named(String),
}

/// Settings of a render. Build with [`RenderOptions::from_settings`] and override fields.
#[derive(Debug, Clone, PartialEq)]
pub struct RenderOptions {
    /// Camera samples per pixel (≥ 1).
    pub spp: u32,
    /// Maximum number of scattering events per path (1 … 1024).
    pub max_depth: u32,
    /// Also write `images/<cam>.exr` in linear light.
    pub write_linear_exr: bool,
    /// Seed of every random number (the scene's seed by default).
    pub seed: u64,
    /// Per-sample radiance clamp: a sample whose largest RGB component exceeds this is scaled
    /// down to it (suppresses rare caustic fireflies at the cost of a little energy); 0 = off.
    pub clamp: f32,
    /// How area light reaches surfaces through glass (default [`CausticMode::Transparent`]:
    /// clean glass shadows at training-data sample counts; `Exact` for true caustics).
    pub caustics: CausticMode,
    /// Rigs to render.
    pub rigs: RigSelection,
    /// Keep only the first N cameras of each rig (the panoramic orbit's prefixes cover its band evenly).
    pub views: Option<usize>,
    /// Then keep only the views a NeRF trained with this `--holdout-every` holds out (camera
    /// index i with i mod K = K / 2, as `pipeline::nerf::Dataset::split`): their clean
    /// references at a higher sample count.
    pub holdout_every: Option<usize>,
    /// Override the image width, px (intrinsics are scaled; height follows the aspect unless set).
    pub width: Option<u32>,
    /// Override the image height, px.
    pub height: Option<u32>,
    /// Side of the square tiles rendered in parallel, px.
    pub tile: u32,
}

impl RenderOptions {
    /// Options from a scene's render settings and seed: every rig, clamp 20, transparent glass shadows.
    pub fn from_settings(settings: &RenderSettings, seed: u64) -> Self {
        RenderOptions {
            spp: settings.spp,
            max_depth: settings.max_depth,
            write_linear_exr: settings.write_linear_exr,
            seed,
            clamp: 20.0,
            caustics: CausticMode::Transparent,
            rigs: RigSelection::All,
            views: None,
            holdout_every: None,
            width: None,
            height: None,
            tile: 16,
        }
    }

    /// Checks every setting against the limits scene specs have ([`scenes::limits::MAX_SPP`],
    /// [`scenes::limits::MAX_DEPTH`], image sides within [`scenes::limits::MIN_IMAGE_SIDE`] …
    /// [`scenes::limits::MAX_IMAGE_SIDE`]); the error names the setting and value.
    pub fn validate(&self) -> Result<()> {
        if !(1..=MAX_SPP).contains(&self.spp) {
            return Err(RenderError::setting("spp", self.spp, format!("must be in 1 … {MAX_SPP}")));
        }
        if !(1..=MAX_DEPTH).contains(&self.max_depth) {
            return Err(RenderError::setting("max_depth", self.max_depth, format!("must be in 1 … {MAX_DEPTH}")));
        }
        if !(self.clamp >= 0.0 && self.clamp.is_finite()) {
            return Err(RenderError::setting("clamp", self.clamp, "must be finite and ≥ 0 (0 = off)"));
        }
        if self.views == Some(0) {
            return Err(RenderError::setting("views", 0, "must be ≥ 1"));
        }
        if self.holdout_every == Some(0) {
            return Err(RenderError::setting("holdout_every", 0, "must be ≥ 1"));
        }
        for (name, v) in [("width", self.width), ("height", self.height)] {
            if let Some(v) = v
                && !(MIN_IMAGE_SIDE..=MAX_IMAGE_SIDE).contains(&v)
            {
                return Err(RenderError::setting(name, v, format!("must be in {MIN_IMAGE_SIDE} … {MAX_IMAGE_SIDE} px")));
            }
        }
        if self.tile == 0 {
            return Err(RenderError::setting("tile", 0, "must be ≥ 1"));
        }
        Ok(())
    }
}

/// Estimated peak memory, bytes, of rendering one `width × height` view: its
/// [`ViewBuffers`] (RGB, two depths, normals, mask), the per-tile pixel records the threads
/// return, and the largest encoded image (linear RGB EXR) built while writing it. The BVH and
/// scene come on top, once for all views.
pub fn view_memory_bytes(width: u32, height: u32) -> u64 {
    let film = 2 * std::mem::size_of::<Vec3>() + 2 * std::mem::size_of::<f32>() + std::mem::size_of::<u16>();
    // Per pixel of a tile: its ground-truth record and its splat sums (Σ w·L, Σ w).
    let tiles = std::mem::size_of::<TruthRecord>() + std::mem::size_of::<Vec3>() + std::mem::size_of::<f32>();
    let encoder = std::mem::size_of::<Vec3>();
    width as u64 * height as u64 * (film + tiles + encoder) as u64
}

/// Checks that every camera of `rigs` fits [`MAX_VIEW_MEMORY_BYTES`] by
/// [`view_memory_bytes`] (views are rendered one after the other); the error names the view,
/// the estimate and the limit.
pub fn check_memory(rigs: &[Rig]) -> Result<()> {
    for r in rigs {
        for c in &r.cameras {
            let need = view_memory_bytes(c.width, c.height);
            if need > MAX_VIEW_MEMORY_BYTES {
                let gib = |b: u64| b as f64 / (1u64 << 30) as f64;
                return Err(RenderError::InvalidScene(format!(
                    "view `{}/{}` of {} × {} px needs about {:.1} GiB of image and ground-truth buffers, over the limit of {:.1} GiB; render it smaller (--width/--height)",
                    r.name,
                    c.name,
                    c.width,
                    c.height,
                    gib(need),
                    gib(MAX_VIEW_MEMORY_BYTES)
                )));
            }
        }
    }
    Ok(())
}

/// Timing and ray counts of one rendered view.
#[derive(Debug, Clone, PartialEq)]
pub struct ViewStats {
    /// Rig name.
    pub rig: String,
    /// Camera name.
    pub camera: String,
    /// Wall time of the view's path tracing and ground truth, s (file writing excluded).
    pub seconds: f64,
    /// Rays traced by the path tracer (ground-truth rays excluded).
    pub rays: RayCounts,
    /// Camera samples: pixels × spp.
    pub camera_samples: u64,
}

/// What [`render_scene`] did.
#[derive(Debug, Clone, PartialEq)]
pub struct RenderSummary {
    /// Per view, in rendering order.
    pub views: Vec<ViewStats>,
    /// Wall time of the whole call, s (scene preparation and file writing included).
    pub total_seconds: f64,
    /// Time to build the BVH and prepare the scene, s.
    pub prepare_seconds: f64,
    /// Triangles in the BVH.
    pub triangles: usize,
}

impl RenderSummary {
    /// Sum of the views' tracing times, s.
    pub fn trace_seconds(&self) -> f64 {
        self.views.iter().map(|v| v.seconds).sum()
    }
    /// All rays traced.
    pub fn rays(&self) -> RayCounts {
        let mut r = RayCounts::default();
        for v in &self.views {
            r.add(&v.rays);
        }
        r
    }
    /// Rays per second of tracing time (all threads together).
    pub fn rays_per_second(&self) -> f64 {
        self.rays().total() as f64 / self.trace_seconds().max(1e-9)
    }
    /// Camera samples per second of tracing time.
    pub fn samples_per_second(&self) -> f64 {
        self.views.iter().map(|v| v.camera_samples).sum::<u64>() as f64 / self.trace_seconds().max(1e-9)
    }
}

/// A camera resized to `width × height` with its intrinsics scaled accordingly.
pub fn resized(camera: &Camera, width: Option<u32>, height: Option<u32>) -> Camera {
    let (w0, h0) = (camera.width as f32, camera.height as f32);
    let (w, h) = match (width, height) {
        (None, None) => return camera.clone(),
        (Some(w), Some(h)) => (w, h),
        (Some(w), None) => (w, ((w as f32 * h0 / w0).round() as u32).max(1)),
        (None, Some(h)) => (((h as f32 * w0 / h0).round() as u32).max(1), h),
    };
    let (sx, sy) = (w as f32 / w0, h as f32 / h0);
    Camera {
        width: w,
        height: h,
        fx: camera.fx * sx,
        fy: camera.fy * sy,
        cx: camera.cx * sx,
        cy: camera.cy * sy,
        ..camera.clone()
    }
}

/// The rigs `opts` selects, with the view count and size overrides applied.
pub fn planned_rigs(scene: &ResolvedScene, opts: &RenderOptions) -> Result<Vec<Rig>> {
    let available = || scene.rigs.iter().map(|r| r.name.as_str()).collect::<Vec<_>>().join(", ");
    let chosen: Vec<&Rig> = match &opts.rigs {
        RigSelection::All => scene.rigs.iter().collect(),
        RigSelection::Named(n) => {
            vec![scene.rig(n).ok_or_else(|| RenderError::UnknownRig { name: n.clone(), available: available() })?]
        }
    };
    if chosen.is_empty() {
        return Err(RenderError::InvalidScene("the scene has no camera rig".into()));
    }
    chosen
        .into_iter()
        .map(|r| {
            let n = opts.views.unwrap_or(usize::MAX).min(r.cameras.len());
            if n == 0 {
                return Err(RenderError::InvalidScene(format!("rig `{}` has no camera", r.name)));
            }
            let held_out = |i: usize| opts.holdout_every.is_none_or(|k| k > 0 && i % k == k / 2);
            let cameras: Vec<Camera> = r.cameras[..n]
                .iter()
                .enumerate()
                .filter(|(i, _)| held_out(*i))
                .map(|(_, c)| resized(c, opts.width, opts.height))
                .collect();
            if cameras.is_empty() {
                return Err(RenderError::InvalidScene(format!(
                    "rig `{}`: none of its {n} views is held out with holdout_every {:?}",
                    r.name, opts.holdout_every
                )));
            }
            for c in &cameras {
                // A size that follows the aspect may fall outside the limits the other one met.
                scenes::limits::check_image(&format!("rig `{}` camera `{}` (as rendered)", r.name, c.name), c.width, c.height)?;
                if !(c.fx > 0.0 && c.fy > 0.0) {
                    return Err(RenderError::InvalidScene(format!(
                        "camera `{}` of rig `{}` has an empty image or focal length",
                        c.name, r.name
                    )));
                }
            }
            Ok(Rig { name: r.name.clone(), cameras })
        })
        .collect()
}

/// Ground truth of one pixel of a tile: index, depth, opaque depth, normal, instance id.
type TruthRecord = (usize, f32, f32, Vec3, u16);

/// The weighted radiance a tile's samples splat into the film: the tile's pixels and a margin
/// of one pixel on every side (the tent filter's radius), row-major from `origin`.
struct TileFilm {
    /// Film pixel (x, y) of the first entry (may be −1: outside the image).
    origin: (i32, i32),
    /// Entries per row.
    width: i32,
    /// Σ w·L per entry (linear RGB).
    weighted: Vec<Vec3>,
    /// Σ w per entry.
    weights: Vec<f32>,
}

impl TileFilm {
    fn new(x0: i32, y0: i32, x1: i32, y1: i32) -> Self {
        let (width, height) = (x1 - x0 + 2, y1 - y0 + 2);
        let n = (width * height) as usize;
        TileFilm { origin: (x0 - 1, y0 - 1), width, weighted: vec![Vec3::ZERO; n], weights: vec![0.0; n] }
    }

    /// Splats radiance `l` of a sample at film position (x + u.x, y + u.y) (px, u in [0, 1)²,
    /// pixel centres at k + 0.5) into the 2 × 2 pixels whose tent filter of radius 1 covers it,
    /// weight (1 − |dx|)(1 − |dy|). Pixel (x, y) must lie in this tile.
    fn splat(&mut self, x: i32, y: i32, u: Vec2, l: Vec3) {
        // The lower-left of the four centres, and the sample's offset from it in [0, 1).
        let lower = |k: i32, u: f32| if u < 0.5 { (k - 1, u + 0.5) } else { (k, u - 0.5) };
        let ((kx, fx), (ky, fy)) = (lower(x, u.x), lower(y, u.y));
        for (dy, wy) in [(0, 1.0 - fy), (1, fy)] {
            for (dx, wx) in [(0, 1.0 - fx), (1, fx)] {
                let (ex, ey) = (kx + dx - self.origin.0, ky + dy - self.origin.1);
                let i = (ey * self.width + ex) as usize;
                let w = wx * wy;
                self.weighted[i] += w * l;
                self.weights[i] += w;
            }
        }
    }

    /// Adds this tile's sums into the view-wide sums of a `w × h` film (entries outside it dropped).
    fn add_into(&self, weighted: &mut [Vec3], weights: &mut [f32], w: u32, h: u32) {
        for (k, (wl, wt)) in self.weighted.iter().zip(&self.weights).enumerate() {
            let (x, y) = (self.origin.0 + k as i32 % self.width, self.origin.1 + k as i32 / self.width);
            if (0..w as i32).contains(&x) && (0..h as i32).contains(&y) {
                let i = (y as u32 * w + x as u32) as usize;
                weighted[i] += *wl;
                weights[i] += *wt;
            }
        }
    }
}

/// The key of sample position (x, y)'s random numbers: `y · w + x` inside the image, and beyond
/// `w · h` for the ring of positions one pixel outside it (x or y = −1, w or h).
fn sample_pixel_key(x: i32, y: i32, w: u32, h: u32) -> u64 {
    if (0..w as i32).contains(&x) && (0..h as i32).contains(&y) {
        (y as u64) * w as u64 + x as u64
    } else {
        w as u64 * h as u64 + (y + 1) as u64 * (w as u64 + 2) + (x + 1) as u64
    }
}

/// Renders one camera: the path-traced image and the ground-truth buffers from the pixel-centre
/// rays. The image is the tent filter of radius 1 px over the radiance: `opts.spp` samples drawn
/// uniformly in each pixel, and in a ring of pixels one pixel outside the image (as Mitsuba's
/// `sample_border`, so edge pixels see the whole filter), each splatted into the 2 × 2 pixels
/// it covers with its filter weight; a pixel is Σ w·L / Σ w. Splatting feeds each sample to four
/// pixels, so a pixel's variance is 4/9 of importance-sampling the tent (one pixel per sample).
/// `camera_key` keys the camera's random numbers (use [`camera_key`]). Tiles are summed in a
/// fixed order, so the result does not depend on the number of threads.
pub fn render_view(scene: &RenderScene, camera: &Camera, camera_key: u64, opts: &RenderOptions) -> (ViewBuffers, RayCounts) {
    let (w, h) = (camera.width, camera.height);
    let tile = opts.tile.max(1) as i32;
    // Tiles over the sample positions −1 … w (and −1 … h): the image and its one-pixel ring.
    let (sw, sh) = (w as i32 + 2, h as i32 + 2);
    let (tx, ty) = ((sw + tile - 1) / tile, (sh + tile - 1) / tile);
    let rot = Mat3::from_quat(camera.world_from_camera.rotation);
    let eye = camera.centre();
    let tiles: Vec<(i32, i32)> = (0..ty).flat_map(|j| (0..tx).map(move |i| (i, j))).collect();
    let results: Vec<(TileFilm, Vec<TruthRecord>, RayCounts)> = tiles
        .par_iter()
        .map(|&(i, j)| {
            let (x0, y0) = (i * tile - 1, j * tile - 1);
            let (x1, y1) = ((x0 + tile).min(w as i32 + 1), (y0 + tile).min(h as i32 + 1));
            let mut counts = RayCounts::default();
            let mut film = TileFilm::new(x0, y0, x1, y1);
            let mut truth = Vec::with_capacity((tile * tile) as usize);
            for y in y0..y1 {
                for x in x0..x1 {
                    let key = sample_pixel_key(x, y, w, h);
                    for s in 0..opts.spp {
                        let mut sampler = Sampler::new(opts.seed, camera_key, key, s as u64);
                        let u = sampler.next2();
                        let d = (rot * camera.direction_camera(Vec2::new(x as f32, y as f32) + u)).normalize();
                        let mut l = radiance(scene, eye, d, &mut sampler, opts.max_depth, opts.caustics, &mut counts);
                        if !l.is_finite() {
                            l = Vec3::ZERO;
                        }
                        let m = l.max_element();
                        if opts.clamp > 0.0 && m > opts.clamp {
                            l *= opts.clamp / m;
                        }
                        film.splat(x, y, u, l);
                    }
                    if !((0..w as i32).contains(&x) && (0..h as i32).contains(&y)) {
                        continue;
                    }
                    let dc = camera.direction_camera(Vec2::new(x as f32 + 0.5, y as f32 + 0.5));
                    let len = dc.length();
                    let gt = ground_truth(scene, eye, (rot * dc) / len);
                    // The camera-frame direction has z = 1, so z-depth = distance / |dc|.
                    let z = |t: Option<f32>| t.map_or(0.0, |t| t / len);
                    truth.push((key as usize, z(gt.first_t), z(gt.opaque_t), gt.first_normal, gt.first_id));
                }
            }
            (film, truth, counts)
        })
        .collect();
    let mut view = ViewBuffers::new(w, h);
    let mut counts = RayCounts::default();
    let mut weights = vec![0.0f32; view.rgb.len()];
    for (film, truth, c) in results {
        counts.add(&c);
        film.add_into(&mut view.rgb, &mut weights, w, h);
        for (i, d, dop, n, id) in truth {
            view.depth[i] = d;
            view.depth_opaque[i] = dop;
            view.normals[i] = n;
            view.mask[i] = id;
        }
    }
    for (rgb, wt) in view.rgb.iter_mut().zip(&weights) {
        *rgb = if *wt > 0.0 { *rgb / *wt } else { Vec3::ZERO };
    }
    (view, counts)
}

/// The key of a camera's random numbers: a hash of its rig and name, so a view's image does not
/// depend on which other views are rendered.
pub fn camera_key(rig: &str, camera: &str) -> u64 {
    string_key(&format!("{rig}/{camera}"))
}

/// Scene bound written into `transforms.json`: the objects' bounds padded by 0.1 m horizontally,
/// from 2 cm below the desk top to 5 cm above the tallest object (world m).
pub fn scene_aabb(scene: &ResolvedScene) -> [Vec3; 2] {
    let (mut lo, mut hi) = (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN));
    for o in &scene.objects {
        if let Some((a, b)) = o.world_mesh().bounds() {
            lo = lo.min(a);
            hi = hi.max(b);
        }
    }
    if lo.x > hi.x {
        (lo, hi) = (Vec3::new(-0.1, -0.1, 0.0), Vec3::new(0.1, 0.1, 0.1));
    }
    [Vec3::new(lo.x - 0.1, lo.y - 0.1, -0.02), Vec3::new(hi.x + 0.1, hi.y + 0.1, hi.z + 0.05)]
}

/// Renders the rigs `opts` selects into `out` (layout in the module documentation). Everything
/// is checked (settings, rigs, environment map) before the first file is written, so an invalid
/// request writes nothing. `on_view(stats, done, total)` is called after each view.
pub fn render_scene(
    resolved: &ResolvedScene,
    out: &Path,
    opts: &RenderOptions,
    on_view: &(dyn Fn(&ViewStats, usize, usize) + Sync),
) -> Result<RenderSummary> {
    let start = Instant::now();
    opts.validate()?;
    let rigs = planned_rigs(resolved, opts)?;
    check_memory(&rigs)?;
    let scene = RenderScene::from_resolved(resolved)?;
    let prepare_seconds = start.elapsed().as_secs_f64();
    // Ground truth of what is rendered: the cameras as resized, the settings used.
    let mut exported = resolved.clone();
    for r in &rigs {
        if let Some(slot) = exported.rigs.iter_mut().find(|x| x.name == r.name) {
            *slot = r.clone();
        }
    }
    exported.render = RenderSettings { spp: opts.spp, max_depth: opts.max_depth, write_linear_exr: opts.write_linear_exr };
    exported.export(out)?;
    let aabb = scene_aabb(resolved);
    let total: usize = rigs.iter().map(|r| r.cameras.len()).sum();
    let mut views = Vec::with_capacity(total);
    for rig in &rigs {
        let dir = out.join(&rig.name);
        for cam in &rig.cameras {
            let t0 = Instant::now();
            let (view, rays) = render_view(&scene, cam, camera_key(&rig.name, &cam.name), opts);
            let seconds = t0.elapsed().as_secs_f64();
            view.write_png(&dir.join("images").join(format!("{}.png", cam.name)))?;
            if opts.write_linear_exr {
                view.write_linear_exr(&dir.join("images").join(format!("{}.exr", cam.name)))?;
            }
            view.write_depth(&dir.join("depth").join(format!("{}.exr", cam.name)))?;
            view.write_depth_opaque(&dir.join("depth_opaque").join(format!("{}.exr", cam.name)))?;
            view.write_normals(&dir.join("normals").join(format!("{}.exr", cam.name)))?;
            view.write_mask(&dir.join("mask").join(format!("{}.png", cam.name)))?;
            let stats = ViewStats {
                rig: rig.name.clone(),
                camera: cam.name.clone(),
                seconds,
                rays,
                camera_samples: cam.width as u64 * cam.height as u64 * opts.spp as u64,
            };
            views.push(stats);
            on_view(views.last().expect("just pushed"), views.len(), total);
        }
        TransformsJson::from_rig(rig, aabb).write(&dir.join("transforms.json"))?;
    }
    Ok(RenderSummary { views, total_seconds: start.elapsed().as_secs_f64(), prepare_seconds, triangles: scene.triangle_count() })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The tent of radius 1 at offset d, px.
    fn tent(d: f32) -> f32 {
        (1.0 - d.abs()).max(0.0)
    }

    #[test]
    fn a_splat_gives_four_pixels_their_tent_weights_summing_to_one() {
        let mut film = TileFilm::new(3, 5, 7, 9);
        for (x, y, u) in [(3, 5, Vec2::new(0.1, 0.9)), (6, 8, Vec2::new(0.75, 0.25)), (4, 6, Vec2::new(0.5, 0.0))] {
            film.weighted.fill(Vec3::ZERO);
            film.weights.fill(0.0);
            film.splat(x, y, u, Vec3::new(1.0, 2.0, 3.0));
            let p = Vec2::new(x as f32, y as f32) + u;
            let mut total = 0.0;
            for (k, w) in film.weights.iter().enumerate() {
                let (px, py) = (film.origin.0 + k as i32 % film.width, film.origin.1 + k as i32 / film.width);
                let want = tent(p.x - (px as f32 + 0.5)) * tent(p.y - (py as f32 + 0.5));
                assert!((w - want).abs() < 1e-6, "pixel ({px}, {py}) of a sample at {p}: {w} vs {want}");
                assert_eq!(film.weighted[k], *w * Vec3::new(1.0, 2.0, 3.0));
                total += w;
            }
            assert!((total - 1.0).abs() < 1e-6, "weights sum to {total}");
        }
    }

    #[test]
    fn tile_sums_land_on_their_film_pixels_and_the_ring_outside_is_dropped() {
        // A tile in the image's corner: its margin lies at x = −1 and y = −1, outside the film.
        let mut film = TileFilm::new(-1, -1, 2, 2);
        film.splat(-1, -1, Vec2::new(0.9, 0.9), Vec3::ONE); // centres (−0.5, −0.5) … (0.5, 0.5)
        let (mut weighted, mut weights) = (vec![Vec3::ZERO; 4 * 3], vec![0.0; 4 * 3]);
        film.add_into(&mut weighted, &mut weights, 4, 3);
        // Only pixel (0, 0) is in the film: weight (0.9 − 0.5)², the three others are dropped.
        assert!((weights[0] - 0.16).abs() < 1e-6, "{}", weights[0]);
        assert!(weights[1..].iter().all(|w| *w == 0.0));
        assert_eq!(weighted[0], Vec3::splat(weights[0]));
    }

    #[test]
    fn sample_keys_are_unique_over_the_image_and_its_ring() {
        let (w, h) = (5u32, 3u32);
        let mut keys: Vec<u64> =
            (-1..=h as i32).flat_map(|y| (-1..=w as i32).map(move |x| sample_pixel_key(x, y, w, h))).collect();
        assert_eq!(sample_pixel_key(2, 1, w, h), 7, "inside: y · w + x, as the pixel index");
        let n = keys.len();
        keys.sort();
        keys.dedup();
        assert_eq!(keys.len(), n);
    }
}
