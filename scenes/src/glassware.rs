//! The glassware families: parameters (m), parameter ranges, closed meshes in the object frame
//! (origin at the centre of the base, z up, a mug's handle along +x) and analytic volumes.
use crate::error::{Result, SceneError};
use crate::lathe::{Azimuth, revolve, sweep_tube};
use crate::limits::check_range;
use crate::mesh::TriMesh;
use glam::{Vec2, Vec3};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Azimuthal segments of smooth surfaces of revolution (volume error of the polygon < 0.1 %).
pub const SMOOTH_SEGMENTS: u32 = 96;
/// Facets around a mug handle's tube.
pub const HANDLE_SIDES: u32 = 24;
/// Steps along a mug handle's centre line.
pub const HANDLE_STEPS: usize = 40;
/// Fraction of the wall (or base) thickness by which a liquid volume overlaps into the glass
/// (see [`Glassware::liquid_mesh`]).
pub const LIQUID_WALL_OVERLAP: f32 = 0.4;

/// A straight or tapered tumbler. Radii are outer radii; `wall` is the radial wall thickness.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CylindricalCup {
    /// Outer radius at the base, m (range 0.025–0.045).
    pub radius_bottom: f32,
    /// Outer radius at the rim, m (range 0.025–0.05, ≥ radius_bottom).
    pub radius_top: f32,
    /// Total height, m (range 0.06–0.15).
    pub height: f32,
    /// Radial wall thickness, m (range 0.0015–0.005).
    pub wall: f32,
    /// Base thickness, m (range 0.003–0.015).
    pub base: f32,
}

/// An n-sided prismatic cup (hexagonal, octagonal …). Radii are outer circumradii; `wall` is the
/// wall thickness measured perpendicular to the faces.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PrismaticCup {
    /// Number of sides (5–12; 6 and 8 are the usual ones).
    pub sides: u32,
    /// Outer circumradius at the base, m (range 0.025–0.045).
    pub radius_bottom: f32,
    /// Outer circumradius at the rim, m (≥ radius_bottom).
    pub radius_top: f32,
    /// Total height, m (range 0.06–0.15).
    pub height: f32,
    /// Wall thickness perpendicular to the faces, m (range 0.0015–0.005).
    pub wall: f32,
    /// Base thickness, m (range 0.003–0.015).
    pub base: f32,
}

/// A mug: a straight cylindrical body plus a handle, a tube swept along a half-ellipse in the
/// xz plane on the +x side whose ends are embedded in the wall. The mesh is the union of two
/// closed solids (body, handle); the renderer treats their overlap as one piece of glass.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Mug {
    /// Outer body radius, m (range 0.03–0.05).
    pub radius: f32,
    /// Body height, m (range 0.07–0.12).
    pub height: f32,
    /// Wall thickness, m (range 0.003–0.006).
    pub wall: f32,
    /// Base thickness, m (range 0.004–0.012).
    pub base: f32,
    /// Distance from the body's outer wall to the outside of the handle's centre line, m
    /// (range 0.015–0.035).
    pub handle_reach: f32,
    /// Vertical distance between the handle's two attachment points, m (range 0.035–0.08).
    pub handle_span: f32,
    /// Radius of the handle's tube, m (range 0.003–0.008).
    pub handle_radius: f32,
}

/// A wine glass from a lathe profile: a disc foot with a conical top, a cylindrical stem and a
/// bowl that narrows slightly at the rim (tulip).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WineGlass {
    /// Foot radius, m (range 0.025–0.045).
    pub foot_radius: f32,
    /// Foot thickness at its edge, m (range 0.003–0.008).
    pub foot_thickness: f32,
    /// Stem radius, m (range 0.003–0.006).
    pub stem_radius: f32,
    /// Stem height from the foot's top to the bowl, m (range 0.04–0.10).
    pub stem_height: f32,
    /// Largest outer bowl radius, m (range 0.03–0.05).
    pub bowl_radius: f32,
    /// Bowl height, m (range 0.06–0.11).
    pub bowl_height: f32,
    /// Bowl wall thickness, m (range 0.0012–0.003).
    pub wall: f32,
}

/// One piece of glassware.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "family", rename_all = "snake_case")]
pub enum Glassware {
    /// Straight or tapered tumbler.
    CylindricalCup(CylindricalCup),
    /// n-sided prismatic cup.
    PrismaticCup(PrismaticCup),
    /// Mug with a handle.
    Mug(Mug),
    /// Wine glass.
    WineGlass(WineGlass),
}

/// Cross-section area factor k with area = k r²: π for a circle, (n/2) sin(2π/n) for an n-gon of
/// circumradius r.
fn section_factor(sides: Option<u32>) -> f64 {
    match sides {
        None => PI,
        Some(n) => 0.5 * n as f64 * (2.0 * PI / n as f64).sin(),
    }
}

/// Volume of a frustum of height h between similar sections of "radius" r1 and r2.
fn frustum_volume(k: f64, h: f64, r1: f64, r2: f64) -> f64 {
    k * h / 3.0 * (r1 * r1 + r1 * r2 + r2 * r2)
}

/// Profile of a (possibly tapered) cup in circumradius terms, with radial wall offset `wall_r`.
fn cup_profile(rb: f32, rt: f32, h: f32, wall_r: f32, base: f32) -> Vec<Vec2> {
    let r_at = |z: f32| rb + (rt - rb) * z / h;
    vec![
        Vec2::new(0.0, 0.0),
        Vec2::new(rb, 0.0),
        Vec2::new(rt, h),
        Vec2::new(rt - wall_r, h),
        Vec2::new(r_at(base) - wall_r, base),
        Vec2::new(0.0, base),
    ]
}

fn cup_volume(k: f64, rb: f32, rt: f32, h: f32, wall_r: f32, base: f32) -> f64 {
    let (rb, rt, h, w, b) = (rb as f64, rt as f64, h as f64, wall_r as f64, base as f64);
    let r_at = |z: f64| rb + (rt - rb) * z / h;
    frustum_volume(k, h, rb, rt) - frustum_volume(k, h - b, r_at(b) - w, rt - w)
}

impl Mug {
    /// How far the handle's centre-line ends sit inside the outer wall, m.
    fn handle_inset(&self) -> f32 {
        0.6 * self.wall
    }
    /// Height of the handle's centre above the base, m.
    pub fn handle_centre_z(&self) -> f32 {
        0.55 * self.height
    }
    /// The handle's centre line: a half-ellipse in the xz plane from the lower to the upper
    /// attachment point, `HANDLE_STEPS + 1` points (object frame, m).
    pub fn handle_centre_line(&self) -> Vec<Vec3> {
        let cx = self.radius - self.handle_inset();
        let (ax, az) = (self.handle_reach + self.handle_inset(), 0.5 * self.handle_span);
        let zc = self.handle_centre_z();
        (0..=HANDLE_STEPS)
            .map(|i| {
                let theta = -std::f32::consts::FRAC_PI_2 + std::f32::consts::PI * i as f32 / HANDLE_STEPS as f32;
                Vec3::new(cx + ax * theta.cos(), 0.0, zc + az * theta.sin())
            })
            .collect()
    }
    /// Arc length of the continuous handle centre line (numerical quadrature), m.
    fn handle_length(&self) -> f64 {
        let (ax, az) = ((self.handle_reach + self.handle_inset()) as f64, 0.5 * self.handle_span as f64);
        let n = 20_000;
        (0..n)
            .map(|i| {
                let th = -PI / 2.0 + PI * (i as f64 + 0.5) / n as f64;
                (ax * ax * th.sin().powi(2) + az * az * th.cos().powi(2)).sqrt() * PI / n as f64
            })
            .sum()
    }
}

impl WineGlass {
    /// Height at which the bowl starts (top of the stem), m.
    fn bowl_start(&self) -> f32 {
        self.foot_thickness + self.foot_cone() + self.stem_height
    }
    /// Height of the foot's conical top, m.
    fn foot_cone(&self) -> f32 {
        0.004
    }
    /// Bowl shape in [0, 1]: 0 at the bowl bottom, 1 at the rim; bulges a little below the rim.
    fn bowl_shape(u: f32) -> f32 {
        (u * (2.0 - u)).max(0.0).sqrt() * (1.0 - 0.12 * u * u) / 0.88
    }
    /// Bottom thickness of the bowl on the axis, m.
    fn bowl_bottom(&self) -> f32 {
        3.0 * self.wall
    }
    /// Outer and inner radius functions of height and their z ranges.
    fn outer_radius(&self, z: f32) -> f32 {
        let (tf, cone, z0) = (self.foot_thickness, self.foot_cone(), self.bowl_start());
        if z <= tf {
            self.foot_radius
        } else if z <= tf + cone {
            let s = (z - tf) / cone;
            self.foot_radius + (self.stem_radius - self.foot_radius) * s.sqrt()
        } else if z <= z0 {
            self.stem_radius
        } else {
            let u = ((z - z0) / self.bowl_height).min(1.0);
            self.stem_radius + (self.bowl_radius - self.stem_radius) * Self::bowl_shape(u)
        }
    }
    fn inner_radius(&self, z: f32) -> f32 {
        let zi0 = self.bowl_start() + self.bowl_bottom();
        let top = self.bowl_start() + self.bowl_height;
        let u = ((z - zi0) / (top - zi0)).clamp(0.0, 1.0);
        (self.bowl_radius - self.wall) * Self::bowl_shape(u)
    }
    /// Closed CCW profile, sampled with `n` points per curved part.
    fn profile(&self, n: usize) -> Vec<Vec2> {
        let (tf, cone, z0) = (self.foot_thickness, self.foot_cone(), self.bowl_start());
        let top = z0 + self.bowl_height;
        let zi0 = z0 + self.bowl_bottom();
        let mut p = vec![Vec2::new(0.0, 0.0), Vec2::new(self.foot_radius, 0.0), Vec2::new(self.foot_radius, tf)];
        for i in 1..=n {
            let z = tf + cone * (i as f32 / n as f32).powi(2);
            p.push(Vec2::new(self.outer_radius(z), z));
        }
        p.push(Vec2::new(self.stem_radius, z0));
        for i in 1..=2 * n {
            let z = z0 + self.bowl_height * i as f32 / (2 * n) as f32;
            p.push(Vec2::new(self.outer_radius(z), z));
        }
        // Inner surface from the rim down to the pole on the axis. Sampled densely in u near the
        // pole, where the radius changes fastest.
        for i in (0..=2 * n).rev() {
            let s = i as f32 / (2 * n) as f32;
            let z = zi0 + (top - zi0) * (1.0 - (1.0 - s).powi(2));
            p.push(Vec2::new(self.inner_radius(z), z));
        }
        if let Some(last) = p.last_mut() {
            last.x = 0.0;
        }
        p
    }
}

impl Glassware {
    /// Family name as written in specs (`cylindrical_cup`, `prismatic_cup`, `mug`, `wine_glass`).
    pub fn family(&self) -> &'static str {
        match self {
            Glassware::CylindricalCup(_) => "cylindrical_cup",
            Glassware::PrismaticCup(_) => "prismatic_cup",
            Glassware::Mug(_) => "mug",
            Glassware::WineGlass(_) => "wine_glass",
        }
    }

    /// Checks every parameter against its range, naming `field_prefix.param` when one is off.
    pub fn validate(&self, field_prefix: &str) -> Result<()> {
        let f = |name: &str| format!("{field_prefix}.{name}");
        match *self {
            Glassware::CylindricalCup(c) => {
                check_range(&f("radius_bottom"), c.radius_bottom, 0.015, 0.06)?;
                check_range(&f("radius_top"), c.radius_top, c.radius_bottom, 0.07)?;
                check_range(&f("height"), c.height, 0.03, 0.25)?;
                check_range(&f("wall"), c.wall, 0.001, 0.4 * c.radius_bottom)?;
                check_range(&f("base"), c.base, 0.002, 0.4 * c.height)
            }
            Glassware::PrismaticCup(c) => {
                if !(5..=12).contains(&c.sides) {
                    return Err(SceneError::invalid(f("sides"), c.sides, "must be within [5, 12]"));
                }
                check_range(&f("radius_bottom"), c.radius_bottom, 0.015, 0.06)?;
                check_range(&f("radius_top"), c.radius_top, c.radius_bottom, 0.07)?;
                check_range(&f("height"), c.height, 0.03, 0.25)?;
                check_range(&f("wall"), c.wall, 0.001, 0.3 * c.radius_bottom)?;
                check_range(&f("base"), c.base, 0.002, 0.4 * c.height)
            }
            Glassware::Mug(m) => {
                check_range(&f("radius"), m.radius, 0.02, 0.06)?;
                check_range(&f("height"), m.height, 0.05, 0.15)?;
                check_range(&f("wall"), m.wall, 0.002, 0.3 * m.radius)?;
                check_range(&f("base"), m.base, 0.003, 0.3 * m.height)?;
                check_range(&f("handle_radius"), m.handle_radius, 0.002, 0.01)?;
                // The inset handle end must stay inside the wall for the tube's full width.
                check_range(&f("handle_radius"), m.handle_radius, 0.0, (2.0 * m.radius * 0.6 * m.wall).sqrt() * 0.99)?;
                check_range(&f("handle_reach"), m.handle_reach, 2.5 * m.handle_radius, 0.05)?;
                // Both attachment points, tube included, must lie within the body's height.
                let max_span = 2.0 * (m.handle_centre_z().min(m.height - m.handle_centre_z()) - m.handle_radius);
                check_range(&f("handle_span"), m.handle_span, 4.0 * m.handle_radius, max_span)
            }
            Glassware::WineGlass(w) => {
                check_range(&f("foot_radius"), w.foot_radius, 0.02, 0.06)?;
                check_range(&f("foot_thickness"), w.foot_thickness, 0.002, 0.012)?;
                check_range(&f("stem_radius"), w.stem_radius, 0.002, 0.5 * w.foot_radius)?;
                check_range(&f("stem_height"), w.stem_height, 0.02, 0.15)?;
                check_range(&f("bowl_radius"), w.bowl_radius, 2.0 * w.stem_radius, 0.07)?;
                check_range(&f("bowl_height"), w.bowl_height, 0.03, 0.15)?;
                check_range(&f("wall"), w.wall, 0.001, 0.1 * w.bowl_radius)
            }
        }
    }

    /// The closed, outward-oriented mesh in the object frame (m).
    pub fn mesh(&self) -> TriMesh {
        match *self {
            Glassware::CylindricalCup(c) => {
                revolve(&cup_profile(c.radius_bottom, c.radius_top, c.height, c.wall, c.base), Azimuth::Smooth(SMOOTH_SEGMENTS))
            }
            Glassware::PrismaticCup(c) => {
                let wall_r = c.wall / (std::f32::consts::PI / c.sides as f32).cos();
                revolve(&cup_profile(c.radius_bottom, c.radius_top, c.height, wall_r, c.base), Azimuth::Faceted(c.sides))
            }
            Glassware::Mug(m) => {
                let mut body =
                    revolve(&cup_profile(m.radius, m.radius, m.height, m.wall, m.base), Azimuth::Smooth(SMOOTH_SEGMENTS));
                body.append(&sweep_tube(&m.handle_centre_line(), Vec3::Y, m.handle_radius, HANDLE_SIDES));
                body
            }
            Glassware::WineGlass(w) => revolve(&w.profile(24), Azimuth::Smooth(SMOOTH_SEGMENTS)),
        }
    }

    /// Volume of the continuous shape its parameters describe (m³), computed independently of the
    /// mesh: closed forms for the cups, quadrature of the continuous profile for the wine glass,
    /// body plus tube (π r² × arc length) for the mug, the sum of its two overlapping solids.
    pub fn analytic_volume(&self) -> f64 {
        match *self {
            Glassware::CylindricalCup(c) => cup_volume(PI, c.radius_bottom, c.radius_top, c.height, c.wall, c.base),
            Glassware::PrismaticCup(c) => {
                let wall_r = c.wall / (std::f32::consts::PI / c.sides as f32).cos();
                cup_volume(section_factor(Some(c.sides)), c.radius_bottom, c.radius_top, c.height, wall_r, c.base)
            }
            Glassware::Mug(m) => {
                cup_volume(PI, m.radius, m.radius, m.height, m.wall, m.base)
                    + PI * (m.handle_radius as f64).powi(2) * m.handle_length()
            }
            Glassware::WineGlass(w) => {
                let top = w.bowl_start() + w.bowl_height;
                let zi0 = w.bowl_start() + w.bowl_bottom();
                let integrate = |lo: f32, hi: f32, r: &dyn Fn(f32) -> f32| -> f64 {
                    let n = 200_000;
                    let h = (hi - lo) as f64 / n as f64;
                    (0..n).map(|i| PI * (r(lo + ((i as f64 + 0.5) * h) as f32) as f64).powi(2) * h).sum()
                };
                integrate(0.0, top, &|z| w.outer_radius(z)) - integrate(zi0, top, &|z| w.inner_radius(z))
            }
        }
    }

    /// Total height above the base, m.
    pub fn height(&self) -> f32 {
        match *self {
            Glassware::CylindricalCup(c) => c.height,
            Glassware::PrismaticCup(c) => c.height,
            Glassware::Mug(m) => m.height,
            Glassware::WineGlass(w) => w.bowl_start() + w.bowl_height,
        }
    }

    /// Height range `[bottom, rim]` of the inner cavity above the base (object frame, m): the
    /// top of the base (cups, mug) or the bottom of the bowl's inside (wine glass), and the rim.
    pub fn cavity(&self) -> [f32; 2] {
        match *self {
            Glassware::CylindricalCup(c) => [c.base, c.height],
            Glassware::PrismaticCup(c) => [c.base, c.height],
            Glassware::Mug(m) => [m.base, m.height],
            Glassware::WineGlass(w) => [w.bowl_start() + w.bowl_bottom(), w.bowl_start() + w.bowl_height],
        }
    }

    /// Height (object frame, m) of a liquid surface filling `fraction` ∈ [0, 1] of the cavity's height.
    pub fn fill_level(&self, fraction: f32) -> f32 {
        let [lo, hi] = self.cavity();
        lo + fraction * (hi - lo)
    }

    /// How far (m) a liquid volume reaches into the glass beyond the cavity: [`LIQUID_WALL_OVERLAP`]
    /// of the wall (or base) thickness.
    pub fn liquid_overlap(&self) -> f32 {
        match *self {
            Glassware::CylindricalCup(c) => LIQUID_WALL_OVERLAP * c.wall.min(c.base),
            Glassware::PrismaticCup(c) => LIQUID_WALL_OVERLAP * c.wall.min(c.base),
            Glassware::Mug(m) => LIQUID_WALL_OVERLAP * m.wall.min(m.base),
            Glassware::WineGlass(w) => LIQUID_WALL_OVERLAP * w.wall,
        }
    }

    /// Closed, outward mesh (object frame, m) of a liquid filling the cavity from its bottom up to
    /// the free surface at height `level` (clamped into the cavity). The volume reaches
    /// [`Glassware::liquid_overlap`] into the glass's inner wall and base, so that with a higher
    /// nesting priority than the glass the renderer sees one glass–liquid interface (the liquid's
    /// side and bottom, inside the glass) and one liquid–air interface (the flat top), and no air
    /// gap between glass and liquid.
    pub fn liquid_mesh(&self, level: f32) -> TriMesh {
        let [lo, hi] = self.cavity();
        let level = level.clamp(lo + 1e-4, hi);
        let ov = self.liquid_overlap();
        let cup = |rb: f32, rt: f32, h: f32, wall_r: f32, ov_r: f32, az: Azimuth| {
            let r_in = |z: f32| rb + (rt - rb) * z / h - wall_r + ov_r;
            let z0 = lo - ov;
            revolve(&[Vec2::new(0.0, z0), Vec2::new(r_in(z0), z0), Vec2::new(r_in(level), level), Vec2::new(0.0, level)], az)
        };
        match *self {
            Glassware::CylindricalCup(c) => {
                cup(c.radius_bottom, c.radius_top, c.height, c.wall, ov, Azimuth::Smooth(SMOOTH_SEGMENTS))
            }
            Glassware::PrismaticCup(c) => {
                let sec = 1.0 / (std::f32::consts::PI / c.sides as f32).cos();
                cup(c.radius_bottom, c.radius_top, c.height, c.wall * sec, ov * sec, Azimuth::Faceted(c.sides))
            }
            Glassware::Mug(m) => cup(m.radius, m.radius, m.height, m.wall, ov, Azimuth::Smooth(SMOOTH_SEGMENTS)),
            Glassware::WineGlass(w) => {
                let n = 48;
                let mut p = vec![Vec2::new(0.0, lo - ov)];
                for i in 0..=n {
                    let s = i as f32 / n as f32;
                    let z = lo + (level - lo) * s * s;
                    p.push(Vec2::new(w.inner_radius(z) + ov, z));
                }
                p.push(Vec2::new(0.0, level));
                revolve(&p, Azimuth::Smooth(SMOOTH_SEGMENTS))
            }
        }
    }

    /// Radius of a vertical cylinder about the object's z axis that contains the object, m.
    pub fn bounding_radius(&self) -> f32 {
        match *self {
            Glassware::CylindricalCup(c) => c.radius_top.max(c.radius_bottom),
            Glassware::PrismaticCup(c) => c.radius_top.max(c.radius_bottom),
            Glassware::Mug(m) => m.radius + m.handle_reach + m.handle_radius,
            Glassware::WineGlass(w) => w.foot_radius.max(w.bowl_radius * 1.03),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spec::FamilyRanges;

    fn samples() -> Vec<Glassware> {
        let mut out = Vec::new();
        for seed in 0..6 {
            for family in ["cylindrical_cup", "prismatic_cup", "mug", "wine_glass"] {
                out.push(FamilyRanges::default().sample(family, seed).unwrap());
            }
        }
        out
    }

    #[test]
    fn every_family_is_watertight_oriented_and_has_its_analytic_volume() {
        for g in samples() {
            g.validate("test").unwrap();
            let mesh = g.mesh();
            mesh.check_closed_oriented(g.family()).unwrap();
            let (v, a) = (mesh.volume(), g.analytic_volume());
            assert!(((v - a) / a).abs() < 0.01, "{}: mesh volume {v} vs analytic {a}", g.family());
        }
    }

    #[test]
    fn liquid_fills_the_cavity_up_to_its_level_and_is_watertight() {
        for g in samples() {
            let [lo, hi] = g.cavity();
            assert!(lo > 0.0 && hi > lo, "{}", g.family());
            let level = g.fill_level(0.6);
            let liquid = g.liquid_mesh(level);
            liquid.check_closed_oriented("liquid").unwrap();
            let (bmin, bmax) = liquid.bounds().unwrap();
            assert!((bmax.z - level).abs() < 1e-6 && (bmin.z - (lo - g.liquid_overlap())).abs() < 1e-6, "{}", g.family());
            // Straight mug: a cylinder of radius (R − wall + overlap) from (base − overlap) to the level.
            if let Glassware::Mug(m) = g {
                let ov = g.liquid_overlap() as f64;
                let r = m.radius as f64 - m.wall as f64 + ov;
                let expect = PI * r * r * (level as f64 - m.base as f64 + ov);
                let v = liquid.volume();
                assert!(((v - expect) / expect).abs() < 0.002, "mug liquid volume {v} vs {expect}");
            }
            // The liquid stays inside the glass's outer surface: below the rim, within its radius.
            assert!(bmax.z < g.height());
            let r_max = liquid.positions.iter().map(|p| p.truncate().length()).fold(0.0f32, f32::max);
            assert!(r_max < g.bounding_radius(), "{}: liquid radius {r_max}", g.family());
        }
    }

    #[test]
    fn shading_normals_point_outward() {
        for g in samples() {
            let m = g.mesh();
            for t in 0..m.len() {
                let [a, b, c] = m.triangle(t);
                let ng = (b - a).cross(c - a).normalize_or_zero();
                for n in m.corner_normals[t] {
                    assert!(n.dot(ng) > 0.3, "{} triangle {t}: shading normal against geometric normal", g.family());
                }
            }
        }
    }

    #[test]
    fn meshes_sit_on_the_base_within_their_bounding_radius() {
        for g in samples() {
            let (lo, hi) = g.mesh().bounds().unwrap();
            assert!(lo.z.abs() < 1e-6 && (hi.z - g.height()).abs() < 1e-4, "{}", g.family());
            let r = g.mesh().positions.iter().map(|p| p.truncate().length()).fold(0.0f32, f32::max);
            assert!(r <= g.bounding_radius() + 1e-5, "{}: {r} > {}", g.family(), g.bounding_radius());
        }
    }

    #[test]
    fn mug_handle_points_along_plus_x() {
        let g = FamilyRanges::default().sample("mug", 1).unwrap();
        let (lo, hi) = g.mesh().bounds().unwrap();
        assert!(hi.x > -lo.x + 0.01);
    }
}
