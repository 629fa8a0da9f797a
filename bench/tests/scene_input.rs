//! Scene input at the command line: one loader for `render`, `sensor`, `grasp` and `twin`,
//! errors that name what is wrong, one set of render limits, and output folders that never mix
//! an old run's files with a new one's.
mod common;
use common::{bin, tmp};
use std::path::Path;

fn fails(args: &[&str]) -> String {
    let o = bin().args(args).output().unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr).to_string();
    assert!(!o.status.success(), "`glassgrasp {}` must fail:\n{stderr}", args.join(" "));
    assert!(!stderr.contains("panicked"), "{stderr}");
    stderr
}

fn succeeds(args: &[&str]) {
    let o = bin().args(args).output().unwrap();
    assert!(o.status.success(), "`glassgrasp {}` failed:\n{}", args.join(" "), String::from_utf8_lossy(&o.stderr));
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn an_unknown_scene_lists_the_presets_and_prints_the_os_error_once() {
    for cmd in [
        &["render", "--out", "/tmp/gg-never"][..],
        &["sensor", "--out", "/tmp/gg-never"],
        &["twin", "export", "--out", "/tmp/gg-never.xml"],
    ] {
        let mut args = cmd.to_vec();
        args.extend(["--scene", "nosuch"]);
        let e = fails(&args);
        assert!(e.contains("`nosuch`") && e.contains("default, tiny"), "{e}");
        assert_eq!(e.matches("No such file").count(), 1, "{e}");
    }
    assert!(!Path::new("/tmp/gg-never").exists());
}

#[test]
fn render_limits_are_the_spec_limits_and_memory_is_checked_first() {
    let out = tmp("limits");
    let e = fails(&["render", "--scene", "tiny", "--out", s(&out), "--spp", "4000000000"]);
    assert!(e.contains("spp") && e.contains("65536"), "{e}");
    let e = fails(&["render", "--scene", "tiny", "--out", s(&out), "--width", "16384"]);
    assert!(e.contains("width") && e.contains("8192"), "{e}");
    let e = fails(&["render", "--scene", "tiny", "--out", s(&out), "--width", "8"]);
    assert!(e.contains("height") && e.contains("as rendered"), "a height following the aspect is checked too: {e}");
    let e = fails(&["render", "--scene", "tiny", "--out", s(&out), "--width", "8192", "--height", "8192", "--rig", "top_down"]);
    assert!(e.contains("GiB") && e.contains("limit of 4.0 GiB") && e.contains("8192 × 8192"), "{e}");
    assert!(!out.exists(), "a refused render writes nothing");
}

#[test]
fn rendering_into_a_non_empty_folder_needs_force_and_then_replaces_it() {
    let out = tmp("rerender");
    let quick = |extra: &[&str]| {
        let mut a = vec!["render", "--scene", "tiny", "--out", s(&out), "--spp", "1", "--rig", "panoramic"];
        a.extend(extra);
        a.into_iter().map(String::from).collect::<Vec<_>>()
    };
    let run = |a: Vec<String>| bin().args(&a).output().unwrap();
    let o = run(quick(&["--views", "2"]));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // The benchmark adds the top-down rig to the panoramic render of the same scene.
    succeeds(&["render", "--scene", "tiny", "--out", s(&out), "--spp", "1", "--rig", "top_down"]);
    assert!(out.join("panoramic/images/view_001.png").is_file() && out.join("top_down/transforms.json").is_file());
    let stale = out.join("meshes/stale.obj");
    std::fs::write(&stale, "o stale\n").unwrap();

    let o = run(quick(&["--views", "1"]));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && e.contains("--force") && e.contains("not empty"), "{e}");
    assert!(stale.is_file() && out.join("panoramic/images/view_001.png").is_file(), "a refused render destroys nothing");

    // A failing forced render leaves the old folder as it was.
    let e = fails(&["render", "--scene", "tiny", "--out", s(&out), "--force", "--rig", "nosuch"]);
    assert!(e.contains("nosuch"), "{e}");
    assert!(stale.is_file());

    let o = run(quick(&["--views", "2", "--force"]));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(!stale.exists() && !out.join("top_down").exists(), "--force replaces the old contents");
    assert!(out.join("panoramic/images/view_001.png").is_file() && out.join("panoramic/transforms.json").is_file());
    let leftovers: Vec<_> = std::fs::read_dir(out.parent().unwrap())
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().contains(&*out.file_name().unwrap().to_string_lossy()))
        .map(|e| e.file_name())
        .collect();
    assert_eq!(leftovers.len(), 1, "no staging folder is left behind: {leftovers:?}");
    std::fs::remove_dir_all(out).ok();
}

#[test]
fn scene_into_a_non_empty_folder_needs_force() {
    let out = tmp("scene-force");
    succeeds(&["scene", "--scene", "tiny", "--out", s(&out)]);
    let before = std::fs::read(out.join("scene.json")).unwrap();
    let e = fails(&["scene", "--scene", "tiny", "--seed", "3", "--out", s(&out)]);
    assert!(e.contains("--force"), "{e}");
    assert_eq!(std::fs::read(out.join("scene.json")).unwrap(), before);
    std::fs::write(out.join("meshes/stale.obj"), "o stale\n").unwrap();
    succeeds(&["scene", "--scene", "tiny", "--seed", "3", "--force", "--out", s(&out)]);
    assert!(!out.join("meshes/stale.obj").exists());
    assert_ne!(std::fs::read(out.join("scene.json")).unwrap(), before);
    std::fs::remove_dir_all(out).ok();
}

#[test]
fn a_bad_scene_json_is_rejected_by_every_command_naming_the_field() {
    let dir = tmp("bad-json");
    succeeds(&["scene", "--scene", "tiny", "--out", s(&dir)]);
    let path = dir.join("scene.json");
    let mut v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    v["objects"][1]["shape"]["half_extents"][2] = 0.0.into();
    std::fs::write(&path, v.to_string()).unwrap();
    let out = dir.join("out");
    for cmd in [&["render", "--out"][..], &["sensor", "--out"], &["twin", "export", "--out"]] {
        let mut args = cmd.to_vec();
        args.extend([s(&out), "--scene", s(&path)]);
        let e = fails(&args);
        assert!(e.contains("objects[1] (box_0).shape.half_extents[2]") && e.contains("scene.json"), "{e}");
    }
    assert!(!out.exists());
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn twin_takes_a_spec_like_the_other_commands_and_checks_its_flags_first() {
    let dir = tmp("twin-input");
    std::fs::create_dir_all(&dir).unwrap();
    let spec = dir.join("tiny.toml");
    std::fs::write(&spec, include_str!("../../scenes/presets/tiny.toml")).unwrap();
    let xml = dir.join("tiny.xml");
    succeeds(&["twin", "export", "--scene", s(&spec), "--out", s(&xml), "--mode", "floating"]);
    assert!(std::fs::read_to_string(&xml).unwrap().contains("<mujoco"));

    let e = fails(&["twin", "bench", "--scene", "tiny", "--per-object", "0"]);
    assert!(e.contains("--per-object") && !e.contains("gripper"), "{e}");

    // An output path that cannot be written fails before anything is simulated or written.
    let blocker = dir.join("a-file");
    std::fs::write(&blocker, "").unwrap();
    let bad_out = blocker.join("outcomes.json");
    let e = fails(&["twin", "run", "--scene", "tiny", "--grasps", "/nonexistent/grasps.npy", "--out", s(&bad_out)]);
    assert!(e.contains("--out") && e.contains("a-file"), "{e}");
    let e = fails(&["twin", "bench", "--scene", "tiny", "--out", s(&dir)]);
    assert!(e.contains("--out") && e.contains("is a folder"), "{e}");
    let e = fails(&["twin", "bench", "--scene", "tiny", "--grasps-out", s(&bad_out)]);
    assert!(e.contains("--grasps-out"), "{e}");
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn seed_on_a_scene_json_draws_other_samples_of_the_same_scene() {
    // The benchmark's clean references render the held-out views of a scene.json with another
    // seed: their samples must be independent of the training images' (it used to be ignored).
    let base = tmp("json-seed");
    let scene = base.join("scene");
    succeeds(&["scene", "--scene", "tiny", "--out", s(&scene)]);
    let json = scene.join("scene.json");
    let image = |seed: Option<&str>, name: &str| {
        let out = base.join(name);
        let mut a = vec!["render", "--scene", s(&json), "--out", s(&out), "--spp", "2", "--rig", "top_down"];
        if let Some(seed) = seed {
            a.extend(["--seed", seed]);
        }
        succeeds(&a);
        let images = out.join("top_down/images");
        let first = std::fs::read_dir(&images).unwrap().filter_map(|e| e.ok()).map(|e| e.path()).min().unwrap();
        (std::fs::read(&first).unwrap(), std::fs::read_to_string(out.join("scene.json")).unwrap())
    };
    let (plain, plain_json) = image(None, "plain");
    let (again, _) = image(None, "again");
    let (other, other_json) = image(Some("12345"), "other");
    assert_eq!(plain, again, "same seed, same image");
    assert_ne!(plain, other, "--seed on a scene.json changed nothing");
    assert_eq!(plain_json, other_json, "the scene itself (layout, recorded seed) is unchanged");
    std::fs::remove_dir_all(base).ok();
}
