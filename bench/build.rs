//! Build-time facts for the `glassgrasp` binary:
//! - an rpath to the MuJoCo library folder (`MUJOCO_DYNAMIC_LINK_DIR`, set by `.cargo/config.toml`
//!   to `deps/mujoco/lib`), which the binary links through the `twin` crate: a dependency's link
//!   arguments do not reach this package's binaries;
//! - `GLASSGRASP_SOURCE_HASH`: an FNV-1a hash of the workspace's source (every crate's `src/`,
//!   `build.rs` and `Cargo.toml`, the presets and configs compiled in, `Cargo.toml` and
//!   `Cargo.lock`), which every benchmark stage key includes, so that a changed binary redoes its
//!   stages instead of trusting outputs an older one cached;
//! - `GLASSGRASP_REVISION`: the git commit the source was built from (`+dirty` with uncommitted
//!   changes; `unknown` outside a git checkout), recorded in `results.json`.
use std::path::{Path, PathBuf};

/// Workspace paths the binary's behaviour depends on, relative to the workspace root.
const SOURCES: [&str; 16] = [
    "Cargo.toml",
    "Cargo.lock",
    "scenes/Cargo.toml",
    "scenes/src",
    "scenes/presets",
    "renderer/Cargo.toml",
    "renderer/src",
    "pipeline/Cargo.toml",
    "pipeline/src",
    "twin/Cargo.toml",
    "twin/src",
    "twin/build.rs",
    "bench/Cargo.toml",
    "bench/src",
    "bench/build.rs",
    "bench/configs",
];

fn main() {
    println!("cargo::rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    if let Some(dir) = std::env::var_os("MUJOCO_DYNAMIC_LINK_DIR") {
        println!("cargo::rustc-link-arg=-Wl,-rpath,{}", Path::new(&dir).display());
    }
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("bench sits in the workspace").to_path_buf();
    let mut files = Vec::new();
    for rel in SOURCES {
        let path = root.join(rel);
        if path.exists() {
            println!("cargo::rerun-if-changed={}", path.display());
            collect(&path, &mut files);
        }
    }
    files.sort();
    let mut hash = 0xcbf2_9ce4_8422_2325u64;
    let mut feed = |bytes: &[u8]| {
        for &b in bytes {
            hash = (hash ^ b as u64).wrapping_mul(0x100_0000_01b3);
        }
    };
    for f in &files {
        feed(f.strip_prefix(&root).unwrap_or(f).to_string_lossy().as_bytes());
        feed(&[0]);
        feed(&std::fs::read(f).unwrap_or_else(|e| panic!("reading {}: {e}", f.display())));
    }
    println!("cargo::rustc-env=GLASSGRASP_SOURCE_HASH={hash:016x}");
    println!("cargo::rustc-env=GLASSGRASP_REVISION={}", revision(&root));
}

/// Every file under `path` (or `path` itself).
fn collect(path: &Path, out: &mut Vec<PathBuf>) {
    if path.is_dir() {
        for entry in std::fs::read_dir(path).unwrap_or_else(|e| panic!("listing {}: {e}", path.display())) {
            collect(&entry.expect("directory entry").path(), out);
        }
    } else {
        out.push(path.to_path_buf());
    }
}

/// `git rev-parse --short=12 HEAD`, with `+dirty` where tracked files differ from it.
fn revision(root: &Path) -> String {
    let git = |args: &[&str]| {
        std::process::Command::new("git")
            .arg("-C")
            .arg(root)
            .args(args)
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
    };
    let Some(commit) = git(&["rev-parse", "--short=12", "HEAD"]) else { return "unknown".into() };
    // A new commit or checkout changes HEAD or the branch it names: rebuild to record it.
    let branch = git(&["symbolic-ref", "-q", "HEAD"]);
    for r in std::iter::once("HEAD".to_string()).chain(branch) {
        // (A missing path would rerun this script on every build: packed refs are left out.)
        if let Some(path) = git(&["rev-parse", "--git-path", &r]).map(|p| root.join(p)).filter(|p| p.exists()) {
            println!("cargo::rerun-if-changed={}", path.display());
        }
    }
    let dirty = git(&["status", "--porcelain", "--untracked-files=no"]).is_some_and(|s| !s.is_empty());
    if dirty { format!("{commit}+dirty") } else { commit }
}
