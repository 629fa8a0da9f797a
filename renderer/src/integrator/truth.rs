//! Ground truth along a straight ray: the first surface and the first opaque one.
use crate::geometry::{NO_PRIM, offset_origin};
use crate::scene::RenderScene;
use glam::Vec3;

/// Ground truth along one ray: the first surface of any kind and the first opaque surface.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GroundTruthHit {
    /// Ray parameter of the first surface (None = no return).
    pub first_t: Option<f32>,
    /// Object id of the first surface (0 = background or desk).
    pub first_id: u16,
    /// Unit shading normal of the first surface, world frame, facing the ray origin.
    pub first_normal: Vec3,
    /// Ray parameter of the first non-dielectric surface along the straight ray (None = none).
    pub opaque_t: Option<f32>,
}

/// Traces the straight ray `origin + t dir` (unit `dir`) for the ground-truth buffers: no
/// refraction, every dielectric surface is passed through until an opaque one.
pub fn ground_truth(scene: &RenderScene, origin: Vec3, dir: Vec3) -> GroundTruthHit {
    let mut out = GroundTruthHit { first_t: None, first_id: 0, first_normal: Vec3::ZERO, opaque_t: None };
    let (mut o, mut skip) = (origin, NO_PRIM);
    for _ in 0..256 {
        let Some(h) = scene.geometry.intersect(o, dir, f32::INFINITY, skip) else { break };
        let t = (h.p - origin).dot(dir);
        if out.first_t.is_none() {
            out.first_t = Some(t);
            out.first_id = scene.instances[h.instance as usize].id;
            out.first_normal = if h.ns.dot(dir) > 0.0 { -h.ns } else { h.ns };
        }
        if scene.boundary(h.instance, true).is_none() {
            out.opaque_t = Some(t);
            break;
        }
        o = offset_origin(h.p, h.p_err, h.ng, dir);
        skip = h.prim;
    }
    out
}
