//! Light transport: the unidirectional path tracer (next-event estimation with multiple
//! importance sampling, nested dielectrics, Russian roulette that spares paths inside glass) and
//! the deterministic specular tracer [`trace_specular`] that sensor models reuse.
mod path;
mod specular;
mod truth;

pub use path::{CausticMode, radiance};
pub use specular::{PathEnd, SpecularBranch, SpecularPath, SpecularVertex, VertexKind, trace_specular};
pub use truth::{GroundTruthHit, ground_truth};

use crate::bsdf::{fresnel_dielectric, reflect, refract};
use crate::geometry::Hit;
use glam::Vec3;

/// Ray counts of a piece of work, for the rays-per-second figure.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RayCounts {
    /// Closest-hit rays: camera rays and every continuation after a scattering event or a
    /// pass-through at a false dielectric boundary.
    pub closest: u64,
    /// Shadow (occlusion) rays of next-event estimation.
    pub shadow: u64,
}

impl RayCounts {
    /// All rays.
    pub fn total(&self) -> u64 {
        self.closest + self.shadow
    }
    /// Adds another count.
    pub fn add(&mut self, o: &RayCounts) {
        self.closest += o.closest;
        self.shadow += o.shadow;
    }
}

/// Reflection and refraction at a smooth dielectric interface.
#[derive(Debug, Clone, Copy)]
pub(crate) struct DielectricScatter {
    /// Unpolarised Fresnel reflectance (1 on total internal reflection).
    pub fresnel: f32,
    /// Mirror direction.
    pub reflected: Vec3,
    /// Refracted direction, `None` on total internal reflection.
    pub refracted: Option<Vec3>,
    /// The normal used (shading normal facing the incident side, or the geometric one where the
    /// shading normal would send a direction to the wrong side of the surface).
    pub normal: Vec3,
}

/// Fresnel and directions for a ray of direction `d` hitting `h`, relative IOR `eta` = n2 / n1.
pub(crate) fn dielectric_scatter(d: Vec3, h: &Hit, eta: f32) -> DielectricScatter {
    let wo = -d;
    let (mut ns, mut ng) = (h.ns, h.ng);
    if wo.dot(ng) < 0.0 {
        ns = -ns;
        ng = -ng;
    }
    let mut n = if wo.dot(ns) > 0.0 { ns } else { ng };
    let mut cos_i = wo.dot(n);
    let mut reflected = reflect(wo, n);
    let mut refracted = refract(wo, n, eta);
    let bad_r = reflected.dot(ng) <= 0.0;
    let bad_t = refracted.is_some_and(|t| t.dot(ng) >= 0.0);
    if (bad_r || bad_t) && n != ng {
        n = ng;
        cos_i = wo.dot(n);
        reflected = reflect(wo, n);
        refracted = refract(wo, n, eta);
    }
    let fresnel = if refracted.is_some() { fresnel_dielectric(cos_i, eta) } else { 1.0 };
    DielectricScatter { fresnel, reflected, refracted, normal: n }
}
