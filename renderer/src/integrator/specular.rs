//! The deterministic specular tracer [`trace_specular`] and the paths it returns.
use super::dielectric_scatter;
use crate::geometry::{NO_PRIM, offset_origin};
use crate::media::{Crossing, MediumStack};
use crate::scene::RenderScene;
use glam::Vec3;

/// Which branch [`trace_specular`] follows at a real dielectric interface.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SpecularBranch {
    /// Refract (throughput × (1 − F)); reflect only on total internal reflection.
    Transmit,
    /// Reflect (throughput × F).
    Reflect,
    /// Follow the likelier branch (reflect when F > 1/2), with its factor.
    Likelier,
}

/// What happened at a vertex of a specular path.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VertexKind {
    /// Refracted through a real dielectric interface.
    Refraction,
    /// Reflected at a dielectric interface by the branch choice.
    Reflection,
    /// Total internal reflection.
    TotalInternalReflection,
    /// A false boundary (overlapping shells, lower-priority medium): passed straight through.
    PassThrough,
    /// An opaque (non-dielectric) surface: the path ends here.
    Opaque,
}

/// One vertex of a [`SpecularPath`], world frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpecularVertex {
    /// Hit point, m.
    pub point: Vec3,
    /// Unit outward geometric normal of the triangle hit.
    pub geometric_normal: Vec3,
    /// Unit normal used for the interaction, facing the incident side (the interpolated shading
    /// normal unless it would send light to the wrong side of the surface).
    pub normal: Vec3,
    /// Distance travelled from the previous vertex (or the origin), m.
    pub distance: f32,
    /// Object id of the surface (0 for the desk and background instances).
    pub object_id: u16,
    /// The interaction.
    pub kind: VertexKind,
    /// IOR on the incident side (1 at an opaque vertex or pass-through).
    pub n1: f32,
    /// IOR on the far side (equal to `n1` except at refractions).
    pub n2: f32,
    /// Unit direction arriving at the vertex.
    pub incoming: Vec3,
    /// Unit direction leaving the vertex (equal to `incoming` at pass-through and opaque vertices).
    pub outgoing: Vec3,
    /// Fresnel reflectance at the interface (0 at pass-through and opaque vertices).
    pub fresnel: f32,
    /// Product of the Fresnel factors of the branches taken and the Beer–Lambert transmittance up
    /// to and including this vertex (no n² radiance scaling: it is the fraction of the ray's
    /// power carried along).
    pub throughput: Vec3,
}

/// How a specular path ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PathEnd {
    /// It reached an opaque surface (the last vertex).
    Opaque,
    /// It left the scene in this unit direction.
    Escaped(Vec3),
    /// It hit `max_vertices` interfaces first.
    MaxVertices,
}

/// The result of [`trace_specular`].
#[derive(Debug, Clone, PartialEq)]
pub struct SpecularPath {
    /// The vertices in order.
    pub vertices: Vec<SpecularVertex>,
    /// How it ended.
    pub end: PathEnd,
    /// Throughput at the end (that of the last vertex, or 1 with no vertex).
    pub throughput: Vec3,
}

impl SpecularPath {
    /// The first opaque vertex, if the path reached one.
    pub fn opaque_hit(&self) -> Option<&SpecularVertex> {
        self.vertices.last().filter(|v| v.kind == VertexKind::Opaque)
    }
}

/// Follows one ray from `origin` along unit `dir` deterministically through the specular
/// interfaces of the scene (dielectrics with nested media, taking `branch` at each real
/// interface), until it reaches an opaque surface, leaves the scene, or has made `max_vertices`
/// vertices. Area lights are not geometry and are ignored. The path starts in air.
pub fn trace_specular(scene: &RenderScene, origin: Vec3, dir: Vec3, branch: SpecularBranch, max_vertices: usize) -> SpecularPath {
    let mut vertices = Vec::new();
    let mut stack = MediumStack::new();
    let (mut o, mut d, mut skip) = (origin, dir.normalize(), NO_PRIM);
    let mut throughput = Vec3::ONE;
    while vertices.len() < max_vertices {
        let Some(h) = scene.geometry.intersect(o, d, f32::INFINITY, skip) else {
            return SpecularPath { vertices, end: PathEnd::Escaped(d), throughput };
        };
        throughput *= stack.transmittance(h.t);
        let object_id = scene.instances[h.instance as usize].id;
        let entering = d.dot(h.ng) < 0.0;
        let facing = if entering { h.ns } else { -h.ns };
        let mut v = SpecularVertex {
            point: h.p,
            geometric_normal: h.ng,
            normal: facing,
            distance: h.t,
            object_id,
            kind: VertexKind::Opaque,
            n1: stack.ior(),
            n2: stack.ior(),
            incoming: d,
            outgoing: d,
            fresnel: 0.0,
            throughput,
        };
        let Some(b) = scene.boundary(h.instance, entering) else {
            vertices.push(v);
            return SpecularPath { vertices, end: PathEnd::Opaque, throughput };
        };
        match stack.classify(&b) {
            Crossing::False => {
                stack.cross(&b);
                v.kind = VertexKind::PassThrough;
            }
            Crossing::Real { n1, n2 } => {
                let s = dielectric_scatter(d, &h, n2 / n1);
                v.normal = s.normal;
                v.n1 = n1;
                v.fresnel = s.fresnel;
                let reflect_it = match (s.refracted, branch) {
                    (None, _) => None,
                    (Some(_), SpecularBranch::Transmit) => Some(false),
                    (Some(_), SpecularBranch::Reflect) => Some(true),
                    (Some(_), SpecularBranch::Likelier) => Some(s.fresnel > 0.5),
                };
                match (reflect_it, s.refracted) {
                    (Some(false), Some(t)) => {
                        v.kind = VertexKind::Refraction;
                        v.n2 = n2;
                        v.outgoing = t;
                        throughput *= 1.0 - s.fresnel;
                        stack.cross(&b);
                    }
                    (Some(true), _) => {
                        v.kind = VertexKind::Reflection;
                        v.n2 = n1;
                        v.outgoing = s.reflected;
                        throughput *= s.fresnel;
                    }
                    _ => {
                        v.kind = VertexKind::TotalInternalReflection;
                        v.n2 = n1;
                        v.outgoing = s.reflected;
                    }
                }
                v.throughput = throughput;
            }
        }
        d = v.outgoing;
        o = offset_origin(h.p, h.p_err, h.ng, d);
        skip = h.prim;
        vertices.push(v);
    }
    SpecularPath { vertices, end: PathEnd::MaxVertices, throughput }
}
