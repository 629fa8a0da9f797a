//! `glassgrasp bench`: the end-to-end benchmark.
//!
//! - `bench run --config <toml> --out <dir> [--jobs N] [--shard i/n] [--force]`: every scene of
//!   the config (or the shard's slice of them) through every method; writes `results.json`
//!   (`results-shard-<i>-of-<n>.json` for a shard), `report.md` and `report.html` into `--out`.
//! - `bench compare <a/results.json> <b/results.json> [--tolerance <figure>=<value>]…
//!   [--fail-on-regression]`: each figure has its own tolerance in its unit.
//! - `bench merge --out <dir> <results.json>…`: shards of one config into one results file and report.
//! - `bench report --results <results.json>`: rewrites the report beside a results file.
use crate::config::BenchConfig;
use crate::results::{self, Results};
use anyhow::{Context, bail};
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

/// Arguments of `glassgrasp bench`.
#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    command: Sub,
}

#[derive(clap::Subcommand)]
enum Sub {
    /// Run a benchmark config.
    Run(RunArgs),
    /// Print what changed between two results files (for CI regression checks).
    Compare(CompareArgs),
    /// Merge the results of the shards of one config.
    Merge(MergeArgs),
    /// Rewrite report.md and report.html from a results file.
    Report(ReportArgs),
}

#[derive(clap::Args)]
struct RunArgs {
    /// Benchmark config (TOML), e.g. bench/configs/default.toml.
    #[arg(long)]
    config: PathBuf,
    /// Run folder: stage outputs (cached), results and report.
    #[arg(long)]
    out: PathBuf,
    /// Scenes run in parallel (each stage also uses every core).
    #[arg(long, default_value_t = 1)]
    jobs: usize,
    /// Run only scenes k with k mod n = i, as `i/n` (0 ≤ i < n).
    #[arg(long)]
    shard: Option<String>,
    /// Redo every stage even when its cached output is current.
    #[arg(long)]
    force: bool,
    /// Exit with an error when any stage of any method failed (they are always recorded in the
    /// results and the report).
    #[arg(long)]
    strict: bool,
}

#[derive(clap::Args)]
struct CompareArgs {
    /// The reference results.
    before: PathBuf,
    /// The new results.
    after: PathBuf,
    /// A figure's tolerance, `<figure>=<value>` in the figure's unit (repeatable), e.g.
    /// `success_rate=0.03` (a share) or `chamfer_mm=1` (mm): a change for the worse within it is no
    /// regression. Defaults: 0.05 for shares and scores, 0.5 mm for Chamfer, 1 mm for centre error.
    #[arg(long)]
    tolerance: Vec<String>,
    /// Exit with status 1 when any figure regressed.
    #[arg(long)]
    fail_on_regression: bool,
}

#[derive(clap::Args)]
struct MergeArgs {
    /// Output folder of the merged results.json and report.
    #[arg(long)]
    out: PathBuf,
    /// Results files of the shards.
    #[arg(required = true)]
    inputs: Vec<PathBuf>,
}

#[derive(clap::Args)]
struct ReportArgs {
    /// A results.json; the report is written beside it.
    #[arg(long)]
    results: PathBuf,
}

/// Runs the subcommand.
pub fn run(args: Args) -> anyhow::Result<()> {
    match args.command {
        Sub::Run(a) => run_config(a),
        Sub::Compare(a) => compare(a),
        Sub::Merge(a) => merge(a),
        Sub::Report(a) => {
            let r = Results::load(&a.results)?;
            let dir = a.results.parent().unwrap_or(Path::new("."));
            crate::report::write(dir, &r)?;
            println!("wrote {} and {}", dir.join("report.md").display(), dir.join("report.html").display());
            Ok(())
        }
    }
}

/// Parses `i/n`.
pub fn parse_shard(s: &str) -> anyhow::Result<(usize, usize)> {
    let (i, n) = s.split_once('/').with_context(|| format!("--shard {s:?} is not of the form i/n"))?;
    let i: usize = i.trim().parse().with_context(|| format!("--shard {s:?}: {i:?} is not a number"))?;
    let n: usize = n.trim().parse().with_context(|| format!("--shard {s:?}: {n:?} is not a number"))?;
    if n == 0 || i >= n {
        bail!("--shard {s:?}: need 0 ≤ i < n");
    }
    Ok((i, n))
}

fn run_config(a: RunArgs) -> anyhow::Result<()> {
    let t0 = Instant::now();
    let config = BenchConfig::load(&a.config)?;
    let (shard_i, shard_n) = match &a.shard {
        Some(s) => parse_shard(s)?,
        None => (0, 1),
    };
    if a.jobs == 0 {
        bail!("--jobs must be at least 1");
    }
    let all = config.scene_list();
    let mine: Vec<(String, u64)> =
        all.iter().enumerate().filter(|(k, _)| k % shard_n == shard_i).map(|(_, s)| s.clone()).collect();
    if mine.is_empty() {
        // A job array larger than the scene list: this shard's results are empty, not an error.
        eprintln!(
            "note: shard {shard_i}/{shard_n} of config {} holds no scene (the config has {}): writing empty results",
            config.name,
            all.len()
        );
    }
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let _lock = RunLock::acquire(&a.out)?;
    let config_text = serde_json::to_string_pretty(&config)?;
    scenes::mesh::write_atomic(&a.out.join("config.json"), config_text.as_bytes())?;
    eprintln!(
        "bench `{}`: {} of {} scenes (shard {shard_i}/{shard_n}), methods {}, {} job(s), {} threads",
        config.name,
        mine.len(),
        all.len(),
        config.methods.iter().map(|m| m.name()).collect::<Vec<_>>().join(", "),
        a.jobs,
        rayon::current_num_threads()
    );
    let next = AtomicUsize::new(0);
    let done: Mutex<Vec<(usize, results::SceneResult)>> = Mutex::new(Vec::new());
    std::thread::scope(|s| {
        for _ in 0..a.jobs.min(mine.len()) {
            s.spawn(|| {
                loop {
                    let k = next.fetch_add(1, Ordering::SeqCst);
                    let Some((preset, seed)) = mine.get(k) else { break };
                    let r = crate::driver::run_scene(&config, &a.out, preset, *seed, a.force);
                    done.lock().unwrap_or_else(|e| e.into_inner()).push((k, r));
                }
            });
        }
    });
    let mut scenes = done.into_inner().unwrap_or_else(|e| e.into_inner());
    scenes.sort_by_key(|(k, _)| *k);
    let scenes: Vec<results::SceneResult> = scenes.into_iter().map(|(_, r)| r).collect();
    let summary = results::summarise_scenes(&config.method_names(), &scenes);
    let peak_memory_mb = scenes.iter().map(|s| s.peak_memory_mb).fold(crate::cache::peak_memory_mb(), f64::max);
    let res = Results {
        schema_version: results::SCHEMA_VERSION,
        glassgrasp_version: env!("CARGO_PKG_VERSION").into(),
        revision: env!("GLASSGRASP_REVISION").into(),
        source_hash: crate::code::SOURCE_HASH.into(),
        units: results::units(),
        config_hash: crate::cache::key_of(&config.identity()?),
        config,
        shards: vec![format!("{shard_i}/{shard_n}")],
        threads: rayon::current_num_threads(),
        wall_s: t0.elapsed().as_secs_f64(),
        peak_memory_mb,
        scenes,
        summary,
    };
    let name = if shard_n == 1 { "results.json".to_string() } else { format!("results-shard-{shard_i}-of-{shard_n}.json") };
    let path = a.out.join(&name);
    res.save(&path)?;
    crate::report::write(&a.out, &res)?;
    print!("{}", crate::report::tables_text(&res));
    println!("wrote {}, {} and {}", path.display(), a.out.join("report.md").display(), a.out.join("report.html").display());
    let failures = res.failures();
    if !failures.is_empty() {
        let msg = format!("{} stage failure(s), recorded in the results:\n  {}", failures.len(), failures.join("\n  "));
        if a.strict {
            bail!("{msg}");
        }
        eprintln!("warning: {msg}");
    }
    Ok(())
}

fn compare(a: CompareArgs) -> anyhow::Result<()> {
    let before = results::ComparedResults::load(&a.before)?;
    let after = results::ComparedResults::load(&a.after)?;
    if before.config_hash != after.config_hash {
        println!(
            "note: the configs differ ({} {} vs {} {}); rows are compared by method and kind",
            before.config_name, before.config_hash, after.config_name, after.config_hash
        );
    }
    let tolerances = results::tolerances(&a.tolerance)?;
    let changes = results::compare(&before.summary, &after.summary, &tolerances);
    let fmt = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{x:.4}"));
    if changes.is_empty() {
        println!("no figure changed");
    }
    for c in &changes {
        println!(
            "{:<28} {:<18} {:>10} → {:>10}{}",
            c.row,
            c.figure,
            fmt(c.before),
            fmt(c.after),
            if c.regression { "   REGRESSION" } else { "" }
        );
    }
    let regressions = changes.iter().filter(|c| c.regression).count();
    let used: Vec<String> = results::FIGURES.iter().map(|f| format!("{} {} {}", f.name, tolerances[f.name], f.unit)).collect();
    println!("{} changes, {regressions} regressions (tolerances: {})", changes.len(), used.join(", "));
    if a.fail_on_regression && regressions > 0 {
        bail!("{regressions} figure(s) regressed beyond their tolerance");
    }
    Ok(())
}

fn merge(a: MergeArgs) -> anyhow::Result<()> {
    let parts = a.inputs.iter().map(|p| Ok((p.display().to_string(), Results::load(p)?))).collect::<anyhow::Result<Vec<_>>>()?;
    let merged = Results::merge(parts)?;
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    // The scene folders (figures) of each shard, where the shard's run folder is at hand.
    for input in &a.inputs {
        let from = input.parent().unwrap_or(Path::new(".")).join("scenes");
        let to = a.out.join("scenes");
        if from.is_dir() && from.canonicalize().ok() != to.canonicalize().ok() {
            copy_figures(&from, &to)?;
        }
    }
    let path = a.out.join("results.json");
    merged.save(&path)?;
    crate::report::write(&a.out, &merged)?;
    print!("{}", crate::report::tables_text(&merged));
    println!(
        "merged {} files ({} scenes, shards {}) into {}",
        a.inputs.len(),
        merged.scenes.len(),
        merged.shards.join(", "),
        path.display()
    );
    Ok(())
}

/// Copies `<scene>/figures/*` of every scene folder under `from` to the same place under `to`.
fn copy_figures(from: &Path, to: &Path) -> anyhow::Result<()> {
    for entry in std::fs::read_dir(from).with_context(|| format!("reading {}", from.display()))? {
        let scene = entry?.path();
        let figs = scene.join("figures");
        let Some(name) = scene.file_name() else { continue };
        if !figs.is_dir() {
            continue;
        }
        let dest = to.join(name).join("figures");
        std::fs::create_dir_all(&dest)?;
        for f in std::fs::read_dir(&figs)? {
            let f = f?.path();
            if let Some(n) = f.file_name() {
                std::fs::copy(&f, dest.join(n)).with_context(|| format!("copying {}", f.display()))?;
            }
        }
    }
    Ok(())
}

/// The lock of a run folder: `<out>/run.lock` names the process (pid and host) whose run writes
/// into it; removed when the run ends. A second run into the same folder is refused while that
/// process lives; a lock left by a process of this host that no longer runs (killed) is taken over.
struct RunLock {
    path: PathBuf,
}

/// This machine's host name (`unknown` where the system does not say).
fn host_name() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .or_else(|_| std::fs::read_to_string("/etc/hostname"))
        .map(|s| s.trim().to_string())
        .ok()
        .filter(|s| !s.is_empty())
        .unwrap_or_else(|| "unknown".into())
}

impl RunLock {
    /// Takes the lock of `out`, or says which run holds it.
    fn acquire(out: &Path) -> anyhow::Result<RunLock> {
        use std::io::Write;
        let path = out.join("run.lock");
        let host = host_name();
        let mine = format!("pid {} host {host}\n", std::process::id());
        for _ in 0..2 {
            match std::fs::OpenOptions::new().write(true).create_new(true).open(&path) {
                Ok(mut f) => {
                    f.write_all(mine.as_bytes()).with_context(|| format!("writing {}", path.display()))?;
                    return Ok(RunLock { path });
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                    let text = std::fs::read_to_string(&path).unwrap_or_default();
                    let words: Vec<&str> = text.split_whitespace().collect();
                    let (pid, holder) = match words.as_slice() {
                        ["pid", pid, "host", h] => (pid.parse::<u32>().ok(), *h),
                        _ => (None, ""),
                    };
                    // Only a process of this host can be known to be gone (Linux: no /proc/<pid>).
                    let gone = holder == host
                        && Path::new("/proc/self").exists()
                        && pid.is_some_and(|p| !Path::new(&format!("/proc/{p}")).exists());
                    if !gone {
                        bail!(
                            "{} is in use by another benchmark run ({}): two runs must not write one --out. Wait for it to end or choose another --out; if that run is gone (e.g. its machine crashed), delete {}",
                            out.display(),
                            if text.trim().is_empty() { "lock file without owner".to_string() } else { text.trim().to_string() },
                            path.display()
                        );
                    }
                    eprintln!("note: taking over {}, left by {} which no longer runs", path.display(), text.trim());
                    std::fs::remove_file(&path).with_context(|| format!("removing the stale lock {}", path.display()))?;
                }
                Err(e) => return Err(e).with_context(|| format!("creating the lock {}", path.display())),
            }
        }
        bail!("{}: another run took the lock while this one replaced a stale one", path.display())
    }
}

impl Drop for RunLock {
    fn drop(&mut self) {
        std::fs::remove_file(&self.path).ok();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn shards_parse_and_bad_ones_are_named() {
        assert_eq!(parse_shard("1/4").unwrap(), (1, 4));
        for bad in ["4/4", "1", "a/2", "0/0"] {
            assert!(parse_shard(bad).unwrap_err().to_string().contains(bad), "{bad}");
        }
    }

    #[test]
    fn a_run_folder_is_locked_while_its_run_lives_and_a_dead_runs_lock_is_taken_over() {
        let out = std::env::temp_dir().join(format!("gg-lock-{}", std::process::id()));
        std::fs::create_dir_all(&out).unwrap();
        let lock = RunLock::acquire(&out).unwrap();
        let e = RunLock::acquire(&out).err().expect("a second run is refused").to_string();
        assert!(e.contains(&format!("pid {}", std::process::id())) && e.contains("run.lock"), "{e}");
        drop(lock);
        assert!(!out.join("run.lock").exists(), "removed when the run ends");
        // A pid that cannot be running (beyond Linux's pid_max of 2^22) on this host: stale.
        std::fs::write(out.join("run.lock"), format!("pid 4294967295 host {}\n", host_name())).unwrap();
        let lock = RunLock::acquire(&out).expect("a dead run's lock is taken over");
        drop(lock);
        // The same pid on another host cannot be checked: refused.
        std::fs::write(out.join("run.lock"), "pid 4294967295 host elsewhere\n").unwrap();
        assert!(RunLock::acquire(&out).is_err());
        std::fs::remove_dir_all(out).ok();
    }
}
