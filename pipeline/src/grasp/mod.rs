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
mod candidate;
pub mod closure;
mod config;
pub mod gripper;
pub mod io;
pub mod nms;
pub mod npy;
mod predict;
mod report;
pub mod robotiq;
pub mod sampling;
mod scene;

pub use candidate::{evaluate_candidate, executable};
pub use config::{GraspConfig, MAX_DEPTH};
pub use gripper::{GRASP_ARRAY_LEN, Grasp, Gripper, GripperRegion, rotation_from_approach};
pub use predict::{RANK_MU_STEP, predict, predict_with_progress};
pub use report::{GraspPrediction, ObjectReport, Rejection, RejectionCounts};
pub use scene::{BACKGROUND, GraspScene, NORMAL_NEIGHBOURS};
