//! Domain randomisation for synthetic datasets: the ranges whole scene specs are drawn from.
//!
//! A [`Randomization`] plus a seed gives one [`SceneSpec`] ([`Randomization::draw`]), which the
//! ordinary spec machinery resolves (layout, glassware parameters from [`FamilyRanges`], cameras).
//! Every choice comes from [`Stream`]s of that seed, so a scene is a pure function of
//! (randomisation, seed). Ranges are closed `[min, max]` intervals drawn uniformly; integer ranges
//! `[min, max]` include both ends. Units: metres, degrees where the field says `_deg`, kelvin for
//! colour temperatures, radiance in the renderer's linear RGB units.
use crate::error::{Result, SceneError};
use crate::light::{Environment, blackbody_rgb};
use crate::material::{IOR_WATER, Texture};
use crate::rng::Stream;
use crate::scene::{RenderSettings, ResolvedScene};
use crate::spec::{
    DeskSpec, FamilyRanges, GLASS_FAMILIES, LayoutSpec, LightSpec, LiquidSpec, ObjectSpec, PanoramicSpec, Range, RigsSpec,
    SceneSpec, TopDownSpec,
};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// A closed range of whole numbers `[min, max]`.
pub type IntRange = [u32; 2];

/// `[randomization.glass]`: the transparent objects.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GlassRandomization {
    /// Families drawn from, uniformly (default all four).
    pub families: Vec<String>,
    /// Number of glass objects per scene (default [1, 3]; min ≥ 1).
    pub count: IntRange,
    /// Index of refraction (default [1.45, 1.55]; ≥ 1).
    pub ior: Range,
    /// Probability that a glass is tinted (default 0.25).
    pub tint_probability: f32,
    /// Beer–Lambert absorption of tinted glass, per metre, drawn per RGB channel (default [0.5, 8]).
    pub absorption: Range,
}
impl Default for GlassRandomization {
    fn default() -> Self {
        GlassRandomization {
            families: GLASS_FAMILIES.iter().map(|s| s.to_string()).collect(),
            count: [1, 3],
            ior: [1.45, 1.55],
            tint_probability: 0.25,
            absorption: [0.5, 8.0],
        }
    }
}

/// `[randomization.liquid]`: a second dielectric standing in a glass up to a random level.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LiquidRandomization {
    /// Probability that a glass holds a liquid (default 0.3).
    pub probability: f32,
    /// Filled fraction of the cavity's height (default [0.2, 0.8]; within (0, 0.95]).
    pub fill: Range,
    /// Index of refraction (default water, [1.333, 1.333]; ≥ 1).
    pub ior: Range,
    /// Beer–Lambert absorption, per metre, drawn per RGB channel (default [0, 0]: clear).
    pub absorption: Range,
}
impl Default for LiquidRandomization {
    fn default() -> Self {
        LiquidRandomization { probability: 0.3, fill: [0.2, 0.8], ior: [IOR_WATER, IOR_WATER], absorption: [0.0, 0.0] }
    }
}

/// `[randomization.distractors]`: opaque objects among the glass.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DistractorRandomization {
    /// Kinds drawn from, uniformly: `box`, `can` (default both).
    pub kinds: Vec<String>,
    /// Number per scene (default [0, 2]).
    pub count: IntRange,
}
impl Default for DistractorRandomization {
    fn default() -> Self {
        DistractorRandomization { kinds: vec!["box".into(), "can".into()], count: [0, 2] }
    }
}

/// `[randomization.desk]`: the desk's texture and colours.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DeskRandomization {
    /// Texture kinds drawn from, uniformly: `wood`, `checker`, `constant` (default all three).
    pub textures: Vec<String>,
    /// Albedo of each colour channel (default [0.08, 0.75]).
    pub albedo: Range,
    /// Checker square side, m (default [0.008, 0.04]).
    pub checker_size: Range,
    /// Wood ring spacing, m (default [0.007, 0.016]).
    pub ring_spacing: Range,
    /// Desk extent along x and y, m (default [1.2, 0.8]).
    pub size: [f32; 2],
    /// Desk thickness, m (default 0.03).
    pub thickness: f32,
}
impl Default for DeskRandomization {
    fn default() -> Self {
        DeskRandomization {
            textures: vec!["wood".into(), "checker".into(), "constant".into()],
            albedo: [0.08, 0.75],
            checker_size: [0.008, 0.04],
            ring_spacing: [0.007, 0.016],
            size: [1.2, 0.8],
            thickness: 0.03,
        }
    }
}

/// `[randomization.lights]`: rectangular area lights facing down.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LightRandomization {
    /// Number of lights (default [1, 2]).
    pub count: IntRange,
    /// Height of the light's centre above the desk, m (default [0.6, 1.2]).
    pub height: Range,
    /// Horizontal distance of the centre from the desk centre, m (default [0, 0.4]).
    pub offset: Range,
    /// Side lengths, m, drawn per side (default [0.15, 0.5]).
    pub size: Range,
    /// Radiance luminance (default [4, 14]).
    pub intensity: Range,
    /// Colour temperature, K (default [2700, 6500]; colour by [`blackbody_rgb`]).
    pub temperature_k: Range,
}
impl Default for LightRandomization {
    fn default() -> Self {
        LightRandomization {
            count: [1, 2],
            height: [0.6, 1.2],
            offset: [0.0, 0.4],
            size: [0.15, 0.5],
            intensity: [4.0, 14.0],
            temperature_k: [2700.0, 6500.0],
        }
    }
}

/// `[randomization.environment]`: the light from far away.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EnvironmentRandomization {
    /// Kinds drawn from, uniformly: `sky` (procedural room), `uniform`, `map` (an EXR of `maps`)
    /// (default `sky`, `uniform`).
    pub kinds: Vec<String>,
    /// Radiance scale (default [0.4, 1.2]).
    pub brightness: Range,
    /// Equirectangular EXR maps for `map`, drawn uniformly, rotated by a random yaw (default none;
    /// relative paths resolve against the current folder).
    pub maps: Vec<PathBuf>,
}
impl Default for EnvironmentRandomization {
    fn default() -> Self {
        EnvironmentRandomization { kinds: vec!["sky".into(), "uniform".into()], brightness: [0.4, 1.2], maps: Vec::new() }
    }
}

/// `[randomization.camera]`: the orbit rig every scene is rendered from (rig `panoramic`).
/// Image size and field of view are fixed per dataset (one intrinsic matrix for all scenes, as
/// depth-completion loaders expect).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CameraRandomization {
    /// Views per scene (default [4, 8]).
    pub views: IntRange,
    /// Image width, px (default 320).
    pub width: u32,
    /// Image height, px (default 240).
    pub height: u32,
    /// Vertical field of view, degrees (default 45).
    pub fov_y_deg: f32,
    /// Orbit radius, m (default [0.6, 0.75]: inside the structured-light sensor's 0.5–1 m range).
    pub radius: Range,
    /// Elevation band above the desk, degrees (default [25, 65]).
    pub elevation_deg: Range,
    /// Per-view jitter of azimuth and elevation, ± degrees (default 4).
    pub jitter_deg: f32,
    /// Per-view shift of the look-at point, ± m per axis (default 0.02).
    pub target_jitter_m: f32,
    /// Height of the look-at point above the desk, m (default 0.04).
    pub target_height: f32,
}
impl Default for CameraRandomization {
    fn default() -> Self {
        CameraRandomization {
            views: [4, 8],
            width: 320,
            height: 240,
            fov_y_deg: 45.0,
            radius: [0.6, 0.75],
            elevation_deg: [25.0, 65.0],
            jitter_deg: 4.0,
            target_jitter_m: 0.02,
            target_height: 0.04,
        }
    }
}

/// `[randomization]`: every range a dataset's scenes are drawn from, each with a default.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Randomization {
    /// Glass objects: families, count, IOR, tint.
    pub glass: GlassRandomization,
    /// Liquid fill.
    pub liquid: LiquidRandomization,
    /// Glassware parameter ranges (wall thickness among them), as in scene specs.
    pub ranges: FamilyRanges,
    /// Opaque distractors.
    pub distractors: DistractorRandomization,
    /// Desk texture and colours.
    pub desk: DeskRandomization,
    /// Placement area and clearance, as in scene specs.
    pub layout: LayoutSpec,
    /// Area lights.
    pub lights: LightRandomization,
    /// Environment.
    pub environment: EnvironmentRandomization,
    /// Camera orbit.
    pub camera: CameraRandomization,
    /// Path-tracing settings (default 64 spp, depth 24).
    pub render: RenderSettings,
}

/// A scene drawn from a [`Randomization`]: its spec, the resolved scene, and how many objects
/// were dropped because the layout could not place them.
#[derive(Debug, Clone, PartialEq)]
pub struct DrawnScene {
    /// The drawn spec (before any drop).
    pub spec: SceneSpec,
    /// The resolved scene.
    pub resolved: ResolvedScene,
    /// Objects dropped (last first) because they did not fit on the desk.
    pub dropped: usize,
}

fn check_range(field: &str, r: Range, min: f32, max: f32) -> Result<()> {
    let text = format!("[{}, {}]", r[0], r[1]);
    if !(r[0].is_finite() && r[1].is_finite()) {
        return Err(SceneError::invalid(field, text, "must be finite"));
    }
    if r[0] > r[1] {
        return Err(SceneError::invalid(field, text, "min must not exceed max"));
    }
    if r[0] < min || r[1] > max {
        return Err(SceneError::invalid(field, text, format!("must lie within [{min}, {max}]")));
    }
    Ok(())
}

fn check_int(field: &str, r: IntRange, min: u32, max: u32) -> Result<()> {
    let text = format!("[{}, {}]", r[0], r[1]);
    if r[0] > r[1] {
        return Err(SceneError::invalid(field, text, "min must not exceed max"));
    }
    if r[0] < min || r[1] > max {
        return Err(SceneError::invalid(field, text, format!("must lie within [{min}, {max}]")));
    }
    Ok(())
}

fn check_value(field: &str, v: f32, min: f32, max: f32) -> Result<()> {
    if v.is_finite() && (min..=max).contains(&v) {
        Ok(())
    } else {
        Err(SceneError::invalid(field, v, format!("must lie within [{min}, {max}]")))
    }
}

fn check_choices(field: &str, list: &[String], allowed: &[&str]) -> Result<()> {
    if list.is_empty() {
        return Err(SceneError::invalid(field, "[]", format!("must name at least one of {allowed:?}")));
    }
    for (i, k) in list.iter().enumerate() {
        if !allowed.contains(&k.as_str()) {
            return Err(SceneError::invalid(format!("{field}[{i}]"), k, format!("expected one of {allowed:?}")));
        }
    }
    Ok(())
}

/// Uniform in a closed range.
fn draw(r: &mut Stream, range: Range) -> f32 {
    r.range(range[0] as f64, range[1] as f64) as f32
}
/// Uniform whole number in a closed range.
fn draw_int(r: &mut Stream, range: IntRange) -> u32 {
    range[0] + r.below((range[1] - range[0] + 1) as usize) as u32
}
/// Uniform pick from a non-empty list.
fn pick<'a, T>(r: &mut Stream, list: &'a [T]) -> &'a T {
    &list[r.below(list.len())]
}

impl Randomization {
    /// Checks every range (finite, min ≤ max, within its physical bounds: IOR ≥ 1, probabilities
    /// in [0, 1] …) and every list; the error names the field (`randomization.<section>.<key>`)
    /// and the value.
    pub fn validate(&self) -> Result<()> {
        let g = &self.glass;
        check_choices("randomization.glass.families", &g.families, &GLASS_FAMILIES)?;
        check_int("randomization.glass.count", g.count, 1, 32)?;
        check_range("randomization.glass.ior", g.ior, 1.0, 3.0)?;
        check_value("randomization.glass.tint_probability", g.tint_probability, 0.0, 1.0)?;
        check_range("randomization.glass.absorption", g.absorption, 0.0, 1.0e4)?;
        let l = &self.liquid;
        check_value("randomization.liquid.probability", l.probability, 0.0, 1.0)?;
        check_range("randomization.liquid.fill", l.fill, 1e-3, 0.95)?;
        check_range("randomization.liquid.ior", l.ior, 1.0, 3.0)?;
        check_range("randomization.liquid.absorption", l.absorption, 0.0, 1.0e4)?;
        self.ranges.validate()?;
        let d = &self.distractors;
        check_choices("randomization.distractors.kinds", &d.kinds, &["box", "can"])?;
        check_int("randomization.distractors.count", d.count, 0, 32)?;
        let k = &self.desk;
        check_choices("randomization.desk.textures", &k.textures, &["wood", "checker", "constant"])?;
        check_range("randomization.desk.albedo", k.albedo, 0.0, 1.0)?;
        check_range("randomization.desk.checker_size", k.checker_size, 1e-3, 1.0)?;
        check_range("randomization.desk.ring_spacing", k.ring_spacing, 1e-3, 0.2)?;
        let li = &self.lights;
        check_int("randomization.lights.count", li.count, 0, 16)?;
        check_range("randomization.lights.height", li.height, 0.05, 20.0)?;
        check_range("randomization.lights.offset", li.offset, 0.0, 10.0)?;
        check_range("randomization.lights.size", li.size, 1e-3, 10.0)?;
        check_range("randomization.lights.intensity", li.intensity, 0.0, 1e6)?;
        check_range("randomization.lights.temperature_k", li.temperature_k, 1000.0, 40_000.0)?;
        let e = &self.environment;
        check_choices("randomization.environment.kinds", &e.kinds, &["sky", "uniform", "map"])?;
        check_range("randomization.environment.brightness", e.brightness, 0.0, 1e6)?;
        if e.kinds.iter().any(|k| k == "map") && e.maps.is_empty() {
            return Err(SceneError::invalid("randomization.environment.maps", "[]", "kind `map` needs at least one EXR file"));
        }
        for (i, m) in e.maps.iter().enumerate() {
            if !m.is_file() {
                return Err(SceneError::invalid(format!("randomization.environment.maps[{i}]"), m.display(), "file not found"));
            }
        }
        let c = &self.camera;
        check_int("randomization.camera.views", c.views, 1, 1000)?;
        check_value("randomization.camera.width", c.width as f32, 8.0, 8192.0)?;
        check_value("randomization.camera.height", c.height as f32, 8.0, 8192.0)?;
        check_value("randomization.camera.fov_y_deg", c.fov_y_deg, 1.0, 170.0)?;
        check_range("randomization.camera.radius", c.radius, 0.05, 20.0)?;
        check_range("randomization.camera.elevation_deg", c.elevation_deg, 1.0, 89.9)?;
        check_value("randomization.camera.jitter_deg", c.jitter_deg, 0.0, 30.0)?;
        check_value("randomization.camera.target_jitter_m", c.target_jitter_m, 0.0, 0.5)?;
        check_value("randomization.camera.target_height", c.target_height, 0.0, 1.0)?;
        // The drawn specs' own checks (desk, layout, render settings) with the extreme counts.
        self.draw("validate", 0)?.validate()
    }

    /// Draws the spec of the scene with `seed` (its layout, glassware parameters and orbit are
    /// drawn from the same seed when it is resolved). Pure: the same (randomisation, seed) gives
    /// the same spec.
    pub fn draw(&self, name: &str, seed: u64) -> Result<SceneSpec> {
        let mut r = Stream::new(seed, "randomize");
        let objects = self.draw_objects(&mut r);
        let k = &self.desk;
        let texture = self.draw_desk_texture(&mut r);
        let lights = self.draw_lights(&mut r);
        let environment = self.draw_environment(&mut r);
        let c = &self.camera;
        let panoramic = PanoramicSpec {
            views: draw_int(&mut r, c.views),
            width: c.width,
            height: c.height,
            fov_y_deg: c.fov_y_deg,
            radius: draw(&mut r, c.radius),
            elevation_deg: c.elevation_deg,
            target: [0.0, 0.0, c.target_height],
            jitter_deg: c.jitter_deg,
            target_jitter_m: c.target_jitter_m,
        };
        let spec = SceneSpec {
            name: name.to_string(),
            seed,
            desk: DeskSpec { size: k.size, thickness: k.thickness, texture },
            layout: self.layout.clone(),
            objects,
            ranges: self.ranges.clone(),
            lights,
            environment,
            lighting: None,
            rigs: RigsSpec { panoramic: Some(panoramic), top_down: None::<TopDownSpec> },
            render: self.render.clone(),
        };
        Ok(spec)
    }

    /// Draws the glassware (family, glass, tint, liquid) and then the distractors.
    fn draw_objects(&self, r: &mut Stream) -> Vec<ObjectSpec> {
        let mut objects = Vec::new();
        let g = &self.glass;
        let l = &self.liquid;
        for _ in 0..draw_int(r, g.count) {
            let kind = pick(r, &g.families).clone();
            let ior = draw(r, g.ior);
            let tinted = (r.next_f64() as f32) < g.tint_probability;
            let absorption = [draw(r, g.absorption), draw(r, g.absorption), draw(r, g.absorption)];
            let filled = (r.next_f64() as f32) < l.probability;
            let liquid = LiquidSpec {
                fill: draw(r, l.fill),
                ior: draw(r, l.ior),
                absorption: [draw(r, l.absorption), draw(r, l.absorption), draw(r, l.absorption)],
            };
            objects.push(ObjectSpec {
                kind,
                count: 1,
                ior: Some(ior),
                absorption: tinted.then_some(absorption),
                position: None,
                yaw_deg: None,
                liquid: filled.then_some(liquid),
            });
        }
        for _ in 0..draw_int(r, self.distractors.count) {
            let kind = pick(r, &self.distractors.kinds).clone();
            objects.push(ObjectSpec { kind, count: 1, ior: None, absorption: None, position: None, yaw_deg: None, liquid: None });
        }
        objects
    }

    /// Draws the desk's texture: its kind, then its colours and parameters.
    fn draw_desk_texture(&self, r: &mut Stream) -> Texture {
        let k = &self.desk;
        let colour = |r: &mut Stream| [draw(r, k.albedo), draw(r, k.albedo), draw(r, k.albedo)];
        match pick(r, &k.textures).as_str() {
            "wood" => {
                let (a, b) = (colour(r), colour(r));
                let (light, dark) = if a.iter().sum::<f32>() >= b.iter().sum::<f32>() { (a, b) } else { (b, a) };
                Texture::Wood { light, dark, ring_spacing: draw(r, k.ring_spacing), seed: r.below(1 << 30) as u64 }
            }
            "checker" => Texture::Checker { a: colour(r), b: colour(r), size: draw(r, k.checker_size) },
            _ => Texture::Constant { color: colour(r) },
        }
    }

    /// Draws the area lights above the desk: position, size, intensity and colour temperature.
    fn draw_lights(&self, r: &mut Stream) -> Vec<LightSpec> {
        let li = &self.lights;
        (0..draw_int(r, li.count))
            .map(|_| {
                let (offset, angle) = (draw(r, li.offset), r.range(0.0, std::f64::consts::TAU) as f32);
                let height = draw(r, li.height);
                let size = [draw(r, li.size), draw(r, li.size)];
                let intensity = draw(r, li.intensity);
                let colour = blackbody_rgb(draw(r, li.temperature_k));
                LightSpec {
                    centre: [offset * angle.cos(), offset * angle.sin(), height],
                    size,
                    radiance: colour.map(|c| c * intensity),
                }
            })
            .collect()
    }

    /// Draws the environment: its brightness, then its kind (and a map's file and rotation).
    fn draw_environment(&self, r: &mut Stream) -> Environment {
        let e = &self.environment;
        let b = draw(r, e.brightness);
        match pick(r, &e.kinds).as_str() {
            "uniform" => Environment::Uniform { radiance: [0.8 * b; 3] },
            "map" => Environment::Map {
                path: pick(r, &e.maps).clone(),
                scale: b,
                rotation: r.range(0.0, std::f64::consts::TAU) as f32,
            },
            _ => Environment::Sky {
                zenith: [0.9 * b, 0.95 * b, 1.0 * b],
                horizon: [0.7 * b, 0.7 * b, 0.68 * b],
                ground: [0.25 * b, 0.22 * b, 0.2 * b],
            },
        }
    }

    /// Draws and resolves the scene with `seed`. When none of the layouts [`SceneSpec::resolve`]
    /// draws can place every object, the last objects (distractors first, as they come last) are
    /// dropped one by one until one can, deterministically; a scene keeps at least one object.
    pub fn draw_scene(&self, name: &str, seed: u64) -> Result<DrawnScene> {
        let spec = self.draw(name, seed)?;
        spec.validate()?;
        let mut trial = spec.clone();
        let mut dropped = 0;
        loop {
            match trial.resolve() {
                Ok(resolved) => return Ok(DrawnScene { spec, resolved, dropped }),
                Err(SceneError::Placement { .. }) if trial.objects.len() > 1 => {
                    trial.objects.pop();
                    dropped += 1;
                }
                Err(e) => return Err(e),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_validate_and_draws_are_pure_functions_of_the_seed() {
        let r = Randomization::default();
        r.validate().unwrap();
        let a = r.draw_scene("t", 5).unwrap();
        assert_eq!(a, r.draw_scene("t", 5).unwrap());
        assert_ne!(a.resolved.objects, r.draw_scene("t", 6).unwrap().resolved.objects);
        let glass = a.resolved.objects.iter().filter(|o| o.is_transparent()).count();
        assert!((1..=3).contains(&glass));
    }

    #[test]
    fn draws_stay_within_their_ranges_and_liquids_sit_in_the_glass() {
        let mut r = Randomization::default();
        r.liquid.probability = 1.0;
        r.glass.tint_probability = 0.5;
        let mut liquids = 0;
        for seed in 0..20 {
            let s = r.draw_scene("t", seed).unwrap().resolved;
            let views = s.rig("panoramic").unwrap().cameras.len() as u32;
            assert!((4..=8).contains(&views));
            for o in &s.objects {
                if let crate::Material::Dielectric { ior, .. } = &o.material {
                    assert!((1.45..=1.55).contains(ior), "{ior}");
                    let l = o.liquid.as_ref().expect("probability 1: every glass holds a liquid");
                    assert!((0.2..=0.8).contains(&l.fill_fraction) && l.ior == IOR_WATER);
                    let crate::Shape::Glass { glass } = o.shape else { panic!("a dielectric is glass") };
                    let [lo, hi] = glass.cavity();
                    assert!(l.level > lo && l.level < hi);
                    liquids += 1;
                }
            }
            for l in &s.lights {
                let c = l.centre();
                assert!((0.6..=1.2).contains(&c.z) && c.truncate().length() <= 0.4 + 1e-5);
            }
        }
        assert!(liquids >= 20);
    }

    #[test]
    fn impossible_ranges_are_rejected_naming_the_field() {
        let err = |f: &dyn Fn(&mut Randomization)| {
            let mut r = Randomization::default();
            f(&mut r);
            r.validate().unwrap_err().to_string()
        };
        let e = err(&|r| r.glass.ior = [1.6, 1.5]);
        assert!(e.contains("randomization.glass.ior") && e.contains("min must not exceed max"), "{e}");
        let e = err(&|r| r.glass.ior = [0.9, 1.5]);
        assert!(e.contains("randomization.glass.ior") && e.contains("0.9"), "{e}");
        let e = err(&|r| r.liquid.ior = [0.5, 0.8]);
        assert!(e.contains("randomization.liquid.ior"), "{e}");
        let e = err(&|r| r.camera.views = [9, 2]);
        assert!(e.contains("randomization.camera.views"), "{e}");
        let e = err(&|r| r.ranges.mug.wall = [0.005, 0.003]);
        assert!(e.contains("ranges.mug.wall"), "{e}");
        let e = err(&|r| r.glass.families = vec!["teapot".into()]);
        assert!(e.contains("randomization.glass.families[0]") && e.contains("teapot"), "{e}");
        let e = err(&|r| r.liquid.fill = [0.5, 1.2]);
        assert!(e.contains("randomization.liquid.fill"), "{e}");
    }
}
