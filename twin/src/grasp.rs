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
//!   C order. [`read_npy`] / [`write_npy`] implement the NumPy format (versions 1–3) for these.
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

/// A 2-D array of f64 in C (row-major) order.
#[derive(Debug, Clone, PartialEq)]
pub struct Array2 {
    /// Number of rows.
    pub rows: usize,
    /// Number of columns.
    pub cols: usize,
    /// `rows × cols` values, row-major.
    pub data: Vec<f64>,
}

impl Array2 {
    /// Row `i`.
    pub fn row(&self, i: usize) -> &[f64] {
        &self.data[i * self.cols..(i + 1) * self.cols]
    }
}

/// Reads a 2-D little-endian `<f8` or `<f4` C-order `.npy` file (NumPy format 1.0–3.0).
pub fn read_npy(path: &Path) -> Result<Array2> {
    let bytes = std::fs::read(path).map_err(|e| TwinError::io(path, e))?;
    parse_npy(&bytes).map_err(|m| TwinError::parse(path, m))
}

/// Parses the bytes of an `.npy` file (see [`read_npy`]); the error says what is wrong.
pub fn parse_npy(bytes: &[u8]) -> std::result::Result<Array2, String> {
    if bytes.len() < 10 || &bytes[..6] != b"\x93NUMPY" {
        return Err("not a NumPy .npy file (bad magic)".into());
    }
    let major = bytes[6];
    let (header_len, start) = match major {
        1 => (u16::from_le_bytes([bytes[8], bytes[9]]) as usize, 10),
        2 | 3 => {
            if bytes.len() < 12 {
                return Err("truncated header".into());
            }
            (u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize, 12)
        }
        v => return Err(format!("unsupported .npy format version {v}")),
    };
    let header = bytes.get(start..start + header_len).ok_or("truncated header")?;
    let header = std::str::from_utf8(header).map_err(|_| "header is not text")?;
    let field = |key: &str| -> std::result::Result<&str, String> {
        let k = header.find(&format!("'{key}'")).ok_or(format!("header has no '{key}'"))?;
        let rest = &header[k + key.len() + 2..];
        let colon = rest.find(':').ok_or(format!("header field '{key}' has no value"))?;
        Ok(rest[colon + 1..].trim_start())
    };
    let descr = field("descr")?;
    let elem = if descr.starts_with("'<f8'") {
        8
    } else if descr.starts_with("'<f4'") {
        4
    } else {
        let end = descr.find(',').unwrap_or(descr.len());
        return Err(format!("dtype {} is not supported (need little-endian float64 '<f8' or float32 '<f4')", &descr[..end]));
    };
    if !field("fortran_order")?.starts_with("False") {
        return Err("Fortran-order arrays are not supported (save with C order)".into());
    }
    let shape = field("shape")?;
    let shape = shape.strip_prefix('(').and_then(|s| s.find(')').map(|end| &s[..end])).ok_or_else(|| {
        format!("malformed shape `{}` (expected `(rows, cols)`)", shape.split('}').next().unwrap_or(shape).trim())
    })?;
    let dims: Vec<usize> = shape
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| s.parse::<usize>().map_err(|_| format!("malformed shape entry `{s}`")))
        .collect::<std::result::Result<_, _>>()?;
    let (rows, cols) = match dims.as_slice() {
        [r, c] => (*r, *c),
        [c] if *c == 0 => (0, GRASP_ROW_LEN),
        _ => return Err(format!("array has shape {dims:?}, expected 2 dimensions (n, {GRASP_ROW_LEN})")),
    };
    let body = &bytes[start + header_len..];
    let needed = rows.checked_mul(cols).and_then(|n| n.checked_mul(elem)).ok_or("shape overflows")?;
    if body.len() != needed {
        return Err(format!("data holds {} bytes, the shape ({rows}, {cols}) needs {needed}", body.len()));
    }
    let data = if elem == 8 {
        body.chunks_exact(8).map(|c| f64::from_le_bytes(c.try_into().expect("8-byte chunk"))).collect()
    } else {
        body.chunks_exact(4).map(|c| f32::from_le_bytes(c.try_into().expect("4-byte chunk")) as f64).collect()
    };
    Ok(Array2 { rows, cols, data })
}

/// The bytes of a float64 `.npy` file (format 1.0) holding `array`.
pub fn npy_bytes(array: &Array2) -> Vec<u8> {
    let mut header = format!("{{'descr': '<f8', 'fortran_order': False, 'shape': ({}, {}), }}", array.rows, array.cols);
    // Pad so that the data starts on a 64-byte boundary, header ending in '\n'.
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(' ');
    }
    header.push('\n');
    let mut out = Vec::with_capacity(10 + header.len() + 8 * array.data.len());
    out.extend_from_slice(b"\x93NUMPY\x01\x00");
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    for v in &array.data {
        out.extend_from_slice(&v.to_le_bytes());
    }
    out
}

/// Writes `array` as a float64 `.npy` file (temporary name + rename).
pub fn write_npy(path: &Path, array: &Array2) -> Result<()> {
    Ok(scenes::mesh::write_atomic(path, &npy_bytes(array))?)
}

/// Reads grasps from a `.npy` or `.json` file (by extension, see the module notes).
pub fn read_grasps(path: &Path) -> Result<Vec<Grasp>> {
    let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
    let rows: Vec<Vec<f64>> = match ext.as_str() {
        "npy" => {
            let a = read_npy(path)?;
            if a.cols != GRASP_ROW_LEN {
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
        let a = parse_npy(&f32b).unwrap();
        assert_eq!((a.rows, a.cols), (1, 17));
        assert!((a.data[1] - 0.06).abs() < 1e-7);
        std::fs::remove_dir_all(dir).ok();
    }

    #[test]
    fn bad_grasp_files_name_the_problem() {
        let dir = std::env::temp_dir().join(format!("twin-badg-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let cases: [(&str, &[u8], &str); 7] = [
            ("a.npy", b"hello", "bad magic"),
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
            let e = parse_npy(&b).unwrap_err();
            assert!(e.contains("shape"), "{shape}: {e}");
        }
    }
}
