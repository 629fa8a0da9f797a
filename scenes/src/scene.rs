//! The resolved scene: every object with its parameters, pose and material, the desk, lights,
//! environment and camera rigs. Written as `scene.json`; meshes are rebuilt from the parameters
//! (and also exported as OBJ files for other tools).
use crate::camera::{Rig, check_file_stem};
use crate::error::{Result, SceneError};
use crate::glassware::Glassware;
use crate::lathe::{Azimuth, revolve};
use crate::light::{AreaLight, Environment};
use crate::limits::{MAX_DEPTH, MAX_SPP, check_range};
use crate::material::{Material, Texture};
use crate::mesh::{TriMesh, write_atomic};
use crate::pose::Pose;
use glam::{Vec2, Vec3};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Version of the `scene.json` layout; bumped on any incompatible change.
pub const SCENE_FORMAT_VERSION: u32 = 1;

/// The geometry of one object, in its object frame (origin at the centre of the base, z up).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "shape", rename_all = "snake_case")]
pub enum Shape {
    /// A piece of glassware.
    Glass {
        /// Family and parameters.
        glass: Glassware,
    },
    /// An opaque box standing on its base.
    Box {
        /// Half extents along x, y, z, m.
        half_extents: Vec3,
    },
    /// An opaque closed cylinder (a can).
    Can {
        /// Radius, m.
        radius: f32,
        /// Height, m.
        height: f32,
    },
}

impl Shape {
    /// Kind name: the glass family, or `box` / `can`.
    pub fn kind(&self) -> &'static str {
        match self {
            Shape::Glass { glass } => glass.family(),
            Shape::Box { .. } => "box",
            Shape::Can { .. } => "can",
        }
    }
    /// Closed outward mesh in the object frame.
    pub fn mesh(&self) -> TriMesh {
        match *self {
            Shape::Glass { glass } => glass.mesh(),
            Shape::Box { half_extents } => box_mesh(Vec3::new(0.0, 0.0, half_extents.z), half_extents),
            Shape::Can { radius, height } => revolve(
                &[Vec2::new(0.0, 0.0), Vec2::new(radius, 0.0), Vec2::new(radius, height), Vec2::new(0.0, height)],
                Azimuth::Smooth(64),
            ),
        }
    }
    /// Height above the base, m.
    pub fn height(&self) -> f32 {
        match *self {
            Shape::Glass { glass } => glass.height(),
            Shape::Box { half_extents } => 2.0 * half_extents.z,
            Shape::Can { height, .. } => height,
        }
    }
    /// Radius of a vertical cylinder about the object's z axis that contains it, m.
    pub fn bounding_radius(&self) -> f32 {
        match *self {
            Shape::Glass { glass } => glass.bounding_radius(),
            Shape::Box { half_extents } => half_extents.truncate().length(),
            Shape::Can { radius, .. } => radius,
        }
    }
    /// Analytic volume of the shape, m³ (see [`Glassware::analytic_volume`]).
    pub fn analytic_volume(&self) -> f64 {
        match *self {
            Shape::Glass { glass } => glass.analytic_volume(),
            Shape::Box { half_extents } => 8.0 * (half_extents.x * half_extents.y * half_extents.z) as f64,
            Shape::Can { radius, height } => std::f64::consts::PI * (radius as f64).powi(2) * height as f64,
        }
    }
}

/// An axis-aligned box mesh with flat normals, centred at `centre`.
pub fn box_mesh(centre: Vec3, half: Vec3) -> TriMesh {
    let mut m = TriMesh::default();
    for i in 0..8 {
        let s = Vec3::new(
            if i & 1 == 0 { -1.0 } else { 1.0 },
            if i & 2 == 0 { -1.0 } else { 1.0 },
            if i & 4 == 0 { -1.0 } else { 1.0 },
        );
        m.push_vertex(centre + s * half);
    }
    for q in [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]] {
        m.push_flat_triangle([q[0], q[1], q[2]]);
        m.push_flat_triangle([q[0], q[2], q[3]]);
    }
    m
}

/// Nesting priority of glassware; a liquid inside it has [`LIQUID_PRIORITY`].
pub const GLASS_PRIORITY: u32 = 1;
/// Nesting priority of a liquid: above the glass, so the renderer's nested-dielectric code
/// (`renderer::media`) makes the liquid's boundary inside the glass the glass–liquid interface.
pub const LIQUID_PRIORITY: u32 = 2;

/// A liquid (a second dielectric) standing in a piece of glassware up to a fill level.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Liquid {
    /// Filled fraction of the cavity's height (0 … 1, see [`Glassware::cavity`]).
    pub fill_fraction: f32,
    /// Height of the free surface above the object's base (object frame z, m).
    pub level: f32,
    /// Index of refraction (water 1.333).
    pub ior: f32,
    /// Beer–Lambert absorption coefficient, per metre, per RGB channel (0 = clear).
    pub absorption: [f32; 3],
}

impl Liquid {
    /// The liquid's material: a dielectric of priority [`LIQUID_PRIORITY`].
    pub fn material(&self) -> Material {
        Material::Dielectric { ior: self.ior, absorption: self.absorption, priority: LIQUID_PRIORITY }
    }
}

/// One object on the desk.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SceneObject {
    /// Instance id written in the masks (≥ 1; 0 is the background, desk included).
    pub id: u16,
    /// Unique name, e.g. `mug_0`; the stem of its mesh file.
    pub name: String,
    /// Geometry in the object frame.
    pub shape: Shape,
    /// Material of the whole object.
    pub material: Material,
    /// Object→world pose (the base centre sits on the desk, z = 0).
    pub world_from_object: Pose,
    /// Liquid inside a glass object (absent = empty).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub liquid: Option<Liquid>,
}

impl SceneObject {
    /// The object's mesh in the world frame.
    pub fn world_mesh(&self) -> TriMesh {
        self.shape.mesh().transformed(&self.world_from_object)
    }
    /// The liquid's closed mesh in the object frame (m), when the object is glass holding one.
    pub fn liquid_mesh(&self) -> Option<TriMesh> {
        match (&self.shape, &self.liquid) {
            (Shape::Glass { glass }, Some(l)) => Some(glass.liquid_mesh(l.level)),
            _ => None,
        }
    }
    /// True for glass objects.
    pub fn is_transparent(&self) -> bool {
        self.material.is_transparent()
    }
    /// Checks the shape's parameters, the material, the pose and the liquid (on glass only,
    /// its level inside the cavity); `field` names the object in errors.
    pub fn validate(&self, field: &str) -> Result<()> {
        match self.shape {
            Shape::Glass { glass } => glass.validate(&format!("{field}.shape"))?,
            Shape::Box { half_extents } => {
                for (k, v) in half_extents.to_array().iter().enumerate() {
                    check_range(&format!("{field}.shape.half_extents[{k}]"), *v, 1e-3, 1.0)?;
                }
            }
            Shape::Can { radius, height } => {
                check_range(&format!("{field}.shape.radius"), radius, 1e-3, 1.0)?;
                check_range(&format!("{field}.shape.height"), height, 1e-3, 2.0)?;
            }
        }
        self.material.validate(&format!("{field}.material"))?;
        self.world_from_object.validate(&format!("{field}.world_from_object"))?;
        if let Some(l) = &self.liquid {
            let Shape::Glass { glass } = self.shape else {
                return Err(SceneError::invalid(format!("{field}.liquid"), self.shape.kind(), "only glass can hold a liquid"));
            };
            check_range(&format!("{field}.liquid.fill_fraction"), l.fill_fraction, 1e-3, 0.95)?;
            let [lo, hi] = glass.cavity();
            check_range(&format!("{field}.liquid.level"), l.level, lo, hi)?;
            check_range(&format!("{field}.liquid.ior"), l.ior, 1.0, 3.0)?;
            for (k, v) in l.absorption.iter().enumerate() {
                check_range(&format!("{field}.liquid.absorption[{k}]"), *v, 0.0, 1e4)?;
            }
        }
        Ok(())
    }
}

/// How far, m, an object's lowest point may lie below the desk top (z = 0) in a `scene.json`.
pub const BELOW_DESK_TOLERANCE: f32 = 1e-4;
/// How far, m, two objects' bounding cylinders may intersect in a `scene.json` (rounding only).
pub const OVERLAP_TOLERANCE: f32 = 1e-4;

/// The desk: a slab whose top face is the world plane z = 0, centred on the origin.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Desk {
    /// Extent along world x and y, m.
    pub size: [f32; 2],
    /// Thickness, m (the slab spans z ∈ [−thickness, 0]).
    pub thickness: f32,
    /// Albedo texture of the (Lambertian) desk.
    pub texture: Texture,
}

impl Desk {
    /// The desk's mesh in the world frame.
    pub fn mesh(&self) -> TriMesh {
        let half = Vec3::new(0.5 * self.size[0], 0.5 * self.size[1], 0.5 * self.thickness);
        box_mesh(Vec3::new(0.0, 0.0, -0.5 * self.thickness), half)
    }
    /// The desk's material.
    pub fn material(&self) -> Material {
        Material::Diffuse { texture: self.texture.clone() }
    }
}

/// Path-tracing settings carried with the scene (the `render` command can override them).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RenderSettings {
    /// Samples per pixel.
    pub spp: u32,
    /// Maximum path length in scattering events (default 256: light guided through glass walls,
    /// stems and bases by total internal reflection takes dozens of bounces; a cap of 24 left the
    /// default scene's glass 1–7 % too dark, README § Renderer).
    pub max_depth: u32,
    /// Also write linear-light RGB EXR beside each PNG.
    pub write_linear_exr: bool,
}

impl RenderSettings {
    /// Checks `spp` (1 … [`MAX_SPP`]) and `max_depth` (1 … [`MAX_DEPTH`]); errors name
    /// `render.spp` / `render.max_depth`.
    pub fn validate(&self) -> Result<()> {
        if !(1..=MAX_SPP).contains(&self.spp) {
            return Err(SceneError::invalid("render.spp", self.spp, format!("must be within [1, {MAX_SPP}]")));
        }
        if !(1..=MAX_DEPTH).contains(&self.max_depth) {
            return Err(SceneError::invalid("render.max_depth", self.max_depth, format!("must be within [1, {MAX_DEPTH}]")));
        }
        Ok(())
    }
}

impl Default for RenderSettings {
    fn default() -> Self {
        RenderSettings { spp: 64, max_depth: 256, write_linear_exr: false }
    }
}

/// A fully resolved scene: what `scene.json` holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ResolvedScene {
    /// Layout version, [`SCENE_FORMAT_VERSION`].
    pub format_version: u32,
    /// Name of the spec it came from.
    pub name: String,
    /// The seed that determined every random choice.
    pub seed: u64,
    /// The desk.
    pub desk: Desk,
    /// Objects on the desk, glass and opaque.
    pub objects: Vec<SceneObject>,
    /// Area lights.
    pub lights: Vec<AreaLight>,
    /// Environment light.
    pub environment: Environment,
    /// Camera rigs, each rendered into its own folder with its own `transforms.json`.
    pub rigs: Vec<Rig>,
    /// Default path-tracing settings.
    pub render: RenderSettings,
}

impl ResolvedScene {
    /// Reads a `scene.json` and checks it as strictly as a spec ([`ResolvedScene::validate`]);
    /// rotation quaternions are normalised.
    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| SceneError::io(path, e))?;
        let parse = |message: String| SceneError::Parse { path: path.into(), message };
        // The version first: a scene of another layout fails on it, not on a field it renamed.
        #[derive(serde::Deserialize)]
        struct Version {
            format_version: Option<serde_json::Number>,
        }
        let version: Version = serde_json::from_str(&text).map_err(|e| parse(e.to_string()))?;
        match version.format_version {
            Some(v) if v.as_u64() == Some(SCENE_FORMAT_VERSION as u64) => {}
            found => {
                let found = found.map_or("no format_version".to_string(), |v| format!("format_version {v}"));
                return Err(parse(format!(
                    "{found}, but this glassgrasp reads scene.json format_version {SCENE_FORMAT_VERSION}; write the scene again with `glassgrasp scene` (or the render/sensor command that wrote it)"
                )));
            }
        }
        // Parsed again from the text, so that a mistyped field's error names its line.
        let mut scene: ResolvedScene = serde_json::from_str(&text).map_err(|e| parse(e.to_string()))?;
        scene.validate().map_err(|e| parse(e.to_string()))?;
        for o in &mut scene.objects {
            o.world_from_object = o.world_from_object.normalized();
        }
        for c in scene.rigs.iter_mut().flat_map(|r| r.cameras.iter_mut()) {
            c.world_from_camera = c.world_from_camera.normalized();
        }
        Ok(scene)
    }

    /// Checks every value a command relies on, as strictly as [`SceneSpec::validate`]: finite
    /// numbers within their ranges, glassware parameters (a wall thinner than the radius …),
    /// positive sizes, quaternions that can be normalised, unique object ids and names (≥ 1),
    /// every object on the desk (its base centre within the desk, its lowest point not below
    /// z = 0) and no two objects' bounding cylinders overlapping (the layout's test), valid
    /// materials, liquids, lights, environment, cameras (unique names per rig) and render
    /// settings. Errors name the field, e.g. `objects[1] (mug_0).shape.wall`.
    pub fn validate(&self) -> Result<()> {
        if self.format_version != SCENE_FORMAT_VERSION {
            return Err(SceneError::invalid(
                "format_version",
                self.format_version,
                format!("this glassgrasp reads format_version {SCENE_FORMAT_VERSION}"),
            ));
        }
        let d = &self.desk;
        for (i, s) in d.size.iter().enumerate() {
            check_range(&format!("desk.size[{i}]"), *s, 0.2, 10.0)?;
        }
        check_range("desk.thickness", d.thickness, 0.001, 0.5)?;
        d.texture.validate("desk.texture")?;
        if self.objects.is_empty() {
            return Err(SceneError::invalid("objects", "[]", "a scene needs at least one object"));
        }
        for i in 0..self.objects.len() {
            self.validate_object(i)?;
        }
        for (i, l) in self.lights.iter().enumerate() {
            l.validate(&format!("lights[{i}]"))?;
        }
        self.environment.validate()?;
        self.validate_rigs()?;
        self.render.validate()
    }

    /// Checks `objects[i]`: its name and id (unique among the objects before it), its shape and
    /// material, that it stands on the desk and that it overlaps none of the objects before it.
    fn validate_object(&self, i: usize) -> Result<()> {
        let d = &self.desk;
        let o = &self.objects[i];
        let field = format!("objects[{i}] ({})", o.name);
        check_file_stem(&format!("objects[{i}].name"), &o.name)?;
        if o.id == 0 {
            return Err(SceneError::invalid(format!("{field}.id"), 0, "must be ≥ 1 (0 is the background)"));
        }
        if let Some(p) = self.objects[..i].iter().find(|p| p.id == o.id || p.name == o.name) {
            let (what, value) = if p.id == o.id { ("id", o.id.to_string()) } else { ("name", o.name.clone()) };
            return Err(SceneError::invalid(format!("{field}.{what}"), value, format!("is also the {what} of `{}`", p.name)));
        }
        o.validate(&field)?;
        let pose = &o.world_from_object;
        let t = pose.translation;
        for (k, v) in [t.x, t.y].iter().enumerate() {
            let half = 0.5 * d.size[k];
            check_range(&format!("{field}.world_from_object.translation[{k}]"), *v, -half, half)?;
        }
        let lowest = o.world_mesh().bounds().map_or(0.0, |(lo, _)| lo.z);
        if lowest < -BELOW_DESK_TOLERANCE {
            return Err(SceneError::invalid(
                format!("{field}.world_from_object"),
                format!("lowest point at z = {lowest} m"),
                format!("the object must stand on the desk (lowest point z ≥ −{BELOW_DESK_TOLERANCE} m)"),
            ));
        }
        let r = o.shape.bounding_radius();
        for p in &self.objects[..i] {
            let gap = (t - p.world_from_object.translation).truncate().length() - r - p.shape.bounding_radius();
            if gap < -OVERLAP_TOLERANCE {
                return Err(SceneError::invalid(
                    format!("{field}.world_from_object.translation"),
                    format!("{:?}", t.to_array()),
                    format!(
                        "overlaps `{}`: their bounding cylinders (radii {r} and {} m) intersect by {} m",
                        p.name,
                        p.shape.bounding_radius(),
                        -gap
                    ),
                ));
            }
        }
        Ok(())
    }

    /// Checks the rigs: unique names, at least one camera each, valid cameras with unique names.
    fn validate_rigs(&self) -> Result<()> {
        for (i, rig) in self.rigs.iter().enumerate() {
            check_file_stem(&format!("rigs[{i}].name"), &rig.name)?;
            if self.rigs[..i].iter().any(|r| r.name == rig.name) {
                return Err(SceneError::invalid(format!("rigs[{i}].name"), &rig.name, "two rigs have this name"));
            }
            if rig.cameras.is_empty() {
                return Err(SceneError::invalid(format!("rigs[{i}] ({}).cameras", rig.name), "[]", "a rig needs a camera"));
            }
            for (j, c) in rig.cameras.iter().enumerate() {
                let field = format!("rigs[{i}] ({}).cameras[{j}]", rig.name);
                c.validate(&field)?;
                if rig.cameras[..j].iter().any(|b| b.name == c.name) {
                    return Err(SceneError::invalid(format!("{field}.name"), &c.name, "two cameras of the rig have this name"));
                }
            }
        }
        Ok(())
    }

    /// The rig called `name`.
    pub fn rig(&self, name: &str) -> Option<&Rig> {
        self.rigs.iter().find(|r| r.name == name)
    }

    /// The object with instance id `id`.
    pub fn object(&self, id: u16) -> Option<&SceneObject> {
        self.objects.iter().find(|o| o.id == id)
    }

    /// Writes `scene.json` and `meshes/<name>.obj` (object frame, m) into `dir`, plus
    /// `meshes/<name>_liquid.obj` for an object holding a liquid.
    pub fn export(&self, dir: &Path) -> Result<()> {
        let json = serde_json::to_string_pretty(self).expect("a resolved scene always serialises");
        write_atomic(&dir.join("scene.json"), json.as_bytes())?;
        for obj in &self.objects {
            obj.shape.mesh().write_obj(&dir.join("meshes").join(format!("{}.obj", obj.name)))?;
            if let Some(m) = obj.liquid_mesh() {
                m.write_obj(&dir.join("meshes").join(format!("{}_liquid.obj", obj.name)))?;
            }
        }
        Ok(())
    }
}
