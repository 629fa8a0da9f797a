//! The dataset config (`glassgrasp generate --config <toml>`): name, root seed, output layouts,
//! the depth sensor, BOP options and the domain-randomisation ranges (`scenes::randomize`).
//! Everything is checked before any work starts; errors name the file and the field.
use anyhow::{Context, bail};
use renderer::sensor::SensorConfig;
use scenes::randomize::Randomization;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// An output layout of a dataset.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Layout {
    /// What `glassgrasp render` writes, plus the sensor's raw depth: `native/<scene>/`.
    Native,
    /// BOP (`bop/train_pbr/<scene>/`, `bop/models/`, `bop/camera.json`), as the BOP toolkit reads it.
    Bop,
    /// Depth completion in the TransCG layout (`depth_completion/scene<k>/<view>/`).
    DepthCompletion,
}

impl Layout {
    /// Name as written in configs and folder names.
    pub fn name(self) -> &'static str {
        match self {
            Layout::Native => "native",
            Layout::Bop => "bop",
            Layout::DepthCompletion => "depth_completion",
        }
    }
}

/// `[bop]`: options of the BOP layout.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BopOptions {
    /// Depth PNG unit: depth in mm = stored value × `depth_scale` (BOP's `depth_scale`; default
    /// 0.1, i.e. 0.1 mm steps up to 6.55 m).
    pub depth_scale: f32,
}
impl Default for BopOptions {
    fn default() -> Self {
        BopOptions { depth_scale: 0.1 }
    }
}

/// A dataset config file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DatasetConfig {
    /// Dataset name (scene names are `<name>_<index>`).
    pub name: String,
    /// Root seed; scene k's seed is [`scene_seed`]`(seed, k)`.
    pub seed: u64,
    /// Output layouts (default `["native"]`).
    #[serde(default = "default_layouts")]
    pub layouts: Vec<Layout>,
    /// The simulated depth camera placed at every view (default: the structured-light sensor's
    /// defaults; its `seed` is replaced by the scene's seed).
    #[serde(default)]
    pub sensor: SensorConfig,
    /// BOP layout options.
    #[serde(default)]
    pub bop: BopOptions,
    /// Domain-randomisation ranges, each with its default (see `scenes::randomize`).
    #[serde(default)]
    pub randomization: Randomization,
}
fn default_layouts() -> Vec<Layout> {
    vec![Layout::Native]
}

/// Seed of scene `index` of a dataset with root `seed`: a counter-based hash, so any scene can be
/// made alone and any split into shards gives the same scenes.
pub fn scene_seed(seed: u64, index: usize) -> u64 {
    scenes::rng::hash(seed, &[index as u64, 0x00da_7a5e])
}

impl DatasetConfig {
    /// Reads, parses and validates a config file.
    pub fn load(path: &Path) -> anyhow::Result<Self> {
        let text = std::fs::read_to_string(path).with_context(|| format!("reading dataset config {}", path.display()))?;
        let config: DatasetConfig =
            toml::from_str(&text).with_context(|| format!("parsing dataset config {}", path.display()))?;
        config.validate().with_context(|| format!("invalid dataset config {}", path.display()))?;
        Ok(config)
    }

    /// Checks every range and option (see `Randomization::validate`, `SensorConfig::validate`).
    pub fn validate(&self) -> anyhow::Result<()> {
        if self.name.is_empty() || !self.name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-') {
            bail!("invalid value for `name`: {:?} (must be non-empty ASCII letters, digits, `_` or `-`)", self.name);
        }
        if self.layouts.is_empty() {
            bail!("invalid value for `layouts`: [] (name at least one of native, bop, depth_completion)");
        }
        for (i, l) in self.layouts.iter().enumerate() {
            if self.layouts[..i].contains(l) {
                bail!("invalid value for `layouts[{i}]`: {} is listed twice", l.name());
            }
        }
        let s = self.bop.depth_scale;
        if !(s.is_finite() && s > 0.0 && s <= 10.0) {
            bail!("invalid value for `bop.depth_scale`: {s} (must be within (0, 10] mm per unit)");
        }
        self.sensor.validate()?;
        self.randomization.validate()?;
        Ok(())
    }

    /// FNV-1a 64 of the config's canonical JSON, as 16 hex digits: the identity of the dataset
    /// (a rerun into the same folder must use the same config).
    pub fn hash(&self) -> String {
        let json = serde_json::to_string(self).expect("a config always serialises");
        let h = json.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| (h ^ b as u64).wrapping_mul(0x100_0000_01b3));
        format!("{h:016x}")
    }

    /// True when the config asks for `layout`.
    pub fn has(&self, layout: Layout) -> bool {
        self.layouts.contains(&layout)
    }

    /// The pinhole camera every view of the dataset shares (intrinsics only; OpenCV axes).
    pub fn intrinsics(&self) -> scenes::Camera {
        let c = &self.randomization.camera;
        scenes::Camera::from_fov("intrinsics", c.width, c.height, c.fov_y_deg.to_radians(), scenes::Pose::IDENTITY)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> anyhow::Result<DatasetConfig> {
        let c: DatasetConfig = toml::from_str(text)?;
        c.validate()?;
        Ok(c)
    }

    #[test]
    fn shipped_configs_parse_and_hash_stably() {
        for text in [include_str!("../../configs/dataset_default.toml"), include_str!("../../configs/dataset_tiny.toml")] {
            let c = parse(text).unwrap();
            assert_eq!(c.hash(), c.clone().hash());
            let mut other = c.clone();
            other.seed += 1;
            assert_ne!(c.hash(), other.hash());
        }
    }

    #[test]
    fn scene_seeds_differ_by_index_and_root() {
        assert_ne!(scene_seed(1, 0), scene_seed(1, 1));
        assert_ne!(scene_seed(1, 0), scene_seed(2, 0));
        assert_eq!(scene_seed(7, 3), scene_seed(7, 3));
    }

    #[test]
    fn bad_options_are_named() {
        let e = parse("name = \"d\"\nseed = 1\nlayouts = []\n").unwrap_err().to_string();
        assert!(e.contains("layouts"), "{e}");
        let e = format!("{:#}", parse("name = \"d\"\nseed = 1\n[randomization.glass]\nior = [0.8, 1.2]\n").unwrap_err());
        assert!(e.contains("randomization.glass.ior") && e.contains("0.8"), "{e}");
        let e = format!("{:#}", parse("name = \"d\"\nseed = 1\n[bop]\ndepth_scale = 0\n").unwrap_err());
        assert!(e.contains("bop.depth_scale"), "{e}");
        let e = format!("{:#}", parse("name = \"d\"\nseed = 1\nlayouts = [\"coco\"]\n").unwrap_err());
        assert!(e.contains("coco"), "{e}");
    }
}
