//! NPY files (NumPy's `.npy` format, version 1.0) holding one 2-D little-endian float array in C
//! order: what `np.save` writes and `np.load` reads, so that graspnetAPI's
//! `GraspGroup().from_npy(path)` (a bare `np.load`) loads our grasps.
//!
//! Layout (numpy `lib/format.py`, "NPY format version 1.0"): the magic `\x93NUMPY`, the version
//! bytes `1, 0`, a little-endian u16 header length, then an ASCII Python dict literal
//! `{'descr': '<f8', 'fortran_order': False, 'shape': (rows, cols), }` padded with spaces and
//! ended by `\n` so that the data starts at a multiple of 64 bytes, then the raw values.
//!
//! We write `<f8` (float64): graspnetAPI builds its arrays as `np.float64` (`GraspGroup()` starts
//! from `np.zeros((0, 17), dtype=np.float64)`), so a float64 file behaves exactly like one it saved
//! itself. The reader accepts `<f8` and `<f4`, versions 1.0, 2.0 and 3.0 (u32 header length), and
//! reads the 1-D shape `(0,)` (`np.save` of an empty list) as no rows. This is the one NPY codec of
//! the workspace: the twin reads and writes its grasp files with it too.
use crate::error::{PipelineError, Result};
use std::path::Path;

const MAGIC: &[u8; 6] = b"\x93NUMPY";

/// A 2-D array of f64 in row-major (C) order.
#[derive(Debug, Clone, PartialEq)]
pub struct Array2 {
    /// Number of rows.
    pub rows: usize,
    /// Number of columns.
    pub cols: usize,
    /// `rows × cols` values, row after row.
    pub data: Vec<f64>,
}

impl Array2 {
    /// An array from rows of equal length (`cols` is needed for zero rows).
    pub fn from_rows<const N: usize>(rows: &[[f64; N]]) -> Array2 {
        Array2 { rows: rows.len(), cols: N, data: rows.iter().flat_map(|r| r.iter().copied()).collect() }
    }
    /// Row `i`.
    pub fn row(&self, i: usize) -> &[f64] {
        &self.data[i * self.cols..(i + 1) * self.cols]
    }
}

/// The bytes of an NPY v1.0 file holding `a` as `<f8`.
pub fn encode_f64(a: &Array2) -> Result<Vec<u8>> {
    if a.data.len() != a.rows * a.cols {
        return Err(PipelineError::invalid("npy array", format!("{} values for shape ({}, {})", a.data.len(), a.rows, a.cols)));
    }
    let mut header = format!("{{'descr': '<f8', 'fortran_order': False, 'shape': ({}, {}), }}", a.rows, a.cols);
    // Magic (6) + version (2) + length (2) + header + '\n' must be a multiple of 64.
    let unpadded = 10 + header.len() + 1;
    header.push_str(&" ".repeat((64 - unpadded % 64) % 64));
    header.push('\n');
    let len = u16::try_from(header.len())
        .map_err(|_| PipelineError::invalid("npy array", "header longer than 65535 bytes (use version 2.0)"))?;
    let mut out = Vec::with_capacity(10 + header.len() + 8 * a.data.len());
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&[1, 0]);
    out.extend_from_slice(&len.to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    for v in &a.data {
        out.extend_from_slice(&v.to_le_bytes());
    }
    Ok(out)
}

/// Parses an NPY file holding a 2-D little-endian float array (`<f8` or `<f4`, C order); `path`
/// names the source in errors.
pub fn decode(bytes: &[u8], path: &Path) -> Result<Array2> {
    let bad = |message: String| PipelineError::Parse { path: path.into(), message };
    if bytes.len() < 10 || &bytes[..6] != MAGIC {
        return Err(bad("not an NPY file (missing \\x93NUMPY magic)".into()));
    }
    let (header_len, start) = match bytes[6] {
        1 => (u16::from_le_bytes([bytes[8], bytes[9]]) as usize, 10),
        2 | 3 if bytes.len() >= 12 => (u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize, 12),
        v => return Err(bad(format!("unsupported NPY version {v}.{}", bytes[7]))),
    };
    let header = bytes.get(start..start + header_len).ok_or_else(|| bad("header runs past the end of the file".into()))?;
    let header = std::str::from_utf8(header).map_err(|_| bad("header is not text".into()))?;
    let field = |key: &str| -> Result<&str> {
        let k = format!("'{key}':");
        let at = header.find(&k).ok_or_else(|| bad(format!("header has no '{key}'")))?;
        Ok(header[at + k.len()..].trim_start())
    };
    let descr = field("descr")?;
    let width = if descr.starts_with("'<f8'") {
        8
    } else if descr.starts_with("'<f4'") {
        4
    } else {
        return Err(bad(format!(
            "dtype {} is not a little-endian float ('<f8' or '<f4')",
            descr.split(',').next().unwrap_or("")
        )));
    };
    if !field("fortran_order")?.starts_with("False") {
        return Err(bad("Fortran-order arrays are not supported".into()));
    }
    let shape = field("shape")?;
    let inner = shape.strip_prefix('(').and_then(|s| s.find(')').map(|end| &s[..end])).ok_or_else(|| {
        bad(format!("malformed shape `{}` (expected `(rows, cols)`)", shape.split('}').next().unwrap_or(shape).trim()))
    })?;
    let dims: Vec<usize> = inner
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| s.parse::<usize>().map_err(|_| bad(format!("bad shape entry `{s}`"))))
        .collect::<Result<_>>()?;
    let (rows, cols) = match dims[..] {
        [rows, cols] => (rows, cols),
        // `np.save` of an empty list: no rows.
        [0] => (0, 0),
        _ => return Err(bad(format!("array has shape {dims:?}, expected 2 dimensions (rows, cols)"))),
    };
    let n = rows.checked_mul(cols).ok_or_else(|| bad("shape overflows".into()))?;
    let body = &bytes[start + header_len..];
    if body.len() != n * width {
        return Err(bad(format!("{} data bytes for shape ({rows}, {cols}) of {width}-byte floats", body.len())));
    }
    let data = if width == 8 {
        body.chunks_exact(8).map(|c| f64::from_le_bytes(c.try_into().expect("8-byte chunk"))).collect()
    } else {
        body.chunks_exact(4).map(|c| f32::from_le_bytes(c.try_into().expect("4-byte chunk")) as f64).collect()
    };
    Ok(Array2 { rows, cols, data })
}

/// Writes `a` as an NPY v1.0 `<f8` file, atomically (temporary name, then rename).
pub fn write_npy(path: &Path, a: &Array2) -> Result<()> {
    write_atomic(path, &encode_f64(a)?)
}

/// Reads an NPY file written by [`write_npy`] or by `np.save` of a 2-D float array.
pub fn read_npy(path: &Path) -> Result<Array2> {
    let bytes = std::fs::read(path).map_err(|e| PipelineError::io(path, e))?;
    decode(&bytes, path)
}

/// The crate's one atomic writer (temporary sibling + rename).
pub(crate) use crate::cloud::ply::write_atomic;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_matches_the_npy_v1_spec() {
        let a = Array2 { rows: 2, cols: 17, data: (0..34).map(|i| i as f64 * 0.5).collect() };
        let b = encode_f64(&a).unwrap();
        assert_eq!(&b[..8], b"\x93NUMPY\x01\x00");
        let hl = u16::from_le_bytes([b[8], b[9]]) as usize;
        assert_eq!((10 + hl) % 64, 0, "data must start 64-byte aligned");
        let header = std::str::from_utf8(&b[10..10 + hl]).unwrap();
        assert!(header.starts_with("{'descr': '<f8', 'fortran_order': False, 'shape': (2, 17), }"));
        assert!(header.ends_with('\n'));
        assert!(header[..hl - 1].bytes().skip_while(|&c| c != b'}').skip(1).all(|c| c == b' '));
        assert_eq!(b.len(), 10 + hl + 34 * 8);
        assert_eq!(&b[10 + hl + 8..10 + hl + 16], &0.5f64.to_le_bytes());
    }

    #[test]
    fn round_trip_and_empty_array() {
        let a = Array2 { rows: 3, cols: 17, data: (0..51).map(|i| (i as f64).sin()).collect() };
        let back = decode(&encode_f64(&a).unwrap(), Path::new("mem")).unwrap();
        assert_eq!(back, a);
        let e = Array2 { rows: 0, cols: 17, data: vec![] };
        assert_eq!(decode(&encode_f64(&e).unwrap(), Path::new("mem")).unwrap(), e);
        // `np.save(path, np.array([]))` writes the 1-D shape (0,): no rows. Other 1-D shapes and a
        // shape without its parentheses are errors.
        let with_shape = |shape: &str| {
            let h = format!("{{'descr': '<f8', 'fortran_order': False, 'shape': {shape}, }}\n");
            let mut b = b"\x93NUMPY\x01\x00".to_vec();
            b.extend_from_slice(&(h.len() as u16).to_le_bytes());
            b.extend_from_slice(h.as_bytes());
            decode(&b, Path::new("mem"))
        };
        assert_eq!(with_shape("(0,)").unwrap().rows, 0);
        for bad in ["(3,)", "3, 17)", ")3, 17)"] {
            assert!(with_shape(bad).unwrap_err().to_string().contains("shape"), "{bad}");
        }
    }

    #[test]
    fn reads_float32_written_like_numpy() {
        // np.save of np.array([[1.5, -2.0]], dtype=np.float32): header padded to 64 bytes.
        let mut h = "{'descr': '<f4', 'fortran_order': False, 'shape': (1, 2), }".to_string();
        while !(10 + h.len() + 1).is_multiple_of(64) {
            h.push(' ');
        }
        h.push('\n');
        let mut b = b"\x93NUMPY\x01\x00".to_vec();
        b.extend_from_slice(&(h.len() as u16).to_le_bytes());
        b.extend_from_slice(h.as_bytes());
        b.extend_from_slice(&1.5f32.to_le_bytes());
        b.extend_from_slice(&(-2.0f32).to_le_bytes());
        let a = decode(&b, Path::new("mem")).unwrap();
        assert_eq!((a.rows, a.cols, a.data.clone()), (1, 2, vec![1.5, -2.0]));
    }

    #[test]
    fn malformed_files_are_errors() {
        let good = encode_f64(&Array2 { rows: 1, cols: 2, data: vec![1.0, 2.0] }).unwrap();
        assert!(decode(b"PK\x03\x04", Path::new("x")).is_err());
        assert!(decode(&good[..good.len() - 1], Path::new("x")).is_err());
        let replace = |from: &str, to: &str| {
            assert_eq!(from.len(), to.len());
            let mut v = good.clone();
            let at = v.windows(from.len()).position(|w| w == from.as_bytes()).unwrap();
            v[at..at + to.len()].copy_from_slice(to.as_bytes());
            v
        };
        assert!(decode(&replace("'<f8'", "'>f8'"), Path::new("x")).is_err());
        assert!(decode(&replace("'<f8'", "'<i8'"), Path::new("x")).is_err());
        assert!(decode(&replace("False", "True "), Path::new("x")).is_err());
        let one_d = replace("(1, 2)", "(2,)  ");
        assert!(decode(&one_d, Path::new("x")).is_err());
    }
}
