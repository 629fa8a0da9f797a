//! The predictor's parameters ([`GraspConfig`]), their validation, and the deepest grasp.
use super::gripper::Gripper;
use super::{closure, nms, robotiq};
use crate::error::{PipelineError, Result};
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
