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
use crate::cloud::PointCloud;
use crate::error::{PipelineError, Result};
use glam::Vec3;
use std::path::Path;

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

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl Element {
    /// Bytes one binary instance takes at least: every scalar, and the count of every list.
    fn min_record_bytes(&self) -> usize {
        self.properties
            .iter()
            .map(|p| match p.kind {
                PropKind::Scalar(s) => s.size(),
                PropKind::List { count, .. } => count.size(),
            })
            .sum()
    }

    /// Where `available` bytes end inside this element's instances when it has no lists (all
    /// instances the same size): (instance, property), 0-based.
    fn end_inside(&self, available: usize) -> Option<(usize, &str)> {
        let record = self.min_record_bytes();
        if record == 0 || self.properties.iter().any(|p| matches!(p.kind, PropKind::List { .. })) {
            return None;
        }
        let mut at = available % record;
        for p in &self.properties {
            let PropKind::Scalar(s) = p.kind else { return None };
            if at < s.size() {
                return Some((available / record, &p.name));
            }
            at -= s.size();
        }
        None
    }
}

impl Scalar {
    fn parse(name: &str) -> Option<Scalar> {
        Some(match name {
            "char" | "int8" => Scalar::I8,
            "uchar" | "uint8" => Scalar::U8,
            "short" | "int16" => Scalar::I16,
            "ushort" | "uint16" => Scalar::U16,
            "int" | "int32" => Scalar::I32,
            "uint" | "uint32" => Scalar::U32,
            "float" | "float32" => Scalar::F32,
            "double" | "float64" => Scalar::F64,
            _ => return None,
        })
    }
    fn size(self) -> usize {
        match self {
            Scalar::I8 | Scalar::U8 => 1,
            Scalar::I16 | Scalar::U16 => 2,
            Scalar::I32 | Scalar::U32 | Scalar::F32 => 4,
            Scalar::F64 => 8,
        }
    }
    /// Full-scale value of an integer colour channel (1 for floats).
    fn colour_scale(self) -> f64 {
        match self {
            Scalar::U8 | Scalar::I8 => 255.0,
            Scalar::U16 | Scalar::I16 => 65535.0,
            Scalar::U32 | Scalar::I32 => u32::MAX as f64,
            Scalar::F32 | Scalar::F64 => 1.0,
        }
    }
    fn read_binary(self, b: &[u8], big: bool) -> f64 {
        macro_rules! rd {
            ($t:ty, $n:expr) => {{
                let mut a = [0u8; $n];
                a.copy_from_slice(&b[..$n]);
                (if big { <$t>::from_be_bytes(a) } else { <$t>::from_le_bytes(a) }) as f64
            }};
        }
        match self {
            Scalar::I8 => b[0] as i8 as f64,
            Scalar::U8 => b[0] as f64,
            Scalar::I16 => rd!(i16, 2),
            Scalar::U16 => rd!(u16, 2),
            Scalar::I32 => rd!(i32, 4),
            Scalar::U32 => rd!(u32, 4),
            Scalar::F32 => rd!(f32, 4),
            Scalar::F64 => rd!(f64, 8),
        }
    }
}

#[derive(Debug, Clone)]
enum PropKind {
    Scalar(Scalar),
    List { count: Scalar, item: Scalar },
}

#[derive(Debug, Clone)]
struct Property {
    name: String,
    kind: PropKind,
}

#[derive(Debug, Clone)]
struct Element {
    name: String,
    count: usize,
    properties: Vec<Property>,
}

struct Header {
    encoding: PlyEncoding,
    elements: Vec<Element>,
    /// Byte offset of the body.
    body_start: usize,
    /// Number of header lines (the body's first line is `lines + 1`).
    lines: usize,
}

fn parse_err(path: &Path, message: String) -> PipelineError {
    PipelineError::Parse { path: path.into(), message }
}

fn parse_header(path: &Path, bytes: &[u8]) -> Result<Header> {
    let mut pos = 0usize;
    let mut line_no = 0usize;
    let mut encoding = None;
    let mut elements: Vec<Element> = Vec::new();
    loop {
        let Some(len) = bytes[pos..].iter().position(|&b| b == b'\n') else {
            return Err(parse_err(path, format!("header: no `end_header` line (file ends after line {line_no})")));
        };
        let raw = &bytes[pos..pos + len];
        pos += len + 1;
        line_no += 1;
        let line = std::str::from_utf8(raw)
            .map_err(|_| parse_err(path, format!("header line {line_no}: not ASCII text")))?
            .trim_end_matches('\r')
            .trim();
        let words: Vec<&str> = line.split_whitespace().collect();
        if line_no == 1 {
            if line != "ply" {
                return Err(parse_err(path, format!("line 1: expected the magic word `ply`, found `{line}`")));
            }
            continue;
        }
        match words.first().copied() {
            None | Some("comment") | Some("obj_info") => {}
            Some("format") => {
                encoding = Some(match words.get(1).copied() {
                    Some("ascii") => PlyEncoding::Ascii,
                    Some("binary_little_endian") => PlyEncoding::BinaryLittleEndian,
                    Some("binary_big_endian") => PlyEncoding::BinaryBigEndian,
                    other => return Err(parse_err(path, format!("header line {line_no}: unknown format {other:?}"))),
                });
            }
            Some("element") => {
                let (Some(name), Some(count)) = (words.get(1), words.get(2)) else {
                    return Err(parse_err(path, format!("header line {line_no}: `element` needs a name and a count")));
                };
                let count = count.parse::<usize>().map_err(|_| {
                    parse_err(path, format!("header line {line_no}: element `{name}` count `{count}` is not a number"))
                })?;
                elements.push(Element { name: name.to_string(), count, properties: Vec::new() });
            }
            Some("property") => {
                let Some(element) = elements.last_mut() else {
                    return Err(parse_err(path, format!("header line {line_no}: `property` before any `element`")));
                };
                let bad_type = |t: &str| {
                    parse_err(path, format!("header line {line_no}: element `{}`: unknown property type `{t}`", element.name))
                };
                let (kind, name) = if words.get(1) == Some(&"list") {
                    let (Some(c), Some(i), Some(n)) = (words.get(2), words.get(3), words.get(4)) else {
                        return Err(parse_err(
                            path,
                            format!("header line {line_no}: `property list` needs count type, item type and name"),
                        ));
                    };
                    let count = Scalar::parse(c).ok_or_else(|| bad_type(c))?;
                    let item = Scalar::parse(i).ok_or_else(|| bad_type(i))?;
                    if matches!(count, Scalar::F32 | Scalar::F64) {
                        return Err(bad_type(c));
                    }
                    (PropKind::List { count, item }, n)
                } else {
                    let (Some(t), Some(n)) = (words.get(1), words.get(2)) else {
                        return Err(parse_err(path, format!("header line {line_no}: `property` needs a type and a name")));
                    };
                    (PropKind::Scalar(Scalar::parse(t).ok_or_else(|| bad_type(t))?), n)
                };
                element.properties.push(Property { name: name.to_string(), kind });
            }
            Some("end_header") => break,
            Some(other) => return Err(parse_err(path, format!("header line {line_no}: unknown keyword `{other}`"))),
        }
    }
    let encoding = encoding.ok_or_else(|| parse_err(path, "header: no `format` line".into()))?;
    Ok(Header { encoding, elements, body_start: pos, lines: line_no })
}

/// Which vertex properties feed the cloud: property index per x y z, normal, colour channel.
struct VertexMap {
    xyz: [usize; 3],
    normal: Option<[usize; 3]>,
    colour: Option<([usize; 3], f64)>,
}

fn vertex_map(path: &Path, element: &Element) -> Result<VertexMap> {
    let find = |names: &[&str]| -> Option<usize> {
        element.properties.iter().position(|p| names.contains(&p.name.as_str()) && matches!(p.kind, PropKind::Scalar(_)))
    };
    let mut xyz = [0usize; 3];
    for (slot, name) in xyz.iter_mut().zip(["x", "y", "z"]) {
        *slot = find(&[name]).ok_or_else(|| parse_err(path, format!("element `vertex`: no scalar property `{name}`")))?;
    }
    let normal = match (find(&["nx"]), find(&["ny"]), find(&["nz"])) {
        (Some(a), Some(b), Some(c)) => Some([a, b, c]),
        _ => None,
    };
    let colour = match (
        find(&["red", "r", "diffuse_red"]),
        find(&["green", "g", "diffuse_green"]),
        find(&["blue", "b", "diffuse_blue"]),
    ) {
        (Some(a), Some(b), Some(c)) => {
            let PropKind::Scalar(s) = element.properties[a].kind else { unreachable!("find returns scalars only") };
            Some(([a, b, c], s.colour_scale()))
        }
        _ => None,
    };
    Ok(VertexMap { xyz, normal, colour })
}

/// Reserves room for `n` more vertices in the arrays `map` fills.
fn reserve(cloud: &mut PointCloud, map: &VertexMap, n: usize) {
    cloud.points.reserve(n);
    if map.normal.is_some() {
        cloud.normals.reserve(n);
    }
    if map.colour.is_some() {
        cloud.colors.reserve(n);
    }
}

/// Appends vertex `instance` (`values` in property order); a coordinate, normal or colour that is
/// not a finite f32 (NaN, infinite, or beyond f32's range) is an error naming the vertex.
fn push_vertex(path: &Path, instance: usize, cloud: &mut PointCloud, map: &VertexMap, values: &[f64]) -> Result<()> {
    let v = |i: [usize; 3], scale: f64| {
        Vec3::new((values[i[0]] / scale) as f32, (values[i[1]] / scale) as f32, (values[i[2]] / scale) as f32)
    };
    let finite = |what: &str, p: Vec3| {
        if p.is_finite() { Ok(p) } else { Err(parse_err(path, format!("vertex {instance}: {what} {p} is not finite"))) }
    };
    cloud.points.push(finite("position", v(map.xyz, 1.0))?);
    if let Some(n) = map.normal {
        cloud.normals.push(finite("normal", v(n, 1.0))?);
    }
    if let Some((c, scale)) = map.colour {
        cloud.colors.push(finite("colour", v(c, scale))?);
    }
    Ok(())
}

/// Reads a point cloud from a PLY file (see the module documentation for what is taken).
pub fn read_ply(path: &Path) -> Result<PointCloud> {
    let bytes = std::fs::read(path).map_err(|e| PipelineError::io(path, e))?;
    parse_ply(path, &bytes)
}

/// Parses PLY bytes; `path` only names the source in errors.
pub fn parse_ply(path: &Path, bytes: &[u8]) -> Result<PointCloud> {
    let header = parse_header(path, bytes)?;
    let Some(vi) = header.elements.iter().position(|e| e.name == "vertex") else {
        return Err(parse_err(path, "header: no `vertex` element".into()));
    };
    let map = vertex_map(path, &header.elements[vi])?;
    let mut cloud = PointCloud::default();
    let body = &bytes[header.body_start..];
    match header.encoding {
        PlyEncoding::Ascii => read_ascii(path, &header, vi, &map, body, &mut cloud)?,
        enc => read_binary(path, &header, vi, &map, body, enc == PlyEncoding::BinaryBigEndian, &mut cloud)?,
    }
    Ok(cloud)
}

fn read_ascii(path: &Path, header: &Header, vi: usize, map: &VertexMap, body: &[u8], cloud: &mut PointCloud) -> Result<()> {
    let text = std::str::from_utf8(body).map_err(|_| parse_err(path, "ascii body: not UTF-8 text".into()))?;
    let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty());
    let mut values = Vec::new();
    for (ei, element) in header.elements.iter().enumerate() {
        if ei > vi {
            break; // nothing after the vertices is needed
        }
        if element.properties.is_empty() {
            continue; // its instances are empty lines, which are skipped anyway
        }
        if ei == vi {
            // A value and its separator take two bytes at least, so the body caps the count.
            reserve(cloud, map, element.count.min(body.len() / (2 * element.properties.len()) + 1));
        }
        for instance in 0..element.count {
            let Some((ln, line)) = lines.next() else {
                return Err(parse_err(
                    path,
                    format!(
                        "element `{}` instance {instance}: file ends early (expected {} instances)",
                        element.name, element.count
                    ),
                ));
            };
            let line_no = header.lines + 1 + ln;
            let mut words = line.split_whitespace();
            values.clear();
            for prop in &element.properties {
                let mut next = |what: &str| -> Result<f64> {
                    let w = words.next().ok_or_else(|| {
                        parse_err(
                            path,
                            format!("line {line_no}: element `{}` property `{}`: missing {what}", element.name, prop.name),
                        )
                    })?;
                    w.parse::<f64>().map_err(|_| {
                        parse_err(
                            path,
                            format!("line {line_no}: element `{}` property `{}`: `{w}` is not a number", element.name, prop.name),
                        )
                    })
                };
                match prop.kind {
                    PropKind::Scalar(_) => values.push(next("value")?),
                    PropKind::List { .. } => {
                        let n = next("list count")?;
                        if n < 0.0 || n.fract() != 0.0 {
                            return Err(parse_err(
                                path,
                                format!(
                                    "line {line_no}: element `{}` property `{}`: bad list count {n}",
                                    element.name, prop.name
                                ),
                            ));
                        }
                        for _ in 0..n as usize {
                            next("list item")?;
                        }
                        values.push(0.0);
                    }
                }
            }
            if ei == vi {
                push_vertex(path, instance, cloud, map, &values)?;
            }
        }
    }
    Ok(())
}

fn read_binary(
    path: &Path,
    header: &Header,
    vi: usize,
    map: &VertexMap,
    body: &[u8],
    big: bool,
    cloud: &mut PointCloud,
) -> Result<()> {
    // The elements up to the vertices must fit in the body before anything is reserved or read:
    // a count the file cannot hold is an error naming the element, not an allocation.
    let mut need = 0usize;
    for element in &header.elements[..=vi] {
        let record = element.min_record_bytes();
        match element.count.checked_mul(record).and_then(|b| b.checked_add(need)) {
            Some(b) if b <= body.len() => need = b,
            total => {
                let total = total.map_or_else(|| "more than 2^64".to_string(), |b| b.to_string());
                let end = element.end_inside(body.len() - need).map_or_else(String::new, |(instance, prop)| {
                    format!(": the file ends inside instance {instance} property `{prop}`")
                });
                return Err(parse_err(
                    path,
                    format!(
                        "element `{}`: {} instances of at least {record} bytes each (with the elements before it, {total} bytes) do not fit in the {} bytes after the header{end}",
                        element.name,
                        element.count,
                        body.len()
                    ),
                ));
            }
        }
    }
    let mut pos = 0usize;
    let mut values = Vec::new();
    for (ei, element) in header.elements.iter().enumerate() {
        if ei > vi {
            break;
        }
        if element.properties.is_empty() {
            continue; // zero bytes per instance: nothing to read, whatever the count
        }
        if ei == vi {
            reserve(cloud, map, element.count); // at most body.len() / record, checked above
        }
        for instance in 0..element.count {
            values.clear();
            for prop in &element.properties {
                let short = |what: &str, at: usize| {
                    parse_err(
                        path,
                        format!(
                            "element `{}` instance {instance} property `{}`: file ends inside the {what} (byte {})",
                            element.name,
                            prop.name,
                            header.body_start + at
                        ),
                    )
                };
                match prop.kind {
                    PropKind::Scalar(s) => {
                        let b = body.get(pos..pos + s.size()).ok_or_else(|| short("value", pos))?;
                        values.push(s.read_binary(b, big));
                        pos += s.size();
                    }
                    PropKind::List { count, item } => {
                        let b = body.get(pos..pos + count.size()).ok_or_else(|| short("list count", pos))?;
                        let n = count.read_binary(b, big);
                        if n < 0.0 {
                            return Err(parse_err(
                                path,
                                format!(
                                    "element `{}` instance {instance} property `{}`: negative list count {n}",
                                    element.name, prop.name
                                ),
                            ));
                        }
                        let start = pos;
                        pos = (n as usize)
                            .checked_mul(item.size())
                            .and_then(|b| b.checked_add(pos + count.size()))
                            .filter(|&end| end <= body.len())
                            .ok_or_else(|| short("list", start))?;
                        values.push(0.0);
                    }
                }
            }
            if ei == vi {
                push_vertex(path, instance, cloud, map, &values)?;
            }
        }
    }
    Ok(())
}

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

#[cfg(test)]
mod tests {
    use super::*;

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
