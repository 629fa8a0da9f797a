//! PLY reading and writing for point clouds: ASCII, binary little endian and binary big endian,
//! the three encodings of the format (Turk 1994) that Open3D, MeshLab and CloudCompare read.
//!
//! Reading takes the `vertex` element's `x y z` (any numeric type), optional `nx ny nz` and
//! optional colours `red green blue` (also `r g b` or `diffuse_red …`): `uchar` / `ushort`
//! colours are scaled to [0, 1] by 255 / 65535, float colours are taken as they are. Other
//! properties and other elements (faces, …) are skipped, lists included. Malformed files give a
//! [`PipelineError::Parse`] naming the line (ASCII and header), or element, instance and
//! property (binary). Element counts are never trusted for allocation: in a binary file the
//! elements up to the vertices must fit in the bytes after the header (count × the smallest
//! record: every scalar, every list's count) before anything is read, and reservations are capped
//! by the file's size. An element without properties takes no bytes and is skipped at once
//! (whatever its count).
//!
//! Writing emits `float x y z`, then `float nx ny nz` when the cloud has normals, then
//! `uchar red green blue` when it has colours (value × 255, rounded, clamped; no transfer
//! function is applied). Files are written to a temporary name and renamed.
//!
//! [`PipelineError::Parse`]: crate::error::PipelineError::Parse
mod header;
mod read;
mod write;

pub use read::{parse_ply, read_ply};
pub use write::{check_output_file, check_output_folder, encode_ply, write_atomic, write_ply};

/// The encoding of a PLY file's body.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PlyEncoding {
    /// Human-readable text, one element instance per line.
    Ascii,
    /// Binary, little-endian scalars (what most tools write).
    #[default]
    BinaryLittleEndian,
    /// Binary, big-endian scalars.
    BinaryBigEndian,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cloud::PointCloud;
    use glam::Vec3;
    use std::path::Path;

    fn sample(normals: bool, colours: bool) -> PointCloud {
        let n = 57;
        let mut c = PointCloud::default();
        for i in 0..n {
            let t = i as f32 * 0.37;
            c.points.push(Vec3::new(t.sin() * 0.1, t.cos() * 0.2, i as f32 * 1e-3 - 0.01));
            if normals {
                c.normals.push(Vec3::new(t.cos(), -t.sin(), 0.0));
            }
            if colours {
                // Exact multiples of 1/255 so the uchar round trip is exact.
                c.colors.push(Vec3::new((i % 256) as f32, (3 * i % 256) as f32, 255.0) / 255.0);
            }
        }
        c
    }

    fn assert_close(a: &PointCloud, b: &PointCloud) {
        assert_eq!(a.len(), b.len());
        assert_eq!(a.normals.len(), b.normals.len());
        assert_eq!(a.colors.len(), b.colors.len());
        for (x, y) in a.points.iter().zip(&b.points).chain(a.normals.iter().zip(&b.normals)) {
            assert!((*x - *y).abs().max_element() < 1e-6, "{x} vs {y}");
        }
        for (x, y) in a.colors.iter().zip(&b.colors) {
            assert!((*x - *y).abs().max_element() < 1e-6, "{x} vs {y}");
        }
    }

    #[test]
    fn round_trips_in_every_encoding_with_and_without_attributes() {
        let dir = std::env::temp_dir().join(format!("gg-ply-{}", std::process::id()));
        for enc in [PlyEncoding::Ascii, PlyEncoding::BinaryLittleEndian, PlyEncoding::BinaryBigEndian] {
            for (normals, colours) in [(false, false), (true, false), (false, true), (true, true)] {
                let c = sample(normals, colours);
                let p = dir.join(format!("{enc:?}-{normals}-{colours}.ply"));
                write_ply(&p, &c, enc).unwrap();
                let back = read_ply(&p).unwrap();
                assert_close(&c, &back);
            }
        }
        std::fs::remove_dir_all(dir).ok();
    }

    /// Was: a failed rename (or a full disk) left `<name>.tmp<pid>` behind (issue 22 item 11).
    #[test]
    fn a_failed_write_leaves_no_temporary_file() {
        let dir = std::env::temp_dir().join(format!("gg-ply-atomic-{}", std::process::id()));
        let target = dir.join("taken");
        std::fs::create_dir_all(target.join("inside")).unwrap();
        let e = write_atomic(&target, b"bytes").unwrap_err().to_string();
        assert!(e.contains("taken"), "{e}");
        let names: Vec<String> =
            std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
        assert_eq!(names, ["taken"], "left behind: {names:?}");
        assert!(target.join("inside").is_dir(), "the folder was changed");
        std::fs::remove_dir_all(dir).ok();
    }

    #[test]
    fn output_checks_create_the_folder_and_refuse_a_folder_as_a_file() {
        let dir = std::env::temp_dir().join(format!("gg-ply-check-{}", std::process::id()));
        std::fs::remove_dir_all(&dir).ok();
        check_output_file(&dir.join("a/b/out.json")).unwrap();
        assert!(dir.join("a/b").is_dir());
        assert_eq!(std::fs::read_dir(dir.join("a/b")).unwrap().count(), 0, "the probe was left behind");
        let e = check_output_file(&dir.join("a")).unwrap_err().to_string();
        assert!(e.contains("is a folder"), "{e}");
        // A folder under a file cannot be made.
        std::fs::write(dir.join("file"), b"x").unwrap();
        let e = check_output_folder(&dir.join("file/sub")).unwrap_err().to_string();
        assert!(e.contains("file/sub") || e.contains("file"), "{e}");
        std::fs::remove_dir_all(dir).ok();
    }

    #[test]
    fn big_endian_bytes_are_big_endian() {
        let c = PointCloud::from_points(vec![Vec3::new(1.0, 0.0, 0.0)]);
        let b = encode_ply(&c, PlyEncoding::BinaryBigEndian).unwrap();
        assert_eq!(&b[b.len() - 12..b.len() - 8], &1.0f32.to_be_bytes());
        let l = encode_ply(&c, PlyEncoding::BinaryLittleEndian).unwrap();
        assert_eq!(&l[l.len() - 12..l.len() - 8], &1.0f32.to_le_bytes());
    }

    #[test]
    fn reads_foreign_layouts_with_extra_properties_faces_and_doubles() {
        // As MeshLab/CloudCompare write: doubles, extra scalar and alpha, a face element after.
        let text = "ply\r\nformat ascii 1.0\r\ncomment made by hand\r\nelement vertex 2\r\nproperty double x\r\nproperty double y\r\n\
property double z\r\nproperty float quality\r\nproperty uchar red\r\nproperty uchar green\r\nproperty uchar blue\r\nproperty uchar alpha\r\n\
element face 1\r\nproperty list uchar int vertex_indices\r\nend_header\r\n0.5 1.5 -2 7 255 0 51 255\r\n1 2 3 0.1 0 255 0 255\r\n3 0 1 1\r\n";
        let c = parse_ply(Path::new("hand.ply"), text.as_bytes()).unwrap();
        assert_eq!(c.points, vec![Vec3::new(0.5, 1.5, -2.0), Vec3::new(1.0, 2.0, 3.0)]);
        assert_eq!(c.colors[0], Vec3::new(1.0, 0.0, 0.2));
        assert!(c.normals.is_empty());
        // Binary little endian with a list property on the vertex itself and float colours.
        let mut b = b"ply\nformat binary_little_endian 1.0\nelement vertex 1\nproperty list uchar int ids\nproperty float x\nproperty float y\nproperty float z\nproperty float r\nproperty float g\nproperty float b\nend_header\n".to_vec();
        b.push(2);
        b.extend_from_slice(&7i32.to_le_bytes());
        b.extend_from_slice(&8i32.to_le_bytes());
        for v in [1.0f32, 2.0, 3.0, 0.25, 0.5, 0.75] {
            b.extend_from_slice(&v.to_le_bytes());
        }
        let c = parse_ply(Path::new("list.ply"), &b).unwrap();
        assert_eq!(c.points, vec![Vec3::new(1.0, 2.0, 3.0)]);
        assert_eq!(c.colors, vec![Vec3::new(0.25, 0.5, 0.75)]);
    }

    #[test]
    fn malformed_files_name_line_element_and_property() {
        let err = |text: &[u8]| parse_ply(Path::new("bad.ply"), text).unwrap_err().to_string();
        assert!(err(b"plx\n").contains("line 1"));
        assert!(err(b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n").contains("end_header"));
        let e = err(b"ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\nend_header\n1 2 3\n4 five 6\n");
        assert!(e.contains("line 9") && e.contains("`vertex`") && e.contains("`y`"), "{e}");
        let e = err(b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nend_header\n1 2\n");
        assert!(e.contains("`z`"), "{e}");
        let e = err(b"ply\nformat binary_little_endian 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\nend_header\n\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0\0");
        assert!(e.contains("instance 1") && e.contains("`y`"), "{e}");
        let e = err(b"ply\nformat ascii 1.0\nelement vertex 1\nproperty flaot x\nend_header\n");
        assert!(e.contains("line 4") && e.contains("flaot"), "{e}");
        assert!(err(b"ply\nelement vertex 1\nend_header\n").contains("format"));
    }

    #[test]
    fn non_finite_vertices_are_errors_naming_the_vertex() {
        // Found by bench/tests/fuzz_readers.rs: `nan`, `inf` and 1e39 (beyond f32) used to load.
        let header = "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\nproperty float nx\nproperty float ny\nproperty float nz\nend_header\n";
        for (body, what) in [
            ("0 0 0 0 0 1\nnan 0 0 0 0 1\n", "position"),
            ("0 0 0 0 0 1\n0 0 0 inf 0 1\n", "normal"),
            ("0 0 1e39 0 0 1\n1 1 1 0 0 1\n", "position"),
        ] {
            let e = parse_ply(Path::new("nan.ply"), format!("{header}{body}").as_bytes()).unwrap_err().to_string();
            assert!(e.contains(what) && e.contains("not finite") && e.contains("nan.ply"), "{body}: {e}");
        }
        let mut b = b"ply\nformat binary_little_endian 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nend_header\n".to_vec();
        for v in [0.0f32, f32::NAN, 1.0] {
            b.extend_from_slice(&v.to_le_bytes());
        }
        let e = parse_ply(Path::new("nan.ply"), &b).unwrap_err().to_string();
        assert!(e.contains("vertex 0") && e.contains("not finite"), "{e}");
    }
}
