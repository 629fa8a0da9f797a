//! The methods of the benchmark as values. A method is a cloud source (a shared stage that writes
//! a scene cloud), an optional shape completion and a grasp predictor; every method then goes
//! through the same [`crate::chain`] (voxel, segment, complete, match, grasp, twin) and the same
//! scoring. Adding a baseline is one [`CloudSource`] (a new reconstruction) or one
//! [`GraspPredictor`] (a method that outputs grasps) and one [`MethodSpec`], passed to
//! [`crate::driver::run_scene_with`]; the built-in ones are `crate::sources::builtin`.
use crate::job::SceneJob;
use pipeline::pose::ClassKind;
use scenes::ResolvedScene;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// What a scene's shared stages have made before the sources run.
pub struct SceneInputs {
    /// The resolved scene (world frame, m).
    pub scene: ResolvedScene,
    /// Its `scene.json`.
    pub scene_json: PathBuf,
    /// The scene stage's cache key.
    pub scene_key: String,
    /// The render stage's cache key (the panoramic views and their references, the top-down truth).
    pub render_key: String,
    /// Whether the render stage rendered high-spp references of the held-out panoramic views.
    pub references: bool,
}

/// What of the render stage a source reads.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SourceNeeds {
    /// The panoramic RGB views (`render/panoramic/transforms.json`).
    pub panoramic_views: bool,
    /// High-spp references of the held-out panoramic views (`[render] reference_spp`).
    pub references: bool,
}

/// A shared stage that writes one scene cloud, `<scene>/<name>/cloud.ply` (world frame, m). The
/// methods naming the same source share its run and its voxel and segment stages.
pub trait CloudSource: Send + Sync {
    /// The stage's name and folder (a plain folder name).
    fn name(&self) -> &str;
    /// What it reads of the render stage.
    fn needs(&self) -> SourceNeeds {
        SourceNeeds::default()
    }
    /// Runs the stage through [`SceneJob::stage`] (named [`CloudSource::name`], keyed by every
    /// input its output depends on) and returns the stage's key.
    fn run(&self, job: &mut SceneJob, inputs: &SceneInputs) -> anyhow::Result<String>;
}

/// Shape completion of a method's segments before grasping (`glassgrasp complete`).
#[derive(Debug, Clone, PartialEq)]
pub struct Completion {
    /// The trained shape prior.
    pub prior: PathBuf,
    /// The symmetry classes whose segments are completed.
    pub classes: Vec<ClassKind>,
}

/// What a method's grasp stage reads (world frame, m).
pub struct GraspInputs<'a> {
    /// The cloud to grasp in: the source's voxel cloud, with the completed objects substituted
    /// where the method completes.
    pub cloud: &'a Path,
    /// The match stage's folder: the segmentation with the scene's object ids
    /// (`segmentation.json`, one PLY per segment, the desk plane).
    pub segments: &'a Path,
    /// The match stage's key, the first input of the grasp stage's key.
    pub match_key: &'a str,
}

/// How a method predicts grasps: its grasp stage. The stage writes graspnetAPI's `(n, 17)`
/// `grasps.npy` into its folder (column 16: the scene's object id of the matched segment), in
/// rank order within each object; the twin executes the first executable ones. It may write
/// `grasp_eval.json` ([`crate::grasp_eval::GraspEvalFile`], the grasps scored on the true
/// meshes); otherwise the chain scores them itself with graspnetAPI's gripper.
pub trait GraspPredictor: Send + Sync {
    /// Runs stage `stage` through [`SceneJob::stage`] or [`SceneJob::commands`] (keyed by
    /// `grasp.match_key` and every parameter) and returns its key. `scene` is for scoring
    /// only: a predictor that reads the truth is an oracle.
    fn run(&self, job: &mut SceneJob, stage: &str, scene: &SceneInputs, grasp: &GraspInputs) -> anyhow::Result<String>;
}

/// One method of the benchmark.
#[derive(Clone)]
pub struct MethodSpec {
    /// The name in results and reports (folder: [`crate::layout::method_dir`]).
    pub name: String,
    /// Where its scene cloud comes from.
    pub source: Arc<dyn CloudSource>,
    /// Completion of its segments, or none (the grasp stage sees the voxel cloud).
    pub completion: Option<Completion>,
    /// Its grasp stage.
    pub predictor: Arc<dyn GraspPredictor>,
}
