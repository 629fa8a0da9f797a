//! Benchmark configs (TOML): which scenes (presets and seeds), which methods, resolutions and
//! budgets. Everything is validated before any work starts.
use anyhow::{Context, bail};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Reconstruction methods compared on the same scenes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// The simulated structured-light camera's cloud (top-down), no completion.
    Sensor,
    /// The NeRF density cloud, no completion.
    Nerf,
    /// The paper's method: the NeRF cloud with shape-prior completion.
    #[serde(rename = "nerf+prior")]
    NerfPrior,
    /// COLMAP on the same RGB views with the known poses.
    Colmap,
    /// A cloud sampled from the true meshes: the ceiling.
    Truth,
}

impl Method {
    /// Every built-in method.
    pub const ALL: [Method; 5] = [Method::Sensor, Method::Nerf, Method::NerfPrior, Method::Colmap, Method::Truth];

    /// The built-in method of this name.
    pub fn from_name(name: &str) -> Option<Method> {
        Method::ALL.into_iter().find(|m| m.name() == name)
    }

    /// The name used in configs, folders and reports.
    pub fn name(self) -> &'static str {
        match self {
            Method::Sensor => "sensor",
            Method::Nerf => "nerf",
            Method::NerfPrior => "nerf+prior",
            Method::Colmap => "colmap",
            Method::Truth => "truth",
        }
    }
}

/// One entry of `[[scenes]]`: a preset (or spec file) and the seeds to draw it with.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneSet {
    /// Preset name (`default`, `tiny`) or path of a spec file.
    pub preset: String,
    /// Seeds; each gives one scene.
    pub seeds: Vec<u64>,
}

/// `[render]`: the panoramic views the NeRF and COLMAP see (overrides of the preset's
/// `[rigs.panoramic]` and `[render]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
#[derive(Default)]
pub struct RenderBudget {
    /// Number of panoramic views (overrides the preset).
    pub views: Option<u32>,
    /// Image width, px (overrides the preset).
    pub width: Option<u32>,
    /// Image height, px (overrides the preset).
    pub height: Option<u32>,
    /// Samples per pixel (overrides the preset).
    pub spp: Option<u32>,
    /// Samples per pixel of clean references of the NeRF's held-out views (rendered again with
    /// independent random numbers; their PSNR measures the NeRF, not the renderer's noise);
    /// None: no references.
    pub reference_spp: Option<u32>,
    /// A named lighting replacing the preset's (`light_array`, `studio`: `scenes::spec::Lighting`).
    pub lighting: Option<scenes::spec::Lighting>,
}

/// `[grasp]`: grasp prediction and how many grasps per object are executed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GraspBudget {
    /// Top-k grasps per object executed in the twin (Table II) and scored (Table I uses 1/5/10).
    pub top_k: usize,
    /// Seed points per object of the candidate sampler (None: the grasp stage's default).
    pub seeds_per_object: Option<usize>,
}
impl Default for GraspBudget {
    fn default() -> Self {
        GraspBudget { top_k: 10, seeds_per_object: None }
    }
}

/// `[nerf]`: training budget and density-cloud extraction of the `nerf` methods.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NerfBudget {
    /// Training steps; when given, `budget_s` is not used and the run is deterministic (a time
    /// budget trains as many steps as the machine manages).
    pub steps: Option<u64>,
    /// Training time budget, s (training only).
    pub budget_s: f64,
    /// Hold out every k-th panoramic view for the PSNR/SSIM/depth figures.
    pub holdout_every: usize,
    /// How the pipeline's cloud is taken from the model (`nerf cloud --extraction`).
    pub extraction: CloudExtraction,
    /// Density threshold of the cloud the pipeline uses, 1/m (on the grid, or the σ a training
    /// ray must cross under `extraction = "rays"`).
    pub sigma: f32,
    /// Grid cells along the longest axis of the scene bound for the cloud.
    pub resolution: usize,
    /// Further thresholds (1/m) whose clouds, by both extractions, are scored for the
    /// completeness-vs-σ plot (no grasping); empty: none.
    pub sigma_sweep: Vec<f32>,
    /// Where the NeRF trains (`nerf train --backend`): `auto` (a GPU through wgpu where there is
    /// one, else the CPU), `cpu` or `wgpu`. The two backends draw different rays, so their
    /// figures agree within run-to-run spread, not bit for bit; `results.json` names the device.
    pub backend: pipeline::nerf::Backend,
    /// `[nerf.model]`: fields of the NeRF's model and training configuration
    /// (`pipeline::nerf::NerfConfig`, e.g. `target_samples_per_step`, `encoding.log2_table_size`);
    /// missing fields take its defaults.
    pub model: Option<pipeline::nerf::NerfConfig>,
}
impl Default for NerfBudget {
    fn default() -> Self {
        NerfBudget {
            steps: None,
            budget_s: 240.0,
            holdout_every: 8,
            extraction: CloudExtraction::Grid,
            sigma: 10.0,
            resolution: 256,
            sigma_sweep: Vec::new(),
            backend: pipeline::nerf::Backend::Auto,
            model: None,
        }
    }
}

pub use crate::cmd_nerf::CloudExtraction;

/// `[prior]`: the shape prior of the `nerf+prior` method.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PriorSettings {
    /// Prior file; a relative path is relative to the config file's folder.
    pub path: PathBuf,
    /// Symmetry classes of the pose stage that are completed (`key_region`: the mugs).
    pub classes: Vec<pipeline::pose::ClassKind>,
}
impl Default for PriorSettings {
    fn default() -> Self {
        PriorSettings { path: PathBuf::from("../../priors/mug.prior"), classes: vec![pipeline::pose::ClassKind::KeyRegion] }
    }
}

/// `[colmap]`: the COLMAP baseline's feature budget.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ColmapSettings {
    /// SIFT features per image.
    pub max_features: u32,
}
impl Default for ColmapSettings {
    fn default() -> Self {
        ColmapSettings { max_features: 8192 }
    }
}

/// `[twin]`: how grasps are chosen for and executed in the twin.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TwinSettings {
    /// `arm` (UR3e + 2F-85, the paper's Table II) or `floating` (the gripper alone).
    pub mode: twin::Mode,
    /// Grasps whose approach direction has a world z component above this are not executed (the
    /// arm stands on the desk and cannot come from below; 0 keeps side and top grasps). In [-1, 1].
    pub approach_max_z: f64,
    /// `[twin.trial]`: the trial's motions, timings and thresholds (`twin::TrialConfig`, each
    /// field with its unit; missing fields take the defaults). The executable top-k uses the
    /// same values for its reach test.
    pub trial: twin::TrialConfig,
}
impl Default for TwinSettings {
    fn default() -> Self {
        TwinSettings { mode: twin::Mode::Arm, approach_max_z: 0.0, trial: twin::TrialConfig::default() }
    }
}

/// `[cloud]`: the common preprocessing of every method's scene cloud.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CloudSettings {
    /// Voxel size of the down-sampling before segmentation (one point per cube, at the points'
    /// mean), m; 0 = off.
    pub voxel_m: f32,
}
impl Default for CloudSettings {
    fn default() -> Self {
        CloudSettings { voxel_m: 0.003 }
    }
}

/// A benchmark config file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BenchConfig {
    /// Name of the run, copied into results.
    pub name: String,
    /// Scenes to run.
    pub scenes: Vec<SceneSet>,
    /// Methods to compare.
    pub methods: Vec<Method>,
    /// Render overrides.
    #[serde(default)]
    pub render: RenderBudget,
    /// Preprocessing of every method's cloud.
    #[serde(default)]
    pub cloud: CloudSettings,
    /// NeRF training and cloud extraction.
    #[serde(default)]
    pub nerf: NerfBudget,
    /// Shape prior.
    #[serde(default)]
    pub prior: PriorSettings,
    /// COLMAP baseline.
    #[serde(default)]
    pub colmap: ColmapSettings,
    /// Grasp prediction and execution budget.
    #[serde(default)]
    pub grasp: GraspBudget,
    /// Grasp execution in the twin.
    #[serde(default)]
    pub twin: TwinSettings,
    /// `[segment]`: the segmentation's parameters for every method's cloud
    /// (`pipeline::segment::SegmentConfig`, lengths in m; the desk plane's RANSAC seed is the
    /// scene's seed).
    #[serde(default)]
    pub segment: pipeline::segment::SegmentConfig,
    /// `[pose]`: the pose estimation's parameters (`pipeline::pose::PoseConfig`).
    #[serde(default)]
    pub pose: pipeline::pose::PoseConfig,
}

impl BenchConfig {
    /// The names of the config's methods, in order.
    pub fn method_names(&self) -> Vec<String> {
        self.methods.iter().map(|m| m.name().to_string()).collect()
    }

    /// Reads and validates a config: unknown fields, presets, methods and empty lists are errors
    /// naming the field, before any work starts.
    pub fn load(path: &Path) -> anyhow::Result<Self> {
        let text = std::fs::read_to_string(path).with_context(|| format!("reading bench config {}", path.display()))?;
        let mut config: BenchConfig =
            toml::from_str(&text).with_context(|| format!("parsing bench config {}", path.display()))?;
        let dir = path.parent().unwrap_or(Path::new("."));
        if config.prior.path.is_relative() {
            config.prior.path = dir.join(&config.prior.path);
        }
        for s in &mut config.scenes {
            let is_preset = scenes::spec::PRESETS.iter().any(|(n, _)| *n == s.preset);
            if !is_preset && Path::new(&s.preset).is_relative() {
                s.preset = dir.join(&s.preset).to_string_lossy().into_owned();
            }
        }
        config.validate().with_context(|| format!("validating bench config {}", path.display()))?;
        Ok(config)
    }

    /// Checks every scene resolves and every budget is in range.
    pub fn validate(&self) -> anyhow::Result<()> {
        if self.scenes.is_empty() {
            bail!("`scenes` is empty");
        }
        if self.methods.is_empty() {
            bail!("`methods` is empty");
        }
        let mut scenes_seen = std::collections::HashSet::new();
        for (i, s) in self.scenes.iter().enumerate() {
            if s.seeds.is_empty() {
                bail!("`scenes[{i}].seeds` is empty");
            }
            for &seed in &s.seeds {
                if !scenes_seen.insert((s.preset.clone(), seed)) {
                    bail!("`scenes[{i}]`: preset {:?} with seed {seed} is listed twice (it would be counted twice)", s.preset);
                }
            }
            for &seed in &s.seeds {
                let spec = self.scene_spec(&s.preset, seed).with_context(|| format!("`scenes[{i}].preset` = {:?}", s.preset))?;
                spec.resolve().with_context(|| format!("`scenes[{i}]` with seed {seed}"))?;
            }
        }
        if self.grasp.top_k == 0 || self.grasp.top_k > 1000 {
            bail!("`grasp.top_k` = {} must be within [1, 1000]", self.grasp.top_k);
        }
        if self.grasp.seeds_per_object == Some(0) {
            bail!("`grasp.seeds_per_object` must be at least 1");
        }
        let mut seen = std::collections::HashSet::new();
        for m in &self.methods {
            if !seen.insert(*m) {
                bail!("`methods` names `{}` twice", m.name());
            }
        }
        let n = &self.nerf;
        if !(n.budget_s > 0.0 && n.budget_s <= 86_400.0) {
            bail!("`nerf.budget_s` = {} must be within (0, 86400] s", n.budget_s);
        }
        if let Some(m) = &n.model {
            m.validate().context("`nerf.model`")?;
        }
        if n.holdout_every == 1 {
            bail!("`nerf.holdout_every` = 1 would hold out every view: use 0 (none held out) or at least 2");
        }
        if n.steps == Some(0) {
            bail!("`nerf.steps` must be at least 1");
        }
        if !(16..=1024).contains(&n.resolution) {
            bail!("`nerf.resolution` = {} must be within [16, 1024]", n.resolution);
        }
        for (what, s) in std::iter::once(("nerf.sigma", n.sigma)).chain(n.sigma_sweep.iter().map(|&s| ("nerf.sigma_sweep", s))) {
            if !(s > 0.0 && s.is_finite()) {
                bail!("`{what}` = {s} must be a positive density, 1/m");
            }
        }
        if let Some(v) = self.render.views
            && v < 2
        {
            bail!("`render.views` = {v} must be at least 2 (the NeRF holds one out)");
        }
        for (what, v) in [
            ("render.width", self.render.width),
            ("render.height", self.render.height),
            ("render.spp", self.render.spp),
            ("render.reference_spp", self.render.reference_spp),
        ] {
            if v == Some(0) {
                bail!("`{what}` must be at least 1");
            }
        }
        if !(-1.0..=1.0).contains(&self.twin.approach_max_z) {
            bail!("`twin.approach_max_z` = {} must be within [-1, 1]", self.twin.approach_max_z);
        }
        self.twin.trial.validate().context("`[twin.trial]`")?;
        if !(self.cloud.voxel_m >= 0.0 && self.cloud.voxel_m <= 0.05) {
            bail!("`cloud.voxel_m` = {} must be within [0, 0.05] m", self.cloud.voxel_m);
        }
        if self.methods.contains(&Method::NerfPrior) && !self.prior.path.is_file() {
            bail!("`prior.path` = {} is not a file (the `nerf+prior` method needs it)", self.prior.path.display());
        }
        Ok(())
    }

    /// The scene spec of `preset` with `seed` and the `[render]` overrides applied (panoramic
    /// views and image size, samples per pixel): what the `scene` stage resolves.
    pub fn scene_spec(&self, preset: &str, seed: u64) -> anyhow::Result<scenes::SceneSpec> {
        let mut spec = scenes::SceneSpec::load(preset)?;
        spec.seed = seed;
        if let Some(p) = spec.rigs.panoramic.as_mut() {
            p.views = self.render.views.unwrap_or(p.views);
            p.width = self.render.width.unwrap_or(p.width);
            p.height = self.render.height.unwrap_or(p.height);
        }
        if let Some(spp) = self.render.spp {
            spec.render.spp = spp;
        }
        if let Some(l) = self.render.lighting {
            spec.lighting = Some(l);
        }
        spec.validate()?;
        Ok(spec)
    }

    /// A string that identifies what the config runs, independent of where it is checked out: the
    /// config with its file paths replaced by file names and content hashes. Its hash is the
    /// results' `config_hash`, which shards must share to merge.
    pub fn identity(&self) -> anyhow::Result<String> {
        let mut c = self.clone();
        let stamp = |p: &Path| -> String {
            let name = p.file_name().map_or(String::new(), |n| n.to_string_lossy().into_owned());
            let bytes = std::fs::read(p).unwrap_or_default();
            format!("{name}#{}", crate::cache::key_of_bytes(&bytes))
        };
        c.prior.path = PathBuf::from(stamp(&self.prior.path));
        for s in &mut c.scenes {
            if !scenes::spec::PRESETS.iter().any(|(n, _)| *n == s.preset) {
                s.preset = stamp(Path::new(&s.preset));
            }
        }
        Ok(serde_json::to_string(&c)?)
    }

    /// Every (preset, seed) pair of the config, in order: the scene list a run and its shards
    /// split.
    pub fn scene_list(&self) -> Vec<(String, u64)> {
        self.scenes.iter().flat_map(|s| s.seeds.iter().map(move |&seed| (s.preset.clone(), seed))).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::BenchConfig;
    use std::path::Path;

    /// Every benchmark config the project ships loads and validates (the dataset and scene specs
    /// beside them, without `[[scenes]]`, are other formats).
    #[test]
    fn every_shipped_bench_config_loads() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs");
        let mut loaded = Vec::new();
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            let is_bench =
                path.extension().is_some_and(|x| x == "toml") && std::fs::read_to_string(&path).unwrap().contains("[[scenes]]");
            if is_bench {
                BenchConfig::load(&path).unwrap_or_else(|e| panic!("{}: {e:#}", path.display()));
                loaded.push(path);
            }
        }
        assert!(loaded.len() >= 5, "{loaded:?}");
    }

    /// `[segment]` and `[pose]` reach the stages' parameters; their unknown fields are errors.
    #[test]
    fn segment_and_pose_sections_set_their_parameters() {
        let dir = std::env::temp_dir().join(format!("gg-config-seg-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let base = "name = \"t\"\nmethods = [\"truth\"]\n[[scenes]]\npreset = \"tiny\"\nseeds = [1]\n";
        let load = |extra: &str| {
            let p = dir.join("c.toml");
            std::fs::write(&p, format!("{base}{extra}")).unwrap();
            BenchConfig::load(&p)
        };
        let c = load("[segment]\nsmoothness_deg = 20.0\n[pose]\nprotrusion_margin = 0.008\n").unwrap();
        assert_eq!((c.segment.smoothness_deg, c.segment.k), (20.0, pipeline::segment::SegmentConfig::default().k));
        assert_eq!(c.pose.protrusion_margin, 0.008);
        assert_eq!(load("").unwrap().segment, pipeline::segment::SegmentConfig::default());
        for bad in ["[segment]\nsmoothnes_deg = 20.0\n", "[pose]\nmargin = 0.008\n"] {
            let e = format!("{:#}", load(bad).unwrap_err());
            assert!(e.contains("unknown field"), "{bad}: {e}");
        }
        std::fs::remove_dir_all(&dir).ok();
    }
}
