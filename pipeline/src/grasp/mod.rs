//! GraspNet-style 6-DoF grasp prediction on a segmented scene point cloud (world frame, m), after
//! the analytic labels of GraspNet-1Billion (Fang et al., CVPR 2020). It sees only the cloud:
//! never ground truth.
//!
//! # Candidates
//! For each object: [`GraspConfig::seeds_per_object`] seed points by farthest point sampling on its
//! cloud; for each seed the approach directions of [`GraspConfig::views`] Fibonacci views that point
//! against the seed's outward normal within [`GraspConfig::max_view_angle`] (GraspNet: 300 views),
//! and those within [`GraspConfig::top_view_angle`] of straight down (against the desk plane's
//! normal when known, else world −z): top-down grasps of a rim, whose thin wall's points have
//! horizontal normals;
//! [`GraspConfig::angles`] in-plane rotations over [0, π) (GraspNet: 12) and the depths
//! [`GraspConfig::depths`] (GraspNet: 0.01 … 0.04 m; here also 0.05). The grasp point is the seed, then shifted
//! along the closing axis to the middle of what the fingers hold (the 2F-85 closes symmetrically).
//!
//! The grasp row means what it means to graspnetAPI ([`gripper`]: fingers from 2 cm behind the
//! grasp point to the fingertips at `depth`, contacts on the fingertip line, height 0.02).
//!
//! # Width
//! The object's points between the fingers' x range (x ∈ (−depth_base, depth), |z| < height/2,
//! |y| ≤ max_width, gripper frame) are split along y into runs wherever a gap leaves room for a
//! finger (≥ finger_width + width_margin). The fingers close on the run that contains the grasp
//! point's y (or the two runs around it when it falls into a gap, e.g. the hollow of a cup; or the
//! nearest run when it lies beyond all of them). width = run extent + width_margin; rejected when
//! it exceeds the gripper's opening.
//!
//! # Rejections
//! * collision: more than [`GraspConfig::collision_tolerance`] scene points (desk, other objects,
//!   the object itself) inside a finger or the palm (graspnetAPI's masks), or a point of another
//!   segment or of the background between the fingers (the fingers would close on it);
//! * empty: fewer than [`GraspConfig::min_points_between`] object points between the fingers
//!   (graspnetAPI's `empty_thresh` = 10);
//! * no contact / no force closure, below;
//! * approach collision: the executed gripper's swept approach, below (checked in rank order).
//!
//! # Contacts and score: graspnetAPI's label
//! As graspnetAPI's evaluator (Dex-Net's `close_fingers`), each finger closes along the fingertip
//! line (x = depth, z = 0) and touches the first surface it meets. On a cloud: each object point
//! within [`GraspConfig::contact_radius`] of that line gives the y where its tangent plane (its
//! cloud normal) crosses the line; the left contact is where the lowest of those crossings lie
//! (the mean of those within [`GraspConfig::contact_band`] of it), its normal the normalised mean
//! of their normals, each turned to face the finger (outward); likewise for the right finger at
//! the highest crossing. No such point: no contact. The two contacts are tested for force
//! closure ([`closure`], Dex-Net's `force_closure`) on GraspNet-1Billion's μ grid 0.1 … 1.0,
//! which holds every μ of graspnetAPI's evaluator list (0.2 … 1.2) up to 1.0, so the two label a
//! grasp alike at each of those; score = 1.1 − μ_min, as the paper's Table I reports it. It
//! saturates (a third of the truth grasps score exactly 1.0), so it does not rank.
//!
//! # Pad contacts: what the executed 2F-85 holds
//! The real pads ([`robotiq`]) are 37.5 mm long and touch the object where it is widest within
//! them, not on the fingertip line: a pad contact is the mean of the object points between the
//! fingers within [`robotiq::PAD_LENGTH`] of the fingertips whose y lies within the contact band
//! of their lowest (left) or highest (right) y, with the mean of their normals. They decide the
//! rank (below), not the label: a pad held by its corner on an oblique wall needs μ* ≈ 10 at
//! those two points but graspnetAPI labels the grasp by its fingertip line, and so do we.
//!
//! # Rank, executability and output
//! Per object, the candidates are ranked (`rank_key`): grasps held on the pad faces before
//! those held at the pads' tip edges (a pad contact within [`GraspConfig::min_tip_distance`] of
//! the fingertips: in the twin, round glassware held so slipped out in 13 of 13 trials, the edge
//! tilting the contact normal 40° off the closing axis; README § Twin), then by the unquantised
//! friction the pad contacts need (in buckets of [`RANK_MU_STEP`]), then by the distance of the grasp
//! axis from the object cloud's centroid. In that order each candidate must pass graspnetAPI's SE(3)
//! non-maximum suppression against the grasps already kept (3 cm / 30°, [`nms`]) and the
//! executability check ([`executable`]: the real 2F-85 of [`robotiq`], opened to the preshape the
//! twin uses and inflated by 3 mm, swept along the 10 cm approach, against the cloud and the desk
//! plane) until [`GraspConfig::top_k`] are kept per object (graspnetAPI caps grasps per object
//! before ranking a scene). The file lists objects by id, each object's grasps in rank order, in
//! graspnetAPI's 17-column layout ([`gripper`]), written as `.npy` and JSON by [`io`].
pub mod closure;
pub mod gripper;
pub mod io;
pub mod nms;
pub mod npy;
pub mod robotiq;
pub mod sampling;

pub use gripper::{GRASP_ARRAY_LEN, Grasp, Gripper, GripperRegion, rotation_from_approach};

use crate::cloud::PointCloud;
use crate::error::{PipelineError, Result};
use glam::{Mat3, Vec3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Parameters of the predictor. Lengths in m, angles in rad.
///
/// | field | default | meaning |
/// |---|---|---|
/// | `gripper` | graspnetAPI's, 85 mm stroke | [`Gripper`] |
/// | `seeds_per_object` | 48 | farthest-point seeds per object |
/// | `views` | 300 | Fibonacci views (GraspNet) |
/// | `max_view_angle` | 60° | kept approaches lie within this angle of −normal |
/// | `top_view_angle` | 30° | … or within this angle of straight down, from every seed (0: none); without them the twin's truth ceiling was 82.2 %, with them 92.8 % (seeds 1–10; README § Twin) |
/// | `angles` | 12 | in-plane rotations over [0, π) (GraspNet) |
/// | `depths` | 0.01, 0.02, 0.03, 0.04, 0.05 | fingertip depth past the grasp point (GraspNet's 0.01–0.04, and 0.05: a side grasp of a 7–8 cm glass needs the fingertips past its axis to hold it on the pad faces); at most [`MAX_DEPTH`] |
/// | `width_margin` | 0.01 | added to the held extent (5 mm each side) |
/// | `min_points_between` | 10 | fewer object points between the fingers: empty |
/// | `collision_tolerance` | 0 | scene points allowed inside the gripper |
/// | `contact_band` | 0.002 | depth of the contact patch along the closing axis |
/// | `contact_radius` | 0.004 | points this near the fingertip line are on it (a 3 mm voxel cloud puts about five where the line crosses a surface) |
/// | `min_tip_distance` | 0.005 | pad contacts nearer the fingertips than this are tip-edge contacts, ranked last |
/// | `mu_grid` | 0.1 … 1.0 | friction grid (GraspNet-1Billion) |
/// | `nms_translation`, `nms_rotation` | 0.03, 30° | graspnetAPI NMS |
/// | `top_k` | 50 | grasps kept per object after NMS |
/// | `min_object_points` | 30 | smaller object clouds get no grasps (and a reason) |
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GraspConfig {
    /// The gripper model.
    pub gripper: Gripper,
    /// Seeds per object (farthest point sampling).
    pub seeds_per_object: usize,
    /// Number of Fibonacci views on the sphere.
    pub views: usize,
    /// Largest angle between an approach and the seed's inward normal, rad.
    pub max_view_angle: f32,
    /// Approaches within this angle of straight down are tried from every seed, rad (0: none).
    pub top_view_angle: f32,
    /// In-plane rotations over [0, π).
    pub angles: usize,
    /// Fingertip depths past the grasp point, m.
    pub depths: Vec<f32>,
    /// Clearance added to the held extent to get the width, m.
    pub width_margin: f32,
    /// Minimum number of object points between the fingers.
    pub min_points_between: usize,
    /// Number of scene points tolerated inside fingers, palm or approach corridor.
    pub collision_tolerance: usize,
    /// Thickness of the contact patch along the closing axis, m.
    pub contact_band: f32,
    /// Distance from the fingertip line within which cloud points lie on it, m.
    pub contact_radius: f32,
    /// Grasps with a pad contact nearer the fingertips than this (along the approach, m) hold
    /// the object with the pads' tip edges: they rank after every grasp held on the pad faces.
    pub min_tip_distance: f32,
    /// Friction coefficients tested, ascending.
    pub mu_grid: Vec<f32>,
    /// NMS translation threshold, m.
    pub nms_translation: f32,
    /// NMS rotation threshold, rad.
    pub nms_rotation: f32,
    /// Grasps kept per object.
    pub top_k: usize,
    /// Object clouds with fewer points get no grasps.
    pub min_object_points: usize,
}

impl Default for GraspConfig {
    fn default() -> Self {
        GraspConfig {
            gripper: Gripper::graspnet(),
            seeds_per_object: 48,
            views: 300,
            max_view_angle: 60f32.to_radians(),
            top_view_angle: 30f32.to_radians(),
            angles: 12,
            depths: vec![0.01, 0.02, 0.03, 0.04, 0.05],
            width_margin: 0.01,
            min_points_between: 10,
            collision_tolerance: 0,
            contact_band: 0.002,
            contact_radius: 0.004,
            min_tip_distance: 0.005,
            mu_grid: closure::MU_GRID.to_vec(),
            nms_translation: nms::NMS_TRANSLATION,
            nms_rotation: nms::NMS_ROTATION,
            top_k: 50,
            min_object_points: 30,
        }
    }
}

impl GraspConfig {
    /// Checks every parameter, naming the first bad one.
    pub fn validate(&self) -> Result<()> {
        self.gripper.validate()?;
        let bad = |what: &str, why: String| Err(PipelineError::invalid(format!("grasp.{what}"), why));
        if self.seeds_per_object == 0 || self.views == 0 || self.angles == 0 || self.top_k == 0 {
            return bad("seeds_per_object/views/angles/top_k", "must be at least 1".into());
        }
        if !(self.max_view_angle > 0.0 && self.max_view_angle <= std::f32::consts::PI) {
            return bad("max_view_angle", format!("{} rad must be in (0, π]", self.max_view_angle));
        }
        if !(self.top_view_angle >= 0.0 && self.top_view_angle <= std::f32::consts::PI) {
            return bad("top_view_angle", format!("{} rad must be in [0, π]", self.top_view_angle));
        }
        if self.depths.is_empty() || self.depths.iter().any(|d| !(d.is_finite() && *d > 0.0 && *d <= MAX_DEPTH)) {
            return bad("depths", format!("{:?} m must be non-empty, each in (0, {MAX_DEPTH}]", self.depths));
        }
        for (what, v) in [
            ("width_margin", self.width_margin),
            ("contact_band", self.contact_band),
            ("contact_radius", self.contact_radius),
            ("min_tip_distance", self.min_tip_distance),
            ("nms_translation", self.nms_translation),
            ("nms_rotation", self.nms_rotation),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(what, format!("{v} must be finite and non-negative"));
            }
        }
        if self.width_margin >= self.gripper.max_width {
            return bad("width_margin", "must be smaller than the gripper's opening".into());
        }
        if self.mu_grid.is_empty()
            || self.mu_grid.windows(2).any(|w| w[1] <= w[0])
            || self.mu_grid.iter().any(|m| !(m.is_finite() && *m > 0.0))
        {
            return bad("mu_grid", format!("{:?} must be positive and strictly ascending", self.mu_grid));
        }
        Ok(())
    }
}

/// Deepest grasp, m: the executed 2F-85's finger links are [`robotiq::TIP_X`] −
/// [`robotiq::PALM_X`] = 58 mm long, so a deeper grasp would put its palm past the grasp point.
pub const MAX_DEPTH: f32 = (robotiq::TIP_X - robotiq::PALM_X) as f32;

/// Label of background points (desk, unsegmented points) in [`GraspScene::labels`].
pub const BACKGROUND: u32 = u32::MAX;

/// Neighbours used to estimate normals of object clouds that come without them.
pub const NORMAL_NEIGHBOURS: usize = 16;

/// The points the predictor sees, world frame: every point labelled with its segment (object id)
/// or [`BACKGROUND`]. Object points carry unit normals.
#[derive(Debug, Clone, Default)]
pub struct GraspScene {
    /// Positions, m.
    pub points: Vec<Vec3>,
    /// Segment id per point, [`BACKGROUND`] for the background.
    pub labels: Vec<u32>,
    /// Unit normal per point (zero for background points, which need none).
    pub normals: Vec<Vec3>,
    /// The supporting plane `normal · p + offset = 0` (unit normal, up), when known (the desk
    /// plane the segmentation fitted): the executed gripper must stay above it.
    pub support: Option<(Vec3, f32)>,
}

impl GraspScene {
    /// A scene from per-object clouds (any id but [`BACKGROUND`]) and the background cloud (the
    /// scene points that belong to no object). Object clouds without normals get PCA normals from
    /// their [`NORMAL_NEIGHBOURS`] nearest neighbours (`pipeline::cloud::normals`); the sign does
    /// not matter here. Non-finite points are errors.
    pub fn new(objects: &[(u32, &PointCloud)], background: &PointCloud) -> Result<GraspScene> {
        let mut s = GraspScene::default();
        let mut seen = std::collections::BTreeSet::new();
        for &(id, cloud) in objects {
            if id == BACKGROUND {
                return Err(PipelineError::invalid("object id", format!("{id} is reserved for the background")));
            }
            if !seen.insert(id) {
                return Err(PipelineError::invalid("object id", format!("{id} appears twice")));
            }
            let estimated;
            let cloud = if !cloud.is_empty() && !cloud.has_normals() {
                if let Some(i) = cloud.points.iter().position(|p| !p.is_finite()) {
                    return Err(PipelineError::invalid(format!("object {id} cloud"), format!("point {i} is not finite")));
                }
                let mut c = PointCloud::from_points(cloud.points.clone());
                if c.len() > 3 {
                    let k = NORMAL_NEIGHBOURS.min(c.len() - 1);
                    crate::cloud::normals::estimate_normals(
                        &mut c,
                        k,
                        crate::cloud::normals::NormalOrientation::Hemisphere(Vec3::Z),
                    )?;
                } else {
                    c.normals = vec![Vec3::ZERO; c.len()];
                }
                estimated = c;
                &estimated
            } else {
                cloud
            };
            for (i, (&p, &n)) in cloud.points.iter().zip(&cloud.normals).enumerate() {
                if !p.is_finite() || !n.is_finite() {
                    return Err(PipelineError::invalid(format!("object {id} cloud"), format!("point {i} is not finite")));
                }
                s.points.push(p);
                s.labels.push(id);
                s.normals.push(n.normalize_or_zero());
            }
        }
        for (i, &p) in background.points.iter().enumerate() {
            if !p.is_finite() {
                return Err(PipelineError::invalid("background cloud", format!("point {i} is not finite")));
            }
            s.points.push(p);
            s.labels.push(BACKGROUND);
            s.normals.push(Vec3::ZERO);
        }
        Ok(s)
    }
    /// The scene with a supporting plane `normal · p + offset = 0` (normal pointing up).
    pub fn with_support(mut self, normal: Vec3, offset: f32) -> Result<GraspScene> {
        if !(normal.is_finite() && offset.is_finite() && (normal.length() - 1.0).abs() < 1e-3) {
            return Err(PipelineError::invalid(
                "support plane",
                format!("normal {normal} / offset {offset} is not a unit plane"),
            ));
        }
        self.support = Some((normal, offset));
        Ok(self)
    }
    /// Indices of the points of object `id`.
    pub fn object_indices(&self, id: u32) -> Vec<usize> {
        (0..self.points.len()).filter(|&i| self.labels[i] == id).collect()
    }
    /// The object ids present, ascending.
    pub fn object_ids(&self) -> Vec<u32> {
        let set: std::collections::BTreeSet<u32> = self.labels.iter().copied().filter(|&l| l != BACKGROUND).collect();
        set.into_iter().collect()
    }
}

/// Why a candidate was rejected.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Rejection {
    /// The held extent plus margin exceeds the gripper's opening.
    TooWide,
    /// Fingers, palm or approach corridor hit scene points, or a foreign point lies between the fingers.
    Collision,
    /// Too few object points between the fingers.
    Empty,
    /// No usable contact normal on one side.
    NoContact,
    /// The fingertip-line contacts (graspnetAPI's) need more friction than the grid's largest μ.
    NoForceClosure,
    /// The executed 2F-85 ([`robotiq::SweptGripper`]) hits scene points or the support plane
    /// on its approach, or its preshape exceeds the stroke.
    ApproachCollision,
}

/// How many candidates each rejection took.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct RejectionCounts {
    /// [`Rejection::TooWide`].
    pub too_wide: u64,
    /// [`Rejection::Collision`].
    pub collision: u64,
    /// [`Rejection::Empty`].
    pub empty: u64,
    /// [`Rejection::NoContact`].
    pub no_contact: u64,
    /// [`Rejection::NoForceClosure`].
    pub no_force_closure: u64,
    /// [`Rejection::ApproachCollision`] (counted among the candidates checked, in rank order).
    #[serde(default)]
    pub approach_collision: u64,
}

impl RejectionCounts {
    fn add(&mut self, r: Rejection) {
        match r {
            Rejection::TooWide => self.too_wide += 1,
            Rejection::Collision => self.collision += 1,
            Rejection::Empty => self.empty += 1,
            Rejection::NoContact => self.no_contact += 1,
            Rejection::NoForceClosure => self.no_force_closure += 1,
            Rejection::ApproachCollision => self.approach_collision += 1,
        }
    }
    fn merge(&mut self, o: &RejectionCounts) {
        self.too_wide += o.too_wide;
        self.collision += o.collision;
        self.empty += o.empty;
        self.no_contact += o.no_contact;
        self.no_force_closure += o.no_force_closure;
        self.approach_collision += o.approach_collision;
    }
}

/// What happened for one object.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ObjectReport {
    /// Segment id.
    pub object_id: u32,
    /// Points in the object's cloud.
    pub points: usize,
    /// Seeds sampled.
    pub seeds: usize,
    /// Candidates evaluated (seed × kept view × angle × depth).
    pub candidates: u64,
    /// Rejections by cause.
    pub rejected: RejectionCounts,
    /// Candidates that passed every test (before NMS).
    pub feasible: u64,
    /// Grasps kept after the executability check, NMS and top-k.
    pub kept: usize,
    /// Why the object got no grasps, when it got none.
    pub reason: Option<String>,
}

/// The predictor's output: grasps of all objects (by object id, then decreasing score) and one
/// report per object.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct GraspPrediction {
    /// Kept grasps.
    pub grasps: Vec<Grasp>,
    /// Per-object reports, by object id.
    pub objects: Vec<ObjectReport>,
    /// Why the scene got no grasps at all, when it got none.
    pub reason: Option<String>,
}

/// A scene point in a candidate's (un-centred) gripper frame.
#[derive(Debug, Clone, Copy)]
struct Local {
    p: Vec3,
    index: u32,
}

/// Judges one candidate on points already in its gripper frame (grasp point at the origin,
/// before centring). Returns the grasp in that frame's terms: the y shift of the centre, width,
/// the label's μ_min and contacts (gripper frame) with their normals (world frame), and what the
/// executed pads hold.
struct Judged {
    shift_y: f32,
    width: f32,
    /// The unquantised friction the pad contacts need (the rank's).
    mu_required: f32,
    /// graspnetAPI's label: the grid μ at which the fingertip-line contacts are in force closure.
    mu_min: f32,
    /// Distance along the approach from the pad contact nearer the fingertips to the tips, m.
    tip_distance: f32,
    contacts: [Vec3; 2],
    normals_world: [Vec3; 2],
}

/// Accumulates the points of one finger's contact patch: those within the contact band of the
/// first surface the finger meets (the lowest y for the left finger, the highest for the right).
#[derive(Default)]
struct Patch {
    sum: Vec3,
    normal: Vec3,
    count: u32,
}

impl Patch {
    fn add(&mut self, q: Vec3, n: Vec3, face: Vec3) {
        self.sum += q;
        self.normal += if n.dot(face) < 0.0 { -n } else { n };
        self.count += 1;
    }
    /// Centroid (gripper frame) and unit normal (world frame), when the patch has a usable normal.
    fn contact(&self) -> Option<(Vec3, Vec3)> {
        (self.count > 0 && self.normal.length_squared() >= 1e-12).then(|| (self.sum / self.count as f32, self.normal.normalize()))
    }
}

/// The contacts of both fingers among `pts` (gripper-frame position, world normal), each finger
/// touching the points within `band` of the extreme y on its side; `None` when a side has none.
fn contact_pair(pts: &[(Vec3, Vec3)], band: f32, closing: Vec3) -> Option<[(Vec3, Vec3); 2]> {
    let lo = pts.iter().map(|p| p.0.y).fold(f32::INFINITY, f32::min);
    let hi = pts.iter().map(|p| p.0.y).fold(f32::NEG_INFINITY, f32::max);
    let (mut left, mut right) = (Patch::default(), Patch::default());
    for &(q, n) in pts {
        if q.y <= lo + band {
            left.add(q, n, -closing);
        }
        if q.y >= hi - band {
            right.add(q, n, closing);
        }
    }
    Some([left.contact()?, right.contact()?])
}

/// Points whose normal is within acos of this of perpendicular to the closing axis are not used
/// to find where the fingertip line meets the surface (their tangent planes run along it; such a
/// contact would need μ > 10 anyway).
const MIN_LINE_COSINE: f32 = 0.1;

fn judge(
    scene: &GraspScene,
    local: &[Local],
    own: u32,
    rotation: &Mat3,
    depth: f32,
    cfg: &GraspConfig,
) -> std::result::Result<Judged, Rejection> {
    let g = &cfg.gripper;
    let mut ys: Vec<f32> = local
        .iter()
        .filter(|l| scene.labels[l.index as usize] == own && l.p.x > -g.depth_base && l.p.x < depth && l.p.y.abs() <= g.max_width)
        .map(|l| l.p.y)
        .collect();
    if ys.is_empty() {
        return Err(Rejection::Empty);
    }
    ys.sort_by(f32::total_cmp);
    let gap = g.finger_width + cfg.width_margin;
    let mut runs: Vec<(f32, f32)> = vec![(ys[0], ys[0])];
    for &y in &ys[1..] {
        let last = runs.last_mut().expect("runs is non-empty");
        if y - last.1 >= gap { runs.push((y, y)) } else { last.1 = y }
    }
    let (lo, hi) = match runs.iter().position(|r| r.1 >= 0.0) {
        Some(i) if runs[i].0 <= 0.0 => runs[i],
        Some(0) => runs[0],
        Some(i) => (runs[i - 1].0, runs[i].1),
        None => *runs.last().expect("runs is non-empty"),
    };
    let width = hi - lo + cfg.width_margin;
    if width > g.max_width {
        return Err(Rejection::TooWide);
    }
    let c = 0.5 * (lo + hi);
    let pad_start = depth - robotiq::PAD_LENGTH as f32;
    let r2 = cfg.contact_radius * cfg.contact_radius;
    let mut collisions = 0usize;
    let mut inside = 0usize;
    let mut on_line: Vec<(Vec3, Vec3)> = Vec::new();
    let mut on_pads: Vec<(Vec3, Vec3)> = Vec::new();
    for l in local {
        let q = Vec3::new(l.p.x, l.p.y - c, l.p.z);
        let i = l.index as usize;
        let mine = scene.labels[i] == own;
        // The fingertip line x = depth, z = 0 (it may pass just beyond the fingers' x range).
        if mine && q.y.abs() <= 0.5 * width && (q.x - depth).powi(2) + q.z * q.z <= r2 {
            on_line.push((q, scene.normals[i]));
        }
        match g.region(q, width, depth) {
            None => {}
            Some(GripperRegion::Closing) => {
                if !mine {
                    collisions += 1;
                } else {
                    inside += 1;
                    if q.x >= pad_start {
                        on_pads.push((q, scene.normals[i]));
                    }
                }
            }
            Some(_) => collisions += 1,
        }
        if collisions > cfg.collision_tolerance {
            return Err(Rejection::Collision);
        }
    }
    if inside < cfg.min_points_between {
        return Err(Rejection::Empty);
    }
    let to_grip = rotation.transpose();
    let closing = rotation.y_axis;
    let need =
        |pair: &[(Vec3, Vec3); 2]| closure::required_friction(pair[0].0, to_grip * pair[0].1, pair[1].0, to_grip * pair[1].1);
    // Where each point's tangent plane crosses the fingertip line: the surface the line meets.
    let crossings: Vec<(Vec3, Vec3)> = on_line
        .iter()
        .filter_map(|&(q, n)| {
            let m = to_grip * n;
            let y = q.y - (m.x * (depth - q.x) - m.z * q.z) / m.y;
            (m.y.abs() >= MIN_LINE_COSINE && y.abs() <= 0.5 * width).then_some((Vec3::new(depth, y, 0.0), n))
        })
        .collect();
    let label = contact_pair(&crossings, cfg.contact_band, closing).ok_or(Rejection::NoContact)?;
    let pads = contact_pair(&on_pads, cfg.contact_band, closing).ok_or(Rejection::NoContact)?;
    let mu_label = need(&label).ok_or(Rejection::NoContact)?;
    let mu_pads = need(&pads).ok_or(Rejection::NoContact)?;
    let mu_min = closure::quantise_mu(mu_label, &cfg.mu_grid).ok_or(Rejection::NoForceClosure)?;
    Ok(Judged {
        shift_y: c,
        width,
        mu_required: mu_pads,
        mu_min,
        tip_distance: depth - pads[0].0.x.max(pads[1].0.x),
        contacts: [label[0].0, label[1].0],
        normals_world: [label[0].1, label[1].1],
    })
}

/// Judges one explicit candidate: grasp point `t` (world, m), gripper→world `rotation` (columns
/// approach, closing, height) and `depth` (m), for object `object_id`, against every scene point.
/// On success the grasp is centred on what it holds (so its translation may move along the
/// closing axis) and scored.
pub fn evaluate_candidate(
    scene: &GraspScene,
    object_id: u32,
    t: Vec3,
    rotation: Mat3,
    depth: f32,
    cfg: &GraspConfig,
) -> std::result::Result<Grasp, Rejection> {
    let to_grip = rotation.transpose();
    let local: Vec<Local> = scene
        .points
        .iter()
        .enumerate()
        .map(|(i, &p)| Local { p: to_grip * (p - t), index: i as u32 })
        .filter(|l| l.p.z.abs() < 0.5 * cfg.gripper.height)
        .collect();
    let j = judge(scene, &local, object_id, &rotation, depth, cfg)?;
    let grasp = finish(&j, object_id, t, rotation, depth, cfg);
    if !executable(scene, &grasp, cfg) {
        return Err(Rejection::ApproachCollision);
    }
    Ok(grasp)
}

/// Whether the executed 2F-85, opened to the preshape and inflated by
/// [`robotiq::CHECK_CLEARANCE`], passes from the pre-grasp offset to `grasp` without more than
/// [`GraspConfig::collision_tolerance`] scene points inside it and without dipping below the
/// scene's support plane (when known). Only the cloud is consulted, never the truth.
pub fn executable(scene: &GraspScene, grasp: &Grasp, cfg: &GraspConfig) -> bool {
    let Some(swept) = robotiq::SweptGripper::new(grasp.width, grasp.depth, robotiq::CHECK_CLEARANCE as f32) else {
        return false;
    };
    if let Some((n, d)) = scene.support
        && swept.lowest_height(&grasp.rotation, grasp.translation, n, d) < 0.0
    {
        return false;
    }
    let r2 = swept.bounding_radius().powi(2);
    let to_grip = grasp.rotation.transpose();
    let mut hits = 0usize;
    for &p in &scene.points {
        let d = p - grasp.translation;
        if d.length_squared() <= r2 && swept.contains(to_grip * d) {
            hits += 1;
            if hits > cfg.collision_tolerance {
                return false;
            }
        }
    }
    true
}

fn finish(j: &Judged, object_id: u32, t: Vec3, rotation: Mat3, depth: f32, cfg: &GraspConfig) -> Grasp {
    let centre = t + rotation.y_axis * j.shift_y;
    let shift = Vec3::new(0.0, j.shift_y, 0.0);
    Grasp {
        score: closure::score_from_mu(j.mu_min),
        width: j.width,
        height: cfg.gripper.height,
        depth,
        rotation,
        translation: centre,
        object_id,
        mu_min: j.mu_min,
        contacts: [rotation * (j.contacts[0] + shift) + t, rotation * (j.contacts[1] + shift) + t],
        contact_normals: j.normals_world,
    }
}

/// A grasp that passed the cloud tests, with what its rank needs.
#[derive(Debug, Clone, Copy)]
struct Candidate {
    grasp: Grasp,
    /// The unquantised friction its pad contacts need.
    mu_required: f32,
    /// Distance from the contact nearer the fingertips to the tips, m.
    tip_distance: f32,
}

/// Candidate grasps of one seed that pass every test but the executability check, and the
/// rejection tally.
fn seed_grasps(
    scene: &GraspScene,
    own: u32,
    seed: usize,
    n_out: Vec3,
    views: &[Vec3],
    near: &[u32],
    cfg: &GraspConfig,
) -> (Vec<Candidate>, RejectionCounts, u64) {
    let g = &cfg.gripper;
    let t = scene.points[seed];
    let angles = sampling::inplane_angles(cfg.angles);
    let d_max = cfg.depths.iter().copied().fold(f32::MIN, f32::max);
    let x_min = -(g.depth_base + g.finger_width);
    let r_yz = g.max_width + 0.5 * cfg.width_margin + g.finger_width;
    let r2 = r_yz * r_yz + 0.25 * g.height * g.height;
    let mut out = Vec::new();
    let mut rej = RejectionCounts::default();
    let mut count = 0u64;
    let mut view_pts: Vec<(f32, f32, f32, u32)> = Vec::with_capacity(near.len());
    let mut local: Vec<Local> = Vec::with_capacity(near.len());
    let down = -scene.support.map_or(Vec3::Z, |(n, _)| n);
    let dirs = sampling::approach_directions(views, n_out, cfg.max_view_angle, down, cfg.top_view_angle);
    for &a in &dirs {
        let base = rotation_from_approach(a, 0.0);
        view_pts.clear();
        for &i in near {
            let d = scene.points[i as usize] - t;
            let x = d.dot(base.x_axis);
            if x <= x_min || x > d_max + cfg.contact_radius {
                continue;
            }
            let (u, v) = (d.dot(base.y_axis), d.dot(base.z_axis));
            if u * u + v * v <= r2 {
                view_pts.push((x, u, v, i));
            }
        }
        for &ang in &angles {
            let rotation = rotation_from_approach(a, ang);
            let (s, c) = ang.sin_cos();
            local.clear();
            for &(x, u, v, i) in &view_pts {
                let z = -s * u + c * v;
                if z.abs() < 0.5 * g.height {
                    local.push(Local { p: Vec3::new(x, c * u + s * v, z), index: i });
                }
            }
            for &depth in &cfg.depths {
                count += 1;
                match judge(scene, &local, own, &rotation, depth, cfg) {
                    Ok(j) => out.push(Candidate {
                        grasp: finish(&j, own, t, rotation, depth, cfg),
                        mu_required: j.mu_required,
                        tip_distance: j.tip_distance,
                    }),
                    Err(r) => rej.add(r),
                }
            }
        }
    }
    (out, rej, count)
}

/// Width of the friction buckets the rank compares first (see [`select_executable`]).
pub const RANK_MU_STEP: f32 = 0.05;

/// The rank key of a candidate (less is better): whether a contact lies within
/// [`GraspConfig::min_tip_distance`] of the fingertips (held by the pads' tip edges), the
/// friction its pad contacts need in buckets of [`RANK_MU_STEP`] (the grasp holds on a more
/// slippery surface), then the distance of the grasp axis (the line through the grasp point
/// along the closing axis) from the object cloud's centroid, m (the lifted object's weight
/// twists the pads less).
fn rank_key(c: &Candidate, centroid: Vec3, cfg: &GraspConfig) -> (bool, u32, f32) {
    let tip_edge = !(c.tip_distance >= cfg.min_tip_distance);
    let bucket = (c.mu_required / RANK_MU_STEP).ceil().max(0.0) as u32;
    let d = centroid - c.grasp.translation;
    let axis = c.grasp.rotation.y_axis;
    (tip_edge, bucket, (d - axis * d.dot(axis)).length())
}

/// One object's grasps in rank order ([`rank_key`], ties by candidate order): each candidate is
/// suppressed when a kept grasp lies within the NMS thresholds (graspnetAPI's rule), else kept
/// when it is [`executable`], until [`GraspConfig::top_k`] are kept. The same set as checking
/// every candidate, then NMS, then top-k, without checking the candidates it would drop. Returns
/// the kept grasps and the number found not executable.
fn select_executable(scene: &GraspScene, cands: Vec<Candidate>, centroid: Vec3, cfg: &GraspConfig) -> (Vec<Grasp>, u64) {
    let keys: Vec<(bool, u32, f32)> = cands.iter().map(|c| rank_key(c, centroid, cfg)).collect();
    let mut order: Vec<usize> = (0..cands.len()).collect();
    order.sort_by(|&i, &j| {
        let (a, b) = (&keys[i], &keys[j]);
        a.0.cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.total_cmp(&b.2)).then(i.cmp(&j))
    });
    let mut kept: Vec<Grasp> = Vec::new();
    let mut blocked = 0u64;
    for i in order {
        if kept.len() >= cfg.top_k {
            break;
        }
        let g = &cands[i].grasp;
        let suppressed = kept
            .iter()
            .any(|k| k.translation.distance(g.translation) < cfg.nms_translation && nms::rotation_angle(k, g) < cfg.nms_rotation);
        if suppressed {
            continue;
        }
        if executable(scene, g, cfg) {
            kept.push(*g);
        } else {
            blocked += 1;
        }
    }
    (kept, blocked)
}

/// Predicts grasps for every object of `scene` (see the module docs). Deterministic: the result
/// does not depend on the number of threads. An object whose cloud is too small, or a scene with
/// no objects, gets no grasps and a reason; bad parameters are errors.
pub fn predict(scene: &GraspScene, cfg: &GraspConfig) -> Result<GraspPrediction> {
    predict_with_progress(scene, cfg, &|_| {}, &|| {})
}

/// [`predict`], reporting progress: `start` gets the number of seed points to sample around
/// before the work begins, and `seed_done` is called (from any worker thread) after each.
pub fn predict_with_progress(
    scene: &GraspScene,
    cfg: &GraspConfig,
    start: &dyn Fn(usize),
    seed_done: &(dyn Fn() + Sync),
) -> Result<GraspPrediction> {
    cfg.validate()?;
    if scene.labels.len() != scene.points.len() || scene.normals.len() != scene.points.len() {
        return Err(PipelineError::invalid("grasp scene", "points, labels and normals differ in length"));
    }
    let ids = scene.object_ids();
    if ids.is_empty() {
        return Ok(GraspPrediction { reason: Some("the scene has no object points".into()), ..Default::default() });
    }
    let views = sampling::fibonacci_views(cfg.views);
    let g = &cfg.gripper;
    let d_max = cfg.depths.iter().copied().fold(f32::MIN, f32::max);
    let x_reach = (g.depth_base + g.finger_width).max(d_max + cfg.contact_radius);
    let r_yz = g.max_width + 0.5 * cfg.width_margin + g.finger_width;
    let radius2 = x_reach * x_reach + r_yz * r_yz + 0.25 * g.height * g.height;

    // (object, seed, outward normal) jobs, in a fixed order.
    let mut reports = Vec::new();
    let mut jobs = Vec::new();
    for &id in &ids {
        let idx = scene.object_indices(id);
        let mut report = ObjectReport { object_id: id, points: idx.len(), ..Default::default() };
        if idx.len() < cfg.min_object_points {
            report.reason = Some(format!("only {} points (fewer than {})", idx.len(), cfg.min_object_points));
        } else {
            let pts: Vec<Vec3> = idx.iter().map(|&i| scene.points[i]).collect();
            let centroid = pts.iter().copied().sum::<Vec3>() / pts.len() as f32;
            let seeds = sampling::farthest_point_sampling(&pts, cfg.seeds_per_object);
            report.seeds = seeds.len();
            for s in seeds {
                let i = idx[s];
                let n = scene.normals[i];
                let n_out = if n.dot(scene.points[i] - centroid) < 0.0 { -n } else { n };
                if n_out.length_squared() > 0.5 {
                    jobs.push((reports.len(), id, i, n_out));
                }
            }
        }
        reports.push(report);
    }
    start(jobs.len());
    let results: Vec<(usize, Vec<Candidate>, RejectionCounts, u64)> = jobs
        .par_iter()
        .map(|&(r, id, seed, n_out)| {
            let t = scene.points[seed];
            let near: Vec<u32> =
                (0..scene.points.len() as u32).filter(|&i| scene.points[i as usize].distance_squared(t) <= radius2).collect();
            let (gs, rej, n) = seed_grasps(scene, id, seed, n_out, &views, &near, cfg);
            seed_done();
            (r, gs, rej, n)
        })
        .collect();
    let mut per_object: Vec<Vec<Candidate>> = vec![Vec::new(); reports.len()];
    for (r, gs, rej, n) in results {
        reports[r].candidates += n;
        reports[r].rejected.merge(&rej);
        reports[r].feasible += gs.len() as u64;
        per_object[r].extend(gs);
    }
    let ranked: Vec<(Vec<Grasp>, u64)> = per_object
        .into_par_iter()
        .zip(&reports)
        .map(|(cands, report)| {
            let idx = scene.object_indices(report.object_id);
            let centroid = idx.iter().map(|&i| scene.points[i]).sum::<Vec3>() / idx.len().max(1) as f32;
            select_executable(scene, cands, centroid, cfg)
        })
        .collect();
    let mut grasps = Vec::new();
    for (report, (kept, blocked)) in reports.iter_mut().zip(ranked) {
        report.rejected.approach_collision += blocked;
        report.kept = kept.len();
        if kept.is_empty() && report.reason.is_none() {
            let r = &report.rejected;
            report.reason = Some(format!(
                "all {} candidates rejected (too wide {}, collision {}, empty {}, no contact {}, no force closure {}, approach collision {})",
                report.candidates, r.too_wide, r.collision, r.empty, r.no_contact, r.no_force_closure, r.approach_collision
            ));
        }
        grasps.extend(kept);
    }
    let reason = grasps.is_empty().then(|| "no object got a feasible grasp".to_string());
    Ok(GraspPrediction { grasps, objects: reports, reason })
}
