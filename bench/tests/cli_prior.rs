//! End-to-end checks of `glassgrasp prior train` that need no training: what it refuses.
use std::path::Path;
use std::process::Command;

#[test]
fn prior_train_never_replaces_a_prior_unasked() {
    // A config beside an existing prior: refused before any training, the file untouched.
    let dir = std::env::temp_dir().join(format!("gg-prior-train-{}", std::process::id()));
    std::fs::remove_dir_all(&dir).ok();
    std::fs::create_dir_all(&dir).unwrap();
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let config = dir.join("mug.toml");
    std::fs::copy(root.join("priors/mug.toml"), &config).unwrap();
    let prior = dir.join("mug.prior");
    std::fs::write(&prior, b"a trained prior").unwrap();
    let res = Command::new(env!("CARGO_BIN_EXE_glassgrasp")).args(["prior", "train", "--config"]).arg(&config).output().unwrap();
    let stderr = String::from_utf8_lossy(&res.stderr);
    assert!(!res.status.success());
    assert!(stderr.contains("--force") && stderr.contains("mug.prior"), "{stderr}");
    assert_eq!(std::fs::read(&prior).unwrap(), b"a trained prior");
    // An output folder that does not exist is named before any training too.
    let res = Command::new(env!("CARGO_BIN_EXE_glassgrasp"))
        .args(["prior", "train", "--config"])
        .arg(&config)
        .arg("--out")
        .arg(dir.join("no/such/folder/x.prior"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&res.stderr);
    assert!(!res.status.success() && stderr.contains("not writable"), "{stderr}");
    std::fs::remove_dir_all(&dir).ok();
}
