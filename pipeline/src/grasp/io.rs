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
    parse_grasps_json(&text, path)
}

/// [`read_grasps_json`] of the text `text` read from `path` (which errors name).
fn parse_grasps_json(text: &str, path: &Path) -> Result<(Vec<Grasp>, GraspsFile)> {
    let file: GraspsFile = serde_json::from_str(text)
        .map_err(|e| PipelineError::Parse { path: path.into(), message: format!("not a grasps.json: {e}") })?;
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

/// Reads grasps from a `.npy` file (graspnetAPI's array, see [`read_grasps_npy`]) or a `.json`
/// file (a list of 17-number rows, or the pipeline's `grasps.json`), chosen by extension.
pub fn read_grasps(path: &Path) -> Result<Vec<Grasp>> {
    let parse = |message: String| PipelineError::Parse { path: path.into(), message };
    match path.extension().and_then(|e| e.to_str()).map(|e| e.to_ascii_lowercase()).as_deref() {
        Some("npy") => read_grasps_npy(path),
        Some("json") => {
            let text = std::fs::read_to_string(path).map_err(|e| PipelineError::io(path, e))?;
            if !text.trim_start().starts_with('[') {
                return Ok(parse_grasps_json(&text, path)?.0);
            }
            let rows: Vec<Vec<f64>> = serde_json::from_str(&text).map_err(|e| parse(format!("not a list of grasp rows: {e}")))?;
            rows.iter().enumerate().map(|(i, r)| Grasp::from_row(r).map_err(|e| parse(format!("row {i}: {e}")))).collect()
        }
        _ => Err(parse("grasp files must end in .npy or .json".into())),
    }
}

/// Writes grasps as graspnetAPI's float64 `(n, 17)` `.npy` array (loadable with
/// `GraspGroup().from_npy`), atomically.
pub fn write_grasps_npy(path: &Path, grasps: &[Grasp]) -> Result<()> {
    write_npy(path, &grasp_array(grasps))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grasp::rotation_from_approach;

    fn sample(object_id: u32) -> Grasp {
        Grasp {
            score: 0.7,
            width: 0.06,
            height: 0.02,
            depth: 0.02,
            rotation: rotation_from_approach(Vec3::new(0.3, -0.2, -0.9), 0.4),
            translation: Vec3::new(0.1, -0.2, 0.05),
            object_id,
            mu_min: 0.4,
            contacts: [Vec3::ZERO; 2],
            contact_normals: [Vec3::ZERO; 2],
        }
    }

    #[test]
    fn npy_and_row_lists_round_trip_and_float32_files_are_read() {
        let dir = std::env::temp_dir().join(format!("grasp-io-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("g.npy");
        write_grasps_npy(&p, &[sample(1), sample(3)]).unwrap();
        let bytes = std::fs::read(&p).unwrap();
        assert_eq!((bytes.len() - 2 * 17 * 8) % 64, 0, "data starts on a 64-byte boundary");
        let back = read_grasps(&p).unwrap();
        assert_eq!(back.iter().map(|g| g.object_id).collect::<Vec<_>>(), [1, 3]);
        assert_eq!(back[1].to_row(), sample(3).to_row());
        let rows: Vec<Vec<f64>> = [sample(2)].iter().map(|g| g.to_row().to_vec()).collect();
        let j = dir.join("rows.json");
        std::fs::write(&j, serde_json::to_string(&rows).unwrap()).unwrap();
        assert_eq!(read_grasps(&j).unwrap()[0].to_row(), sample(2).to_row());
        // A float32 file as numpy writes it.
        let mut header = "{'descr': '<f4', 'fortran_order': False, 'shape': (1, 17), }".to_string();
        while !(10 + header.len() + 1).is_multiple_of(64) {
            header.push(' ');
        }
        header.push('\n');
        let mut f32b = b"\x93NUMPY\x01\x00".to_vec();
        f32b.extend_from_slice(&(header.len() as u16).to_le_bytes());
        f32b.extend_from_slice(header.as_bytes());
        for v in sample(5).to_row() {
            f32b.extend_from_slice(&(v as f32).to_le_bytes());
        }
        let f = dir.join("f32.npy");
        std::fs::write(&f, f32b).unwrap();
        let g = read_grasps(&f).unwrap();
        assert_eq!((g.len(), g[0].object_id, g[0].width), (1, 5, 0.06));
        std::fs::remove_dir_all(dir).ok();
    }

    #[test]
    fn bad_grasp_files_name_the_file_and_the_problem() {
        let dir = std::env::temp_dir().join(format!("grasp-io-bad-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let cases: [(&str, &[u8], &str); 8] = [
            ("a.npy", b"hello", "not an NPY file"),
            ("b.json", b"[[1, 2, 3]]", "has 3 columns"),
            ("c.json", b"{\"grasps\": 4}", "not a grasps.json"),
            ("d.json", b"[[0, 0.05, 0.02, 0.02, 2, 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1]]", "not a proper orthonormal"),
            ("e.txt", b"", ".npy or .json"),
            ("f.json", b"[[0, 0.05, 0.02, 0.02, 1, 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1.5]]", "object_id"),
            ("g.json", b"[[0, 0.05, 0.02, 0.02, 1, 0, 0, 0, 1, 0, 0, 0, 1, 1e30, 0, 0, 1]]", "farther than"),
            ("h.json", b"[[0, \"a\"]]", "not a list of grasp rows"),
        ];
        for (name, bytes, needle) in cases {
            let p = dir.join(name);
            std::fs::write(&p, bytes).unwrap();
            let msg = read_grasps(&p).unwrap_err().to_string();
            assert!(msg.contains(needle) && msg.contains(name), "{name}: `{msg}` lacks `{needle}`");
        }
        let msg = read_grasps(&dir.join("missing.npy")).unwrap_err().to_string();
        assert!(msg.contains("missing.npy"));
        std::fs::remove_dir_all(dir).ok();
    }
}
