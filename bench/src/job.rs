//! One scene's run of the benchmark: its folder, its stages, their times and what was reused.
//!
//! A stage is cached by [`cache::run_stage`] under a key made of its name, the code units it runs
//! ([`crate::code`]), and its inputs: the keys of the stages it reads (so a redone stage redoes
//! those after it) and every parameter it gets (the command lines it runs). The orchestration
//! (driver, chain, sources) is not in the key: it decides what runs, with which parameters.
use crate::cache;
use crate::code::CodeVersions;
use crate::config::BenchConfig;
use anyhow::Context;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// One scene's run: its folder, the config and the stage times.
pub struct SceneJob<'a> {
    /// The benchmark config.
    pub config: &'a BenchConfig,
    /// `<out>/scenes/<key>`.
    pub dir: PathBuf,
    /// The scene key (`<preset>-<seed>`), which prefixes the progress lines.
    pub label: String,
    force: bool,
    code: CodeVersions,
    /// Wall time of every stage that ran or was reused (by stage name), s.
    pub stage_s: BTreeMap<String, f64>,
    /// The stages whose output an earlier run left and this one reused.
    pub cached: Vec<String>,
    /// Peak resident memory over the stages, MB.
    pub peak_memory_mb: f64,
}

impl<'a> SceneJob<'a> {
    /// A job for scene `key` under `out`; `force` redoes every stage.
    pub fn new(config: &'a BenchConfig, out: &Path, key: &str, force: bool) -> Self {
        SceneJob {
            config,
            dir: crate::layout::scene_dir(out, key),
            label: key.to_string(),
            force,
            code: CodeVersions::built(),
            stage_s: BTreeMap::new(),
            cached: Vec::new(),
            peak_memory_mb: 0.0,
        }
    }

    /// The job with other code versions than the binary's (what a rebuild after an edit would
    /// see: [`CodeVersions::with_change`]).
    pub fn with_code(mut self, code: CodeVersions) -> Self {
        self.code = code;
        self
    }

    /// Runs `produce` as stage `name` (folder `self.dir/name`) unless its output for this `code`
    /// (units, [`crate::code`]) and these `inputs` is cached; returns the stage's key, which the
    /// stages after it chain.
    pub fn stage(
        &mut self,
        name: &str,
        code: &[&str],
        inputs: &str,
        produce: impl FnOnce(&Path) -> anyhow::Result<()>,
    ) -> anyhow::Result<String> {
        let key = cache::key_of(&format!("{name}|{}|{inputs}", self.code.key_of(code)?));
        let dir = self.dir.join(name);
        eprintln!("[{}] {name} …", self.label);
        let run = cache::run_stage(&dir, name, &key, self.force, produce)?;
        let how = if run.ran { "done" } else { "cached, when it ran" };
        eprintln!("[{}] {name}: {how} ({:.1} s)", self.label, run.seconds);
        // A stage this run already ran (nerf+prior shares nerf's cloud and segment stages) is not
        // a reuse of an earlier run's output.
        let earlier_in_this_run = self.stage_s.insert(name.to_string(), run.seconds).is_some();
        self.peak_memory_mb = self.peak_memory_mb.max(run.peak_memory_mb);
        if !run.ran && !earlier_in_this_run {
            self.cached.push(name.to_string());
        }
        Ok(key)
    }

    /// Runs `glassgrasp` command lines as stage `name` (of `code`, see [`SceneJob::stage`]):
    /// `{dir}` in an argument is the stage folder. The lines are part of the stage's inputs.
    pub fn commands(&mut self, name: &str, code: &[&str], inputs: &str, lines: &[Vec<String>]) -> anyhow::Result<String> {
        let all: Vec<String> = lines.iter().map(|l| l.join(" ")).collect();
        self.stage(name, code, &format!("{inputs}|{}", all.join("|")), |dir| lines.iter().try_for_each(|line| run_in(line, dir)))
    }
}

/// Runs the `glassgrasp` command line `line` with `{dir}` in its arguments replaced by `dir`
/// (a stage folder).
pub fn run_in(line: &[String], dir: &Path) -> anyhow::Result<()> {
    let d = path_arg(dir)?;
    crate::run_cli(&line.iter().map(|a| a.replace("{dir}", &d)).collect::<Vec<_>>())
}

/// A path as a command-line argument (an error names a path that is not UTF-8).
pub fn path_arg(p: &Path) -> anyhow::Result<String> {
    p.to_str().map(str::to_string).with_context(|| format!("path {} is not UTF-8", p.display()))
}

/// A command line from string slices.
pub fn args(a: &[&str]) -> Vec<String> {
    a.iter().map(|s| s.to_string()).collect()
}
