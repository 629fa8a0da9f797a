//! `completion.json`: what `glassgrasp complete` writes next to its `objects/object_NN.ply`
//! (the completed surfaces) and, with a scene cloud, `scene.ply` (the scene with them substituted).
use crate::complete::CompletionConfig;
use crate::pose::SymmetryClass;
use crate::stage_file::StageFile;
use serde::{Deserialize, Serialize};

/// One completed object.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CompletedObject {
    /// Segment id in the segmentation folder.
    pub segment: usize,
    /// Its symmetry class.
    pub class: SymmetryClass,
    /// The completed surface, relative to the completion folder (points and outward normals,
    /// cloud frame, m).
    pub ply: String,
    /// Points of the partial segment.
    pub partial_points: usize,
    /// Points of the completed surface.
    pub completed_points: usize,
    /// The object's height above the desk from the pose, m.
    pub d_max: f32,
    /// Scale into the prior's canonical frame.
    pub alpha: f32,
    /// Mean |SDF| of the decoder at the observed points after the fit, m.
    pub residual_m: f32,
    /// The fitted latent code.
    pub code: Vec<f32>,
    /// Seconds of the fit and extraction.
    pub seconds: f64,
}

/// The completion of one segment, or why it was skipped.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum CompletionEntry {
    /// Completed.
    Completed(CompletedObject),
    /// Not completed.
    Skipped {
        /// Segment id.
        segment: usize,
        /// Its class, when it has a pose.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        class: Option<SymmetryClass>,
        /// Why it was skipped.
        skipped: String,
    },
}

/// `completion.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CompletionFile {
    /// [`StageFile::FORMAT_VERSION`].
    pub format_version: u32,
    /// The segmentation folder completed, as its path was given.
    pub segments: String,
    /// The prior file, as its path was given.
    pub prior: String,
    /// The frame of the points.
    pub frames: String,
    /// Parameters of the fit.
    pub completion: CompletionConfig,
    /// One entry per pose of the segmentation.
    pub objects: Vec<CompletionEntry>,
}

impl StageFile for CompletionFile {
    const NAME: &'static str = "completion.json";
    const FORMAT_VERSION: u32 = 2;
}

impl CompletionFile {
    /// The frame statement written into `frames`.
    pub const FRAMES: &'static str = "points: the segmented cloud's frame (world), metres; normals outward unit vectors";

    /// The completed objects.
    pub fn completed(&self) -> impl Iterator<Item = &CompletedObject> {
        self.objects.iter().filter_map(|o| match o {
            CompletionEntry::Completed(c) => Some(c),
            CompletionEntry::Skipped { .. } => None,
        })
    }
}
