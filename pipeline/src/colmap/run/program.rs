//! The `colmap` program: the install hint, probing its version and CUDA, running one subcommand
//! with its log, and reading the logs.
use super::{Progress, StepReport};
use crate::error::{PipelineError, Result};
use std::ffi::OsString;
use std::fs::File;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Instant;

/// How to install COLMAP, for error messages.
pub const INSTALL_HINT: &str =
    "install COLMAP with `apt-get install colmap` (Debian/Ubuntu, or run scripts/install-colmap.sh), or give the program's path";

/// What the installed `colmap` is.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ColmapInfo {
    /// The version it prints, e.g. `3.8`.
    pub version: String,
    /// Whether it was built with CUDA (needed for `patch_match_stereo`).
    pub cuda: bool,
}

impl ColmapInfo {
    /// Parses the banner `colmap help` prints, e.g.
    /// `COLMAP 3.8 -- Structure-from-Motion and Multi-View Stereo\n (Commit … without CUDA)`.
    pub fn from_banner(banner: &str) -> Option<Self> {
        let line = banner.lines().find(|l| l.trim_start().starts_with("COLMAP "))?;
        let version = line.trim_start()["COLMAP ".len()..].split_whitespace().next()?.to_string();
        let cuda = banner.contains("with CUDA") && !banner.contains("without CUDA");
        Some(ColmapInfo { version, cuda })
    }
}

/// Runs `<program> help` and reads its version and whether it has CUDA. A program that cannot be
/// started is [`PipelineError::ToolMissing`] with [`INSTALL_HINT`].
pub fn probe(program: &Path) -> Result<ColmapInfo> {
    let output = Command::new(program).arg("help").stdin(Stdio::null()).output().map_err(|e| missing(program, &e))?;
    let text = format!("{}{}", String::from_utf8_lossy(&output.stdout), String::from_utf8_lossy(&output.stderr));
    ColmapInfo::from_banner(&text).ok_or_else(|| PipelineError::ToolFailed {
        program: program.display().to_string(),
        step: "help".into(),
        status: format!("{}, and its output has no `COLMAP <version>` banner", output.status),
        log: PathBuf::new(),
        tail: tail_lines(&text, 20),
    })
}

/// For tests that need COLMAP: whether `colmap` on PATH answers [`probe`]. Where it does not,
/// prints a `SKIPPED <test>` line and returns false, unless `GLASSGRASP_REQUIRE_COLMAP=1` (set by
/// `scripts/test.sh`, which installs COLMAP), where it panics: CI must not skip.
pub fn present_for_test(test: &str) -> bool {
    match probe(Path::new("colmap")) {
        Ok(_) => true,
        Err(e) if std::env::var("GLASSGRASP_REQUIRE_COLMAP").is_ok_and(|v| v == "1") => {
            panic!("{test}: GLASSGRASP_REQUIRE_COLMAP=1 but COLMAP is not usable: {e}")
        }
        Err(e) => {
            eprintln!("SKIPPED {test}: {e}");
            false
        }
    }
}

fn missing(program: &Path, e: &std::io::Error) -> PipelineError {
    PipelineError::ToolMissing { program: program.display().to_string(), reason: e.to_string(), install: INSTALL_HINT.into() }
}

pub(super) struct Runner<'a> {
    pub(super) program: &'a Path,
    pub(super) logs: &'a Path,
    pub(super) steps: Vec<StepReport>,
    pub(super) total: usize,
    pub(super) progress: &'a mut dyn FnMut(Progress),
}

impl Runner<'_> {
    /// Runs `colmap <step> <args>` with its stdout and stderr in `<logs>/<step>.log`; returns the log.
    pub(super) fn step(&mut self, step: &str, args: &[OsString], seed: u64) -> Result<PathBuf> {
        (self.progress)(Progress::Start { index: self.steps.len() + 1, total: self.total, step: step.into() });
        let log = self.logs.join(format!("{step}.log"));
        let mut file = File::create(&log).map_err(|e| PipelineError::io(&log, e))?;
        let mut all: Vec<OsString> =
            vec![step.into(), "--log_to_stderr".into(), "1".into(), "--random_seed".into(), seed.to_string().into()];
        all.extend_from_slice(args);
        let line: Vec<String> = std::iter::once(self.program.display().to_string())
            .chain(all.iter().map(|a| a.to_string_lossy().into_owned()))
            .collect();
        writeln!(file, "$ {}\n", line.join(" ")).map_err(|e| PipelineError::io(&log, e))?;
        let stderr = file.try_clone().map_err(|e| PipelineError::io(&log, e))?;
        let started = Instant::now();
        let status = Command::new(self.program)
            .args(&all)
            .stdin(Stdio::null())
            .stdout(Stdio::from(file))
            .stderr(Stdio::from(stderr))
            .status()
            .map_err(|e| missing(self.program, &e))?;
        let seconds = started.elapsed().as_secs_f64();
        if !status.success() {
            return Err(PipelineError::ToolFailed {
                program: self.program.display().to_string(),
                step: step.into(),
                status: status.to_string(),
                log: log.clone(),
                tail: read_tail(&log, 20),
            });
        }
        (self.progress)(Progress::Done { step: step.into(), seconds });
        self.steps.push(StepReport { step: step.into(), seconds, log: log.clone() });
        Ok(log)
    }
}

/// True when a failed `point_triangulator` log shows COLMAP 3.8's abort in bundle adjustment after
/// triangulating no point at all.
pub(super) fn triangulated_nothing(log: &Path) -> bool {
    let Ok(text) = std::fs::read_to_string(log) else { return false };
    let counts: Vec<&str> = text
        .lines()
        .filter_map(|l| l.trim().strip_prefix("=> Triangulated "))
        .filter_map(|r| r.split_whitespace().next())
        .collect();
    text.contains("Check failed: bundle_adjuster.Solve") && !counts.is_empty() && counts.iter().all(|c| *c == "0")
}

pub(super) fn remove_if_present(path: &Path) -> Result<()> {
    let result = if path.is_dir() { std::fs::remove_dir_all(path) } else { std::fs::remove_file(path) };
    match result {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(PipelineError::io(path, e)),
        _ => Ok(()),
    }
}

pub(super) fn read_tail(log: &Path, n: usize) -> String {
    match std::fs::read(log) {
        Ok(bytes) => tail_lines(&String::from_utf8_lossy(&bytes), n),
        Err(e) => format!("(log {} unreadable: {e})", log.display()),
    }
}

/// The last `n` non-empty lines of `text`.
fn tail_lines(text: &str, n: usize) -> String {
    let lines: Vec<&str> = text.lines().filter(|l| !l.trim().is_empty()).collect();
    lines[lines.len().saturating_sub(n)..].join("\n")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn banner_gives_version_and_cuda() {
        let cpu =
            "COLMAP 3.8 -- Structure-from-Motion and Multi-View Stereo\n              (Commit Unknown on Unknown without CUDA)\n";
        assert_eq!(ColmapInfo::from_banner(cpu), Some(ColmapInfo { version: "3.8".into(), cuda: false }));
        let gpu = "COLMAP 3.9.1 -- Structure-from-Motion and Multi-View Stereo\n(Commit 0d4a2f9 on 2024-01-01 with CUDA)";
        assert_eq!(ColmapInfo::from_banner(gpu), Some(ColmapInfo { version: "3.9.1".into(), cuda: true }));
        assert_eq!(ColmapInfo::from_banner("usage: something else"), None);
    }

    #[test]
    fn an_abort_after_triangulating_nothing_is_recognised() {
        let dir = std::env::temp_dir().join(format!("gg-colmap-trilog-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let log = dir.join("point_triangulator.log");
        // Lines as COLMAP 3.8 prints them when no match survives triangulation.
        let empty = "Triangulating image #1 (0)\n  => Image sees 0 / 0 points\n  => Triangulated 0 points\n\
                     Triangulating image #3 (2)\n  => Image sees 0 / 25 points\n  => Triangulated 0 points\n\
                     F20261213 12:31:12.352484   988 sfm.cc:473] Check failed: bundle_adjuster.Solve(&reconstruction)\n";
        std::fs::write(&log, empty).unwrap();
        assert!(triangulated_nothing(&log));
        std::fs::write(&log, empty.replace("=> Triangulated 0 points\nF", "=> Triangulated 12 points\nF")).unwrap();
        assert!(!triangulated_nothing(&log), "points were triangulated: a real failure");
        std::fs::write(&log, "  => Triangulated 0 points\nSegmentation fault\n").unwrap();
        assert!(!triangulated_nothing(&log), "another crash is a real failure");
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn tail_keeps_the_last_non_empty_lines() {
        assert_eq!(tail_lines("a\n\nb\nc\n\n", 2), "b\nc");
        assert_eq!(tail_lines("a\n", 5), "a");
    }
}
