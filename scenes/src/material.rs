//! Materials and procedural textures. Colours are linear RGB reflectances in [0, 1].
use crate::error::Result;
use crate::limits::check_range;
use crate::rng;
use glam::Vec3;
use serde::{Deserialize, Serialize};

/// Index of refraction of BK7 crown glass at 587.6 nm (Schott datasheet); the project's default
/// is the round value 1.5 of the issue, BK7 is documented for users who want it.
pub const IOR_BK7: f32 = 1.5168;
/// Default IOR of glassware.
pub const IOR_GLASS_DEFAULT: f32 = 1.5;
/// IOR of water at 20 °C.
pub const IOR_WATER: f32 = 1.333;

/// A surface or volume material.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum Material {
    /// Smooth dielectric (glass, water): exact Fresnel, refraction, total internal reflection.
    /// The medium inside the closed mesh has index `ior`; outside is whatever medium the path is in.
    Dielectric {
        /// Index of refraction of the inside (≥ 1).
        ior: f32,
        /// Beer–Lambert absorption coefficient of the inside, per metre, per RGB channel (0 = clear).
        absorption: [f32; 3],
        /// Nesting priority: where two dielectric volumes overlap, the higher priority wins
        /// (a liquid inside a glass gets a higher priority than the glass).
        priority: u32,
    },
    /// Lambertian reflector with a texture evaluated at the world-space hit point.
    Diffuse {
        /// Albedo texture.
        texture: Texture,
    },
    /// Rough conductor-like glossy reflector: GGX microfacets, Schlick Fresnel with F0 = `specular`.
    Glossy {
        /// Reflectance at normal incidence, linear RGB.
        specular: [f32; 3],
        /// GGX roughness α (0.01 … 1).
        roughness: f32,
    },
}

impl Material {
    /// Clear glass of index `ior`.
    pub fn glass(ior: f32) -> Self {
        Material::Dielectric { ior, absorption: [0.0; 3], priority: 1 }
    }
    /// True for dielectrics (the "transparent" objects of the benchmark).
    pub fn is_transparent(&self) -> bool {
        matches!(self, Material::Dielectric { .. })
    }
    /// Checks every parameter (IOR within [1, 3], absorption within [0, 1e4] per metre, colours
    /// within [0, 1], roughness within [0.01, 1], the texture); `field` names the material
    /// (`objects[2].material`) in errors.
    pub fn validate(&self, field: &str) -> Result<()> {
        match self {
            Material::Dielectric { ior, absorption, .. } => {
                check_range(&format!("{field}.ior"), *ior, 1.0, 3.0)?;
                check_colour(&format!("{field}.absorption"), absorption, 1e4)
            }
            Material::Diffuse { texture } => texture.validate(&format!("{field}.texture")),
            Material::Glossy { specular, roughness } => {
                check_colour(&format!("{field}.specular"), specular, 1.0)?;
                check_range(&format!("{field}.roughness"), *roughness, 0.01, 1.0)
            }
        }
    }
}

/// Checks each channel of `c` is within [0, `max`]; the error names `field[k]`.
fn check_colour(field: &str, c: &[f32; 3], max: f32) -> Result<()> {
    c.iter().enumerate().try_for_each(|(k, v)| check_range(&format!("{field}[{k}]"), *v, 0.0, max))
}

/// A procedural albedo texture, evaluated at a world-space point (m).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum Texture {
    /// A constant colour.
    Constant {
        /// Linear RGB albedo.
        color: [f32; 3],
    },
    /// Two-colour checkerboard on the world xy plane with squares of side `size` (m).
    Checker {
        /// First colour.
        a: [f32; 3],
        /// Second colour.
        b: [f32; 3],
        /// Square side, m.
        size: f32,
    },
    /// Wood: growth rings around a line parallel to world y, perturbed by value noise, plus grain
    /// along y. Gives texture at every scale from 2 mm up, which NeRF and a structured-light
    /// sensor both need.
    Wood {
        /// Light (early wood) colour.
        light: [f32; 3],
        /// Dark (late wood) colour.
        dark: [f32; 3],
        /// Mean ring spacing, m.
        ring_spacing: f32,
        /// Noise seed.
        seed: u64,
    },
}

impl Texture {
    /// Checks the colours (albedo within [0, 1]), a checker's square side (1 mm … 1 m) and the
    /// wood's ring spacing (1 mm … 0.2 m); `field` names the texture (`desk.texture`) in errors.
    pub fn validate(&self, field: &str) -> Result<()> {
        match self {
            Texture::Constant { color } => check_colour(&format!("{field}.color"), color, 1.0),
            Texture::Checker { a, b, size } => {
                check_colour(&format!("{field}.a"), a, 1.0)?;
                check_colour(&format!("{field}.b"), b, 1.0)?;
                check_range(&format!("{field}.size"), *size, 1e-3, 1.0)
            }
            Texture::Wood { light, dark, ring_spacing, .. } => {
                check_colour(&format!("{field}.light"), light, 1.0)?;
                check_colour(&format!("{field}.dark"), dark, 1.0)?;
                check_range(&format!("{field}.ring_spacing"), *ring_spacing, 1e-3, 0.2)
            }
        }
    }

    /// Albedo at world point `p` (m), linear RGB.
    pub fn eval(&self, p: Vec3) -> Vec3 {
        match self {
            Texture::Constant { color } => Vec3::from(*color),
            Texture::Checker { a, b, size } => {
                let i = (p.x / size).floor() as i64 + (p.y / size).floor() as i64;
                if i.rem_euclid(2) == 0 { Vec3::from(*a) } else { Vec3::from(*b) }
            }
            Texture::Wood { light, dark, ring_spacing, seed } => {
                // Rings around an axis parallel to y, placed 0.4 m below the desk top.
                let q = Vec3::new(p.x * 3.0, p.y * 0.25, p.z + 0.4);
                let warp = 0.6 * fbm(*seed, q * 12.0, 4) * ring_spacing * 4.0;
                let r = (q.x * q.x + q.z * q.z).sqrt() + warp;
                let ring = (r / ring_spacing).fract();
                let ring = (ring * ring * (3.0 - 2.0 * ring)).powf(2.5);
                let grain = fbm(seed.wrapping_add(1), Vec3::new(p.x * 400.0, p.y * 12.0, p.z * 400.0), 3);
                let speck = fbm(seed.wrapping_add(2), p * 900.0, 2);
                let t = (0.75 * ring + 0.35 * grain + 0.15 * speck).clamp(0.0, 1.0);
                Vec3::from(*light).lerp(Vec3::from(*dark), t)
            }
        }
    }
}

/// Smooth value noise in [0, 1] at `p`, lattice spacing 1.
fn value_noise(seed: u64, p: Vec3) -> f32 {
    let f = p.floor();
    let t = p - f;
    let s = t * t * (Vec3::splat(3.0) - 2.0 * t);
    let (ix, iy, iz) = (f.x as i64, f.y as i64, f.z as i64);
    let corner = |dx: i64, dy: i64, dz: i64| rng::uniform(seed, &[(ix + dx) as u64, (iy + dy) as u64, (iz + dz) as u64]);
    let lerp = |a: f32, b: f32, t: f32| a + (b - a) * t;
    let x00 = lerp(corner(0, 0, 0), corner(1, 0, 0), s.x);
    let x10 = lerp(corner(0, 1, 0), corner(1, 1, 0), s.x);
    let x01 = lerp(corner(0, 0, 1), corner(1, 0, 1), s.x);
    let x11 = lerp(corner(0, 1, 1), corner(1, 1, 1), s.x);
    lerp(lerp(x00, x10, s.y), lerp(x01, x11, s.y), s.z)
}

/// Fractal sum of `octaves` value-noise octaves, in [0, 1].
fn fbm(seed: u64, p: Vec3, octaves: u32) -> f32 {
    let (mut sum, mut amp, mut norm, mut q) = (0.0, 0.5, 0.0, p);
    for o in 0..octaves {
        sum += amp * value_noise(seed.wrapping_add(o as u64 * 7919), q);
        norm += amp;
        amp *= 0.5;
        q *= 2.03;
    }
    sum / norm
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn wood_stays_between_its_colours_and_varies() {
        let t = Texture::Wood { light: [0.8, 0.6, 0.4], dark: [0.3, 0.15, 0.05], ring_spacing: 0.012, seed: 3 };
        let mut lo = f32::MAX;
        let mut hi = f32::MIN;
        for i in 0..2000 {
            let p = Vec3::new(i as f32 * 0.0007 - 0.7, (i % 37) as f32 * 0.01, 0.0);
            let c = t.eval(p);
            assert!(c.x <= 0.8 + 1e-6 && c.x >= 0.3 - 1e-6);
            lo = lo.min(c.x);
            hi = hi.max(c.x);
        }
        assert!(hi - lo > 0.2, "texture must have contrast, got {lo}..{hi}");
    }
}
