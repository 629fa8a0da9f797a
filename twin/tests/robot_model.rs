//! The robot's MJCF files (`twin/models/`): they parse, the generated scene includes them and
//! writes no robot element itself, the compiled arm's kinematics are the UR3e's DH chain, and the
//! figures the simulation code keeps in Rust (joint limits, home, stroke, the 2F-85's geometry
//! shared with the grasp stage) are the ones in the files.
use glam::{DMat3, DMat4, DVec3};
use mujoco_rs::prelude::*;
use scenes::SceneSpec;
use twin::model::{self, ROBOT_FILES, names};
use twin::{ArmPlacement, Mode, ModelOptions, gripper as g, ur3e};

fn tiny() -> scenes::ResolvedScene {
    SceneSpec::load("tiny").unwrap().resolve().unwrap()
}

fn compiled(mode: Mode, placement: ArmPlacement) -> (String, MjModel) {
    let xml = model::mjcf(&tiny(), &ModelOptions { mode, placement, ..Default::default() }).unwrap();
    let m = model::compile(&xml, 0.0).unwrap();
    (xml, m)
}

fn id(m: &MjModel, kind: MjtObjBase, name: &str) -> usize {
    m.name_to_id(kind, name).unwrap_or_else(|| panic!("`{name}` missing"))
}

/// `world_from_body` of body `b` after the kinematics.
fn body_pose(data: &MjData<&MjModel>, b: usize) -> DMat4 {
    let r = data.xmat()[b];
    // xmat is row-major.
    let rot = DMat3::from_cols_array(&[r[0], r[3], r[6], r[1], r[4], r[7], r[2], r[5], r[8]]);
    DMat4::from_mat3_translation(rot, DVec3::from_array(data.xpos()[b]))
}

fn max_abs_diff(a: &DMat4, b: &DMat4) -> f64 {
    a.to_cols_array().iter().zip(b.to_cols_array().iter()).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
}

#[test]
fn the_compiled_arm_follows_the_dh_chain() {
    // mj_kinematics of the compiled model against twin::ur3e's DH forward kinematics: every link
    // body's origin is its DH frame's (frame i−1 origin for link i, the joint rotates about z),
    // and the gripper body is the flange followed by the 2F-85's mount, at several
    // configurations and two placements.
    let placements = [ArmPlacement::default(), ArmPlacement { position: DVec3::new(-0.2, 0.15, 0.03), yaw: 2.2 }];
    let configurations: [[f64; 6]; 5] = [
        ur3e::HOME,
        [0.0; 6],
        [0.3, -1.7, 2.0, -1.4, -1.3, 0.4],
        [-2.5, -0.6, -1.9, 3.0, 0.7, -4.0],
        [5.0, -5.5, 2.9, -0.2, 6.0, 1.1],
    ];
    for placement in placements {
        let (_, m) = compiled(Mode::Arm, placement);
        let mut data = m.make_data();
        let wfb = placement.world_from_base();
        let qadr: Vec<usize> =
            names::ARM_JOINTS.iter().map(|n| m.jnt_qposadr()[id(&m, MjtObjBase::mjOBJ_JOINT, n)] as usize).collect();
        let links: Vec<usize> = (1..=6).map(|i| id(&m, MjtObjBase::mjOBJ_BODY, &format!("link_{i}"))).collect();
        let gripper = id(&m, MjtObjBase::mjOBJ_BODY, names::GRIPPER_BODY);
        let tcp = id(&m, MjtObjBase::mjOBJ_SITE, "tcp");
        for q in &configurations {
            for i in 0..6 {
                data.qpos_mut()[qadr[i]] = q[i];
            }
            data.kinematics();
            let frames = ur3e::forward_frames(q);
            for i in 1..6 {
                let expected = wfb.transform_point3(frames[i - 1].w_axis.truncate());
                let got = DVec3::from_array(data.xpos()[links[i]]);
                assert!((got - expected).length() < 1e-6, "link_{} at q = {q:?}: {got} vs DH {expected}", i + 1);
            }
            let expected = wfb * ur3e::forward(q) * g::FLANGE_FROM_GRIPPER;
            let err = max_abs_diff(&body_pose(&data, gripper), &expected);
            assert!(err < 1e-6, "gripper pose at q = {q:?} differs from the DH chain's by {err}");
            let site = DVec3::from_array(data.site_xpos()[tcp]);
            let tip = expected.transform_point3(DVec3::new(g::TIP_X - 0.5 * g::PAD_LENGTH, 0.0, 0.0));
            assert!((site - tip).length() < 1e-6, "tcp {site} vs {tip}");
        }
    }
}

#[test]
fn the_robot_files_carry_the_figures_the_simulation_code_uses() {
    let (_, m) = compiled(Mode::Arm, ArmPlacement::default());
    // Written to 6 decimals in the files.
    let close = |a: f64, b: f64, what: &str| assert!((a - b).abs() < 1e-6, "{what}: model {a} vs Rust {b}");
    for (i, n) in names::ARM_JOINTS.iter().enumerate() {
        let j = id(&m, MjtObjBase::mjOBJ_JOINT, n);
        let [lo, hi] = m.jnt_range()[j];
        close(lo, ur3e::JOINT_LIMITS[i][0], &format!("{n} lower limit"));
        close(hi, ur3e::JOINT_LIMITS[i][1], &format!("{n} upper limit"));
        // qpos0 is the home pose, and ctrl is the offset from home: ctrl 0 holds it.
        close(m.qpos0()[m.jnt_qposadr()[j] as usize], ur3e::HOME[i], &format!("{n} qpos0"));
        let a = id(&m, MjtObjBase::mjOBJ_ACTUATOR, n);
        let kp = m.actuator_gainprm()[a][0];
        let bias = m.actuator_biasprm()[a];
        close(bias[1], -kp, &format!("{n} position servo"));
        close(bias[0], kp * ur3e::HOME[i], &format!("{n} bias at home"));
        let [clo, chi] = m.actuator_ctrlrange()[a];
        close(clo, ur3e::JOINT_LIMITS[i][0] - ur3e::HOME[i], &format!("{n} ctrl lower"));
        close(chi, ur3e::JOINT_LIMITS[i][1] - ur3e::HOME[i], &format!("{n} ctrl upper"));
    }
    // The gripper's stroke and closing range.
    for n in names::FINGERS {
        let j = id(&m, MjtObjBase::mjOBJ_JOINT, n);
        assert_eq!(m.jnt_range()[j], [0.0, 0.5 * g::STROKE], "{n} travel");
    }
    let grip = id(&m, MjtObjBase::mjOBJ_ACTUATOR, names::GRIPPER_ACTUATOR);
    assert_eq!(m.actuator_ctrlrange()[grip], [0.0, g::STROKE]);
    assert_eq!(g::closure_for_width(0.0), g::STROKE);
    // The 2F-85's geometry is the grasp stage's (pipeline::grasp::robotiq, re-exported by
    // twin::gripper), in the gripper's frame (the finger bodies sit at ∓stroke/2 along y).
    let geom = |n: &str| {
        let k = id(&m, MjtObjBase::mjOBJ_GEOM, n);
        (DVec3::from_array(m.geom_pos()[k]), DVec3::from_array(m.geom_size()[k]))
    };
    let near = |a: DVec3, b: DVec3, what: &str| assert!((a - b).length() < 1e-9, "{what}: model {a} vs Rust {b}");
    let (pos, size) = geom("gripper_base");
    near(pos, DVec3::new(0.5 * g::BASE_LENGTH, 0.0, 0.0), "base centre");
    near(DVec3::new(size.x, size.y, 0.0), DVec3::new(g::BASE_RADIUS, 0.5 * g::BASE_LENGTH, 0.0), "base radius, half length");
    let (pos, size) = geom("gripper_palm");
    near(pos, DVec3::new(g::PALM_X - g::PALM_HALF[0], 0.0, 0.0), "palm centre");
    near(size, DVec3::from_array(g::PALM_HALF), "palm half extents");
    for (k, side) in [-1.0, 1.0].into_iter().enumerate() {
        let finger = names::FINGERS[k];
        let b = id(&m, MjtObjBase::mjOBJ_BODY, &format!("{finger}_link"));
        near(DVec3::from_array(m.body_pos()[b]), DVec3::new(0.0, side * 0.5 * g::STROKE, 0.0), "finger at open");
        let (pos, size) = geom(names::PADS[k]);
        near(pos, DVec3::new(g::TIP_X - 0.5 * g::PAD_LENGTH, side * 0.5 * g::PAD_THICKNESS, 0.0), "pad centre");
        near(size, 0.5 * DVec3::new(g::PAD_LENGTH, g::PAD_THICKNESS, g::PAD_WIDTH), "pad half extents");
        let (pos, size) = geom(&format!("{finger}_body"));
        let len = g::TIP_X - g::PALM_X;
        near(
            pos,
            DVec3::new(g::PALM_X + 0.5 * len, side * (g::PAD_THICKNESS + 0.5 * g::FINGER_THICKNESS), 0.0),
            "finger link centre",
        );
        near(size, 0.5 * DVec3::new(len, g::FINGER_THICKNESS, g::PAD_WIDTH), "finger link half extents");
    }
    let tcp = id(&m, MjtObjBase::mjOBJ_SITE, "tcp");
    near(DVec3::from_array(m.site_pos()[tcp]), DVec3::new(g::TIP_X - 0.5 * g::PAD_LENGTH, 0.0, 0.0), "tcp");
}

/// The names of the bodies, joints and geoms of the robot in `m` (those under the arm's base
/// or the free gripper).
fn robot_names(m: &MjModel) -> Vec<(MjtObjBase, String)> {
    let roots: Vec<usize> = [names::ARM_BASE, names::GRIPPER_BODY]
        .into_iter()
        .filter_map(|n| m.name_to_id(MjtObjBase::mjOBJ_BODY, n))
        .map(|b| m.body_rootid()[b] as usize)
        .collect();
    let in_robot = |b: usize| roots.contains(&(m.body_rootid()[b] as usize));
    let mut out = Vec::new();
    for b in 0..m.ffi().nbody as usize {
        if in_robot(b) {
            out.push((MjtObjBase::mjOBJ_BODY, m.id_to_name(MjtObjBase::mjOBJ_BODY, b).unwrap_or_default().to_string()));
        }
    }
    for j in 0..m.ffi().njnt as usize {
        if in_robot(m.jnt_bodyid()[j] as usize) {
            out.push((MjtObjBase::mjOBJ_JOINT, m.id_to_name(MjtObjBase::mjOBJ_JOINT, j).unwrap_or_default().to_string()));
        }
    }
    for k in 0..m.ffi().ngeom as usize {
        if in_robot(m.geom_bodyid()[k] as usize) {
            out.push((MjtObjBase::mjOBJ_GEOM, m.id_to_name(MjtObjBase::mjOBJ_GEOM, k).unwrap_or_default().to_string()));
        }
    }
    out
}

#[test]
fn the_generated_scene_includes_the_robot_and_writes_none_of_it() {
    for mode in [Mode::Arm, Mode::Floating] {
        let (xml, m) = compiled(mode, ArmPlacement::default());
        let robot = robot_names(&m);
        assert!(robot.len() > 10, "{mode:?}: {robot:?}");
        for (_, n) in &robot {
            assert!(!xml.contains(&format!("name=\"{n}\"")), "{mode:?}: the scene text writes robot element `{n}`");
        }
        for tag in ["<joint", "<tendon", "<actuator", "<general", "<position", "class=\"ur3e", "class=\"2f85"] {
            assert!(!xml.contains(tag), "{mode:?}: the scene text has `{tag}`");
        }
        let includes: Vec<&str> = xml.lines().filter_map(|l| l.trim().strip_prefix("<include file=\"")).collect();
        let expected: &[&str] = match mode {
            Mode::Arm => &[model::files::UR3E, model::files::GRIPPER, model::files::UR3E_BODY],
            Mode::Floating => &[model::files::GRIPPER, model::files::GRIPPER_FREE],
        };
        assert_eq!(includes, expected.iter().map(|p| format!("{p}\"/>")).collect::<Vec<_>>(), "{mode:?}");
        // Every name the simulation code looks up is there.
        for n in names::FINGERS {
            id(&m, MjtObjBase::mjOBJ_JOINT, n);
        }
        for n in names::PADS {
            id(&m, MjtObjBase::mjOBJ_GEOM, n);
        }
        id(&m, MjtObjBase::mjOBJ_ACTUATOR, names::GRIPPER_ACTUATOR);
        id(&m, MjtObjBase::mjOBJ_BODY, names::GRIPPER_BODY);
        match mode {
            Mode::Arm => {
                id(&m, MjtObjBase::mjOBJ_BODY, names::ARM_BASE);
                for n in names::ARM_JOINTS {
                    id(&m, MjtObjBase::mjOBJ_JOINT, n);
                    id(&m, MjtObjBase::mjOBJ_ACTUATOR, n);
                }
            }
            Mode::Floating => {
                id(&m, MjtObjBase::mjOBJ_BODY, names::GRIPPER_TARGET);
                id(&m, MjtObjBase::mjOBJ_JOINT, names::GRIPPER_BODY);
            }
        }
    }
}

#[test]
fn the_shipped_robot_files_parse_on_their_own_and_are_the_embedded_ones() {
    // The folder holds exactly the embedded files, byte for byte.
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut on_disk = Vec::new();
    for dir in std::fs::read_dir(root.join("models")).unwrap() {
        for f in std::fs::read_dir(dir.unwrap().path()).unwrap() {
            on_disk.push(f.unwrap().path().strip_prefix(root).unwrap().to_string_lossy().replace('\\', "/"));
        }
    }
    on_disk.sort();
    let mut embedded: Vec<String> = ROBOT_FILES.iter().map(|(p, _)| p.to_string()).collect();
    embedded.sort();
    assert_eq!(on_disk, embedded);
    for (p, text) in ROBOT_FILES {
        assert_eq!(std::fs::read_to_string(root.join(p)).unwrap(), text, "{p}");
    }
    // Each robot alone, in a bare model with the scene's compiler settings, from the folder on
    // disk (as MuJoCo's viewer resolves the includes: against the top-level file's folder).
    let bare = |top: &[&str], body: &str| {
        let includes: String = top.iter().map(|f| format!("<include file=\"{f}\"/>")).collect();
        format!(
            "<mujoco><compiler angle=\"radian\" autolimits=\"true\"/>{includes}<worldbody><include file=\"{body}\"/></worldbody></mujoco>"
        )
    };
    let dir = std::env::temp_dir().join(format!("twin-robot-files-{}", std::process::id()));
    for (rel, text) in ROBOT_FILES {
        let p = dir.join(rel);
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(p, text).unwrap();
    }
    for (name, xml, nu, nq) in [
        ("arm", bare(&[model::files::UR3E, model::files::GRIPPER], model::files::UR3E_BODY), 7, 8),
        ("gripper", bare(&[model::files::GRIPPER], model::files::GRIPPER_FREE), 1, 9),
    ] {
        let path = dir.join(format!("{name}.xml"));
        std::fs::write(&path, xml).unwrap();
        let m = model::compile_file(&path).unwrap();
        assert_eq!((m.ffi().nu, m.ffi().nq), (nu, nq), "{name}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn an_exported_scene_loads_from_disk_as_the_embedded_one() {
    // `twin export`'s layout: the scene with the robot's files beside it, loaded as the viewer
    // loads it, compiles to the model the twin simulates.
    let dir = std::env::temp_dir().join(format!("twin-export-layout-{}", std::process::id()));
    for mode in [Mode::Arm, Mode::Floating] {
        let (xml, m) = compiled(mode, ArmPlacement::default());
        for (rel, text) in ROBOT_FILES {
            let p = dir.join(rel);
            std::fs::create_dir_all(p.parent().unwrap()).unwrap();
            std::fs::write(p, text).unwrap();
        }
        let scene = dir.join("scene.xml");
        std::fs::write(&scene, &xml).unwrap();
        let d = model::compile_file(&scene).unwrap();
        assert_eq!(
            (d.ffi().nbody, d.ffi().ngeom, d.ffi().nq, d.ffi().nu),
            (m.ffi().nbody, m.ffi().ngeom, m.ffi().nq, m.ffi().nu)
        );
        assert_eq!(d.body_pos(), m.body_pos());
        assert_eq!(d.geom_size(), m.geom_size());
        assert_eq!(d.body_inertia(), m.body_inertia());
        assert_eq!(d.actuator_gainprm(), m.actuator_gainprm());
        assert_eq!(d.signature(), m.signature(), "{mode:?}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_robot_margin_is_set_on_every_robot_geom_and_only_there() {
    for mode in [Mode::Arm, Mode::Floating] {
        let xml = model::mjcf(&tiny(), &ModelOptions { mode, ..Default::default() }).unwrap();
        let plain = model::compile(&xml, 0.0).unwrap();
        let m = model::compile(&xml, 0.012).unwrap();
        let robot: Vec<String> =
            robot_names(&m).into_iter().filter(|(k, _)| *k == MjtObjBase::mjOBJ_GEOM).map(|(_, n)| n).collect();
        for k in 0..m.ffi().ngeom as usize {
            let n = m.id_to_name(MjtObjBase::mjOBJ_GEOM, k).unwrap_or_default().to_string();
            let expected = if robot.contains(&n) { 0.012 } else { 0.0 };
            assert_eq!(m.geom_margin()[k], expected, "{mode:?} geom `{n}`");
            assert_eq!(plain.geom_margin()[k], 0.0);
        }
        for b in 0..m.ffi().nbody as usize {
            let has_robot_geom = (0..m.ffi().ngeom as usize).any(|k| {
                m.geom_bodyid()[k] as usize == b
                    && robot.contains(&m.id_to_name(MjtObjBase::mjOBJ_GEOM, k).unwrap_or_default().to_string())
            });
            assert_eq!(m.body_margin()[b], if has_robot_geom { 0.012 } else { 0.0 }, "{mode:?} body {b}");
        }
        assert!(model::compile(&xml, -0.01).is_err());
        assert!(model::compile(&xml, f64::NAN).is_err());
    }
}
