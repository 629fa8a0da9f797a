//! The labelled point cloud the predictor sees ([`GraspScene`]).
use crate::cloud::PointCloud;
use crate::error::{PipelineError, Result};
use glam::Vec3;

/// Label of background points (desk, unsegmented points) in [`GraspScene::labels`].
pub const BACKGROUND: u32 = u32::MAX;

/// Neighbours used to estimate normals of object clouds that come without them.
pub const NORMAL_NEIGHBOURS: usize = 16;

/// The points the predictor sees, world frame: every point labelled with its segment (object id)
/// or [`BACKGROUND`]. Object points carry unit normals.
#[derive(Debug, Clone, Default)]
pub struct GraspScene {
    /// Positions, m.
    pub points: Vec<Vec3>,
    /// Segment id per point, [`BACKGROUND`] for the background.
    pub labels: Vec<u32>,
    /// Unit normal per point (zero for background points, which need none).
    pub normals: Vec<Vec3>,
    /// The supporting plane `normal · p + offset = 0` (unit normal, up), when known (the desk
    /// plane the segmentation fitted): the executed gripper must stay above it.
    pub support: Option<(Vec3, f32)>,
}

impl GraspScene {
    /// A scene from per-object clouds (any id but [`BACKGROUND`]) and the background cloud (the
    /// scene points that belong to no object). Object clouds without normals get PCA normals from
    /// their [`NORMAL_NEIGHBOURS`] nearest neighbours (`pipeline::cloud::normals`); the sign does
    /// not matter here. Non-finite points are errors.
    pub fn new(objects: &[(u32, &PointCloud)], background: &PointCloud) -> Result<GraspScene> {
        let mut s = GraspScene::default();
        let mut seen = std::collections::BTreeSet::new();
        for &(id, cloud) in objects {
            if id == BACKGROUND {
                return Err(PipelineError::invalid("object id", format!("{id} is reserved for the background")));
            }
            if !seen.insert(id) {
                return Err(PipelineError::invalid("object id", format!("{id} appears twice")));
            }
            let estimated;
            let cloud = if !cloud.is_empty() && !cloud.has_normals() {
                if let Some(i) = cloud.points.iter().position(|p| !p.is_finite()) {
                    return Err(PipelineError::invalid(format!("object {id} cloud"), format!("point {i} is not finite")));
                }
                let mut c = PointCloud::from_points(cloud.points.clone());
                if c.len() > 3 {
                    let k = NORMAL_NEIGHBOURS.min(c.len() - 1);
                    crate::cloud::normals::estimate_normals(
                        &mut c,
                        k,
                        crate::cloud::normals::NormalOrientation::Hemisphere(Vec3::Z),
                    )?;
                } else {
                    c.normals = vec![Vec3::ZERO; c.len()];
                }
                estimated = c;
                &estimated
            } else {
                cloud
            };
            for (i, (&p, &n)) in cloud.points.iter().zip(&cloud.normals).enumerate() {
                if !p.is_finite() || !n.is_finite() {
                    return Err(PipelineError::invalid(format!("object {id} cloud"), format!("point {i} is not finite")));
                }
                s.points.push(p);
                s.labels.push(id);
                s.normals.push(n.normalize_or_zero());
            }
        }
        for (i, &p) in background.points.iter().enumerate() {
            if !p.is_finite() {
                return Err(PipelineError::invalid("background cloud", format!("point {i} is not finite")));
            }
            s.points.push(p);
            s.labels.push(BACKGROUND);
            s.normals.push(Vec3::ZERO);
        }
        Ok(s)
    }
    /// The scene with a supporting plane `normal · p + offset = 0` (normal pointing up).
    pub fn with_support(mut self, normal: Vec3, offset: f32) -> Result<GraspScene> {
        if !(normal.is_finite() && offset.is_finite() && (normal.length() - 1.0).abs() < 1e-3) {
            return Err(PipelineError::invalid(
                "support plane",
                format!("normal {normal} / offset {offset} is not a unit plane"),
            ));
        }
        self.support = Some((normal, offset));
        Ok(self)
    }
    /// Indices of the points of object `id`.
    pub fn object_indices(&self, id: u32) -> Vec<usize> {
        (0..self.points.len()).filter(|&i| self.labels[i] == id).collect()
    }
    /// The object ids present, ascending.
    pub fn object_ids(&self) -> Vec<u32> {
        let set: std::collections::BTreeSet<u32> = self.labels.iter().copied().filter(|&l| l != BACKGROUND).collect();
        set.into_iter().collect()
    }
}
