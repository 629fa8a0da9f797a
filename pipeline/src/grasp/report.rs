//! What the predictor reports: rejections, per-object reports and the prediction.
use super::gripper::Grasp;
use serde::{Deserialize, Serialize};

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
    /// The executed 2F-85 ([`robotiq::SweptGripper`](super::robotiq::SweptGripper)) hits scene
    /// points or the support plane on its approach, or its preshape exceeds the stroke.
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
    pub(super) fn add(&mut self, r: Rejection) {
        match r {
            Rejection::TooWide => self.too_wide += 1,
            Rejection::Collision => self.collision += 1,
            Rejection::Empty => self.empty += 1,
            Rejection::NoContact => self.no_contact += 1,
            Rejection::NoForceClosure => self.no_force_closure += 1,
            Rejection::ApproachCollision => self.approach_collision += 1,
        }
    }
    pub(super) fn merge(&mut self, o: &RejectionCounts) {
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
