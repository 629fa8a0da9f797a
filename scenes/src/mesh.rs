//! Indexed triangle meshes with per-corner shading normals, topology checks, volume and export.
use crate::error::{Result, SceneError};
use crate::pose::Pose;
use crate::rng::Stream;
use glam::Vec3;
use std::collections::HashMap;
use std::io::Write;
use std::path::Path;

/// A triangle mesh. Positions are shared between triangles (so topology can be checked); shading
/// normals are stored per triangle corner so creases (rims, base edges) stay sharp.
/// Triangles are counter-clockwise seen from outside (outward geometric normal).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TriMesh {
    /// Vertex positions, m, in the mesh's own frame.
    pub positions: Vec<Vec3>,
    /// Triangles as indices into `positions`.
    pub indices: Vec<[u32; 3]>,
    /// Unit shading normal at each corner of each triangle (same length as `indices`).
    pub corner_normals: Vec<[Vec3; 3]>,
}

impl TriMesh {
    /// Number of triangles.
    pub fn len(&self) -> usize {
        self.indices.len()
    }
    /// True when the mesh has no triangles.
    pub fn is_empty(&self) -> bool {
        self.indices.is_empty()
    }
    /// The three corner positions of triangle `t`.
    pub fn triangle(&self, t: usize) -> [Vec3; 3] {
        let [a, b, c] = self.indices[t];
        [self.positions[a as usize], self.positions[b as usize], self.positions[c as usize]]
    }
    /// Adds a vertex and returns its index.
    pub fn push_vertex(&mut self, p: Vec3) -> u32 {
        self.positions.push(p);
        (self.positions.len() - 1) as u32
    }
    /// Adds a triangle with the given corner normals.
    pub fn push_triangle(&mut self, tri: [u32; 3], normals: [Vec3; 3]) {
        self.indices.push(tri);
        self.corner_normals.push(normals);
    }
    /// Adds a triangle shaded flat with its geometric normal.
    pub fn push_flat_triangle(&mut self, tri: [u32; 3]) {
        let [a, b, c] = tri.map(|i| self.positions[i as usize]);
        let n = (b - a).cross(c - a).normalize_or_zero();
        self.push_triangle(tri, [n; 3]);
    }
    /// Appends another mesh (its vertices are not welded to ours).
    pub fn append(&mut self, other: &TriMesh) {
        let base = self.positions.len() as u32;
        self.positions.extend_from_slice(&other.positions);
        self.indices.extend(other.indices.iter().map(|t| t.map(|i| i + base)));
        self.corner_normals.extend_from_slice(&other.corner_normals);
    }
    /// The mesh mapped by a rigid transform.
    pub fn transformed(&self, pose: &Pose) -> TriMesh {
        TriMesh {
            positions: self.positions.iter().map(|&p| pose.transform_point(p)).collect(),
            indices: self.indices.clone(),
            corner_normals: self.corner_normals.iter().map(|ns| ns.map(|n| pose.transform_vector(n))).collect(),
        }
    }
    /// Enclosed volume (m³) by the divergence theorem; positive for outward orientation.
    /// For a union of overlapping closed parts this is the sum of the parts' volumes.
    pub fn volume(&self) -> f64 {
        self.indices
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| self.positions[i as usize].as_dvec3());
                a.dot(b.cross(c)) / 6.0
            })
            .sum()
    }
    /// Surface area, m².
    pub fn area(&self) -> f64 {
        (0..self.len())
            .map(|t| {
                let [a, b, c] = self.triangle(t).map(|p| p.as_dvec3());
                0.5 * (b - a).cross(c - a).length()
            })
            .sum()
    }
    /// Axis-aligned bounds `(min, max)`; `None` for an empty mesh.
    pub fn bounds(&self) -> Option<(Vec3, Vec3)> {
        let first = *self.positions.first()?;
        Some(self.positions.iter().fold((first, first), |(lo, hi), &p| (lo.min(p), hi.max(p))))
    }

    /// Checks that the mesh is closed, manifold and consistently oriented: every directed edge
    /// appears exactly once and its reverse exactly once, and no triangle is degenerate.
    pub fn check_closed_oriented(&self, name: &str) -> Result<()> {
        let bad = |reason: String| SceneError::Topology { name: name.to_string(), reason };
        let mut directed: HashMap<(u32, u32), usize> = HashMap::with_capacity(self.len() * 3);
        for (t, tri) in self.indices.iter().enumerate() {
            if tri[0] == tri[1] || tri[1] == tri[2] || tri[0] == tri[2] {
                return Err(bad(format!("triangle {t} repeats a vertex: {tri:?}")));
            }
            for k in 0..3 {
                let e = (tri[k], tri[(k + 1) % 3]);
                if let Some(other) = directed.insert(e, t) {
                    return Err(bad(format!(
                        "directed edge {e:?} is used by triangles {other} and {t} (flipped or non-manifold)"
                    )));
                }
            }
        }
        for (&(a, b), &t) in &directed {
            if !directed.contains_key(&(b, a)) {
                return Err(bad(format!("edge ({a}, {b}) of triangle {t} is open (no neighbour)")));
            }
        }
        if self.volume() <= 0.0 {
            return Err(bad(format!("enclosed volume {} m³ is not positive (inward orientation)", self.volume())));
        }
        Ok(())
    }

    /// `n` points sampled uniformly over the surface with their geometric normals, from `seed`.
    pub fn sample_surface(&self, n: usize, seed: u64) -> Vec<(Vec3, Vec3)> {
        let mut cdf = Vec::with_capacity(self.len());
        let mut acc = 0.0f64;
        for t in 0..self.len() {
            let [a, b, c] = self.triangle(t).map(|p| p.as_dvec3());
            acc += 0.5 * (b - a).cross(c - a).length();
            cdf.push(acc);
        }
        if acc <= 0.0 {
            return Vec::new();
        }
        let mut rng = Stream::new(seed, "surface-sample");
        (0..n)
            .map(|_| {
                let u = rng.next_f64() * acc;
                let t = cdf.partition_point(|&c| c < u).min(self.len() - 1);
                let [a, b, c] = self.triangle(t);
                let (mut r1, mut r2) = (rng.next_f64() as f32, rng.next_f64() as f32);
                if r1 + r2 > 1.0 {
                    (r1, r2) = (1.0 - r1, 1.0 - r2);
                }
                (a + r1 * (b - a) + r2 * (c - a), (b - a).cross(c - a).normalize_or_zero())
            })
            .collect()
    }

    /// Writes a Wavefront OBJ (positions, per-corner normals, faces), atomically.
    pub fn write_obj(&self, path: &Path) -> Result<()> {
        let mut s = String::with_capacity(self.positions.len() * 40 + self.len() * 80);
        s.push_str("# glassgrasp mesh, metres, object frame\n");
        for p in &self.positions {
            s.push_str(&format!("v {} {} {}\n", p.x, p.y, p.z));
        }
        for ns in &self.corner_normals {
            for n in ns {
                s.push_str(&format!("vn {} {} {}\n", n.x, n.y, n.z));
            }
        }
        for (t, tri) in self.indices.iter().enumerate() {
            let n0 = 3 * t + 1;
            s.push_str(&format!("f {}//{} {}//{} {}//{}\n", tri[0] + 1, n0, tri[1] + 1, n0 + 1, tri[2] + 1, n0 + 2));
        }
        write_atomic(path, s.as_bytes())
    }

    /// Reads an OBJ written by [`TriMesh::write_obj`] or any OBJ with triangle or polygon faces
    /// (`v`, optional `vn`, `f a/b/c …`); polygons are fanned. Faces without normals get flat ones.
    pub fn read_obj(path: &Path) -> Result<TriMesh> {
        let text = std::fs::read_to_string(path).map_err(|e| SceneError::io(path, e))?;
        let perr = |line: usize, msg: &str| SceneError::Parse { path: path.into(), message: format!("line {line}: {msg}") };
        let mut mesh = TriMesh::default();
        let mut normals: Vec<Vec3> = Vec::new();
        for (ln, line) in text.lines().enumerate() {
            let mut it = line.split_whitespace();
            match it.next() {
                Some("v") | Some("vn") => {
                    let v: Vec<f32> = it
                        .take(3)
                        .map(|x| x.parse::<f32>())
                        .collect::<std::result::Result<_, _>>()
                        .map_err(|_| perr(ln + 1, "bad number"))?;
                    if v.len() != 3 {
                        return Err(perr(ln + 1, "expected 3 coordinates"));
                    }
                    if line.starts_with("vn") {
                        normals.push(Vec3::from_slice(&v))
                    } else {
                        mesh.positions.push(Vec3::from_slice(&v))
                    }
                }
                Some("f") => {
                    let mut corners = Vec::new();
                    for tok in it {
                        let mut parts = tok.split('/');
                        let vi: i64 = parts.next().and_then(|x| x.parse().ok()).ok_or_else(|| perr(ln + 1, "bad face index"))?;
                        let ni: Option<i64> = parts.nth(1).and_then(|x| x.parse().ok());
                        let resolve = |i: i64, n: usize| if i < 0 { n as i64 + i } else { i - 1 };
                        let v = resolve(vi, mesh.positions.len());
                        if v < 0 || v as usize >= mesh.positions.len() {
                            return Err(perr(ln + 1, "face index out of range"));
                        }
                        let n = ni.map(|i| resolve(i, normals.len())).filter(|&i| i >= 0 && (i as usize) < normals.len());
                        corners.push((v as u32, n.map(|i| normals[i as usize])));
                    }
                    if corners.len() < 3 {
                        return Err(perr(ln + 1, "face with fewer than 3 corners"));
                    }
                    for k in 1..corners.len() - 1 {
                        let tri = [corners[0], corners[k], corners[k + 1]];
                        let idx = tri.map(|c| c.0);
                        match (tri[0].1, tri[1].1, tri[2].1) {
                            (Some(a), Some(b), Some(c)) => mesh.push_triangle(idx, [a, b, c]),
                            _ => mesh.push_flat_triangle(idx),
                        }
                    }
                }
                _ => {}
            }
        }
        Ok(mesh)
    }

    /// Writes a binary little-endian PLY with vertex positions and triangle faces, atomically.
    pub fn write_ply(&self, path: &Path) -> Result<()> {
        let mut out = Vec::with_capacity(200 + self.positions.len() * 12 + self.len() * 13);
        write!(
            out,
            "ply\nformat binary_little_endian 1.0\ncomment glassgrasp mesh, metres, object frame\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\nelement face {}\nproperty list uchar uint vertex_indices\nend_header\n",
            self.positions.len(),
            self.len()
        )
        .expect("writing to a Vec cannot fail");
        for p in &self.positions {
            for c in p.to_array() {
                out.extend_from_slice(&c.to_le_bytes());
            }
        }
        for t in &self.indices {
            out.push(3);
            for i in t {
                out.extend_from_slice(&i.to_le_bytes());
            }
        }
        write_atomic(path, &out)
    }
}

/// Writes `bytes` to `path` through a temporary file in the same folder and a rename, so an
/// interrupted run never leaves a half-written file; a failed write or rename (a full disk, a
/// folder in the way) removes the temporary file. Creates the parent folder.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    write_atomic_with(path, bytes, |p, e| SceneError::io(p, e))
}

/// [`write_atomic`] with the caller's error type: `io_error` turns an I/O error on a path into
/// it (every crate's file writes go through this one function). The temporary file is
/// `<name>.tmp<pid>`, so concurrent processes never share one.
pub fn write_atomic_with<E>(
    path: &Path,
    bytes: &[u8],
    io_error: impl Fn(&Path, std::io::Error) -> E,
) -> std::result::Result<(), E> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| io_error(dir, e))?;
    }
    let mut tmp_name = path.file_name().map(|f| f.to_os_string()).unwrap_or_default();
    tmp_name.push(format!(".tmp{}", std::process::id()));
    let tmp = path.with_file_name(tmp_name);
    let written = std::fs::write(&tmp, bytes)
        .map_err(|e| io_error(&tmp, e))
        .and_then(|()| std::fs::rename(&tmp, path).map_err(|e| io_error(path, e)));
    if written.is_err() {
        std::fs::remove_file(&tmp).ok();
    }
    written
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_failed_atomic_write_leaves_no_temporary_file() {
        // The target is a folder: the rename fails after the temporary file was written.
        let dir = std::env::temp_dir().join(format!("gg-atomic-{}", std::process::id()));
        let target = dir.join("scene.json");
        std::fs::create_dir_all(target.join("inside")).unwrap();
        assert!(write_atomic(&target, b"{}").is_err());
        let names: Vec<_> = std::fs::read_dir(&dir).unwrap().filter_map(|e| e.ok()).map(|e| e.file_name()).collect();
        assert_eq!(names, ["scene.json"], "only the folder in the way remains");
        std::fs::remove_dir_all(dir).ok();
    }

    fn cube() -> TriMesh {
        let mut m = TriMesh::default();
        for i in 0..8 {
            m.push_vertex(Vec3::new((i & 1) as f32, ((i >> 1) & 1) as f32, ((i >> 2) & 1) as f32));
        }
        for q in [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]] {
            m.push_flat_triangle([q[0], q[1], q[2]]);
            m.push_flat_triangle([q[0], q[2], q[3]]);
        }
        m
    }
    #[test]
    fn unit_cube_is_closed_with_unit_volume() {
        let c = cube();
        c.check_closed_oriented("cube").unwrap();
        assert!((c.volume() - 1.0).abs() < 1e-9);
        assert!((c.area() - 6.0).abs() < 1e-9);
    }
    #[test]
    fn flipped_or_open_meshes_are_rejected() {
        let mut c = cube();
        c.indices[3].swap(0, 1);
        assert!(c.check_closed_oriented("flipped").is_err());
        let mut c = cube();
        c.indices.pop();
        c.corner_normals.pop();
        assert!(c.check_closed_oriented("open").is_err());
    }
    #[test]
    fn obj_round_trip_keeps_geometry() {
        let dir = std::env::temp_dir().join(format!("gg-obj-{}", std::process::id()));
        let p = dir.join("cube.obj");
        cube().write_obj(&p).unwrap();
        let back = TriMesh::read_obj(&p).unwrap();
        assert_eq!(back.positions, cube().positions);
        assert_eq!(back.indices, cube().indices);
        std::fs::remove_dir_all(dir).ok();
    }
}
