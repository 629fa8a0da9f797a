//! A whole training run on any [`TrainingBackend`]: a step count or a time budget, held-out
//! evaluations at given training times, and periodic checkpoints. The command line
//! (`glassgrasp nerf train`) parses its arguments into a [`Schedule`] and shows progress through
//! a [`RunObserver`].
use super::checkpoint;
use super::data::Dataset;
use super::eval::{ViewMetrics, render_and_evaluate};
use super::train::{StepStats, TrainingBackend};
use crate::error::Result;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// When a run stops, evaluates and saves.
#[derive(Debug, Clone, PartialEq)]
pub struct Schedule {
    /// Steps to train (`u64::MAX`: until the budget is spent).
    pub steps: u64,
    /// Training seconds to spend at most (evaluations and checkpoints not counted; ∞: no budget).
    pub budget_s: f64,
    /// Training seconds at which to score `eval_views`, ascending or not.
    pub eval_at_s: Vec<f64>,
    /// Held-out views scored at those times (indices into the data set).
    pub eval_views: Vec<usize>,
    /// Mask ids of glass objects, for the depth errors.
    pub glass_ids: Vec<u16>,
    /// Save a checkpoint every this many steps (0: never during the run).
    pub save_every: u64,
    /// Where checkpoints go.
    pub checkpoint: PathBuf,
}

/// A held-out evaluation during training.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvalPoint {
    /// Training seconds when it was taken.
    pub train_seconds: f64,
    /// Step count then.
    pub step: u64,
    /// Views scored.
    pub views: usize,
    /// Their mean PSNR, dB.
    pub psnr: f32,
    /// Their mean SSIM.
    pub ssim: f32,
}

/// What a run did.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RunSummary {
    /// Steps trained in this run.
    pub steps: u64,
    /// Training seconds.
    pub train_seconds: f64,
    /// Samples through the network.
    pub samples: u64,
    /// Seconds in encoding, MLPs, marching, compositing, Adam and grid updates (where the
    /// backend times them; zeros otherwise).
    pub phase_seconds: [f64; 6],
    /// The evaluations of [`Schedule::eval_at_s`].
    pub eval_at: Vec<EvalPoint>,
}

/// Hears of a run's progress (a progress bar, a log); every method has an empty default.
pub trait RunObserver {
    /// After each step: its stats, the training seconds so far, the grid's occupied share.
    fn on_step(&mut self, _stats: &StepStats, _train_seconds: f64, _occupancy: f32) {}
    /// After each scheduled evaluation.
    fn on_eval(&mut self, _point: &EvalPoint) {}
}

/// An observer that hears nothing.
impl RunObserver for () {}

/// Mean of `v` (NaN for none).
fn mean(v: impl Iterator<Item = f32>) -> f32 {
    let (s, n) = v.fold((0.0f64, 0usize), |(s, n), x| (s + x as f64, n + 1));
    if n == 0 { f32::NAN } else { (s / n as f64) as f32 }
}

/// Trains `backend` on `data` as `schedule` says. Evaluations render on the CPU from the synced
/// trainer (a few views; see [`render_and_evaluate`]). Stops at the first failed step with its
/// error (the checkpoint holds the last saved state).
pub fn run(
    backend: &mut dyn TrainingBackend,
    data: &Dataset,
    schedule: &Schedule,
    observer: &mut dyn RunObserver,
) -> Result<RunSummary> {
    let mut summary = RunSummary::default();
    let mut eval_at: Vec<f64> = schedule.eval_at_s.clone();
    eval_at.sort_by(|x, y| x.total_cmp(y));
    while summary.steps < schedule.steps && summary.train_seconds < schedule.budget_s {
        let s = backend.step(data)?;
        summary.steps += 1;
        summary.train_seconds += s.seconds;
        summary.samples += s.samples as u64;
        for (t, v) in summary.phase_seconds.iter_mut().zip([s.t_encoding, s.t_mlp, s.t_march, s.t_composite, s.t_adam, s.t_grid])
        {
            *t += v;
        }
        observer.on_step(&s, summary.train_seconds, backend.grid().occupancy());
        while eval_at.first().is_some_and(|t| summary.train_seconds >= *t) {
            let trainer = backend.synced()?;
            let metrics: Vec<ViewMetrics> = schedule
                .eval_views
                .iter()
                .map(|&v| render_and_evaluate(&trainer.model, &trainer.grid, data, v, &schedule.glass_ids).map(|(_, m)| m))
                .collect::<Result<_>>()?;
            let p = EvalPoint {
                train_seconds: summary.train_seconds,
                step: trainer.step,
                views: metrics.len(),
                psnr: mean(metrics.iter().map(|m| m.psnr)),
                ssim: mean(metrics.iter().map(|m| m.ssim)),
            };
            observer.on_eval(&p);
            summary.eval_at.push(p);
            eval_at.remove(0);
        }
        if schedule.save_every > 0 && summary.steps.is_multiple_of(schedule.save_every) {
            checkpoint::save(backend.synced()?, &schedule.checkpoint)?;
        }
    }
    Ok(summary)
}
