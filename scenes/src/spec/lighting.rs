//! Named lightings of a spec (`lighting = "…"`), which replace its lights or environment.
use crate::light::{AreaLight, Environment};
use glam::Vec3;
use serde::{Deserialize, Serialize};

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
