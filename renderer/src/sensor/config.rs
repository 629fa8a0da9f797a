//! The sensor's model and parameters ([`SensorConfig`]) and their validation.
use crate::error::{RenderError, Result};
use serde::{Deserialize, Serialize};

/// Which depth camera to simulate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SensorModel {
    /// Projector + camera structured light (Gray code + phase shifting), the paper's baseline.
    StructuredLight,
    /// Ideal time of flight: first opaque surface along the straight ray, with noise.
    #[serde(rename = "tof")]
    TimeOfFlight,
}

/// Parameters of the simulated sensor (SI units; see the module table for the defaults' sources).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SensorConfig {
    /// The model. Default structured light.
    pub model: SensorModel,
    /// Projector centre offset along the camera's +x axis, m. Default 0.2.
    pub baseline_m: f32,
    /// Projector pixels per camera pixel along each axis (the projector's resolution follows the
    /// camera's, as the pair is designed so the camera resolves the fringes). Default 2: a 640 × 480
    /// camera gets a 1280 × 960 projector, the WXGA/1080p DLP class.
    pub projector_scale: f32,
    /// Projector half-field tangent as a multiple of the camera's (≥ 1). Default 1.4.
    pub projector_field_margin: f32,
    /// Depths the decoder accepts, [near, far] z along the camera axis, m. Default [0.5, 1.0].
    pub working_range_m: [f32; 2],
    /// Exposure time, ms (0.1 … 99). Default 8.
    pub exposure_ms: f32,
    /// Signal of a white Lambertian target 1 m away facing the projector, fraction of the full
    /// well per ms of exposure. Default 0.05 (a white target at 0.8 m fills ~60 % at 8 ms).
    pub signal_per_ms_at_1m: f32,
    /// Unmodulated ambient signal, fraction of the full well. Default 0.02.
    pub ambient_signal: f32,
    /// Full-well capacity, electrons. Default 10 000.
    pub full_well_electrons: f32,
    /// Read noise, electrons RMS. Default 5.
    pub read_noise_electrons: f32,
    /// Fringe period, projector px. Default 16.
    pub phase_period_px: f32,
    /// Number of phase-shifted fringe images (≥ 3). Default 4.
    pub phase_steps: u32,
    /// Quantisation step of the decoded column, projector px (0 = none). Default 1/16.
    pub code_step_px: f32,
    /// Minimum fringe modulation |Z|, fraction of the full well. Default 0.01.
    pub min_modulation: f32,
    /// Minimum fringe contrast |Z| / DC. Default 0.2.
    pub min_contrast: f32,
    /// Minimum Gray-code contrast (near − far) / total between the light of the strongest code
    /// and that of codes more than a quarter period away. Default 1/3.
    pub min_bit_contrast: f32,
    /// Projector lens aperture radius, m (for looking into the lens). Default 0.01.
    pub projector_aperture_m: f32,
    /// Rays per pixel footprint: 1 (centre) or 4 (rotated grid). Default 4.
    pub footprint_samples: u32,
    /// Depth jump to a valid 4-neighbour above which both pixels are dropped, m (0 = off). Default 0.005.
    pub edge_jump_m: f32,
    /// Most camera-side branches per footprint ray. Default 8.
    pub max_branches: usize,
    /// Throughput below which a camera-side branch is dropped. Default 0.01.
    pub min_branch_throughput: f32,
    /// Most interfaces along one branch. Default 32.
    pub max_vertices: usize,
    /// Gauss–Newton iterations of the projector-side search through glass. Default 8.
    pub search_iterations: u32,
    /// Distance at which the projector-side search has reached the point, m. Default 1e-5.
    pub search_tolerance_m: f32,
    /// Time-of-flight depth noise at 1 m, m (grows ∝ z). Default 0.002.
    pub tof_sigma_at_1m_m: f32,
    /// Apply the random noise (phase noise, ToF noise). Default true.
    pub noise: bool,
    /// Seed of the noise.
    pub seed: u64,
}

impl Default for SensorConfig {
    fn default() -> Self {
        SensorConfig {
            model: SensorModel::StructuredLight,
            baseline_m: 0.2,
            projector_scale: 2.0,
            projector_field_margin: 1.4,
            working_range_m: [0.5, 1.0],
            exposure_ms: 8.0,
            signal_per_ms_at_1m: 0.05,
            ambient_signal: 0.02,
            full_well_electrons: 10_000.0,
            read_noise_electrons: 5.0,
            phase_period_px: 16.0,
            phase_steps: 4,
            code_step_px: 1.0 / 16.0,
            min_modulation: 0.01,
            min_contrast: 0.2,
            min_bit_contrast: 1.0 / 3.0,
            projector_aperture_m: 0.01,
            footprint_samples: 4,
            edge_jump_m: 0.005,
            max_branches: 8,
            min_branch_throughput: 0.01,
            max_vertices: 32,
            search_iterations: 8,
            search_tolerance_m: 1e-5,
            tof_sigma_at_1m_m: 0.002,
            noise: true,
            seed: 0,
        }
    }
}

fn check(ok: bool, field: &str, value: impl std::fmt::Display, reason: &str) -> Result<()> {
    if ok { Ok(()) } else { Err(RenderError::setting(format!("sensor.{field}"), value, reason)) }
}

impl SensorConfig {
    /// Checks every parameter; the error names the field and value.
    pub fn validate(&self) -> Result<()> {
        let pos = |x: f32| x.is_finite() && x > 0.0;
        let nonneg = |x: f32| x.is_finite() && x >= 0.0;
        check(pos(self.baseline_m) && self.baseline_m <= 2.0, "baseline_m", self.baseline_m, "must be in (0, 2] m")?;
        check(
            self.projector_scale.is_finite() && (0.25..=16.0).contains(&self.projector_scale),
            "projector_scale",
            self.projector_scale,
            "must be 0.25 … 16",
        )?;
        check(
            self.projector_field_margin.is_finite() && self.projector_field_margin >= 1.0,
            "projector_field_margin",
            self.projector_field_margin,
            "must be ≥ 1",
        )?;
        let [near, far] = self.working_range_m;
        check(
            pos(near) && far.is_finite() && far > near,
            "working_range_m",
            format!("{:?}", self.working_range_m),
            "must be 0 < near < far",
        )?;
        check((0.1..=99.0).contains(&self.exposure_ms), "exposure_ms", self.exposure_ms, "must be 0.1 … 99 ms")?;
        check(pos(self.signal_per_ms_at_1m), "signal_per_ms_at_1m", self.signal_per_ms_at_1m, "must be > 0")?;
        check(
            nonneg(self.ambient_signal) && self.ambient_signal < 1.0,
            "ambient_signal",
            self.ambient_signal,
            "must be in [0, 1)",
        )?;
        check(pos(self.full_well_electrons), "full_well_electrons", self.full_well_electrons, "must be > 0")?;
        check(nonneg(self.read_noise_electrons), "read_noise_electrons", self.read_noise_electrons, "must be ≥ 0")?;
        check(
            pos(self.phase_period_px) && self.phase_period_px >= 2.0,
            "phase_period_px",
            self.phase_period_px,
            "must be ≥ 2 px",
        )?;
        check((3..=64).contains(&self.phase_steps), "phase_steps", self.phase_steps, "must be 3 … 64")?;
        check(
            nonneg(self.code_step_px) && self.code_step_px < self.phase_period_px,
            "code_step_px",
            self.code_step_px,
            "must be in [0, period)",
        )?;
        check(nonneg(self.min_modulation), "min_modulation", self.min_modulation, "must be ≥ 0")?;
        check(nonneg(self.min_contrast) && self.min_contrast <= 1.0, "min_contrast", self.min_contrast, "must be in [0, 1]")?;
        check(
            nonneg(self.min_bit_contrast) && self.min_bit_contrast < 1.0,
            "min_bit_contrast",
            self.min_bit_contrast,
            "must be in [0, 1)",
        )?;
        check(pos(self.projector_aperture_m), "projector_aperture_m", self.projector_aperture_m, "must be > 0")?;
        check(matches!(self.footprint_samples, 1 | 4), "footprint_samples", self.footprint_samples, "must be 1 or 4")?;
        check(nonneg(self.edge_jump_m), "edge_jump_m", self.edge_jump_m, "must be ≥ 0")?;
        check((1..=64).contains(&self.max_branches), "max_branches", self.max_branches, "must be 1 … 64")?;
        check(
            nonneg(self.min_branch_throughput) && self.min_branch_throughput < 1.0,
            "min_branch_throughput",
            self.min_branch_throughput,
            "must be in [0, 1)",
        )?;
        check((1..=1024).contains(&self.max_vertices), "max_vertices", self.max_vertices, "must be 1 … 1024")?;
        check((1..=64).contains(&self.search_iterations), "search_iterations", self.search_iterations, "must be 1 … 64")?;
        check(pos(self.search_tolerance_m), "search_tolerance_m", self.search_tolerance_m, "must be > 0")?;
        check(nonneg(self.tof_sigma_at_1m_m), "tof_sigma_at_1m_m", self.tof_sigma_at_1m_m, "must be ≥ 0")?;
        Ok(())
    }
}
