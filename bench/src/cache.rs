//! Stage caching: each stage writes into its own folder and, when it has finished, a
//! `stage.json` stamp holding the hash of its inputs and the size and hash of every file it wrote.
//! A rerun skips a stage whose stamp matches and whose files are as it left them, and redoes one
//! whose stamp is missing (interrupted), stale (inputs changed) or whose files were changed,
//! truncated or removed since.
use anyhow::Context;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The stamp a finished stage leaves in its folder.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StageStamp {
    /// Stage name.
    pub stage: String,
    /// FNV-1a hash (hex) of the stage's inputs.
    pub key: String,
    /// Wall time the stage took when it ran, s.
    pub seconds: f64,
    /// Peak resident memory of the process when the stage finished, MB (0 where unknown).
    pub peak_memory_mb: f64,
    /// Every file the stage wrote into its folder (but the stamp), sorted by path.
    pub files: Vec<FileStamp>,
}

/// A file a stage vouches for.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FileStamp {
    /// Path relative to the stage folder, `/`-separated.
    pub path: String,
    /// Size, bytes.
    pub bytes: u64,
    /// FNV-1a 64-bit hash of the content, hex.
    pub hash: String,
}

/// What [`run_stage`] did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StageRun {
    /// Wall time of the stage: this run's, or the one measured when the cached stage ran, s.
    pub seconds: f64,
    /// Peak resident memory of the process when the stage finished (now or when cached), MB.
    pub peak_memory_mb: f64,
    /// Whether the stage ran now (false: its cached output was reused).
    pub ran: bool,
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

/// Peak resident memory of this process so far, MB (Linux `VmHWM`; 0 where unknown).
pub fn peak_memory_mb() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| s.lines().find(|l| l.starts_with("VmHWM:")).and_then(|l| l.split_whitespace().nth(1)?.parse::<f64>().ok()))
        .map_or(0.0, |kb| kb * 1024.0 / 1e6)
}

/// The stamps of every file under `dir` but `dir/stage.json`, sorted by path.
fn file_stamps(dir: &Path) -> anyhow::Result<Vec<FileStamp>> {
    fn walk(root: &Path, dir: &Path, out: &mut Vec<FileStamp>) -> anyhow::Result<()> {
        for entry in std::fs::read_dir(dir).with_context(|| format!("listing {}", dir.display()))? {
            let path = entry.with_context(|| format!("listing {}", dir.display()))?.path();
            if path.is_dir() {
                walk(root, &path, out)?;
                continue;
            }
            let rel = path.strip_prefix(root).unwrap_or(&path);
            let rel: Vec<String> = rel.components().map(|c| c.as_os_str().to_string_lossy().into_owned()).collect();
            let rel = rel.join("/");
            if rel == "stage.json" {
                continue;
            }
            let bytes = std::fs::read(&path).with_context(|| format!("reading {}", path.display()))?;
            out.push(FileStamp { path: rel, bytes: bytes.len() as u64, hash: key_of_bytes(&bytes) });
        }
        Ok(())
    }
    let mut out = Vec::new();
    walk(dir, dir, &mut out)?;
    out.sort_by(|a, b| a.path.cmp(&b.path));
    Ok(out)
}

/// Why the files under `dir` are not the ones `files` vouches for (None: they are).
fn outputs_changed(dir: &Path, files: &[FileStamp]) -> Option<String> {
    for f in files {
        let path = dir.join(&f.path);
        let Ok(meta) = std::fs::metadata(&path) else { return Some(format!("{} is missing", path.display())) };
        if meta.len() != f.bytes {
            return Some(format!("{} has {} bytes, the stage wrote {}", path.display(), meta.len(), f.bytes));
        }
        match std::fs::read(&path) {
            Ok(bytes) if key_of_bytes(&bytes) == f.hash => {}
            Ok(_) => return Some(format!("{} changed since the stage wrote it", path.display())),
            Err(e) => return Some(format!("{} cannot be read: {e}", path.display())),
        }
    }
    None
}

/// Runs `produce` into `dir` unless `dir/stage.json` says it already ran with the same `key`
/// and every file it wrote is unchanged (and `force` is off). A stage that runs starts from an
/// empty `dir`; one that fails leaves no stamp, so it is redone next time.
pub fn run_stage(
    dir: &Path,
    stage: &str,
    key: &str,
    force: bool,
    produce: impl FnOnce(&Path) -> anyhow::Result<()>,
) -> anyhow::Result<StageRun> {
    let stamp_path = dir.join("stage.json");
    if !force
        && let Ok(text) = std::fs::read_to_string(&stamp_path)
        && let Ok(stamp) = serde_json::from_str::<StageStamp>(&text)
        && stamp.key == key
        && stamp.stage == stage
    {
        match outputs_changed(dir, &stamp.files) {
            None => return Ok(StageRun { seconds: stamp.seconds, peak_memory_mb: stamp.peak_memory_mb, ran: false }),
            Some(why) => eprintln!("stage `{stage}`: not reusing its cached output ({why}); running it again"),
        }
    }
    // Whatever an interrupted or stale run left here is not trusted: start from an empty folder.
    if dir.exists() {
        std::fs::remove_dir_all(dir).with_context(|| format!("clearing {}", dir.display()))?;
    }
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let start = std::time::Instant::now();
    produce(dir).with_context(|| format!("stage `{stage}` in {}", dir.display()))?;
    let seconds = start.elapsed().as_secs_f64();
    let files = file_stamps(dir).with_context(|| format!("stamping the outputs of stage `{stage}`"))?;
    let peak_memory_mb = peak_memory_mb();
    let stamp = StageStamp { stage: stage.into(), key: key.into(), seconds, peak_memory_mb, files };
    scenes::mesh::write_atomic(&stamp_path, serde_json::to_string_pretty(&stamp)?.as_bytes())?;
    Ok(StageRun { seconds, peak_memory_mb, ran: true })
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn a_finished_stage_is_skipped_an_interrupted_or_stale_one_redone() {
        let dir = std::env::temp_dir().join(format!("gg-cache-{}", std::process::id()));
        std::fs::remove_dir_all(&dir).ok();
        let mut runs = 0;
        let ran = run_stage(&dir, "s", "k1", false, |_| {
            runs += 1;
            Ok(())
        })
        .unwrap()
        .ran;
        assert!(ran);
        let ran = run_stage(&dir, "s", "k1", false, |_| {
            runs += 1;
            Ok(())
        })
        .unwrap()
        .ran;
        assert!(!ran, "same key: cached");
        let ran = run_stage(&dir, "s", "k2", false, |_| {
            runs += 1;
            Ok(())
        })
        .unwrap()
        .ran;
        assert!(ran, "new key: redone");
        assert!(run_stage(&dir, "s", "k3", false, |_| anyhow::bail!("interrupted")).is_err());
        let ran = run_stage(&dir, "s", "k3", false, |_| {
            runs += 1;
            Ok(())
        })
        .unwrap()
        .ran;
        assert!(ran, "a failed stage left no stamp");
        let ran = run_stage(&dir, "s", "k3", true, |_| {
            runs += 1;
            Ok(())
        })
        .unwrap()
        .ran;
        assert!(ran, "force redoes");
        assert_eq!(runs, 4);
        std::fs::remove_dir_all(dir).ok();
    }

    #[test]
    fn a_cached_stage_whose_files_changed_is_redone() {
        let dir = std::env::temp_dir().join(format!("gg-cache-files-{}", std::process::id()));
        std::fs::remove_dir_all(&dir).ok();
        let write = |d: &Path| {
            std::fs::create_dir_all(d.join("sub"))?;
            std::fs::write(d.join("cloud.ply"), b"0123456789")?;
            std::fs::write(d.join("sub/a.json"), b"{}")?;
            Ok(())
        };
        let first = run_stage(&dir, "s", "k", false, write).unwrap();
        assert!(first.ran);
        let stamp: StageStamp = serde_json::from_str(&std::fs::read_to_string(dir.join("stage.json")).unwrap()).unwrap();
        let paths: Vec<&str> = stamp.files.iter().map(|f| f.path.as_str()).collect();
        assert_eq!(paths, ["cloud.ply", "sub/a.json"]);
        assert_eq!(stamp.files[0].bytes, 10);
        assert!(!run_stage(&dir, "s", "k", false, write).unwrap().ran, "untouched: cached");
        // Truncated, altered at equal size, removed: each is redone and restored.
        let damage: [&dyn Fn(&Path); 3] = [
            &|d| std::fs::write(d.join("cloud.ply"), b"01234").unwrap(),
            &|d| std::fs::write(d.join("cloud.ply"), b"0123456788").unwrap(),
            &|d| std::fs::remove_file(d.join("sub/a.json")).unwrap(),
        ];
        for (i, hurt) in damage.iter().enumerate() {
            hurt(&dir);
            let run = run_stage(&dir, "s", "k", false, write).unwrap();
            assert!(run.ran, "damage {i} was not noticed");
            assert_eq!(std::fs::read(dir.join("cloud.ply")).unwrap(), b"0123456789");
            assert!(dir.join("sub/a.json").exists());
        }
        // A cached stage reports the time it took when it ran, not zero.
        let cached = run_stage(&dir, "s", "k", false, write).unwrap();
        let stamp: StageStamp = serde_json::from_str(&std::fs::read_to_string(dir.join("stage.json")).unwrap()).unwrap();
        assert_eq!((cached.ran, cached.seconds), (false, stamp.seconds));
        std::fs::remove_dir_all(dir).ok();
    }
}
