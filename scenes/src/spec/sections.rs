//! The sections of a spec besides the glassware ranges: objects (and their liquids), the desk,
//! the layout, the lights and the camera rigs.
use crate::material::{IOR_WATER, Texture};
use serde::{Deserialize, Serialize};

/// One entry of `[[objects]]`: a glass object or an opaque distractor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectSpec {
    /// `cylindrical_cup`, `prismatic_cup`, `mug`, `wine_glass` (glass) or `box`, `can` (opaque).
    pub kind: String,
    /// How many of this kind (default 1).
    #[serde(default = "one")]
    pub count: u32,
    /// Index of refraction for glass (default 1.5; must be ≥ 1).
    #[serde(default)]
    pub ior: Option<f32>,
    /// Beer–Lambert absorption per metre (RGB) for tinted glass (default clear).
    #[serde(default)]
    pub absorption: Option<[f32; 3]>,
    /// Fixed base position `[x, y]` on the desk (m); random when absent.
    #[serde(default)]
    pub position: Option<[f32; 2]>,
    /// Fixed yaw (degrees); random when absent.
    #[serde(default)]
    pub yaw_deg: Option<f32>,
    /// A liquid inside the glass (glass objects only; absent = empty).
    #[serde(default)]
    pub liquid: Option<LiquidSpec>,
}
fn one() -> u32 {
    1
}

/// `liquid = { fill = …, ior = …, absorption = … }` of a glass object: a second dielectric
/// standing in the glass up to a fill level.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LiquidSpec {
    /// Filled fraction of the cavity's height, (0, 0.95].
    pub fill: f32,
    /// Index of refraction (default water, 1.333; ≥ 1).
    #[serde(default = "water_ior")]
    pub ior: f32,
    /// Beer–Lambert absorption per metre, RGB (default clear).
    #[serde(default)]
    pub absorption: [f32; 3],
}
fn water_ior() -> f32 {
    IOR_WATER
}

/// `[desk]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DeskSpec {
    /// Extent along x and y, m.
    pub size: [f32; 2],
    /// Thickness, m.
    pub thickness: f32,
    /// Albedo texture.
    pub texture: Texture,
}
impl Default for DeskSpec {
    fn default() -> Self {
        DeskSpec {
            size: [1.2, 0.8],
            thickness: 0.03,
            texture: Texture::Wood { light: [0.62, 0.42, 0.24], dark: [0.28, 0.15, 0.07], ring_spacing: 0.011, seed: 17 },
        }
    }
}

/// `[layout]`: where objects may be placed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LayoutSpec {
    /// Size `[x, y]` (m) of the centred rectangle the base centres are drawn from.
    pub area: [f32; 2],
    /// Minimal gap between the bounding cylinders of two objects, m.
    pub clearance: f32,
    /// Random positions tried per object before giving up.
    pub attempts: usize,
}
impl Default for LayoutSpec {
    fn default() -> Self {
        LayoutSpec { area: [0.34, 0.28], clearance: 0.015, attempts: 2000 }
    }
}

/// `[[lights]]`: a horizontal rectangular light facing down.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LightSpec {
    /// Centre, world m.
    pub centre: [f32; 3],
    /// Size `[x, y]`, m.
    pub size: [f32; 2],
    /// Radiance, linear RGB.
    pub radiance: [f32; 3],
}

/// `[rigs.panoramic]`: views on a hemisphere band around the desk centre.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PanoramicSpec {
    /// Number of views.
    pub views: u32,
    /// Image width, px.
    pub width: u32,
    /// Image height, px.
    pub height: u32,
    /// Vertical field of view, degrees.
    pub fov_y_deg: f32,
    /// Distance of the cameras from `target`, m.
    pub radius: f32,
    /// Elevation band above the desk plane, degrees.
    pub elevation_deg: [f32; 2],
    /// Point every camera looks at, world m.
    pub target: [f32; 3],
    /// Random jitter of each view's azimuth and elevation about `target`, uniform within ± this
    /// many degrees (0 = the exact orbit; elevations stay within [1°, 89.9°]).
    pub jitter_deg: f32,
    /// Random shift of each view's look-at point, uniform within ± this many metres per axis (0 = none).
    pub target_jitter_m: f32,
}
impl Default for PanoramicSpec {
    fn default() -> Self {
        PanoramicSpec {
            views: 60,
            width: 320,
            height: 240,
            fov_y_deg: 45.0,
            radius: 0.55,
            elevation_deg: [20.0, 70.0],
            target: [0.0, 0.0, 0.04],
            jitter_deg: 0.0,
            target_jitter_m: 0.0,
        }
    }
}

/// `[rigs.top_down]`: one fixed camera looking straight down, as the paper's depth camera.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TopDownSpec {
    /// Image width, px.
    pub width: u32,
    /// Image height, px.
    pub height: u32,
    /// Vertical field of view, degrees.
    pub fov_y_deg: f32,
    /// Camera height above the desk, m.
    pub height_m: f32,
}
impl Default for TopDownSpec {
    fn default() -> Self {
        TopDownSpec { width: 640, height: 480, fov_y_deg: 40.0, height_m: 0.8 }
    }
}

/// `[rigs]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RigsSpec {
    /// The orbit for NeRF (absent = none).
    #[serde(default = "some_default")]
    pub panoramic: Option<PanoramicSpec>,
    /// The fixed top-down camera (absent = none).
    #[serde(default = "some_default")]
    pub top_down: Option<TopDownSpec>,
}
fn some_default<T: Default>() -> Option<T> {
    Some(T::default())
}
impl Default for RigsSpec {
    fn default() -> Self {
        RigsSpec { panoramic: Some(PanoramicSpec::default()), top_down: Some(TopDownSpec::default()) }
    }
}
