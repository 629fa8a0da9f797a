//! Build-time facts for the `glassgrasp` binary:
//! - an rpath to the MuJoCo library folder (`MUJOCO_DYNAMIC_LINK_DIR`, set by `.cargo/config.toml`
//!   to `deps/mujoco/lib`), which the binary links through the `twin` crate: a dependency's link
//!   arguments do not reach this package's binaries;
//! - `GLASSGRASP_SOURCE_HASH`: an FNV-1a hash of the workspace's source (every crate's `src/`,
//!   `build.rs` and `Cargo.toml`, the presets and configs compiled in, `Cargo.toml` and
//!   `Cargo.lock`), recorded in `results.json` (shards of one run must share it);
//! - `code_units.rs` in `OUT_DIR`: the hash of every code unit (one top-level module of a
//!   workspace crate, with everything it refers to), which the benchmark's stage keys include, so
//!   that a rebuilt binary redoes exactly the stages whose code changed (`bench::code`);
//! - `GLASSGRASP_REVISION`: the git commit the source was built from (`+dirty` with uncommitted
//!   changes; `unknown` outside a git checkout), recorded in `results.json`.
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The workspace's crates: (crate name, folder, data folders its code compiles in).
const CRATES: [(&str, &str, &[&str]); 6] = [
    ("scenes", "scenes", &["presets"]),
    ("renderer", "renderer", &[]),
    ("pipeline", "pipeline", &[]),
    ("twin", "twin", &["models"]),
    ("gpu", "gpu", &[]),
    ("bench", "bench", &["configs"]),
];
/// Files every unit depends on (the dependency versions), relative to the workspace root.
const WORKSPACE_FILES: [&str; 2] = ["Cargo.toml", "Cargo.lock"];

fn main() {
    println!("cargo::rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    if let Some(dir) = std::env::var_os("MUJOCO_DYNAMIC_LINK_DIR") {
        println!("cargo::rustc-link-arg=-Wl,-rpath,{}", Path::new(&dir).display());
    }
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("bench sits in the workspace").to_path_buf();
    let crates: Vec<Crate> = CRATES.iter().map(|&(name, dir, data)| Crate::scan(&root, name, dir, data)).collect();
    let mut all_files: Vec<PathBuf> = WORKSPACE_FILES.iter().map(|f| root.join(f)).collect();
    for c in &crates {
        all_files.extend(c.root_files.iter().cloned());
        all_files.extend(c.modules.values().flatten().cloned());
    }
    for f in WORKSPACE_FILES {
        println!("cargo::rerun-if-changed={}", root.join(f).display());
    }
    for (_, dir, data) in CRATES {
        let base = root.join(dir);
        for part in ["Cargo.toml", "build.rs", "src"].iter().chain(data.iter()) {
            if base.join(part).exists() {
                println!("cargo::rerun-if-changed={}", base.join(part).display());
            }
        }
    }
    println!("cargo::rustc-env=GLASSGRASP_SOURCE_HASH={}", hash_files(&root, &all_files));
    write_code_units(&root, &crates);
    println!("cargo::rustc-env=GLASSGRASP_REVISION={}", revision(&root));
}

/// One workspace crate: the files shared by all its modules (crate root, manifest, build
/// script, data) and each top-level module's files (`src/<m>.rs` and `src/<m>/`).
struct Crate {
    name: String,
    root_files: Vec<PathBuf>,
    modules: BTreeMap<String, Vec<PathBuf>>,
    /// Items of the crate root: re-exports (`pub use <module>::…`: item → module) and items
    /// defined there (item → empty: the root files, which every unit holds).
    root_items: BTreeMap<String, String>,
}

impl Crate {
    fn scan(root: &Path, name: &str, dir: &str, data: &[&str]) -> Crate {
        let base = root.join(dir);
        let mut root_files = vec![base.join("Cargo.toml")];
        if base.join("build.rs").exists() {
            root_files.push(base.join("build.rs"));
        }
        for d in data {
            collect(&base.join(d), &mut root_files);
        }
        let mut modules: BTreeMap<String, Vec<PathBuf>> = BTreeMap::new();
        let src = base.join("src");
        for entry in std::fs::read_dir(&src).unwrap_or_else(|e| panic!("listing {}: {e}", src.display())) {
            let path = entry.expect("directory entry").path();
            let stem = path.file_stem().and_then(|s| s.to_str()).expect("UTF-8 file names").to_string();
            if path.is_file() && (stem == "lib" || stem == "main") {
                root_files.push(path);
            } else {
                collect(&path, modules.entry(stem).or_default());
            }
        }
        let mut root_items = BTreeMap::new();
        for file in root_files.iter().filter(|f| f.extension().is_some_and(|e| e == "rs") && f.parent() == Some(src.as_path())) {
            let text = std::fs::read_to_string(file).unwrap_or_default();
            for line in text.lines().map(str::trim) {
                if let Some(used) = line.strip_prefix("pub use ") {
                    let (module, rest) = used.split_once("::").unwrap_or((used, ""));
                    for item in rest.split(|c: char| !(c.is_alphanumeric() || c == '_')).filter(|s| !s.is_empty()) {
                        root_items.insert(item.to_string(), module.to_string());
                    }
                    continue;
                }
                let words: Vec<&str> = line.split(|c: char| !(c.is_alphanumeric() || c == '_' || c == '!')).collect();
                let kinds = ["fn", "struct", "enum", "const", "static", "type", "trait", "macro_rules!"];
                if let Some(k) = words.iter().position(|w| kinds.contains(w))
                    && let Some(item) = words.get(k + 1).filter(|w| !w.is_empty())
                {
                    root_items.entry(item.to_string()).or_insert_with(String::new);
                }
            }
        }
        Crate { name: name.to_string(), root_files, modules, root_items }
    }

    /// The modules a reference `<crate>::<ident>` names: the module, the module an item is
    /// re-exported from, none for an item of the root, or (unresolved) every module.
    fn resolve(&self, ident: &str) -> Vec<String> {
        if self.modules.contains_key(ident) {
            vec![ident.to_string()]
        } else if let Some(m) = self.root_items.get(ident) {
            if m.is_empty() { Vec::new() } else { vec![m.clone()] }
        } else {
            self.modules.keys().cloned().collect()
        }
    }
}

/// The units `crate::module` one module's files refer to: `crate::x` and `<workspace crate>::x`
/// paths, `{…}` groups included, outside `//` comments (a `//` inside a string ends the line
/// early) and before a file's `#[cfg(test)]` (its unit tests, not built into the binary).
/// `super::` stays inside the module (the crate roots declare only modules and items).
fn references(crates: &[Crate], own: &Crate, files: &[PathBuf]) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    for f in files.iter().filter(|f| f.extension().is_some_and(|e| e == "rs")) {
        // Comments (doc links included) and the unit tests at a file's end are not references.
        let text: String = std::fs::read_to_string(f)
            .unwrap_or_default()
            .lines()
            .take_while(|l| l.trim() != "#[cfg(test)]")
            .map(|l| l.split_once("//").map_or(l, |(code, _)| code))
            .collect::<Vec<_>>()
            .join("\n");
        let bytes = text.as_bytes();
        let is_ident = |b: u8| b.is_ascii_alphanumeric() || b == b'_';
        let mut i = 0;
        while let Some(at) = text[i..].find("::").map(|k| k + i) {
            i = at + 2;
            let start = (0..at).rev().find(|&k| !is_ident(bytes[k])).map_or(0, |k| k + 1);
            let head = &text[start..at];
            let target = match head {
                "crate" => Some(own),
                _ => crates.iter().find(|c| c.name == head),
            };
            let Some(target) = target else { continue };
            for ident in path_heads(&text[i..]) {
                for m in target.resolve(&ident) {
                    out.insert(format!("{}::{m}", target.name));
                }
            }
        }
    }
    out
}

/// The first identifiers after a `::`: one, or each item of a `{…}` group.
fn path_heads(rest: &str) -> Vec<String> {
    let ident = |s: &str| s.trim_start().chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect::<String>();
    let Some(group) = rest.strip_prefix('{') else { return vec![ident(rest)].into_iter().filter(|s| !s.is_empty()).collect() };
    let (mut depth, mut items, mut item) = (0, Vec::new(), String::new());
    for c in group.chars() {
        match c {
            '{' => depth += 1,
            '}' if depth == 0 => break,
            '}' => depth -= 1,
            ',' if depth == 0 => items.push(std::mem::take(&mut item)),
            _ => item.push(c),
        }
    }
    items.push(item);
    items.iter().map(|s| ident(s)).filter(|s| !s.is_empty() && s != "self").collect()
}

/// Writes `OUT_DIR/code_units.rs`: per unit `crate::module` (and per crate, `crate`: all its
/// modules), the hash of its files and those of every unit it refers to, transitively, and the
/// list of those units.
fn write_code_units(root: &Path, crates: &[Crate]) {
    let mut edges: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for c in crates {
        for (m, files) in &c.modules {
            edges.insert(format!("{}::{m}", c.name), references(crates, c, files));
        }
        edges.insert(c.name.clone(), c.modules.keys().map(|m| format!("{}::{m}", c.name)).collect());
    }
    let files_of = |unit: &str| -> Vec<PathBuf> {
        let (krate, module) = unit.split_once("::").unwrap_or((unit, ""));
        let c = crates.iter().find(|c| c.name == krate).expect("a workspace crate");
        let mut files = c.root_files.clone();
        if let Some(m) = c.modules.get(module) {
            files.extend(m.iter().cloned());
        }
        files
    };
    let mut out = String::from(
        "/// Every code unit: (name, hash of its files and of the units it refers to, those units).\npub const CODE_UNITS: &[(&str, &str, &[&str])] = &[\n",
    );
    for unit in edges.keys() {
        let mut closure = BTreeSet::from([unit.clone()]);
        let mut todo = vec![unit.clone()];
        while let Some(u) = todo.pop() {
            for v in edges.get(&u).into_iter().flatten() {
                if closure.insert(v.clone()) {
                    todo.push(v.clone());
                }
            }
        }
        let mut files: Vec<PathBuf> = WORKSPACE_FILES.iter().map(|f| root.join(f)).collect();
        for u in &closure {
            files.extend(files_of(u));
        }
        files.sort();
        files.dedup();
        let list: Vec<String> = closure.iter().map(|u| format!("{u:?}")).collect();
        out += &format!("    ({unit:?}, {:?}, &[{}]),\n", hash_files(root, &files), list.join(", "));
    }
    out += "];\n";
    let path = Path::new(&std::env::var("OUT_DIR").expect("cargo sets OUT_DIR")).join("code_units.rs");
    std::fs::write(&path, out).unwrap_or_else(|e| panic!("writing {}: {e}", path.display()));
}

/// FNV-1a 64-bit hash (hex) of the files' paths (relative to `root`) and contents, in order.
fn hash_files(root: &Path, files: &[PathBuf]) -> String {
    let mut files = files.to_vec();
    files.sort();
    let mut hash = 0xcbf2_9ce4_8422_2325u64;
    let mut feed = |bytes: &[u8]| {
        for &b in bytes {
            hash = (hash ^ b as u64).wrapping_mul(0x100_0000_01b3);
        }
    };
    for f in &files {
        feed(f.strip_prefix(root).unwrap_or(f).to_string_lossy().as_bytes());
        feed(&[0]);
        if f.exists() {
            feed(&std::fs::read(f).unwrap_or_else(|e| panic!("reading {}: {e}", f.display())));
        }
    }
    format!("{hash:016x}")
}

/// Every file under `path` (or `path` itself), if it exists.
fn collect(path: &Path, out: &mut Vec<PathBuf>) {
    if path.is_dir() {
        for entry in std::fs::read_dir(path).unwrap_or_else(|e| panic!("listing {}: {e}", path.display())) {
            collect(&entry.expect("directory entry").path(), out);
        }
    } else if path.exists() {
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
