//! Helpers shared by the benchmark's end-to-end tests: the `glassgrasp` binary, scratch folders,
//! the shipped configs and lookups into a `results.json`.
#![allow(dead_code)] // each test file uses its own subset
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The `glassgrasp` binary of this build.
pub fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_glassgrasp"))
}

/// A fresh (removed, not created) scratch folder for the test `name`.
pub fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("gg-bench-{name}-{}", std::process::id()));
    std::fs::remove_dir_all(&d).ok();
    d
}

/// A config shipped in `bench/configs/`.
pub fn config_path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("configs").join(name)
}

/// A JSON file, parsed.
pub fn read(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))).unwrap()
}

/// Runs `glassgrasp bench run --config <config> --out <out>` and returns its results.json,
/// panicking with the run's output when it fails.
pub fn bench_run(config: &Path, out: &Path) -> Value {
    let o = bin().args(["bench", "run", "--config"]).arg(config).arg("--out").arg(out).output().unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "bench run failed:\n{}\n{stderr}", String::from_utf8_lossy(&o.stdout));
    read(&out.join("results.json"))
}

/// The summary row of (method, kind).
pub fn row<'a>(r: &'a Value, method: &str, kind: &str) -> &'a Value {
    r["summary"]["rows"]
        .as_array()
        .unwrap()
        .iter()
        .find(|x| x["method"] == method && x["kind"] == kind)
        .unwrap_or_else(|| panic!("no row {method}/{kind}"))
}

/// The result of `method` in the first scene.
pub fn method<'a>(r: &'a Value, method: &str) -> &'a Value {
    r["scenes"][0]["methods"]
        .as_array()
        .unwrap()
        .iter()
        .find(|m| m["method"] == method)
        .unwrap_or_else(|| panic!("no method {method} in the first scene"))
}

/// The object result of `kind` under `method` in the first scene.
pub fn object<'a>(r: &'a Value, m: &str, kind: &str) -> &'a Value {
    method(r, m)["objects"]
        .as_array()
        .unwrap_or_else(|| panic!("{m} has no objects: {}", method(r, m)))
        .iter()
        .find(|o| o["kind"] == kind)
        .unwrap_or_else(|| panic!("{m} has no object {kind}"))
}

/// The share of the true surface of the object `kind` within 5 mm of a point of `m`'s cloud.
pub fn completeness_5mm(r: &Value, m: &str, kind: &str) -> f64 {
    let rec = &object(r, m, kind)["reconstruction"];
    assert_eq!(rec["thresholds_mm"][1].as_f64().map(|t| t.round()), Some(5.0), "{rec}");
    rec["completeness"][1].as_f64().unwrap_or_else(|| panic!("{m}/{kind}: no completeness: {rec}"))
}
