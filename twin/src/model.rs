//! MJCF generation: the desk, every scene object as a free body with the mass of its material and
//! its convex collision pieces, and the keyframe; the robot (UR3e arm with the 2F-85, or the
//! 2F-85 alone on a mocap body) is included from static MJCF files.
//!
//! # The robot's files
//! The robot lives in `twin/models/` in MuJoCo Menagerie's layout, one folder per robot, each
//! file with the sources of its figures in its comments: `ur3e/ur3e.xml` (the arm's default
//! classes and actuators), `ur3e/ur3e_body.xml` (its bodies, base to flange, with the gripper's
//! body `gripper` on the flange), `robotiq_2f85/2f85.xml` (the gripper's classes, closing
//! tendon, finger coupling and actuator), `robotiq_2f85/2f85_links.xml` (what body `gripper`
//! holds) and `robotiq_2f85/2f85_free.xml` (body `gripper` with a free joint, floating mode).
//! They are `<include>` fragments, not standalone models: MuJoCo's `<attach>` would need a name
//! prefix on every attached element (an empty one makes MuJoCo warn) and cannot add the free
//! joint of floating mode, while `<include>` splices the files into the scene, so the compiled
//! model has exactly the names and structure [`names`] lists. [`mjcf`] writes the class
//! fragments at the scene's top level and the body fragments inside a `<frame>` at the arm's
//! placement (or the gripper's parked pose), by the paths of [`ROBOT_FILES`], which are
//! relative to the scene file (MuJoCo resolves every include, nested ones too, against the
//! top-level file's folder). [`compile`] loads a scene with the files embedded in this crate
//! (MuJoCo's virtual file system); `glassgrasp twin export` writes them next to the scene, so
//! `python -m mujoco.viewer --mjcf scene.xml` opens it.
//!
//! # Physics settings and why
//! - `timestep` 2 ms, `integrator` implicitfast (implicit in velocity-dependent forces, so the
//!   actuators' damping is unconditionally stable), `cone` elliptic and `impratio` 10: MuJoCo's
//!   documentation recommends elliptic cones with a raised impratio for grasping, which makes
//!   friction stiffer than the normal direction and stops slow creep out of a grasp.
//! - `solver` Newton with MuJoCo's default `iterations` 100 and `ls_iterations` 50. With
//!   `ls_iterations` 10 the line search stopped while the gradient was still large at the steps
//!   where a squeezed glass changes contacts, and the leftover constraint forces threw objects
//!   (lifts of kilometres); with 50 none is thrown (README § Twin gives the measurement).
//!   `noslip_iterations` 3 (with `impratio` 1 or 10) was tried on top and not taken: on the
//!   default scene's 54 truth grasps it changed 38 successes to 39 at 8× the simulation time.
//! - The simulated model's geoms have no contact margin. The transit planner checks its paths
//!   on a second compilation of the same model whose robot geoms have a margin
//!   ([`ModelOptions::robot_margin`], set on the compiled model by [`compile`]), so that MuJoCo
//!   reports every robot contact within that clearance (a margin also makes contacts act at that
//!   distance, which is why the simulated model has none).
//!
//! # Initial state
//! `qpos0` is the home pose: each arm body is written at its joint's home angle with the joint's
//! `ref` at that angle (`ur3e_body.xml`), so the kinematics are the DH chain's and the model
//! opens resting in MuJoCo's viewer (which starts at `qpos0`, not at the `home` keyframe). The
//! arm's actuators are position servos on the offset from home (`ctrl` = joint target − home,
//! rad; MuJoCo's `general` actuator with an affine bias kp·home − kp·q − kv·q̇, `ur3e.xml`), so
//! `ctrl` = 0 holds home. The `home` keyframe (written here) holds the same state.
//!
//! # Contacts
//! - Contacts use `solref` (4 ms, critically damped) = 2 × timestep, the stiffest stable choice,
//!   and `solimp` (0.95, 0.99, 1 mm): a squeezed glass penetrates a pad by a fraction of a mm.
//! - Collision filtering: robot geoms have `contype` 2, `conaffinity` 0 (they never collide with
//!   each other); the desk and objects have `contype` 1, `conaffinity` 3 (they collide with
//!   each other and with the robot).
//!
//! # Friction (sliding coefficient; MuJoCo takes the larger of the two geoms')
//! - pads 0.8 (rubber on glass, see `2f85.xml`), other robot geoms 0.5;
//! - objects 0.4 (glass on glass, sliding; Engineering ToolBox gives 0.4 for clean glass sliding
//!   on glass, larger values for static friction);
//! - desk 0.5 (a laminated wood desk top, wood on glass 0.2–0.6).
//!
//! # Arm placement
//! The UR3e base stands on the desk at [`ArmPlacement::default`]: x = −0.30 m, y = 0, facing
//! +x (base frame rotated by π about z, because the UR reaches along its base frame's −x at
//! θ1 = 0). The default scene's layout area spans x ∈ [−0.15, 0.15] m, so every object lies
//! 0.15–0.47 m from the base axis, within the UR3e's 0.5 m reach.
use crate::collision::{self, Decomposition, Piece};
use crate::error::{Result, TwinError};
use crate::ur3e;
use glam::{DMat3, DMat4, DQuat, DVec3};
use mujoco_rs::prelude::*;
use mujoco_rs::wrappers::mj_auxiliary::MjVfs;
use scenes::ResolvedScene;
use std::fmt::Write;
use std::path::Path;

/// Which robot the model carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// The UR3e with the 2F-85 on its flange.
    #[default]
    Arm,
    /// The 2F-85 alone, carried by a mocap body (fast evaluation, no reachability).
    Floating,
}

impl Mode {
    /// The name it is written with in configs and on the command line (`arm`, `floating`).
    pub fn name(&self) -> &'static str {
        match self {
            Mode::Arm => "arm",
            Mode::Floating => "floating",
        }
    }
}

/// Where the arm's base stands, `world_from_base` (m, rad).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmPlacement {
    /// Base origin in the world (on the desk top), m.
    pub position: DVec3,
    /// Rotation of the base frame about world z, rad.
    pub yaw: f64,
}

impl Default for ArmPlacement {
    fn default() -> Self {
        ArmPlacement { position: DVec3::new(-0.30, 0.0, 0.0), yaw: std::f64::consts::PI }
    }
}

impl ArmPlacement {
    /// `world_from_base` as a matrix.
    pub fn world_from_base(&self) -> DMat4 {
        DMat4::from_rotation_translation(DQuat::from_rotation_z(self.yaw), self.position)
    }
}

/// Options of the generated model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModelOptions {
    /// Robot carried.
    pub mode: Mode,
    /// How objects are split into convex pieces.
    pub decomposition: Decomposition,
    /// Arm base placement (arm mode).
    pub placement: ArmPlacement,
    /// Add the objects' render meshes as visual-only geoms (for the viewer; slower to load).
    pub visual_meshes: bool,
    /// Contact margin of the robot's geoms, m: 0 for simulation; the transit planner's
    /// collision checks use a model with its clearance here. Not written into the MJCF: [`compile`]
    /// sets it on the compiled model.
    pub robot_margin: f64,
}

impl Default for ModelOptions {
    fn default() -> Self {
        ModelOptions {
            mode: Mode::Arm,
            decomposition: Decomposition::Exact,
            placement: ArmPlacement::default(),
            visual_meshes: false,
            robot_margin: 0.0,
        }
    }
}

/// Names used in the model (the robot's are those of its files in `twin/models/`), shared with
/// the simulation code.
pub mod names {
    /// Arm joint names, base to wrist 3 (also the names of their actuators).
    pub const ARM_JOINTS: [&str; 6] = ["shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3"];
    /// Finger slide joints.
    pub const FINGERS: [&str; 2] = ["left_finger", "right_finger"];
    /// Pad geoms.
    pub const PADS: [&str; 2] = ["left_pad", "right_pad"];
    /// The gripper actuator.
    pub const GRIPPER_ACTUATOR: &str = "gripper";
    /// The gripper's root body (a free body in floating mode).
    pub const GRIPPER_BODY: &str = "gripper";
    /// The mocap body the floating gripper is welded to.
    pub const GRIPPER_TARGET: &str = "gripper_target";
    /// The arm's base body.
    pub const ARM_BASE: &str = "ur3e_base";
    /// The desk geom.
    pub const DESK: &str = "desk";
    /// Body name of scene object `id`.
    pub fn object_body(id: u16) -> String {
        format!("object_{id}")
    }
}

fn v3(v: DVec3) -> String {
    format!("{} {} {}", f(v.x), f(v.y), f(v.z))
}
fn f(x: f64) -> String {
    let s = format!("{x:.6}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" || s.is_empty() { "0".into() } else { s.into() }
}
/// MuJoCo quaternion attribute (w x y z) of a rotation matrix.
fn quat_wxyz(r: &DMat3) -> String {
    let q = DQuat::from_mat3(r).normalize();
    format!("{} {} {} {}", f(q.w), f(q.x), f(q.y), f(q.z))
}
/// MJCF `pos` and `quat` attributes of the rigid transform `t` (m, w x y z).
fn pose_attrs(t: &DMat4) -> String {
    format!("pos=\"{}\" quat=\"{}\"", v3(t.w_axis.truncate()), quat_wxyz(&DMat3::from_mat4(*t)))
}

fn full_inertia(i: &DMat3) -> String {
    // fullinertia = "ixx iyy izz ixy ixz iyz"
    format!("{} {} {} {} {} {}", f(i.x_axis.x), f(i.y_axis.y), f(i.z_axis.z), f(i.y_axis.x), f(i.z_axis.x), f(i.z_axis.y))
}

fn write_piece(x: &mut String, assets: &mut String, obj: &str, k: usize, piece: &Piece) {
    match piece {
        Piece::Box { centre, rotation, half } => {
            let r = DMat3::from_quat(rotation.as_dquat());
            let _ = writeln!(
                x,
                "      <geom name=\"{obj}_g{k}\" class=\"object\" type=\"box\" pos=\"{}\" quat=\"{}\" size=\"{}\"/>",
                v3(centre.as_dvec3()),
                quat_wxyz(&r),
                v3(half.as_dvec3())
            );
        }
        Piece::Cylinder { centre, radius, half_height } => {
            let _ = writeln!(
                x,
                "      <geom name=\"{obj}_g{k}\" class=\"object\" type=\"cylinder\" pos=\"{}\" size=\"{} {}\"/>",
                v3(centre.as_dvec3()),
                f(*radius as f64),
                f(*half_height as f64)
            );
        }
        Piece::Capsule { from, to, radius } => {
            let _ = writeln!(
                x,
                "      <geom name=\"{obj}_g{k}\" class=\"object\" type=\"capsule\" fromto=\"{} {}\" size=\"{}\"/>",
                v3(from.as_dvec3()),
                v3(to.as_dvec3()),
                f(*radius as f64)
            );
        }
        Piece::Hull { points } => {
            let verts: Vec<String> = points.iter().map(|p| v3(p.as_dvec3())).collect();
            let _ = writeln!(assets, "    <mesh name=\"{obj}_h{k}\" vertex=\"{}\"/>", verts.join("  "));
            let _ = writeln!(x, "      <geom name=\"{obj}_g{k}\" class=\"object\" type=\"mesh\" mesh=\"{obj}_h{k}\"/>");
        }
    }
}

/// The robot's MJCF files, as `(path relative to the scene file, contents)`: the paths by which
/// [`mjcf`]'s scene includes them (and `glassgrasp twin export` writes them), the contents of
/// `twin/models/`, embedded at build time. See the module docs for what each holds.
pub const ROBOT_FILES: [(&str, &str); 5] = [
    (files::UR3E, include_str!("../models/ur3e/ur3e.xml")),
    (files::UR3E_BODY, include_str!("../models/ur3e/ur3e_body.xml")),
    (files::GRIPPER, include_str!("../models/robotiq_2f85/2f85.xml")),
    (files::GRIPPER_LINKS, include_str!("../models/robotiq_2f85/2f85_links.xml")),
    (files::GRIPPER_FREE, include_str!("../models/robotiq_2f85/2f85_free.xml")),
];

/// Paths of the robot's files relative to the scene file (and, in the repository, to `twin/`).
pub mod files {
    /// The UR3e's default classes and actuators (top level of the scene).
    pub const UR3E: &str = "models/ur3e/ur3e.xml";
    /// The UR3e's bodies, base to flange, with the 2F-85's body on the flange (inside the frame
    /// at the arm's placement).
    pub const UR3E_BODY: &str = "models/ur3e/ur3e_body.xml";
    /// The 2F-85's default classes, tendon, finger coupling and actuator (top level of the scene).
    pub const GRIPPER: &str = "models/robotiq_2f85/2f85.xml";
    /// What the 2F-85's body `gripper` holds (included by [`UR3E_BODY`] and [`GRIPPER_FREE`]).
    pub const GRIPPER_LINKS: &str = "models/robotiq_2f85/2f85_links.xml";
    /// The 2F-85 as a free body (floating mode; inside the frame at the parked pose).
    pub const GRIPPER_FREE: &str = "models/robotiq_2f85/2f85_free.xml";
}

/// The name [`compile`] gives the scene text in MuJoCo's virtual file system.
const SCENE_FILE: &str = "scene.xml";

/// Compiles the scene text `xml` (from [`mjcf`]) with the robot's files of [`ROBOT_FILES`] from
/// memory, and gives every robot geom the contact margin `robot_margin` (m, ≥ 0; see
/// [`ModelOptions::robot_margin`]).
pub fn compile(xml: &str, robot_margin: f64) -> Result<MjModel> {
    let mut vfs = MjVfs::new();
    let vfs_error = |e: MjVfsError| TwinError::Model(format!("MuJoCo's virtual file system: {e}"));
    vfs.add_from_buffer(SCENE_FILE, xml.as_bytes()).map_err(vfs_error)?;
    for (path, text) in ROBOT_FILES {
        vfs.add_from_buffer(path, text.as_bytes()).map_err(vfs_error)?;
    }
    let mut m = MjModel::from_xml_vfs(SCENE_FILE, &vfs).map_err(|e| TwinError::Model(e.to_string()))?;
    set_robot_margin(&mut m, robot_margin)?;
    Ok(m)
}

/// Compiles a scene file written with the robot's files beside it (as `glassgrasp twin export`
/// writes them), from the file system, as MuJoCo's viewer loads it.
pub fn compile_file(path: &Path) -> Result<MjModel> {
    MjModel::from_xml(path).map_err(|e| TwinError::Model(format!("{}: {e}", path.display())))
}

/// Sets the contact margin of every geom of the robot (the bodies under [`names::ARM_BASE`] or
/// a free [`names::GRIPPER_BODY`]) to `margin` (m) and recomputes `body_margin` (the largest
/// margin + gap of each body's geoms), as MuJoCo's compiler would have from a `margin` in the
/// robot's default classes.
fn set_robot_margin(m: &mut MjModel, margin: f64) -> Result<()> {
    if !(margin.is_finite() && margin >= 0.0) {
        return Err(TwinError::invalid("robot margin", format!("{margin} m is not a finite length ≥ 0")));
    }
    if margin == 0.0 {
        return Ok(());
    }
    let roots: Vec<usize> = [names::ARM_BASE, names::GRIPPER_BODY]
        .into_iter()
        .filter_map(|n| m.name_to_id(MjtObjBase::mjOBJ_BODY, n))
        .map(|b| m.body_rootid()[b] as usize)
        .collect();
    if roots.is_empty() {
        return Err(TwinError::Model(format!("neither `{}` nor `{}` is in the model", names::ARM_BASE, names::GRIPPER_BODY)));
    }
    let ngeom = m.ffi().ngeom as usize;
    let body_of: Vec<usize> = m.geom_bodyid().iter().map(|&b| b as usize).collect();
    for (g, &b) in body_of.iter().enumerate() {
        if roots.contains(&(m.body_rootid()[b] as usize)) {
            m.geom_margin_mut()[g] = margin;
        }
    }
    let mut body_margin = vec![0.0; m.ffi().nbody as usize];
    for g in 0..ngeom {
        let b = body_of[g];
        body_margin[b] = f64::max(body_margin[b], m.geom_margin()[g] + m.geom_gap()[g]);
    }
    m.body_margin_mut().copy_from_slice(&body_margin);
    Ok(())
}

/// The MJCF text of the twin for `scene`: the desk, a light, the objects and (arm mode) the
/// `home` keyframe, with the robot included from [`ROBOT_FILES`] (compile it with [`compile`]).
// Long on purpose: the model file from top to bottom, in MJCF's order (compiler, options,
// defaults, assets, world, equality, keyframe), so that it reads as the file it writes.
pub fn mjcf(scene: &ResolvedScene, opts: &ModelOptions) -> Result<String> {
    let mut world = String::new();
    let mut assets = String::new();
    let (sx, sy, th) = (scene.desk.size[0] as f64, scene.desk.size[1] as f64, scene.desk.thickness as f64);
    let _ = writeln!(world, "    <light pos=\"0 0 1.5\" dir=\"0 0 -1\" directional=\"true\"/>");
    let _ = writeln!(
        world,
        "    <geom name=\"{}\" class=\"desk\" type=\"box\" pos=\"0 0 {}\" size=\"{} {} {}\"/>",
        names::DESK,
        f(-0.5 * th),
        f(0.5 * sx),
        f(0.5 * sy),
        f(0.5 * th)
    );
    let mut ids = std::collections::BTreeSet::new();
    for (i, o) in scene.objects.iter().enumerate() {
        if !ids.insert(o.id) {
            return Err(TwinError::invalid(format!("scene object {i}"), format!("id {} is used twice", o.id)));
        }
        let name = names::object_body(o.id);
        let mass = collision::shape_mass(&o.shape);
        let mesh = o.shape.mesh();
        let mp = collision::mass_properties(&mesh, mass)
            .map_err(|e| TwinError::invalid(format!("scene object {} (`{}`)", o.id, o.name), e.to_string()))?;
        let q = o.world_from_object.rotation.as_dquat().normalize();
        let t = o.world_from_object.translation.as_dvec3();
        if !t.is_finite() || !q.is_finite() {
            return Err(TwinError::invalid(format!("scene object {} (`{}`)", o.id, o.name), "pose is not finite"));
        }
        let _ =
            writeln!(world, "    <body name=\"{name}\" pos=\"{}\" quat=\"{} {} {} {}\">", v3(t), f(q.w), f(q.x), f(q.y), f(q.z));
        let _ = writeln!(world, "      <freejoint name=\"{name}\"/>");
        let _ = writeln!(
            world,
            "      <inertial pos=\"{}\" mass=\"{}\" fullinertia=\"{}\"/>",
            v3(mp.com),
            f(mass),
            full_inertia(&mp.inertia)
        );
        let pieces = collision::pieces(&o.shape, opts.decomposition, &o.name)?;
        for (k, p) in pieces.iter().enumerate() {
            write_piece(&mut world, &mut assets, &name, k, p);
        }
        if opts.visual_meshes {
            let verts: Vec<String> = mesh.positions.iter().map(|p| v3(p.as_dvec3())).collect();
            let faces: Vec<String> = mesh.indices.iter().map(|t| format!("{} {} {}", t[0], t[1], t[2])).collect();
            let _ = writeln!(
                assets,
                "    <mesh name=\"{name}_visual\" vertex=\"{}\" face=\"{}\"/>",
                verts.join("  "),
                faces.join("  ")
            );
            let rgba = if o.is_transparent() { "0.75 0.85 0.95 0.35" } else { "0.8 0.5 0.3 1" };
            let _ = writeln!(world, "      <geom class=\"visual\" type=\"mesh\" mesh=\"{name}_visual\" rgba=\"{rgba}\"/>");
        }
        let _ = writeln!(world, "    </body>");
    }
    match opts.mode {
        Mode::Arm => {
            let _ = writeln!(world, "    <frame {}>", pose_attrs(&opts.placement.world_from_base()));
            let _ = writeln!(world, "      <include file=\"{}\"/>", files::UR3E_BODY);
            let _ = writeln!(world, "    </frame>");
        }
        Mode::Floating => {
            // The free gripper (2f85_free.xml) is welded to this mocap body, which the trial
            // moves. Both are parked above the desk.
            let park = "pos=\"0 0 0.6\" quat=\"0 0.707107 0 0.707107\"";
            let _ = writeln!(
                world,
                "    <body name=\"{}\" mocap=\"true\" {park}><site name=\"target\" size=\"0.005\"/></body>",
                names::GRIPPER_TARGET
            );
            let _ = writeln!(world, "    <frame {park}>");
            let _ = writeln!(world, "      <include file=\"{}\"/>", files::GRIPPER_FREE);
            let _ = writeln!(world, "    </frame>");
        }
    }
    let mode = match opts.mode {
        Mode::Arm => "UR3e + Robotiq 2F-85",
        Mode::Floating => "floating Robotiq 2F-85",
    };
    let mut x = String::new();
    let _ = writeln!(x, "<!-- glassgrasp digital twin of scene `{}` (seed {}): {mode}.", scene.name, scene.seed);
    let _ = writeln!(
        x,
        "     Generated by the `twin` crate (twin/src/model.rs, twin/src/collision.rs): the desk, the objects (glass 2500 kg/m³,"
    );
    let _ = writeln!(x, "     boxes 170, cans 900, over their analytic volume; exact convex pieces) and the home keyframe.");
    let _ = writeln!(
        x,
        "     The robot is included from models/ (twin/models/ in the repository, written beside this file by `glassgrasp twin"
    );
    let _ = writeln!(x, "     export`); its files give the sources of its figures. -->");
    if opts.mode == Mode::Arm {
        let _ = writeln!(
            x,
            "<!-- qpos0 is the home pose; the arm's actuators take ctrl = joint target − home (rad), so ctrl 0 holds home. -->"
        );
    }
    let _ = writeln!(x, "<mujoco model=\"glassgrasp_{}\">", scene.name.replace(|c: char| !c.is_ascii_alphanumeric(), "_"));
    let _ = writeln!(x, "  <compiler angle=\"radian\" autolimits=\"true\"/>");
    let _ = writeln!(
        x,
        "  <option timestep=\"0.002\" integrator=\"implicitfast\" cone=\"elliptic\" impratio=\"10\" solver=\"Newton\" iterations=\"100\" ls_iterations=\"50\"/>"
    );
    // The main class comes first: the robot's classes, included below, inherit its contacts.
    let _ = writeln!(x, "  <default>");
    let _ = writeln!(x, "    <geom solref=\"0.004 1\" solimp=\"0.95 0.99 0.001\"/>");
    let _ = writeln!(x, "    <default class=\"object\">");
    let _ = writeln!(
        x,
        "      <geom contype=\"1\" conaffinity=\"3\" group=\"1\" friction=\"0.4 0.005 0.0001\" rgba=\"0.7 0.85 1 0.4\"/>"
    );
    let _ = writeln!(x, "    </default>");
    let _ = writeln!(x, "    <default class=\"desk\">");
    let _ = writeln!(x, "      <geom contype=\"1\" conaffinity=\"3\" friction=\"0.5 0.005 0.0001\" rgba=\"0.6 0.5 0.4 1\"/>");
    let _ = writeln!(x, "    </default>");
    let _ = writeln!(x, "    <default class=\"visual\">");
    let _ = writeln!(x, "      <geom contype=\"0\" conaffinity=\"0\" group=\"2\" mass=\"0\"/>");
    let _ = writeln!(x, "    </default>");
    let _ = writeln!(x, "  </default>");
    if opts.mode == Mode::Arm {
        let _ = writeln!(x, "  <include file=\"{}\"/>", files::UR3E);
    }
    let _ = writeln!(x, "  <include file=\"{}\"/>", files::GRIPPER);
    if !assets.is_empty() {
        let _ = writeln!(x, "  <asset>");
        x.push_str(&assets);
        let _ = writeln!(x, "  </asset>");
    }
    let _ = writeln!(x, "  <worldbody>");
    x.push_str(&world);
    let _ = writeln!(x, "  </worldbody>");
    match opts.mode {
        Mode::Arm => {
            // Home keyframe (= qpos0): objects where the scene puts them, arm at HOME, gripper open.
            let mut qpos = Vec::new();
            for o in &scene.objects {
                let t = o.world_from_object.translation.as_dvec3();
                let q = o.world_from_object.rotation.as_dquat().normalize();
                qpos.extend([t.x, t.y, t.z, q.w, q.x, q.y, q.z]);
            }
            qpos.extend(ur3e::HOME);
            qpos.extend([0.0, 0.0]);
            let ctrl = vec![0.0; 7];
            let join = |v: &[f64]| v.iter().map(|a| f(*a)).collect::<Vec<_>>().join(" ");
            let _ = writeln!(x, "  <keyframe>");
            let _ = writeln!(x, "    <key name=\"home\" qpos=\"{}\" ctrl=\"{}\"/>", join(&qpos), join(&ctrl));
            let _ = writeln!(x, "  </keyframe>");
        }
        Mode::Floating => {
            let _ = writeln!(x, "  <equality>");
            let _ = writeln!(
                x,
                "    <weld body1=\"{}\" body2=\"{}\" solref=\"0.004 1\"/>",
                names::GRIPPER_TARGET,
                names::GRIPPER_BODY
            );
            let _ = writeln!(x, "  </equality>");
        }
    }
    let _ = writeln!(x, "</mujoco>");
    Ok(x)
}
