//! End-to-end tests of the twin: model loading and stepping, resting objects, and the grasp
//! outcomes of issue 3 on a cup whose geometry is known.
use glam::{DVec3, Mat3, Quat, Vec3};
use scenes::glassware::{CylindricalCup, Glassware};
use scenes::{Pose, ResolvedScene, SceneObject, SceneSpec, Shape};
use twin::collision::Decomposition;
use twin::{Grasp, Mode, ModelOptions, Outcome, TrialConfig, Twin};

const CUP: CylindricalCup = CylindricalCup { radius_bottom: 0.031, radius_top: 0.034, height: 0.10, wall: 0.003, base: 0.008 };
const CUP_AT: Vec3 = Vec3::new(0.02, 0.03, 0.0);

fn opts(mode: Mode) -> ModelOptions {
    ModelOptions { mode, ..Default::default() }
}

/// The tiny preset with its objects replaced by one known cylindrical cup (id 1).
fn cup_scene() -> ResolvedScene {
    let mut scene = SceneSpec::load("tiny").unwrap().resolve().unwrap();
    let material = scene.objects.iter().find(|o| o.is_transparent()).unwrap().material.clone();
    scene.objects = vec![SceneObject {
        id: 1,
        name: "cup".into(),
        shape: Shape::Glass { glass: Glassware::CylindricalCup(CUP) },
        material,
        world_from_object: Pose::new(Quat::IDENTITY, CUP_AT),
        liquid: None,
    }];
    scene
}

/// A top-down antipodal grasp on the cup from its true geometry: approach straight down,
/// closing along world y across the diameter, grasp point 15 mm under the rim, fingertips 20 mm
/// past it, width = the outer diameter there.
fn top_down_grasp(offset_x: f32, width: Option<f32>) -> Grasp {
    let x = Vec3::NEG_Z;
    let y = Vec3::Y;
    let z_grasp = CUP.height - 0.015;
    let r = CUP.radius_bottom + (CUP.radius_top - CUP.radius_bottom) * z_grasp / CUP.height;
    Grasp {
        score: 1.0,
        width: width.unwrap_or(2.0 * r),
        height: 0.022,
        depth: 0.02,
        rotation: Mat3::from_cols(x, y, x.cross(y)),
        translation: CUP_AT + Vec3::new(offset_x, 0.0, z_grasp),
        object_id: 1,
        mu_min: 0.1,
        contacts: [Vec3::ZERO; 2],
        contact_normals: [Vec3::ZERO; 2],
    }
}

fn run(twin: &Twin, g: &Grasp) -> twin::TrialResult {
    let mut data = twin.make_data();
    twin.run_trial(&mut data, g, 0, 0).unwrap().0
}

#[test]
fn every_generated_model_loads_and_steps_without_warnings() {
    let tiny = SceneSpec::load("tiny").unwrap().resolve().unwrap();
    let default = SceneSpec::load("default").unwrap().resolve().unwrap();
    let cases = [
        (&tiny, opts(Mode::Arm)),
        (&tiny, opts(Mode::Floating)),
        (&tiny, ModelOptions { decomposition: Decomposition::Vhacd, ..opts(Mode::Arm) }),
        (&default, opts(Mode::Arm)),
        (&default, opts(Mode::Floating)),
        (&default, ModelOptions { visual_meshes: true, ..opts(Mode::Floating) }),
    ];
    for (scene, o) in cases {
        let twin = Twin::new(scene, &o).unwrap();
        let m = twin.model();
        let mut data = twin.make_data();
        data.reset();
        let nu = m.ffi().nu as usize;
        let ctrl0: Vec<f64> = match o.mode {
            // Arm controls are offsets from home (see twin::model): 0 holds home.
            Mode::Arm => vec![0.0; 7],
            Mode::Floating => vec![0.0],
        };
        assert_eq!(ctrl0.len(), nu);
        if o.mode == Mode::Arm {
            data.reset_keyframe(0).unwrap();
        }
        // Small pseudo-random control about the start (counter-based noise, 0.05 rad / 5 mm).
        for s in 0..500u64 {
            for (i, c0) in ctrl0.iter().enumerate() {
                let u = scenes::rng::uniform(11, &[s / 25, i as u64]) as f64 - 0.5;
                data.ctrl_mut()[i] = if i + 1 == nu { 0.02 + 0.01 * u } else { c0 + 0.1 * u };
            }
            data.step();
        }
        assert_eq!(
            Twin::warning_count(&data),
            0,
            "{} {:?}: MuJoCo warnings {:?}",
            scene.name,
            o,
            data.warning().iter().map(|w| w.number).collect::<Vec<_>>()
        );
        assert!(data.qpos().iter().all(|v| v.is_finite()));
    }
}

#[test]
fn objects_left_on_the_desk_stay_put() {
    for preset in ["tiny", "default"] {
        let scene = SceneSpec::load(preset).unwrap().resolve().unwrap();
        let twin = Twin::new(&scene, &opts(Mode::Floating)).unwrap();
        let mut data = twin.make_data();
        data.reset();
        data.forward();
        let start: Vec<[f64; 3]> = (0..scene.objects.len()).map(|k| data.xpos()[twin.object_body_id(k)]).collect();
        for _ in 0..1000 {
            data.step();
        }
        for (k, s) in start.iter().enumerate() {
            let d = (DVec3::from_array(data.xpos()[twin.object_body_id(k)]) - DVec3::from_array(*s)).length();
            assert!(d < 1e-3, "{preset}: object {} moved {d} m in 2 s", scene.objects[k].name);
        }
        assert_eq!(Twin::warning_count(&data), 0);
    }
}

#[test]
fn centred_antipodal_grasp_succeeds_in_both_modes() {
    let scene = cup_scene();
    for mode in [Mode::Floating, Mode::Arm] {
        let twin = Twin::new(&scene, &opts(mode)).unwrap();
        let r = run(&twin, &top_down_grasp(0.0, None));
        assert_eq!(r.outcome, Outcome::Success, "{mode:?}: {r:?}");
        assert!((r.lift_height - 0.1).abs() < 0.02, "{mode:?}: lifted {} m", r.lift_height);
        assert!(r.displacement_before_close < 0.002, "{r:?}");
        // Both pads press with the actuator's force limit (25 N each) once the object is held.
        assert!(r.grip_force > 30.0 && r.grip_force < 60.0, "{r:?}");
        // The pads stop at the cup's diameter (minus a little penetration).
        assert!((r.closed_width - 2.0 * 0.0336).abs() < 0.003, "{r:?}");
    }
}

/// A `TrialConfig` reaches the trial: a 5 cm lift lifts the cup 5 cm in both modes; an invalid
/// config is refused when the twin is built.
#[test]
fn the_trial_config_sets_the_lift() {
    let scene = cup_scene();
    let trial = TrialConfig { lift_height: 0.05, ..TrialConfig::default() };
    for mode in [Mode::Floating, Mode::Arm] {
        let twin = Twin::with_trial_config(&scene, &opts(mode), trial).unwrap();
        assert_eq!(twin.trial_config(), &trial);
        let r = run(&twin, &top_down_grasp(0.0, None));
        assert_eq!(r.outcome, Outcome::Success, "{mode:?}: {r:?}");
        assert!((r.lift_height - 0.05).abs() < 0.01, "{mode:?}: lifted {} m", r.lift_height);
    }
    let bad = TrialConfig { approach_time: -1.0, ..TrialConfig::default() };
    let msg = Twin::with_trial_config(&scene, &opts(Mode::Arm), bad).err().unwrap().to_string();
    assert!(msg.contains("approach_time") && msg.contains("-1"), "{msg}");
}

#[test]
fn grasp_beside_the_cup_is_empty() {
    let scene = cup_scene();
    for mode in [Mode::Floating, Mode::Arm] {
        let twin = Twin::new(&scene, &opts(mode)).unwrap();
        let r = run(&twin, &top_down_grasp(0.05, None));
        assert_eq!(r.outcome, Outcome::Empty, "{mode:?}: {r:?}");
        assert!(r.closed_width < 0.002, "{r:?}");
    }
}

#[test]
fn fingers_through_the_wall_are_a_collision() {
    let scene = cup_scene();
    for mode in [Mode::Floating, Mode::Arm] {
        let twin = Twin::new(&scene, &opts(mode)).unwrap();
        // Opened to 60 mm, the fingers come down on the 64–68 mm wide rim.
        let r = run(&twin, &top_down_grasp(0.0, Some(0.05)));
        assert_eq!(r.outcome, Outcome::Collision, "{mode:?}: {r:?}");
        assert_eq!(r.collided_with.as_deref(), Some("object_1"));
    }
}

#[test]
fn grasp_out_of_reach_is_unreachable() {
    let scene = cup_scene();
    let twin = Twin::new(&scene, &opts(Mode::Arm)).unwrap();
    let mut g = top_down_grasp(0.0, None);
    g.translation = Vec3::new(0.9, 0.0, 0.1);
    let r = run(&twin, &g);
    assert_eq!(r.outcome, Outcome::Unreachable);
    assert_eq!(r.steps, 0);
}

#[test]
fn trials_are_deterministic_and_parallel_matches_serial() {
    let scene = cup_scene();
    let twin = Twin::new(&scene, &opts(Mode::Floating)).unwrap();
    let grasps = [top_down_grasp(0.0, None), top_down_grasp(0.05, None), top_down_grasp(0.0, None)];
    let par = twin.run_all(&grasps, 0).unwrap();
    let serial: Vec<_> =
        grasps.iter().enumerate().map(|(i, g)| twin.run_trial(&mut twin.make_data(), g, i, 0).unwrap().0).collect();
    for (p, s) in par.iter().zip(&serial) {
        assert_eq!(&p.0, s);
    }
    // The same grasp gives the same result whatever ran before it on that thread.
    let mut third = par[2].0.clone();
    third.grasp_index = 0;
    assert_eq!(par[0].0, third);
}

#[test]
fn bad_inputs_give_clear_errors() {
    let scene = cup_scene();
    let twin = Twin::new(&scene, &opts(Mode::Floating)).unwrap();
    let mut g = top_down_grasp(0.0, None);
    g.object_id = 7;
    let msg = twin.run_all(&[g], 0).unwrap_err().to_string();
    assert!(msg.contains("object id 7") && msg.contains("[1]"), "{msg}");
    // A scene file with a missing field names the file and the field.
    let dir = std::env::temp_dir().join(format!("twin-bad-scene-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("scene.json");
    std::fs::write(&p, r#"{"format_version": 1, "name": "x"}"#).unwrap();
    let msg = ResolvedScene::load(&p).unwrap_err().to_string();
    assert!(msg.contains("scene.json") && msg.contains("missing field"), "{msg}");
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn the_arm_model_rests_at_qpos0_with_zero_controls() {
    // MuJoCo's viewer opens a model at qpos0 with every control 0: the arm must hold home clear
    // of the objects, and nothing may move.
    let scene = SceneSpec::load("default").unwrap().resolve().unwrap();
    let twin = Twin::new(&scene, &opts(Mode::Arm)).unwrap();
    let mut data = twin.make_data();
    data.reset();
    assert!(data.ctrl().iter().all(|&c| c == 0.0));
    data.forward();
    let start: Vec<f64> = data.xpos().iter().flatten().copied().collect();
    for _ in 0..1000 {
        data.step();
    }
    let moved = data.xpos().iter().flatten().zip(&start).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    assert!(moved < 1e-4, "a body moved {moved} m in 2 s from qpos0");
    // qpos0 is the home pose: the flange where the DH chain puts it at HOME.
    let wfb = twin.world_from_base();
    let flange = wfb * twin::ur3e::forward(&twin::ur3e::HOME);
    let site = twin.model().name_to_id(mujoco_rs::prelude::MjtObjBase::mjOBJ_SITE, "tcp").unwrap();
    let tcp = DVec3::from_array(data.site_xpos()[site]);
    let tip_axis = flange.z_axis.truncate();
    let expected = flange.w_axis.truncate() + tip_axis * (twin::gripper::TIP_X - 0.5 * twin::gripper::PAD_LENGTH);
    assert!((tcp - expected).length() < 1e-6, "tcp {tcp} vs DH {expected}");
}

#[test]
fn a_recorded_arm_trial_replays_bit_for_bit_from_its_controls() {
    let scene = cup_scene();
    let twin = Twin::new(&scene, &opts(Mode::Arm)).unwrap();
    let (result, traj) = twin.run_trial(&mut twin.make_data(), &top_down_grasp(0.0, None), 0, 1).unwrap();
    assert_eq!(result.outcome, Outcome::Success);
    let traj = traj.unwrap();
    assert_eq!(traj.frames.len(), result.steps + 1);
    // Replay on a fresh MjData of the exported model text, as MuJoCo's Python bindings would.
    let model = twin::model::compile(twin.xml(), 0.0).unwrap();
    let mut data = model.make_data();
    let f0 = &traj.frames[0];
    data.qpos_mut().copy_from_slice(&f0.qpos);
    data.qvel_mut().copy_from_slice(&f0.qvel);
    data.ctrl_mut().copy_from_slice(&f0.ctrl);
    data.forward();
    for f in &traj.frames[1..] {
        data.ctrl_mut().copy_from_slice(&f.ctrl);
        data.step();
    }
    let last = traj.frames.last().unwrap();
    assert_eq!(data.qpos(), &last.qpos[..]);
    assert_eq!(data.qvel(), &last.qvel[..]);
}

#[test]
fn a_neighbour_between_home_and_the_grasp_is_never_touched() {
    // A tall box stands between the arm's home and the cup: the planned transit must pass it
    // without touching it.
    let mut scene = cup_scene();
    let mut boxy = tall_box();
    boxy.world_from_object = Pose::new(Quat::IDENTITY, Vec3::new(-0.07, 0.03, 0.0));
    scene.objects.push(boxy);
    let twin = Twin::new(&scene, &opts(Mode::Arm)).unwrap();
    let r = run(&twin, &top_down_grasp(0.0, None));
    assert_eq!(r.outcome, Outcome::Success, "{r:?}");
    assert!(r.displacement_before_close < 0.002, "{r:?}");
    // Floating mode: a gripper whose pre-grasp pose lies inside the box is never simulated.
    let floating = Twin::new(&scene, &opts(Mode::Floating)).unwrap();
    // Approach along +x, 2 cm open, to a point beside the cup: 10 cm back the fingers are
    // inside the box.
    let mut g = top_down_grasp(0.0, Some(0.02));
    g.translation = Vec3::new(0.03, 0.03, 0.08);
    g.rotation = Mat3::IDENTITY;
    let r = run(&floating, &g);
    assert_eq!(r.outcome, Outcome::TransitCollision, "{r:?}");
    assert_eq!(r.steps, 0);
    assert_eq!(r.collided_with.as_deref(), Some("object_2"));
}

/// Issue 17: a grasp the grasp stage passes as executable (the swept 2F-85 against the cloud
/// and the desk plane) meets no collision on its approach in the twin, on a scene where the
/// check matters: a tall box 15 mm beside the cup blocks approaches the cup alone allows, and
/// most of the grasps the check refuses there do collide.
#[test]
fn grasps_the_grasp_stage_passes_do_not_collide_in_the_twin() {
    use pipeline::grasp::{self, GraspConfig, GraspScene};
    let mut scene = cup_scene();
    let mut boxy = tall_box();
    let gap = 0.015;
    boxy.world_from_object = Pose::new(Quat::IDENTITY, CUP_AT + Vec3::new(CUP.radius_top + gap + 0.03, 0.0, 0.0));
    scene.objects.push(boxy);
    let cloud = |o: &SceneObject, seed| {
        let (points, normals) = o.world_mesh().sample_surface(4000, seed).into_iter().unzip();
        pipeline::PointCloud { points, normals, colors: Vec::new() }
    };
    let (cup, block) = (cloud(&scene.objects[0], 1), cloud(&scene.objects[1], 2));
    let none = pipeline::PointCloud::default();
    let alone = GraspScene::new(&[(1, &cup)], &none).unwrap().with_support(Vec3::Z, 0.0).unwrap();
    let crowded = GraspScene::new(&[(1, &cup), (2, &block)], &none).unwrap().with_support(Vec3::Z, 0.0).unwrap();
    let cfg = GraspConfig { seeds_per_object: 16, top_k: 40, ..GraspConfig::default() };
    let candidates = grasp::predict(&alone, &cfg).unwrap().grasps;
    let (pass, refused): (Vec<_>, Vec<_>) = candidates.iter().partition(|g| grasp::executable(&crowded, g, &cfg));
    assert!(pass.len() >= 5 && refused.len() >= 5, "{} pass, {} refused", pass.len(), refused.len());
    let twin = Twin::new(&scene, &opts(Mode::Floating)).unwrap();
    let outcome = |g: &Grasp| run(&twin, g);
    for g in &pass {
        let r = outcome(g);
        assert!(!matches!(r.outcome, Outcome::Collision | Outcome::TransitCollision), "{g:?}: {r:?}");
    }
    let collided =
        refused.iter().filter(|g| matches!(outcome(g).outcome, Outcome::Collision | Outcome::TransitCollision)).count();
    assert!(2 * collided >= refused.len(), "only {collided} of {} refused grasps collide", refused.len());
}

/// A 6 × 6 × 16 cm box (id 2) with the tiny preset's box material.
fn tall_box() -> SceneObject {
    let tiny = SceneSpec::load("tiny").unwrap().resolve().unwrap();
    let mut b = tiny.objects.iter().find(|o| !o.is_transparent()).unwrap().clone();
    b.id = 2;
    b.name = "box".into();
    b.shape = Shape::Box { half_extents: Vec3::new(0.03, 0.03, 0.08) };
    b
}
