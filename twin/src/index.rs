//! Index tables of a compiled twin model (qpos, dof and actuator addresses, who owns each
//! geom) and the contact queries built on them; shared by the simulation ([`crate::sim`]) and
//! the planner ([`crate::plan`]), whose model has the same bodies, joints and geoms.
use crate::error::{Result, TwinError};
use crate::model::{Mode, names};
use mujoco_rs::prelude::*;
use scenes::ResolvedScene;

/// Who owns a geom.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Owner {
    Desk,
    Robot,
    /// Pad 0 (left) or 1 (right).
    Pad(usize),
    /// Scene object by index in the scene's object list.
    Object(usize),
    Other,
}

/// The addresses of a model's objects, arm, gripper and geoms.
pub(crate) struct ModelIndex {
    /// Scene object ids, in the scene's order.
    pub(crate) object_ids: Vec<u16>,
    pub(crate) object_body: Vec<usize>,
    pub(crate) object_qpos: Vec<usize>,
    pub(crate) object_dof: Vec<usize>,
    /// Height of the tallest object's top, world z, m.
    pub(crate) tallest_top: f64,
    pub(crate) arm_qpos: [usize; 6],
    pub(crate) arm_ctrl: [usize; 6],
    pub(crate) finger_qpos: [usize; 2],
    pub(crate) grip_ctrl: usize,
    /// Mocap id of the floating gripper's target (floating mode).
    pub(crate) mocap: usize,
    /// Qpos address of the floating gripper's free joint (floating mode).
    pub(crate) gripper_qpos: usize,
    /// Owner of every geom.
    pub(crate) owner: Vec<Owner>,
    /// Whether a geom belongs to the arm's links (the robot without the gripper).
    pub(crate) arm_geom: Vec<bool>,
}

impl ModelIndex {
    /// The tables of `m`, the model of `scene` in `mode`.
    // Long on purpose: one lookup per table of the index, each with the error naming what the
    // model lacks.
    pub(crate) fn new(m: &MjModel, scene: &ResolvedScene, mode: Mode) -> Result<ModelIndex> {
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
        if mode == Mode::Arm {
            for i in 0..6 {
                arm_qpos[i] = m.jnt_qposadr()[joint(names::ARM_JOINTS[i])?] as usize;
                arm_ctrl[i] = actuator(names::ARM_JOINTS[i])?;
            }
        }
        let finger_qpos =
            [m.jnt_qposadr()[joint(names::FINGERS[0])?] as usize, m.jnt_qposadr()[joint(names::FINGERS[1])?] as usize];
        let grip_ctrl = actuator(names::GRIPPER_ACTUATOR)?;
        let gripper_body = body(names::GRIPPER_BODY)?;
        let (mocap, gripper_qpos) = if mode == Mode::Floating {
            let target = body(names::GRIPPER_TARGET)?;
            (m.body_mocapid()[target].max(0) as usize, m.jnt_qposadr()[joint(names::GRIPPER_BODY)?] as usize)
        } else {
            (0, 0)
        };
        let robot_root = match mode {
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
        Ok(ModelIndex {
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
        })
    }

    /// Index of a scene object id in the scene's object list.
    pub(crate) fn object_index(&self, id: u32) -> Option<usize> {
        self.object_ids.iter().position(|&o| o as u32 == id)
    }

    /// What (`desk` or `object_<id>`) the first of `data`'s contacts closer than `distance` (m)
    /// joins to the robot: the arm links only (`arm_only`), or the arm and the gripper.
    pub(crate) fn first_robot_contact(&self, data: &MjData<&MjModel>, arm_only: bool, distance: f64) -> Option<String> {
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
    pub(crate) fn owner_name(&self, geom: usize) -> Option<String> {
        match self.owner[geom] {
            Owner::Desk => Some(names::DESK.to_string()),
            Owner::Object(k) => Some(names::object_body(self.object_ids[k])),
            _ => None,
        }
    }

    /// Normal forces of the left and right pad on object `target`, N.
    pub(crate) fn pad_forces(&self, data: &MjData<&MjModel>, target: usize) -> (f64, f64) {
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
}
