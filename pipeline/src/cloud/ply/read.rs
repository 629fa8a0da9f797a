//! Reading a PLY body into a point cloud: which vertex properties feed it, and the ASCII and
//! binary bodies.
use super::PlyEncoding;
use super::header::{Element, Header, PropKind, parse_err, parse_header};
use crate::cloud::PointCloud;
use crate::error::{PipelineError, Result};
use glam::Vec3;
use std::path::Path;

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
    check_binary_size(path, header, vi, body)?;
    let mut reader = BinaryReader { path, body, body_start: header.body_start, big, pos: 0 };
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
            reader.read_instance(element, instance, &mut values)?;
            if ei == vi {
                push_vertex(path, instance, cloud, map, &values)?;
            }
        }
    }
    Ok(())
}

/// The elements up to the vertices must fit in the body before anything is reserved or read:
/// a count the file cannot hold is an error naming the element, not an allocation.
fn check_binary_size(path: &Path, header: &Header, vi: usize, body: &[u8]) -> Result<()> {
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
    Ok(())
}

/// A binary body being read from `pos` on; `body_start` (its offset in the file) only places
/// errors.
struct BinaryReader<'a> {
    path: &'a Path,
    body: &'a [u8],
    body_start: usize,
    big: bool,
    pos: usize,
}

impl BinaryReader<'_> {
    /// Reads one instance of `element` into `values` (a list property gives a 0 placeholder).
    fn read_instance(&mut self, element: &Element, instance: usize, values: &mut Vec<f64>) -> Result<()> {
        let (path, body, big, body_start) = (self.path, self.body, self.big, self.body_start);
        values.clear();
        for prop in &element.properties {
            let short = |what: &str, at: usize| {
                parse_err(
                    path,
                    format!(
                        "element `{}` instance {instance} property `{}`: file ends inside the {what} (byte {})",
                        element.name,
                        prop.name,
                        body_start + at
                    ),
                )
            };
            let pos = self.pos;
            match prop.kind {
                PropKind::Scalar(s) => {
                    let b = body.get(pos..pos + s.size()).ok_or_else(|| short("value", pos))?;
                    values.push(s.read_binary(b, big));
                    self.pos = pos + s.size();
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
                    self.pos = (n as usize)
                        .checked_mul(item.size())
                        .and_then(|b| b.checked_add(pos + count.size()))
                        .filter(|&end| end <= body.len())
                        .ok_or_else(|| short("list", start))?;
                    values.push(0.0);
                }
            }
        }
        Ok(())
    }
}
