//! The trained shape prior: its configuration, decoder weights and training latent codes, and
//! its file format.
//!
//! # File format (`.prior`, little-endian)
//! ```text
//! magic      8 bytes  "GGPRIOR1"
//! header_len u32      length of the JSON header
//! header     JSON     { "config": PriorConfig, "n_params": .., "n_codes": .. , "report": .. }
//! payload    f32 × (n_params + n_codes·latent_dim)   decoder parameters (SdfDecoder::params
//!                     order), then the training codes row by row
//! checksum   u64      FNV-1a 64 of every byte before it
//! ```
//! A truncated, corrupted or mismatched file (payload size not what the header's decoder shape
//! implies) is rejected with an error naming the file and what is wrong.
use super::decoder::{DecoderConfig, SdfDecoder};
use super::sdf::SampleConfig;
use super::shapes::ShapeSetConfig;
use crate::error::{PipelineError, Result};
use crate::nn::{AdamConfig, fnv1a64};
use glam::Vec3;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// File magic of a prior.
pub const PRIOR_MAGIC: &[u8; 8] = b"GGPRIOR1";

/// Optimisation settings of the auto-decoder's training.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainConfig {
    /// Passes over the training shapes.
    pub epochs: usize,
    /// Shapes in one batch (DeepSDF: 64).
    pub shapes_per_batch: usize,
    /// SDF samples per shape in one batch, drawn afresh from its pool each time (DeepSDF: 16384).
    pub samples_per_shape: usize,
    /// Clamp δ of the L1 loss |clamp(f, δ) − clamp(s, δ)|, unit-height frame (DeepSDF: 0.1 of a
    /// unit sphere).
    pub clamp: f32,
    /// Weight λ of the code regulariser λ·mean‖z‖² (DeepSDF: 1e-4, from a N(0, σ²) prior).
    pub code_reg: f32,
    /// Standard deviation of the initial codes (DeepSDF: 0.01).
    pub code_init_std: f32,
    /// Learning rate of the codes (DeepSDF: 1e-3); follows the decoder's decay schedule.
    pub code_lr: f32,
    /// Adam settings of the decoder weights (DeepSDF: lr 5e-4, halved every 500 epochs).
    pub adam: AdamConfig,
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            epochs: 200,
            shapes_per_batch: 8,
            samples_per_shape: 1024,
            clamp: 0.05,
            code_reg: 1e-4,
            code_init_std: 0.01,
            code_lr: 1e-3,
            adam: AdamConfig {
                lr: 5e-4,
                beta1: 0.9,
                beta2: 0.999,
                epsilon: 1e-8,
                decay_start: 600,
                decay_interval: 300,
                decay_factor: 0.5,
            },
        }
    }
}

/// Everything that defines a prior: `glassgrasp prior train --config <toml>` reads this.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PriorConfig {
    /// Root seed of shapes, samples, initial weights and batches.
    pub seed: u64,
    /// Training shapes and the held-out region.
    pub shapes: ShapeSetConfig,
    /// SDF samples per shape (unit-height frame).
    pub samples: SampleConfig,
    /// Box of the unit-height frame `[lo, hi]` holding every shape: uniform samples and the
    /// surface-extraction grid cover it.
    pub domain: [[f32; 3]; 2],
    /// Decoder shape.
    pub decoder: DecoderConfig,
    /// Optimisation.
    pub train: TrainConfig,
}

impl Default for PriorConfig {
    fn default() -> Self {
        PriorConfig {
            seed: 1,
            shapes: ShapeSetConfig::default(),
            samples: SampleConfig::default(),
            domain: [[-0.65, -0.65, -0.6], [1.05, 0.65, 0.6]],
            decoder: DecoderConfig::default(),
            train: TrainConfig::default(),
        }
    }
}

impl PriorConfig {
    /// The domain box as vectors `(lo, hi)`.
    pub fn domain_box(&self) -> (Vec3, Vec3) {
        (Vec3::from_array(self.domain[0]), Vec3::from_array(self.domain[1]))
    }

    /// Checks every section.
    pub fn validate(&self) -> Result<()> {
        self.shapes.validate()?;
        self.decoder.validate()?;
        let (lo, hi) = self.domain_box();
        if !(lo.is_finite() && hi.is_finite() && lo.cmplt(hi).all()) {
            return Err(PipelineError::invalid("domain", format!("{:?} must be finite with lo < hi", self.domain)));
        }
        let t = &self.train;
        if t.epochs == 0 || t.shapes_per_batch == 0 || t.samples_per_shape == 0 {
            return Err(PipelineError::invalid("train", "epochs, shapes_per_batch and samples_per_shape must be ≥ 1"));
        }
        for (name, v) in [("clamp", t.clamp), ("code_lr", t.code_lr), ("adam.lr", t.adam.lr)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(PipelineError::invalid(format!("train.{name}"), format!("{v} must be positive")));
            }
        }
        for (name, v) in [("code_reg", t.code_reg), ("code_init_std", t.code_init_std)] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(PipelineError::invalid(format!("train.{name}"), format!("{v} must be ≥ 0")));
            }
        }
        Ok(())
    }
}

/// Summary of a training run, stored in the prior's header.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainReport {
    /// Epochs run.
    pub epochs: usize,
    /// Optimiser steps.
    pub steps: u64,
    /// Mean clamped L1 loss of the first epoch (unit-height frame).
    pub first_loss: f32,
    /// Mean clamped L1 loss of the last epoch (unit-height frame).
    pub final_loss: f32,
    /// Trainable decoder parameters.
    pub n_params: usize,
    /// SDF samples generated (all shapes).
    pub n_samples: usize,
}

#[derive(Serialize, Deserialize)]
struct Header {
    config: PriorConfig,
    n_params: usize,
    n_codes: usize,
    report: Option<TrainReport>,
}

/// A trained prior: decoder, one latent code per training shape, and how it was made.
#[derive(Debug, Clone, PartialEq)]
pub struct Prior {
    /// The configuration it was trained with.
    pub config: PriorConfig,
    /// The decoder.
    pub decoder: SdfDecoder,
    /// Training codes, `config.shapes.count × latent_dim`, row-major.
    pub codes: Vec<f32>,
    /// The training summary, when it came from a training run.
    pub report: Option<TrainReport>,
}

impl Prior {
    /// The standard height h_std the prior's shapes were scaled to, m.
    pub fn h_std(&self) -> f32 {
        self.config.shapes.h_std
    }
    /// Latent code length.
    pub fn latent_dim(&self) -> usize {
        self.config.decoder.latent_dim
    }
    /// The code of training shape `i`.
    pub fn code(&self, i: usize) -> Option<&[f32]> {
        let l = self.latent_dim();
        self.codes.get(i * l..(i + 1) * l)
    }

    /// The file bytes (see the module docs); identical for identical priors.
    pub fn to_bytes(&self) -> Result<Vec<u8>> {
        let header = Header {
            config: self.config.clone(),
            n_params: self.decoder.n_params(),
            n_codes: self.codes.len() / self.latent_dim(),
            report: self.report.clone(),
        };
        let json = serde_json::to_vec(&header).map_err(|e| PipelineError::invalid("prior header", e.to_string()))?;
        let mut out = Vec::with_capacity(20 + json.len() + 4 * (header.n_params + self.codes.len()));
        out.extend_from_slice(PRIOR_MAGIC);
        out.extend_from_slice(&(json.len() as u32).to_le_bytes());
        out.extend_from_slice(&json);
        for p in self.decoder.params() {
            p.iter().for_each(|v| out.extend_from_slice(&v.to_le_bytes()));
        }
        self.codes.iter().for_each(|v| out.extend_from_slice(&v.to_le_bytes()));
        let sum = fnv1a64(&out);
        out.extend_from_slice(&sum.to_le_bytes());
        Ok(out)
    }

    /// Parses file bytes; `path` names the source in errors.
    pub fn from_bytes(bytes: &[u8], path: &Path) -> Result<Self> {
        let bad = |message: String| PipelineError::Parse { path: path.to_path_buf(), message };
        if bytes.len() < 20 || &bytes[..8] != PRIOR_MAGIC {
            return Err(bad("not a glassgrasp prior (magic \"GGPRIOR1\" missing or file too short)".into()));
        }
        let (body, tail) = bytes.split_at(bytes.len() - 8);
        let stored = u64::from_le_bytes(tail.try_into().map_err(|_| bad("checksum unreadable".into()))?);
        let actual = fnv1a64(body);
        if stored != actual {
            return Err(bad(format!("checksum mismatch (stored {stored:016x}, computed {actual:016x}): corrupt or truncated")));
        }
        let header_len = u32::from_le_bytes([body[8], body[9], body[10], body[11]]) as usize;
        let json = body.get(12..12 + header_len).ok_or_else(|| bad(format!("header length {header_len} exceeds the file")))?;
        let header: Header = serde_json::from_slice(json).map_err(|e| bad(format!("header: {e}")))?;
        header.config.validate().map_err(|e| bad(format!("header config: {e}")))?;
        let mut decoder = SdfDecoder::new(&header.config.decoder, 0).map_err(|e| bad(e.to_string()))?;
        let l = header.config.decoder.latent_dim;
        if decoder.n_params() != header.n_params {
            return Err(bad(format!(
                "decoder shape {:?} has {} parameters but the header says {}",
                header.config.decoder,
                decoder.n_params(),
                header.n_params
            )));
        }
        if header.n_codes != header.config.shapes.count {
            return Err(bad(format!("{} codes for {} training shapes", header.n_codes, header.config.shapes.count)));
        }
        let payload = &body[12 + header_len..];
        let expected = 4 * (header.n_params + header.n_codes * l);
        if payload.len() != expected {
            return Err(bad(format!("payload is {} bytes, the header implies {expected}", payload.len())));
        }
        let mut floats = payload.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]));
        for p in decoder.params_mut() {
            p.iter_mut().for_each(|v| *v = floats.next().unwrap_or(f32::NAN));
        }
        let codes: Vec<f32> = floats.collect();
        if decoder.params().iter().any(|p| p.iter().any(|v| !v.is_finite())) || codes.iter().any(|v| !v.is_finite()) {
            return Err(bad("non-finite weight or code".into()));
        }
        Ok(Prior { config: header.config, decoder, codes, report: header.report })
    }

    /// Writes the prior atomically (temporary name, then rename).
    pub fn save(&self, path: &Path) -> Result<()> {
        crate::cloud::ply::write_atomic(path, &self.to_bytes()?)
    }

    /// Reads a prior file.
    pub fn load(path: &Path) -> Result<Self> {
        let bytes = std::fs::read(path).map_err(|e| PipelineError::io(path, e))?;
        Prior::from_bytes(&bytes, path)
    }
}
