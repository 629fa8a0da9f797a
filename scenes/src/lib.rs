//! Glassware and desk geometry (watertight, real dimensions, metres), materials, the scene spec
//! and its validation, layout sampling, camera rigs and ground-truth export.
//!
//! World frame: right-handed, z up, desk top at z = 0, origin at the desk centre. Object frames:
//! origin at the centre of the base, z up, a mug's handle along +x. Cameras: OpenCV.
pub mod camera;
pub mod error;
pub mod frame;
pub mod glassware;
pub mod lathe;
pub mod light;
pub mod limits;
pub mod material;
pub mod mesh;
pub mod pose;
pub mod randomize;
pub mod rng;
pub mod scene;
pub mod spec;

pub use camera::{Camera, Rig};
pub use error::{Result, SceneError};
pub use glassware::Glassware;
pub use light::{AreaLight, Environment};
pub use material::{Material, Texture};
pub use mesh::TriMesh;
pub use pose::Pose;
pub use scene::{Desk, Liquid, RenderSettings, ResolvedScene, SceneObject, Shape};
pub use spec::{SceneSpec, load_scene};
