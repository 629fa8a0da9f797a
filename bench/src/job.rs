//! One scene's run of the benchmark: its folder, its stages, their times and what was reused.
//!
//! A stage is cached by [`cache::run_stage`] under a key made of its name, the code units it runs
//! ([`crate::code`]), and its inputs: the keys of the stages it reads (so a redone stage redoes
//! those after it) and every parameter it gets (the command lines of the typed stage commands it
//! runs, [`StageCall`]). The orchestration (driver, chain, sources) is not in the key: it decides
//! what runs, with which parameters.
use crate::argv::ToArgv;
use crate::cache;
use crate::code::CodeVersions;
use crate::config::BenchConfig;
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

    /// The folder of stage `name`.
    pub fn stage_dir(&self, name: &str) -> PathBuf {
        self.dir.join(name)
    }

    /// Runs typed stage commands in order as stage `name` (of `code`, see [`SceneJob::stage`]).
    /// The commands' lines ([`StageCall::to_argv`]) are part of the stage's inputs, and the stage
    /// folder keeps them as `commands.sh` (what reruns the stage by hand).
    pub fn commands(&mut self, name: &str, code: &[&str], inputs: &str, calls: Vec<StageCall>) -> anyhow::Result<String> {
        self.commands_with(name, code, inputs, calls, |_| Ok(()), |_| Ok(()))
    }

    /// [`SceneJob::commands`] with `before` (writes what the commands read, e.g. their config
    /// files) and `after` (joins or renames what they wrote) run in the stage folder; the glue's
    /// own parameters belong in `inputs`.
    pub fn commands_with(
        &mut self,
        name: &str,
        code: &[&str],
        inputs: &str,
        calls: Vec<StageCall>,
        before: impl FnOnce(&Path) -> anyhow::Result<()>,
        after: impl FnOnce(&Path) -> anyhow::Result<()>,
    ) -> anyhow::Result<String> {
        let lines: Vec<String> = calls.iter().map(|c| shell_line(&c.to_argv())).collect();
        self.stage(name, code, &format!("{inputs}|{}", lines.join("|")), |dir| {
            before(dir)?;
            calls.into_iter().try_for_each(StageCall::run)?;
            after(dir)?;
            // Written last: a command may want its output folder empty.
            write_commands(dir, &lines)
        })
    }
}

/// A stage's command: typed arguments that run in this process. [`StageCall::to_argv`] is the
/// `glassgrasp` command line that parses to the same arguments (a stage's key holds it, and a
/// user reruns the stage with it).
#[derive(Debug, Clone, PartialEq)]
pub enum StageCall {
    /// `glassgrasp render`.
    Render(crate::cmd_render::Args),
    /// `glassgrasp sensor`.
    Sensor(crate::cmd_sensor::Args),
    /// `glassgrasp nerf train`.
    NerfTrain(crate::cmd_nerf::TrainArgs),
    /// `glassgrasp nerf cloud`.
    NerfCloud(crate::cmd_nerf::CloudArgs),
    /// `glassgrasp colmap`.
    Colmap(crate::cmd_colmap::Args),
    /// `glassgrasp segment`.
    Segment(crate::cmd_segment::Args),
    /// `glassgrasp complete`.
    Complete(crate::cmd_complete::Args),
    /// `glassgrasp grasp`.
    Grasp(crate::cmd_grasp::Args),
    /// `glassgrasp twin run`.
    Twin(crate::cmd_twin::RunArgs),
}

impl StageCall {
    /// The command line (without the program name).
    pub fn to_argv(&self) -> Vec<String> {
        match self {
            StageCall::Render(a) => a.to_argv(),
            StageCall::Sensor(a) => a.to_argv(),
            StageCall::NerfTrain(a) => a.to_argv(),
            StageCall::NerfCloud(a) => a.to_argv(),
            StageCall::Colmap(a) => a.to_argv(),
            StageCall::Segment(a) => a.to_argv(),
            StageCall::Complete(a) => a.to_argv(),
            StageCall::Grasp(a) => a.to_argv(),
            StageCall::Twin(a) => a.to_argv(),
        }
    }

    /// Runs the command in this process.
    pub fn run(self) -> anyhow::Result<()> {
        match self {
            StageCall::Render(a) => crate::cmd_render::run(a),
            StageCall::Sensor(a) => crate::cmd_sensor::run(a),
            StageCall::NerfTrain(a) => crate::cmd_nerf::train(a),
            StageCall::NerfCloud(a) => crate::cmd_nerf::cloud(a),
            StageCall::Colmap(a) => crate::cmd_colmap::run(a),
            StageCall::Segment(a) => crate::cmd_segment::run(a),
            StageCall::Complete(a) => crate::cmd_complete::run(a),
            StageCall::Grasp(a) => crate::cmd_grasp::run(a),
            StageCall::Twin(a) => crate::cmd_twin::run_trials(a),
        }
    }
}

/// Writes the shell `lines` that a stage ran as `dir/commands.sh` (`sh commands.sh` reruns its
/// commands; the glue a stage runs before and after them, see [`SceneJob::commands_with`], is
/// not in it).
pub fn write_commands(dir: &Path, lines: &[String]) -> anyhow::Result<()> {
    let script = format!("#!/bin/sh\nset -e\n{}\n", lines.join("\n"));
    Ok(scenes::mesh::write_atomic(&dir.join("commands.sh"), script.as_bytes())?)
}

/// `glassgrasp` and `argv` as one POSIX shell line (arguments quoted where the shell would
/// split or expand them).
pub fn shell_line(argv: &[String]) -> String {
    let quote = |a: &String| {
        let plain = !a.is_empty() && a.chars().all(|c| c.is_ascii_alphanumeric() || "-_./,=:+@%".contains(c));
        if plain { a.clone() } else { format!("'{}'", a.replace('\'', "'\\''")) }
    };
    std::iter::once("glassgrasp".to_string()).chain(argv.iter().map(quote)).collect::<Vec<_>>().join(" ")
}

/// A path as a string argument (an error names a path that is not UTF-8).
pub fn path_arg(p: &Path) -> anyhow::Result<String> {
    use anyhow::Context;
    p.to_str().map(str::to_string).with_context(|| format!("path {} is not UTF-8", p.display()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::CloudExtraction;
    use crate::{cmd_colmap, cmd_complete, cmd_grasp, cmd_nerf, cmd_render, cmd_segment, cmd_sensor, cmd_twin};
    use clap::Parser;
    use pipeline::nerf::Backend;
    use pipeline::pose::ClassKind;
    use std::path::PathBuf;

    /// Parses `argv` (subcommand words first) as the arguments `A` of its last `words` words'
    /// subcommand, after checking that the whole program accepts the line.
    fn parse<A: clap::Args + clap::FromArgMatches>(argv: &[String], words: usize) -> A {
        if let Err(e) = crate::Cli::try_parse_from(std::iter::once("glassgrasp".to_string()).chain(argv.iter().cloned())) {
            panic!("`{}` is refused: {e}", argv.join(" "));
        }
        let cmd = A::augment_args(clap::Command::new("stage").no_binary_name(true));
        let matches = cmd.try_get_matches_from(&argv[words..]).unwrap();
        A::from_arg_matches(&matches).unwrap()
    }

    fn p(s: &str) -> PathBuf {
        PathBuf::from(s)
    }

    /// Every stage command with every option away from its default.
    fn calls() -> Vec<StageCall> {
        let grasp = cmd_grasp::Args {
            cloud: Some(p("/r/cloud.ply")),
            segments: Some(p("/r/match")),
            points_per_object: 100,
            seed: 3,
            truth: Some("/r/scene.json".into()),
            config: Some(p("g.toml")),
            seeds_per_object: Some(7),
            ap_top_k: 9,
            out: p("/r/grasp dir"),
            ..Default::default()
        };
        vec![
            StageCall::Render(cmd_render::Args {
                scene: "/r/scene.json".into(),
                out: p("/r/render"),
                force: true,
                views: Some(3),
                holdout_every: Some(4),
                width: Some(64),
                height: Some(48),
                spp: Some(5),
                max_depth: Some(6),
                rig: "panoramic".into(),
                seed: Some(7),
                exr: true,
                clamp: Some(2.5),
                exact_caustics: true,
            }),
            StageCall::Sensor(cmd_sensor::Args {
                scene: "default".into(),
                out: p("raw"),
                model: cmd_sensor::ModelArg::Tof,
                rig: "panoramic".into(),
                views: Some(2),
                seed: Some(1),
                baseline: Some(0.1),
                exposure_ms: Some(3.5),
                no_eval: true,
                time_rgb: true,
            }),
            StageCall::NerfTrain(cmd_nerf::TrainArgs {
                data: p("t.json"),
                out: p("train"),
                steps: Some(10),
                budget_s: Some(1.5),
                seed: 1,
                holdout_every: 3,
                glass_ids: vec![1, 4],
                eval_at_s: vec![0.5, 2.0],
                reference: Some(p("ref.json")),
                config: Some(p("m.json")),
                resume: Some(p("m.ggnerf")),
                save_every: 5,
                backend: Backend::Cpu,
                log_every: 2,
            }),
            StageCall::NerfCloud(cmd_nerf::CloudArgs {
                model: p("m.ggnerf"),
                backend: Backend::Wgpu,
                sigma: vec![5.0, 10.0],
                out: "c_{sigma}.ply".into(),
                resolution: 64,
                visible: true,
                first_hit_weight: 0.25,
                extraction: CloudExtraction::Rays,
                ray_downscale: 4,
                min_views: 3,
                tolerance: 0.01,
                max_see_through: 0.5,
                min_view_share: 0.3,
            }),
            StageCall::Colmap(cmd_colmap::Args {
                data: p("t.json"),
                out: p("run"),
                colmap: p("/opt/colmap"),
                threads: 1,
                max_image_size: 640,
                max_features: 100,
                no_dense: true,
                truth: Some(p("scene.json")),
            }),
            StageCall::Segment(cmd_segment::Args {
                cloud: p("c.ply"),
                out: p("seg"),
                seed: 2,
                h_std: Some(0.5),
                ascii: true,
                config: Some(p("s.json")),
                pose_config: Some(p("p.json")),
            }),
            StageCall::Complete(cmd_complete::Args {
                segments: p("seg"),
                prior: p("prior.json"),
                out: p("done"),
                cloud: Some(p("c.ply")),
                classes: vec![ClassKind::Revolute, ClassKind::Prismatic],
                iterations: 5,
            }),
            StageCall::Grasp(grasp.clone()),
            StageCall::Grasp(cmd_grasp::Args { segments: None, objects: vec![p("a.ply"), p("b.ply")], ..grasp.clone() }),
            StageCall::Grasp(cmd_grasp::Args { cloud: None, segments: None, sample: Some("tiny".into()), ..grasp }),
            StageCall::Twin(cmd_twin::RunArgs {
                common: cmd_twin::Common { scene: "s.json".into(), mode: twin::Mode::Floating, vhacd: true },
                grasps: p("g.npy"),
                out: p("o.json"),
                trajectory: Some(p("t.json")),
                trajectory_every: 3,
                threads: Some(2),
                trial_config: Some(p("trial.json")),
            }),
        ]
    }

    fn parse_call(like: &StageCall, argv: &[String]) -> StageCall {
        match like {
            StageCall::Render(_) => StageCall::Render(parse(argv, 1)),
            StageCall::Sensor(_) => StageCall::Sensor(parse(argv, 1)),
            StageCall::NerfTrain(_) => StageCall::NerfTrain(parse(argv, 2)),
            StageCall::NerfCloud(_) => StageCall::NerfCloud(parse(argv, 2)),
            StageCall::Colmap(_) => StageCall::Colmap(parse(argv, 1)),
            StageCall::Segment(_) => StageCall::Segment(parse(argv, 1)),
            StageCall::Complete(_) => StageCall::Complete(parse(argv, 1)),
            StageCall::Grasp(_) => StageCall::Grasp(parse(argv, 1)),
            StageCall::Twin(_) => StageCall::Twin(parse(argv, 2)),
        }
    }

    #[test]
    fn every_stage_command_line_parses_back_to_the_call_that_ran() {
        for call in calls() {
            let argv = call.to_argv();
            assert_eq!(parse_call(&call, &argv), call, "`{}`", argv.join(" "));
        }
    }

    #[test]
    fn the_defaults_are_the_command_lines_defaults() {
        // A line with only the required arguments parses to `Default` with those set.
        let out = || p("o");
        let defaults = [
            StageCall::Render(cmd_render::Args { scene: "s".into(), out: out(), ..Default::default() }),
            StageCall::Sensor(cmd_sensor::Args { scene: "s".into(), out: out(), ..Default::default() }),
            StageCall::NerfTrain(cmd_nerf::TrainArgs { data: p("d"), out: out(), ..Default::default() }),
            StageCall::NerfCloud(cmd_nerf::CloudArgs { model: p("m"), sigma: vec![1.0], out: "o".into(), ..Default::default() }),
            StageCall::Colmap(cmd_colmap::Args { data: p("d"), out: out(), ..Default::default() }),
            StageCall::Segment(cmd_segment::Args { cloud: p("c"), out: out(), ..Default::default() }),
            StageCall::Complete(cmd_complete::Args { segments: p("s"), prior: p("p"), out: out(), ..Default::default() }),
            StageCall::Grasp(cmd_grasp::Args { sample: Some("tiny".into()), out: out(), ..Default::default() }),
            StageCall::Twin(cmd_twin::RunArgs {
                common: cmd_twin::Common { scene: "s".into(), ..cmd_twin::RunArgs::default().common },
                grasps: p("g"),
                out: out(),
                ..Default::default()
            }),
        ];
        for call in defaults {
            // Only the required options and the ones set above, written by hand.
            let argv: Vec<String> = match &call {
                StageCall::Render(_) => "render --scene s --out o",
                StageCall::Sensor(_) => "sensor --scene s --out o",
                StageCall::NerfTrain(_) => "nerf train --data d --out o",
                StageCall::NerfCloud(_) => "nerf cloud --model m --sigma 1 --out o",
                StageCall::Colmap(_) => "colmap --data d --out o",
                StageCall::Segment(_) => "segment --cloud c --out o",
                StageCall::Complete(_) => "complete --segments s --prior p --out o",
                StageCall::Grasp(_) => "grasp --sample tiny --out o",
                StageCall::Twin(_) => "twin run --scene s --grasps g --out o",
            }
            .split(' ')
            .map(str::to_string)
            .collect();
            assert_eq!(parse_call(&call, &argv), call, "`{}`", argv.join(" "));
        }
    }

    #[test]
    fn shell_lines_quote_what_the_shell_would_split() {
        let argv: Vec<String> = ["grasp", "--out", "/r/a b", "--truth", "it's", "--seed", "0"].map(String::from).to_vec();
        assert_eq!(shell_line(&argv), r#"glassgrasp grasp --out '/r/a b' --truth 'it'\''s' --seed 0"#);
    }
}
