//! Typed JSON files passed between stages (`segmentation.json`, `completion.json`, …): each is a
//! serde type that implements [`StageFile`], read with a format-version check and written
//! atomically, so a stage never reads another stage's output by string keys.
use crate::error::{PipelineError, Result};
use serde::Serialize;
use serde::de::DeserializeOwned;
use std::path::{Path, PathBuf};

/// A JSON file one stage writes into its output folder and later stages read.
pub trait StageFile: Serialize + DeserializeOwned {
    /// Its file name inside a stage folder, e.g. `segmentation.json`.
    const NAME: &'static str;
    /// The `format_version` this build writes and reads; a file of another version is refused
    /// with a message to rerun the stage that wrote it.
    const FORMAT_VERSION: u32;

    /// The file's path inside the stage folder `dir`.
    fn path_in(dir: &Path) -> PathBuf {
        dir.join(Self::NAME)
    }

    /// Reads `<dir>/NAME`; errors name the file, and a missing or other `format_version`.
    fn read_from(dir: &Path) -> Result<Self> {
        read_versioned(&Self::path_in(dir), Self::FORMAT_VERSION)
    }

    /// Writes `<dir>/NAME` (pretty JSON, atomically).
    fn write_to(&self, dir: &Path) -> Result<()> {
        write_json(&Self::path_in(dir), self)
    }
}

/// Writes `value` as pretty JSON to `path`, atomically.
pub fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<()> {
    let text = serde_json::to_string_pretty(value)
        .map_err(|e| PipelineError::Parse { path: path.to_path_buf(), message: format!("cannot serialise: {e}") })?;
    crate::cloud::ply::write_atomic(path, text.as_bytes())
}

/// Reads a JSON file of type `T` whose top-level `format_version` must equal `version` (for
/// stage files whose path is not fixed by a folder, such as the twin's `--out`).
pub fn read_versioned<T: DeserializeOwned>(path: &Path, version: u32) -> Result<T> {
    let text = std::fs::read_to_string(path).map_err(|e| PipelineError::io(path, e))?;
    let parse = |message: String| PipelineError::Parse { path: path.to_path_buf(), message };
    #[derive(serde::Deserialize)]
    struct Version {
        format_version: Option<u32>,
    }
    let found: Version = serde_json::from_str(&text).map_err(|e| parse(format!("not a JSON object: {e}")))?;
    match found.format_version {
        Some(v) if v == version => {}
        Some(v) => {
            return Err(parse(format!(
                "format_version {v}, this build reads {version}: rerun the stage that wrote it with this build"
            )));
        }
        None => return Err(parse(format!("no `format_version` (expected {version})"))),
    }
    serde_json::from_str(&text).map_err(|e| parse(e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, PartialEq, Serialize, serde::Deserialize)]
    struct Probe {
        format_version: u32,
        value: f32,
    }
    impl StageFile for Probe {
        const NAME: &'static str = "probe.json";
        const FORMAT_VERSION: u32 = 3;
    }

    #[test]
    fn a_stage_file_round_trips_and_refuses_other_versions_and_bad_fields() {
        let dir = std::env::temp_dir().join(format!("gg-stage-file-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = Probe { format_version: 3, value: 0.25 };
        p.write_to(&dir).unwrap();
        assert_eq!(Probe::read_from(&dir).unwrap(), p);
        let path = Probe::path_in(&dir);
        std::fs::write(&path, r#"{"format_version": 2, "value": 1}"#).unwrap();
        let e = Probe::read_from(&dir).unwrap_err().to_string();
        assert!(e.contains("probe.json") && e.contains("format_version 2") && e.contains("reads 3"), "{e}");
        std::fs::write(&path, r#"{"value": 1}"#).unwrap();
        assert!(Probe::read_from(&dir).unwrap_err().to_string().contains("no `format_version`"));
        std::fs::write(&path, r#"{"format_version": 3, "value": "x"}"#).unwrap();
        let e = Probe::read_from(&dir).unwrap_err().to_string();
        assert!(e.contains("probe.json") && e.contains("line 1"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
