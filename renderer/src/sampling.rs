//! Counter-based sample streams and the warps from the unit square to directions.
use glam::{Vec2, Vec3};
use scenes::rng;
use std::f32::consts::{PI, TAU};

/// The random numbers of one camera sample: a padded Owen-scrambled Sobol sequence (Burley 2020,
/// the `sobol_burley` crate). Each call ([`Sampler::next`] for 1D, [`Sampler::next2`] for 2D)
/// takes the next draw of the path; draw k of every sample of a pixel comes from one Sobol
/// sequence over the sample index, scrambled by a hash of (seed, camera, pixel, k), so the
/// pixel's samples stratify each decision (the pixel offset, the light point, the BSDF
/// direction, …) while draws and pixels stay independent of each other. A pure function of
/// (seed, camera, pixel, sample, draw), so a path's numbers never depend on which thread traced
/// it or on what other pixels did.
#[derive(Debug, Clone)]
pub struct Sampler {
    /// Hash of (seed, camera, pixel, the sample index's bits above 16).
    base: u64,
    /// The sample's index in its pixel's Sobol sequences (the low 16 bits: their length is 2¹⁶).
    index: u32,
    draw: u64,
}

impl Sampler {
    /// The stream of sample `sample` of pixel `pixel` of the camera whose key is `camera`.
    pub fn new(seed: u64, camera: u64, pixel: u64, sample: u64) -> Self {
        // Sobol sequences hold 2¹⁶ points; a pixel's later samples use other scrambles.
        Sampler { base: rng::hash(seed, &[camera, pixel, sample >> 16]), index: (sample & 0xffff) as u32, draw: 0 }
    }
    /// The scramble seed of the next draw.
    #[inline]
    fn next_seed(&mut self) -> u32 {
        self.draw += 1;
        (rng::mix64(self.base ^ self.draw.wrapping_mul(0xd6e8_feb8_6659_fd93)) >> 32) as u32
    }
    /// Next uniform number in [0, 1).
    #[inline]
    #[allow(clippy::should_implement_trait)] // a sampler never ends: not an Iterator
    pub fn next(&mut self) -> f32 {
        sobol_burley::sample(self.index, 0, self.next_seed())
    }
    /// Next point in [0, 1)², stratified in two dimensions over a pixel's samples.
    #[inline]
    pub fn next2(&mut self) -> Vec2 {
        let [x, y, _, _] = sobol_burley::sample_4d(self.index, 0, self.next_seed());
        Vec2::new(x, y)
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
    fn a_pixels_samples_stratify_each_draw() {
        // 64 samples of one pixel: every 2D draw puts exactly one point in each cell of an 8 × 8
        // grid, and every 1D draw one in each 1/64 interval ((0, 2)- and (0, 1)-sequences).
        for draw in 0..4 {
            let (mut cells, mut bins) = ([0u32; 64], [0u32; 64]);
            for s in 0..64 {
                let mut sampler = Sampler::new(5, 7, 123, s);
                for _ in 0..draw {
                    sampler.next2();
                    sampler.next();
                }
                let p = sampler.next2();
                cells[(p.y * 8.0) as usize * 8 + (p.x * 8.0) as usize] += 1;
                bins[(sampler.next() * 64.0) as usize] += 1;
            }
            assert!(cells.iter().all(|&c| c == 1), "draw {draw}: 2D cells {cells:?}");
            assert!(bins.iter().all(|&c| c == 1), "draw {draw}: 1D bins {bins:?}");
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
