//! Every path of a benchmark run folder, and the constants of the truth's attribution of cloud
//! points to objects (the same rule for every method). One scene's folder:
//!
//! ```text
//! <out>/scenes/<preset>-<seed>/
//!   scene/ render/ truth/ sensor/ nerf/ nerf_sweep/ colmap/   shared stages (a cloud.ply in each source's)
//!   methods/<source>/{cloud,segment}/                         per cloud source (methods sharing a source share these)
//!   methods/<method>/{complete,match,grasp,twin}/             per method (`nerf+prior`: `nerf_prior`)
//!   figures/                                                  the report's images of this scene
//! ```
use std::path::{Path, PathBuf};

/// Points within this height above the desk top (m) are not attributed to objects, and true
/// surface samples below it (the desk-contact faces no camera sees) are left out of the reference:
/// the same rule for every method.
pub const DESK_BAND_M: f32 = 0.003;
/// A cloud point belongs to the object whose true surface is nearest, if within this distance, m.
pub const ATTRIBUTION_M: f32 = 0.02;
/// A segment matches an object when their IoU is at least this.
pub const MATCH_IOU: f64 = 0.05;

/// `<out>/scenes/<key>`: one scene's folder.
pub fn scene_dir(out: &Path, key: &str) -> PathBuf {
    out.join("scenes").join(key)
}

/// The resolved scene of a scene folder.
pub fn scene_json(scene_dir: &Path) -> PathBuf {
    scene_dir.join("scene/scene.json")
}

/// The panoramic views' `transforms.json` (NeRF and COLMAP input).
pub fn panoramic_transforms(scene_dir: &Path) -> PathBuf {
    scene_dir.join("render/panoramic/transforms.json")
}

/// The high-spp references of the held-out panoramic views.
pub fn reference_transforms(scene_dir: &Path) -> PathBuf {
    scene_dir.join("render/reference/panoramic/transforms.json")
}

/// The NeRF training folder (model, `train.json`, held-out renders).
pub fn nerf_train_dir(scene_dir: &Path) -> PathBuf {
    scene_dir.join("nerf/train")
}

/// The folder name of a method or source under `methods/` (`+` is not a folder character
/// everywhere: `nerf+prior` → `nerf_prior`).
pub fn method_dir(name: &str) -> String {
    name.replace('+', "_")
}

/// The stage name (a folder relative to the scene folder) of stage `stage` of a method.
pub fn method_stage(method: &str, stage: &str) -> String {
    format!("methods/{}/{stage}", method_dir(method))
}

/// The raw cloud a source's shared stage writes: `<source>/cloud.ply`.
pub fn source_cloud(scene_dir: &Path, source: &str) -> PathBuf {
    scene_dir.join(source).join("cloud.ply")
}

/// The voxel-down-sampled cloud of a source (`methods/<source>/cloud/cloud.ply`), which its
/// methods segment.
pub fn voxel_cloud(scene_dir: &Path, source: &str) -> PathBuf {
    scene_dir.join(method_stage(source, "cloud")).join("cloud.ply")
}

/// The scene cloud a method's grasp stage sees: its completion's `scene.ply` where it completes
/// objects, else its source's voxel cloud.
pub fn grasp_cloud(scene_dir: &Path, method: &str, source: &str, completes: bool) -> PathBuf {
    if completes { scene_dir.join(method_stage(method, "complete")).join("scene.ply") } else { voxel_cloud(scene_dir, source) }
}

/// The folder of the report's images of one scene.
pub fn figures_dir(scene_dir: &Path) -> PathBuf {
    scene_dir.join("figures")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn method_folders_are_plain_names() {
        assert_eq!(method_dir("nerf+prior"), "nerf_prior");
        assert_eq!(method_stage("nerf+prior", "twin"), "methods/nerf_prior/twin");
        let d = Path::new("/o/scenes/default-1");
        assert_eq!(grasp_cloud(d, "nerf+prior", "nerf", true), d.join("methods/nerf_prior/complete/scene.ply"));
        assert_eq!(grasp_cloud(d, "nerf", "nerf", false), d.join("methods/nerf/cloud/cloud.ply"));
    }
}
