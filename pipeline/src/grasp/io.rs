//! Grasp files: `grasps.npy` (graspnetAPI's 17-column float64 array, loadable with
//! `GraspGroup().from_npy`) and `grasps.json` (the same rows plus μ_min, contacts and the
//! per-object reports), both written atomically.
use super::gripper::{GRASP_ARRAY_LEN, Grasp};
use super::npy::{Array2, read_npy, write_atomic, write_npy};
use super::{GraspPrediction, ObjectReport};
use crate::error::{PipelineError, Result};
use glam::Vec3;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Version of the `grasps.json` layout.
pub const GRASPS_JSON_VERSION: u32 = 1;

/// One grasp in `grasps.json`: graspnetAPI's row and the scorer's extras (world frame, m).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GraspRecord {
    /// The 17 columns `[score, width, height, depth, R(9, row-major), t(3), object_id]`.
    pub row: Vec<f64>,
    /// Smallest grid μ in force closure.
    pub mu_min: f32,
    /// Left and right contact points, m.
    pub contacts: [Vec3; 2],
    /// Outward contact normals.
    pub contact_normals: [Vec3; 2],
}

/// The content of `grasps.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GraspsFile {
    /// [`GRASPS_JSON_VERSION`].
    pub format_version: u32,
    /// Column names of `row`, graspnetAPI order.
    pub columns: Vec<String>,
    /// The grasps, by object id then decreasing score.
    pub grasps: Vec<GraspRecord>,
    /// Per-object reports.
    pub objects: Vec<ObjectReport>,
    /// Why there are no grasps, when there are none.
    pub reason: Option<String>,
}

/// graspnetAPI's column names.
pub fn column_names() -> Vec<String> {
    let mut c: Vec<String> = ["score", "width", "height", "depth"].iter().map(|s| s.to_string()).collect();
    for i in 0..3 {
        for j in 0..3 {
            c.push(format!("r{i}{j}"));
        }
    }
    c.extend(["tx", "ty", "tz", "object_id"].iter().map(|s| s.to_string()));
    c
}

/// The grasps as graspnetAPI's `(n, 17)` array.
pub fn grasp_array(grasps: &[Grasp]) -> Array2 {
    Array2::from_rows(&grasps.iter().map(Grasp::to_row).collect::<Vec<_>>())
}

/// Writes `dir/grasps.npy` and `dir/grasps.json`.
pub fn write_prediction(dir: &Path, prediction: &GraspPrediction) -> Result<()> {
    write_npy(&dir.join("grasps.npy"), &grasp_array(&prediction.grasps))?;
    let file = GraspsFile {
        format_version: GRASPS_JSON_VERSION,
        columns: column_names(),
        grasps: prediction
            .grasps
            .iter()
            .map(|g| GraspRecord {
                row: g.to_row().to_vec(),
                mu_min: g.mu_min,
                contacts: g.contacts,
                contact_normals: g.contact_normals,
            })
            .collect(),
        objects: prediction.objects.clone(),
        reason: prediction.reason.clone(),
    };
    let json = serde_json::to_string_pretty(&file).map_err(|e| PipelineError::invalid("grasps.json", e.to_string()))?;
    write_atomic(&dir.join("grasps.json"), json.as_bytes())
}

/// Reads a graspnetAPI `.npy` grasp array (ours or `GraspGroup.save_npy`'s) into grasps; checks
/// the column count and each rotation (see [`Grasp::from_row`]).
pub fn read_grasps_npy(path: &Path) -> Result<Vec<Grasp>> {
    let a = read_npy(path)?;
    if a.rows > 0 && a.cols != GRASP_ARRAY_LEN {
        return Err(PipelineError::Parse {
            path: path.into(),
            message: format!("{} columns, expected {GRASP_ARRAY_LEN}", a.cols),
        });
    }
    (0..a.rows)
        .map(|i| {
            Grasp::from_row(a.row(i)).map_err(|e| PipelineError::Parse { path: path.into(), message: format!("row {i}: {e}") })
        })
        .collect()
}

/// Reads `grasps.json`, keeping μ_min and the contacts.
pub fn read_grasps_json(path: &Path) -> Result<(Vec<Grasp>, GraspsFile)> {
    let text = std::fs::read_to_string(path).map_err(|e| PipelineError::io(path, e))?;
    let file: GraspsFile =
        serde_json::from_str(&text).map_err(|e| PipelineError::Parse { path: path.into(), message: e.to_string() })?;
    if file.format_version != GRASPS_JSON_VERSION {
        return Err(PipelineError::Parse {
            path: path.into(),
            message: format!("format_version {} is not {GRASPS_JSON_VERSION}", file.format_version),
        });
    }
    let grasps = file
        .grasps
        .iter()
        .enumerate()
        .map(|(i, r)| {
            let mut g = Grasp::from_row(&r.row)
                .map_err(|e| PipelineError::Parse { path: path.into(), message: format!("grasp {i}: {e}") })?;
            g.mu_min = r.mu_min;
            g.contacts = r.contacts;
            g.contact_normals = r.contact_normals;
            Ok(g)
        })
        .collect::<Result<Vec<_>>>()?;
    Ok((grasps, file))
}
