//! The depth-completion layout, following the TransCG loader (`datasets/transcg.py` of
//! Galaxies99/TransCG) with our sensor as its camera 1 ("D435": depth PNGs in millimetres, the
//! loader divides by 1000):
//!
//! ```text
//! depth_completion/metadata.json                       total_scenes, perspective_num, train/test scene ids, *_samples
//! depth_completion/camera_intrinsics/camIntrinsics-D435.npy   3×3 K (float64), the dataset's shared camera
//! depth_completion/camera_intrinsics/camIntrinsics-L515.npy   the same K (the loader opens both)
//! depth_completion/scene<k>/metadata.json              type, split, D435_valid_perspective_list, L515_valid_perspective_list
//! depth_completion/scene<k>/<view>/rgb1.png            sRGB image
//! depth_completion/scene<k>/<view>/depth1.png          16-bit raw depth of the simulated sensor, mm, 0 = no return
//! depth_completion/scene<k>/<view>/depth1-gt.png       16-bit true first-surface depth, mm, 0 = no return
//! depth_completion/scene<k>/<view>/depth1-gt-mask.png  8-bit transparent-object mask (255 = glass)
//! ```
//! Scene k (1-based, as TransCG numbers them) is dataset scene k − 1. All scenes are in the
//! `train` split; `metadata.json` lists the finished scenes 1 … k with no gap (TransCG's loader
//! opens every scene up to `total_scenes`).
use super::{copy_atomic, quantise_depth, read_depth, read_png_l16, write_json, write_png_l8, write_png_l16};
use pipeline::grasp::npy::{Array2, write_npy};
use scenes::{Camera, ResolvedScene};
use serde::Serialize;
use std::path::Path;

/// Folder of dataset scene `index` under `depth_completion/`.
pub fn scene_folder(index: usize) -> String {
    format!("scene{}", index + 1)
}

#[derive(Serialize)]
struct SceneMetadata {
    r#type: &'static str,
    split: &'static str,
    #[serde(rename = "D435_valid_perspective_list")]
    d435: Vec<usize>,
    #[serde(rename = "L515_valid_perspective_list")]
    l515: Vec<usize>,
}

/// Writes dataset scene `index` into `scene_dir` (`depth_completion/scene<index+1>`) from the
/// native render and sensor depth in `native_rig`.
pub fn write_scene(resolved: &ResolvedScene, native_rig: &Path, cameras: &[Camera], scene_dir: &Path) -> anyhow::Result<()> {
    let glass: Vec<u16> = resolved.objects.iter().filter(|o| o.is_transparent()).map(|o| o.id).collect();
    for (p, cam) in cameras.iter().enumerate() {
        let (w, h) = (cam.width, cam.height);
        let src = |dir: &str, ext: &str| native_rig.join(dir).join(format!("{}.{ext}", cam.name));
        let view = scene_dir.join(p.to_string());
        copy_atomic(&src("images", "png"), &view.join("rgb1.png"))?;
        write_png_l16(&view.join("depth1.png"), &quantise_depth(&read_depth(&src("depth_raw", "exr"))?, 1e-3), w, h)?;
        write_png_l16(&view.join("depth1-gt.png"), &quantise_depth(&read_depth(&src("depth", "exr"))?, 1e-3), w, h)?;
        let (_, _, ids) = read_png_l16(&src("mask", "png"))?;
        let mask: Vec<u8> = ids.iter().map(|id| if glass.contains(id) { 255 } else { 0 }).collect();
        write_png_l8(&view.join("depth1-gt-mask.png"), &mask, w, h)?;
    }
    let meta = SceneMetadata {
        r#type: if resolved.objects.len() > 1 { "cluttered" } else { "isolated" },
        split: "train",
        d435: (0..cameras.len()).collect(),
        l515: Vec::new(),
    };
    write_json(&scene_dir.join("metadata.json"), &meta)
}

/// Writes the camera intrinsics files for the dataset's shared camera.
pub fn write_intrinsics(root: &Path, c: &Camera) -> anyhow::Result<()> {
    let k = Array2::from_rows(&[[c.fx as f64, 0.0, c.cx as f64], [0.0, c.fy as f64, c.cy as f64], [0.0, 0.0, 1.0]]);
    for name in ["camIntrinsics-D435.npy", "camIntrinsics-L515.npy"] {
        write_npy(&root.join("camera_intrinsics").join(name), &k)?;
    }
    Ok(())
}

#[derive(Serialize)]
struct DatasetMetadata {
    total_scenes: usize,
    perspective_num: usize,
    train: Vec<usize>,
    test: Vec<usize>,
    train_samples: usize,
    test_samples: usize,
}

/// Writes `depth_completion/metadata.json` from the view counts of the finished scenes
/// (`views[i]` = Some(view count) when dataset scene i is finished), listing the gap-free prefix.
pub fn write_metadata(root: &Path, views: &[Option<usize>]) -> anyhow::Result<()> {
    let done: Vec<usize> = views.iter().map_while(|v| *v).collect();
    let meta = DatasetMetadata {
        total_scenes: done.len(),
        perspective_num: done.iter().copied().max().unwrap_or(0),
        train: (1..=done.len()).collect(),
        test: Vec::new(),
        train_samples: done.iter().sum(),
        test_samples: 0,
    };
    write_json(&root.join("metadata.json"), &meta)
}
