//! The recorded states of a trial ([`Trajectory`]), for replaying it in MuJoCo.
use mujoco_rs::prelude::*;
use serde::{Deserialize, Serialize};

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
    pub(crate) fn of(data: &MjData<&MjModel>, floating: bool) -> Frame {
        let mocap = if floating {
            let (p, q) = (data.mocap_pos()[0], data.mocap_quat()[0]);
            vec![p[0], p[1], p[2], q[0], q[1], q[2], q[3]]
        } else {
            Vec::new()
        };
        Frame { time: data.time(), qpos: data.qpos().to_vec(), qvel: data.qvel().to_vec(), ctrl: data.ctrl().to_vec(), mocap }
    }
}
