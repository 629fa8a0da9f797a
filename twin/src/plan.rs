//! Planning an arm trial: the IK solutions of the grasp pose, the approach and lift paths, and
//! a collision-checked transit from home to the pre-grasp.
//!
//! # Transit planning
//! Among the IK solutions of the grasp pose (nearest home first) whose approach and lift paths
//! are continuous, the planner takes the first whose arm links keep
//! [`TrialConfig::transit_clearance`] from the desk and objects along the approach (the gripper
//! on the approach is the grasp stage's to check, against its cloud) and whose transit keeps
//! that clearance between the whole robot (arm and gripper, opened to the preshape) and the
//! desk and objects, at every check (joint steps of at most
//! [`TrialConfig::transit_check_step`]). Two transits are tried per solution: the straight
//! joint-space move from home, and one through a hover pose above the pre-grasp (the gripper's
//! lowest point [`TrialConfig::hover_clearance`] above the tallest object), from which the
//! gripper descends straight down.
use crate::gripper as g;
use crate::index::ModelIndex;
use crate::model::ArmPlacement;
use crate::trial::TrialConfig;
use crate::ur3e;
use glam::{DMat4, DVec3};
use mujoco_rs::prelude::*;
use pipeline::grasp::Grasp;

/// A planned arm motion for one grasp: joint paths (rad) from home to the pre-grasp, along the
/// approach and along the lift.
pub(crate) struct ArmPlan {
    pub(crate) transit: Vec<[f64; 6]>,
    /// Whether the transit goes through the hover pose.
    pub(crate) hover: bool,
    pub(crate) approach: Vec<[f64; 6]>,
    pub(crate) lift: Vec<[f64; 6]>,
}

/// Why no arm plan exists.
pub(crate) enum NoPlan {
    /// No IK solution with continuous approach and lift paths.
    Unreachable,
    /// Solutions exist, but every transit collides (with what, first found).
    TransitBlocked(String),
}

/// The arm's kinematics at its placement, without any scene: what the robot knows about itself.
#[derive(Debug, Clone, Copy)]
pub struct ArmKinematics {
    base_from_world: DMat4,
    trial: TrialConfig,
}

impl ArmKinematics {
    /// The kinematics of a UR3e standing at `placement`, planning with the default
    /// [`TrialConfig`].
    pub fn new(placement: &ArmPlacement) -> Self {
        ArmKinematics { base_from_world: placement.world_from_base().inverse(), trial: TrialConfig::default() }
    }

    /// The same kinematics planning with `trial` (its approach distance, lift height and path
    /// resolution).
    pub fn with_trial_config(self, trial: TrialConfig) -> Self {
        ArmKinematics { trial, ..self }
    }

    fn base_from_flange(&self, world_from_gripper: &DMat4) -> DMat4 {
        self.base_from_world * *world_from_gripper * g::FLANGE_FROM_GRIPPER.inverse()
    }

    /// IK along a straight path from `from` to `to` (gripper poses, same rotation), starting at
    /// configuration `q0` (which solves `from`): each point's solution nearest the previous one.
    fn ik_path(&self, from: &DMat4, to: &DMat4, q0: [f64; 6]) -> Option<Vec<[f64; 6]>> {
        let a = from.w_axis.truncate();
        let b = to.w_axis.truncate();
        let n = ((b - a).length() / self.trial.path_step).ceil().max(1.0) as usize;
        let mut out = Vec::with_capacity(n + 1);
        out.push(q0);
        let mut prev = q0;
        for k in 1..=n {
            let mut t = *from;
            t.w_axis = (a + (b - a) * (k as f64 / n as f64)).extend(1.0);
            let sols = ur3e::solutions_near(&self.base_from_flange(&t), &prev);
            let q = *sols.first()?;
            if (0..6).any(|i| (q[i] - prev[i]).abs() > self.trial.max_path_jump) {
                return None;
            }
            out.push(q);
            prev = q;
        }
        Some(out)
    }

    /// Whether a trial of `grasp` has a kinematic plan: an IK solution within the joint limits at
    /// the grasp from which the straight approach (from the pre-grasp) and the lift stay
    /// continuous. Collisions are not checked (they need the scene); a grasp that fails here
    /// is `unreachable` in [`crate::Twin::run_trial`].
    pub fn reaches(&self, grasp: &Grasp) -> bool {
        let (pre, wfg, lift) = trial_poses(grasp, &self.trial);
        ur3e::solutions_near(&self.base_from_flange(&wfg), &ur3e::HOME)
            .into_iter()
            .any(|q| self.ik_path(&wfg, &pre, q).is_some() && self.ik_path(&wfg, &lift, q).is_some())
    }
}

/// The transit planner: the planning model (the simulated one with a
/// [`TrialConfig::transit_clearance`] contact margin on the robot) and the arm's kinematics.
pub(crate) struct Planner {
    model: MjModel,
    kinematics: ArmKinematics,
}

impl Planner {
    /// A planner on `model`, which must have the same joints and geoms as the simulated model
    /// (the [`ModelIndex`] passed to the queries is the simulated model's).
    pub(crate) fn new(model: MjModel, kinematics: ArmKinematics) -> Planner {
        Planner { model, kinematics }
    }

    /// What the robot touches (`desk` or `object_<id>`) closer than the transit clearance at
    /// arm configuration `q` with the fingers at `closure` (m of closing travel): the arm links
    /// only (`arm_only`), or the arm and the gripper. `data` belongs to the planning model.
    fn robot_contact(
        &self,
        ix: &ModelIndex,
        data: &mut MjData<&MjModel>,
        q: &[f64; 6],
        closure: f64,
        arm_only: bool,
    ) -> Option<String> {
        data.reset();
        for i in 0..6 {
            data.qpos_mut()[ix.arm_qpos[i]] = q[i];
        }
        for k in 0..2 {
            data.qpos_mut()[ix.finger_qpos[k]] = 0.5 * closure;
        }
        data.forward();
        ix.first_robot_contact(data, arm_only, self.kinematics.trial.transit_clearance)
    }

    /// The first contact along a joint path (checked at joint steps of at most
    /// [`TrialConfig::transit_check_step`]) with the gripper at `closure`, of the arm links only
    /// (`arm_only`) or of the whole robot.
    fn path_contact(
        &self,
        ix: &ModelIndex,
        data: &mut MjData<&MjModel>,
        path: &[[f64; 6]],
        closure: f64,
        arm_only: bool,
    ) -> Option<String> {
        for w in path.windows(2) {
            let jump = (0..6).map(|i| (w[1][i] - w[0][i]).abs()).fold(0.0, f64::max);
            let n = (jump / self.kinematics.trial.transit_check_step).ceil().max(1.0) as usize;
            for k in 1..=n {
                let u = k as f64 / n as f64;
                let q = std::array::from_fn(|i| w[0][i] + (w[1][i] - w[0][i]) * u);
                if let Some(hit) = self.robot_contact(ix, data, &q, closure, arm_only) {
                    return Some(hit);
                }
            }
        }
        None
    }

    /// The hover pose above the pre-grasp `pre` (same orientation): the gripper's lowest point
    /// (its fingertips or its base's rim) [`TrialConfig::hover_clearance`] above the tallest
    /// object.
    fn hover_pose(&self, ix: &ModelIndex, pre: &DMat4) -> DMat4 {
        let x = pre.x_axis.truncate();
        let tips_below = (-x.z).max(0.0) * g::TIP_X;
        let rim_below = g::BASE_RADIUS * (1.0 - x.z * x.z).max(0.0).sqrt();
        let z = ix.tallest_top + self.kinematics.trial.hover_clearance + tips_below.max(rim_below);
        let mut hover = *pre;
        hover.w_axis.z = hover.w_axis.z.max(z);
        hover
    }

    /// Plans the arm motion (see the module docs) for the gripper poses `pre`, `grasp` and
    /// `lift` (world from gripper) with the gripper at `closure`; also returns the arm
    /// configuration at the grasp, rad.
    pub(crate) fn plan_arm(
        &self,
        ix: &ModelIndex,
        pre: &DMat4,
        grasp: &DMat4,
        lift: &DMat4,
        closure: f64,
    ) -> Result<(ArmPlan, [f64; 6]), NoPlan> {
        let data = &mut self.model.make_data();
        let k = &self.kinematics;
        let hover = self.hover_pose(ix, pre);
        let mut blocked: Option<String> = None;
        for q_grasp in ur3e::solutions_near(&k.base_from_flange(grasp), &ur3e::HOME) {
            // Walk back from the grasp to the pre-grasp, so the approach ends exactly at q_grasp.
            let Some(mut approach) = k.ik_path(grasp, pre, q_grasp) else { continue };
            let Some(lift_path) = k.ik_path(grasp, lift, q_grasp) else { continue };
            approach.reverse();
            let q_pre = approach[0];
            // The arm links (the gripper is the grasp stage's to check) along the approach.
            let arm_hit = self
                .robot_contact(ix, data, &q_pre, closure, true)
                .or_else(|| self.path_contact(ix, data, &approach, closure, true));
            if let Some(hit) = arm_hit {
                blocked.get_or_insert(hit);
                continue;
            }
            let direct = vec![ur3e::HOME, q_pre];
            let mut routes = vec![(direct, false)];
            if hover.w_axis.z > pre.w_axis.z + k.trial.path_step
                && let Some(mut descent) = k.ik_path(pre, &hover, q_pre)
            {
                descent.reverse();
                let mut via = vec![ur3e::HOME];
                via.extend(descent);
                routes.push((via, true));
            }
            for (transit, hover) in routes {
                match self.path_contact(ix, data, &transit, closure, false) {
                    None => return Ok((ArmPlan { transit, hover, approach, lift: lift_path }, q_grasp)),
                    Some(hit) => {
                        blocked.get_or_insert(hit);
                    }
                }
            }
        }
        Err(blocked.map_or(NoPlan::Unreachable, NoPlan::TransitBlocked))
    }
}

/// Linear interpolation along a joint path whose points lie at the increasing arc values `arc`,
/// at arc value `x`.
pub(crate) fn interp_arc(path: &[[f64; 6]], arc: &[f64], x: f64) -> [f64; 6] {
    if path.len() == 1 {
        return path[0];
    }
    let k = arc.partition_point(|&a| a <= x).clamp(1, path.len() - 1) - 1;
    let span = arc[k + 1] - arc[k];
    let w = if span > 0.0 { ((x - arc[k]) / span).clamp(0.0, 1.0) } else { 1.0 };
    std::array::from_fn(|i| path[k][i] * (1.0 - w) + path[k + 1][i] * w)
}

/// Linear interpolation along a joint path at parameter `u` ∈ [0, 1].
pub(crate) fn interp_path(path: &[[f64; 6]], u: f64) -> [f64; 6] {
    let x = u.clamp(0.0, 1.0) * (path.len() - 1) as f64;
    let k = (x.floor() as usize).min(path.len().saturating_sub(2));
    let w = x - k as f64;
    if path.len() == 1 {
        return path[0];
    }
    std::array::from_fn(|i| path[k][i] * (1.0 - w) + path[k + 1][i] * w)
}

/// The pre-grasp, grasp and lift poses of the gripper (world from gripper) of a trial of `grasp`.
pub(crate) fn trial_poses(grasp: &Grasp, trial: &TrialConfig) -> (DMat4, DMat4, DMat4) {
    let (rotation, translation) = grasp.frame_f64();
    let wfg = g::world_from_gripper(&rotation, translation, grasp.depth as f64);
    let mut pre = wfg;
    pre.w_axis = (wfg.w_axis.truncate() - trial.approach_distance * rotation.x_axis).extend(1.0);
    let mut lift = wfg;
    lift.w_axis = (wfg.w_axis.truncate() + trial.lift_height * DVec3::Z).extend(1.0);
    (pre, wfg, lift)
}
