//! The code units of the workspace: each top-level module of a workspace crate (`pipeline::segment`)
//! and each crate as a whole (`scenes`), with a hash of its files and of every unit it refers to,
//! transitively (`bench/build.rs` reads the `crate::…` and `<crate>::…` paths of the source). A
//! benchmark stage's cache key holds the hashes of the units it runs, so a rebuilt binary redoes
//! the stages whose code changed, and the stages after them, and no others.
use anyhow::bail;
use std::collections::BTreeMap;

include!(concat!(env!("OUT_DIR"), "/code_units.rs"));

/// The hash of the whole workspace's source (`bench/build.rs`), which `results.json` records:
/// shards of one run must share it.
pub const SOURCE_HASH: &str = env!("GLASSGRASP_SOURCE_HASH");

/// The hash of each code unit, as the running binary was built ([`CodeVersions::built`]) or as if
/// some unit had been edited ([`CodeVersions::with_change`]).
#[derive(Debug, Clone, PartialEq)]
pub struct CodeVersions {
    hashes: BTreeMap<&'static str, String>,
}

impl CodeVersions {
    /// The units of this binary's source.
    pub fn built() -> Self {
        CodeVersions { hashes: CODE_UNITS.iter().map(|(unit, hash, _)| (*unit, hash.to_string())).collect() }
    }

    /// The part of a stage key that names the code of `units`: each unit with its hash. An
    /// unknown unit is an error that lists the known ones.
    pub fn key_of(&self, units: &[&str]) -> anyhow::Result<String> {
        let mut parts = Vec::with_capacity(units.len());
        for unit in units {
            let Some(hash) = self.hashes.get(unit) else {
                let known: Vec<&str> = self.hashes.keys().copied().collect();
                bail!("unknown code unit `{unit}` (known: {})", known.join(", "));
            };
            parts.push(format!("{unit}={hash}"));
        }
        Ok(parts.join(","))
    }

    /// As if unit `changed` had been edited: it and every unit that refers to it, transitively,
    /// get a new hash.
    pub fn with_change(&self, changed: &str) -> anyhow::Result<Self> {
        self.key_of(&[changed])?;
        let mut out = self.clone();
        for (unit, _, closure) in CODE_UNITS {
            if closure.contains(&changed) {
                out.hashes.insert(unit, format!("{}+edit({changed})", self.hashes[unit]));
            }
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn no_module_of_the_workspace_is_in_an_import_cycle() {
        // Two modules that reach each other through their references form a cycle.
        let modules: Vec<&(&str, &str, &[&str])> = CODE_UNITS.iter().filter(|(u, _, _)| u.contains("::")).collect();
        let mut cycles = Vec::new();
        for (a, _, reach_a) in &modules {
            for (b, _, reach_b) in &modules {
                if a < b && reach_a.contains(b) && reach_b.contains(a) {
                    cycles.push(format!("{a} <-> {b}"));
                }
            }
        }
        assert!(cycles.is_empty(), "import cycles between modules: {}", cycles.join("; "));
    }

    #[test]
    fn the_units_reflect_the_references_of_the_source() {
        let units: BTreeMap<&str, &[&str]> = CODE_UNITS.iter().map(|(u, _, c)| (*u, *c)).collect();
        // The segment command runs the segmentation and the pose estimation, not the NeRF.
        assert!(units["bench::cmd_segment"].contains(&"pipeline::segment"));
        assert!(units["bench::cmd_segment"].contains(&"pipeline::pose"));
        assert!(!units["bench::cmd_segment"].contains(&"pipeline::nerf"));
        // Training the NeRF does not run the segmentation, the renderer or the twin.
        for other in ["pipeline::segment", "renderer::integrator", "twin::sim"] {
            assert!(!units["bench::cmd_nerf"].contains(&other), "{other}");
        }
        // The NeRF stage runs the wgpu backend too: an edit of the gpu crate must redo it (the
        // whole-source hash once left gpu/ out).
        assert!(units["bench::cmd_nerf"].contains(&"gpu::trainer"));
        // A crate unit holds all its modules.
        assert!(units["twin"].contains(&"twin::sim"));
        let built = CodeVersions::built();
        let edited = built.with_change("pipeline::segment").unwrap();
        assert_ne!(built.key_of(&["bench::cmd_segment"]).unwrap(), edited.key_of(&["bench::cmd_segment"]).unwrap());
        assert_eq!(built.key_of(&["bench::cmd_nerf"]).unwrap(), edited.key_of(&["bench::cmd_nerf"]).unwrap());
        assert!(built.key_of(&["no::such"]).unwrap_err().to_string().contains("unknown code unit `no::such`"));
    }
}
