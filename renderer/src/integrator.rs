//! Light transport: the unidirectional path tracer (next-event estimation with multiple
//! importance sampling, nested dielectrics, Russian roulette that spares paths inside glass) and
//! the deterministic specular tracer [`trace_specular`] that sensor models reuse.
use crate::bsdf::{Ggx, fresnel_dielectric, reflect, refract, sample_lambert};
use crate::geometry::{Hit, NO_PRIM, offset_origin};
use crate::media::{Crossing, MediumStack};
use crate::sampling::{INV_PI, Sampler, basis, power_heuristic};
use crate::scene::RenderScene;
use glam::Vec3;
use scenes::Material;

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

/// How area light reaches diffuse surfaces through glass.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CausticMode {
    /// Physically exact: shadow rays are blocked by glass; light through glass arrives only along
    /// BSDF-sampled specular chains (true caustics, but noisy at low spp).
    Exact,
    /// Shadow rays pass straight through glass as through a slab: 1 − F at every real interface
    /// (relative IOR ≥ 1, the segment's incidence angle) and RGB Beer–Lambert inside each medium.
    /// Area lights reached by a purely refracting specular chain after a diffuse or glossy vertex
    /// are not counted again (the shadow ray stands for them); chains with a reflection still
    /// count. Gives clean, slightly biased soft tinted "glass shadows" instead of focused
    /// caustics. Environment light is unaffected.
    Transparent,
}

/// The radiance (linear RGB) arriving along the ray `origin + t dir` (unit `dir`), estimated with
/// one path whose random numbers come from `sampler`; at most `max_depth` scattering events.
pub fn radiance(
    scene: &RenderScene,
    origin: Vec3,
    dir: Vec3,
    sampler: &mut Sampler,
    max_depth: u32,
    caustics: CausticMode,
    counts: &mut RayCounts,
) -> Vec3 {
    let transparent = caustics == CausticMode::Transparent;
    let mut had_rough = false;
    // The specular chain since the last rough vertex reflected at least once: no shadow ray
    // stands for it, so in transparent mode it still counts when it reaches a light.
    let mut chain_reflected = false;
    let mut l = Vec3::ZERO;
    let mut beta = Vec3::ONE;
    let mut stack = MediumStack::new();
    let (mut o, mut d, mut skip) = (origin, dir, NO_PRIM);
    let mut specular = true;
    let mut pdf_prev = 0.0f32;
    let mut bounces = 0u32;
    let mut steps = 0u32;
    let step_limit = 4 * max_depth + 64;
    loop {
        steps += 1;
        if steps > step_limit {
            break;
        }
        counts.closest += 1;
        let hit = scene.geometry.intersect(o, d, f32::INFINITY, skip);
        let tmax = hit.map_or(f32::INFINITY, |h| h.t);
        if !scene.lights.is_empty()
            && let Some(lh) = scene.intersect_lights(o, d, tmax)
        {
            if lh.radiance != Vec3::ZERO && !(transparent && specular && had_rough && !chain_reflected) {
                let w = if specular {
                    1.0
                } else {
                    let light = &scene.lights[lh.index];
                    let pdf_light = scene.light_probability(lh.index) * lh.t * lh.t / (lh.cos_light * light.area);
                    power_heuristic(pdf_prev, pdf_light)
                };
                l += beta * stack.transmittance(lh.t) * lh.radiance * w;
            }
            break;
        }
        let Some(h) = hit else {
            // Straight from a rough vertex the environment was also sampled directly: weight
            // the two strategies (after a specular vertex or the camera, only this one exists).
            let w = match &scene.environment_sampler {
                Some(env) if !specular => power_heuristic(pdf_prev, env.pdf(d)),
                _ => 1.0,
            };
            l += beta * scene.environment.eval(d) * w;
            break;
        };
        beta *= stack.transmittance(h.t);
        let entering = d.dot(h.ng) < 0.0;
        if let Some(b) = scene.boundary(h.instance, entering) {
            match stack.classify(&b) {
                Crossing::False => {
                    stack.cross(&b);
                    o = offset_origin(h.p, h.p_err, h.ng, d);
                    skip = h.prim;
                    continue;
                }
                Crossing::Real { n1, n2 } => {
                    bounces += 1;
                    if bounces > max_depth {
                        break;
                    }
                    let s = dielectric_scatter(d, &h, n2 / n1);
                    match s.refracted {
                        Some(t) if sampler.next() >= s.fresnel => {
                            d = t;
                            stack.cross(&b);
                            // Radiance is compressed by (n1/n2)² entering a denser medium.
                            let k = n1 / n2;
                            beta *= k * k;
                        }
                        _ => {
                            d = s.reflected;
                            chain_reflected = true;
                        }
                    }
                    o = offset_origin(h.p, h.p_err, h.ng, d);
                    skip = h.prim;
                    specular = true;
                }
            }
        } else {
            bounces += 1;
            if bounces > max_depth {
                break;
            }
            let wo = -d;
            let (mut ns, mut ng) = (h.ns, h.ng);
            if wo.dot(ng) < 0.0 {
                ns = -ns;
                ng = -ng;
            }
            if wo.dot(ns) <= 0.0 {
                ns = ng;
            }
            let lobe = Lobe::at(&scene.instances[h.instance as usize].material, h.p, ns, wo);
            // Next-event estimation towards one area light, weighted against BSDF sampling.
            if !scene.lights.is_empty() {
                let u_pick = sampler.next();
                let u = sampler.next2();
                if let Some((li, p_pick)) = scene.pick_light(u_pick) {
                    let light = &scene.lights[li];
                    let target = light.corner + u.x * light.edge_u + u.y * light.edge_v;
                    let so = offset_origin(h.p, h.p_err, ng, target - h.p);
                    let to = target - so;
                    let dist = to.length();
                    let wi = to / dist;
                    let cos_l = -wi.dot(light.normal);
                    if cos_l > 0.0 && wi.dot(ng) > 0.0 {
                        let (f_cos, pdf_bsdf) = lobe.eval(wi);
                        if f_cos != Vec3::ZERO {
                            counts.shadow += 1;
                            let tmax = dist * (1.0 - 1e-5);
                            let (vis, through_glass) = if transparent {
                                shadow_transmittance(scene, &stack, so, wi, tmax, h.prim, counts)
                            } else if scene.geometry.unoccluded(so, wi, tmax, h.prim) {
                                (stack.transmittance(tmax), false)
                            } else {
                                (Vec3::ZERO, false)
                            };
                            if vis != Vec3::ZERO {
                                let pdf_light = p_pick * dist * dist / (cos_l * light.area);
                                // Through glass only this strategy produces the path: weight 1.
                                let w = if through_glass { 1.0 } else { power_heuristic(pdf_light, pdf_bsdf) };
                                l += beta * f_cos * light.radiance * vis * (w / pdf_light);
                            }
                        }
                    }
                }
            }
            // Next-event estimation towards the environment, weighted against BSDF sampling.
            // Any surface (glass included) blocks it: light through glass comes by BSDF chains.
            if let Some(env) = &scene.environment_sampler {
                let (wi, pdf_env) = env.sample(sampler.next2());
                if pdf_env > 0.0 && wi.dot(ng) > 0.0 {
                    let (f_cos, pdf_bsdf) = lobe.eval(wi);
                    if f_cos != Vec3::ZERO {
                        counts.shadow += 1;
                        let so = offset_origin(h.p, h.p_err, ng, wi);
                        if scene.geometry.unoccluded(so, wi, f32::INFINITY, h.prim)
                            && (scene.lights.is_empty() || scene.intersect_lights(so, wi, f32::INFINITY).is_none())
                        {
                            let w = power_heuristic(pdf_env, pdf_bsdf);
                            l += beta * f_cos * scene.environment.eval(wi) * (w / pdf_env);
                        }
                    }
                }
            }
            let Some((wi, weight, pdf)) = lobe.sample(sampler.next2()) else { break };
            if wi.dot(ng) <= 0.0 {
                break;
            }
            beta *= weight;
            pdf_prev = pdf;
            specular = false;
            had_rough = true;
            chain_reflected = false;
            d = wi;
            o = offset_origin(h.p, h.p_err, ng, d);
            skip = h.prim;
        }
        // Russian roulette, never inside glass (where throughput is high and paths must get out).
        if bounces >= 3 && stack.is_empty() {
            let q = beta.max_element().min(0.95);
            if !(q > 0.0) || sampler.next() >= q {
                break;
            }
            beta /= q;
        }
    }
    l
}

/// Transmittance (linear RGB) along a shadow segment that passes straight through dielectrics
/// ([`CausticMode::Transparent`]), times the gain in solid angle that the glass gives the light;
/// 0 when an opaque surface blocks it. Returns that factor and whether any dielectric interface
/// was crossed. Each crossing counts as a closest-hit ray.
///
/// The straight segment stands for the refracted path through thin glass, each piece of glass
/// treated as a plane-parallel plate at the segment's incidence θ (a plate shifts a ray but keeps
/// its direction):
/// - every real interface transmits 1 − F(θ) with the relative IOR of the denser side over the
///   lighter (at a plate's exit the bent ray transmits exactly as much as at its entry, Fresnel
///   being reciprocal, so there is no total internal reflection);
/// - inside a medium of IOR n, Beer–Lambert acts over the refracted length, longer than the
///   straight one by cos θ / cos θ_n (sin θ_n = sin θ / n);
/// - a plate of thickness t brings the light's image closer by the sagittal and tangential image
///   shifts l_s = t (1 − cos θ / √(n² − sin² θ)) and l_t = t (1 − n² cos³ θ / (n² − sin² θ)^{3/2}),
///   so a light at distance r subtends r² / ((r − Σl_s)(r − Σl_t)) times its bare solid angle.
///
/// `stack` is the media the shading point is inside (empty in air); `tmax` is the distance to the
/// light sample, m.
fn shadow_transmittance(
    scene: &RenderScene,
    stack: &MediumStack,
    o: Vec3,
    d: Vec3,
    tmax: f32,
    skip: u32,
    counts: &mut RayCounts,
) -> (Vec3, bool) {
    let (mut o, mut skip, mut left) = (o, skip, tmax);
    let mut stack = stack.clone();
    let mut t = Vec3::ONE;
    let mut crossed = false;
    // Cosine of the incidence at the last real interface (1 before any).
    let mut cos_i = 1.0f32;
    let (mut shift_s, mut shift_t) = (0.0f32, 0.0f32);
    // Beer–Lambert and the image shifts over a straight piece of `length` m in the current medium.
    let mut through = |stack: &MediumStack, length: f32, cos_i: f32, t: &mut Vec3| {
        let n = stack.ior();
        if n <= 1.0 {
            *t *= stack.transmittance(length);
            return;
        }
        let root = (n * n - (1.0 - cos_i * cos_i)).max(1e-6).sqrt();
        let cos_n = root / n;
        *t *= stack.transmittance(length * cos_i / cos_n);
        let thickness = length * cos_i;
        shift_s += thickness * (1.0 - cos_i / root);
        shift_t += thickness * (1.0 - n * n * cos_i.powi(3) / root.powi(3));
    };
    for _ in 0..32 {
        let Some(h) = scene.geometry.intersect(o, d, left, skip) else {
            through(&stack, left, cos_i, &mut t);
            let (rs, rt) = (tmax - shift_s, tmax - shift_t);
            let gain = if rs > 0.0 && rt > 0.0 { tmax * tmax / (rs * rt) } else { 1.0 };
            return (t * gain, crossed);
        };
        let Some(b) = scene.boundary(h.instance, d.dot(h.ng) < 0.0) else { return (Vec3::ZERO, crossed) };
        through(&stack, h.t, cos_i, &mut t);
        if let Crossing::Real { n1, n2 } = stack.classify(&b) {
            crossed = true;
            cos_i = d.dot(h.ns).abs().min(1.0);
            let eta = if n2 >= n1 { n2 / n1 } else { n1 / n2 };
            t *= 1.0 - fresnel_dielectric(cos_i, eta);
        }
        stack.cross(&b);
        let no = offset_origin(h.p, h.p_err, h.ng, d);
        left = (left - (no - o).dot(d)).max(0.0);
        o = no;
        skip = h.prim;
        counts.closest += 1;
    }
    (Vec3::ZERO, crossed)
}

/// A non-specular reflection lobe at a hit, in world directions.
enum Lobe {
    Lambert { albedo: Vec3, n: Vec3 },
    Glossy { ggx: Ggx, t: Vec3, b: Vec3, n: Vec3, wo_local: Vec3 },
}

impl Lobe {
    fn at(material: &Material, p: Vec3, n: Vec3, wo: Vec3) -> Lobe {
        match material {
            Material::Diffuse { texture } => Lobe::Lambert { albedo: texture.eval(p), n },
            Material::Glossy { specular, roughness } => {
                let (t, b) = basis(n);
                Lobe::Glossy {
                    ggx: Ggx::new(*roughness, Vec3::from(*specular)),
                    t,
                    b,
                    n,
                    wo_local: Vec3::new(wo.dot(t), wo.dot(b), wo.dot(n)),
                }
            }
            // Not reached: dielectrics are handled as interfaces.
            Material::Dielectric { .. } => Lobe::Lambert { albedo: Vec3::ZERO, n },
        }
    }
    /// BSDF × cos for world direction `wi`, and the density of sampling it.
    fn eval(&self, wi: Vec3) -> (Vec3, f32) {
        match self {
            Lobe::Lambert { albedo, n } => {
                let c = wi.dot(*n);
                if c <= 0.0 { (Vec3::ZERO, 0.0) } else { (*albedo * (c * INV_PI), c * INV_PI) }
            }
            Lobe::Glossy { ggx, t, b, n, wo_local } => {
                let wl = Vec3::new(wi.dot(*t), wi.dot(*b), wi.dot(*n));
                (ggx.eval_cos(*wo_local, wl), ggx.pdf(*wo_local, wl))
            }
        }
    }
    /// A sampled direction, the weight f·cos/pdf and the pdf.
    fn sample(&self, u: glam::Vec2) -> Option<(Vec3, Vec3, f32)> {
        match self {
            Lobe::Lambert { albedo, n } => {
                let (w, pdf) = sample_lambert(*n, u);
                (pdf > 0.0).then_some((w, *albedo, pdf))
            }
            Lobe::Glossy { ggx, t, b, n, wo_local } => {
                let wl = ggx.sample(*wo_local, u)?;
                let pdf = ggx.pdf(*wo_local, wl);
                if !(pdf > 0.0) {
                    return None;
                }
                let f = ggx.eval_cos(*wo_local, wl);
                Some(((*t * wl.x + *b * wl.y + *n * wl.z).normalize(), f / pdf, pdf))
            }
        }
    }
}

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
