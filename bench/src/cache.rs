//! Stage caching: each stage writes into its own folder and, when it has finished, a
//! `stage.json` stamp holding the hash of its inputs. A rerun skips a stage whose stamp matches,
//! and redoes one whose stamp is missing (interrupted) or stale (inputs changed).
use anyhow::Context;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The stamp a finished stage leaves in its folder.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StageStamp {
    /// Stage name.
    pub stage: String,
    /// FNV-1a hash (hex) of the stage's inputs.
    pub key: String,
    /// Wall time the stage took, s.
    pub seconds: f64,
}

/// FNV-1a 64-bit hash of a string, as hex: the key of a stage's inputs.
pub fn key_of(inputs: &str) -> String {
    key_of_bytes(inputs.as_bytes())
}

/// FNV-1a 64-bit hash of bytes (e.g. a file's content), as hex.
pub fn key_of_bytes(bytes: &[u8]) -> String {
    let h = bytes.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| (h ^ b as u64).wrapping_mul(0x100_0000_01b3));
    format!("{h:016x}")
}

/// Runs `produce` into `dir` unless `dir/stage.json` says it already ran with the same `key`
/// (and `force` is off). Returns the stage's wall time (the cached one when skipped) and whether
/// it ran. A stage that runs starts from an empty `dir`; one that fails leaves no stamp, so it is
/// redone next time.
pub fn run_stage(
    dir: &Path,
    stage: &str,
    key: &str,
    force: bool,
    produce: impl FnOnce(&Path) -> anyhow::Result<()>,
) -> anyhow::Result<(f64, bool)> {
    let stamp_path = dir.join("stage.json");
    if !force
        && let Ok(text) = std::fs::read_to_string(&stamp_path)
        && let Ok(stamp) = serde_json::from_str::<StageStamp>(&text)
        && stamp.key == key
        && stamp.stage == stage
    {
        return Ok((stamp.seconds, false));
    }
    // Whatever an interrupted or stale run left here is not trusted: start from an empty folder.
    if dir.exists() {
        std::fs::remove_dir_all(dir).with_context(|| format!("clearing {}", dir.display()))?;
    }
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let start = std::time::Instant::now();
    produce(dir).with_context(|| format!("stage `{stage}` in {}", dir.display()))?;
    let seconds = start.elapsed().as_secs_f64();
    let stamp = StageStamp { stage: stage.into(), key: key.into(), seconds };
    scenes::mesh::write_atomic(&stamp_path, serde_json::to_string_pretty(&stamp)?.as_bytes())?;
    Ok((seconds, true))
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn a_finished_stage_is_skipped_an_interrupted_or_stale_one_redone() {
        let dir = std::env::temp_dir().join(format!("gg-cache-{}", std::process::id()));
        std::fs::remove_dir_all(&dir).ok();
        let mut runs = 0;
        let (_, ran) = run_stage(&dir, "s", "k1", false, |_| {
            runs += 1;
            Ok(())
        })
        .unwrap();
        assert!(ran);
        let (_, ran) = run_stage(&dir, "s", "k1", false, |_| {
            runs += 1;
            Ok(())
        })
        .unwrap();
        assert!(!ran, "same key: cached");
        let (_, ran) = run_stage(&dir, "s", "k2", false, |_| {
            runs += 1;
            Ok(())
        })
        .unwrap();
        assert!(ran, "new key: redone");
        assert!(run_stage(&dir, "s", "k3", false, |_| anyhow::bail!("interrupted")).is_err());
        let (_, ran) = run_stage(&dir, "s", "k3", false, |_| {
            runs += 1;
            Ok(())
        })
        .unwrap();
        assert!(ran, "a failed stage left no stamp");
        let (_, ran) = run_stage(&dir, "s", "k3", true, |_| {
            runs += 1;
            Ok(())
        })
        .unwrap();
        assert!(ran, "force redoes");
        assert_eq!(runs, 4);
        std::fs::remove_dir_all(dir).ok();
    }
}
