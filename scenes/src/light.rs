//! Light sources: rectangular area lights and the environment.
use crate::error::Result;
use crate::limits::check_range;
use glam::Vec3;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// A one-sided rectangular emitter: corners `corner`, `corner + edge_u`, `corner + edge_u + edge_v`,
/// `corner + edge_v` (world, m). It emits on the side of `normal() = normalize(edge_u × edge_v)`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AreaLight {
    /// One corner, world frame, m.
    pub corner: Vec3,
    /// First edge, m.
    pub edge_u: Vec3,
    /// Second edge, m.
    pub edge_v: Vec3,
    /// Emitted radiance, linear RGB (W·sr⁻¹·m⁻² per channel, arbitrary scale).
    pub radiance: [f32; 3],
}

impl AreaLight {
    /// A horizontal light of size `w × h` (m) centred at `centre`, facing down (−z).
    pub fn facing_down(centre: Vec3, w: f32, h: f32, radiance: [f32; 3]) -> Self {
        // edge_u × edge_v must point down: u = +y·h, v = +x·w gives y × x = −z.
        let edge_u = Vec3::new(0.0, h, 0.0);
        let edge_v = Vec3::new(w, 0.0, 0.0);
        AreaLight { corner: centre - 0.5 * (edge_u + edge_v), edge_u, edge_v, radiance }
    }
    /// Unit normal of the emitting side.
    pub fn normal(&self) -> Vec3 {
        self.edge_u.cross(self.edge_v).normalize()
    }
    /// Area, m².
    pub fn area(&self) -> f32 {
        self.edge_u.cross(self.edge_v).length()
    }
    /// Centre point.
    pub fn centre(&self) -> Vec3 {
        self.corner + 0.5 * (self.edge_u + self.edge_v)
    }
    /// Checks that the corner is finite (within 20 m of the origin), both edges are 1 mm … 10 m
    /// long and not parallel, and the radiance is within [0, 1e6]; `field` names the light
    /// (`lights[2]`) in errors.
    pub fn validate(&self, field: &str) -> Result<()> {
        for (k, v) in self.corner.to_array().iter().enumerate() {
            check_range(&format!("{field}.corner[{k}]"), *v, -20.0, 20.0)?;
        }
        for (name, e) in [("edge_u", self.edge_u), ("edge_v", self.edge_v)] {
            check_range(&format!("{field}.{name} (length, m)"), e.length(), 1e-3, 10.0)?;
        }
        let sine = self.area() / (self.edge_u.length() * self.edge_v.length());
        check_range(&format!("{field}.edge_v (sine of the angle to edge_u)"), sine, 1e-3, 1.0 + 1e-5)?;
        for (k, v) in self.radiance.iter().enumerate() {
            check_range(&format!("{field}.radiance[{k}]"), *v, 0.0, 1e6)?;
        }
        Ok(())
    }
}

/// White point of [`blackbody_rgb`], K (CIE D65's correlated colour temperature).
pub const WHITE_POINT_K: f32 = 6504.0;

/// Linear RGB colour of a black body at `kelvin`, white-balanced to [`WHITE_POINT_K`] (which maps
/// to (1, 1, 1)) and scaled to Rec. 709 luminance 1. Planck's law is evaluated at one
/// representative wavelength per channel (R 610 nm, G 550 nm, B 465 nm): a light-colour
/// approximation (warm below the white point, blue above), not a colorimetric conversion.
pub fn blackbody_rgb(kelvin: f32) -> [f32; 3] {
    const C2: f64 = 0.014_387_77; // second radiation constant h c / k, m K
    let planck = |lambda_nm: f64, t: f64| {
        let l = lambda_nm * 1e-9;
        1.0 / (l.powi(5) * ((C2 / (l * t)).exp() - 1.0))
    };
    let t = (kelvin as f64).max(100.0);
    let c = [610.0, 550.0, 465.0].map(|l| planck(l, t) / planck(l, WHITE_POINT_K as f64));
    let y = 0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2];
    c.map(|v| (v / y) as f32)
}

/// Radiance arriving from infinitely far away in every direction not blocked by geometry.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum Environment {
    /// The same radiance in every direction (a white furnace when it is 1 and everything is white).
    Uniform {
        /// Linear RGB radiance.
        radiance: [f32; 3],
    },
    /// A procedural room/sky: smooth gradient from `ground` (below the horizon) through `horizon`
    /// to `zenith`, with a few soft bright "windows" so that glass shows highlights.
    Sky {
        /// Radiance straight up.
        zenith: [f32; 3],
        /// Radiance at the horizon.
        horizon: [f32; 3],
        /// Radiance below the horizon.
        ground: [f32; 3],
    },
    /// A procedural photo studio: a dim room (`ambient` above the horizon, 40 % of it below)
    /// with `panels` tall softboxes evenly around the horizon (each 20° wide in azimuth, from the
    /// horizon to 40° elevation, the first centred at azimuth [`STUDIO_FIRST_PANEL_DEG`]) and
    /// two ceiling strip lights along world y (see [`Environment::eval_procedural`]), all of
    /// radiance `panel`: sharp-edged, structured surroundings that glass reflects and refracts
    /// recognisably from every view, as a real room's windows and lamps do.
    Studio {
        /// Radiance of the room's walls and ceiling.
        ambient: [f32; 3],
        /// Radiance of the softboxes and strip lights.
        panel: [f32; 3],
        /// Number of softboxes around the horizon (0 … 12).
        panels: u32,
    },
    /// An equirectangular (lat-long) HDR map in an EXR file: u = azimuth from +x towards +y,
    /// v = 0 at +z (up).
    Map {
        /// Path of the EXR file (relative paths resolve against the spec file's folder).
        path: PathBuf,
        /// Multiplier on the map's values.
        scale: f32,
        /// Rotation of the map about world z, radians.
        rotation: f32,
    },
}

impl Environment {
    /// Checks every radiance (within [0, 1e6]), a map's scale (within [0, 1e6]) and rotation
    /// (finite, within ±100 rad); errors name the field (`environment.zenith[1]`). Whether a
    /// map's file exists is checked where it is read.
    pub fn validate(&self) -> Result<()> {
        let colours: Vec<(&str, &[f32; 3])> = match self {
            Environment::Uniform { radiance } => vec![("radiance", radiance)],
            Environment::Sky { zenith, horizon, ground } => vec![("zenith", zenith), ("horizon", horizon), ("ground", ground)],
            Environment::Studio { ambient, panel, panels } => {
                if *panels > 12 {
                    return Err(crate::SceneError::invalid("environment.panels", panels, "at most 12 softboxes"));
                }
                vec![("ambient", ambient), ("panel", panel)]
            }
            Environment::Map { scale, rotation, .. } => {
                check_range("environment.scale", *scale, 0.0, 1e6)?;
                check_range("environment.rotation", *rotation, -100.0, 100.0)?;
                Vec::new()
            }
        };
        for (name, c) in colours {
            for (k, v) in c.iter().enumerate() {
                check_range(&format!("environment.{name}[{k}]"), *v, 0.0, 1e6)?;
            }
        }
        Ok(())
    }

    /// Radiance of the procedural environments in world direction `d` (unit). `Map` is evaluated
    /// by the renderer, which loads the file; this returns `None` for it.
    pub fn eval_procedural(&self, d: Vec3) -> Option<Vec3> {
        match self {
            Environment::Uniform { radiance } => Some(Vec3::from(*radiance)),
            Environment::Sky { zenith, horizon, ground } => {
                let (z, h, g) = (Vec3::from(*zenith), Vec3::from(*horizon), Vec3::from(*ground));
                let base = if d.z >= 0.0 { h.lerp(z, d.z.powf(0.6)) } else { h.lerp(g, (-d.z).powf(0.3)) };
                // Two soft "windows" high on opposite walls give the glass recognisable highlights.
                let w1 = Vec3::new(0.6, -0.5, 0.62).normalize();
                let w2 = Vec3::new(-0.7, 0.4, 0.59).normalize();
                let lobe = |w: Vec3| (d.dot(w) - 0.95).max(0.0) * 20.0;
                Some(base * (1.0 + 3.0 * lobe(w1) + 1.5 * lobe(w2)))
            }
            Environment::Studio { ambient, panel, panels } => {
                let (ambient, panel) = (Vec3::from(*ambient), Vec3::from(*panel));
                let elevation = d.z.clamp(-1.0, 1.0).asin().to_degrees();
                let azimuth = d.y.atan2(d.x).to_degrees();
                let spacing = 360.0 / (*panels).max(1) as f32;
                let off = (azimuth - STUDIO_FIRST_PANEL_DEG).rem_euclid(spacing);
                let on_softbox = *panels > 0 && (0.0..=40.0).contains(&elevation) && (off <= 10.0 || off >= spacing - 10.0);
                // Two strips on a ceiling at unit height: x ∈ ±[0.3, 0.45], |y| < 1.2.
                let (cx, cy) = (d.x / d.z.max(1e-6), d.y / d.z.max(1e-6));
                let on_strip = d.z > 0.3 && (0.3..=0.45).contains(&cx.abs()) && cy.abs() < 1.2;
                Some(if on_softbox || on_strip {
                    panel
                } else if d.z >= 0.0 {
                    ambient
                } else {
                    0.4 * ambient
                })
            }
            Environment::Map { .. } => None,
        }
    }
}

/// Azimuth of the first softbox of [`Environment::Studio`], degrees from world +x towards +y.
pub const STUDIO_FIRST_PANEL_DEG: f32 = 15.0;

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn studio_softboxes_and_strips_are_where_documented() {
        let studio = Environment::Studio { ambient: [0.2; 3], panel: [5.0; 3], panels: 4 };
        assert!(studio.validate().is_ok());
        let at = |az: f32, el: f32| {
            let (a, e) = (az.to_radians(), el.to_radians());
            studio.eval_procedural(Vec3::new(e.cos() * a.cos(), e.cos() * a.sin(), e.sin())).unwrap().x
        };
        // Softboxes centred at 15°, 105°, 195°, 285°, each ±10° wide, 0–40° high.
        for (az, el, v) in [(15.0, 20.0, 5.0), (110.0, 5.0, 5.0), (-75.0, 39.0, 5.0), (60.0, 20.0, 0.2), (15.0, 45.0, 0.2)] {
            assert_eq!(at(az, el), v, "azimuth {az}°, elevation {el}°");
        }
        assert_eq!(at(0.0, -30.0), 0.2 * 0.4, "the floor");
        // Ceiling strips at |x/z| ∈ [0.3, 0.45]: 20° off the zenith towards ±x lies on one.
        assert_eq!(at(0.0, 70.0), 5.0);
        assert_eq!(at(180.0, 70.0), 5.0);
        assert_eq!(at(90.0, 70.0), 0.2);
        assert!(Environment::Studio { ambient: [0.2; 3], panel: [5.0; 3], panels: 13 }.validate().is_err());
        assert!(Environment::Studio { ambient: [-1.0; 3], panel: [5.0; 3], panels: 4 }.validate().is_err());
    }

    #[test]
    fn blackbody_is_white_at_the_white_point_warm_below_and_blue_above() {
        let lum = |c: [f32; 3]| 0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2];
        for c in blackbody_rgb(WHITE_POINT_K) {
            assert!((c - 1.0).abs() < 1e-5);
        }
        let warm = blackbody_rgb(2700.0);
        let cold = blackbody_rgb(10_000.0);
        assert!(warm[0] > warm[1] && warm[1] > warm[2], "{warm:?}");
        assert!(cold[2] > cold[1] && cold[1] > cold[0], "{cold:?}");
        for c in [warm, cold] {
            assert!((lum(c) - 1.0).abs() < 1e-5);
        }
    }
}
