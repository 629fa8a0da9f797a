//! The scene spec (TOML): what a scene may contain and the ranges its random choices are drawn
//! from. A spec plus its seed determines the resolved scene completely.
use crate::camera::{Camera, Rig, orbit_positions};
use crate::error::{Result, SceneError};
use crate::glassware::{CylindricalCup, Glassware, Mug, PrismaticCup, WineGlass};
use crate::light::{AreaLight, Environment};
use crate::limits::{check_image, check_range};
use crate::material::{IOR_GLASS_DEFAULT, IOR_WATER, Material, Texture};
use crate::pose::Pose;
use crate::rng::Stream;
use crate::scene::{Desk, GLASS_PRIORITY, Liquid, RenderSettings, ResolvedScene, SCENE_FORMAT_VERSION, SceneObject, Shape};
use glam::Vec3;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// A closed range `[lo, hi]` of a parameter.
pub type Range = [f32; 2];

/// Parameter ranges of the cylindrical cup family (m).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CylindricalCupRanges {
    /// Outer base radius.
    pub radius_bottom: Range,
    /// Extra radius at the rim over the base (taper; 0 = straight).
    pub taper: Range,
    /// Height.
    pub height: Range,
    /// Wall thickness.
    pub wall: Range,
    /// Base thickness.
    pub base: Range,
}
impl Default for CylindricalCupRanges {
    fn default() -> Self {
        Self {
            radius_bottom: [0.028, 0.038],
            taper: [0.0, 0.008],
            height: [0.085, 0.12],
            wall: [0.0022, 0.0035],
            base: [0.006, 0.012],
        }
    }
}

/// Parameter ranges of the prismatic cup family (m).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PrismaticCupRanges {
    /// Side counts to choose from.
    pub sides: Vec<u32>,
    /// Outer base circumradius.
    pub radius_bottom: Range,
    /// Extra circumradius at the rim (taper).
    pub taper: Range,
    /// Height.
    pub height: Range,
    /// Wall thickness.
    pub wall: Range,
    /// Base thickness.
    pub base: Range,
}
impl Default for PrismaticCupRanges {
    fn default() -> Self {
        Self {
            sides: vec![6, 8],
            radius_bottom: [0.03, 0.04],
            taper: [0.0, 0.006],
            height: [0.08, 0.11],
            wall: [0.0025, 0.0035],
            base: [0.007, 0.012],
        }
    }
}

/// Parameter ranges of the mug family (m).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MugRanges {
    /// Body radius.
    pub radius: Range,
    /// Body height.
    pub height: Range,
    /// Wall thickness.
    pub wall: Range,
    /// Base thickness.
    pub base: Range,
    /// Handle reach beyond the wall.
    pub handle_reach: Range,
    /// Handle span as a fraction of the body height.
    pub handle_span_fraction: Range,
    /// Handle tube radius.
    pub handle_radius: Range,
}
impl Default for MugRanges {
    fn default() -> Self {
        Self {
            radius: [0.036, 0.044],
            height: [0.085, 0.105],
            wall: [0.0035, 0.005],
            base: [0.006, 0.01],
            handle_reach: [0.02, 0.03],
            handle_span_fraction: [0.5, 0.65],
            handle_radius: [0.0045, 0.006],
        }
    }
}

/// Parameter ranges of the wine glass family (m).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WineGlassRanges {
    /// Foot radius.
    pub foot_radius: Range,
    /// Foot thickness.
    pub foot_thickness: Range,
    /// Stem radius.
    pub stem_radius: Range,
    /// Stem height.
    pub stem_height: Range,
    /// Bowl radius.
    pub bowl_radius: Range,
    /// Bowl height.
    pub bowl_height: Range,
    /// Bowl wall.
    pub wall: Range,
}
impl Default for WineGlassRanges {
    fn default() -> Self {
        Self {
            foot_radius: [0.03, 0.038],
            foot_thickness: [0.003, 0.005],
            stem_radius: [0.0035, 0.005],
            stem_height: [0.05, 0.075],
            bowl_radius: [0.036, 0.044],
            bowl_height: [0.075, 0.095],
            wall: [0.0015, 0.0025],
        }
    }
}

/// Ranges of all glassware families; parameters are drawn uniformly from them.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FamilyRanges {
    /// Cylindrical cups.
    pub cylindrical_cup: CylindricalCupRanges,
    /// Prismatic cups.
    pub prismatic_cup: PrismaticCupRanges,
    /// Mugs.
    pub mug: MugRanges,
    /// Wine glasses.
    pub wine_glass: WineGlassRanges,
}

/// Glass families a spec may name.
pub const GLASS_FAMILIES: [&str; 4] = ["cylindrical_cup", "prismatic_cup", "mug", "wine_glass"];

fn check_ranges(prefix: &str, named: &[(&str, Range)]) -> Result<()> {
    for (name, [lo, hi]) in named {
        if !(lo.is_finite() && hi.is_finite() && *lo >= 0.0 && lo <= hi) {
            return Err(SceneError::invalid(
                format!("{prefix}.{name}"),
                format!("[{lo}, {hi}]"),
                "must be finite with 0 ≤ lo ≤ hi",
            ));
        }
    }
    Ok(())
}

impl FamilyRanges {
    /// Checks that every range is well formed.
    pub fn validate(&self) -> Result<()> {
        let c = &self.cylindrical_cup;
        check_ranges(
            "ranges.cylindrical_cup",
            &[("radius_bottom", c.radius_bottom), ("taper", c.taper), ("height", c.height), ("wall", c.wall), ("base", c.base)],
        )?;
        let p = &self.prismatic_cup;
        check_ranges(
            "ranges.prismatic_cup",
            &[("radius_bottom", p.radius_bottom), ("taper", p.taper), ("height", p.height), ("wall", p.wall), ("base", p.base)],
        )?;
        if p.sides.is_empty() || p.sides.iter().any(|s| !(5..=12).contains(s)) {
            return Err(SceneError::invalid(
                "ranges.prismatic_cup.sides",
                format!("{:?}", p.sides),
                "must be a non-empty list of values within [5, 12]",
            ));
        }
        let m = &self.mug;
        check_ranges(
            "ranges.mug",
            &[
                ("radius", m.radius),
                ("height", m.height),
                ("wall", m.wall),
                ("base", m.base),
                ("handle_reach", m.handle_reach),
                ("handle_span_fraction", m.handle_span_fraction),
                ("handle_radius", m.handle_radius),
            ],
        )?;
        let w = &self.wine_glass;
        check_ranges(
            "ranges.wine_glass",
            &[
                ("foot_radius", w.foot_radius),
                ("foot_thickness", w.foot_thickness),
                ("stem_radius", w.stem_radius),
                ("stem_height", w.stem_height),
                ("bowl_radius", w.bowl_radius),
                ("bowl_height", w.bowl_height),
                ("wall", w.wall),
            ],
        )
    }

    /// Draws one piece of glassware of `family` from the ranges with `seed`.
    pub fn sample(&self, family: &str, seed: u64) -> Result<Glassware> {
        let mut rng = Stream::new(seed, family);
        let mut draw = |r: Range| rng.range(r[0] as f64, r[1] as f64) as f32;
        let g = match family {
            "cylindrical_cup" => {
                let c = &self.cylindrical_cup;
                let rb = draw(c.radius_bottom);
                Glassware::CylindricalCup(CylindricalCup {
                    radius_bottom: rb,
                    radius_top: rb + draw(c.taper),
                    height: draw(c.height),
                    wall: draw(c.wall),
                    base: draw(c.base),
                })
            }
            "prismatic_cup" => {
                let p = &self.prismatic_cup;
                let sides = p.sides[(draw([0.0, 1.0]) * p.sides.len() as f32) as usize % p.sides.len()];
                let rb = draw(p.radius_bottom);
                Glassware::PrismaticCup(PrismaticCup {
                    sides,
                    radius_bottom: rb,
                    radius_top: rb + draw(p.taper),
                    height: draw(p.height),
                    wall: draw(p.wall),
                    base: draw(p.base),
                })
            }
            "mug" => {
                let m = &self.mug;
                let height = draw(m.height);
                Glassware::Mug(Mug {
                    radius: draw(m.radius),
                    height,
                    wall: draw(m.wall),
                    base: draw(m.base),
                    handle_reach: draw(m.handle_reach),
                    handle_span: draw(m.handle_span_fraction) * height,
                    handle_radius: draw(m.handle_radius),
                })
            }
            "wine_glass" => {
                let w = &self.wine_glass;
                Glassware::WineGlass(WineGlass {
                    foot_radius: draw(w.foot_radius),
                    foot_thickness: draw(w.foot_thickness),
                    stem_radius: draw(w.stem_radius),
                    stem_height: draw(w.stem_height),
                    bowl_radius: draw(w.bowl_radius),
                    bowl_height: draw(w.bowl_height),
                    wall: draw(w.wall),
                })
            }
            other => {
                return Err(SceneError::invalid(
                    "kind",
                    other,
                    format!("unknown glass family; expected one of {GLASS_FAMILIES:?}"),
                ));
            }
        };
        g.validate(family)?;
        Ok(g)
    }
}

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

/// A scene spec file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneSpec {
    /// Name, copied into the resolved scene.
    pub name: String,
    /// Root seed of every random choice.
    pub seed: u64,
    /// The desk.
    #[serde(default)]
    pub desk: DeskSpec,
    /// Placement area and clearance.
    #[serde(default)]
    pub layout: LayoutSpec,
    /// Objects, in the order their instance ids are given.
    pub objects: Vec<ObjectSpec>,
    /// Glassware parameter ranges.
    #[serde(default)]
    pub ranges: FamilyRanges,
    /// Area lights.
    #[serde(default)]
    pub lights: Vec<LightSpec>,
    /// Environment light.
    #[serde(default = "default_environment")]
    pub environment: Environment,
    /// A named lighting that replaces `lights` and/or `environment` when the scene resolves
    /// (none: both as written).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lighting: Option<Lighting>,
    /// Camera rigs.
    #[serde(default)]
    pub rigs: RigsSpec,
    /// Render settings.
    #[serde(default)]
    pub render: RenderSettings,
}
/// Named lightings of a spec (`lighting = "…"`), for studying how lighting shows glass to a NeRF
/// (README § Figures). Each keeps the scene's total light power and is deterministic.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Lighting {
    /// Dex-NeRF's light array: the spec's area lights replaced by [`LIGHT_ARRAY_SIDE`]² small
    /// lights (6 × 6 cm, facing down) on a 15 cm grid 0.8 m above the desk centre, sharing the
    /// replaced lights' total power equally; the environment as written.
    LightArray,
    /// The spec's area lights in a photo studio ([`Environment::Studio`]: a dim room, four
    /// softboxes around the horizon and two ceiling strips) instead of the environment.
    Studio,
}

/// Lights per side of [`Lighting::LightArray`].
pub const LIGHT_ARRAY_SIDE: usize = 5;

impl Lighting {
    /// The area lights and environment of this lighting, from a spec's `lights` and
    /// `environment`.
    pub fn apply(self, lights: &[AreaLight], environment: &Environment) -> (Vec<AreaLight>, Environment) {
        match self {
            Lighting::LightArray => {
                let power = lights.iter().fold(Vec3::ZERO, |p, l| p + Vec3::from(l.radiance) * l.area());
                let (size, pitch, n) = (0.06f32, 0.15f32, LIGHT_ARRAY_SIDE);
                let radiance = (power / ((n * n) as f32 * size * size)).to_array();
                let half = 0.5 * (n - 1) as f32 * pitch;
                let array = (0..n * n)
                    .map(|k| {
                        let centre = Vec3::new(-half + pitch * (k % n) as f32, -half + pitch * (k / n) as f32, 0.8);
                        AreaLight::facing_down(centre, size, size, radiance)
                    })
                    .collect();
                (array, environment.clone())
            }
            Lighting::Studio => {
                (lights.to_vec(), Environment::Studio { ambient: [0.25, 0.25, 0.26], panel: [4.0, 3.9, 3.8], panels: 4 })
            }
        }
    }
}

fn default_environment() -> Environment {
    Environment::Sky { zenith: [0.9, 0.95, 1.0], horizon: [0.7, 0.7, 0.68], ground: [0.25, 0.22, 0.2] }
}

/// Layouts [`SceneSpec::resolve`] draws (from sub-seeds of the seed) before it gives up placing
/// the objects.
pub const LAYOUT_ROUNDS: usize = 16;

/// The scene a command's `--scene` argument names: a `scene.json` (by its extension), a preset
/// of [`PRESETS`] or a spec TOML file, resolved. `seed` overrides the seed: a spec's (which
/// changes the layout) or a `scene.json`'s recorded seed (the seed of the random numbers of
/// whatever the command does with it). An argument that is neither a preset nor a readable file
/// is an error that lists the presets.
pub fn load_scene(arg: &str, seed: Option<u64>) -> Result<ResolvedScene> {
    if arg.ends_with(".json") {
        let mut scene = ResolvedScene::load(Path::new(arg))?;
        if let Some(seed) = seed {
            scene.seed = seed;
        }
        return Ok(scene);
    }
    let mut spec = if PRESETS.iter().any(|(name, _)| *name == arg) {
        SceneSpec::load(arg)?
    } else {
        let text = std::fs::read_to_string(arg).map_err(|e| SceneError::UnknownScene {
            arg: arg.to_string(),
            presets: PRESETS.iter().map(|(n, _)| *n).collect::<Vec<_>>().join(", "),
            reason: e.to_string(),
        })?;
        SceneSpec::from_toml(&text, Path::new(arg))?
    };
    if let Some(seed) = seed {
        spec.seed = seed;
    }
    spec.resolve()
}

/// Presets shipped in `scenes/presets/`, by name.
pub const PRESETS: [(&str, &str); 2] =
    [("default", include_str!("../presets/default.toml")), ("tiny", include_str!("../presets/tiny.toml"))];

impl SceneSpec {
    /// Parses and validates a spec from TOML text; `origin` names the source in errors and is the
    /// folder relative environment-map paths resolve against.
    pub fn from_toml(text: &str, origin: &Path) -> Result<Self> {
        let mut spec: SceneSpec =
            toml::from_str(text).map_err(|e| SceneError::Parse { path: origin.into(), message: e.to_string() })?;
        if let Environment::Map { path, .. } = &mut spec.environment
            && path.is_relative()
        {
            *path = origin.parent().unwrap_or(Path::new(".")).join(&*path);
        }
        spec.validate()?;
        Ok(spec)
    }

    /// Reads a spec file, or a preset when `path_or_preset` names one of [`PRESETS`].
    pub fn load(path_or_preset: &str) -> Result<Self> {
        if let Some((name, text)) = PRESETS.iter().find(|(n, _)| *n == path_or_preset) {
            return SceneSpec::from_toml(text, &PathBuf::from(format!("scenes/presets/{name}.toml")));
        }
        let path = Path::new(path_or_preset);
        let text = std::fs::read_to_string(path).map_err(|e| SceneError::io(path, e))?;
        SceneSpec::from_toml(&text, path)
    }

    /// Checks every field's range; errors name the field and value.
    pub fn validate(&self) -> Result<()> {
        let d = &self.desk;
        for (i, s) in d.size.iter().enumerate() {
            check_range(&format!("desk.size[{i}]"), *s, 0.2, 10.0)?;
        }
        check_range("desk.thickness", d.thickness, 0.001, 0.5)?;
        d.texture.validate("desk.texture")?;
        for (i, a) in self.layout.area.iter().enumerate() {
            check_range(&format!("layout.area[{i}]"), *a, 0.0, d.size[i])?;
        }
        check_range("layout.clearance", self.layout.clearance, 0.0, 0.5)?;
        if self.layout.attempts == 0 {
            return Err(SceneError::invalid("layout.attempts", 0, "must be at least 1"));
        }
        self.ranges.validate()?;
        if self.objects.is_empty() {
            return Err(SceneError::invalid("objects", "[]", "a scene needs at least one object"));
        }
        for (i, o) in self.objects.iter().enumerate() {
            let field = |n: &str| format!("objects[{i}].{n}");
            let glass = GLASS_FAMILIES.contains(&o.kind.as_str());
            if !glass && o.kind != "box" && o.kind != "can" {
                return Err(SceneError::invalid(
                    field("kind"),
                    &o.kind,
                    format!("expected one of {GLASS_FAMILIES:?}, \"box\" or \"can\""),
                ));
            }
            if o.count == 0 || o.count > 64 {
                return Err(SceneError::invalid(field("count"), o.count, "must be within [1, 64]"));
            }
            if let Some(ior) = o.ior {
                if !glass {
                    return Err(SceneError::invalid(field("ior"), ior, "only glass objects have an IOR"));
                }
                check_range(&field("ior"), ior, 1.0, 3.0)?;
            }
            if let Some(a) = o.absorption {
                for (k, v) in a.iter().enumerate() {
                    check_range(&format!("objects[{i}].absorption[{k}]"), *v, 0.0, 1.0e4)?;
                }
            }
            if let Some(l) = &o.liquid {
                if !glass {
                    return Err(SceneError::invalid(field("liquid"), &o.kind, "only glass objects can hold a liquid"));
                }
                check_range(&field("liquid.fill"), l.fill, 1e-3, 0.95)?;
                check_range(&field("liquid.ior"), l.ior, 1.0, 3.0)?;
                for (k, v) in l.absorption.iter().enumerate() {
                    check_range(&format!("objects[{i}].liquid.absorption[{k}]"), *v, 0.0, 1.0e4)?;
                }
            }
            if let Some(yaw) = o.yaw_deg {
                check_range(&field("yaw_deg"), yaw, -360.0, 360.0)?;
            }
            if let Some([x, y]) = o.position {
                check_range(&field("position[0]"), x, -0.5 * d.size[0], 0.5 * d.size[0])?;
                check_range(&field("position[1]"), y, -0.5 * d.size[1], 0.5 * d.size[1])?;
            }
        }
        for (i, l) in self.lights.iter().enumerate() {
            for k in 0..2 {
                check_range(&format!("lights[{i}].centre[{k}]"), l.centre[k], -20.0, 20.0)?;
            }
            check_range(&format!("lights[{i}].centre[2]"), l.centre[2], 0.05, 20.0)?;
            for k in 0..2 {
                check_range(&format!("lights[{i}].size[{k}]"), l.size[k], 1e-3, 10.0)?;
            }
            for k in 0..3 {
                check_range(&format!("lights[{i}].radiance[{k}]"), l.radiance[k], 0.0, 1e6)?;
            }
        }
        self.environment.validate()?;
        if let Environment::Map { path, .. } = &self.environment
            && !path.is_file()
        {
            return Err(SceneError::invalid("environment.path", path.display(), "file not found"));
        }
        if let Some(p) = &self.rigs.panoramic {
            if p.views == 0 || p.views > 10_000 {
                return Err(SceneError::invalid("rigs.panoramic.views", p.views, "must be within [1, 10000]"));
            }
            check_image("rigs.panoramic", p.width, p.height)?;
            check_range("rigs.panoramic.fov_y_deg", p.fov_y_deg, 1.0, 170.0)?;
            check_range("rigs.panoramic.radius", p.radius, 0.05, 20.0)?;
            check_range("rigs.panoramic.elevation_deg[0]", p.elevation_deg[0], 1.0, 89.9)?;
            check_range("rigs.panoramic.elevation_deg[1]", p.elevation_deg[1], p.elevation_deg[0], 89.9)?;
            check_range("rigs.panoramic.jitter_deg", p.jitter_deg, 0.0, 30.0)?;
            check_range("rigs.panoramic.target_jitter_m", p.target_jitter_m, 0.0, 0.5)?;
            for (k, v) in p.target.iter().enumerate() {
                check_range(&format!("rigs.panoramic.target[{k}]"), *v, -10.0, 10.0)?;
            }
        }
        if let Some(t) = &self.rigs.top_down {
            check_image("rigs.top_down", t.width, t.height)?;
            check_range("rigs.top_down.fov_y_deg", t.fov_y_deg, 1.0, 170.0)?;
            check_range("rigs.top_down.height_m", t.height_m, 0.1, 20.0)?;
        }
        self.render.validate()
    }

    /// Resolves the spec: draws every object's parameters, pose and material, places the objects
    /// without overlap, and builds the lights and camera rigs. When the layout cannot place every
    /// object, it is drawn again from a sub-seed of the seed (up to [`LAYOUT_ROUNDS`] layouts), so
    /// every seed gives a scene unless the desk is really too crowded; a seed whose first layout
    /// fits gives the same scene as without the retries.
    pub fn resolve(&self) -> Result<ResolvedScene> {
        let mut round = 0;
        let objects = loop {
            // Round 0 is the layout stream of the seed itself; later rounds use sub-seeds.
            let layout_seed = if round == 0 { self.seed } else { crate::rng::hash(self.seed, &[0x1a_7007, round as u64]) };
            match self.place_objects(Stream::new(layout_seed, "layout")) {
                Err(SceneError::Placement { index, kind, attempts, .. }) if round + 1 >= LAYOUT_ROUNDS => {
                    return Err(SceneError::Placement { index, kind, attempts, rounds: LAYOUT_ROUNDS });
                }
                Err(SceneError::Placement { .. }) => round += 1,
                Err(e) => return Err(e),
                Ok(objects) => break objects,
            }
        };
        let lights: Vec<AreaLight> =
            self.lights.iter().map(|l| AreaLight::facing_down(Vec3::from(l.centre), l.size[0], l.size[1], l.radiance)).collect();
        let (lights, environment) = match self.lighting {
            Some(l) => l.apply(&lights, &self.environment),
            None => (lights, self.environment.clone()),
        };
        let mut rigs = Vec::new();
        if let Some(p) = &self.rigs.panoramic {
            let target = Vec3::from(p.target);
            let azimuth0 = Stream::new(self.seed, "rig").range(0.0, std::f64::consts::TAU) as f32;
            let eyes = orbit_positions(
                p.views as usize,
                p.radius,
                p.elevation_deg[0].to_radians(),
                p.elevation_deg[1].to_radians(),
                target,
                azimuth0,
            );
            let mut jitter = Stream::new(self.seed, "rig_jitter");
            let cameras = eyes
                .iter()
                .enumerate()
                .map(|(i, &eye)| {
                    let (mut eye, mut look) = (eye, target);
                    if p.jitter_deg > 0.0 {
                        let off = eye - target;
                        let j = p.jitter_deg.to_radians() as f64;
                        let azimuth = off.y.atan2(off.x) + jitter.range(-j, j) as f32;
                        let elevation = ((off.z / p.radius).clamp(-1.0, 1.0).asin() + jitter.range(-j, j) as f32)
                            .clamp(1f32.to_radians(), 89.9f32.to_radians());
                        eye = target
                            + p.radius
                                * Vec3::new(elevation.cos() * azimuth.cos(), elevation.cos() * azimuth.sin(), elevation.sin());
                    }
                    if p.target_jitter_m > 0.0 {
                        let t = p.target_jitter_m as f64;
                        look += Vec3::new(jitter.range(-t, t) as f32, jitter.range(-t, t) as f32, jitter.range(-t, t) as f32);
                    }
                    Camera::look_at(format!("view_{i:03}"), p.width, p.height, p.fov_y_deg.to_radians(), eye, look)
                })
                .collect();
            rigs.push(Rig { name: "panoramic".into(), cameras });
        }
        if let Some(t) = &self.rigs.top_down {
            let cam = Camera::look_at(
                "top_down",
                t.width,
                t.height,
                t.fov_y_deg.to_radians(),
                Vec3::new(0.0, 0.0, t.height_m),
                Vec3::ZERO,
            );
            rigs.push(Rig { name: "top_down".into(), cameras: vec![cam] });
        }
        Ok(ResolvedScene {
            format_version: SCENE_FORMAT_VERSION,
            name: self.name.clone(),
            seed: self.seed,
            desk: Desk { size: self.desk.size, thickness: self.desk.thickness, texture: self.desk.texture.clone() },
            objects,
            lights,
            environment,
            rigs,
            render: self.render.clone(),
        })
    }

    /// Draws every object (shape, material, yaw) and places it on the desk with the yaws and
    /// positions drawn from `layout_rng`.
    fn place_objects(&self, mut layout_rng: Stream) -> Result<Vec<SceneObject>> {
        let mut objects = Vec::new();
        let mut placed: Vec<(glam::Vec2, f32)> = Vec::new();
        let mut material_rng = Stream::new(self.seed, "materials");
        let mut index = 0usize;
        for spec in &self.objects {
            for _ in 0..spec.count {
                let object_seed = crate::rng::hash(self.seed, &[index as u64, 0x000b_1ec7]);
                let shape = match spec.kind.as_str() {
                    "box" => {
                        let mut r = Stream::new(object_seed, "box");
                        Shape::Box {
                            half_extents: Vec3::new(
                                r.range(0.025, 0.05) as f32,
                                r.range(0.02, 0.04) as f32,
                                r.range(0.03, 0.06) as f32,
                            ),
                        }
                    }
                    "can" => {
                        let mut r = Stream::new(object_seed, "can");
                        Shape::Can { radius: r.range(0.028, 0.034) as f32, height: r.range(0.09, 0.12) as f32 }
                    }
                    family => Shape::Glass { glass: self.ranges.sample(family, object_seed)? },
                };
                let material = match &shape {
                    Shape::Glass { .. } => Material::Dielectric {
                        ior: spec.ior.unwrap_or(IOR_GLASS_DEFAULT),
                        absorption: spec.absorption.unwrap_or([0.0; 3]),
                        priority: GLASS_PRIORITY,
                    },
                    Shape::Box { .. } => {
                        let hue = material_rng.next_f64() as f32;
                        Material::Diffuse {
                            texture: Texture::Checker { a: pastel(hue), b: pastel(hue + 0.5).map(|c| c * 0.4), size: 0.012 },
                        }
                    }
                    Shape::Can { .. } => {
                        let hue = material_rng.next_f64() as f32;
                        Material::Glossy { specular: pastel(hue), roughness: 0.25 }
                    }
                };
                let radius = shape.bounding_radius();
                let yaw = match spec.yaw_deg {
                    Some(d) => d.to_radians(),
                    None => layout_rng.range(0.0, std::f64::consts::TAU) as f32,
                };
                let centre = match spec.position {
                    Some(p) => {
                        let c = glam::Vec2::from(p);
                        if placed.iter().any(|(q, r)| (c - *q).length() < r + radius + self.layout.clearance) {
                            return Err(SceneError::invalid(
                                format!("objects (instance {index}).position"),
                                format!("{p:?}"),
                                "overlaps an object placed before it",
                            ));
                        }
                        c
                    }
                    None => {
                        let half = glam::Vec2::from(self.layout.area) * 0.5;
                        let mut found = None;
                        for _ in 0..self.layout.attempts {
                            let c = glam::Vec2::new(
                                layout_rng.range(-half.x as f64, half.x as f64) as f32,
                                layout_rng.range(-half.y as f64, half.y as f64) as f32,
                            );
                            if placed.iter().all(|(q, r)| (c - *q).length() >= r + radius + self.layout.clearance) {
                                found = Some(c);
                                break;
                            }
                        }
                        found.ok_or(SceneError::Placement {
                            index,
                            kind: spec.kind.clone(),
                            attempts: self.layout.attempts,
                            rounds: 1,
                        })?
                    }
                };
                placed.push((centre, radius));
                let liquid = match (&shape, &spec.liquid) {
                    (Shape::Glass { glass }, Some(l)) => Some(Liquid {
                        fill_fraction: l.fill,
                        level: glass.fill_level(l.fill),
                        ior: l.ior,
                        absorption: l.absorption,
                    }),
                    _ => None,
                };
                let kind_count = objects.iter().filter(|o: &&SceneObject| o.shape.kind() == shape.kind()).count();
                objects.push(SceneObject {
                    id: (index + 1) as u16,
                    name: format!("{}_{kind_count}", shape.kind()),
                    shape,
                    material,
                    world_from_object: Pose::from_yaw(yaw, centre.extend(0.0)),
                    liquid,
                });
                index += 1;
            }
        }
        Ok(objects)
    }
}

/// A saturated but light colour from a hue in [0, 1).
fn pastel(hue: f32) -> [f32; 3] {
    let h = hue.rem_euclid(1.0) * 6.0;
    let f = |k: f32| {
        let x = (h + k).rem_euclid(6.0);
        (1.0 - (x - 3.0).abs().min(3.0) / 1.5).clamp(0.0, 1.0)
    };
    [0.15 + 0.6 * (1.0 - f(0.0)), 0.15 + 0.6 * (1.0 - f(4.0)), 0.15 + 0.6 * (1.0 - f(2.0))]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn err_of(toml_text: &str) -> String {
        SceneSpec::from_toml(toml_text, Path::new("test.toml")).and_then(|s| s.resolve()).unwrap_err().to_string()
    }
    const BASE: &str = "name = \"t\"\nseed = 3\n";

    #[test]
    fn presets_resolve_deterministically_without_overlap() {
        for (name, _) in PRESETS {
            let spec = SceneSpec::load(name).unwrap();
            let a = spec.resolve().unwrap();
            assert_eq!(a, spec.resolve().unwrap(), "{name}: same seed, same scene");
            for (i, o) in a.objects.iter().enumerate() {
                assert_eq!(o.id as usize, i + 1);
                for p in &a.objects[..i] {
                    let d = (o.world_from_object.translation - p.world_from_object.translation).truncate().length();
                    assert!(d >= o.shape.bounding_radius() + p.shape.bounding_radius(), "{name}: {} overlaps {}", o.name, p.name);
                }
            }
            let mut other = spec.clone();
            other.seed += 1;
            assert_ne!(a.objects, other.resolve().unwrap().objects, "{name}: another seed changes the scene");
        }
    }

    #[test]
    fn default_preset_has_one_of_each_glass_kind_and_two_opaque_objects() {
        let s = SceneSpec::load("default").unwrap().resolve().unwrap();
        for family in GLASS_FAMILIES {
            assert_eq!(s.objects.iter().filter(|o| o.shape.kind() == family).count(), 1, "{family}");
        }
        assert_eq!(s.objects.iter().filter(|o| !o.is_transparent()).count(), 2);
        assert_eq!(s.rig("panoramic").unwrap().cameras.len(), 60);
        assert_eq!(s.rig("top_down").unwrap().cameras.len(), 1);
    }

    #[test]
    fn named_lightings_keep_the_power_and_the_rest_of_the_scene() {
        let plain = SceneSpec::load("default").unwrap();
        let base = plain.resolve().unwrap();
        let power = |lights: &[AreaLight]| lights.iter().fold(Vec3::ZERO, |p, l| p + Vec3::from(l.radiance) * l.area());
        let array = SceneSpec { lighting: Some(Lighting::LightArray), ..plain.clone() }.resolve().unwrap();
        assert_eq!(array.lights.len(), LIGHT_ARRAY_SIDE * LIGHT_ARRAY_SIDE);
        assert!((power(&array.lights) - power(&base.lights)).abs().max_element() < 1e-3 * power(&base.lights).max_element());
        assert!(array.lights.iter().all(|l| (l.centre().z - 0.8).abs() < 1e-6 && l.normal().z < -0.999));
        assert_eq!((array.environment.clone(), array.objects.clone()), (base.environment.clone(), base.objects.clone()));
        let studio = SceneSpec { lighting: Some(Lighting::Studio), ..plain.clone() }.resolve().unwrap();
        assert!(matches!(studio.environment, Environment::Studio { panels: 4, .. }));
        assert_eq!((studio.lights.clone(), studio.objects.clone()), (base.lights.clone(), base.objects.clone()));
        // A spec names it as `lighting = "studio"`.
        let text = format!("lighting = \"studio\"\n{}", PRESETS[0].1);
        assert_eq!(SceneSpec::from_toml(&text, Path::new("t.toml")).unwrap().lighting, Some(Lighting::Studio));
    }

    #[test]
    fn scene_json_round_trips() {
        let s = SceneSpec::load("tiny").unwrap().resolve().unwrap();
        let dir = std::env::temp_dir().join(format!("gg-scene-{}", std::process::id()));
        s.export(&dir).unwrap();
        assert_eq!(ResolvedScene::load(&dir.join("scene.json")).unwrap(), s);
        for o in &s.objects {
            let m = crate::mesh::TriMesh::read_obj(&dir.join("meshes").join(format!("{}.obj", o.name))).unwrap();
            assert_eq!(m.positions.len(), o.shape.mesh().positions.len());
        }
        std::fs::remove_dir_all(dir).ok();
    }

    #[test]
    fn invalid_specs_name_the_field_and_value() {
        let cup = "[[objects]]\nkind = \"cylindrical_cup\"\n";
        let e = err_of(&format!("{BASE}{cup}ior = 0.9\n"));
        assert!(e.contains("objects[0].ior") && e.contains("0.9"), "{e}");
        let e = err_of(&format!("{BASE}[desk]\nsize = [-1.0, 0.8]\n{cup}"));
        assert!(e.contains("desk.size[0]") && e.contains("-1"), "{e}");
        let e = err_of(&format!("{BASE}{cup}[rigs.panoramic]\nviews = 0\n"));
        assert!(e.contains("rigs.panoramic.views"), "{e}");
        let e = err_of(&format!("{BASE}{cup}colour = 3\n"));
        assert!(e.contains("colour"), "unknown field must be named: {e}");
        let e = err_of(&format!("{BASE}[[objects]]\nkind = \"teapot\"\n"));
        assert!(e.contains("objects[0].kind") && e.contains("teapot"), "{e}");
        let e = err_of(&format!("{BASE}[ranges.mug]\nheight = [0.2, 0.1]\n{cup}"));
        assert!(e.contains("ranges.mug.height"), "{e}");
        let e = err_of(&format!("{BASE}[[objects]]\nkind = \"mug\"\n[ranges.mug]\nheight = [0.5, 0.6]\n"));
        assert!(e.contains("mug.height") && e.contains("0.5"), "{e}");
    }

    #[test]
    fn overcrowded_desk_is_a_placement_error() {
        let text = format!("{BASE}[layout]\narea = [0.05, 0.05]\nattempts = 50\n[[objects]]\nkind = \"mug\"\ncount = 5\n");
        let e = err_of(&text);
        assert!(e.contains("cannot place object 1") && e.contains("mug"), "{e}");
    }
}
