//! Bad input never passes: specs with non-finite numbers, `scene.json` files a command could not
//! use, unknown scene arguments; and every seed of the presets gives a scene that reads back.
use glam::{Quat, Vec3};
use scenes::spec::PRESETS;
use scenes::{ResolvedScene, SceneError, SceneSpec, Shape, load_scene};
use std::path::{Path, PathBuf};

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("gg-scene-input-{name}-{}", std::process::id()));
    std::fs::remove_dir_all(&d).ok();
    d
}

const TINY_SPEC: &str = include_str!("../presets/tiny.toml");

fn spec_error(edit: &str, with: &str) -> String {
    assert!(TINY_SPEC.contains(edit), "the tiny preset has no `{edit}`");
    let text = TINY_SPEC.replacen(edit, with, 1);
    SceneSpec::from_toml(&text, Path::new("t.toml")).unwrap_err().to_string()
}

#[test]
fn non_finite_numbers_in_a_spec_are_rejected_naming_the_field() {
    let e = spec_error("kind = \"box\"\n", "kind = \"box\"\nyaw_deg = nan\n");
    assert!(e.contains("objects[1].yaw_deg") && e.contains("NaN"), "{e}");
    let e = spec_error("centre = [0.1, -0.1, 0.9]", "centre = [nan, -0.1, 0.9]");
    assert!(e.contains("lights[0].centre[0]"), "{e}");
    let e = spec_error("centre = [0.1, -0.1, 0.9]", "centre = [0.1, inf, 0.9]");
    assert!(e.contains("lights[0].centre[1]"), "{e}");
    let e = spec_error("target = [0.0, 0.0, 0.04]", "target = [0.0, nan, 0.04]");
    assert!(e.contains("rigs.panoramic.target[1]"), "{e}");
    let e = spec_error(
        "thickness = 0.02\n",
        "thickness = 0.02\ntexture = { type = \"checker\", a = [0.5, 0.5, 0.5], b = [nan, 0.1, 0.1], size = 0.01 }\n",
    );
    assert!(e.contains("desk.texture.b[0]"), "{e}");
    let e = spec_error("zenith = [0.55, 0.6, 0.68]", "zenith = [0.55, nan, 0.68]");
    assert!(e.contains("environment.zenith[1]"), "{e}");
}

#[test]
fn every_preset_resolves_saves_and_loads_back_for_many_seeds() {
    for (name, _) in PRESETS {
        for seed in (0..6).chain([125, 133, 181, 235, 258, 270]) {
            let scene = load_scene(name, Some(seed)).unwrap_or_else(|e| panic!("{name} seed {seed}: {e}"));
            scene.validate().unwrap_or_else(|e| panic!("{name} seed {seed}: {e}"));
            let dir = scratch(&format!("{name}-{seed}"));
            scene.export(&dir).unwrap();
            let back = ResolvedScene::load(&dir.join("scene.json")).unwrap_or_else(|e| panic!("{name} seed {seed}: {e}"));
            assert!(back == scene, "{name} seed {seed}: the scene read back differs");
            std::fs::remove_dir_all(dir).ok();
        }
    }
}

/// FNV-1a of the bytes, to compare `scene.json` files with the ones written before a change.
fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, b| (h ^ *b as u64).wrapping_mul(0x100_0000_01b3))
}

#[test]
fn seeds_that_placed_before_give_the_same_scene_json_byte_for_byte() {
    // FNV-1a of `glassgrasp scene --scene default --seed N` before layouts were retried, when the
    // preset's `render.max_depth` was 24 (the layout is what the hashes guard).
    for (seed, hash) in BEFORE_LAYOUT_RETRIES {
        let mut scene = load_scene("default", Some(seed)).unwrap();
        scene.render.max_depth = 24;
        let json = serde_json::to_string_pretty(&scene).unwrap();
        assert_eq!(fnv1a(json.as_bytes()), hash, "seed {seed} changed");
    }
}

#[test]
fn seeds_whose_first_layout_fails_are_laid_out_again() {
    for seed in [125, 133, 181, 235, 258, 270] {
        let scene = load_scene("default", Some(seed)).unwrap_or_else(|e| panic!("seed {seed}: {e}"));
        assert_eq!(scene.objects.len(), 6, "seed {seed}");
        assert!(scene == load_scene("default", Some(seed)).unwrap(), "seed {seed}: not deterministic");
    }
    // A desk that really is too crowded still fails, naming what to change.
    let text = "name = \"c\"\nseed = 1\n[layout]\narea = [0.05, 0.05]\nattempts = 20\n[[objects]]\nkind = \"mug\"\ncount = 4\n";
    let e = SceneSpec::from_toml(text, Path::new("c.toml")).unwrap().resolve().unwrap_err();
    assert!(matches!(e, SceneError::Placement { rounds: 16, .. }), "{e}");
    assert!(e.to_string().contains("layout.area"), "{e}");
}

fn tiny() -> ResolvedScene {
    load_scene("tiny", None).unwrap()
}

/// Writes `scene` as a `scene.json` and loads it back; the error's text.
fn load_error(scene: &ResolvedScene) -> String {
    let dir = scratch("bad");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("scene.json");
    std::fs::write(&path, serde_json::to_string_pretty(scene).unwrap()).unwrap();
    let e = ResolvedScene::load(&path).unwrap_err().to_string();
    assert!(e.contains(&path.display().to_string()), "the error must name the file: {e}");
    std::fs::remove_dir_all(dir).ok();
    e
}

fn glass_index(s: &ResolvedScene) -> usize {
    s.objects.iter().position(|o| o.is_transparent()).unwrap()
}

#[test]
fn a_scene_json_a_command_could_not_use_is_rejected_naming_the_field() {
    let ok = tiny();
    let g = glass_index(&ok);
    let b = ok.objects.iter().position(|o| matches!(o.shape, Shape::Box { .. })).unwrap();

    let mut s = ok.clone();
    if let Shape::Glass { glass: scenes::Glassware::CylindricalCup(c) } = &mut s.objects[g].shape {
        c.wall = 2.0 * c.radius_bottom;
    }
    let e = load_error(&s);
    assert!(e.contains(&format!("objects[{g}] (cylindrical_cup_0).shape.wall")), "{e}");

    let mut s = ok.clone();
    s.objects[b].shape = Shape::Box { half_extents: Vec3::new(0.03, 0.0, 0.03) };
    let e = load_error(&s);
    assert!(e.contains(&format!("objects[{b}] (box_0).shape.half_extents[1]")), "{e}");

    let mut s = ok.clone();
    s.objects[b].world_from_object.rotation = Quat::from_xyzw(0.0, 0.0, 0.0, 0.0);
    let e = load_error(&s);
    assert!(e.contains("world_from_object.rotation") && e.contains("norm"), "{e}");

    let mut s = ok.clone();
    s.objects[b].id = s.objects[g].id;
    let e = load_error(&s);
    assert!(e.contains(".id") && e.contains("also the id"), "{e}");

    let mut s = ok.clone();
    s.objects[b].name = s.objects[g].name.clone();
    let e = load_error(&s);
    assert!(e.contains(".name") && e.contains("also the name"), "{e}");

    let mut s = ok.clone();
    s.objects[b].world_from_object.translation = s.objects[g].world_from_object.translation + Vec3::new(0.01, 0.0, 0.0);
    let e = load_error(&s);
    assert!(e.contains("overlaps `cylindrical_cup_0`") || e.contains("overlaps `box_0`"), "{e}");

    let mut s = ok.clone();
    s.objects[g].world_from_object.translation.z = -0.03;
    let e = load_error(&s);
    assert!(e.contains("must stand on the desk"), "{e}");

    let mut s = ok.clone();
    s.objects[b].world_from_object.rotation = Quat::from_rotation_x(0.5);
    let e = load_error(&s);
    assert!(e.contains("objects[1] (box_0)") || e.contains(&format!("objects[{b}] (box_0)")), "{e}");
    assert!(e.contains("must stand on the desk"), "a tilted box dips below the desk: {e}");

    let mut s = ok.clone();
    s.lights[0].edge_u = Vec3::ZERO;
    let e = load_error(&s);
    assert!(e.contains("lights[0].edge_u"), "{e}");

    let mut s = ok.clone();
    s.rigs[0].cameras[1].width = 0;
    let e = load_error(&s);
    assert!(e.contains("rigs[0] (panoramic).cameras[1].width"), "{e}");

    let mut s = ok.clone();
    s.rigs[0].cameras[1].name = "../escape".into();
    let e = load_error(&s);
    assert!(e.contains("cameras[1].name") && e.contains("names a file"), "{e}");

    let mut s = ok.clone();
    s.render.spp = 4_000_000_000;
    let e = load_error(&s);
    assert!(e.contains("render.spp") && e.contains("65536"), "{e}");

    let mut s = ok.clone();
    s.format_version = 99;
    let e = load_error(&s);
    assert!(e.contains("format_version 99") && e.contains("reads scene.json format_version 1"), "{e}");
    assert!(!e.contains("Some("), "{e}");
}

#[test]
fn a_non_finite_number_in_a_scene_json_is_an_error_not_a_dropped_object() {
    let s = tiny();
    let dir = scratch("nan");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("scene.json");
    // serde_json writes NaN as null; a hand-edited file may hold any number.
    let text = serde_json::to_string_pretty(&s).unwrap();
    let corner = serde_json::to_string(&s.lights[0].corner.x).unwrap();
    std::fs::write(&path, text.replacen(&format!("\"corner\": [\n        {corner}"), "\"corner\": [\n        1e39", 1)).unwrap();
    let e = ResolvedScene::load(&path).unwrap_err().to_string();
    assert!(e.contains("scene.json"), "{e}");
    let mut nan = s.clone();
    nan.lights[0].corner.x = f32::NAN;
    std::fs::write(&path, serde_json::to_string_pretty(&nan).unwrap()).unwrap();
    let e = ResolvedScene::load(&path).unwrap_err().to_string();
    assert!(e.contains("scene.json") && e.contains("null"), "{e}");
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn an_unknown_scene_names_the_presets_and_the_os_error_once() {
    let e = load_scene("nosuch", None).unwrap_err();
    let text = e.to_string();
    assert!(text.contains("`nosuch`") && text.contains("default, tiny"), "{text}");
    assert_eq!(text.matches("No such file").count(), 1, "{text}");
    assert!(std::error::Error::source(&e).is_none(), "the OS error is in the message, not repeated as a source");
    let e = load_scene("/nonexistent/scene.json", None).unwrap_err();
    assert!(std::error::Error::source(&e).is_none());
    let text = e.to_string();
    assert!(text.contains("/nonexistent/scene.json") && text.matches("No such file").count() == 1, "{text}");
}

#[test]
fn a_spec_file_or_a_scene_json_loads_like_a_preset() {
    let dir = scratch("files");
    std::fs::create_dir_all(&dir).unwrap();
    let spec = dir.join("tiny.toml");
    std::fs::write(&spec, TINY_SPEC).unwrap();
    let from_spec = load_scene(spec.to_str().unwrap(), None).unwrap();
    assert!(from_spec == tiny(), "a spec file resolves like the preset");
    from_spec.export(&dir).unwrap();
    let from_json = load_scene(dir.join("scene.json").to_str().unwrap(), Some(99)).unwrap();
    assert_eq!(from_json.seed, 99);
    assert_eq!(from_json.objects, from_spec.objects, "a scene.json keeps its layout");
    assert_ne!(load_scene(spec.to_str().unwrap(), Some(99)).unwrap().objects, from_spec.objects, "a spec is resolved anew");
    std::fs::remove_dir_all(dir).ok();
}

/// `(seed, FNV-1a of scene.json)` of the default preset, written by the binary before layouts
/// were retried (seeds 1 … 10, all of which placed on the first layout).
const BEFORE_LAYOUT_RETRIES: [(u64, u64); 10] = [
    (1, 0xf1ae_a0f8_fdbe_6e71),
    (2, 0x4eaf_0242_6a3c_f00b),
    (3, 0x4399_041b_64c0_c213),
    (4, 0x1eaa_cde5_6596_ddcd),
    (5, 0xd96c_e14f_1968_fae1),
    (6, 0x01e3_b6c2_9995_f3b8),
    (7, 0x7f41_2e57_5f1d_0a3d),
    (8, 0xf048_24e7_cc47_d8f4),
    (9, 0xcca9_92b6_e64b_b84e),
    (10, 0xe7ab_8cc8_0397_8377),
];
