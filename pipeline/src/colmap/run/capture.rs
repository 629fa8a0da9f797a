//! The views of a capture as COLMAP gets them, and the check of the database cameras.
use crate::colmap::database;
use crate::colmap::model::{ColmapCamera, ImageIds};
use crate::error::{PipelineError, Result};
use scenes::Camera;
use scenes::frame::TransformsJson;
use std::path::{Path, PathBuf};

/// The views of a `transforms.json`: cameras and image names relative to its folder.
pub(super) struct Capture {
    pub(super) image_dir: PathBuf,
    pub(super) cameras: Vec<Camera>,
    pub(super) names: Vec<String>,
}

impl Capture {
    pub(super) fn load(transforms_json: &Path) -> Result<Self> {
        let tj = TransformsJson::load(transforms_json)
            .map_err(|e| PipelineError::Parse { path: transforms_json.into(), message: e.to_string() })?;
        let image_dir = transforms_json.parent().map(Path::to_path_buf).unwrap_or_default();
        let image_dir = if image_dir.as_os_str().is_empty() { PathBuf::from(".") } else { image_dir };
        let mut names = Vec::new();
        for (i, frame) in tj.frames.iter().enumerate() {
            let name = frame.file_path.trim_start_matches("./").to_string();
            let bad = |why: &str| PipelineError::Parse {
                path: transforms_json.into(),
                message: format!("frames[{i}].file_path `{}`: {why}", frame.file_path),
            };
            if name.is_empty() || name.chars().any(char::is_whitespace) {
                return Err(bad("COLMAP image names must be non-empty and contain no spaces"));
            }
            if Path::new(&name).is_absolute()
                || Path::new(&name).components().any(|c| matches!(c, std::path::Component::ParentDir))
            {
                return Err(bad("must be a path inside the transforms.json folder"));
            }
            if !image_dir.join(&name).is_file() {
                return Err(bad(&format!("image not found at {}", image_dir.join(&name).display())));
            }
            if names.contains(&name) {
                return Err(bad("the same image appears twice"));
            }
            names.push(name);
        }
        Ok(Capture { image_dir, cameras: tj.cameras(), names })
    }

    /// The database ids of our images in our order; the error names the first image COLMAP lacks.
    pub(super) fn ids_in_order(&self, ids: &[ImageIds]) -> std::result::Result<Vec<ImageIds>, String> {
        self.names.iter().map(|n| ids.iter().find(|i| &i.name == n).cloned().ok_or_else(|| format!("image `{n}`"))).collect()
    }
}

/// Checks that the database cameras now hold exactly our PINHOLE intrinsics.
pub(super) fn check_database_cameras(db: &Path, cameras: &[ColmapCamera]) -> Result<()> {
    let rows = database::read_cameras(db)?;
    for c in cameras {
        let row = rows.iter().find(|r| r.camera_id == c.camera_id);
        let ok = row.is_some_and(|r| {
            r.model == crate::colmap::model::PINHOLE_MODEL_ID
                && r.width == c.width
                && r.height == c.height
                && r.params == c.params()
        });
        if !ok {
            return Err(PipelineError::invalid(
                "COLMAP database camera",
                format!("{}: camera {} is {row:?} after setting it to {c:?}", db.display(), c.camera_id),
            ));
        }
    }
    Ok(())
}
