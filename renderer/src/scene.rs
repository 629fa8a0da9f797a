//! The scene prepared for tracing: geometry in a BVH, per-instance materials, lights and the
//! environment.
use crate::envmap::{EnvironmentSampler, LatLongMap};
use crate::error::{RenderError, Result};
use crate::geometry::Geometry;
use crate::media::Boundary;
use crate::sampling::luminance;
use glam::Vec3;
use scenes::{AreaLight, Environment, Material, ResolvedScene, TriMesh};

/// The renderer draws the desk top this far below z = 0 (m): glassware stands on it with a
/// 10 µm air gap, as real glass on a table does, instead of sharing the plane z = 0 exactly
/// (coincident surfaces make the order of the two hits a matter of rounding). 10 µm is 100× the
/// f32 rounding of desk-scale coordinates and far below any depth resolution that matters here.
pub const DESK_CONTACT_GAP: f32 = 1e-5;

/// One renderable object: a closed world-frame mesh with a material.
#[derive(Debug, Clone)]
pub struct Instance {
    /// Instance id written in masks (0 = background, also used for the desk).
    pub id: u16,
    /// The mesh in the world frame, m (closed and outward for dielectrics).
    pub mesh: TriMesh,
    /// Its material.
    pub material: Material,
}

/// Radiance from directions that leave the scene.
#[derive(Debug, Clone)]
pub enum EnvironmentLight {
    /// A procedural environment of the scenes crate (uniform or sky).
    Procedural(Environment),
    /// A lat-long EXR map.
    Map(LatLongMap),
}

impl EnvironmentLight {
    /// Radiance arriving from unit world direction `d`, linear RGB.
    pub fn eval(&self, d: Vec3) -> Vec3 {
        match self {
            EnvironmentLight::Procedural(e) => e.eval_procedural(d).unwrap_or(Vec3::ZERO),
            EnvironmentLight::Map(m) => m.eval(d),
        }
    }
    /// The lat-long grid (azimuth × polar cells) its importance sampling is tabulated on: the
    /// map's own resolution up to 1024 × 512, or [`EnvironmentSampler::PROCEDURAL_GRID`].
    fn sampling_grid(&self) -> (usize, usize) {
        match self {
            EnvironmentLight::Procedural(_) => EnvironmentSampler::PROCEDURAL_GRID,
            EnvironmentLight::Map(m) => {
                let (w, h) = m.size();
                (w.min(1024), h.min(512))
            }
        }
    }
    /// Prepares a scene environment, reading the EXR file of a `Map`.
    pub fn from_environment(env: &Environment) -> Result<Self> {
        Ok(match env {
            Environment::Map { path, scale, rotation } => EnvironmentLight::Map(LatLongMap::load(path, *scale, *rotation)?),
            other => EnvironmentLight::Procedural(other.clone()),
        })
    }
}

/// Per-instance shading data.
#[derive(Debug, Clone)]
pub(crate) struct InstanceInfo {
    pub id: u16,
    pub material: Material,
}

/// A rectangular area light prepared for sampling.
#[derive(Debug, Clone)]
pub(crate) struct Light {
    pub corner: Vec3,
    pub edge_u: Vec3,
    pub edge_v: Vec3,
    pub normal: Vec3,
    pub area: f32,
    pub radiance: Vec3,
}

/// A hit on an area light.
#[derive(Debug, Clone, Copy)]
pub(crate) struct LightHit {
    pub t: f32,
    pub index: usize,
    /// Emitted radiance towards the ray (0 from the back side).
    pub radiance: Vec3,
    /// |cos| between the light normal and the ray.
    pub cos_light: f32,
}

/// A scene ready to be traced.
pub struct RenderScene {
    pub(crate) geometry: Geometry,
    pub(crate) instances: Vec<InstanceInfo>,
    pub(crate) lights: Vec<Light>,
    /// Cumulative selection probabilities of `lights` (by emitted power).
    light_cdf: Vec<f32>,
    pub(crate) environment: EnvironmentLight,
    /// Importance sampling of `environment` (`None` when it is black).
    pub(crate) environment_sampler: Option<EnvironmentSampler>,
}

impl RenderScene {
    /// A scene from instances (world meshes), area lights and an environment. Fails on a scene
    /// without triangles, a light with zero area or negative radiance, or a dielectric IOR < 1.
    pub fn new(instances: Vec<Instance>, lights: &[AreaLight], environment: EnvironmentLight) -> Result<Self> {
        for (i, inst) in instances.iter().enumerate() {
            if let Material::Dielectric { ior, absorption, .. } = inst.material
                && (!(ior >= 1.0 && ior.is_finite()) || absorption.iter().any(|a| !(*a >= 0.0)))
            {
                return Err(RenderError::setting(
                    format!("instances[{i}].material"),
                    format!("{:?}", inst.material),
                    "IOR ≥ 1, absorption ≥ 0",
                ));
            }
        }
        let meshes: Vec<&TriMesh> = instances.iter().map(|i| &i.mesh).collect();
        let geometry = Geometry::build(&meshes).ok_or_else(|| RenderError::InvalidScene("no triangles to render".into()))?;
        let mut prepared = Vec::new();
        for (i, l) in lights.iter().enumerate() {
            let n = l.edge_u.cross(l.edge_v);
            let radiance = Vec3::from(l.radiance);
            if !(n.length() > 0.0) || !radiance.is_finite() || radiance.min_element() < 0.0 {
                return Err(RenderError::setting(format!("lights[{i}]"), format!("{l:?}"), "non-zero area and radiance ≥ 0"));
            }
            prepared.push(Light {
                corner: l.corner,
                edge_u: l.edge_u,
                edge_v: l.edge_v,
                normal: n.normalize(),
                area: n.length(),
                radiance,
            });
        }
        let power: Vec<f32> = prepared.iter().map(|l| luminance(l.radiance) * l.area).collect();
        let total: f32 = power.iter().sum();
        let mut acc = 0.0;
        let light_cdf = power
            .iter()
            .map(|p| {
                acc += if total > 0.0 { p / total } else { 1.0 / power.len() as f32 };
                acc
            })
            .collect();
        let (w, h) = environment.sampling_grid();
        let environment_sampler =
            EnvironmentSampler::new(w, h, |d| environment.eval(d)).filter(|e| e.variation() > EnvironmentSampler::MIN_VARIATION);
        Ok(RenderScene {
            geometry,
            instances: instances.into_iter().map(|i| InstanceInfo { id: i.id, material: i.material }).collect(),
            lights: prepared,
            light_cdf,
            environment,
            environment_sampler,
        })
    }

    /// The scene of a resolved scene: the desk (instance id 0, top at −[`DESK_CONTACT_GAP`]) and
    /// every object under its own id (with its liquid, if any, as a second instance of the same
    /// id), its lights and environment (reading an EXR map).
    pub fn from_resolved(scene: &ResolvedScene) -> Result<Self> {
        let mut desk = scene.desk.mesh();
        for p in &mut desk.positions {
            p.z -= DESK_CONTACT_GAP;
        }
        let mut instances = vec![Instance { id: 0, mesh: desk, material: scene.desk.material() }];
        for o in &scene.objects {
            instances.push(Instance { id: o.id, mesh: o.world_mesh(), material: o.material.clone() });
            // A liquid is its own dielectric instance under the glass's object id (masks show the
            // object); its higher priority makes the nested-dielectric stack see the glass–liquid
            // and liquid–air interfaces.
            if let (Some(mesh), Some(l)) = (o.liquid_mesh(), &o.liquid) {
                instances.push(Instance { id: o.id, mesh: mesh.transformed(&o.world_from_object), material: l.material() });
            }
        }
        RenderScene::new(instances, &scene.lights, EnvironmentLight::from_environment(&scene.environment)?)
    }

    /// Axis-aligned bounds of the geometry, world m.
    pub fn bounds(&self) -> (Vec3, Vec3) {
        self.geometry.bounds()
    }

    /// Number of triangles in the BVH.
    pub fn triangle_count(&self) -> usize {
        self.geometry.len()
    }

    /// The scene's triangles in their BVH, for direct ray queries (benchmarks, ray dumps).
    pub fn geometry(&self) -> &Geometry {
        &self.geometry
    }

    /// The dielectric boundary description of instance `inst`, if it is a dielectric.
    pub(crate) fn boundary(&self, inst: u32, entering: bool) -> Option<Boundary> {
        match self.instances[inst as usize].material {
            Material::Dielectric { ior, absorption, priority } => {
                Some(Boundary { instance: inst, priority, ior, absorption: Vec3::from(absorption), entering })
            }
            _ => None,
        }
    }

    /// Picks a light by power with `u` ∈ [0, 1); returns its index and selection probability.
    pub(crate) fn pick_light(&self, u: f32) -> Option<(usize, f32)> {
        let i = self.light_cdf.iter().position(|&c| u < c).unwrap_or(self.lights.len().checked_sub(1)?);
        let prev = if i == 0 { 0.0 } else { self.light_cdf[i - 1] };
        Some((i, self.light_cdf[i] - prev))
    }

    /// Selection probability of light `i`.
    pub(crate) fn light_probability(&self, i: usize) -> f32 {
        let prev = if i == 0 { 0.0 } else { self.light_cdf[i - 1] };
        self.light_cdf[i] - prev
    }

    /// Closest area-light hit along a unit-direction ray within (0, tmax).
    pub(crate) fn intersect_lights(&self, o: Vec3, d: Vec3, tmax: f32) -> Option<LightHit> {
        let mut best: Option<LightHit> = None;
        for (index, l) in self.lights.iter().enumerate() {
            let denom = d.dot(l.normal);
            if denom == 0.0 {
                continue;
            }
            let t = (l.corner - o).dot(l.normal) / denom;
            if !(t > 0.0 && t < tmax && best.is_none_or(|b| t < b.t)) {
                continue;
            }
            let q = o + t * d - l.corner;
            let a = q.dot(l.edge_u) / l.edge_u.length_squared();
            let b = q.dot(l.edge_v) / l.edge_v.length_squared();
            if (0.0..=1.0).contains(&a) && (0.0..=1.0).contains(&b) {
                let radiance = if denom < 0.0 { l.radiance } else { Vec3::ZERO };
                best = Some(LightHit { t, index, radiance, cos_light: denom.abs() });
            }
        }
        best
    }
}
