//! Triangle geometry in a CWBVH (obvhs), closest-hit and occlusion queries, and robust
//! spawning of secondary rays.
//!
//! obvhs reports hits by slot in `bvh.primitive_indices`; the triangles and their per-triangle
//! data are reordered into that slot order once at build time so the callback indexes them
//! directly. The triangle test is watertight (Woop, Benthin & Wald 2013): a ray through a shared
//! edge or vertex of a closed mesh hits one of its triangles, never neither. Barycentrics follow
//! `RtTriangle::compute_barycentric`: P = (1 − u − v) v0 + u v1 + v v2.
//!
//! obvhs 0.4's node test floors a box's entry distance at [`OBVHS_BOX_FLOOR`] whatever the ray's
//! `tmin`, so a box the ray leaves closer than that is culled with every triangle in it (a desk
//! 10 µm under a glass bottom). Queries therefore start the obvhs ray [`ORIGIN_SETBACK`] behind
//! the true origin and accept only hits beyond it: every surface at t > 0 is then farther than
//! the floor. Its slab test is not conservative either (a ray through a vertex on a box face can
//! miss the box by rounding), so the boxes the BVH is built over are the triangles' bounds
//! padded by [`box_padding`].
use glam::{Vec3, Vec3A};
use obvhs::{
    BvhBuildParams,
    aabb::Aabb,
    cwbvh::{CwBvh, builder::build_cwbvh},
    ray::{Ray, RayHit},
};
use scenes::TriMesh;
use std::time::Duration;

/// One triangle, its corners exactly as in the mesh (shared corners stay bit-identical, which
/// the watertight test relies on), world frame (m).
#[derive(Debug, Clone, Copy)]
struct Tri {
    v: [Vec3A; 3],
}

/// obvhs 0.4's floor on a box's entry distance (`cwbvh::node::EPSILON`), m.
pub const OBVHS_BOX_FLOOR: f32 = 1e-4;
/// How far behind its origin a query's obvhs ray starts, m: ten times [`OBVHS_BOX_FLOOR`].
pub const ORIGIN_SETBACK: f32 = 10.0 * OBVHS_BOX_FLOOR;

/// Padding of a triangle's bounding box in the BVH, m: 10 µm plus 10⁻⁵ of its largest
/// coordinate, far above the slab test's rounding for rays up to tens of metres long and far
/// below any object's size.
pub fn box_padding(lo: Vec3, hi: Vec3) -> f32 {
    1e-5 + 1e-5 * lo.abs().max(hi.abs()).max_element()
}

/// Shading data of one triangle.
#[derive(Debug, Clone, Copy)]
struct TriData {
    /// Index of the instance the triangle belongs to.
    instance: u32,
    /// Unit shading normals at the corners (world).
    normals: [Vec3; 3],
    /// Unit geometric normal (world), outward by winding.
    ng: Vec3,
}

/// A surface hit, world frame.
#[derive(Debug, Clone, Copy)]
pub struct Hit {
    /// Ray parameter of the hit (m when the ray direction is unit).
    pub t: f32,
    /// Hit point, m (interpolated from the vertices).
    pub p: Vec3,
    /// Per-component absolute error bound on `p`, m.
    pub p_err: Vec3,
    /// Unit geometric normal, outward (by the mesh's winding).
    pub ng: Vec3,
    /// Unit interpolated shading normal, in the same hemisphere as `ng`.
    pub ns: Vec3,
    /// Index of the instance hit.
    pub instance: u32,
    /// Triangle slot (an opaque id, used to skip self-intersection).
    pub prim: u32,
}

/// All triangles of a scene in one CWBVH.
pub struct Geometry {
    bvh: CwBvh,
    tris: Vec<Tri>,
    data: Vec<TriData>,
    bounds: (Vec3, Vec3),
}

/// Sentinel for "no triangle to skip".
pub const NO_PRIM: u32 = u32::MAX;

impl Geometry {
    /// Builds the BVH over `meshes` (world frame), where `meshes[i]` belongs to instance `i`.
    /// Degenerate (zero-area) triangles are dropped. Returns `None` when there is no triangle.
    pub fn build(meshes: &[&TriMesh]) -> Option<Self> {
        let mut boxes = Vec::new();
        let mut tris = Vec::new();
        let mut data = Vec::new();
        let (mut lo, mut hi) = (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN));
        for (inst, mesh) in meshes.iter().enumerate() {
            for t in 0..mesh.len() {
                let [a, b, c] = mesh.triangle(t);
                let cross = (b - a).cross(c - a);
                if !(cross.length_squared() > 0.0 && a.is_finite() && b.is_finite() && c.is_finite()) {
                    continue;
                }
                lo = lo.min(a.min(b).min(c));
                hi = hi.max(a.max(b).max(c));
                let ng = cross.normalize();
                let normals = mesh.corner_normals.get(t).copied().unwrap_or([ng; 3]).map(|n| {
                    let n = n.normalize_or_zero();
                    if n == Vec3::ZERO { ng } else { n }
                });
                let (tlo, thi) = (a.min(b).min(c), a.max(b).max(c));
                let pad = Vec3::splat(box_padding(tlo, thi));
                boxes.push(Aabb::new((tlo - pad).into(), (thi + pad).into()));
                tris.push(Tri { v: [a.into(), b.into(), c.into()] });
                data.push(TriData { instance: inst as u32, normals, ng });
            }
        }
        if tris.is_empty() {
            return None;
        }
        let bvh = build_cwbvh(&boxes, BvhBuildParams::medium_build(), &mut Duration::default());
        let tris = bvh.primitive_indices.iter().map(|&i| tris[i as usize]).collect();
        let data = bvh.primitive_indices.iter().map(|&i| data[i as usize]).collect();
        Some(Geometry { bvh, tris, data, bounds: (lo, hi) })
    }

    /// Number of triangle slots.
    pub fn len(&self) -> usize {
        self.tris.len()
    }
    /// True when empty (never, by construction).
    pub fn is_empty(&self) -> bool {
        self.tris.is_empty()
    }
    /// Axis-aligned bounds of all triangles, world m.
    pub fn bounds(&self) -> (Vec3, Vec3) {
        self.bounds
    }
    /// Corners of the triangle in slot `slot` (the id [`Hit::prim`] reports), world m.
    pub fn triangle(&self, slot: usize) -> [Vec3; 3] {
        self.tris[slot].v.map(Vec3::from)
    }

    /// Closest hit along `origin + t dir`, t ∈ (0, tmax), ignoring triangle `skip`.
    pub fn intersect(&self, origin: Vec3, dir: Vec3, tmax: f32, skip: u32) -> Option<Hit> {
        let (ray, wt) = make_ray(origin, dir, tmax);
        let mut hit = RayHit::none();
        let mut best = (0.0f32, 0.0f32);
        let found = self.bvh.ray_traverse(ray, &mut hit, |r, id| {
            if id as u32 == skip {
                return f32::INFINITY;
            }
            match wt.intersect(&self.tris[id], r.tmin, r.tmax) {
                Some((t, u, v)) if t < r.tmax => {
                    best = (u, v);
                    t
                }
                _ => f32::INFINITY,
            }
        });
        if !found {
            return None;
        }
        let slot = hit.primitive_id as usize;
        let (tri, d) = (&self.tris[slot], &self.data[slot]);
        let (u, v) = best;
        let w = 1.0 - u - v;
        let [v0, v1, v2] = tri.v.map(Vec3::from);
        let p = w * v0 + u * v1 + v * v2;
        // Rounding error of the barycentric interpolation (pbrt-v4's γ7 bound, doubled for the
        // single-precision barycentrics) — it scales with the coordinates' magnitude.
        let p_err = ((w * v0).abs() + (u * v1).abs() + (v * v2).abs()) * (2.0 * gamma(7));
        let mut ns = (w * d.normals[0] + u * d.normals[1] + v * d.normals[2]).normalize_or_zero();
        if ns == Vec3::ZERO {
            ns = d.ng;
        }
        if ns.dot(d.ng) < 0.0 {
            ns = -ns;
        }
        Some(Hit { t: hit.t - ORIGIN_SETBACK, p, p_err, ng: d.ng, ns, instance: d.instance, prim: slot as u32 })
    }

    /// True when nothing blocks the open segment `origin + t dir`, t ∈ (0, tmax), ignoring
    /// triangle `skip`.
    pub fn unoccluded(&self, origin: Vec3, dir: Vec3, tmax: f32, skip: u32) -> bool {
        let (ray, wt) = make_ray(origin, dir, tmax);
        self.bvh.ray_traverse_miss(ray, |r, id| {
            if id as u32 == skip {
                return f32::INFINITY;
            }
            match wt.intersect(&self.tris[id], r.tmin, r.tmax) {
                Some((t, _, _)) => t,
                None => f32::INFINITY,
            }
        })
    }
}

/// The obvhs ray of a query and its watertight-test setup: it starts [`ORIGIN_SETBACK`] behind
/// `origin` (so `t` along it is the query's t plus the setback) and accepts t ∈ (setback,
/// tmax + setback]. Negative zeros in the direction are made positive: obvhs picks the near box
/// plane by `direction < 0` but inverts −0 to −1/ε, so a −0 component (e.g. from `-Vec3::Z`)
/// makes the traversal miss every box.
#[inline(always)]
fn make_ray(origin: Vec3, dir: Vec3, tmax: f32) -> (Ray, WatertightRay) {
    let dir = dir + Vec3::ZERO;
    let start = origin - ORIGIN_SETBACK * dir;
    let ray = Ray::new(start.into(), dir.into(), ORIGIN_SETBACK, tmax + ORIGIN_SETBACK);
    (ray, WatertightRay::new(start.into(), dir.into()))
}

/// A ray prepared for the watertight triangle test (Woop, Benthin & Wald 2013): the shear that
/// maps the ray to the +z axis through the origin, as three rows applied to a corner's offset
/// from the origin. Corners shared by two triangles map to the same point, so their edge
/// functions agree exactly.
#[derive(Debug, Clone, Copy)]
struct WatertightRay {
    origin: Vec3A,
    /// Rows of the shear: x' = r·sx, y' = r·sy, z' = r·sz for a corner offset r.
    sx: Vec3A,
    sy: Vec3A,
    sz: Vec3A,
}

impl WatertightRay {
    fn new(origin: Vec3A, dir: Vec3A) -> Self {
        let a = dir.abs();
        // kz: the axis of the direction's largest component; kx, ky the other two.
        let kz = if a.x >= a.y && a.x >= a.z {
            0
        } else if a.y >= a.z {
            1
        } else {
            2
        };
        let (mut kx, mut ky) = ((kz + 1) % 3, (kz + 2) % 3);
        // Keep the winding: a negative major component mirrors the projected plane.
        if dir[kz] < 0.0 {
            std::mem::swap(&mut kx, &mut ky);
        }
        let [dx, dy, dz] = [dir[kx], dir[ky], dir[kz]];
        let (ex, ey, ez) = (Vec3A::AXES[kx], Vec3A::AXES[ky], Vec3A::AXES[kz]);
        let sx = ex - (dx / dz) * ez;
        let sy = ey - (dy / dz) * ez;
        let sz = (1.0 / dz) * ez;
        WatertightRay { origin, sx, sy, sz }
    }

    /// (t, u, v) of the hit with `tri` for t in (tmin, tmax], where P = (1 − u − v) v0 + u v1 + v v2.
    #[inline(always)]
    fn intersect(&self, tri: &Tri, tmin: f32, tmax: f32) -> Option<(f32, f32, f32)> {
        let rel = tri.v.map(|v| v - self.origin);
        // Corners in the ray's sheared frame (the ray is the +z axis through the origin).
        let [(ax, ay), (bx, by), (cx, cy)] = rel.map(|r| (r.dot(self.sx), r.dot(self.sy)));
        // Scaled barycentrics: edge functions of the edges opposite v0, v1, v2.
        let mut e0 = cx * by - cy * bx;
        let mut e1 = ax * cy - ay * cx;
        let mut e2 = bx * ay - by * ax;
        if e0 == 0.0 || e1 == 0.0 || e2 == 0.0 {
            // On an edge in single precision: decide in double (the products are exact there).
            let d = |x: f32| x as f64;
            e0 = (d(cx) * d(by) - d(cy) * d(bx)) as f32;
            e1 = (d(ax) * d(cy) - d(ay) * d(cx)) as f32;
            e2 = (d(bx) * d(ay) - d(by) * d(ax)) as f32;
        }
        if (e0 < 0.0 || e1 < 0.0 || e2 < 0.0) && (e0 > 0.0 || e1 > 0.0 || e2 > 0.0) {
            return None;
        }
        let det = e0 + e1 + e2;
        if det == 0.0 || !det.is_finite() {
            return None;
        }
        let t_scaled = e0 * rel[0].dot(self.sz) + e1 * rel[1].dot(self.sz) + e2 * rel[2].dot(self.sz);
        let t = t_scaled / det;
        (t > tmin && t <= tmax).then(|| (t, e1 / det, e2 / det))
    }
}

/// γ_n = n ε / (1 − n ε) with ε = f32::EPSILON / 2 (Higham's bound on n rounded operations).
#[inline]
pub fn gamma(n: u32) -> f32 {
    let e = n as f32 * f32::EPSILON * 0.5;
    e / (1.0 - e)
}

/// Origin for a ray leaving hit point `p` (error bound `p_err`) towards `dir`: pushed off the
/// surface along the geometric normal `ng` by the error bound projected on it, to the side `dir`
/// points to, then rounded away from the surface (pbrt-v4's OffsetRayOrigin). No fixed epsilon:
/// the offset scales with the magnitude of the coordinates.
#[inline]
pub fn offset_origin(p: Vec3, p_err: Vec3, ng: Vec3, dir: Vec3) -> Vec3 {
    let d = ng.abs().dot(p_err);
    let mut off = d * ng;
    if dir.dot(ng) < 0.0 {
        off = -off;
    }
    let mut po = p + off;
    for i in 0..3 {
        if off[i] > 0.0 {
            po[i] = po[i].next_up();
        } else if off[i] < 0.0 {
            po[i] = po[i].next_down();
        }
    }
    po
}

#[cfg(test)]
mod tests {
    use super::*;
    use scenes::scene::box_mesh;

    #[test]
    fn hits_report_the_original_triangle_data_after_the_bvh_reorder() {
        // Two boxes: instance 0 at the origin, instance 1 at x = 1. Rays down the z axis at each.
        let a = box_mesh(Vec3::ZERO, Vec3::splat(0.1));
        let b = box_mesh(Vec3::new(1.0, 0.0, 0.0), Vec3::splat(0.2));
        let g = Geometry::build(&[&a, &b]).unwrap();
        let h = g.intersect(Vec3::new(0.0, 0.0, 1.0), -Vec3::Z, f32::INFINITY, NO_PRIM).unwrap();
        assert_eq!(h.instance, 0);
        assert!((h.t - 0.9).abs() < 1e-6 && (h.p.z - 0.1).abs() < 1e-6);
        assert!((h.ng - Vec3::Z).length() < 1e-6 && (h.ns - Vec3::Z).length() < 1e-6);
        // Directions with negative zeros (−Z) must traverse like any other.
        let h = g.intersect(Vec3::new(1.05, 0.03, 1.0), -Vec3::Z, f32::INFINITY, NO_PRIM).unwrap();
        assert_eq!(h.instance, 1);
        assert!((h.p - Vec3::new(1.05, 0.03, 0.2)).length() < 1e-6);
        assert!(g.intersect(Vec3::new(0.5, 0.0, 1.0), -Vec3::Z, f32::INFINITY, NO_PRIM).is_none());
        assert!(!g.unoccluded(Vec3::new(0.0, 0.0, 1.0), -Vec3::Z, 2.0, NO_PRIM));
        assert!(g.unoccluded(Vec3::new(0.0, 0.0, 1.0), -Vec3::Z, 0.85, NO_PRIM));
    }

    #[test]
    fn offset_origins_never_reintersect_their_surface() {
        // Far from the origin (large coordinates), a ray leaving a face must not hit it again.
        let c = Vec3::new(300.0, -200.0, 50.0);
        let m = box_mesh(c, Vec3::splat(0.5));
        let g = Geometry::build(&[&m]).unwrap();
        for i in 0..500 {
            let f = i as f32 / 500.0;
            let o = c + Vec3::new(0.3 * (f * 17.0).sin(), 0.3 * (f * 11.0).cos(), 5.0);
            let h = g.intersect(o, -Vec3::Z, f32::INFINITY, NO_PRIM).unwrap();
            let dir = Vec3::new((f * 5.0).sin(), (f * 3.0).cos(), 1.0).normalize();
            let po = offset_origin(h.p, h.p_err, h.ng, dir);
            // Leaving the top face upwards without skipping the triangle itself: nothing is hit.
            assert!(g.intersect(po, dir, f32::INFINITY, NO_PRIM).is_none(), "self-hit at sample {i}");
        }
    }
}
