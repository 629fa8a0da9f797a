//! The unidirectional path tracer: next-event estimation with multiple importance sampling,
//! nested dielectrics, Russian roulette, and shadow rays through glass ([`CausticMode`]).
use super::{RayCounts, dielectric_scatter};
use crate::bsdf::{Ggx, fresnel_dielectric, sample_lambert};
use crate::geometry::{NO_PRIM, offset_origin};
use crate::media::{Crossing, MediumStack};
use crate::sampling::{INV_PI, Sampler, basis, power_heuristic};
use crate::scene::RenderScene;
use glam::Vec3;
use scenes::Material;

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
// Long on purpose: one path's loop, whose state (throughput, media stack, specular-chain flags,
// the previous vertex's pdf for MIS) every branch reads and updates.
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
        if bounces >= 5 && stack.is_empty() {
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
