//! A simulated industrial structured-light depth camera (the paper's Mech-Eye LOG M class
//! baseline) and an ideal time-of-flight camera, built from the sensor's optics rather than by
//! masking glass.
//!
//! # The sensor
//!
//! A camera (the rig's camera: its intrinsics and pose) and a projector whose centre sits
//! `baseline_m` along the camera's +x axis, with the same orientation (a rectified pair: the
//! projector's lens is shifted so that its image centre lands on the camera's optical axis at the
//! middle of the working range, as DLP projectors do with lens offset). The projector codes its
//! columns with a Gray code (half-period resolution) plus `phase_steps`-step phase shifting of
//! period `phase_period_px`; the decoder triangulates the camera pixel's *straight* ray with the
//! plane of the decoded projector column.
//!
//! | figure | default | source / reason |
//! |---|---|---|
//! | baseline | 0.2 m | industrial structured-light cameras for ~1 m work have 0.1–0.3 m baselines (the LOG M class) |
//! | working range | 0.5–1.0 m | the class's working distance around a desk-height mount (the scenes' top-down rig is 0.8 m above the desk) |
//! | exposure | 8 ms | Mech-Eye 3D exposure is settable from 0.1 to 99 ms (Mech-Eye API `Scanning3DSettings`, docs.mech-mind.net) |
//! | projector | 2 × the camera's pixels per axis (1280 × 960 for 640 × 480), field 1.4 × the camera's | a WXGA/1080p-class DLP; the margin covers the camera's field over the whole range; a fringe spans ~11 camera pixels |
//! | camera noise | 10 000 e⁻ full well, 5 e⁻ read noise | typical of 3–5 µm global-shutter CMOS |
//! | fringe period, steps, quantisation | 16 px, 4 steps, 1/16 px | 8-bit phase over a 16 px period |
//!
//! # Per pixel
//!
//! `footprint_samples` rays spread over the pixel are each followed through the scene's specular
//! interfaces with the path tracer's optics (Fresnel-weighted reflected and transmitted branches,
//! refracted; branches under `min_branch_throughput` are dropped) to the opaque surfaces that
//! scatter the pattern. For each such point the projector pixel that lights it is found along the
//! projector's own optical path: if the straight line to the projector centre is free it is the
//! point's projection; if glass is in the way, a Gauss–Newton search in projector pixels finds the
//! ray that, traced from the projector through the glass ([`crate::trace_specular`], transmitted
//! branch), lands on the point; if an opaque surface is in the way the point is in shadow.
//! Approximations: a pinhole projector (its aperture matters only for looking into its lens);
//! irradiance through glass from the inverse square of the unfolded path length times the
//! Fresnel/Beer–Lambert throughput, without the focusing of curved glass (caustics); on the
//! projector side only the transmitted branch is searched (light reaching a point by a reflection
//! off glass, ≈ 4 % at normal incidence, is ignored), and a point lit directly gets only the
//! direct light. The return of each branch is
//!
//! `a = π s₁ t_exp · T_cam · T_proj · f_r cos θ_i / r²`   (fraction of the full well)
//!
//! with `s₁ = signal_per_ms_at_1m` (a white Lambertian target 1 m away, facing the projector),
//! the Fresnel × Beer–Lambert throughputs of both paths, the surface's BRDF and the unfolded
//! projector-side path length r. A branch that leaves the scene into the projector's lens
//! (aperture radius `projector_aperture_m`) returns `T_cam s₁ t_exp / r_a²` — a specular highlight.
//! All returns of all footprint samples are summed and decoded as one pixel: in fringe image n the
//! pixel collects `ambient + Σ a_i/2 (1 + cos(2π u_i/P + 2π n/N))`, so the decoder sees the phase
//! of `Z = Σ a_i/2 · exp(i 2π u_i/P)`; Gray-code bits (each pattern with its inverse) give the
//! half-period index by the brighter of the two sums; the phase is unwrapped against it.
//!
//! # Invalid pixels (status codes of [`PixelStatus`])
//!
//! | rule | status | threshold |
//! |---|---|---|
//! | no return carries projector light (shadow, escaped ray, outside the projector's field) | `Unlit` | — |
//! | the all-white image exceeds the full well (specular highlight, glossy glint) | `Saturated` | ambient + Σa > 1 |
//! | the light within a quarter period of the strongest path's code and the light of other codes differ by less than `min_bit_contrast` of the total (paths of similar strength with different codes: glass reflection vs transmission, depth edges) | `Ambiguous` | 1/3, i.e. the winning code must carry twice the light |
//! | fringe modulation too small or too low a contrast (weak return after Fresnel losses, cancelling paths) | `Weak` | \|Z\| < 0.01 full well or \|Z\| < 0.2 · DC |
//! | triangulated depth outside the working range, or no intersection | `OutOfRange` | 0.5–1.0 m |
//! | depth differs from a valid 4-neighbour by more than `edge_jump_m` (mixed pixels at depth edges, removed as the sensor's edge filter does) | `EdgeDropout` | 5 mm |
//!
//! # Noise
//!
//! Phase noise from shot and read noise, σ_u = P/(2π) · √(2/N) · σ_I / |Z| projector pixels, plus
//! the code quantisation q (σ = q/√12). Through triangulation this gives the distance-growing
//! depth noise σ_z ≈ z² / (f_p b) · σ_u (f_p the projector focal length in pixels, b the baseline),
//! and since |Z| ∝ 1/r² the shot-noise part grows further with distance. The per-pixel 1σ is
//! returned in [`SensorFrame::sigma`].
//!
//! # Time of flight
//!
//! [`SensorModel::TimeOfFlight`] is an ideal time-of-flight camera for comparison: the depth of the
//! first opaque surface along the straight pixel-centre ray (glass is invisible to it), with
//! Gaussian noise σ_z = `tof_sigma_at_1m_m` · z / 1 m, valid inside the working range.
mod capture;
mod config;
pub(crate) mod decode;
mod frame;
pub(crate) mod optics;
mod rig;

pub use capture::capture;
pub use config::{SensorConfig, SensorModel};
pub use frame::{PixelStatus, SensorFrame};
pub use rig::SensorRig;
