//! The PLY header: scalar types, elements and their properties, and parsing the header lines.
use super::PlyEncoding;
use crate::error::{PipelineError, Result};
use std::path::Path;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Scalar {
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
    pub(super) fn min_record_bytes(&self) -> usize {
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
    pub(super) fn end_inside(&self, available: usize) -> Option<(usize, &str)> {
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
    pub(super) fn size(self) -> usize {
        match self {
            Scalar::I8 | Scalar::U8 => 1,
            Scalar::I16 | Scalar::U16 => 2,
            Scalar::I32 | Scalar::U32 | Scalar::F32 => 4,
            Scalar::F64 => 8,
        }
    }
    /// Full-scale value of an integer colour channel (1 for floats).
    pub(super) fn colour_scale(self) -> f64 {
        match self {
            Scalar::U8 | Scalar::I8 => 255.0,
            Scalar::U16 | Scalar::I16 => 65535.0,
            Scalar::U32 | Scalar::I32 => u32::MAX as f64,
            Scalar::F32 | Scalar::F64 => 1.0,
        }
    }
    pub(super) fn read_binary(self, b: &[u8], big: bool) -> f64 {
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
pub(super) enum PropKind {
    Scalar(Scalar),
    List { count: Scalar, item: Scalar },
}

#[derive(Debug, Clone)]
pub(super) struct Property {
    pub(super) name: String,
    pub(super) kind: PropKind,
}

#[derive(Debug, Clone)]
pub(super) struct Element {
    pub(super) name: String,
    pub(super) count: usize,
    pub(super) properties: Vec<Property>,
}

pub(super) struct Header {
    pub(super) encoding: PlyEncoding,
    pub(super) elements: Vec<Element>,
    /// Byte offset of the body.
    pub(super) body_start: usize,
    /// Number of header lines (the body's first line is `lines + 1`).
    pub(super) lines: usize,
}

pub(super) fn parse_err(path: &Path, message: String) -> PipelineError {
    PipelineError::Parse { path: path.into(), message }
}

pub(super) fn parse_header(path: &Path, bytes: &[u8]) -> Result<Header> {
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
