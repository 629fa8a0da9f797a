//! Checkpoints: everything needed to resume training or query the model, in one file.
//!
//! Layout (all integers and floats little-endian):
//!
//! | bytes | content |
//! |---|---|
//! | 8 | magic `GGNERF02` |
//! | 8 | u64 length n of the header |
//! | n | UTF-8 JSON header: `config`, `bound` (the scene bound), `step`, `rays_per_step`, `train_views`, `cameras` (OpenCV), `tensors` (names and lengths, in file order) |
//! | … | the tensors' f32 values, one after another in the header's order |
//! | 8 | u64 FNV-1a 64 of every byte before it (as the prior file) |
//!
//! Tensors: `encoding`, `density.<i>.w`, `color.<i>.w`, `background.<i>.w`, the Adam moments `adam.<name>.m` /
//! `adam.<name>.v` of each of those, and `grid.density` (decayed max σ, 1/m). The file is written to
//! a temporary name and renamed.
//!
//! A file whose checksum does not match, or with a non-finite value in any tensor, is refused
//! naming the file. Checkpoints of the first layout (magic `GGNERF01`, no checksum) still load,
//! their values checked for finiteness only.
use super::data::Aabb;
use super::model::{ColorLoss, NerfConfig, NerfModel};
use super::occupancy::OccupancyGrid;
use super::train::Trainer;
use crate::error::{PipelineError, Result};
use crate::nn::AdamState;
use crate::nn::fnv1a64;
use scenes::Camera;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Magic of the current layout (with the trailing checksum).
const MAGIC: &[u8; 8] = b"GGNERF02";
/// Magic of the first layout, without a checksum.
const MAGIC_V1: &[u8; 8] = b"GGNERF01";

#[derive(Serialize, Deserialize)]
struct Header {
    config: NerfConfig,
    bound: Aabb,
    step: u64,
    rays_per_step: usize,
    train_views: Vec<usize>,
    cameras: Vec<Camera>,
    tensors: Vec<(String, usize)>,
}

/// The crate's one atomic writer (temporary sibling + rename).
pub(crate) use crate::cloud::ply::write_atomic;

fn tensors<'a>(t: &'a Trainer) -> Vec<(String, &'a [f32])> {
    let mut v: Vec<(String, &'a [f32])> = vec![("encoding".into(), &t.model.encoding.params)];
    for (i, l) in t.model.density.layers.iter().enumerate() {
        v.push((format!("density.{i}.w"), &l.weights));
    }
    for (i, l) in t.model.color.layers.iter().enumerate() {
        v.push((format!("color.{i}.w"), &l.weights));
    }
    for (i, l) in t.model.background.layers.iter().enumerate() {
        v.push((format!("background.{i}.w"), &l.weights));
    }
    let push_adam = |name: String, s: &'a AdamState, v: &mut Vec<(String, &'a [f32])>| {
        v.push((format!("adam.{name}.m"), &s.m));
        v.push((format!("adam.{name}.v"), &s.v));
    };
    push_adam("encoding".into(), &t.adam_encoding, &mut v);
    for (i, s) in t.adam_density.iter().enumerate() {
        push_adam(format!("density.{i}.w"), s, &mut v);
    }
    for (i, s) in t.adam_color.iter().enumerate() {
        push_adam(format!("color.{i}.w"), s, &mut v);
    }
    for (i, s) in t.adam_background.iter().enumerate() {
        push_adam(format!("background.{i}.w"), s, &mut v);
    }
    v.push(("grid.density".into(), &t.grid.density));
    v
}

/// Saves a trainer (model, optimiser state, occupancy grid, cameras) to `path`.
pub fn save(trainer: &Trainer, path: &Path) -> Result<()> {
    // A non-finite model is never written.
    trainer.check_finite()?;
    let ts = tensors(trainer);
    let header = Header {
        config: trainer.model.config.clone(),
        bound: trainer.model.region,
        step: trainer.step,
        rays_per_step: trainer.rays_per_step,
        train_views: trainer.train_views.clone(),
        cameras: trainer.cameras.clone(),
        tensors: ts.iter().map(|(n, d)| (n.clone(), d.len())).collect(),
    };
    let json = serde_json::to_vec(&header).map_err(|e| PipelineError::invalid("checkpoint header", e.to_string()))?;
    let total: usize = ts.iter().map(|(_, d)| d.len()).sum();
    let mut bytes = Vec::with_capacity(16 + json.len() + 4 * total);
    bytes.extend_from_slice(MAGIC);
    bytes.extend_from_slice(&(json.len() as u64).to_le_bytes());
    bytes.extend_from_slice(&json);
    for (_, d) in &ts {
        for v in d.iter() {
            bytes.extend_from_slice(&v.to_le_bytes());
        }
    }
    let sum = fnv1a64(&bytes);
    bytes.extend_from_slice(&sum.to_le_bytes());
    write_atomic(path, &bytes)
}

/// Loads a checkpoint written by [`save`]. The checksum is verified and sizes are checked against
/// the configuration, so a corrupt, truncated or mismatched file is an error naming the file and
/// the checksum or tensor; so is a non-finite value in any tensor.
pub fn load(path: &Path) -> Result<Trainer> {
    let file = std::fs::read(path).map_err(|e| PipelineError::io(path, e))?;
    let bad = |m: String| PipelineError::Parse { path: path.to_path_buf(), message: m };
    let bytes = checked_body(path, &file)?;
    let (header, n) = read_header(path, bytes)?;
    let model = NerfModel::new(header.config.clone(), header.bound, &header.cameras);
    let grid = OccupancyGrid::new(model.config.occupancy.resolution, model.bound);
    let mut trainer = Trainer::from_parts(model, grid, header.step, header.train_views, header.cameras);
    trainer.rays_per_step = header.rays_per_step.max(1);
    let expected: Vec<(String, usize)> = tensors(&trainer).iter().map(|(n, d)| (n.clone(), d.len())).collect();
    if expected != header.tensors {
        return Err(bad(format!("tensor list {:?} does not match the configuration's {:?}", header.tensors, expected)));
    }
    read_tensors(path, bytes, 16 + n, &mut trainer)?;
    let t = &mut trainer;
    t.check_finite().map_err(|e| bad(e.to_string()))?;
    // The bitfield as the last update (step 1, then every `update_interval`) left it.
    let (cfg, dt, step) = (t.model.config.occupancy.clone(), t.model.step_size(), t.step);
    let interval = cfg.update_interval.max(1);
    let last = if step >= interval { step / interval * interval } else { step.min(1) };
    t.grid.updates = step / interval + (step >= 1 && interval > 1) as u64;
    if step > 0 {
        t.grid.rethreshold(&cfg, dt, last);
    }
    Ok(trainer)
}

/// The checkpoint's bytes before the checksum, once the magic and (for the current layout) the
/// checksum are verified.
fn checked_body<'a>(path: &Path, file: &'a [u8]) -> Result<&'a [u8]> {
    let bad = |m: String| PipelineError::Parse { path: path.to_path_buf(), message: m };
    match file.get(..8) {
        Some(m) if m == MAGIC && file.len() >= 24 => {
            let (body, tail) = file.split_at(file.len() - 8);
            let stored = u64::from_le_bytes(tail.try_into().map_err(|_| bad("checksum unreadable".into()))?);
            let actual = fnv1a64(body);
            if stored != actual {
                return Err(bad(format!(
                    "checksum mismatch (stored {stored:016x}, computed {actual:016x}): the checkpoint is corrupt or truncated; train it again"
                )));
            }
            Ok(body)
        }
        Some(m) if m == MAGIC_V1 && file.len() >= 16 => Ok(file),
        _ => Err(bad("not a glassgrasp NeRF checkpoint (magic GGNERF02 or GGNERF01 missing)".into())),
    }
}

/// The JSON header (with the defaults of checkpoints older than some fields, checked) and its
/// length in bytes.
fn read_header(path: &Path, bytes: &[u8]) -> Result<(Header, usize)> {
    let bad = |m: String| PipelineError::Parse { path: path.to_path_buf(), message: m };
    let n = u64::from_le_bytes(bytes[8..16].try_into().map_err(|_| bad("header length".into()))?) as usize;
    let json = bytes.get(16..16usize.saturating_add(n)).ok_or_else(|| bad(format!("header of {n} bytes is cut off")))?;
    let mut header: Header = serde_json::from_slice(json).map_err(|e| bad(format!("header: {e}")))?;
    // A checkpoint written before these fields existed was trained in the scene bound with the L2
    // loss; the new defaults would give its network another bound.
    #[derive(serde::Deserialize)]
    struct Written {
        config: WrittenConfig,
    }
    #[derive(serde::Deserialize)]
    struct WrittenConfig {
        floor_coverage: Option<serde::de::IgnoredAny>,
        loss: Option<serde::de::IgnoredAny>,
    }
    let written: Written = serde_json::from_slice(json).map_err(|e| bad(format!("header: {e}")))?;
    if written.config.floor_coverage.is_none() {
        header.config.floor_coverage = 0.0;
    }
    if written.config.loss.is_none() {
        header.config.loss = ColorLoss::L2;
    }
    if header.cameras.len() != header.train_views.len() {
        return Err(bad("header: `cameras` and `train_views` differ in length".into()));
    }
    header.config.validate().map_err(|e| bad(format!("header: {e}")))?;
    Ok((header, n))
}

/// Reads every tensor of `trainer` from `bytes` at `start`, in the file's order; the tensors
/// must end the bytes exactly.
fn read_tensors(path: &Path, bytes: &[u8], start: usize, t: &mut Trainer) -> Result<()> {
    let bad = |m: String| PipelineError::Parse { path: path.to_path_buf(), message: m };
    let mut pos = start;
    let mut read = |name: &str, dst: &mut [f32]| -> Result<()> {
        let len = dst.len() * 4;
        let src = bytes.get(pos..pos + len).ok_or_else(|| bad(format!("tensor `{name}` is cut off")))?;
        for (d, c) in dst.iter_mut().zip(src.chunks_exact(4)) {
            *d = f32::from_le_bytes([c[0], c[1], c[2], c[3]]);
        }
        pos += len;
        Ok(())
    };
    read("encoding", &mut t.model.encoding.params)?;
    for l in t.model.density.layers.iter_mut() {
        read("density", &mut l.weights)?;
    }
    for l in t.model.color.layers.iter_mut() {
        read("color", &mut l.weights)?;
    }
    for l in t.model.background.layers.iter_mut() {
        read("background", &mut l.weights)?;
    }
    read("adam.encoding.m", &mut t.adam_encoding.m)?;
    read("adam.encoding.v", &mut t.adam_encoding.v)?;
    for s in t.adam_density.iter_mut().chain(t.adam_color.iter_mut()).chain(t.adam_background.iter_mut()) {
        read("adam.m", &mut s.m)?;
        read("adam.v", &mut s.v)?;
    }
    read("grid.density", &mut t.grid.density)?;
    if pos != bytes.len() {
        return Err(bad(format!("{} trailing bytes", bytes.len() - pos)));
    }
    Ok(())
}
