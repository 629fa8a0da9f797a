//! Writing a point cloud as PLY, atomic file writes, and checks that outputs can be written.
use super::PlyEncoding;
use crate::cloud::PointCloud;
use crate::error::{PipelineError, Result};
use glam::Vec3;
use std::path::Path;

/// Writes `cloud` as PLY in `encoding`, atomically (temporary file, then rename). Fails on
/// attribute arrays whose length differs from the points'.
pub fn write_ply(path: &Path, cloud: &PointCloud, encoding: PlyEncoding) -> Result<()> {
    let bytes = encode_ply(cloud, encoding)?;
    write_atomic(path, &bytes)
}

/// Encodes `cloud` as PLY bytes (see [`write_ply`]).
pub fn encode_ply(cloud: &PointCloud, encoding: PlyEncoding) -> Result<Vec<u8>> {
    let n = cloud.len();
    for (what, len) in [("normals", cloud.normals.len()), ("colors", cloud.colors.len())] {
        if len != 0 && len != n {
            return Err(PipelineError::invalid(format!("cloud.{what}"), format!("{len} entries for {n} points")));
        }
    }
    let (normals, colours) = (cloud.has_normals(), cloud.has_colors());
    let format = match encoding {
        PlyEncoding::Ascii => "ascii",
        PlyEncoding::BinaryLittleEndian => "binary_little_endian",
        PlyEncoding::BinaryBigEndian => "binary_big_endian",
    };
    let mut out = format!(
        "ply\nformat {format} 1.0\ncomment glassgrasp point cloud (m)\nelement vertex {n}\nproperty float x\nproperty float y\nproperty float z\n"
    );
    if normals {
        out.push_str("property float nx\nproperty float ny\nproperty float nz\n");
    }
    if colours {
        out.push_str("property uchar red\nproperty uchar green\nproperty uchar blue\n");
    }
    out.push_str("end_header\n");
    let to_u8 = |c: f32| (c.clamp(0.0, 1.0) * 255.0).round() as u8;
    let mut bytes = out.into_bytes();
    if encoding == PlyEncoding::Ascii {
        use std::fmt::Write;
        let mut s = String::with_capacity(n * 48);
        for i in 0..n {
            let p = cloud.points[i];
            let _ = write!(s, "{} {} {}", p.x, p.y, p.z);
            if normals {
                let q = cloud.normals[i];
                let _ = write!(s, " {} {} {}", q.x, q.y, q.z);
            }
            if colours {
                let c = cloud.colors[i];
                let _ = write!(s, " {} {} {}", to_u8(c.x), to_u8(c.y), to_u8(c.z));
            }
            s.push('\n');
        }
        bytes.extend_from_slice(s.as_bytes());
    } else {
        let big = encoding == PlyEncoding::BinaryBigEndian;
        let put = |bytes: &mut Vec<u8>, v: Vec3| {
            for x in v.to_array() {
                bytes.extend_from_slice(&if big { x.to_be_bytes() } else { x.to_le_bytes() });
            }
        };
        bytes.reserve(n * (12 + if normals { 12 } else { 0 } + if colours { 3 } else { 0 }));
        for i in 0..n {
            put(&mut bytes, cloud.points[i]);
            if normals {
                put(&mut bytes, cloud.normals[i]);
            }
            if colours {
                let c = cloud.colors[i];
                bytes.extend_from_slice(&[to_u8(c.x), to_u8(c.y), to_u8(c.z)]);
            }
        }
    }
    Ok(bytes)
}

/// Writes `bytes` to `path` through a temporary file in the same folder and a rename, creating
/// the folder when needed. When the write or the rename fails (a full disk, `path` a folder) the
/// temporary file is removed and `path` is left as it was.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    scenes::mesh::write_atomic_with(path, bytes, |p, e| PipelineError::io(p, e))
}

/// Checks, before any expensive work, that output files can be written into the folder `dir`:
/// creates it (with its parents) and writes and removes a probe file in it. The error names the
/// folder.
pub fn check_output_folder(dir: &Path) -> Result<()> {
    let dir = if dir.as_os_str().is_empty() { Path::new(".") } else { dir };
    std::fs::create_dir_all(dir).map_err(|e| PipelineError::io(dir, e))?;
    let probe = dir.join(format!(".glassgrasp-probe-{}", std::process::id()));
    std::fs::write(&probe, b"").map_err(|e| PipelineError::io(dir, e))?;
    std::fs::remove_file(&probe).map_err(|e| PipelineError::io(&probe, e))
}

/// Checks, before any expensive work, that [`write_atomic`] can write the file `path`: it is not
/// a folder, and its folder passes [`check_output_folder`].
pub fn check_output_file(path: &Path) -> Result<()> {
    if path.is_dir() {
        return Err(PipelineError::invalid("output file", format!("{} is a folder; give a file name", path.display())));
    }
    check_output_folder(path.parent().unwrap_or(Path::new(".")))
}
