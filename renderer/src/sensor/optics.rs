//! The two optical paths of a structured-light pixel, with the path tracer's optics (the same
//! intersection, Fresnel, Snell, nested-media and ray-spawning code as [`crate::integrator`]).
//!
//! * Camera side ([`camera_branches`]): the pixel ray is followed through every specular interface,
//!   splitting at each real dielectric interface into a transmitted branch (× (1 − F)) and a
//!   reflected one (× F). Branches whose throughput falls below `min_branch_throughput` are
//!   dropped. Each surviving branch ends on an opaque surface (where the pattern is scattered) or
//!   leaves the scene (where it may look straight into the projector's lens).
//! * Projector side ([`illuminate`]): which projector pixel lights an opaque point X. If the
//!   straight segment from X to the projector centre is free, it is the projection of X. If the
//!   first thing on it is glass, the projector pixel whose *refracted* ray (traced from the
//!   projector with [`trace_specular`], transmitted branch) lands on X is searched by Gauss–Newton
//!   iterations in projector-pixel coordinates, starting at the straight projection. If the
//!   segment is blocked by an opaque surface, X is in the projector's shadow.
//!
//! Approximations (stated where they matter): the projector is a pinhole (its aperture only
//! matters for looking into its lens); the irradiance through glass is the inverse square of the
//! unfolded path length times the Fresnel/Beer–Lambert throughput, without the focusing of curved
//! glass (caustics); the projector-side search follows the transmitted branch only, so light that
//! reaches X by a reflection off glass on the projector side (≈ 4 % at normal incidence) is
//! ignored; a point lit both directly and through glass gets only the direct light.
use super::{SensorConfig, SensorRig};
use crate::bsdf::Ggx;
use crate::geometry::{Hit, NO_PRIM, offset_origin};
use crate::integrator::{SpecularBranch, dielectric_scatter, trace_specular};
use crate::media::{Crossing, MediumStack};
use crate::sampling::{basis, luminance};
use crate::scene::RenderScene;
use glam::{Mat3, Vec2, Vec3};
use scenes::Material;
use std::f32::consts::PI;

/// How one camera-side branch ended.
#[derive(Debug, Clone, Copy)]
pub(crate) enum BranchEnd {
    /// On an opaque surface; `wo` is the unit direction back along the branch (towards the camera).
    Opaque { hit: Hit, wo: Vec3 },
    /// Left the scene from `from` along unit `dir`.
    Escaped { from: Vec3, dir: Vec3 },
}

/// A camera-side branch and the fraction of power it carries (luminance of the RGB throughput).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Branch {
    pub end: BranchEnd,
    pub throughput: f32,
}

struct Pending {
    origin: Vec3,
    dir: Vec3,
    skip: u32,
    stack: MediumStack,
    throughput: Vec3,
    vertices: usize,
}

/// Appends to `out` the branches of the ray `origin + t dir` (unit `dir`, starting in air).
pub(crate) fn camera_branches(scene: &RenderScene, origin: Vec3, dir: Vec3, cfg: &SensorConfig, out: &mut Vec<Branch>) {
    let first = out.len();
    let mut todo = vec![Pending { origin, dir, skip: NO_PRIM, stack: MediumStack::new(), throughput: Vec3::ONE, vertices: 0 }];
    while let Some(mut p) = todo.pop() {
        loop {
            if p.vertices >= cfg.max_vertices {
                break;
            }
            let Some(h) = scene.geometry.intersect(p.origin, p.dir, f32::INFINITY, p.skip) else {
                out.push(Branch { end: BranchEnd::Escaped { from: p.origin, dir: p.dir }, throughput: luminance(p.throughput) });
                break;
            };
            p.vertices += 1;
            p.throughput *= p.stack.transmittance(h.t);
            let entering = p.dir.dot(h.ng) < 0.0;
            let Some(b) = scene.boundary(h.instance, entering) else {
                out.push(Branch { end: BranchEnd::Opaque { hit: h, wo: -p.dir }, throughput: luminance(p.throughput) });
                break;
            };
            match p.stack.classify(&b) {
                Crossing::False => p.stack.cross(&b),
                Crossing::Real { n1, n2 } => {
                    let s = dielectric_scatter(p.dir, &h, n2 / n1);
                    match s.refracted {
                        Some(t) => {
                            let reflected = p.throughput * s.fresnel;
                            let budget = out.len() - first + todo.len() + 1 < cfg.max_branches;
                            if budget && luminance(reflected) >= cfg.min_branch_throughput {
                                todo.push(Pending {
                                    origin: offset_origin(h.p, h.p_err, h.ng, s.reflected),
                                    dir: s.reflected,
                                    skip: h.prim,
                                    stack: p.stack.clone(),
                                    throughput: reflected,
                                    vertices: p.vertices,
                                });
                            }
                            p.throughput *= 1.0 - s.fresnel;
                            if luminance(p.throughput) < cfg.min_branch_throughput {
                                break;
                            }
                            p.stack.cross(&b);
                            p.dir = t;
                        }
                        // Total internal reflection: all the power stays on this branch.
                        None => p.dir = s.reflected,
                    }
                }
            }
            p.origin = offset_origin(h.p, h.p_err, h.ng, p.dir);
            p.skip = h.prim;
        }
    }
}

/// How the projector lights an opaque point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Lit {
    /// Projector pixel coordinates of the ray that reaches the point, px.
    pub pixel: Vec2,
    /// Fresnel × Beer–Lambert throughput of the projector-side path (1 for a free line).
    pub throughput: f32,
    /// Unfolded length of the projector-side path, m.
    pub distance: f32,
    /// Unit direction at the point towards where the projector light comes from.
    pub wi: Vec3,
}

/// Unit world direction of projector pixel coordinates `q`.
fn projector_dir(rig: &SensorRig, rot: &Mat3, q: Vec2) -> Vec3 {
    (*rot * rig.projector.direction_camera(q)).normalize()
}

fn in_projector(rig: &SensorRig, q: Vec2) -> bool {
    q.x >= 0.0 && q.y >= 0.0 && q.x < rig.projector.width as f32 && q.y < rig.projector.height as f32
}

/// Which projector pixel lights the opaque point of `hit` (seen along `wo`), or `None` when the
/// point is in the projector's shadow, faces away from it, or lies outside its field.
pub(crate) fn illuminate(scene: &RenderScene, rig: &SensorRig, cfg: &SensorConfig, hit: &Hit, wo: Vec3) -> Option<Lit> {
    let centre = rig.projector.centre();
    let ng = if wo.dot(hit.ng) < 0.0 { -hit.ng } else { hit.ng };
    let to = centre - hit.p;
    let dist = to.length();
    let wi = to / dist;
    if wi.dot(ng) <= 0.0 {
        return None;
    }
    let origin = offset_origin(hit.p, hit.p_err, ng, wi);
    match scene.geometry.intersect(origin, wi, dist, hit.prim) {
        None => {
            let (q, _) = rig.projector.project(hit.p)?;
            in_projector(rig, q).then_some(Lit { pixel: q, throughput: 1.0, distance: dist, wi })
        }
        Some(b) if scene.boundary(b.instance, true).is_none() => None,
        Some(_) => search_refracted(scene, rig, cfg, hit),
    }
}

/// Gauss–Newton search for the projector pixel whose transmitted path ends at `hit.p`.
fn search_refracted(scene: &RenderScene, rig: &SensorRig, cfg: &SensorConfig, hit: &Hit) -> Option<Lit> {
    let rot = Mat3::from_quat(rig.projector.world_from_camera.rotation);
    let centre = rig.projector.centre();
    let target = hit.p;
    let land = |q: Vec2| -> Option<(Vec3, f32, f32, Vec3)> {
        let path = trace_specular(scene, centre, projector_dir(rig, &rot, q), SpecularBranch::Transmit, cfg.max_vertices);
        let v = path.opaque_hit()?;
        let length: f32 = path.vertices.iter().map(|v| v.distance).sum();
        Some((v.point, luminance(path.throughput), length, -v.incoming))
    };
    let (mut q, _) = rig.projector.project(target)?;
    let h = 0.05f32;
    for _ in 0..cfg.search_iterations {
        let (y, throughput, length, wi) = land(q)?;
        let r = y - target;
        if r.length() < cfg.search_tolerance_m {
            return in_projector(rig, q).then_some(Lit { pixel: q, throughput, distance: length, wi });
        }
        let (yu, ..) = land(q + Vec2::new(h, 0.0))?;
        let (yv, ..) = land(q + Vec2::new(0.0, h))?;
        let (ju, jv) = ((yu - y) / h, (yv - y) / h);
        // Normal equations of the 3×2 least-squares step J Δ = −r.
        let (a, b, c) = (ju.dot(ju), ju.dot(jv), jv.dot(jv));
        let det = a * c - b * b;
        if !(det.abs() > 1e-18) {
            return None;
        }
        let (gu, gv) = (-ju.dot(r), -jv.dot(r));
        let mut step = Vec2::new(c * gu - b * gv, a * gv - b * gu) / det;
        let max_step = 32.0;
        if step.length() > max_step {
            step *= max_step / step.length();
        }
        q += step;
        if !q.is_finite() {
            return None;
        }
    }
    None
}

/// Reflected radiance factor f_r · cos θ_i (1/sr, luminance) of the opaque surface at `hit` for
/// light arriving from `wi` and leaving towards `wo`, with the path tracer's materials.
pub(crate) fn reflectance_cos(scene: &RenderScene, hit: &Hit, wo: Vec3, wi: Vec3) -> f32 {
    let (mut ns, mut ng) = (hit.ns, hit.ng);
    if wo.dot(ng) < 0.0 {
        ns = -ns;
        ng = -ng;
    }
    if wo.dot(ns) <= 0.0 {
        ns = ng;
    }
    if wi.dot(ng) <= 0.0 {
        return 0.0;
    }
    match &scene.instances[hit.instance as usize].material {
        Material::Diffuse { texture } => luminance(texture.eval(hit.p)) * wi.dot(ns).max(0.0) / PI,
        Material::Glossy { specular, roughness } => {
            let (t, b) = basis(ns);
            let local = |w: Vec3| Vec3::new(w.dot(t), w.dot(b), w.dot(ns));
            luminance(Ggx::new(*roughness, Vec3::from(*specular)).eval_cos(local(wo), local(wi)))
        }
        Material::Dielectric { .. } => 0.0,
    }
}

/// Where an escaped camera-side branch passes the projector: the projector pixel it looks into,
/// when it passes within the lens aperture radius of the projector centre.
pub(crate) fn looks_into_projector(rig: &SensorRig, cfg: &SensorConfig, from: Vec3, dir: Vec3) -> Option<Vec2> {
    let v = rig.projector.centre() - from;
    let t = v.dot(dir);
    if t <= 0.0 || (v - t * dir).length() > cfg.projector_aperture_m {
        return None;
    }
    // The projector pixel whose ray leaves along −dir (the light the camera receives).
    let (q, _) = rig.projector.project(rig.projector.centre() - dir)?;
    in_projector(rig, q).then_some(q)
}
