//! Bad arguments and unwritable outputs of the pipeline commands (`nerf`, `prior eval`,
//! `grasp`, `segment`, `complete`, `generate`) are refused before any work, naming the
//! argument or path and what to do, with nothing written (issue 22 items 5, 10, 14, 15); and the
//! stages join through their typed files (`complete --cloud` substitutes by the point indices of
//! `segmentation.json`).
mod common;
use common::{bin, tmp};
use std::path::{Path, PathBuf};
use std::process::Output;

fn run(args: &[&str]) -> Output {
    bin().args(args).output().unwrap()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Asserts the run failed with every one of `says` in its stderr; returns the stderr.
fn fails(o: &Output, says: &[&str]) -> String {
    let stderr = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(!o.status.success(), "succeeded:\n{}\n{stderr}", String::from_utf8_lossy(&o.stdout));
    for w in says {
        assert!(stderr.contains(w), "no `{w}` in:\n{stderr}");
    }
    stderr
}

/// The files under `dir`, relative, sorted (empty when it does not exist).
fn files(dir: &Path) -> Vec<PathBuf> {
    fn walk(base: &Path, d: &Path, out: &mut Vec<PathBuf>) {
        for e in std::fs::read_dir(d).into_iter().flatten().flatten() {
            let p = e.path();
            if p.is_dir() { walk(base, &p, out) } else { out.push(p.strip_prefix(base).unwrap().to_path_buf()) }
        }
    }
    let mut out = Vec::new();
    walk(dir, dir, &mut out);
    out.sort();
    out
}

/// A 4-view 8×6 data set of a grey world (images only), for commands that must stop before
/// training on it.
fn tiny_dataset(dir: &Path) -> PathBuf {
    let target = glam::Vec3::new(0.0, 0.0, 0.05);
    let cameras: Vec<scenes::Camera> = (0..4)
        .map(|i| {
            let a = i as f32 * std::f32::consts::FRAC_PI_2;
            let eye = glam::Vec3::new(a.cos(), a.sin(), 0.6);
            scenes::Camera::look_at(format!("view_{i}"), 8, 6, 40f32.to_radians(), eye, target)
        })
        .collect();
    std::fs::create_dir_all(dir.join("images")).unwrap();
    for c in &cameras {
        image::RgbImage::from_pixel(8, 6, image::Rgb([128, 128, 128])).save(dir.join(format!("images/{}.png", c.name))).unwrap();
    }
    let rig = scenes::Rig { name: "tiny".into(), cameras };
    let bound = [glam::Vec3::new(-0.2, -0.2, 0.0), glam::Vec3::new(0.2, 0.2, 0.2)];
    let mut tj = scenes::frame::TransformsJson::from_rig(&rig, bound);
    for f in &mut tj.frames {
        f.depth_file_path = None;
        f.mask_path = None;
    }
    let path = dir.join("transforms.json");
    tj.write(&path).unwrap();
    path
}

/// Was: `nerf train` trained all its steps, then failed on an `--out` it could not write.
#[test]
fn nerf_train_checks_its_output_folder_before_training() {
    let dir = tmp("nerf-train-out");
    let data = tiny_dataset(&dir.join("data"));
    std::fs::write(dir.join("a_file"), b"x").unwrap();
    let out = dir.join("a_file/out");
    let o = run(&["nerf", "train", "--data", s(&data), "--out", s(&out), "--steps", "30", "--log-every", "1"]);
    let stderr = fails(&o, &["a_file"]);
    assert!(!stderr.contains("step "), "it trained first:\n{stderr}");
    assert_eq!(stderr.matches("os error").count(), 1, "the OS error is printed once:\n{stderr}");
    // --budget-s and --eval-at-s too.
    let out = dir.join("out");
    let o = run(&["nerf", "train", "--data", s(&data), "--out", s(&out), "--budget-s=-1"]);
    fails(&o, &["--budget-s", "-1"]);
    let o = run(&["nerf", "train", "--data", s(&data), "--out", s(&out), "--eval-at-s", "10,nan"]);
    fails(&o, &["--eval-at-s", "NaN"]);
    assert_eq!(files(&out), Vec::<PathBuf>::new());
    std::fs::remove_dir_all(dir).ok();
}

/// Was: "Is a directory (os error 21)" without a word about `transforms.json`.
#[test]
fn nerf_data_given_as_a_folder_suggests_its_transforms_json() {
    let dir = tmp("nerf-data-dir");
    let data = tiny_dataset(&dir.join("data"));
    let o = run(&["nerf", "train", "--data", s(data.parent().unwrap()), "--out", s(&dir.join("out"))]);
    fails(&o, &["is a folder", s(&data)]);
    std::fs::remove_dir_all(dir).ok();
}

/// Was: `nerf eval --holdout-every 0` rendered nothing and failed on a path-less ENOENT.
#[test]
fn nerf_eval_without_held_out_views_is_refused_naming_the_argument() {
    let dir = tmp("nerf-eval-holdout");
    let data = tiny_dataset(&dir.join("data"));
    let out = dir.join("eval");
    let o = run(&[
        "nerf",
        "eval",
        "--model",
        s(&dir.join("model.ggnerf")),
        "--data",
        s(&data),
        "--out",
        s(&out),
        "--holdout-every",
        "0",
    ]);
    fails(&o, &["--holdout-every", "no view"]);
    assert!(!out.exists());
    std::fs::remove_dir_all(dir).ok();
}

/// `nerf cloud` checks every output path before loading the model.
#[test]
fn nerf_cloud_refuses_an_output_that_is_a_folder_before_loading_the_model() {
    let dir = tmp("nerf-cloud-out");
    std::fs::create_dir_all(dir.join("cloud_3.ply")).unwrap();
    let out = dir.join("cloud_{sigma}.ply");
    let o = run(&["nerf", "cloud", "--model", s(&dir.join("missing.ggnerf")), "--sigma", "1,3", "--out", s(&out)]);
    let stderr = fails(&o, &["cloud_3.ply", "is a folder"]);
    assert!(!stderr.contains("missing.ggnerf"), "the model was read first:\n{stderr}");
    std::fs::remove_dir_all(dir).ok();
}

fn prior() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../priors/mug.prior")
}

/// Was: `--count 0` printed a table of zeros that looks perfect; an unwritable `--json` failed
/// after every completion.
#[test]
fn prior_eval_refuses_no_objects_and_an_unwritable_json_before_completing() {
    let dir = tmp("prior-eval");
    let o = run(&["prior", "eval", "--prior", s(&prior()), "--count", "0"]);
    let stderr = fails(&o, &["--count", "0"]);
    assert!(!String::from_utf8_lossy(&o.stdout).contains("completed"), "a table was printed\n{stderr}");
    std::fs::create_dir_all(dir.join("figures.json")).unwrap();
    let o = run(&["prior", "eval", "--prior", s(&prior()), "--count", "1", "--json", s(&dir.join("figures.json"))]);
    let stderr = fails(&o, &["figures.json", "is a folder"]);
    assert!(!stderr.contains("object 0"), "it completed first:\n{stderr}");
    let o = run(&["prior", "eval", "--prior", s(&prior()), "--count", "1", "--noise=-0.001"]);
    fails(&o, &["noise_std", "-0.001"]);
    std::fs::remove_dir_all(dir).ok();
}

/// A sampled scene cloud and its `glassgrasp segment` folder (made once per test that needs it).
fn segmented(dir: &Path) -> (PathBuf, PathBuf) {
    let sample = dir.join("sample");
    let o = run(&["grasp", "--sample", "default", "--points-per-object", "1500", "--seeds-per-object", "2", "--out", s(&sample)]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let cloud = sample.join("cloud.ply");
    let seg = dir.join("seg");
    let o = run(&["segment", "--cloud", s(&cloud), "--out", s(&seg)]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    (cloud, seg)
}

/// Was: `grasp --ap-top-k 0` wrote `grasps.npy` and then failed; `--segments <segment folder>
/// --truth` failed with "grasp 0 is for object 0 which the scene does not have" after writing
/// its grasps; `complete --classes teapot` skipped every object and succeeded.
#[test]
fn grasp_and_complete_refuse_bad_arguments_before_writing() {
    let dir = tmp("grasp-args");
    let (cloud, seg) = segmented(&dir);
    let out = dir.join("grasp");
    let o = run(&["grasp", "--cloud", s(&cloud), "--segments", s(&seg), "--ap-top-k", "0", "--out", s(&out)]);
    fails(&o, &["--ap-top-k", "0"]);
    assert_eq!(files(&out), Vec::<PathBuf>::new());
    // Scored against the scene it came from, the segments are matched to its objects first.
    let scored = dir.join("scored");
    let o = run(&[
        "grasp",
        "--cloud",
        s(&cloud),
        "--segments",
        s(&seg),
        "--truth",
        "default",
        "--seeds-per-object",
        "2",
        "--out",
        s(&scored),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(scored.join("match/segmentation.json").is_file() && scored.join("grasps.npy").is_file());
    let eval = std::fs::read_to_string(scored.join("grasp_eval.json")).unwrap();
    assert!(eval.contains("\"ap\""), "{eval}");
    // Without --truth the same folder works.
    let o = run(&["grasp", "--cloud", s(&cloud), "--segments", s(&seg), "--seeds-per-object", "2", "--out", s(&out)]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(out.join("grasps.npy").is_file());

    let done = dir.join("complete");
    let o = run(&["complete", "--segments", s(&seg), "--prior", s(&prior()), "--classes", "teapot", "--out", s(&done)]);
    fails(&o, &["--classes", "teapot", "key_region"]);
    assert!(!done.exists());
    std::fs::write(dir.join("a_file"), b"x").unwrap();
    let o = run(&["complete", "--segments", s(&seg), "--prior", s(&prior()), "--out", s(&dir.join("a_file/out"))]);
    fails(&o, &["a_file"]);
    let o = run(&["segment", "--cloud", s(&cloud), "--out", s(&dir.join("a_file/seg"))]);
    fails(&o, &["a_file"]);
    std::fs::remove_dir_all(dir).ok();
}

/// `complete --cloud` replaces exactly the completed segment's points (the indices that
/// `segmentation.json` lists) by its surface and keeps the other points in order; a cloud other
/// than the one segmented is refused before anything is written.
#[test]
fn complete_substitutes_a_segment_by_its_point_indices_and_refuses_another_cloud() {
    use pipeline::complete::CompletionFile;
    use pipeline::segmentation::{SegmentIds, SegmentationFile};
    use pipeline::stage_file::StageFile;
    let dir = tmp("complete-cloud");
    let (cloud, seg) = segmented(&dir);
    let file = SegmentationFile::read_from(&seg).unwrap();
    assert_eq!(file.ids, SegmentIds::Discovery);
    let wrong = dir.join("wrong");
    let desk = seg.join("desk.ply");
    let o = run(&["complete", "--segments", s(&seg), "--prior", s(&prior()), "--cloud", s(&desk), "--out", s(&wrong)]);
    fails(&o, &["desk.ply", "give --cloud the cloud that was segmented"]);
    assert!(!wrong.exists());
    let done = dir.join("done");
    let o = run(&[
        "complete",
        "--segments",
        s(&seg),
        "--prior",
        s(&prior()),
        "--cloud",
        s(&cloud),
        "--iterations",
        "20",
        "--out",
        s(&done),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let completion = CompletionFile::read_from(&done).unwrap();
    let completed: Vec<_> = completion.completed().collect();
    assert_eq!(completed.len(), 1, "the default scene has one mug: {completion:?}");
    let c = completed[0];
    let entry = file.segments.iter().find(|e| e.id == c.segment).unwrap();
    assert_eq!(entry.points, entry.indices.len());
    let input = pipeline::cloud::read_ply(&cloud).unwrap();
    let out = pipeline::cloud::read_ply(&done.join("scene.ply")).unwrap();
    assert_eq!(out.len(), input.len() - entry.indices.len() + c.completed_points);
    let mut removed = vec![false; input.len()];
    for &i in &entry.indices {
        removed[i] = true;
    }
    let kept: Vec<_> = (0..input.len()).filter(|&i| !removed[i]).map(|i| input.points[i]).collect();
    assert_eq!(&out.points[..kept.len()], &kept[..]);
    // The segment's own PLY holds exactly the indexed points.
    let segment = pipeline::cloud::read_ply(&seg.join(&entry.ply)).unwrap();
    let indexed: Vec<_> = entry.indices.iter().map(|&i| input.points[i]).collect();
    assert_eq!(segment.points, indexed);
    std::fs::remove_dir_all(dir).ok();
}

/// Was: `generate --scene 1 --shard 0/2` generated nothing and exited 0.
#[test]
fn generate_refuses_a_scene_outside_its_shard() {
    let dir = tmp("generate-shard");
    let config = common::config_path("dataset_default.toml");
    let o = run(&["generate", "--config", s(&config), "--out", s(&dir), "--count", "2", "--scene", "1", "--shard", "0/2"]);
    fails(&o, &["--scene 1", "--shard 0/2", "1/2"]);
    assert!(!dir.exists());
}

/// Was: a scene that failed part-way (here: `native` is a file, so its render cannot be moved
/// into place) left `.staging/<scene>/` behind (issue 22 item 11).
#[test]
fn a_failed_scene_leaves_no_staging_files() {
    let dir = tmp("generate-staging");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("native"), b"in the way").unwrap();
    let config = common::config_path("dataset_tiny.toml");
    let o = run(&["generate", "--config", s(&config), "--out", s(&dir), "--count", "1"]);
    fails(&o, &["scene 0", "native"]);
    let left: Vec<PathBuf> =
        files(&dir).into_iter().filter(|p| p.starts_with(".staging") || p.to_string_lossy().contains(".tmp")).collect();
    assert_eq!(left, Vec::<PathBuf>::new());
    assert!(!dir.join(".staging").exists());
    std::fs::remove_dir_all(dir).ok();
}
