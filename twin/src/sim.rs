//! Executing grasps in MuJoCo: the trial sequence, the outcome and its measured quantities, and
//! parallel trials. The arm's motion is planned by [`crate::plan`]; every duration, distance and
//! threshold below is a field of the twin's [`TrialConfig`] ([`Twin::trial_config`]).
//!
//! # Sequence
//! Arm mode: home → pre-grasp (a transit planned in joint space and checked for collisions of
//! the arm and the gripper, see [`crate::plan`], lasting [`TrialConfig::transit_time_factor`]
//! times the joints' speed-limited travel time) → approach (Cartesian straight line of
//! [`TrialConfig::approach_distance`] along the approach axis in
//! [`TrialConfig::approach_time`]) → settle ([`TrialConfig::pre_close_settle`]) → close (the
//! gripper opened to the grasp width + [`TrialConfig::preshape_margin`] beforehand, closing at
//! the 2F-85's maximum speed until the pads stop on the object, at most a full stroke's time +
//! [`TrialConfig::close_time_margin`]) → lift
//! ([`TrialConfig::lift_height`] straight up in [`TrialConfig::lift_time`]) → hold
//! ([`TrialConfig::hold_time`]). Floating mode: the same from the pre-grasp on, the gripper
//! carried by a mocap body.
//!
//! # Outcomes
//! - `unreachable`: no IK solution within the joint limits for the grasp, or along its approach
//!   or lift path (arm mode only).
//! - `transit_collision`: no collision-free transit to the pre-grasp (and approach of the arm
//!   links) exists (arm mode), the robot touched something on the way there, or (floating mode)
//!   the gripper at the pre-grasp pose already intersects the desk or an object.
//! - `collision`: on the approach or while settling, the robot presses the desk or any object
//!   with more than [`TrialConfig::collision_force`], or some object has moved by more than
//!   [`TrialConfig::push_distance`].
//! - `empty`: after closing, the two pads do not both touch the target.
//! - `slipped`: the target was held after closing but is not held (both pads touching, raised
//!   by at least [`TrialConfig::success_lift_fraction`] of the lift) at the end of the hold (a
//!   hold ends early once the target has been off a pad for [`TrialConfig::contact_loss_time`]).
//! - `success`: otherwise.
//!
//! Independently of the outcome, a trial in which any object moves faster than
//! [`TrialConfig::unstable_speed`] is flagged `unstable`: no real grasp does that, so it is a
//! failure of the simulation, and the benchmark counts it.
//!
//! Each trial resets its `MjData` completely, so a trial's result does not depend on which
//! thread ran it or what ran before: trials are deterministic.
use crate::error::{Result, TwinError};
use crate::gripper as g;
use crate::index::{ModelIndex, Owner};
use crate::model::{self, Mode, ModelOptions, names};
pub use crate::plan::ArmKinematics;
use crate::plan::{NoPlan, Planner, interp_arc, interp_path, trial_poses};
pub use crate::trajectory::{Frame, Trajectory};
use crate::trial::TrialConfig;
use crate::ur3e;
use glam::{DMat3, DMat4, DQuat, DVec3};
use mujoco_rs::prelude::*;
use pipeline::grasp::Grasp;
use rayon::prelude::*;
use scenes::ResolvedScene;
use serde::{Deserialize, Serialize};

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
    /// What the robot touched first with more than [`TrialConfig::collision_force`] (`desk` or `object_<id>`).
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
    /// Some object moved faster than [`TrialConfig::unstable_speed`]: the simulation, not the grasp, failed.
    #[serde(default)]
    pub unstable: bool,
    /// Simulated time, s.
    pub sim_time: f64,
    /// Simulation steps taken.
    pub steps: usize,
}

/// The twin of one scene: the compiled MuJoCo model, its index tables, the planner and the
/// trial parameters. `Sync`: one model is shared by all threads, each with its own `MjData`.
pub struct Twin {
    model: MjModel,
    /// The planner, on the same model with a transit-clearance contact margin on the robot.
    planner: Planner,
    mode: Mode,
    world_from_base: DMat4,
    ix: ModelIndex,
    trial: TrialConfig,
    xml: String,
}

fn smooth(s: f64) -> f64 {
    let s = s.clamp(0.0, 1.0);
    s * s * s * (10.0 + s * (-15.0 + 6.0 * s))
}

fn pose_of(t: &DMat4) -> (DVec3, DQuat) {
    (t.w_axis.truncate(), DQuat::from_mat3(&DMat3::from_mat4(*t)).normalize())
}

impl Twin {
    /// Builds and compiles the model of `scene` with `opts`, for trials with the default
    /// [`TrialConfig`].
    pub fn new(scene: &ResolvedScene, opts: &ModelOptions) -> Result<Twin> {
        Twin::with_trial_config(scene, opts, TrialConfig::default())
    }

    /// Builds and compiles the model of `scene` with `opts`, for trials with `trial` (validated
    /// first; its transit clearance is the planning model's contact margin).
    pub fn with_trial_config(scene: &ResolvedScene, opts: &ModelOptions, trial: TrialConfig) -> Result<Twin> {
        trial.validate()?;
        let xml = model::mjcf(scene, opts)?;
        let m = model::compile(&xml, opts.robot_margin)?;
        let plan_model = model::compile(&xml, trial.transit_clearance)?;
        let ix = ModelIndex::new(&m, scene, opts.mode)?;
        if plan_model.ffi().ngeom != m.ffi().ngeom || plan_model.ffi().nq != m.ffi().nq {
            return Err(TwinError::Model("the planning model differs from the simulated one in its geoms or joints".into()));
        }
        let kinematics = ArmKinematics::new(&opts.placement).with_trial_config(trial);
        Ok(Twin {
            model: m,
            planner: Planner::new(plan_model, kinematics),
            mode: opts.mode,
            world_from_base: opts.placement.world_from_base(),
            ix,
            trial,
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
    /// The parameters the trials run with.
    pub fn trial_config(&self) -> &TrialConfig {
        &self.trial
    }

    /// Checks that every grasp targets an object of the scene.
    pub fn check_grasps(&self, grasps: &[Grasp]) -> Result<()> {
        for (i, gr) in grasps.iter().enumerate() {
            if self.ix.object_index(gr.object_id).is_none() {
                return Err(TwinError::UnknownObject { index: i, object_id: gr.object_id, known: self.ix.object_ids.clone() });
            }
        }
        Ok(())
    }

    /// Runs one grasp; `trajectory_every` > 0 records the state every that many steps.
    // Long on purpose: the trial's phases in order (transit, approach, settle, close, lift and
    // hold), each a loop over MuJoCo steps that shares the data, the recording, the step count,
    // the peak speed and the result, and may end the trial; split apart they would pass all of
    // them around and hide the sequence the module docs describe.
    pub fn run_trial(
        &self,
        data: &mut MjData<&MjModel>,
        grasp: &Grasp,
        index: usize,
        trajectory_every: usize,
    ) -> Result<(TrialResult, Option<Trajectory>)> {
        let target = self.ix.object_index(grasp.object_id).ok_or_else(|| TwinError::UnknownObject {
            index,
            object_id: grasp.object_id,
            known: self.ix.object_ids.clone(),
        })?;
        let c = &self.trial;
        let (pre, wfg, lift) = trial_poses(grasp, c);
        let open_closure = g::closure_for_width(c.preshape_opening(grasp.width as f64).unwrap_or(g::STROKE));
        let mut result = TrialResult {
            grasp_index: index,
            object_id: self.ix.object_ids[target],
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
            Mode::Arm => match self.planner.plan_arm(&self.ix, &pre, &wfg, &lift, open_closure) {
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
                    data.qpos_mut()[self.ix.arm_qpos[i]] = ur3e::HOME[i];
                    data.ctrl_mut()[self.ix.arm_ctrl[i]] = 0.0;
                }
            }
            None => {
                // The free gripper starts where its mocap target is.
                self.set_mocap(data, pre_p, pre_q);
                let a = self.ix.gripper_qpos;
                data.qpos_mut()[a..a + 3].copy_from_slice(&pre_p.to_array());
                data.qpos_mut()[a + 3..a + 7].copy_from_slice(&[pre_q.w, pre_q.x, pre_q.y, pre_q.z]);
            }
        }
        for k in 0..2 {
            data.qpos_mut()[self.ix.finger_qpos[k]] = 0.5 * open_closure;
        }
        data.ctrl_mut()[self.ix.grip_ctrl] = open_closure;
        data.forward();
        if plan.is_none() {
            // Floating: a gripper spawned inside an object or the desk is never simulated.
            if let Some(hit) = self.ix.first_robot_contact(data, false, 0.0) {
                result.outcome = Outcome::TransitCollision;
                result.collided_with = Some(hit);
                return Ok((result, None));
            }
        }
        let start: Vec<DVec3> = self.ix.object_body.iter().map(|&b| DVec3::from_array(data.xpos()[b])).collect();
        let target_z0 = data.xipos()[self.ix.object_body[target]][2];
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
                (arc, (c.transit_time_factor * total).max(c.min_transit))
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
            for &d in &self.ix.object_dof {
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
                data.ctrl_mut()[self.ix.arm_ctrl[i]] = q[i] - ur3e::HOME[i];
            }
        };

        // Phase 1 + 2: transit, approach and settling, watching for collisions.
        let approach_end = transit + c.approach_time;
        let nsteps = ((approach_end + c.pre_close_settle) / dt).round() as usize;
        for s in 1..=nsteps {
            let t = s as f64 * dt;
            match &plan {
                Some(p) => {
                    let q = if t <= transit {
                        let total = transit_arc[transit_arc.len() - 1];
                        interp_arc(&p.transit, &transit_arc, total * smooth(t / transit))
                    } else {
                        interp_path(&p.approach, smooth((t - transit) / c.approach_time))
                    };
                    set_arm(data, &q);
                }
                None => {
                    let u = smooth(t / c.approach_time);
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
        let max_close = (g::STROKE - open_closure) / g::CLOSING_SPEED + c.close_time_margin;
        let mut t_close = 0.0;
        let mut prev_closure = data.qpos()[self.ix.finger_qpos[0]] + data.qpos()[self.ix.finger_qpos[1]];
        while t_close < max_close {
            setpoint = (setpoint + g::CLOSING_SPEED * dt).min(g::STROKE);
            data.ctrl_mut()[self.ix.grip_ctrl] = setpoint;
            step(data, &mut traj);
            t_close += dt;
            let closure = data.qpos()[self.ix.finger_qpos[0]] + data.qpos()[self.ix.finger_qpos[1]];
            let (l, r) = self.ix.pad_forces(data, target);
            if l > 0.0 && r > 0.0 && (closure - prev_closure).abs() < 1e-3 * dt {
                still += dt;
                if still >= c.settle_time {
                    break;
                }
            } else {
                still = 0.0;
            }
            prev_closure = closure;
        }
        let closure = data.qpos()[self.ix.finger_qpos[0]] + data.qpos()[self.ix.finger_qpos[1]];
        result.closed_width = (g::STROKE - closure).max(0.0);
        let (l, r) = self.ix.pad_forces(data, target);
        result.grip_force = l + r;
        if l <= 0.0 || r <= 0.0 {
            result.outcome = Outcome::Empty;
            result.lift_height = data.xipos()[self.ix.object_body[target]][2] - target_z0;
            return Ok((self.finish(data, result, steps, max_speed), traj));
        }
        data.ctrl_mut()[self.ix.grip_ctrl] = g::STROKE;

        // Phase 4 + 5: lift and hold.
        let grasp_p = wfg.w_axis.truncate();
        let n_lift = (c.lift_time / dt).round() as usize;
        let n_hold = (c.hold_time / dt).round() as usize;
        let mut lost = 0.0;
        for s in 1..=(n_lift + n_hold) {
            let u = smooth((s as f64 * dt) / c.lift_time);
            match &plan {
                Some(p) => set_arm(data, &interp_path(&p.lift, u)),
                None => self.set_mocap(data, grasp_p + c.lift_height * u * DVec3::Z, pre_q),
            }
            step(data, &mut traj);
            // Stop early once the target has clearly left the pads for the contact-loss time.
            let (l, r) = self.ix.pad_forces(data, target);
            if l <= 0.0 || r <= 0.0 {
                lost += dt;
                if lost > c.contact_loss_time {
                    break;
                }
            } else {
                lost = 0.0;
            }
        }
        let (l, r) = self.ix.pad_forces(data, target);
        result.final_grip_force = l + r;
        result.lift_height = data.xipos()[self.ix.object_body[target]][2] - target_z0;
        result.outcome = if l > 0.0 && r > 0.0 && result.lift_height > c.success_lift_fraction * c.lift_height {
            Outcome::Success
        } else {
            Outcome::Slipped
        };
        Ok((self.finish(data, result, steps, max_speed), traj))
    }

    /// Fills in the time, step count and stability of a finished trial.
    fn finish(&self, data: &MjData<&MjModel>, mut result: TrialResult, steps: usize, max_speed: f64) -> TrialResult {
        result.sim_time = data.time();
        result.steps = steps;
        result.max_object_speed = max_speed;
        result.unstable = max_speed > self.trial.unstable_speed;
        result
    }

    fn set_mocap(&self, data: &mut MjData<&MjModel>, p: DVec3, q: DQuat) {
        data.mocap_pos_mut()[self.ix.mocap] = p.to_array();
        data.mocap_quat_mut()[self.ix.mocap] = [q.w, q.x, q.y, q.z];
    }

    /// Updates the pre-closing collision measurements; true when they amount to a collision.
    fn check_collision(&self, data: &MjData<&MjModel>, start: &[DVec3], result: &mut TrialResult) -> bool {
        for (i, c) in data.contact().iter().enumerate() {
            let (a, b) = (self.ix.owner[c.geom[0] as usize], self.ix.owner[c.geom[1] as usize]);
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
            if fn_ > self.trial.collision_force && result.collided_with.is_none() {
                result.collided_with = Some(match other {
                    Owner::Object(k) => names::object_body(self.ix.object_ids[k]),
                    _ => names::DESK.to_string(),
                });
            }
        }
        for (k, &b) in self.ix.object_body.iter().enumerate() {
            let d = (DVec3::from_array(data.xpos()[b]) - start[k]).length();
            if d > result.displacement_before_close {
                result.displacement_before_close = d;
            }
            if d > self.trial.push_distance && result.collided_with.is_none() {
                result.collided_with = Some(names::object_body(self.ix.object_ids[k]));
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
        self.ix.object_qpos[index]
    }
    /// Body id of scene object `index`.
    pub fn object_body_id(&self, index: usize) -> usize {
        self.ix.object_body[index]
    }
    /// `world_from_base` of the arm.
    pub fn world_from_base(&self) -> DMat4 {
        self.world_from_base
    }
}
