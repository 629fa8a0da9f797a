//! Executing grasps in MuJoCo: planning (IK, a collision-checked transit, approach and lift
//! paths), the trial sequence, the outcome and its measured quantities, and parallel trials.
//!
//! # Sequence
//! Arm mode: home → pre-grasp (a transit planned in joint space and checked for collisions of
//! the arm and the gripper, see below) → approach (Cartesian straight line of
//! [`APPROACH_DISTANCE`] along the approach axis in [`APPROACH_TIME`]) → settle
//! ([`PRE_CLOSE_SETTLE`]) → close (the gripper opened to the grasp width + [`PRESHAPE_MARGIN`]
//! beforehand, closing at the 2F-85's maximum speed until the pads stop on the object) → lift
//! ([`LIFT_HEIGHT`] straight up in [`LIFT_TIME`]) → hold ([`HOLD_TIME`]). Floating mode: the same
//! from the pre-grasp on, the gripper carried by a mocap body.
//!
//! # Transit planning
//! Among the IK solutions of the grasp pose (nearest home first) whose approach and lift paths
//! are continuous, the planner takes the first whose arm links keep [`TRANSIT_CLEARANCE`] from
//! the desk and objects along the approach (the gripper on the approach is the grasp stage's to
//! check, against its cloud) and whose transit keeps that clearance between the whole robot
//! (arm and gripper, opened to the preshape) and the desk and objects, at every check (joint
//! steps of at most [`TRANSIT_CHECK_STEP`]). Two transits are tried per solution: the straight joint-space move
//! from home, and one through a hover pose above the pre-grasp (the gripper's lowest point
//! [`HOVER_CLEARANCE`] above the tallest object), from which the gripper descends straight down.
//!
//! # Outcomes
//! - `unreachable`: no IK solution within the joint limits for the grasp, or along its approach
//!   or lift path (arm mode only).
//! - `transit_collision`: no collision-free transit to the pre-grasp (and approach of the arm
//!   links) exists (arm mode), the robot touched something on the way there, or (floating mode)
//!   the gripper at the pre-grasp pose already intersects the desk or an object.
//! - `collision`: on the approach or while settling, the robot presses the desk or any object
//!   with more than [`COLLISION_FORCE`], or some object has moved by more than [`PUSH_DISTANCE`].
//! - `empty`: after closing, the two pads do not both touch the target.
//! - `slipped`: the target was held after closing but is not held (both pads touching, raised
//!   by at least half the lift) at the end of the hold.
//! - `success`: otherwise.
//!
//! Independently of the outcome, a trial in which any object moves faster than
//! [`UNSTABLE_SPEED`] is flagged `unstable`: no real grasp does that, so it is a failure of the
//! simulation, and the benchmark counts it.
//!
//! Each trial resets its `MjData` completely, so a trial's result does not depend on which
//! thread ran it or what ran before: trials are deterministic.
use crate::error::{Result, TwinError};
use crate::grasp::Grasp;
use crate::gripper as g;
pub use crate::gripper::{APPROACH_DISTANCE, PRESHAPE_MARGIN};
use crate::model::{self, ArmPlacement, Mode, ModelOptions, names};
use crate::ur3e;
use glam::{DMat3, DMat4, DQuat, DVec3};
use mujoco_rs::prelude::*;
use rayon::prelude::*;
use scenes::ResolvedScene;
use serde::{Deserialize, Serialize};

/// Lift height after closing, m.
pub const LIFT_HEIGHT: f64 = 0.10;
/// Hold time after the lift, s.
pub const HOLD_TIME: f64 = 2.0;
/// Contact normal force between the robot and the desk or an object before closing that counts
/// as a collision, N.
pub const COLLISION_FORCE: f64 = 5.0;
/// Displacement of any object before closing that counts as a collision, m.
pub const PUSH_DISTANCE: f64 = 0.005;
/// Approach duration, s: 0.1 m on the quintic profile peaks at 0.125 m/s, slow enough that the
/// position-controlled arm tracks its path within about a millimetre.
pub const APPROACH_TIME: f64 = 1.5;
/// Time the gripper rests at the grasp pose before closing, s (the arm settles on its path's end).
pub const PRE_CLOSE_SETTLE: f64 = 0.2;
/// Lift duration, s (0.1 m, peak 0.19 m/s).
pub const LIFT_TIME: f64 = 1.0;
/// Any object faster than this (m/s) means the solver threw it: the trial is `unstable`.
pub const UNSTABLE_SPEED: f64 = 2.0;
/// Clearance the transit keeps between the robot and the desk or objects, m (checked on the
/// planning model, whose robot geoms have this contact margin).
pub const TRANSIT_CLEARANCE: f64 = 0.005;
/// Largest joint change between two collision checks along a transit, rad.
pub const TRANSIT_CHECK_STEP: f64 = 0.02;
/// Height of the gripper's lowest point above the tallest object at the hover pose, m.
pub const HOVER_CLEARANCE: f64 = 0.05;
/// Cartesian path resolution for the IK along approach, descent and lift, m.
const PATH_STEP: f64 = 0.005;
/// Largest joint change allowed between path points before the path counts as broken (a
/// branch flip), rad.
const MAX_PATH_JUMP: f64 = 0.3;
/// Settling time after the pads stop on the object, s.
const SETTLE_TIME: f64 = 0.1;
/// Shortest transit time from home to the pre-grasp, s.
const MIN_TRANSIT: f64 = 0.4;

/// The result class of one trial.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// Lifted and held.
    Success,
    /// No IK solution within limits (arm mode).
    Unreachable,
    /// No collision-free way to the pre-grasp, or the robot hit something on the way there.
    TransitCollision,
    /// The robot pushed the desk or an object on the approach, before closing.
    Collision,
    /// Nothing (of the target) between the fingers after closing.
    Empty,
    /// Held after closing, dropped during the lift or hold.
    Slipped,
}

/// One trial's outcome and measurements (world frame, SI units).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialResult {
    /// Index of the grasp in its file.
    pub grasp_index: usize,
    /// Target object id.
    pub object_id: u16,
    /// The outcome.
    pub outcome: Outcome,
    /// Rise of the target's centre of mass at the end of the trial, m.
    pub lift_height: f64,
    /// Largest displacement of any object before closing, m.
    pub displacement_before_close: f64,
    /// Largest robot–desk/object contact normal force before closing, N.
    pub collision_force: f64,
    /// What the robot touched first with more than [`COLLISION_FORCE`] (`desk` or `object_<id>`).
    pub collided_with: Option<String>,
    /// Sum of the pads' normal forces on the target after closing, N.
    pub grip_force: f64,
    /// Sum of the pads' normal forces on the target at the end of the hold, N.
    pub final_grip_force: f64,
    /// Opening between the pads after closing, m.
    pub closed_width: f64,
    /// The arm configuration chosen for the grasp, rad (arm mode).
    pub grasp_configuration: Option<[f64; 6]>,
    /// Whether the transit went through the hover pose (arm mode).
    #[serde(default)]
    pub hover_transit: bool,
    /// Largest linear speed of any object during the trial, m/s.
    #[serde(default)]
    pub max_object_speed: f64,
    /// Some object moved faster than [`UNSTABLE_SPEED`]: the simulation, not the grasp, failed.
    #[serde(default)]
    pub unstable: bool,
    /// Simulated time, s.
    pub sim_time: f64,
    /// Simulation steps taken.
    pub steps: usize,
}

/// The recorded state of one trial, enough to replay it step for step in MuJoCo (the Python
/// bindings included) on the model `glassgrasp twin export` writes for the same scene and mode:
/// reset, set `qpos`, `qvel`, `ctrl` (and the mocap pose in floating mode) from frame 0, call
/// `mj_forward`, then for every later frame set its `ctrl` (and mocap pose) and call `mj_step`
/// `every` times. With `every` = 1 the replay reproduces every frame bit for bit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Trajectory {
    /// Index of the grasp.
    pub grasp_index: usize,
    /// Simulation steps between frames.
    pub every: usize,
    /// Time between frames, s.
    pub dt: f64,
    /// Length of each `qpos`.
    pub nq: usize,
    /// Frame 0 is the state before the first step; frame k > 0 the state after step k·`every`,
    /// with the controls applied during its last step.
    pub frames: Vec<Frame>,
}

/// One recorded state (see [`Trajectory`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Frame {
    /// Simulation time, s.
    pub time: f64,
    /// Generalised positions (MuJoCo `qpos`).
    pub qpos: Vec<f64>,
    /// Generalised velocities (MuJoCo `qvel`).
    pub qvel: Vec<f64>,
    /// Actuator controls (MuJoCo `ctrl`; arm: joint target − home, rad; gripper: closing travel, m).
    pub ctrl: Vec<f64>,
    /// Mocap body position and quaternion (w x y z) in floating mode; empty in arm mode.
    pub mocap: Vec<f64>,
}

impl Frame {
    fn of(data: &MjData<&MjModel>, floating: bool) -> Frame {
        let mocap = if floating {
            let (p, q) = (data.mocap_pos()[0], data.mocap_quat()[0]);
            vec![p[0], p[1], p[2], q[0], q[1], q[2], q[3]]
        } else {
            Vec::new()
        };
        Frame { time: data.time(), qpos: data.qpos().to_vec(), qvel: data.qvel().to_vec(), ctrl: data.ctrl().to_vec(), mocap }
    }
}

/// Who owns a geom.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Owner {
    Desk,
    Robot,
    Pad(usize),
    Object(usize),
    Other,
}

/// The twin of one scene: the compiled MuJoCo model and its index tables. `Sync`: one model is
/// shared by all threads, each with its own `MjData`.
pub struct Twin {
    model: MjModel,
    /// The same model with a [`TRANSIT_CLEARANCE`] contact margin on the robot: for planning only.
    plan_model: MjModel,
    mode: Mode,
    world_from_base: DMat4,
    base_from_world: DMat4,
    object_ids: Vec<u16>,
    object_body: Vec<usize>,
    object_qpos: Vec<usize>,
    object_dof: Vec<usize>,
    /// Height of the tallest object's top, world z, m.
    tallest_top: f64,
    arm_qpos: [usize; 6],
    arm_ctrl: [usize; 6],
    finger_qpos: [usize; 2],
    grip_ctrl: usize,
    mocap: usize,
    gripper_qpos: usize,
    owner: Vec<Owner>,
    arm_geom: Vec<bool>,
    xml: String,
}

fn smooth(s: f64) -> f64 {
    let s = s.clamp(0.0, 1.0);
    s * s * s * (10.0 + s * (-15.0 + 6.0 * s))
}

fn pose_of(t: &DMat4) -> (DVec3, DQuat) {
    (t.w_axis.truncate(), DQuat::from_mat3(&DMat3::from_mat4(*t)).normalize())
}

/// A planned arm motion for one grasp: joint paths (rad) from home to the pre-grasp, along the
/// approach and along the lift.
struct ArmPlan {
    transit: Vec<[f64; 6]>,
    hover: bool,
    approach: Vec<[f64; 6]>,
    lift: Vec<[f64; 6]>,
}

/// Why no arm plan exists.
enum NoPlan {
    /// No IK solution with continuous approach and lift paths.
    Unreachable,
    /// Solutions exist, but every transit collides (with what, first found).
    TransitBlocked(String),
}

impl Twin {
    /// Builds and compiles the model of `scene` with `opts`.
    pub fn new(scene: &ResolvedScene, opts: &ModelOptions) -> Result<Twin> {
        let xml = model::mjcf(scene, opts)?;
        let m = MjModel::from_xml_string(&xml).map_err(|e| TwinError::Model(e.to_string()))?;
        let plan_xml = model::mjcf(scene, &ModelOptions { robot_margin: TRANSIT_CLEARANCE, ..*opts })?;
        let plan_model = MjModel::from_xml_string(&plan_xml).map_err(|e| TwinError::Model(e.to_string()))?;
        let body =
            |n: &str| m.name_to_id(MjtObjBase::mjOBJ_BODY, n).ok_or_else(|| TwinError::Model(format!("body `{n}` missing")));
        let joint =
            |n: &str| m.name_to_id(MjtObjBase::mjOBJ_JOINT, n).ok_or_else(|| TwinError::Model(format!("joint `{n}` missing")));
        let actuator = |n: &str| {
            m.name_to_id(MjtObjBase::mjOBJ_ACTUATOR, n).ok_or_else(|| TwinError::Model(format!("actuator `{n}` missing")))
        };
        let mut object_body = Vec::new();
        let mut object_qpos = Vec::new();
        let mut object_dof = Vec::new();
        let mut tallest_top = 0.0f64;
        for o in &scene.objects {
            let name = names::object_body(o.id);
            object_body.push(body(&name)?);
            object_qpos.push(m.jnt_qposadr()[joint(&name)?] as usize);
            object_dof.push(m.jnt_dofadr()[joint(&name)?] as usize);
            let mesh = o.world_mesh();
            tallest_top = mesh.positions.iter().map(|p| p.z as f64).fold(tallest_top, f64::max);
        }
        let mut arm_qpos = [0; 6];
        let mut arm_ctrl = [0; 6];
        if opts.mode == Mode::Arm {
            for i in 0..6 {
                arm_qpos[i] = m.jnt_qposadr()[joint(names::ARM_JOINTS[i])?] as usize;
                arm_ctrl[i] = actuator(names::ARM_JOINTS[i])?;
            }
        }
        let finger_qpos =
            [m.jnt_qposadr()[joint(names::FINGERS[0])?] as usize, m.jnt_qposadr()[joint(names::FINGERS[1])?] as usize];
        let grip_ctrl = actuator(names::GRIPPER_ACTUATOR)?;
        let gripper_body = body(names::GRIPPER_BODY)?;
        let (mocap, gripper_qpos) = if opts.mode == Mode::Floating {
            let target = body(names::GRIPPER_TARGET)?;
            (m.body_mocapid()[target].max(0) as usize, m.jnt_qposadr()[joint(names::GRIPPER_BODY)?] as usize)
        } else {
            (0, 0)
        };
        let robot_root = match opts.mode {
            Mode::Arm => body(names::ARM_BASE)?,
            Mode::Floating => gripper_body,
        };
        let desk =
            m.name_to_id(MjtObjBase::mjOBJ_GEOM, names::DESK).ok_or_else(|| TwinError::Model("desk geom missing".into()))?;
        let pads = [
            m.name_to_id(MjtObjBase::mjOBJ_GEOM, names::PADS[0]).ok_or_else(|| TwinError::Model("left pad missing".into()))?,
            m.name_to_id(MjtObjBase::mjOBJ_GEOM, names::PADS[1]).ok_or_else(|| TwinError::Model("right pad missing".into()))?,
        ];
        let ngeom = m.ffi().ngeom as usize;
        // Bodies of the gripper: the gripper body and its descendants.
        let nbody = m.ffi().nbody as usize;
        let mut in_gripper = vec![false; nbody];
        for b in 0..nbody {
            let mut a = b;
            while a != 0 {
                if a == gripper_body {
                    in_gripper[b] = true;
                    break;
                }
                a = m.body_parentid()[a] as usize;
            }
        }
        let mut owner = vec![Owner::Other; ngeom];
        let mut arm_geom = vec![false; ngeom];
        for gi in 0..ngeom {
            let b = m.geom_bodyid()[gi] as usize;
            let root = m.body_rootid()[b] as usize;
            owner[gi] = if gi == desk {
                Owner::Desk
            } else if gi == pads[0] {
                Owner::Pad(0)
            } else if gi == pads[1] {
                Owner::Pad(1)
            } else if root == robot_root {
                arm_geom[gi] = !in_gripper[b];
                Owner::Robot
            } else if let Some(k) = object_body.iter().position(|&ob| ob == b) {
                Owner::Object(k)
            } else {
                Owner::Other
            };
        }
        let world_from_base = opts.placement.world_from_base();
        if plan_model.ffi().ngeom != m.ffi().ngeom || plan_model.ffi().nq != m.ffi().nq {
            return Err(TwinError::Model("the planning model differs from the simulated one in its geoms or joints".into()));
        }
        Ok(Twin {
            model: m,
            plan_model,
            mode: opts.mode,
            world_from_base,
            base_from_world: world_from_base.inverse(),
            object_ids: scene.objects.iter().map(|o| o.id).collect(),
            object_body,
            object_qpos,
            object_dof,
            tallest_top,
            arm_qpos,
            arm_ctrl,
            finger_qpos,
            grip_ctrl,
            mocap,
            gripper_qpos,
            owner,
            arm_geom,
            xml,
        })
    }

    /// The compiled MuJoCo model.
    pub fn model(&self) -> &MjModel {
        &self.model
    }
    /// The MJCF text the model was compiled from.
    pub fn xml(&self) -> &str {
        &self.xml
    }
    /// The robot mode.
    pub fn mode(&self) -> Mode {
        self.mode
    }
    /// A fresh `MjData` for this model (one per thread).
    pub fn make_data(&self) -> MjData<&MjModel> {
        self.model.make_data()
    }

    /// Index of a scene object id in the scene's object list.
    fn object_index(&self, id: i64) -> Option<usize> {
        self.object_ids.iter().position(|&o| o as i64 == id)
    }

    /// Checks that every grasp targets an object of the scene.
    pub fn check_grasps(&self, grasps: &[Grasp]) -> Result<()> {
        for (i, gr) in grasps.iter().enumerate() {
            if self.object_index(gr.object_id).is_none() {
                return Err(TwinError::UnknownObject { index: i, object_id: gr.object_id, known: self.object_ids.clone() });
            }
        }
        Ok(())
    }

    /// `base_from_flange` for a gripper pose in the world.
    fn kinematics(&self) -> ArmKinematics {
        ArmKinematics { base_from_world: self.base_from_world }
    }

    /// What the robot touches (`desk` or `object_<id>`) closer than [`TRANSIT_CLEARANCE`] at
    /// arm configuration `q` with the fingers at `closure` (m of closing travel): the arm links
    /// only (`arm_only`), or the arm and the gripper. `data` belongs to the planning model.
    fn robot_contact(&self, data: &mut MjData<&MjModel>, q: &[f64; 6], closure: f64, arm_only: bool) -> Option<String> {
        data.reset();
        for i in 0..6 {
            data.qpos_mut()[self.arm_qpos[i]] = q[i];
        }
        for k in 0..2 {
            data.qpos_mut()[self.finger_qpos[k]] = 0.5 * closure;
        }
        data.forward();
        self.first_robot_contact(data, arm_only, TRANSIT_CLEARANCE)
    }

    /// What (`desk` or `object_<id>`) the first of `data`'s contacts closer than `distance` (m)
    /// joins to the robot: the arm links only (`arm_only`), or the arm and the gripper.
    fn first_robot_contact(&self, data: &MjData<&MjModel>, arm_only: bool, distance: f64) -> Option<String> {
        data.contact().iter().find_map(|c| {
            let (a, b) = (c.geom[0] as usize, c.geom[1] as usize);
            let robot =
                |gi: usize| if arm_only { self.arm_geom[gi] } else { matches!(self.owner[gi], Owner::Robot | Owner::Pad(_)) };
            let other = if robot(a) {
                b
            } else if robot(b) {
                a
            } else {
                return None;
            };
            (c.dist < distance).then(|| self.owner_name(other)).flatten()
        })
    }

    /// `desk` or `object_<id>` for a geom of the desk or an object.
    fn owner_name(&self, geom: usize) -> Option<String> {
        match self.owner[geom] {
            Owner::Desk => Some(names::DESK.to_string()),
            Owner::Object(k) => Some(names::object_body(self.object_ids[k])),
            _ => None,
        }
    }

    /// The first contact along a joint path (checked at joint steps of at most
    /// [`TRANSIT_CHECK_STEP`]) with the gripper at `closure`, of the arm links only
    /// (`arm_only`) or of the whole robot.
    fn path_contact(&self, data: &mut MjData<&MjModel>, path: &[[f64; 6]], closure: f64, arm_only: bool) -> Option<String> {
        for w in path.windows(2) {
            let jump = (0..6).map(|i| (w[1][i] - w[0][i]).abs()).fold(0.0, f64::max);
            let n = (jump / TRANSIT_CHECK_STEP).ceil().max(1.0) as usize;
            for k in 1..=n {
                let u = k as f64 / n as f64;
                let q = std::array::from_fn(|i| w[0][i] + (w[1][i] - w[0][i]) * u);
                if let Some(hit) = self.robot_contact(data, &q, closure, arm_only) {
                    return Some(hit);
                }
            }
        }
        None
    }

    /// The hover pose above the pre-grasp `pre` (same orientation): the gripper's lowest point
    /// (its fingertips or its base's rim) [`HOVER_CLEARANCE`] above the tallest object.
    fn hover_pose(&self, pre: &DMat4) -> DMat4 {
        let x = pre.x_axis.truncate();
        let tips_below = (-x.z).max(0.0) * g::TIP_X;
        let rim_below = g::BASE_RADIUS * (1.0 - x.z * x.z).max(0.0).sqrt();
        let z = self.tallest_top + HOVER_CLEARANCE + tips_below.max(rim_below);
        let mut hover = *pre;
        hover.w_axis.z = hover.w_axis.z.max(z);
        hover
    }

    /// Plans the arm motion (see the module docs' transit planning) on `data` of the planning
    /// model; the gripper is at `closure`.
    fn plan_arm(
        &self,
        data: &mut MjData<&MjModel>,
        pre: &DMat4,
        grasp: &DMat4,
        lift: &DMat4,
        closure: f64,
    ) -> std::result::Result<(ArmPlan, [f64; 6]), NoPlan> {
        let k = self.kinematics();
        let hover = self.hover_pose(pre);
        let mut blocked: Option<String> = None;
        for q_grasp in ur3e::solutions_near(&k.base_from_flange(grasp), &ur3e::HOME) {
            // Walk back from the grasp to the pre-grasp, so the approach ends exactly at q_grasp.
            let Some(mut approach) = k.ik_path(grasp, pre, q_grasp) else { continue };
            let Some(lift_path) = k.ik_path(grasp, lift, q_grasp) else { continue };
            approach.reverse();
            let q_pre = approach[0];
            // The arm links (the gripper is the grasp stage's to check) along the approach.
            let arm_hit =
                self.robot_contact(data, &q_pre, closure, true).or_else(|| self.path_contact(data, &approach, closure, true));
            if let Some(hit) = arm_hit {
                blocked.get_or_insert(hit);
                continue;
            }
            let direct = vec![ur3e::HOME, q_pre];
            let mut routes = vec![(direct, false)];
            if hover.w_axis.z > pre.w_axis.z + PATH_STEP
                && let Some(mut descent) = k.ik_path(pre, &hover, q_pre)
            {
                descent.reverse();
                let mut via = vec![ur3e::HOME];
                via.extend(descent);
                routes.push((via, true));
            }
            for (transit, hover) in routes {
                match self.path_contact(data, &transit, closure, false) {
                    None => return Ok((ArmPlan { transit, hover, approach, lift: lift_path }, q_grasp)),
                    Some(hit) => {
                        blocked.get_or_insert(hit);
                    }
                }
            }
        }
        Err(blocked.map_or(NoPlan::Unreachable, NoPlan::TransitBlocked))
    }

    /// Runs one grasp; `trajectory_every` > 0 records the state every that many steps.
    pub fn run_trial(
        &self,
        data: &mut MjData<&MjModel>,
        grasp: &Grasp,
        index: usize,
        trajectory_every: usize,
    ) -> Result<(TrialResult, Option<Trajectory>)> {
        let target = self.object_index(grasp.object_id).ok_or_else(|| TwinError::UnknownObject {
            index,
            object_id: grasp.object_id,
            known: self.object_ids.clone(),
        })?;
        let (pre, wfg, lift) = trial_poses(grasp);
        let open_closure = g::closure_for_width(g::preshape_opening(grasp.width).unwrap_or(g::STROKE));
        let mut result = TrialResult {
            grasp_index: index,
            object_id: self.object_ids[target],
            outcome: Outcome::Unreachable,
            lift_height: 0.0,
            displacement_before_close: 0.0,
            collision_force: 0.0,
            collided_with: None,
            grip_force: 0.0,
            final_grip_force: 0.0,
            closed_width: g::STROKE - open_closure,
            grasp_configuration: None,
            hover_transit: false,
            max_object_speed: 0.0,
            unstable: false,
            sim_time: 0.0,
            steps: 0,
        };
        let plan = match self.mode {
            Mode::Arm => match self.plan_arm(&mut self.plan_model.make_data(), &pre, &wfg, &lift, open_closure) {
                Ok((p, q)) => {
                    result.grasp_configuration = Some(q);
                    result.hover_transit = p.hover;
                    Some(p)
                }
                Err(NoPlan::Unreachable) => return Ok((result, None)),
                Err(NoPlan::TransitBlocked(hit)) => {
                    result.outcome = Outcome::TransitCollision;
                    result.collided_with = Some(hit);
                    return Ok((result, None));
                }
            },
            Mode::Floating => None,
        };

        // Initial state: objects at rest where the scene puts them, robot at its start.
        data.reset();
        let (pre_p, pre_q) = pose_of(&pre);
        match &plan {
            Some(_) => {
                for i in 0..6 {
                    data.qpos_mut()[self.arm_qpos[i]] = ur3e::HOME[i];
                    data.ctrl_mut()[self.arm_ctrl[i]] = 0.0;
                }
            }
            None => {
                // The free gripper starts where its mocap target is.
                self.set_mocap(data, pre_p, pre_q);
                let a = self.gripper_qpos;
                data.qpos_mut()[a..a + 3].copy_from_slice(&pre_p.to_array());
                data.qpos_mut()[a + 3..a + 7].copy_from_slice(&[pre_q.w, pre_q.x, pre_q.y, pre_q.z]);
            }
        }
        for k in 0..2 {
            data.qpos_mut()[self.finger_qpos[k]] = 0.5 * open_closure;
        }
        data.ctrl_mut()[self.grip_ctrl] = open_closure;
        data.forward();
        if plan.is_none() {
            // Floating: a gripper spawned inside an object or the desk is never simulated.
            if let Some(hit) = self.first_robot_contact(data, false, 0.0) {
                result.outcome = Outcome::TransitCollision;
                result.collided_with = Some(hit);
                return Ok((result, None));
            }
        }
        let start: Vec<DVec3> = self.object_body.iter().map(|&b| DVec3::from_array(data.xpos()[b])).collect();
        let target_z0 = data.xipos()[self.object_body[target]][2];
        let dt = self.model.opt().timestep;
        let floating = plan.is_none();
        // The transit, timed by the joints' speed limits along its whole path.
        let (transit_arc, transit) = match &plan {
            Some(p) => {
                let mut arc = vec![0.0];
                for w in p.transit.windows(2) {
                    arc.push(arc[arc.len() - 1] + ur3e::travel_time(&w[0], &w[1]));
                }
                let total = arc[arc.len() - 1];
                (arc, (2.0 * total).max(MIN_TRANSIT))
            }
            None => (Vec::new(), 0.0),
        };
        let mut traj = (trajectory_every > 0).then(|| Trajectory {
            grasp_index: index,
            every: trajectory_every,
            dt: dt * trajectory_every as f64,
            nq: self.model.ffi().nq as usize,
            frames: vec![Frame::of(data, floating)],
        });
        let mut steps = 0usize;
        let mut max_speed = 0.0f64;
        let mut step = |data: &mut MjData<&MjModel>, traj: &mut Option<Trajectory>| {
            data.step();
            steps += 1;
            for &d in &self.object_dof {
                let v = &data.qvel()[d..d + 3];
                max_speed = max_speed.max((v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt());
            }
            if let Some(t) = traj.as_mut()
                && steps.is_multiple_of(trajectory_every)
            {
                t.frames.push(Frame::of(data, floating));
            }
        };
        let set_arm = |data: &mut MjData<&MjModel>, q: &[f64; 6]| {
            for i in 0..6 {
                data.ctrl_mut()[self.arm_ctrl[i]] = q[i] - ur3e::HOME[i];
            }
        };

        // Phase 1 + 2: transit, approach and settling, watching for collisions.
        let approach_end = transit + APPROACH_TIME;
        let nsteps = ((approach_end + PRE_CLOSE_SETTLE) / dt).round() as usize;
        for s in 1..=nsteps {
            let t = s as f64 * dt;
            match &plan {
                Some(p) => {
                    let q = if t <= transit {
                        let total = transit_arc[transit_arc.len() - 1];
                        interp_arc(&p.transit, &transit_arc, total * smooth(t / transit))
                    } else {
                        interp_path(&p.approach, smooth((t - transit) / APPROACH_TIME))
                    };
                    set_arm(data, &q);
                }
                None => {
                    let u = smooth(t / APPROACH_TIME);
                    let p = pre_p + (wfg.w_axis.truncate() - pre_p) * u;
                    self.set_mocap(data, p, pre_q);
                }
            }
            step(data, &mut traj);
            if self.check_collision(data, &start, &mut result) {
                result.outcome = if t <= transit { Outcome::TransitCollision } else { Outcome::Collision };
                return Ok((self.finish(data, result, steps, max_speed), traj));
            }
        }

        // Phase 3: close at the gripper's speed until the pads stop on the target.
        let mut setpoint = open_closure;
        let mut still = 0.0;
        let max_close = (g::STROKE - open_closure) / g::CLOSING_SPEED + 0.3;
        let mut t_close = 0.0;
        let mut prev_closure = data.qpos()[self.finger_qpos[0]] + data.qpos()[self.finger_qpos[1]];
        while t_close < max_close {
            setpoint = (setpoint + g::CLOSING_SPEED * dt).min(g::STROKE);
            data.ctrl_mut()[self.grip_ctrl] = setpoint;
            step(data, &mut traj);
            t_close += dt;
            let closure = data.qpos()[self.finger_qpos[0]] + data.qpos()[self.finger_qpos[1]];
            let (l, r) = self.pad_forces(data, target);
            if l > 0.0 && r > 0.0 && (closure - prev_closure).abs() < 1e-3 * dt {
                still += dt;
                if still >= SETTLE_TIME {
                    break;
                }
            } else {
                still = 0.0;
            }
            prev_closure = closure;
        }
        let closure = data.qpos()[self.finger_qpos[0]] + data.qpos()[self.finger_qpos[1]];
        result.closed_width = (g::STROKE - closure).max(0.0);
        let (l, r) = self.pad_forces(data, target);
        result.grip_force = l + r;
        if l <= 0.0 || r <= 0.0 {
            result.outcome = Outcome::Empty;
            result.lift_height = data.xipos()[self.object_body[target]][2] - target_z0;
            return Ok((self.finish(data, result, steps, max_speed), traj));
        }
        data.ctrl_mut()[self.grip_ctrl] = g::STROKE;

        // Phase 4 + 5: lift and hold.
        let grasp_p = wfg.w_axis.truncate();
        let n_lift = (LIFT_TIME / dt).round() as usize;
        let n_hold = (HOLD_TIME / dt).round() as usize;
        let mut lost = 0.0;
        for s in 1..=(n_lift + n_hold) {
            let u = smooth((s as f64 * dt) / LIFT_TIME);
            match &plan {
                Some(p) => set_arm(data, &interp_path(&p.lift, u)),
                None => self.set_mocap(data, grasp_p + LIFT_HEIGHT * u * DVec3::Z, pre_q),
            }
            step(data, &mut traj);
            // Stop early once the target has clearly left the pads for 0.1 s.
            let (l, r) = self.pad_forces(data, target);
            if l <= 0.0 || r <= 0.0 {
                lost += dt;
                if lost > 0.1 {
                    break;
                }
            } else {
                lost = 0.0;
            }
        }
        let (l, r) = self.pad_forces(data, target);
        result.final_grip_force = l + r;
        result.lift_height = data.xipos()[self.object_body[target]][2] - target_z0;
        result.outcome =
            if l > 0.0 && r > 0.0 && result.lift_height > 0.5 * LIFT_HEIGHT { Outcome::Success } else { Outcome::Slipped };
        Ok((self.finish(data, result, steps, max_speed), traj))
    }

    /// Fills in the time, step count and stability of a finished trial.
    fn finish(&self, data: &MjData<&MjModel>, mut result: TrialResult, steps: usize, max_speed: f64) -> TrialResult {
        result.sim_time = data.time();
        result.steps = steps;
        result.max_object_speed = max_speed;
        result.unstable = max_speed > UNSTABLE_SPEED;
        result
    }

    fn set_mocap(&self, data: &mut MjData<&MjModel>, p: DVec3, q: DQuat) {
        data.mocap_pos_mut()[self.mocap] = p.to_array();
        data.mocap_quat_mut()[self.mocap] = [q.w, q.x, q.y, q.z];
    }

    /// Normal forces of the left and right pad on object `target`, N.
    fn pad_forces(&self, data: &MjData<&MjModel>, target: usize) -> (f64, f64) {
        let mut f = [0.0; 2];
        for (i, c) in data.contact().iter().enumerate() {
            let (a, b) = (self.owner[c.geom[0] as usize], self.owner[c.geom[1] as usize]);
            let pad = match (a, b) {
                (Owner::Pad(k), Owner::Object(o)) | (Owner::Object(o), Owner::Pad(k)) if o == target => k,
                _ => continue,
            };
            if c.efc_address >= 0 {
                f[pad] += data.contact_force(i)[0].max(0.0);
            }
        }
        (f[0], f[1])
    }

    /// Updates the pre-closing collision measurements; true when they amount to a collision.
    fn check_collision(&self, data: &MjData<&MjModel>, start: &[DVec3], result: &mut TrialResult) -> bool {
        for (i, c) in data.contact().iter().enumerate() {
            let (a, b) = (self.owner[c.geom[0] as usize], self.owner[c.geom[1] as usize]);
            let other = match (a, b) {
                (Owner::Robot | Owner::Pad(_), o @ (Owner::Desk | Owner::Object(_)))
                | (o @ (Owner::Desk | Owner::Object(_)), Owner::Robot | Owner::Pad(_)) => o,
                _ => continue,
            };
            if c.efc_address < 0 {
                continue;
            }
            let fn_ = data.contact_force(i)[0].abs();
            if fn_ > result.collision_force {
                result.collision_force = fn_;
            }
            if fn_ > COLLISION_FORCE && result.collided_with.is_none() {
                result.collided_with = Some(match other {
                    Owner::Object(k) => names::object_body(self.object_ids[k]),
                    _ => names::DESK.to_string(),
                });
            }
        }
        for (k, &b) in self.object_body.iter().enumerate() {
            let d = (DVec3::from_array(data.xpos()[b]) - start[k]).length();
            if d > result.displacement_before_close {
                result.displacement_before_close = d;
            }
            if d > PUSH_DISTANCE && result.collided_with.is_none() {
                result.collided_with = Some(names::object_body(self.object_ids[k]));
            }
        }
        result.collided_with.is_some()
    }

    /// Runs every grasp, in parallel over the rayon pool with one `MjData` per worker; results
    /// in grasp order. With `trajectory_every` > 0, the state every that many steps is returned
    /// too (1 = every step, for an exact replay).
    pub fn run_all(&self, grasps: &[Grasp], trajectory_every: usize) -> Result<Vec<(TrialResult, Option<Trajectory>)>> {
        self.run_all_with_progress(grasps, trajectory_every, &|| {})
    }

    /// [`Self::run_all`], calling `done` (from any worker thread) after each trial.
    pub fn run_all_with_progress(
        &self,
        grasps: &[Grasp],
        trajectory_every: usize,
        done: &(dyn Fn() + Sync),
    ) -> Result<Vec<(TrialResult, Option<Trajectory>)>> {
        self.check_grasps(grasps)?;
        grasps
            .par_iter()
            .enumerate()
            .map_init(
                || self.make_data(),
                |data, (i, gr)| {
                    let r = self.run_trial(data, gr, i, trajectory_every);
                    done();
                    r
                },
            )
            .collect()
    }

    /// Sum of MuJoCo's warning counters in `data` (all kinds).
    pub fn warning_count(data: &MjData<&MjModel>) -> i64 {
        data.warning().iter().map(|w| w.number as i64).sum()
    }

    /// Qpos address of scene object `index`'s free joint (position xyz then quaternion wxyz).
    pub fn object_qpos_address(&self, index: usize) -> usize {
        self.object_qpos[index]
    }
    /// Body id of scene object `index`.
    pub fn object_body_id(&self, index: usize) -> usize {
        self.object_body[index]
    }
    /// `world_from_base` of the arm.
    pub fn world_from_base(&self) -> DMat4 {
        self.world_from_base
    }
}

/// Linear interpolation along a joint path whose points lie at the increasing arc values `arc`,
/// at arc value `x`.
fn interp_arc(path: &[[f64; 6]], arc: &[f64], x: f64) -> [f64; 6] {
    if path.len() == 1 {
        return path[0];
    }
    let k = arc.partition_point(|&a| a <= x).clamp(1, path.len() - 1) - 1;
    let span = arc[k + 1] - arc[k];
    let w = if span > 0.0 { ((x - arc[k]) / span).clamp(0.0, 1.0) } else { 1.0 };
    std::array::from_fn(|i| path[k][i] * (1.0 - w) + path[k + 1][i] * w)
}

/// Linear interpolation along a joint path at parameter `u` ∈ [0, 1].
fn interp_path(path: &[[f64; 6]], u: f64) -> [f64; 6] {
    let x = u.clamp(0.0, 1.0) * (path.len() - 1) as f64;
    let k = (x.floor() as usize).min(path.len().saturating_sub(2));
    let w = x - k as f64;
    if path.len() == 1 {
        return path[0];
    }
    std::array::from_fn(|i| path[k][i] * (1.0 - w) + path[k + 1][i] * w)
}
/// The pre-grasp, grasp and lift poses of the gripper (world from gripper) of a trial.
fn trial_poses(grasp: &Grasp) -> (DMat4, DMat4, DMat4) {
    let wfg = g::world_from_gripper(&grasp.rotation, grasp.translation, grasp.depth);
    let mut pre = wfg;
    pre.w_axis = (wfg.w_axis.truncate() - APPROACH_DISTANCE * grasp.approach()).extend(1.0);
    let mut lift = wfg;
    lift.w_axis = (wfg.w_axis.truncate() + LIFT_HEIGHT * DVec3::Z).extend(1.0);
    (pre, wfg, lift)
}

/// The arm's kinematics at its placement, without any scene: what the robot knows about itself.
#[derive(Debug, Clone, Copy)]
pub struct ArmKinematics {
    base_from_world: DMat4,
}

impl ArmKinematics {
    /// The kinematics of a UR3e standing at `placement`.
    pub fn new(placement: &ArmPlacement) -> Self {
        ArmKinematics { base_from_world: placement.world_from_base().inverse() }
    }

    fn base_from_flange(&self, world_from_gripper: &DMat4) -> DMat4 {
        self.base_from_world * *world_from_gripper * g::FLANGE_FROM_GRIPPER.inverse()
    }

    /// IK along a straight path from `from` to `to` (gripper poses, same rotation), starting at
    /// configuration `q0` (which solves `from`): each point's solution nearest the previous one.
    fn ik_path(&self, from: &DMat4, to: &DMat4, q0: [f64; 6]) -> Option<Vec<[f64; 6]>> {
        let a = from.w_axis.truncate();
        let b = to.w_axis.truncate();
        let n = ((b - a).length() / PATH_STEP).ceil().max(1.0) as usize;
        let mut out = Vec::with_capacity(n + 1);
        out.push(q0);
        let mut prev = q0;
        for k in 1..=n {
            let mut t = *from;
            t.w_axis = (a + (b - a) * (k as f64 / n as f64)).extend(1.0);
            let sols = ur3e::solutions_near(&self.base_from_flange(&t), &prev);
            let q = *sols.first()?;
            if (0..6).any(|i| (q[i] - prev[i]).abs() > MAX_PATH_JUMP) {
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
    /// is `unreachable` in [`Twin::run_trial`].
    pub fn reaches(&self, grasp: &Grasp) -> bool {
        let (pre, wfg, lift) = trial_poses(grasp);
        ur3e::solutions_near(&self.base_from_flange(&wfg), &ur3e::HOME)
            .into_iter()
            .any(|q| self.ik_path(&wfg, &pre, q).is_some() && self.ik_path(&wfg, &lift, q).is_some())
    }
}
