//! Hand-written neural-network parts with exact backward passes, checked against finite
//! differences: dense layers (SGEMM from `matrixmultiply`, batches split across rayon workers),
//! activations, MLPs, the multiresolution hash encoding, the spherical-harmonics direction
//! encoding and Adam. Batches are row-major `rows × width` slices of `f32`.

/// Compiles the element-wise kernel it wraps for AVX-512 and AVX2+FMA as well as baseline x86-64,
/// the best version picked at run time (`multiversion`). Rust never fuses a·b + c into an FMA on
/// its own, so every version does the same IEEE operations and gives the same results.
macro_rules! cpu_dispatched {
    ($kernel:item) => {
        #[multiversion::multiversion(targets("x86_64+avx512f+avx512bw+avx512cd+avx512dq+avx512vl", "x86_64+avx2+fma"))]
        $kernel
    };
}

pub mod activation;
pub mod adam;
pub mod dense;
pub mod hash;
pub mod mlp;
pub mod sh;

pub use activation::Activation;
pub use adam::{AdamConfig, AdamState};
pub use dense::{Dense, DenseGrad};
pub use hash::{HashEncoding, HashEncodingConfig, SUPPORTED_FEATURES};
pub use mlp::{Mlp, MlpCache, MlpConfig};
pub use sh::{SH_OUTPUTS, sh_backward, sh_forward};

/// FNV-1a 64 of `bytes`: the checksum of the binary weight files (`GGPRIOR`, `GGNERF`).
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| (h ^ b as u64).wrapping_mul(0x100_0000_01b3))
}
