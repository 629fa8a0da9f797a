//! `segmentation.json`: what `glassgrasp segment` writes next to its `objects/object_NN.ply`
//! files, and what the completion, grasp and benchmark stages read back: the desk plane, every
//! segment with the indices of its points in the segmented cloud, the poses, and the frames.
use crate::pose::{ObjectPose, PoseConfig};
use crate::segment::{DeskPlane, DroppedCluster, SegmentConfig, ShapeFeatures, StageTimings};
use crate::stage_file::StageFile;
use serde::{Deserialize, Serialize};

/// Whose ids a segmentation's segments carry.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SegmentIds {
    /// The segmentation's own: 0, 1, … by decreasing point count (`glassgrasp segment`).
    Discovery,
    /// The instance ids of the true objects the segments match (the benchmark's `match` stage).
    Instance,
}

/// One segment of a segmentation folder.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SegmentEntry {
    /// Segment id (see [`SegmentationFile::ids`]).
    pub id: usize,
    /// Its cloud, relative to the folder (`objects/object_NN.ply`; cloud frame, m).
    pub ply: String,
    /// Points in that PLY.
    pub points: usize,
    /// Indices of the segment's points in the segmented cloud ([`SegmentationFile::input`]),
    /// ascending. When the PLY holds a completed surface, these are still the partial points it
    /// replaces.
    pub indices: Vec<usize>,
    /// Shape features (desk frame), from the segment stage.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub features: Option<ShapeFeatures>,
    /// The segment of the segment stage this one is (matched folders).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub source_segment: Option<usize>,
    /// Whether the PLY is the shape completion's surface instead of the partial segment.
    #[serde(default)]
    pub completed: bool,
}

/// The pose estimate of one segment, or why there is none.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum PoseEstimate {
    /// The estimated pose.
    Estimated(ObjectPose),
    /// The estimation failed.
    Failed {
        /// The segment's id.
        segment: usize,
        /// Why.
        error: String,
    },
}

impl PoseEstimate {
    /// The segment the estimate belongs to.
    pub fn segment(&self) -> usize {
        match self {
            PoseEstimate::Estimated(p) => p.segment,
            PoseEstimate::Failed { segment, .. } => *segment,
        }
    }
    /// The pose, when it was estimated.
    pub fn pose(&self) -> Option<&ObjectPose> {
        match self {
            PoseEstimate::Estimated(p) => Some(p),
            PoseEstimate::Failed { .. } => None,
        }
    }
}

/// The frames the file's numbers are in, stated for a reader of the file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Frames {
    /// The cloud frame.
    pub cloud: String,
    /// The desk frame.
    pub desk: String,
    /// The object (canonical) frame.
    pub object: String,
    /// How yaws are measured.
    pub yaw: String,
}

impl Default for Frames {
    fn default() -> Self {
        Frames {
            cloud: "the input cloud's frame; all points, positions and the plane are in it, metres".into(),
            desk: "origin at the foot of the perpendicular from the cloud origin onto P_desk, z = plane normal (up, towards the objects), x = cloud x projected onto the plane; footprints and ring centres are desk (x, y), metres".into(),
            object: "canonical frame of the shape prior without scale: origin at the base centre on P_desk, z up, x along the handle (key_region) or a polygon vertex (prismatic) or the desk x (revolute, irregular); cloud_from_object maps it to the cloud frame; canonical = alpha * object_from_cloud(p)".into(),
            yaw: "radians about the desk normal from the desk x axis, in [0, yaw_period)".into(),
        }
    }
}

/// Wall-clock seconds of the segment stage (reported only).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct SegmentTimings {
    /// Reading the cloud, s.
    pub read: f64,
    /// The segmentation's steps, s.
    pub segment: StageTimings,
    /// The whole segmentation, s.
    pub segment_total: f64,
    /// All pose estimates, s.
    pub pose: f64,
}

/// The parameters a segmentation was made with.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SegmentationSettings {
    /// Segmentation parameters.
    pub segment: SegmentConfig,
    /// Pose-estimation parameters.
    pub pose: PoseConfig,
}

/// `segmentation.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SegmentationFile {
    /// [`StageFile::FORMAT_VERSION`].
    pub format_version: u32,
    /// Whose ids the segments and poses carry.
    pub ids: SegmentIds,
    /// The segmented cloud, as its path was given.
    pub input: String,
    /// Its number of points (the range of every segment's `indices`).
    pub input_points: usize,
    /// What produced a renamed folder, when it is one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub note: Option<String>,
    /// The frames.
    pub frames: Frames,
    /// The desk plane (cloud frame).
    pub plane: DeskPlane,
    /// The segments.
    pub segments: Vec<SegmentEntry>,
    /// One pose estimate per segment (ids as the segments').
    pub poses: Vec<PoseEstimate>,
    /// Clusters the segmentation dropped.
    #[serde(default)]
    pub dropped: Vec<DroppedCluster>,
    /// Points that are neither desk nor in a kept segment.
    #[serde(default)]
    pub unassigned_points: usize,
    /// Stage timings (segment stage only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub timings_s: Option<SegmentTimings>,
    /// Parameters (segment stage only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub config: Option<SegmentationSettings>,
}

impl StageFile for SegmentationFile {
    const NAME: &'static str = "segmentation.json";
    const FORMAT_VERSION: u32 = 2;
}

impl SegmentationFile {
    /// The pose estimate of segment `id`, when there is one.
    pub fn pose_of(&self, id: usize) -> Option<&ObjectPose> {
        self.poses.iter().find(|p| p.segment() == id).and_then(PoseEstimate::pose)
    }
}
