//! The scene spec (TOML): what a scene may contain and the ranges its random choices are drawn
//! from. A spec plus its seed determines the resolved scene completely.
mod lighting;
mod ranges;
mod resolve;
mod sections;
mod validate;

pub use lighting::{LIGHT_ARRAY_SIDE, Lighting};
pub use ranges::{CylindricalCupRanges, FamilyRanges, GLASS_FAMILIES, MugRanges, PrismaticCupRanges, Range, WineGlassRanges};
pub use sections::{DeskSpec, LayoutSpec, LightSpec, LiquidSpec, ObjectSpec, PanoramicSpec, RigsSpec, TopDownSpec};

use crate::error::{Result, SceneError};
use crate::light::Environment;
use crate::scene::{RenderSettings, ResolvedScene};
use serde::{Deserialize, Serialize};
use std::path::Path;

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
    [("default", include_str!("../../presets/default.toml")), ("tiny", include_str!("../../presets/tiny.toml"))];

#[cfg(test)]
mod tests {
    use super::*;
    use crate::light::AreaLight;
    use glam::Vec3;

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
