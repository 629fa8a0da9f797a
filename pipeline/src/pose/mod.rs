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
//!
//! # Wall ring and key region
//! A NeRF's glass walls are lumpy and wrapped in haze, which pull the contour out (a mug's
//! contour ring 6 mm too wide and 12 % rough on the default preset's seed 1). Where the
//! footprint holds the annulus of a vertical wall ([`crate::circle::fit_wall_ring`]), the key
//! region is sought about that instead: protrusion points lie farther out than the contour's
//! typical offset from the wall ([`PoseConfig::wall_margin_sigmas`]), and a handle is the
//! protrusion that is narrow, lifted off the desk, tall and far enough out
//! (`key_region_*` fields), or the largest such by [`PoseConfig::key_region_dominance`].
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
    /// this fraction of `d_max` (default 0.25). A handle joins the body at two points
    /// `handle_span` apart (35–80 mm on the sampled mugs: at least 0.3 of their height over the
    /// 10–90 % range; the true clouds' handles of seeds 1–4 span 0.44–0.55, the NeRF clouds'
    /// 0.40–0.70); a layer of haze at one height is no handle (on the default preset's NeRF
    /// clouds, floaters and lumps on a prismatic cup's corners span 0.06–0.17).
    pub key_region_min_height_fraction: f32,
    /// … and when the 25th percentile of its points' heights lies at least this fraction of
    /// `d_max` above the desk (default 0.2): a handle hangs from the body (the sampled mugs'
    /// handles start at 0.1 of the height or more), while haze that clings to a wall stands on
    /// the desk. The 25th, not a lower percentile, because a NeRF's haze on the desk also lies
    /// under the handle. Measured on seeds 1–4 of the default preset: the true clouds' handles at
    /// 0.37–0.40, the NeRF clouds' (seeds 1, 2) at 0.36 and 0.37, their wall-side haze at
    /// 0.05–0.11.
    pub key_region_min_lift: f32,
    /// … and when the median distance of its points out of the ring is at least this, m
    /// (default 0.015): a handle reaches 20–35 mm out of the wall (its points' median at
    /// 19–22 mm on the true clouds of seeds 1–4, 19 mm on the NeRF clouds), while a NeRF's lumps
    /// on a cup's wall stand out 9–13 mm.
    pub key_region_min_reach: f32,
    /// … and when its sectors span at most this angle about the centre, degrees (default 90): a
    /// handle, a tube 9–12 mm thick 20–35 mm out of the wall, spans 12–20° on the true clouds
    /// and up to 56° on the NeRF clouds of seeds 1–4 of the default preset, while a skirt of
    /// haze around the object spans a half-circle.
    pub key_region_max_width_deg: f32,
    /// Of several protrusions that pass the tests, the largest is the key region when it holds
    /// at least this many times the points of the next (default 2); otherwise none is. On the
    /// default preset's seed 1 the NeRF cloud's handle holds 2.2× the points of a lump of haze
    /// on the far side of the mug.
    pub key_region_dominance: f32,
    /// About a wall ring, points farther out than the median offset of the footprint's contour
    /// from the wall plus this many robust standard deviations of it (and `protrusion_margin` at
    /// least) are protrusion points (default 2): a NeRF's glass wall scatters 5–15 mm out of its
    /// annulus (a margin of 7–14 mm on seeds 1–4), a true cloud's lies on it (6 mm).
    pub wall_margin_sigmas: f32,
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
            key_region_min_height_fraction: 0.25,
            key_region_min_lift: 0.2,
            key_region_min_reach: 0.015,
            key_region_max_width_deg: 90.0,
            key_region_dominance: 2.0,
            wall_margin_sigmas: 2.0,
            height_trim: 0.002,
            max_sides: 12,
            polygon_min_amplitude: 0.008,
            polygon_contrast: 4.5,
            ring_max_relative_rms: 0.1,
        }
    }
}

impl PoseConfig {
    /// Whether a contour ring fits within `ring_max_relative_rms` of its radius.
    fn ring_is_clean(&self, ring: &Circle) -> bool {
        ring.rms <= self.ring_max_relative_rms * ring.radius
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
    /// The ring of the footprint's vertical wall, where it has one
    /// ([`crate::circle::fit_wall_ring`]; desk frame, m): the circle a key region protrudes from.
    /// `rms` and `inliers` are those of the points on its annulus.
    #[serde(default)]
    pub wall: Option<Circle>,
    /// Base centre on P_desk, cloud frame, m: the contour ring's centre, or the wall ring's for a
    /// key region whose contour ring is rougher than `ring_max_relative_rms`.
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
    let wall = crate::circle::fit_wall_ring(fp, &segment.heights);
    let height = trimmed_height(segment, config)?;
    let (class, yaw, period, protrusion_points) = classify(fp, &segment.heights, height, &ring, wall.as_ref(), bins, config);
    // The contour ring is the finer centre where it is clean (it follows the outer surface in
    // every sector); a key region found about the wall ring of a rough contour is centred there.
    let centre = match (class, wall) {
        (SymmetryClass::KeyRegion, Some(w)) if !config.ring_is_clean(&ring) => w.centre,
        _ => ring.centre,
    };
    let position = plane.from_footprint(centre);
    let desk_rot = plane.cloud_from_desk.rotation;
    let rotation = (desk_rot * Quat::from_rotation_z(yaw.unwrap_or(0.0))).normalize();
    Ok(ObjectPose {
        segment: segment.id,
        class,
        ring,
        wall,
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
/// point's height above the desk, m, and the object's height `d_max`) about its contour ring and
/// its wall ring, if any. The key region is sought about the wall ring where there is one
/// (protrusion points beyond [`wall_margin`]), else about the contour ring when that is clean;
/// the polygon and revolute tests use the contour ring.
fn classify(
    fp: &[Vec2],
    heights: &[f32],
    d_max: f32,
    ring: &Circle,
    wall: Option<&Circle>,
    bins: usize,
    config: &PoseConfig,
) -> (SymmetryClass, Option<f32>, f32, usize) {
    let contour_reach = ring.radius + config.protrusion_margin.max(3.0 * ring.rms);
    let significant = config.protrusion_min_points.max((config.protrusion_min_fraction * fp.len() as f32).ceil() as usize);
    let clusters = protrusion_clusters(fp, ring.centre, contour_reach, bins);
    let big = clusters.iter().filter(|c| c.len() >= significant).count();
    let ring_ok = config.ring_is_clean(ring);
    let about_wall: Vec<Protrusion>;
    let (about, candidates): (&Circle, &[Protrusion]) = match wall {
        Some(w) => {
            about_wall = protrusion_clusters(fp, w.centre, w.radius + wall_margin(fp, w, bins, config), bins);
            (w, &about_wall)
        }
        None if ring_ok => (ring, &clusters),
        None => (ring, &[]),
    };
    let handles: Vec<&Protrusion> = candidates
        .iter()
        .filter(|c| c.len() >= significant && hangs_like_a_handle(c, fp, heights, d_max, about, bins, config))
        .collect();
    if let Some(handle) = key_region(handles, config) {
        let pts: Vec<Vec2> = handle.members.iter().map(|&i| fp[i] - about.centre).collect();
        (SymmetryClass::KeyRegion, Some(key_region_yaw(&pts)), TAU, pts.len())
    } else if big == 1 {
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
            Some(h) if !polygonal(&h) && ring_ok && big == 0 => (SymmetryClass::Revolute, None, 0.0, 0),
            None if ring_ok && big == 0 => (SymmetryClass::Revolute, None, 0.0, 0),
            _ => (SymmetryClass::Irregular, None, 0.0, 0),
        }
    }
}

/// How far out of a wall ring a footprint point must lie to protrude, m: the median offset of
/// the footprint's contour (`contour_quantile`, `bins` sectors about the wall's centre) from the
/// wall plus `wall_margin_sigmas` robust standard deviations (1.4826 × the median absolute
/// deviation) of it, and `protrusion_margin` at least. A handle's few sectors do not move the
/// median.
fn wall_margin(fp: &[Vec2], wall: &Circle, bins: usize, config: &PoseConfig) -> f32 {
    let mut offsets: Vec<f32> =
        contour(fp, wall.centre, bins, config.contour_quantile).iter().map(|s| s.2 - wall.radius).collect();
    if offsets.is_empty() {
        return config.protrusion_margin;
    }
    let median = |v: &mut Vec<f32>| {
        v.sort_by(f32::total_cmp);
        v[v.len() / 2]
    };
    let m = median(&mut offsets);
    let mut deviations: Vec<f32> = offsets.iter().map(|o| (o - m).abs()).collect();
    let sigma = 1.4826 * median(&mut deviations);
    config.protrusion_margin.max(m + config.wall_margin_sigmas * sigma)
}

/// A protrusion: footprint points beyond a ring's reach in a run of adjacent sectors.
#[derive(Debug, Clone)]
struct Protrusion {
    /// Indices into the footprint.
    members: Vec<usize>,
    /// Sectors of the run.
    sectors: usize,
}

impl Protrusion {
    fn len(&self) -> usize {
        self.members.len()
    }
}

/// Whether a protrusion out of the ring `about` (m) hangs like a handle: the
/// tests of [`PoseConfig`]'s `key_region_*` fields on its sectors (of `bins`), its points'
/// heights (m above the desk, against `d_max`) and their distances out of the ring.
fn hangs_like_a_handle(
    p: &Protrusion,
    fp: &[Vec2],
    heights: &[f32],
    d_max: f32,
    about: &Circle,
    bins: usize,
    config: &PoseConfig,
) -> bool {
    let sorted = |mut v: Vec<f32>| {
        v.sort_by(f32::total_cmp);
        v
    };
    let quantile = |v: &[f32], q: f32| v[((v.len() - 1) as f32 * q).round() as usize];
    let hs = sorted(p.members.iter().map(|&i| heights[i]).collect());
    let reach = sorted(p.members.iter().map(|&i| fp[i].distance(about.centre) - about.radius).collect());
    p.sectors as f32 * 360.0 / bins as f32 <= config.key_region_max_width_deg
        && quantile(&hs, 0.9) - quantile(&hs, 0.1) >= config.key_region_min_height_fraction * d_max
        && quantile(&hs, 0.25) >= config.key_region_min_lift * d_max
        && quantile(&reach, 0.5) >= config.key_region_min_reach
}

/// The key region among the protrusions that hang like handles: the only one, or the largest
/// when it holds `key_region_dominance` times the points of the next.
fn key_region<'a>(mut handles: Vec<&'a Protrusion>, config: &PoseConfig) -> Option<&'a Protrusion> {
    handles.sort_by_key(|h| std::cmp::Reverse(h.len()));
    match handles.as_slice() {
        [only] => Some(*only),
        [first, second, ..] if first.len() as f32 >= config.key_region_dominance * second.len() as f32 => Some(*first),
        _ => None,
    }
}

/// The protrusions of a footprint beyond `reach` (m) of `centre`: its points farther out, grouped
/// by runs of occupied sectors (of `bins`) on the circle.
fn protrusion_clusters(fp: &[Vec2], centre: Vec2, reach: f32, bins: usize) -> Vec<Protrusion> {
    let protrusion: Vec<(usize, usize)> =
        fp.iter().enumerate().filter(|(_, p)| p.distance(centre) > reach).map(|(i, p)| (sector(*p - centre, bins), i)).collect();
    let mut hist = vec![0usize; bins];
    for (b, _) in &protrusion {
        hist[*b] += 1;
    }
    // Runs of occupied sectors on the circle.
    let mut cluster_of = vec![usize::MAX; bins];
    let mut clusters: Vec<Protrusion> = Vec::new();
    if let Some(start) = (0..bins).find(|&b| hist[b] == 0) {
        for step in 1..=bins {
            let b = (start + step) % bins;
            if hist[b] == 0 {
                continue;
            }
            let prev = (b + bins - 1) % bins;
            if hist[prev] > 0 && cluster_of[prev] != usize::MAX {
                cluster_of[b] = cluster_of[prev];
            } else {
                cluster_of[b] = clusters.len();
                clusters.push(Protrusion { members: Vec::new(), sectors: 0 });
            }
            clusters[cluster_of[b]].sectors += 1;
        }
    } else if !protrusion.is_empty() {
        cluster_of = vec![0; bins];
        clusters.push(Protrusion { members: Vec::new(), sectors: bins });
    }
    for (b, i) in protrusion {
        clusters[cluster_of[b]].members.push(i);
    }
    clusters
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
        let class = |fp: &[Vec2], c: &PoseConfig| classify(fp, &vec![0.05; fp.len()], 0.1, &ring, None, c.angular_bins, c).0;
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
        let (class, yaw, _, points) = classify(&fp, &heights(0.03, 0.07), 0.1, &ring, None, 90, &config);
        assert_eq!((class, points), (SymmetryClass::KeyRegion, 80));
        assert!(angle_difference(yaw.unwrap(), 1.0, TAU) < 0.05, "yaw {yaw:?}");
        let (class, yaw, _, _) = classify(&fp, &heights(0.04, 0.043), 0.1, &ring, None, 90, &config);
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
        let (class, yaw, _, points) = classify(&fp, &heights, 0.1, &ring, None, 90, &config);
        assert_eq!((class, points), (SymmetryClass::KeyRegion, 80));
        assert!(angle_difference(yaw.unwrap(), 1.0, TAU) < 0.05, "yaw {yaw:?}");
        // Lift the haze off the desk like a second handle: two candidates, no key region.
        let lifted: Vec<f32> = heights.iter().enumerate().map(|(i, h)| if i >= body + 80 { h + 0.03 } else { *h }).collect();
        assert_ne!(classify(&fp, &lifted, 0.1, &ring, None, 90, &config).0, SymmetryClass::KeyRegion);
    }

    /// `n` footprint points about the origin between the angles `yaw ± half_width` and the radii
    /// `r0`…`r1`, with heights uniform in `h0`…`h1` (random numbers of `seed`).
    fn blob(seed: u64, n: u64, yaw: f32, half_width: f32, r: [f32; 2], h: [f32; 2]) -> (Vec<Vec2>, Vec<f32>) {
        let u = |i: u64, d: u64| scenes::rng::uniform(seed, &[i, d]);
        (0..n)
            .map(|i| {
                let a = yaw + half_width * (2.0 * u(i, 0) - 1.0);
                (Vec2::from_angle(a) * (r[0] + (r[1] - r[0]) * u(i, 1)), h[0] + (h[1] - h[0]) * u(i, 2))
            })
            .unzip()
    }

    /// A NeRF's mug: a fuzzy wall (radius 40 mm, its points 1 mm in to 8 mm out of it, 0–100 mm
    /// high), a handle at yaw 1 rad 18–30 mm out of the wall (30–70 mm high) with haze on the
    /// desk under it, a lump on the wall at yaw −2 rad (8–13 mm out, 20–90 mm high) and a ghost of
    /// the handle at yaw 2.6 rad with `ghost` points. Returns the footprint and heights.
    fn nerf_mug(ghost: u64) -> (Vec<Vec2>, Vec<f32>) {
        let parts = [
            blob(1, 1500, 0.0, std::f32::consts::PI, [0.039, 0.048], [0.0, 0.1]),
            blob(2, 150, 1.0, 0.12, [0.058, 0.07], [0.03, 0.07]),
            blob(3, 25, 1.0, 0.15, [0.045, 0.065], [0.0, 0.008]),
            blob(4, 60, -2.0, 0.1, [0.048, 0.053], [0.02, 0.09]),
            blob(5, ghost, 2.6, 0.12, [0.058, 0.068], [0.03, 0.07]),
        ];
        parts.into_iter().fold((Vec::new(), Vec::new()), |(mut f, mut h), (pf, ph)| {
            f.extend(pf);
            h.extend(ph);
            (f, h)
        })
    }

    /// About the wall ring, the handle of a NeRF's mug is its key region: the lump on the wall
    /// reaches too little, the haze under the handle does not lift it off the desk, and a ghost
    /// of under half its points is outvoted; a ghost of two thirds of its points leaves no key
    /// region.
    #[test]
    fn the_handle_of_a_fuzzy_mug_is_its_key_region_about_the_wall_ring() {
        let config = PoseConfig::default();
        let classify_mug = |ghost: u64| {
            let (fp, heights) = nerf_mug(ghost);
            let ring = fit_footprint_ring(&fp, 90, config.contour_quantile).unwrap();
            let wall = crate::circle::fit_wall_ring(&fp, &heights).expect("a wall ring");
            assert!(wall.centre.length() < 0.002 && (wall.radius - 0.041).abs() < 0.003, "{wall:?}");
            classify(&fp, &heights, 0.1, &ring, Some(&wall), 90, &config)
        };
        for ghost in [0, 60] {
            let (class, yaw, _, points) = classify_mug(ghost);
            assert_eq!(class, SymmetryClass::KeyRegion, "ghost of {ghost} points");
            assert!(angle_difference(yaw.unwrap(), 1.0, TAU) < 0.05, "yaw {yaw:?}");
            assert!((150..=175).contains(&points), "{points} key-region points");
        }
        assert_ne!(classify_mug(100).0, SymmetryClass::KeyRegion);
        // The lump alone, however high it stands, reaches too little to be a handle.
        let (fp, heights) = blob(1, 1500, 0.0, std::f32::consts::PI, [0.039, 0.048], [0.0, 0.1]);
        let (lump, lump_h) = blob(4, 60, -2.0, 0.1, [0.048, 0.053], [0.02, 0.09]);
        let fp: Vec<Vec2> = fp.into_iter().chain(lump).collect();
        let heights: Vec<f32> = heights.into_iter().chain(lump_h).collect();
        let ring = fit_footprint_ring(&fp, 90, config.contour_quantile).unwrap();
        let wall = crate::circle::fit_wall_ring(&fp, &heights).unwrap();
        assert_ne!(classify(&fp, &heights, 0.1, &ring, Some(&wall), 90, &config).0, SymmetryClass::KeyRegion);
    }
}
