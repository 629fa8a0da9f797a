//! End-to-end checks of `glassgrasp generate` on the tiny dataset config (64×48 px, 2 views,
//! 4 spp): determinism across single, full and sharded runs; reruns; the BOP and TransCG
//! layouts against the native render; configs rejected before any work.
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

const TINY: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/dataset_tiny.toml");

/// A fresh scratch folder (removed first) for this test process.
fn scratch(name: &str) -> PathBuf {
    let dir = scratch_path(name);
    std::fs::remove_dir_all(&dir).ok();
    dir
}

fn scratch_path(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("gg-generate-{name}-{}", std::process::id()))
}

fn generate(config: &str, out: &Path, extra: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_glassgrasp"))
        .args(["generate", "--config", config, "--out"])
        .arg(out)
        .args(extra)
        .output()
        .unwrap()
}

fn generate_ok(config: &str, out: &Path, extra: &[&str]) -> String {
    let res = generate(config, out, extra);
    assert!(res.status.success(), "{}", String::from_utf8_lossy(&res.stderr));
    String::from_utf8_lossy(&res.stdout).into_owned()
}

/// Every file under `root` by relative path, with its bytes.
fn files(root: &Path) -> BTreeMap<String, Vec<u8>> {
    fn walk(root: &Path, dir: &Path, out: &mut BTreeMap<String, Vec<u8>>) {
        for e in std::fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                walk(root, &p, out);
            } else {
                out.insert(p.strip_prefix(root).unwrap().to_string_lossy().into_owned(), std::fs::read(&p).unwrap());
            }
        }
    }
    let mut out = BTreeMap::new();
    walk(root, root, &mut out);
    out
}

/// The full run of 3 tiny scenes with 2 jobs, shared by the tests that only read it.
fn full_run() -> &'static PathBuf {
    static RUN: OnceLock<PathBuf> = OnceLock::new();
    RUN.get_or_init(|| {
        let out = scratch("full");
        let stdout = generate_ok(TINY, &out, &["--count", "3", "--jobs", "2"]);
        assert!(stdout.contains("generated 3 scene(s)"), "{stdout}");
        out
    })
}

fn json(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))).unwrap()
}

fn f64s(v: &Value) -> Vec<f64> {
    v.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect()
}

#[test]
fn scene_alone_full_and_sharded_runs_agree_byte_for_byte() {
    let full = files(full_run());
    let sharded = scratch("sharded");
    generate_ok(TINY, &sharded, &["--count", "3", "--shard", "1/2", "--jobs", "1"]);
    let m = json(&sharded.join("dataset.json"));
    assert_eq!(m["finished"], 1, "shard 1/2 of 3 scenes is scene 1 alone");
    generate_ok(TINY, &sharded, &["--count", "3", "--shard", "0/2", "--jobs", "2"]);
    assert_eq!(json(&sharded.join("dataset.json"))["complete"], true);
    let sharded = files(&sharded);
    let without_manifest = |m: &BTreeMap<String, Vec<u8>>| {
        m.iter().filter(|(k, _)| k.as_str() != "dataset.json").map(|(k, v)| (k.clone(), v.clone())).collect::<BTreeMap<_, _>>()
    };
    let (a, b) = (without_manifest(&full), without_manifest(&sharded));
    assert_eq!(a.keys().collect::<Vec<_>>(), b.keys().collect::<Vec<_>>());
    for (k, v) in &a {
        assert!(b[k] == *v, "{k} differs between the full and the sharded run");
    }
    // Scene 1 alone: exactly the files of scene 1, with the same bytes.
    let alone_dir = scratch("alone");
    generate_ok(TINY, &alone_dir, &["--count", "3", "--scene", "1"]);
    let alone = files(&alone_dir);
    let of_scene_1 = |k: &str| {
        k.starts_with("native/000001/")
            || k.starts_with("bop/train_pbr/000001/")
            || k.starts_with("bop/models/obj_0001")
            || k.starts_with("depth_completion/scene2/")
            || k == "scenes/000001.json"
    };
    let mine: Vec<&String> = alone.keys().filter(|k| of_scene_1(k)).collect();
    assert!(mine.len() > 20, "scene 1 has its files: {mine:?}");
    for k in mine {
        assert!(full[k] == alone[k], "{k} differs between scene 1 alone and the full run");
    }
    for k in full.keys().filter(|k| k.starts_with("native/") || k.starts_with("scenes/")) {
        assert_eq!(alone.contains_key(k), of_scene_1(k), "{k}");
    }
    let seeds = json(&alone_dir.join("dataset.json"))["seeds"].clone();
    assert_eq!(
        seeds,
        json(&full_run().join("dataset.json"))["seeds"]
            .as_array()
            .unwrap()
            .iter()
            .map(|s| {
                let mut s = s.clone();
                s["done"] = Value::Bool(s["index"] == 1);
                s
            })
            .collect::<Value>()
    );
    std::fs::remove_dir_all(alone_dir).ok();
    std::fs::remove_dir_all(scratch_path("sharded")).ok();
}

#[test]
fn rerun_skips_finished_scenes_and_redoes_an_interrupted_one() {
    let out = scratch("rerun");
    generate_ok(TINY, &out, &["--count", "2", "--jobs", "2"]);
    let before = files(&out);
    let stdout = generate_ok(TINY, &out, &["--count", "2"]);
    assert!(stdout.contains("generated 0 scene(s), skipped 2"), "{stdout}");
    // An interrupted scene 1: no record, a half-written staging folder, a stray file in its output.
    std::fs::remove_file(out.join("scenes/000001.json")).unwrap();
    std::fs::create_dir_all(out.join(".staging/000001/native")).unwrap();
    std::fs::write(out.join(".staging/000001/native/partial.exr"), b"half").unwrap();
    std::fs::write(out.join("native/000001/stray.txt"), b"stray").unwrap();
    let stdout = generate_ok(TINY, &out, &["--count", "2"]);
    assert!(stdout.contains("generated 1 scene(s), skipped 1"), "{stdout}");
    let after = files(&out);
    assert!(!out.join(".staging").exists());
    assert_eq!(before.keys().collect::<Vec<_>>(), after.keys().collect::<Vec<_>>());
    for (k, v) in &before {
        if k != "dataset.json" {
            assert!(after[k] == *v, "{k} changed when scene 1 was redone");
        }
    }
    // Another config into the same folder is refused and changes nothing.
    let other = out.with_extension("toml");
    std::fs::write(&other, std::fs::read_to_string(TINY).unwrap().replace("seed = 11", "seed = 12")).unwrap();
    let res = generate(other.to_str().unwrap(), &out, &["--count", "2"]);
    assert!(!res.status.success());
    let err = String::from_utf8_lossy(&res.stderr);
    assert!(err.contains("config hash"), "{err}");
    assert!(files(&out) == after);
    std::fs::remove_file(other).ok();
    std::fs::remove_dir_all(out).ok();
}

/// A binary little-endian PLY as written for BOP: float x y z, faces `list uchar int`.
fn read_ply(path: &Path) -> (Vec<[f32; 3]>, Vec<[usize; 3]>) {
    let bytes = std::fs::read(path).unwrap();
    let end = bytes.windows(11).position(|w| w == b"end_header\n").unwrap() + 11;
    let header = std::str::from_utf8(&bytes[..end]).unwrap();
    assert!(header.contains("format binary_little_endian 1.0") && header.contains("property list uchar int vertex_indices"));
    let count = |el: &str| -> usize {
        header.lines().find_map(|l| l.strip_prefix(&format!("element {el} "))).unwrap().trim().parse().unwrap()
    };
    let (nv, nf) = (count("vertex"), count("face"));
    let f = |o: usize| f32::from_le_bytes(bytes[o..o + 4].try_into().unwrap());
    let vs = (0..nv).map(|i| [f(end + 12 * i), f(end + 12 * i + 4), f(end + 12 * i + 8)]).collect();
    let base = end + 12 * nv;
    let faces = (0..nf)
        .map(|i| {
            let o = base + 13 * i;
            assert_eq!(bytes[o], 3);
            let idx = |k: usize| i32::from_le_bytes(bytes[o + 1 + 4 * k..o + 5 + 4 * k].try_into().unwrap()) as usize;
            [idx(0), idx(1), idx(2)]
        })
        .collect();
    (vs, faces)
}

/// Rasterises a model posed by (R, t) (mm, row-major) with K at the pixel centres.
fn raster(vs: &[[f32; 3]], faces: &[[usize; 3]], k: &[f64], r: &[f64], t: &[f64], w: usize, h: usize) -> Vec<bool> {
    let proj: Vec<Option<(f64, f64)>> = vs
        .iter()
        .map(|p| {
            let p = [p[0] as f64, p[1] as f64, p[2] as f64];
            let c: Vec<f64> = (0..3).map(|i| r[3 * i] * p[0] + r[3 * i + 1] * p[1] + r[3 * i + 2] * p[2] + t[i]).collect();
            (c[2] > 0.0).then(|| (k[0] * c[0] / c[2] + k[2], k[4] * c[1] / c[2] + k[5]))
        })
        .collect();
    let mut mask = vec![false; w * h];
    for f in faces {
        let (Some(a), Some(b), Some(c)) = (proj[f[0]], proj[f[1]], proj[f[2]]) else { continue };
        let edge = |p: (f64, f64), q: (f64, f64), x: f64, y: f64| (q.0 - p.0) * (y - p.1) - (q.1 - p.1) * (x - p.0);
        let (x0, x1) = (a.0.min(b.0).min(c.0).floor().max(0.0) as usize, a.0.max(b.0).max(c.0).ceil().min(w as f64) as usize);
        let (y0, y1) = (a.1.min(b.1).min(c.1).floor().max(0.0) as usize, a.1.max(b.1).max(c.1).ceil().min(h as f64) as usize);
        for y in y0..y1 {
            for x in x0..x1 {
                let (px, py) = (x as f64 + 0.5, y as f64 + 0.5);
                let e = [edge(a, b, px, py), edge(b, c, px, py), edge(c, a, px, py)];
                if e.iter().all(|v| *v >= 0.0) || e.iter().all(|v| *v <= 0.0) {
                    mask[y * w + x] = true;
                }
            }
        }
    }
    mask
}

fn grey(path: &Path) -> Vec<u8> {
    image::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display())).into_luma8().into_raw()
}

#[test]
fn bop_layout_reprojects_models_onto_masks_and_matches_exr_depth() {
    let out = full_run();
    let bop = out.join("bop");
    let camera = json(&bop.join("camera.json"));
    for key in ["cx", "cy", "fx", "fy", "width", "height", "depth_scale"] {
        assert!(camera.get(key).is_some(), "camera.json lacks {key}");
    }
    let (w, h) = (camera["width"].as_u64().unwrap() as usize, camera["height"].as_u64().unwrap() as usize);
    let models = json(&bop.join("models/models_info.json"));
    let mut checked = 0;
    for scene in 0..3 {
        let dir = bop.join(format!("train_pbr/{scene:06}"));
        let (cams, gts, infos) =
            (json(&dir.join("scene_camera.json")), json(&dir.join("scene_gt.json")), json(&dir.join("scene_gt_info.json")));
        for (im, cam) in cams.as_object().unwrap() {
            let k = f64s(&cam["cam_K"]);
            assert_eq!(
                k,
                vec![
                    camera["fx"].as_f64().unwrap(),
                    0.0,
                    camera["cx"].as_f64().unwrap(),
                    0.0,
                    camera["fy"].as_f64().unwrap(),
                    camera["cy"].as_f64().unwrap(),
                    0.0,
                    0.0,
                    1.0
                ]
            );
            assert_eq!(f64s(&cam["cam_R_w2c"]).len(), 9);
            let t = f64s(&cam["cam_t_w2c"]);
            let dist = (t[0] * t[0] + t[1] * t[1] + t[2] * t[2]).sqrt();
            assert!((300.0..2000.0).contains(&dist), "cam_t_w2c in mm: |t| = {dist}");
            // Depth: stored × depth_scale mm equals the native first-surface EXR depth.
            let scale = cam["depth_scale"].as_f64().unwrap();
            let im_n: usize = im.parse().unwrap();
            let depth_png = image::open(dir.join(format!("depth/{im_n:06}.png"))).unwrap().into_luma16().into_raw();
            let exr = out.join(format!("native/{scene:06}/panoramic/depth/view_{im_n:03}.exr"));
            let (_, _, z) = renderer::film::read_exr_channel(&exr, "Z").unwrap();
            assert_eq!(z.len(), w * h);
            for (d, z) in depth_png.iter().zip(&z) {
                let mm = *d as f64 * scale;
                assert!((mm - *z as f64 * 1000.0).abs() <= 0.5 * scale + 1e-3, "depth {mm} mm vs EXR {z} m");
            }
            for (gt, (pose, info)) in gts[im].as_array().unwrap().iter().zip(infos[im].as_array().unwrap()).enumerate() {
                for key in ["bbox_obj", "bbox_visib", "px_count_all", "px_count_valid", "px_count_visib", "visib_fract"] {
                    assert!(info.get(key).is_some(), "scene_gt_info lacks {key}");
                }
                let obj = pose["obj_id"].as_u64().unwrap();
                let minfo = &models[obj.to_string()];
                for key in ["diameter", "min_x", "min_y", "min_z", "size_x", "size_y", "size_z"] {
                    assert!(minfo.get(key).is_some(), "models_info[{obj}] lacks {key}");
                }
                let size_z = minfo["size_z"].as_f64().unwrap();
                assert!((20.0..300.0).contains(&size_z), "model heights in mm: {size_z}");
                let r = f64s(&pose["cam_R_m2c"]);
                for i in 0..3 {
                    for j in 0..3 {
                        let dot: f64 = (0..3).map(|c| r[3 * i + c] * r[3 * j + c]).sum();
                        assert!((dot - if i == j { 1.0 } else { 0.0 }).abs() < 1e-5, "cam_R_m2c is a rotation");
                    }
                }
                let (vs, faces) = read_ply(&bop.join(format!("models/obj_{obj:06}.ply")));
                let projected = raster(&vs, &faces, &k, &r, &f64s(&pose["cam_t_m2c"]), w, h);
                let full: Vec<bool> = grey(&dir.join(format!("mask/{im_n:06}_{gt:06}.png"))).iter().map(|v| *v > 0).collect();
                let visib: Vec<bool> =
                    grey(&dir.join(format!("mask_visib/{im_n:06}_{gt:06}.png"))).iter().map(|v| *v > 0).collect();
                let count = |m: &[bool]| m.iter().filter(|b| **b).count();
                let all = count(&full);
                assert_eq!(info["px_count_all"].as_u64().unwrap() as usize, all);
                assert_eq!(info["px_count_visib"].as_u64().unwrap() as usize, count(&visib));
                assert!(visib.iter().zip(&full).all(|(v, f)| !v || *f), "the visible part lies in the silhouette");
                if all == 0 {
                    continue;
                }
                let frac = info["visib_fract"].as_f64().unwrap();
                assert!((frac - count(&visib) as f64 / all as f64).abs() < 1e-9);
                let inter = projected.iter().zip(&full).filter(|(a, b)| **a && **b).count();
                let union = projected.iter().zip(&full).filter(|(a, b)| **a || **b).count();
                let iou = inter as f64 / union as f64;
                assert!(iou >= 0.95, "scene {scene} image {im} object {obj}: IoU {iou} of the reprojected model and the mask");
                checked += 1;
            }
        }
    }
    assert!(checked >= 4, "only {checked} objects were in view");
}

#[test]
fn depth_completion_layout_holds_raw_and_true_depth_in_mm() {
    let out = full_run();
    let root = out.join("depth_completion");
    let meta = json(&root.join("metadata.json"));
    assert_eq!(meta["total_scenes"], 3);
    assert_eq!(meta["train"], serde_json::json!([1, 2, 3]));
    assert_eq!(meta["train_samples"], 6);
    let k = pipeline::grasp::npy::read_npy(&root.join("camera_intrinsics/camIntrinsics-D435.npy")).unwrap();
    let camera = json(&out.join("bop/camera.json"));
    assert_eq!((k.rows, k.cols), (3, 3));
    assert!(
        (k.data[0] - camera["fx"].as_f64().unwrap()).abs() < 1e-4 && (k.data[2] - camera["cx"].as_f64().unwrap()).abs() < 1e-4
    );
    let mut glass_px = 0;
    for scene in 0..3 {
        let record = json(&out.join(format!("scenes/{scene:06}.json")));
        let glass: Vec<u64> = record["objects"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|o| o["transparent"] == true)
            .map(|o| o["id"].as_u64().unwrap())
            .collect();
        let sm = json(&root.join(format!("scene{}/metadata.json", scene + 1)));
        assert_eq!(sm["D435_valid_perspective_list"], serde_json::json!([0, 1]));
        for p in 0..2 {
            let view = root.join(format!("scene{}/{p}", scene + 1));
            let native = out.join(format!("native/{scene:06}/panoramic"));
            let mm = |name: &str| image::open(view.join(name)).unwrap().into_luma16().into_raw();
            let exr_mm = |dir: &str| -> Vec<u16> {
                let (_, _, z) = renderer::film::read_exr_channel(&native.join(format!("{dir}/view_{p:03}.exr")), "Z").unwrap();
                z.iter().map(|z| (*z as f64 * 1000.0).round() as u16).collect()
            };
            assert_eq!(mm("depth1-gt.png"), exr_mm("depth"), "true depth in mm");
            assert_eq!(mm("depth1.png"), exr_mm("depth_raw"), "raw sensor depth in mm");
            assert_eq!(
                std::fs::read(view.join("rgb1.png")).unwrap(),
                std::fs::read(native.join(format!("images/view_{p:03}.png"))).unwrap()
            );
            let ids = image::open(native.join(format!("mask/view_{p:03}.png"))).unwrap().into_luma16().into_raw();
            let mask = grey(&view.join("depth1-gt-mask.png"));
            for (id, m) in ids.iter().zip(&mask) {
                assert_eq!(*m == 255, glass.contains(&(*id as u64)));
                glass_px += usize::from(*m == 255);
            }
        }
    }
    assert!(glass_px > 0, "glass is in view");
}

#[test]
fn impossible_configs_are_rejected_before_any_work() {
    let text = std::fs::read_to_string(TINY).unwrap();
    for (bad, field) in [
        (text.replace("[randomization.glass]\n", "[randomization.glass]\nior = [1.55, 1.45]\n"), "randomization.glass.ior"),
        (text.replace("[randomization.glass]\n", "[randomization.glass]\nior = [0.9, 1.5]\n"), "randomization.glass.ior"),
        (text.replace("[randomization.liquid]\n", "[randomization.liquid]\nior = [0.5, 1.0]\n"), "randomization.liquid.ior"),
        (text.replace("views = [2, 2]", "views = [3, 2]"), "randomization.camera.views"),
        (text.replace("[randomization.liquid]\n", "[randomization.liquid]\nfill = [0.9, 0.2]\n"), "randomization.liquid.fill"),
    ] {
        let out = scratch("bad");
        let cfg = out.with_extension("toml");
        std::fs::write(&cfg, bad).unwrap();
        let res = generate(cfg.to_str().unwrap(), &out, &["--count", "2"]);
        assert!(!res.status.success());
        let err = String::from_utf8_lossy(&res.stderr);
        assert!(err.contains(field) && err.contains(cfg.to_str().unwrap()), "{err}");
        assert!(!err.contains("panicked"), "{err}");
        assert!(!out.exists(), "nothing may be written for an invalid config");
        std::fs::remove_file(cfg).ok();
    }
    let out = scratch("badshard");
    let res = generate(TINY, &out, &["--count", "2", "--shard", "2/2"]);
    assert!(!res.status.success() && String::from_utf8_lossy(&res.stderr).contains("--shard"));
    assert!(!out.exists());
}
