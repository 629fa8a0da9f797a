//! Resolving a spec into a scene: drawing the objects and placing them on the desk, the lights
//! and the camera rigs.
use super::{LAYOUT_ROUNDS, ObjectSpec, SceneSpec};
use crate::camera::{Camera, Rig, orbit_positions};
use crate::error::{Result, SceneError};
use crate::light::AreaLight;
use crate::material::{IOR_GLASS_DEFAULT, Material, Texture};
use crate::pose::Pose;
use crate::rng::Stream;
use crate::scene::{Desk, GLASS_PRIORITY, Liquid, ResolvedScene, SCENE_FORMAT_VERSION, SceneObject, Shape};
use glam::Vec3;

impl SceneSpec {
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
                let shape = self.draw_shape(&spec.kind, object_seed)?;
                let material = draw_material(&shape, spec, &mut material_rng);
                let radius = shape.bounding_radius();
                let yaw = match spec.yaw_deg {
                    Some(d) => d.to_radians(),
                    None => layout_rng.range(0.0, std::f64::consts::TAU) as f32,
                };
                let centre = self.place_centre(spec, index, radius, &placed, &mut layout_rng)?;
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

    /// Draws the shape of an object of `kind` (`box`, `can` or a glass family) from its seed.
    fn draw_shape(&self, kind: &str, object_seed: u64) -> Result<Shape> {
        Ok(match kind {
            "box" => {
                let mut r = Stream::new(object_seed, "box");
                Shape::Box {
                    half_extents: Vec3::new(r.range(0.025, 0.05) as f32, r.range(0.02, 0.04) as f32, r.range(0.03, 0.06) as f32),
                }
            }
            "can" => {
                let mut r = Stream::new(object_seed, "can");
                Shape::Can { radius: r.range(0.028, 0.034) as f32, height: r.range(0.09, 0.12) as f32 }
            }
            family => Shape::Glass { glass: self.ranges.sample(family, object_seed)? },
        })
    }

    /// The desk position of object instance `index` with bounding `radius`: its spec's position
    /// (which must not overlap the objects `placed` before it), or the first of
    /// `layout.attempts` random positions in the layout area that does not overlap them.
    fn place_centre(
        &self,
        spec: &ObjectSpec,
        index: usize,
        radius: f32,
        placed: &[(glam::Vec2, f32)],
        layout_rng: &mut Stream,
    ) -> Result<glam::Vec2> {
        if let Some(p) = spec.position {
            let c = glam::Vec2::from(p);
            if placed.iter().any(|(q, r)| (c - *q).length() < r + radius + self.layout.clearance) {
                return Err(SceneError::invalid(
                    format!("objects (instance {index}).position"),
                    format!("{p:?}"),
                    "overlaps an object placed before it",
                ));
            }
            return Ok(c);
        }
        let half = glam::Vec2::from(self.layout.area) * 0.5;
        for _ in 0..self.layout.attempts {
            let c = glam::Vec2::new(
                layout_rng.range(-half.x as f64, half.x as f64) as f32,
                layout_rng.range(-half.y as f64, half.y as f64) as f32,
            );
            if placed.iter().all(|(q, r)| (c - *q).length() >= r + radius + self.layout.clearance) {
                return Ok(c);
            }
        }
        Err(SceneError::Placement { index, kind: spec.kind.clone(), attempts: self.layout.attempts, rounds: 1 })
    }
}

/// The material of an object: the spec's glass for glassware, a random pastel checker for a box
/// and a random glossy pastel for a can (one draw of `material_rng` each).
fn draw_material(shape: &Shape, spec: &ObjectSpec, material_rng: &mut Stream) -> Material {
    match shape {
        Shape::Glass { .. } => Material::Dielectric {
            ior: spec.ior.unwrap_or(IOR_GLASS_DEFAULT),
            absorption: spec.absorption.unwrap_or([0.0; 3]),
            priority: GLASS_PRIORITY,
        },
        Shape::Box { .. } => {
            let hue = material_rng.next_f64() as f32;
            Material::Diffuse { texture: Texture::Checker { a: pastel(hue), b: pastel(hue + 0.5).map(|c| c * 0.4), size: 0.012 } }
        }
        Shape::Can { .. } => {
            let hue = material_rng.next_f64() as f32;
            Material::Glossy { specular: pastel(hue), roughness: 0.25 }
        }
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
