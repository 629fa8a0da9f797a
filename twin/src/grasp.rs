//! Grasps in graspnetAPI's convention and the files that carry them.
//!
//! # Gripper frame (graspnetAPI)
//! A grasp is a rigid transform gripper→world (world frame, m): the rotation's columns are the
//! gripper's axes, x = approach (from the palm towards the object), y = closing axis (from the
//! left finger to the right one), z = x × y (across the pads); the translation is the grasp
//! point. The fingertips lie at x = `depth` past the grasp point, the fingers' inner faces at
//! y = ±`width`/2.
//!
//! # Files
//! - `.npy`: graspnetAPI's `(n, 17)` array `[score, width, height, depth, R(9, row-major), t(3),
//!   object_id]` as written by `GraspGroup.save_npy` (float64) or as float32; little-endian,
//!   C order, read and written with the workspace's one NPY codec (`pipeline::grasp::npy`).
//! - `.json`: either a bare list of 17-number rows, or an object with a `grasps` list whose
//!   items carry such a `row` (the pipeline's `grasps.json`).
use crate::error::{Result, TwinError};
use glam::{DMat3, DVec3};
use std::path::Path;

/// Number of columns of graspnetAPI's grasp array.
pub const GRASP_ROW_LEN: usize = 17;

/// One grasp, world frame (m, rad).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Grasp {
    /// Predicted quality (not used by the twin, carried through).
    pub score: f64,
    /// Opening between the fingers at the grasp, m.
    pub width: f64,
    /// Extent of the fingers along the gripper's z axis (graspnetAPI "height"), m.
    pub height: f64,
    /// How far the fingertips reach past the grasp point along the approach, m.
    pub depth: f64,
    /// `world_from_gripper` rotation, columns = approach, closing, height axes.
    pub rotation: DMat3,
    /// Grasp point in the world frame, m.
    pub translation: DVec3,
    /// Instance id of the object it targets (scene object id).
    pub object_id: i64,
}

impl Grasp {
    /// Parses one 17-column row; `index` names it in errors. The rotation must be orthonormal
    /// and right-handed within 1e-3; it is re-orthonormalised.
    pub fn from_row(row: &[f64], index: usize) -> Result<Grasp> {
        let what = || format!("grasp {index}");
        if row.len() != GRASP_ROW_LEN {
            return Err(TwinError::invalid(what(), format!("has {} columns, expected {GRASP_ROW_LEN}", row.len())));
        }
        if let Some(c) = row.iter().position(|v| !v.is_finite()) {
            return Err(TwinError::invalid(what(), format!("column {c} is not finite")));
        }
        let far = pipeline::grasp::gripper::MAX_GRASP_DISTANCE;
        if let Some(c) = (13..16).find(|&c| row[c].abs() > far) {
            return Err(TwinError::invalid(
                what(),
                format!("translation column {c} = {} m is farther than {far} m from the world origin", row[c]),
            ));
        }
        let (width, depth) = (row[1], row[3]);
        if !(0.0..=0.5).contains(&width) {
            return Err(TwinError::invalid(what(), format!("width {width} m outside [0, 0.5]")));
        }
        if !(-0.2..=0.2).contains(&depth) {
            return Err(TwinError::invalid(what(), format!("depth {depth} m outside [-0.2, 0.2]")));
        }
        let r = DMat3::from_cols_array(&[row[4], row[7], row[10], row[5], row[8], row[11], row[6], row[9], row[12]]);
        let rtr = r.transpose() * r;
        let off = (rtr - DMat3::IDENTITY).to_cols_array().iter().fold(0.0f64, |m, v| m.max(v.abs()));
        if off > 1e-3 || r.determinant() < 0.0 {
            return Err(TwinError::invalid(
                what(),
                format!("R is not a rotation (|RᵀR − I| = {off:.2e}, det = {:.3})", r.determinant()),
            ));
        }
        let x = r.x_axis.normalize();
        let y = (r.y_axis - x * x.dot(r.y_axis)).normalize();
        let id = row[16];
        if id.fract() != 0.0 || id < 0.0 {
            return Err(TwinError::invalid(what(), format!("object_id {id} is not a non-negative integer")));
        }
        Ok(Grasp {
            score: row[0],
            width,
            height: row[2],
            depth,
            rotation: DMat3::from_cols(x, y, x.cross(y)),
            translation: DVec3::new(row[13], row[14], row[15]),
            object_id: id as i64,
        })
    }

    /// The 17-column row (R row-major).
    pub fn to_row(&self) -> [f64; GRASP_ROW_LEN] {
        let r = self.rotation;
        let t = self.translation;
        [
            self.score,
            self.width,
            self.height,
            self.depth,
            r.x_axis.x,
            r.y_axis.x,
            r.z_axis.x,
            r.x_axis.y,
            r.y_axis.y,
            r.z_axis.y,
            r.x_axis.z,
            r.y_axis.z,
            r.z_axis.z,
            t.x,
            t.y,
            t.z,
            self.object_id as f64,
        ]
    }

    /// Approach axis (gripper x) in the world frame.
    pub fn approach(&self) -> DVec3 {
        self.rotation.x_axis
    }
}

pub use pipeline::grasp::npy::Array2;

/// Reads a 2-D little-endian `<f8` or `<f4` C-order `.npy` file (NumPy format 1.0–3.0) with the
/// workspace's one NPY codec (`pipeline::grasp::npy`).
pub fn read_npy(path: &Path) -> Result<Array2> {
    let bytes = std::fs::read(path).map_err(|e| TwinError::io(path, e))?;
    pipeline::grasp::npy::decode(&bytes, path).map_err(|e| match e {
        pipeline::PipelineError::Parse { message, .. } => TwinError::parse(path, message),
        other => TwinError::parse(path, other.to_string()),
    })
}

/// Writes `array` as a float64 `.npy` file (format 1.0; temporary name + rename).
pub fn write_npy(path: &Path, array: &Array2) -> Result<()> {
    let bytes = pipeline::grasp::npy::encode_f64(array).map_err(|e| TwinError::invalid("npy array", e.to_string()))?;
    Ok(scenes::mesh::write_atomic(path, &bytes)?)
}

/// Reads grasps from a `.npy` or `.json` file (by extension, see the module notes).
pub fn read_grasps(path: &Path) -> Result<Vec<Grasp>> {
    let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
    let rows: Vec<Vec<f64>> = match ext.as_str() {
        "npy" => {
            let a = read_npy(path)?;
            if a.rows > 0 && a.cols != GRASP_ROW_LEN {
                return Err(TwinError::parse(path, format!("array has {} columns, expected {GRASP_ROW_LEN}", a.cols)));
            }
            (0..a.rows).map(|i| a.row(i).to_vec()).collect()
        }
        "json" => {
            let text = std::fs::read_to_string(path).map_err(|e| TwinError::io(path, e))?;
            let v: serde_json::Value = serde_json::from_str(&text).map_err(|e| TwinError::parse(path, e.to_string()))?;
            json_rows(&v).map_err(|m| TwinError::parse(path, m))?
        }
        _ => return Err(TwinError::parse(path, "grasp files must end in .npy or .json")),
    };
    rows.iter()
        .enumerate()
        .map(|(i, r)| {
            Grasp::from_row(r, i).map_err(|e| match e {
                TwinError::Invalid { what, reason } => TwinError::parse(path, format!("{what}: {reason}")),
                e => e,
            })
        })
        .collect()
}

fn json_rows(v: &serde_json::Value) -> std::result::Result<Vec<Vec<f64>>, String> {
    let list = match v {
        serde_json::Value::Array(a) => a,
        serde_json::Value::Object(o) => {
            o.get("grasps").and_then(|g| g.as_array()).ok_or("expected a list of rows or an object with a `grasps` list")?
        }
        _ => return Err("expected a list of rows or an object with a `grasps` list".into()),
    };
    list.iter()
        .enumerate()
        .map(|(i, item)| {
            let row = match item {
                serde_json::Value::Object(o) => o.get("row").ok_or(format!("grasps[{i}] has no `row`"))?,
                other => other,
            };
            let arr = row.as_array().ok_or(format!("grasps[{i}]: the row is not a list of numbers"))?;
            arr.iter().enumerate().map(|(c, x)| x.as_f64().ok_or(format!("grasps[{i}][{c}] is not a number"))).collect()
        })
        .collect()
}

/// Writes grasps as graspnetAPI's float64 `(n, 17)` `.npy` array.
pub fn write_grasps_npy(path: &Path, grasps: &[Grasp]) -> Result<()> {
    let data = grasps.iter().flat_map(|g| g.to_row()).collect();
    write_npy(path, &Array2 { rows: grasps.len(), cols: GRASP_ROW_LEN, data })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Grasp {
        let r = DMat3::from_rotation_z(0.3) * DMat3::from_rotation_y(1.2);
        Grasp {
            score: 0.7,
            width: 0.06,
            height: 0.02,
            depth: 0.02,
            rotation: r,
            translation: DVec3::new(0.1, -0.2, 0.05),
            object_id: 3,
        }
    }

    #[test]
    fn rows_round_trip() {
        let g = sample();
        let back = Grasp::from_row(&g.to_row(), 0).unwrap();
        assert!((back.rotation - g.rotation).to_cols_array().iter().all(|v| v.abs() < 1e-12));
        assert_eq!(back.translation, g.translation);
        assert_eq!(back.object_id, 3);
        // Row-major: column 5 is R01, the x component of the closing axis.
        assert_eq!(g.to_row()[5], g.rotation.y_axis.x);
    }

    #[test]
    fn npy_round_trips_f64_and_reads_f32() {
        let dir = std::env::temp_dir().join(format!("twin-npy-{}", std::process::id()));
        let p = dir.join("g.npy");
        write_grasps_npy(&p, &[sample(), sample()]).unwrap();
        let bytes = std::fs::read(&p).unwrap();
        assert_eq!((bytes.len() - 2 * 17 * 8) % 64, 0, "data starts on a 64-byte boundary");
        let back = read_grasps(&p).unwrap();
        assert_eq!(back.len(), 2);
        assert_eq!(back[1].to_row()[13..16], sample().to_row()[13..16]);
        // A float32 file as numpy writes it.
        let mut header = "{'descr': '<f4', 'fortran_order': False, 'shape': (1, 17), }".to_string();
        while !(10 + header.len() + 1).is_multiple_of(64) {
            header.push(' ');
        }
        header.push('\n');
        let mut f32b = b"\x93NUMPY\x01\x00".to_vec();
        f32b.extend_from_slice(&(header.len() as u16).to_le_bytes());
        f32b.extend_from_slice(header.as_bytes());
        for v in sample().to_row() {
            f32b.extend_from_slice(&(v as f32).to_le_bytes());
        }
        let a = pipeline::grasp::npy::decode(&f32b, Path::new("f32.npy")).unwrap();
        assert_eq!((a.rows, a.cols), (1, 17));
        assert!((a.data[1] - 0.06).abs() < 1e-7);
        std::fs::remove_dir_all(dir).ok();
    }

    #[test]
    fn bad_grasp_files_name_the_problem() {
        let dir = std::env::temp_dir().join(format!("twin-badg-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let cases: [(&str, &[u8], &str); 7] = [
            ("a.npy", b"hello", "not an NPY file"),
            ("b.json", b"[[1, 2, 3]]", "has 3 columns"),
            ("c.json", b"{\"grasps\": 4}", "grasps"),
            ("d.json", b"[[0, 0.05, 0.02, 0.02, 2, 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1]]", "not a rotation"),
            ("e.txt", b"", ".npy or .json"),
            ("f.json", b"[[0, 0.05, 0.02, 0.02, 1, 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1.5]]", "object_id"),
            ("g.json", b"[[0, 0.05, 0.02, 0.02, 1, 0, 0, 0, 1, 0, 0, 0, 1, 1e30, 0, 0, 1]]", "farther than"),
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

    #[test]
    fn a_malformed_npy_shape_is_an_error_not_a_panic() {
        // Found by bench/tests/fuzz_readers.rs: `')'` right after the key used to panic on a slice.
        for shape in [")3, 17)", "3, 17)", "(3, 17", "(18446744073709551615, 17)"] {
            let header = format!("{{'descr': '<f8', 'fortran_order': False, 'shape': {shape}, }}\n");
            let mut b = b"\x93NUMPY\x01\x00".to_vec();
            b.extend_from_slice(&(header.len() as u16).to_le_bytes());
            b.extend_from_slice(header.as_bytes());
            let e = pipeline::grasp::npy::decode(&b, Path::new("s.npy")).unwrap_err().to_string();
            assert!(e.contains("shape"), "{shape}: {e}");
        }
    }
}
