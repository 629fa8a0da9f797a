//! Geometric pose estimation of a segmented object, as in the paper: project onto P_desk, fit
//! the ring of the body, find the key region (a protrusion outside the ring: a mug's handle)
//! and its direction by PCA, measure the height `d_max`, and normalise into the shape prior's
//! canonical frame with the scale `α = h_std / d_max`.
//!
//! # Frames
//! Footprints and the ring are in the desk frame ([`crate::segment::DeskPlane`]); yaws are
//! angles about the desk normal from the desk frame's `x` axis, radians. The object frame is the
//! prior's canonical frame without scale: origin at the centre of the base (the ring centre on
//! P_desk), `z` along the desk normal, `x` along the handle (key region), along a polygon
//! vertex (prismatic), or along the desk frame's `x` (revolute and irregular: the yaw is
//! unobservable). [`ObjectPose::cloud_from_object`] maps object to cloud frame;
//! [`ObjectPose::to_canonical`] applies `α · object_from_cloud`.
//!
//! # Ring fit
//! The footprint's outer contour is sampled in `angular_bins` sectors around a provisional
//! centre (the `contour_quantile` of the radii in each sector, which ignores stray points and
//! the inner wall); a robust circle ([`crate::circle::fit_robust`]: Kåsa, geometric refinement,
//! rejection beyond 3 σ) is fitted to the contour, and the sampling repeats around the new
//! centre. Sectors holding a protrusion are rejected by the fit, so a handle does not bias it.
use crate::circle::{Circle, contour, fit_footprint_ring, sector};
use crate::error::{PipelineError, Result};
use crate::segment::{DeskPlane, Segment};
use glam::{Quat, Vec2, Vec3};
use scenes::Pose;
use serde::Serialize;
use std::f32::consts::TAU;

/// Parameters of the pose estimation (lengths in m).
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PoseConfig {
    /// Standard height of the shape prior, m (default 0.1): `α = h_std / d_max`.
    pub h_std: f32,
    /// Sectors of the contour sampling (default 90).
    pub angular_bins: usize,
    /// Quantile of the radii taken as a sector's contour radius (default 0.9).
    pub contour_quantile: f32,
    /// Points farther than the ring radius plus this are protrusion points, m (default 0.006).
    pub protrusion_margin: f32,
    /// A protrusion is a key region when it holds at least this fraction of the segment's
    /// points (default 0.01) …
    pub protrusion_min_fraction: f32,
    /// … and at least this many points (default 15) …
    pub protrusion_min_points: usize,
    /// … and when its points' heights, from their 10th to their 90th percentile, span at least
    /// this fraction of `d_max` (default 0.15). A handle joins the body at two points
    /// `handle_span` apart (35–80 mm on the sampled mugs: at least 0.22 of their height over the
    /// 10–90 % range); a layer of haze at one height is no handle (on the default scene's NeRF
    /// cloud, a floater between two cups spans 0.06 of the prismatic cup's height, the mug's
    /// handle 0.42 of the mug's).
    pub key_region_min_height_fraction: f32,
    /// … and when the 10th percentile of its points' heights lies at least this fraction of
    /// `d_max` above the desk (default 0.2): a handle hangs from the body (the sampled mugs'
    /// handles start at 0.1 of the height or more), while haze that clings to a wall stands on
    /// the desk. Measured: the true clouds' handles (seeds 1–3) at 0.28–0.33, the NeRF clouds'
    /// handles (seeds 1, 2) at 0.29 and 0.33, their wall-side haze at 0.05–0.15. Of several
    /// protrusions, the one that passes both height tests is the key region; the others are
    /// haze.
    pub key_region_min_lift: f32,
    /// Fraction of the highest points ignored by `d_max` (stray points; default 0.002).
    pub height_trim: f32,
    /// Largest polygon side count tried for prismatic cups (default 12).
    pub max_sides: u32,
    /// Smallest relative amplitude of the contour's n-fold harmonic for a polygon
    /// (default 0.008).
    pub polygon_min_amplitude: f32,
    /// … and at least this many times the median amplitude of the other harmonics tried
    /// (default 4.5): a polygon's n-fold term stands out of the contour's spectrum, while noise,
    /// white (a sensor's) or lumpy (a NeRF's haze, correlated over sectors), spreads over all of
    /// them. On the default scene the true cloud's octagonal cup stands at 45×; the NeRF cloud's
    /// round glasses at 1.9–2.6× (lumps of 4 to 7 % at every n, above the amplitude floor). In
    /// the unit test, circles under white noise reach 3.5×, hexagons under it 9× and more.
    pub polygon_contrast: f32,
    /// Largest ring-fit RMS relative to the radius for a revolute or key-region class
    /// (default 0.1); worse fits are irregular. A true cloud's rings fit within 1–2 %; a NeRF's
    /// glass walls scatter more (the default scene, def19: the mug 7.7 %, the prismatic cup
    /// 8.1 %, the cylindrical cup 9.8 %); at 0.06 the mug was never a key region.
    pub ring_max_relative_rms: f32,
}

impl Default for PoseConfig {
    fn default() -> Self {
        PoseConfig {
            h_std: 0.1,
            angular_bins: 90,
            contour_quantile: 0.9,
            protrusion_margin: 0.006,
            protrusion_min_fraction: 0.01,
            protrusion_min_points: 15,
            key_region_min_height_fraction: 0.15,
            key_region_min_lift: 0.2,
            height_trim: 0.002,
            max_sides: 12,
            polygon_min_amplitude: 0.008,
            polygon_contrast: 4.5,
            ring_max_relative_rms: 0.1,
        }
    }
}

/// A symmetry class without its parameters: what a class filter names (`complete --classes`,
/// `[prior] classes`), written as the `class` of a pose in `segmentation.json`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ClassKind {
    /// [`SymmetryClass::Revolute`].
    Revolute,
    /// [`SymmetryClass::KeyRegion`].
    KeyRegion,
    /// [`SymmetryClass::Prismatic`], any number of sides.
    Prismatic,
    /// [`SymmetryClass::Irregular`].
    Irregular,
}

impl ClassKind {
    /// Every kind.
    pub const ALL: [ClassKind; 4] = [ClassKind::Revolute, ClassKind::KeyRegion, ClassKind::Prismatic, ClassKind::Irregular];

    /// The name it is written with (`revolute`, `key_region`, `prismatic`, `irregular`).
    pub fn name(self) -> &'static str {
        match self {
            ClassKind::Revolute => "revolute",
            ClassKind::KeyRegion => "key_region",
            ClassKind::Prismatic => "prismatic",
            ClassKind::Irregular => "irregular",
        }
    }
}

impl std::str::FromStr for ClassKind {
    type Err = String;
    /// Parses a name; the error lists the names.
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        ClassKind::ALL.into_iter().find(|k| k.name() == s).ok_or_else(|| {
            let names: Vec<&str> = ClassKind::ALL.iter().map(|k| k.name()).collect();
            format!("`{s}` is not a symmetry class (the classes are {})", names.join(", "))
        })
    }
}

/// The symmetry class of an object, from its footprint.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(tag = "class", rename_all = "snake_case")]
pub enum SymmetryClass {
    /// Rotationally symmetric (cups, glasses): no yaw.
    Revolute,
    /// A ring with one protrusion (a mug's handle): the yaw is the protrusion's direction.
    KeyRegion,
    /// An n-sided polygon footprint: the yaw of a vertex, modulo 2π/n.
    Prismatic {
        /// Number of sides.
        sides: u32,
    },
    /// Neither (e.g. a box with an elongated footprint, or several protrusions).
    Irregular,
}

impl SymmetryClass {
    /// The class without its parameters.
    pub fn kind(&self) -> ClassKind {
        match self {
            SymmetryClass::Revolute => ClassKind::Revolute,
            SymmetryClass::KeyRegion => ClassKind::KeyRegion,
            SymmetryClass::Prismatic { .. } => ClassKind::Prismatic,
            SymmetryClass::Irregular => ClassKind::Irregular,
        }
    }
    /// The name the class is written with ([`ClassKind::name`]).
    pub fn name(&self) -> &'static str {
        self.kind().name()
    }
}

/// The estimated pose of one object.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct ObjectPose {
    /// The segment's id.
    pub segment: usize,
    /// Symmetry class.
    pub class: SymmetryClass,
    /// The ring fitted to the footprint's contour (desk frame, m).
    pub ring: Circle,
    /// Base centre: the ring centre on P_desk, cloud frame, m.
    pub position: Vec3,
    /// Up axis: the desk normal, cloud frame.
    pub up: Vec3,
    /// `d_max`: height of the farthest point above P_desk (after `height_trim`), m.
    pub height: f32,
    /// Yaw about the desk normal from the desk frame's `x` axis, radians in [0, period); `None`
    /// for revolute and irregular objects.
    pub yaw: Option<f32>,
    /// Period of the yaw, radians: 2π for a key region, 2π/n for an n-gon, 0 without yaw.
    pub yaw_period: f32,
    /// Points of the key region (protrusion) used for the direction.
    pub protrusion_points: usize,
    /// Object (canonical, unscaled) frame → cloud frame.
    pub cloud_from_object: Pose,
    /// Prior's standard height, m.
    pub h_std: f32,
    /// Scale into the prior's canonical frame, `h_std / d_max`.
    pub alpha: f32,
}

impl ObjectPose {
    /// A cloud-frame point in the prior's canonical frame: `α · object_from_cloud(p)`.
    pub fn to_canonical(&self, p: Vec3) -> Vec3 {
        self.alpha * self.cloud_from_object.inverse().transform_point(p)
    }
    /// A canonical-frame point back in the cloud frame.
    pub fn from_canonical(&self, q: Vec3) -> Vec3 {
        self.cloud_from_object.transform_point(q / self.alpha)
    }
}

/// Angle wrapped into [0, period).
fn wrap(a: f32, period: f32) -> f32 {
    let w = a.rem_euclid(period);
    if w >= period { 0.0 } else { w }
}

/// Estimates the pose of `segment` standing on `plane`.
pub fn estimate_pose(segment: &Segment, plane: &DeskPlane, config: &PoseConfig) -> Result<ObjectPose> {
    let fp = &segment.footprint;
    let need = config.protrusion_min_points.max(10);
    if fp.len() < need || segment.heights.len() != fp.len() {
        return Err(PipelineError::TooFewPoints { what: format!("pose of segment {}", segment.id), have: fp.len(), need });
    }
    let bins = config.angular_bins.max(12);
    let ring = fit_ring(segment, bins, config)?;
    let height = trimmed_height(segment, config)?;
    let (class, yaw, period, protrusion_points) = classify(fp, &segment.heights, height, &ring, bins, config);
    let position = plane.from_footprint(ring.centre);
    let desk_rot = plane.cloud_from_desk.rotation;
    let rotation = (desk_rot * Quat::from_rotation_z(yaw.unwrap_or(0.0))).normalize();
    Ok(ObjectPose {
        segment: segment.id,
        class,
        ring,
        position,
        up: plane.normal,
        height,
        yaw,
        yaw_period: period,
        protrusion_points,
        cloud_from_object: Pose { rotation, translation: position },
        h_std: config.h_std,
        alpha: config.h_std / height,
    })
}

/// The ring of the footprint: a provisional centre, then contour sampling and robust fits around
/// the updated centre until it settles.
fn fit_ring(segment: &Segment, bins: usize, config: &PoseConfig) -> Result<Circle> {
    let fp = &segment.footprint;
    fit_footprint_ring(fp, bins, config.contour_quantile).ok_or_else(|| PipelineError::TooFewPoints {
        what: format!("ring fit of segment {}", segment.id),
        have: fp.len(),
        need: 3,
    })
}

/// The symmetry class, yaw, yaw period and key-region point count of a footprint (with each
/// point's height above the desk, m, and the object's height `d_max`) about its ring.
fn classify(
    fp: &[Vec2],
    heights: &[f32],
    d_max: f32,
    ring: &Circle,
    bins: usize,
    config: &PoseConfig,
) -> (SymmetryClass, Option<f32>, f32, usize) {
    let (protrusion, cluster_of, clusters) = protrusion_clusters(fp, ring, bins, config);
    let significant = config.protrusion_min_points.max((config.protrusion_min_fraction * fp.len() as f32).ceil() as usize);
    let big: Vec<usize> = (0..clusters.len()).filter(|&c| clusters[c] >= significant).collect();
    let ring_ok = ring.rms <= config.ring_max_relative_rms * ring.radius;
    let hangs_like_a_handle = |members: &[usize]| {
        let mut hs: Vec<f32> = members.iter().map(|&i| heights[i]).collect();
        hs.sort_by(f32::total_cmp);
        let quantile = |q: f32| hs[((hs.len() - 1) as f32 * q).round() as usize];
        quantile(0.9) - quantile(0.1) >= config.key_region_min_height_fraction * d_max
            && quantile(0.1) >= config.key_region_min_lift * d_max
    };
    // The members (indices into `fp`) of each big protrusion that hangs like a handle.
    let handles: Vec<Vec<usize>> = big
        .iter()
        .map(|&c| protrusion.iter().filter(|(b, _)| cluster_of[*b] == c).map(|(_, i)| *i).collect::<Vec<usize>>())
        .filter(|members| hangs_like_a_handle(members))
        .collect();
    if ring_ok && handles.len() == 1 {
        let pts: Vec<Vec2> = handles[0].iter().map(|&i| fp[i] - ring.centre).collect();
        (SymmetryClass::KeyRegion, Some(key_region_yaw(&pts)), TAU, pts.len())
    } else if big.len() == 1 {
        // One protrusion that is no handle (a floater at one height, haze on the desk) or a
        // ring too rough to hold a key region.
        (SymmetryClass::Irregular, None, 0.0, 0)
    } else {
        let polygonal =
            |h: &Harmonic| h.amplitude >= config.polygon_min_amplitude && h.amplitude >= config.polygon_contrast * h.floor;
        match strongest_harmonic(fp, ring, bins, config) {
            Some(h) if h.sides >= 3 && polygonal(&h) => {
                let period = TAU / h.sides as f32;
                (SymmetryClass::Prismatic { sides: h.sides }, Some(wrap(h.phase, period)), period, 0)
            }
            Some(h) if !polygonal(&h) && ring_ok && big.is_empty() => (SymmetryClass::Revolute, None, 0.0, 0),
            None if ring_ok && big.is_empty() => (SymmetryClass::Revolute, None, 0.0, 0),
            _ => (SymmetryClass::Irregular, None, 0.0, 0),
        }
    }
}

/// The footprint points outside the ring (as (sector, index into `fp`)), each sector's cluster
/// (runs of occupied sectors on the circle; `usize::MAX` where none) and each cluster's point
/// count.
fn protrusion_clusters(
    fp: &[Vec2],
    ring: &Circle,
    bins: usize,
    config: &PoseConfig,
) -> (Vec<(usize, usize)>, Vec<usize>, Vec<usize>) {
    let margin = config.protrusion_margin.max(3.0 * ring.rms);
    let protrusion: Vec<(usize, usize)> = fp
        .iter()
        .enumerate()
        .filter(|(_, p)| p.distance(ring.centre) > ring.radius + margin)
        .map(|(i, p)| (sector(*p - ring.centre, bins), i))
        .collect();
    let mut hist = vec![0usize; bins];
    for (b, _) in &protrusion {
        hist[*b] += 1;
    }
    // Runs of occupied sectors on the circle.
    let mut cluster_of = vec![usize::MAX; bins];
    let mut clusters: Vec<usize> = Vec::new();
    if let Some(start) = (0..bins).find(|&b| hist[b] == 0) {
        for step in 1..=bins {
            let b = (start + step) % bins;
            if hist[b] == 0 {
                continue;
            }
            let prev = (b + bins - 1) % bins;
            if hist[prev] > 0 && cluster_of[prev] != usize::MAX {
                cluster_of[b] = cluster_of[prev];
                clusters[cluster_of[b]] += hist[b];
            } else {
                cluster_of[b] = clusters.len();
                clusters.push(hist[b]);
            }
        }
    } else if !protrusion.is_empty() {
        cluster_of = vec![0; bins];
        clusters.push(protrusion.len());
    }
    (protrusion, cluster_of, clusters)
}

/// Key region: the yaw of the PCA axis of the protrusion points (relative to the ring centre),
/// signed away from the body.
fn key_region_yaw(pts: &[Vec2]) -> f32 {
    let (mut sxx, mut sxy, mut syy) = (0.0f64, 0.0f64, 0.0f64);
    let mut sum = Vec2::ZERO;
    for d in pts {
        sxx += (d.x * d.x) as f64;
        sxy += (d.x * d.y) as f64;
        syy += (d.y * d.y) as f64;
        sum += *d;
    }
    let theta = 0.5 * (2.0 * sxy).atan2(sxx - syy) as f32;
    let mut dir = Vec2::from_angle(theta);
    if dir.dot(sum) < 0.0 {
        dir = -dir;
    }
    wrap(dir.y.atan2(dir.x), TAU)
}

/// The strongest harmonic of a contour's radius profile (amplitudes relative to the mean radius).
#[derive(Debug, Clone, Copy)]
struct Harmonic {
    /// Amplitude of the n-fold term.
    amplitude: f32,
    /// n.
    sides: u32,
    /// Phase: the angle of a maximum of the n-fold term, radians.
    phase: f32,
    /// Median amplitude of the other harmonics tried: the contour's noise floor.
    floor: f32,
}

/// Polygon test on the contour's radius profile: the strongest n-fold harmonic (n = 2 ..=
/// `max_sides`), or `None` when the contour covers under half the sectors.
fn strongest_harmonic(fp: &[Vec2], ring: &Circle, bins: usize, config: &PoseConfig) -> Option<Harmonic> {
    let profile = contour(fp, ring.centre, bins, config.contour_quantile);
    if profile.len() < bins / 2 {
        return None;
    }
    let angle = |b: usize| (b as f32 + 0.5) / bins as f32 * TAU;
    let n_sectors = profile.len() as f32;
    let mean_r = profile.iter().map(|s| s.2).sum::<f32>() / n_sectors;
    // n = 2 is included so that an elongated footprint (a box) is not taken for a polygon.
    let mut terms: Vec<(f32, u32, f32, f32)> = (2..=config.max_sides.max(3))
        .map(|n| {
            let (mut c, mut s) = (0.0f32, 0.0f32);
            for (b, _, r) in &profile {
                let th = n as f32 * angle(*b);
                c += (r - mean_r) * th.cos();
                s += (r - mean_r) * th.sin();
            }
            let (c, s) = (2.0 * c / n_sectors, 2.0 * s / n_sectors);
            ((c * c + s * s).sqrt() / mean_r, n, c, s)
        })
        .collect();
    terms.sort_by(|a, b| b.0.total_cmp(&a.0));
    let (amplitude, sides, c, s) = terms[0];
    let floor = terms[1 + (terms.len() - 1) / 2].0;
    Some(Harmonic { amplitude, sides, phase: s.atan2(c) / sides as f32, floor })
}

/// Height d_max, trimmed of the highest stray points; an error when it is not above the desk.
fn trimmed_height(segment: &Segment, config: &PoseConfig) -> Result<f32> {
    let mut h = segment.heights.clone();
    h.sort_by(f32::total_cmp);
    let drop = ((h.len() as f32 * config.height_trim).floor() as usize).min(h.len() - 1);
    let height = h[h.len() - 1 - drop];
    if height.is_nan() || height <= 0.0 {
        return Err(PipelineError::invalid(
            format!("segment {}", segment.id),
            format!("height d_max = {height} m is not above the desk"),
        ));
    }
    Ok(height)
}

/// Smallest absolute difference between two angles modulo `period`, radians.
pub fn angle_difference(a: f32, b: f32, period: f32) -> f32 {
    let d = (a - b).rem_euclid(period);
    d.min(period - d)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn class_names_are_the_serialised_names() {
        let classes =
            [SymmetryClass::Revolute, SymmetryClass::KeyRegion, SymmetryClass::Prismatic { sides: 3 }, SymmetryClass::Irregular];
        for (c, kind) in classes.iter().zip(ClassKind::ALL) {
            let name = kind.name();
            assert_eq!(serde_json::to_value(c).unwrap()["class"], name);
            assert_eq!(serde_json::to_value(kind).unwrap(), name);
            assert_eq!((c.kind(), c.name()), (kind, name));
            assert_eq!(name.parse::<ClassKind>(), Ok(kind));
            let back: SymmetryClass = serde_json::from_value(serde_json::to_value(c).unwrap()).unwrap();
            assert_eq!(back, *c);
        }
        assert!("teapot".parse::<ClassKind>().unwrap_err().contains("key_region"));
    }

    /// A footprint of `n` points on a wall 2 mm thick whose outer radius at angle θ is `outer(θ)`
    /// (desk frame, m), each point moved radially by Gaussian noise of `sigma`.
    fn noisy_footprint(seed: u64, n: u64, sigma: f32, outer: impl Fn(f32) -> f32) -> Vec<Vec2> {
        let u = |i: u64, d: u64| scenes::rng::uniform(seed, &[i, d]);
        (0..n)
            .map(|i| {
                let th = TAU * u(i, 0);
                let gauss = (-2.0 * u(i, 1).max(1e-7).ln()).sqrt() * (TAU * u(i, 2)).cos();
                Vec2::from_angle(th) * (outer(th) - 0.002 * u(i, 3) + sigma * gauss)
            })
            .collect()
    }

    /// Noise alone must not make a circle a polygon: on footprints whose points scatter by 1 mm
    /// about a 30 mm circle (a NeRF's can: ring RMS 0.7 mm on 31 mm), the amplitude floor alone
    /// (`polygon_contrast` 0) calls most of them prismatic, the contrast test none. A hexagon
    /// under the same noise, 10 points a sector, stays a hexagon (at 3 points a sector its
    /// contrast falls to 4.2–12).
    #[test]
    fn noisy_circles_stay_revolute_and_noisy_hexagons_prismatic() {
        let config = PoseConfig::default();
        let floor_only = PoseConfig { polygon_contrast: 0.0, ..config.clone() };
        let radius = 0.03;
        let ring = Circle { centre: Vec2::ZERO, radius, rms: 0.001, inliers: 90 };
        let class = |fp: &[Vec2], c: &PoseConfig| classify(fp, &vec![0.05; fp.len()], 0.1, &ring, c.angular_bins, c).0;
        let hexagon = |th: f32| {
            let sector = TAU / 6.0;
            radius * (sector / 2.0).cos() / (th.rem_euclid(sector) - sector / 2.0).cos()
        };
        let (mut prismatic_new, mut prismatic_old) = (0, 0);
        for seed in 0..20 {
            let circle = noisy_footprint(seed, 270, 0.001, |_| radius);
            prismatic_new += matches!(class(&circle, &config), SymmetryClass::Prismatic { .. }) as usize;
            prismatic_old += matches!(class(&circle, &floor_only), SymmetryClass::Prismatic { .. }) as usize;
            let hex = noisy_footprint(seed, 900, 0.001, hexagon);
            assert_eq!(class(&hex, &config), SymmetryClass::Prismatic { sides: 6 }, "seed {seed}");
        }
        assert_eq!(prismatic_new, 0, "noisy circles called prismatic");
        assert!(prismatic_old >= 10, "the amplitude floor alone called only {prismatic_old} of 20 prismatic");
    }

    /// 80 footprint points 10–25 mm beyond a 30 mm ring about the origin, within ±0.1 rad of
    /// `yaw` (random numbers of `seed`, draws `k`…`k + 79`).
    fn protrusion_of_80(seed: u64, yaw: f32, k: u64) -> Vec<Vec2> {
        let u = |i: u64, d: u64| scenes::rng::uniform(seed, &[i, d]);
        (0..80).map(|i| Vec2::from_angle(yaw + 0.2 * (u(i + k, 0) - 0.5)) * (0.04 + 0.015 * u(i + k, 1))).collect()
    }

    /// A protrusion of 80 points 10–25 mm beyond a 30 mm ring is a handle when its points span
    /// the height of one (30–70 mm of a 100 mm object), and not when they lie in one layer
    /// (40–43 mm: a NeRF floater), whose segment is then irregular.
    #[test]
    fn a_key_region_must_span_a_handles_height() {
        let config = PoseConfig::default();
        let ring = Circle { centre: Vec2::ZERO, radius: 0.03, rms: 0.001, inliers: 90 };
        let u = |i: u64, d: u64| scenes::rng::uniform(3, &[i, d]);
        let mut fp = noisy_footprint(1, 900, 0.0005, |_| 0.03);
        let body = fp.len();
        fp.extend(protrusion_of_80(3, 1.0, 0));
        let heights = |lo: f32, hi: f32| -> Vec<f32> {
            (0..fp.len()).map(|i| if i < body { 0.1 * u(i as u64, 2) } else { lo + (hi - lo) * u(i as u64, 3) }).collect()
        };
        let (class, yaw, _, points) = classify(&fp, &heights(0.03, 0.07), 0.1, &ring, 90, &config);
        assert_eq!((class, points), (SymmetryClass::KeyRegion, 80));
        assert!(angle_difference(yaw.unwrap(), 1.0, TAU) < 0.05, "yaw {yaw:?}");
        let (class, yaw, _, _) = classify(&fp, &heights(0.04, 0.043), 0.1, &ring, 90, &config);
        assert_eq!((class, yaw), (SymmetryClass::Irregular, None));
    }

    #[test]
    fn of_a_handle_and_haze_standing_on_the_desk_the_handle_is_the_key_region() {
        // A mug body (r 30 mm, 0–100 mm high), its handle at yaw 1 rad (30–70 mm high) and a bump
        // of haze as big at yaw −2 rad that reaches down to the desk (5–65 mm, as on the default
        // scene's 6000-step NeRF cloud, where two protrusions made the mug "prismatic").
        let config = PoseConfig::default();
        let ring = Circle { centre: Vec2::ZERO, radius: 0.03, rms: 0.001, inliers: 90 };
        let u = |i: u64, d: u64| scenes::rng::uniform(4, &[i, d]);
        let mut fp = noisy_footprint(2, 900, 0.0005, |_| 0.03);
        let body = fp.len();
        fp.extend(protrusion_of_80(4, 1.0, 0));
        fp.extend(protrusion_of_80(4, -2.0, 100));
        let heights: Vec<f32> = (0..fp.len())
            .map(|i| match i {
                i if i < body => 0.1 * u(i as u64, 2),
                i if i < body + 80 => 0.03 + 0.04 * u(i as u64, 3),
                i => 0.005 + 0.06 * u(i as u64, 3),
            })
            .collect();
        let (class, yaw, _, points) = classify(&fp, &heights, 0.1, &ring, 90, &config);
        assert_eq!((class, points), (SymmetryClass::KeyRegion, 80));
        assert!(angle_difference(yaw.unwrap(), 1.0, TAU) < 0.05, "yaw {yaw:?}");
        // Lift the haze off the desk like a second handle: two candidates, no key region.
        let lifted: Vec<f32> = heights.iter().enumerate().map(|(i, h)| if i >= body + 80 { h + 0.03 } else { *h }).collect();
        assert_ne!(classify(&fp, &lifted, 0.1, &ring, 90, &config).0, SymmetryClass::KeyRegion);
    }
}
