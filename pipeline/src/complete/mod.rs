//! Shape completion with a learned shape prior (the paper's "Shape Completion", after DeepSDF,
//! Park et al. 2019): an auto-decoder f(z, x) → signed distance is trained on the `scenes`
//! glassware families ([`train`]); an object's partial cloud is normalised with its estimated
//! pose and height scale α = h_std / d_max, a latent code z is fitted so that the decoder is zero
//! at the observed points, and the decoder's zero level set, meshed on a grid, replaces the
//! partial cloud ([`completion`]).
//!
//! | module | what |
//! |---|---|
//! | [`sdf`] | exact signed distance to closed meshes (parry), DeepSDF-style SDF samples |
//! | [`shapes`] | training / held-out shapes from the families, the unit-height frame |
//! | [`decoder`] | the auto-decoder MLP on [`crate::nn`], latent re-injected halfway |
//! | [`prior`] | prior config, trained prior, its file format |
//! | [`train`] | training (clamped L1, code regulariser, Adam) |
//! | [`surface`] | coarse-to-fine grid + surface nets |
//! | [`completion`] | normalise, fit the code, extract, map back, substitute into the scene |
//! | [`evaluate`] | Chamfer / F-score, synthetic partial observations for tests and figures |
//!
//! Frames: observations and completions are in the world frame (m); poses are object→world; the
//! prior works in its unit-height frame ([`shapes::UnitFrame`]).
pub mod completion;
pub mod decoder;
pub mod evaluate;
pub mod file;
pub mod prior;
pub mod sdf;
pub mod shapes;
pub mod surface;
pub mod train;

pub use completion::{Completion, CompletionConfig, Observation, complete, mean_shape, substitute};
pub use decoder::{DecoderConfig, SdfDecoder};
pub use file::{CompletedObject, CompletionEntry, CompletionFile};
pub use prior::{Prior, PriorConfig, TrainConfig, TrainReport};
pub use shapes::{ShapeSetConfig, UnitFrame};
pub use train::{EpochProgress, train_prior, training_set};
