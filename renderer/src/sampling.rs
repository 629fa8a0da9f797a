//! Counter-based sample streams and the warps from the unit square to directions.
use glam::{Vec2, Vec3};
use scenes::rng;
use std::f32::consts::{PI, TAU};

/// The random numbers of one camera sample: a pure function of (seed, camera, pixel, sample) and
/// a dimension counter that advances with every number drawn, so a path's numbers never depend on
/// which thread traced it or on what other pixels did.
#[derive(Debug, Clone)]
pub struct Sampler {
    base: u64,
    dim: u64,
}

impl Sampler {
    /// The stream of sample `sample` of pixel `pixel` of the camera whose key is `camera`.
    pub fn new(seed: u64, camera: u64, pixel: u64, sample: u64) -> Self {
        Sampler { base: rng::hash(seed, &[camera, pixel, sample]), dim: 0 }
    }
    /// Next uniform number in [0, 1).
    #[inline]
    #[allow(clippy::should_implement_trait)] // a sampler never ends: not an Iterator
    pub fn next(&mut self) -> f32 {
        self.dim += 1;
        let h = rng::mix64(self.base ^ self.dim.wrapping_mul(0xd6e8_feb8_6659_fd93));
        (h >> 40) as f32 * (1.0 / 16_777_216.0)
    }
    /// Next point in [0, 1)².
    #[inline]
    pub fn next2(&mut self) -> Vec2 {
        Vec2::new(self.next(), self.next())
    }
}

/// A stable 64-bit key of a string (FNV-1a), used to key a camera's samples by its rig and name.
pub fn string_key(s: &str) -> u64 {
    s.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| (h ^ b as u64).wrapping_mul(0x100_0000_01b3))
}

/// Orthonormal basis (t, b) completing unit `n` (Duff et al. 2017), right-handed: t × b = n.
#[inline]
pub fn basis(n: Vec3) -> (Vec3, Vec3) {
    let s = if n.z >= 0.0 { 1.0 } else { -1.0 };
    let a = -1.0 / (s + n.z);
    let b = n.x * n.y * a;
    (Vec3::new(1.0 + s * n.x * n.x * a, s * b, -s * n.x), Vec3::new(b, s + n.y * n.y * a, -n.y))
}

/// Cosine-weighted direction on the hemisphere around +z of the local frame; pdf = cos θ / π.
#[inline]
pub fn cosine_hemisphere(u: Vec2) -> Vec3 {
    let r = u.x.sqrt();
    let phi = TAU * u.y;
    Vec3::new(r * phi.cos(), r * phi.sin(), (1.0 - u.x).max(0.0).sqrt())
}

/// Uniform direction on the unit sphere; pdf = 1 / (4π).
#[inline]
pub fn uniform_sphere(u: Vec2) -> Vec3 {
    let z = 1.0 - 2.0 * u.x;
    let r = (1.0 - z * z).max(0.0).sqrt();
    let phi = TAU * u.y;
    Vec3::new(r * phi.cos(), r * phi.sin(), z)
}

/// Power heuristic (β = 2) weight of a strategy with density `a` against one with density `b`.
#[inline]
pub fn power_heuristic(a: f32, b: f32) -> f32 {
    let (a2, b2) = (a * a, b * b);
    if a2 + b2 > 0.0 { a2 / (a2 + b2) } else { 0.0 }
}

/// 1 / π.
pub const INV_PI: f32 = 1.0 / PI;

/// Rec. 709 luminance of linear RGB: the weight of sampling by power (lights, environment,
/// path branches).
pub fn luminance(c: Vec3) -> f32 {
    c.dot(Vec3::new(0.2126, 0.7152, 0.0722))
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn basis_is_orthonormal() {
        for i in 0..200 {
            let n = uniform_sphere(Vec2::new((i as f32 + 0.5) / 200.0, (i as f32 * 0.618).fract()));
            let (t, b) = basis(n);
            assert!(t.dot(n).abs() < 1e-5 && b.dot(n).abs() < 1e-5 && t.dot(b).abs() < 1e-5);
            assert!((t.cross(b) - n).length() < 1e-4);
        }
    }
    #[test]
    fn samplers_are_pure_functions_of_their_counters() {
        let mut a = Sampler::new(3, 9, 100, 4);
        let mut b = Sampler::new(3, 9, 100, 4);
        let mut c = Sampler::new(3, 9, 101, 4);
        let (x, y, z) = (a.next(), b.next(), c.next());
        assert_eq!(x, y);
        assert_ne!(x, z);
    }
}
