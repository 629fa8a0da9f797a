//! Executing grasps in MuJoCo: planning (IK, approach and lift paths), the trial sequence, the
//! outcome and its measured quantities, and parallel trials.
//!
//! # Sequence
//! Arm mode: home → pre-grasp (joint-space, smooth, timed by the joints' speed limits) →
//! approach (Cartesian straight line of [`APPROACH_DISTANCE`] along the approach axis) → close
//! (the gripper opened to the grasp width + [`PRESHAPE_MARGIN`] beforehand, closing at the 2F-85's
//! maximum speed until the pads stop on the object) → lift ([`LIFT_HEIGHT`] straight up) → hold
//! ([`HOLD_TIME`]). Floating mode: the same from the pre-grasp on, the gripper carried by a mocap
//! body.
//!
//! # Outcomes
//! - `unreachable`: no IK solution within the joint limits for the grasp, or along its approach
//!   or lift path (arm mode only).
//! - `collision`: before the fingers close, the robot presses the desk or any object with more
//!   than [`COLLISION_FORCE`], or some object has moved by more than [`PUSH_DISTANCE`].
//! - `empty`: after closing, the two pads do not both touch the target.
//! - `slipped`: the target was held after closing but is not held (both pads touching, raised
//!   by at least half the lift) at the end of the hold.
//! - `success`: otherwise.
//!
//! Each trial resets its `MjData` completely, so a trial's result does not depend on which
//! thread ran it or what ran before: trials are deterministic.
use crate::error::{Result, TwinError};
use crate::grasp::Grasp;
use crate::gripper as g;
use crate::model::{self, ArmPlacement, Mode, ModelOptions, names};
use crate::ur3e;
use glam::{DMat3, DMat4, DQuat, DVec3};
use mujoco_rs::prelude::*;
use rayon::prelude::*;
use scenes::ResolvedScene;
use serde::{Deserialize, Serialize};

/// Distance of the pre-grasp pose behind the grasp along the approach, m.
pub const APPROACH_DISTANCE: f64 = 0.10;
/// Lift height after closing, m.
pub const LIFT_HEIGHT: f64 = 0.10;
/// Hold time after the lift, s.
pub const HOLD_TIME: f64 = 2.0;
/// Extra opening before the approach beyond the grasp width, m.
pub const PRESHAPE_MARGIN: f64 = 0.01;
/// Contact normal force between the robot and the desk or an object before closing that counts
/// as a collision, N.
pub const COLLISION_FORCE: f64 = 5.0;
/// Displacement of any object before closing that counts as a collision, m.
pub const PUSH_DISTANCE: f64 = 0.005;
/// Approach and lift durations, s (0.1 m in 0.5 s, peak 0.19 m/s on the smooth profile).
const APPROACH_TIME: f64 = 0.5;
const LIFT_TIME: f64 = 0.5;
/// Cartesian path resolution for the IK along approach and lift, m.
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
    /// The robot pushed the desk or an object before closing.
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
    /// Simulated time, s.
    pub sim_time: f64,
    /// Simulation steps taken.
    pub steps: usize,
}

/// Key frames of one trial: the full `qpos` of the model every `every` steps, replayable with
/// `mj_forward` on the model `glassgrasp twin export` writes for the same scene and mode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Trajectory {
    /// Index of the grasp.
    pub grasp_index: usize,
    /// Time between key frames, s.
    pub dt: f64,
    /// Length of each `qpos`.
    pub nq: usize,
    /// `(time s, qpos)` key frames.
    pub frames: Vec<(f64, Vec<f64>)>,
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
    mode: Mode,
    world_from_base: DMat4,
    base_from_world: DMat4,
    object_ids: Vec<u16>,
    object_body: Vec<usize>,
    object_qpos: Vec<usize>,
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

/// A planned arm motion for one grasp.
struct ArmPlan {
    pre: [f64; 6],
    approach: Vec<[f64; 6]>,
    lift: Vec<[f64; 6]>,
}

impl Twin {
    /// Builds and compiles the model of `scene` with `opts`.
    pub fn new(scene: &ResolvedScene, opts: &ModelOptions) -> Result<Twin> {
        let xml = model::mjcf(scene, opts)?;
        let m = MjModel::from_xml_string(&xml).map_err(|e| TwinError::Model(e.to_string()))?;
        let body =
            |n: &str| m.name_to_id(MjtObjBase::mjOBJ_BODY, n).ok_or_else(|| TwinError::Model(format!("body `{n}` missing")));
        let joint =
            |n: &str| m.name_to_id(MjtObjBase::mjOBJ_JOINT, n).ok_or_else(|| TwinError::Model(format!("joint `{n}` missing")));
        let actuator = |n: &str| {
            m.name_to_id(MjtObjBase::mjOBJ_ACTUATOR, n).ok_or_else(|| TwinError::Model(format!("actuator `{n}` missing")))
        };
        let mut object_body = Vec::new();
        let mut object_qpos = Vec::new();
        for o in &scene.objects {
            let name = names::object_body(o.id);
            object_body.push(body(&name)?);
            object_qpos.push(m.jnt_qposadr()[joint(&name)?] as usize);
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
        Ok(Twin {
            model: m,
            mode: opts.mode,
            world_from_base,
            base_from_world: world_from_base.inverse(),
            object_ids: scene.objects.iter().map(|o| o.id).collect(),
            object_body,
            object_qpos,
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

    /// True when the arm links (not the gripper) touch the desk or an object at configuration `q`.
    fn arm_collides(&self, data: &mut MjData<&MjModel>, q: &[f64; 6]) -> bool {
        data.reset();
        for i in 0..6 {
            data.qpos_mut()[self.arm_qpos[i]] = q[i];
        }
        data.forward();
        data.contact().iter().any(|c| {
            let (a, b) = (c.geom[0] as usize, c.geom[1] as usize);
            c.dist < 0.0
                && ((self.arm_geom[a] && matches!(self.owner[b], Owner::Desk | Owner::Object(_)))
                    || (self.arm_geom[b] && matches!(self.owner[a], Owner::Desk | Owner::Object(_))))
        })
    }

    /// Plans the arm motion: among the IK solutions of the grasp pose (nearest home first), the
    /// first whose approach and lift paths are continuous and within limits and whose arm is
    /// collision-free at the grasp; when all collide, the first feasible one.
    fn plan_arm(&self, data: &mut MjData<&MjModel>, pre: &DMat4, grasp: &DMat4, lift: &DMat4) -> Option<(ArmPlan, [f64; 6])> {
        let mut fallback = None;
        let k = self.kinematics();
        for q_grasp in ur3e::solutions_near(&k.base_from_flange(grasp), &ur3e::HOME) {
            // Walk back from the grasp to the pre-grasp, so the approach ends exactly at q_grasp.
            let Some(mut back) = k.ik_path(grasp, pre, q_grasp) else { continue };
            let Some(lift_path) = k.ik_path(grasp, lift, q_grasp) else { continue };
            back.reverse();
            let plan = ArmPlan { pre: back[0], approach: back, lift: lift_path };
            if !self.arm_collides(data, &q_grasp) && !self.arm_collides(data, &plan.pre) {
                return Some((plan, q_grasp));
            }
            if fallback.is_none() {
                fallback = Some((plan, q_grasp));
            }
        }
        fallback
    }

    /// Runs one grasp; `trajectory_every` > 0 records key frames every that many steps.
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
        let open_closure = g::closure_for_width((grasp.width + PRESHAPE_MARGIN).min(g::STROKE));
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
            sim_time: 0.0,
            steps: 0,
        };
        let plan = match self.mode {
            Mode::Arm => match self.plan_arm(data, &pre, &wfg, &lift) {
                Some((p, q)) => {
                    result.grasp_configuration = Some(q);
                    Some(p)
                }
                None => return Ok((result, None)),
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
                    data.ctrl_mut()[self.arm_ctrl[i]] = ur3e::HOME[i];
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
        let start: Vec<DVec3> = self.object_body.iter().map(|&b| DVec3::from_array(data.xpos()[b])).collect();
        let target_z0 = data.xipos()[self.object_body[target]][2];
        let dt = self.model.opt().timestep;
        let transit = match &plan {
            Some(p) => (2.0 * ur3e::travel_time(&ur3e::HOME, &p.pre)).max(MIN_TRANSIT),
            None => 0.0,
        };
        let mut traj = (trajectory_every > 0).then(|| Trajectory {
            grasp_index: index,
            dt: dt * trajectory_every as f64,
            nq: self.model.ffi().nq as usize,
            frames: Vec::new(),
        });
        let mut steps = 0usize;
        let mut step = |data: &mut MjData<&MjModel>, traj: &mut Option<Trajectory>| {
            data.step();
            steps += 1;
            if let Some(t) = traj.as_mut() {
                if steps % trajectory_every == 0 {
                    t.frames.push((data.time(), data.qpos().to_vec()));
                }
            }
        };

        // Phase 1 + 2: transit and approach, watching for collisions.
        let pre_close_time = transit + APPROACH_TIME;
        let nsteps = (pre_close_time / dt).round() as usize;
        for s in 1..=nsteps {
            let t = s as f64 * dt;
            match &plan {
                Some(p) => {
                    let q = if t <= transit {
                        let u = smooth(t / transit);
                        std::array::from_fn(|i| ur3e::HOME[i] + (p.pre[i] - ur3e::HOME[i]) * u)
                    } else {
                        interp_path(&p.approach, smooth((t - transit) / APPROACH_TIME))
                    };
                    for i in 0..6 {
                        data.ctrl_mut()[self.arm_ctrl[i]] = q[i];
                    }
                }
                None => {
                    let u = smooth(t / APPROACH_TIME);
                    let p = pre_p + (wfg.w_axis.truncate() - pre_p) * u;
                    self.set_mocap(data, p, pre_q);
                }
            }
            step(data, &mut traj);
            if self.check_collision(data, &start, &mut result) {
                result.outcome = Outcome::Collision;
                result.sim_time = data.time();
                result.steps = steps;
                return Ok((result, traj));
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
            result.sim_time = data.time();
            result.steps = steps;
            result.lift_height = data.xipos()[self.object_body[target]][2] - target_z0;
            return Ok((result, traj));
        }
        data.ctrl_mut()[self.grip_ctrl] = g::STROKE;

        // Phase 4 + 5: lift and hold.
        let t0 = data.time();
        let grasp_p = wfg.w_axis.truncate();
        let n_lift = (LIFT_TIME / dt).round() as usize;
        let n_hold = (HOLD_TIME / dt).round() as usize;
        let mut lost = 0.0;
        for s in 1..=(n_lift + n_hold) {
            let u = smooth((s as f64 * dt) / LIFT_TIME);
            match &plan {
                Some(p) => {
                    let q = interp_path(&p.lift, u);
                    for i in 0..6 {
                        data.ctrl_mut()[self.arm_ctrl[i]] = q[i];
                    }
                }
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
        let _ = t0;
        let (l, r) = self.pad_forces(data, target);
        result.final_grip_force = l + r;
        result.lift_height = data.xipos()[self.object_body[target]][2] - target_z0;
        result.outcome =
            if l > 0.0 && r > 0.0 && result.lift_height > 0.5 * LIFT_HEIGHT { Outcome::Success } else { Outcome::Slipped };
        result.sim_time = data.time();
        result.steps = steps;
        Ok((result, traj))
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
    /// in grasp order. With `trajectories`, key frames every 10 steps (20 ms) are returned too.
    pub fn run_all(&self, grasps: &[Grasp], trajectories: bool) -> Result<Vec<(TrialResult, Option<Trajectory>)>> {
        self.check_grasps(grasps)?;
        grasps
            .par_iter()
            .enumerate()
            .map_init(|| self.make_data(), |data, (i, gr)| self.run_trial(data, gr, i, if trajectories { 10 } else { 0 }))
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
