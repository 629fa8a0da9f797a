//! Equirectangular (lat-long) environment maps read from EXR files.
//!
//! Convention (scenes::Environment::Map): u = azimuth from world +x towards +y, over [0, 1) for
//! [0, 2π); v = polar angle from +z (up), 0 at the top row, 1 at the bottom row. `rotation`
//! turns the map about world z (radians, counter-clockwise seen from above).
use crate::error::{RenderError, Result};
use glam::Vec3;
use std::f32::consts::{PI, TAU};
use std::path::Path;

/// A lat-long radiance map in linear RGB.
#[derive(Debug, Clone)]
pub struct LatLongMap {
    width: usize,
    height: usize,
    pixels: Vec<Vec3>,
    scale: f32,
    rotation: f32,
}

impl LatLongMap {
    /// A map from row-major pixels (top row first), multiplied by `scale`, rotated by `rotation`.
    pub fn new(width: usize, height: usize, pixels: Vec<Vec3>, scale: f32, rotation: f32) -> Result<Self> {
        if width == 0 || height == 0 || pixels.len() != width * height {
            return Err(RenderError::InvalidScene(format!(
                "environment map of {width}×{height} needs {} pixels, got {}",
                width * height,
                pixels.len()
            )));
        }
        if !(scale.is_finite() && scale >= 0.0) {
            return Err(RenderError::setting("environment.scale", scale, "must be finite and ≥ 0"));
        }
        Ok(LatLongMap { width, height, pixels, scale, rotation })
    }

    /// Reads the R, G, B channels of the first layer of an EXR file.
    pub fn load(path: &Path, scale: f32, rotation: f32) -> Result<Self> {
        use exr::prelude::*;
        let err = |message: String| RenderError::EnvironmentMap { path: path.into(), message };
        let image = read()
            .no_deep_data()
            .largest_resolution_level()
            .specific_channels()
            .required("R")
            .required("G")
            .required("B")
            .collect_pixels(
                |res: Vec2<usize>, _| (res.width(), vec![Vec3::ZERO; res.area()]),
                |buf: &mut (usize, Vec<Vec3>), p: Vec2<usize>, (r, g, b): (f32, f32, f32)| {
                    let w = buf.0;
                    buf.1[p.y() * w + p.x()] = Vec3::new(r, g, b);
                },
            )
            .first_valid_layer()
            .all_attributes()
            .from_file(path)
            .map_err(|e| err(e.to_string()))?;
        let size = image.layer_data.size;
        let pixels = image.layer_data.channel_data.pixels.1;
        if pixels.iter().any(|p| !p.is_finite() || p.min_element() < 0.0) {
            return Err(err("contains negative or non-finite radiance".into()));
        }
        LatLongMap::new(size.width(), size.height(), pixels, scale, rotation)
    }

    /// Width and height of the map, px.
    pub fn size(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    /// Radiance arriving from unit world direction `d` (bilinear, wrapping in azimuth).
    pub fn eval(&self, d: Vec3) -> Vec3 {
        let mut phi = d.y.atan2(d.x) - self.rotation;
        phi = phi.rem_euclid(TAU);
        let theta = d.z.clamp(-1.0, 1.0).acos();
        let x = phi / TAU * self.width as f32 - 0.5;
        let y = (theta / PI * self.height as f32 - 0.5).clamp(0.0, (self.height - 1) as f32);
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = (x - x0, y - y0);
        let xi = |k: f32| ((k as i64).rem_euclid(self.width as i64)) as usize;
        let yi = |k: f32| (k as usize).min(self.height - 1);
        let at = |x: usize, y: usize| self.pixels[y * self.width + x];
        let (xa, xb, ya, yb) = (xi(x0), xi(x0 + 1.0), yi(y0), yi(y0 + 1.0));
        let top = at(xa, ya).lerp(at(xb, ya), fx);
        let bottom = at(xa, yb).lerp(at(xb, yb), fx);
        top.lerp(bottom, fy) * self.scale
    }
}

/// Importance sampling of an environment: a piecewise-constant density over a lat-long grid
/// (azimuth from +x towards +y, polar angle from +z) proportional to each cell's mean luminance
/// (2 × 2 evaluations), uniform in solid angle inside a cell. Cells the environment leaves dark
/// are never sampled; BSDF sampling still reaches them, so MIS stays unbiased.
#[derive(Debug, Clone)]
pub(crate) struct EnvironmentSampler {
    width: usize,
    height: usize,
    /// Cumulative probability of the rows (`height` entries, the last 1).
    row_cdf: Vec<f32>,
    /// Cumulative probability of the cells within each row (row-major, each row's last 1).
    cell_cdf: Vec<f32>,
    /// Solid-angle density of each cell's directions, 1/sr (row-major).
    density: Vec<f32>,
    /// Coefficient of variation of the luminance over the sphere (solid-angle weighted).
    variation: f32,
}

impl EnvironmentSampler {
    /// Environments whose luminance varies less than this over the sphere (coefficient of
    /// variation, [`variation`](Self::variation)) are left to BSDF sampling alone: the extra
    /// shadow ray per rough vertex costs more than it saves there (README § Renderer: with it the
    /// default sky, 0.69, renders 6 % less efficiently and the reference tumbler 16 % less; the
    /// studio, 2.03, 60 % more).
    pub const MIN_VARIATION: f32 = 1.0;

    /// Cells of the grid for procedural environments (azimuth × polar).
    pub const PROCEDURAL_GRID: (usize, usize) = (256, 128);

    /// The sampler of `radiance` (linear RGB per unit direction) on a `width × height` grid;
    /// `None` when the environment is black everywhere it was evaluated.
    pub fn new(width: usize, height: usize, radiance: impl Fn(Vec3) -> Vec3) -> Option<Self> {
        let mut weight = vec![0.0f64; width * height];
        let mut lum_sq = 0.0f64;
        for j in 0..height {
            for i in 0..width {
                let mut lum = 0.0f64;
                for (a, b) in [(0.25, 0.25), (0.75, 0.25), (0.25, 0.75), (0.75, 0.75)] {
                    let l = radiance(direction((i as f32 + a) / width as f32, (j as f32 + b) / height as f32));
                    lum += crate::sampling::luminance(l).max(0.0) as f64 / 4.0;
                }
                let omega = cell_solid_angle(j, width, height) as f64;
                weight[j * width + i] = lum * omega;
                lum_sq += lum * lum * omega;
            }
        }
        let total: f64 = weight.iter().sum();
        if !(total > 0.0 && total.is_finite()) {
            return None;
        }
        let mut row_cdf = Vec::with_capacity(height);
        let mut cell_cdf = vec![0.0f32; width * height];
        let mut acc = 0.0f64;
        for j in 0..height {
            let row = &weight[j * width..(j + 1) * width];
            let row_sum: f64 = row.iter().sum();
            acc += row_sum / total;
            row_cdf.push(acc as f32);
            let mut in_row = 0.0f64;
            for (i, w) in row.iter().enumerate() {
                in_row += if row_sum > 0.0 { w / row_sum } else { 1.0 / width as f64 };
                cell_cdf[j * width + i] = in_row as f32;
            }
            cell_cdf[j * width + width - 1] = 1.0;
        }
        row_cdf[height - 1] = 1.0;
        let density =
            (0..width * height).map(|k| (weight[k] / total / cell_solid_angle(k / width, width, height) as f64) as f32).collect();
        let four_pi = 4.0 * std::f64::consts::PI;
        let mean = total / four_pi;
        let variation = ((lum_sq / four_pi - mean * mean).max(0.0).sqrt() / mean) as f32;
        Some(EnvironmentSampler { width, height, row_cdf, cell_cdf, density, variation })
    }

    /// Coefficient of variation of the environment's luminance over the sphere (standard
    /// deviation over mean, solid-angle weighted): 0 for a uniform environment.
    pub fn variation(&self) -> f32 {
        self.variation
    }

    /// A direction drawn with `u` ∈ [0, 1)², and its solid-angle density (1/sr).
    pub fn sample(&self, u: glam::Vec2) -> (Vec3, f32) {
        let j = self.row_cdf.partition_point(|&c| c <= u.x).min(self.height - 1);
        let row_lo = if j == 0 { 0.0 } else { self.row_cdf[j - 1] };
        let v = ((u.x - row_lo) / (self.row_cdf[j] - row_lo).max(f32::MIN_POSITIVE)).clamp(0.0, 1.0);
        let row = &self.cell_cdf[j * self.width..(j + 1) * self.width];
        let i = row.partition_point(|&c| c <= u.y).min(self.width - 1);
        let cell_lo = if i == 0 { 0.0 } else { row[i - 1] };
        let w = ((u.y - cell_lo) / (row[i] - cell_lo).max(f32::MIN_POSITIVE)).clamp(0.0, 1.0);
        // Uniform in solid angle inside the cell: linear in azimuth and in cos θ.
        let (c0, c1) = (cos_polar(j, self.height), cos_polar(j + 1, self.height));
        let cos_theta = c0 + v * (c1 - c0);
        let phi = TAU * (i as f32 + w) / self.width as f32;
        let sin_theta = (1.0 - cos_theta * cos_theta).max(0.0).sqrt();
        let d = Vec3::new(sin_theta * phi.cos(), sin_theta * phi.sin(), cos_theta);
        (d, self.density[j * self.width + i])
    }

    /// The solid-angle density (1/sr) with which [`sample`](Self::sample) draws unit direction `d`.
    pub fn pdf(&self, d: Vec3) -> f32 {
        let phi = d.y.atan2(d.x).rem_euclid(TAU);
        let i = ((phi / TAU * self.width as f32) as usize).min(self.width - 1);
        let j = ((d.z.clamp(-1.0, 1.0).acos() / PI * self.height as f32) as usize).min(self.height - 1);
        self.density[j * self.width + i]
    }
}

/// Cosine of the polar angle of row boundary `j` of a grid of `height` rows.
fn cos_polar(j: usize, height: usize) -> f32 {
    (PI * j as f32 / height as f32).cos()
}

/// Solid angle of a cell in row `j` of a `width × height` lat-long grid, sr.
fn cell_solid_angle(j: usize, width: usize, height: usize) -> f32 {
    TAU / width as f32 * (cos_polar(j, height) - cos_polar(j + 1, height))
}

/// The unit direction at lat-long coordinates `(u, v)` ∈ [0, 1]² (azimuth, polar).
fn direction(u: f32, v: f32) -> Vec3 {
    let (phi, theta) = (TAU * u, PI * v);
    Vec3::new(theta.sin() * phi.cos(), theta.sin() * phi.sin(), theta.cos())
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn map_directions_follow_the_documented_convention() {
        // 8×4 map: top two rows red, bottom two rows blue, except one green column at azimuth
        // 90° (+y) in the upper half.
        let (w, h) = (8, 4);
        let mut px = vec![Vec3::ZERO; w * h];
        for y in 0..h {
            for x in 0..w {
                px[y * w + x] = if y < 2 { Vec3::X } else { Vec3::Z };
            }
        }
        px[2] = Vec3::Y; // column 2 covers azimuths [90°, 135°): centre 112.5°
        px[w + 2] = Vec3::Y;
        let dir = std::env::temp_dir().join(format!("gg-env-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("env.exr");
        exr::prelude::write_rgb_file(&path, w, h, |x, y| {
            let p = px[y * w + x];
            (p.x, p.y, p.z)
        })
        .unwrap();
        let m = LatLongMap::load(&path, 2.0, 0.0).unwrap();
        assert!((m.eval(Vec3::Z) - 2.0 * Vec3::X).length() < 1e-5, "up is the top row");
        assert!((m.eval(-Vec3::Z) - 2.0 * Vec3::Z).length() < 1e-5, "down is the bottom row");
        let a = 112.5f32.to_radians();
        let d = Vec3::new(a.cos(), a.sin(), 0.7).normalize();
        assert!((m.eval(d) - 2.0 * Vec3::Y).length() < 1e-4, "{:?}", m.eval(d));
        // Rotating the map by +90° moves that column to azimuth 202.5°.
        let r = LatLongMap::load(&path, 1.0, std::f32::consts::FRAC_PI_2).unwrap();
        let a = 202.5f32.to_radians();
        assert!((r.eval(Vec3::new(a.cos(), a.sin(), 0.7).normalize()) - Vec3::Y).length() < 1e-4);
        std::fs::remove_dir_all(dir).ok();
    }

    #[test]
    fn the_environment_sampler_draws_with_the_density_it_reports() {
        // A dim sky with one bright patch around +y, 20° above the horizon.
        let bright = Vec3::new(0.0, 20f32.to_radians().cos(), 20f32.to_radians().sin());
        let env = |d: Vec3| if d.dot(bright) > 0.95 { Vec3::splat(50.0) } else { Vec3::splat(0.1) };
        let s = EnvironmentSampler::new(64, 32, env).unwrap();
        // Monte-Carlo integrals with the sampler's own density: ∫ dω = 4π and ∫ L dω.
        let n = 200_000;
        let (mut area, mut power, mut in_patch, mut other_cell) = (0.0f64, 0.0f64, 0usize, 0usize);
        for k in 0..n {
            let (d, pdf) = s.sample(crate::sampling::Sampler::new(7, 0, 0, k as u64).next2());
            assert!((d.length() - 1.0).abs() < 1e-4 && pdf > 0.0);
            // pdf(d) finds the cell again, except for rounding exactly on a cell border.
            other_cell += usize::from((s.pdf(d) - pdf).abs() > 1e-3 * pdf);
            area += 1.0 / pdf as f64;
            power += env(d).x as f64 / pdf as f64;
            in_patch += usize::from(d.dot(bright) > 0.95);
        }
        let (area, power) = (area / n as f64, power / n as f64);
        let cap = 2.0 * std::f64::consts::PI * (1.0 - 0.95);
        let expected = 0.1 * (4.0 * std::f64::consts::PI - cap) + 50.0 * cap;
        assert!((area / (4.0 * std::f64::consts::PI) - 1.0).abs() < 0.01, "∫ dω = {area}");
        assert!((power / expected - 1.0).abs() < 0.02, "∫ L dω = {power}, expected {expected}");
        // Most samples go where most of the light is (the patch holds 93 % of it).
        assert!(in_patch as f64 / n as f64 > 0.7, "{in_patch} of {n} samples in the patch");
        assert!(other_cell < n / 1000, "{other_cell} samples whose pdf() names another cell");
        assert!(EnvironmentSampler::new(8, 4, |_| Vec3::ZERO).is_none());
    }
}
