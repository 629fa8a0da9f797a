//! Light sources: rectangular area lights and the environment.
use crate::error::Result;
use crate::glassware::check_range;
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
            Environment::Map { .. } => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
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
