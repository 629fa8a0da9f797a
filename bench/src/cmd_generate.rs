//! `glassgrasp generate`: synthetic transparent-object datasets (native, BOP, TransCG-style depth
//! completion) from a dataset config; see `docs/datasets.md` and [`crate::dataset`].
use crate::dataset::config::DatasetConfig;
use crate::dataset::manifest::{self, RunSummary};
use crate::dataset::scene;
use crate::progress::Progress;
use anyhow::{Context, bail};
use rayon::prelude::*;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Arguments of `glassgrasp generate`.
#[derive(clap::Args)]
pub struct Args {
    /// Dataset config (TOML; see bench/configs/dataset_default.toml).
    #[arg(long)]
    config: PathBuf,
    /// Output folder (created; a rerun skips the finished scenes).
    #[arg(long)]
    out: PathBuf,
    /// Number of scenes in the dataset (indices 0 … N-1).
    #[arg(long)]
    count: usize,
    /// Make only the scenes with index ≡ i (mod n), e.g. `--shard $SLURM_ARRAY_TASK_ID/64`.
    #[arg(long)]
    shard: Option<String>,
    /// Make only scene K (alone; the same bytes as in any full or sharded run).
    #[arg(long)]
    scene: Option<usize>,
    /// Worker threads (scenes and their pixels share them; default: all cores).
    #[arg(long)]
    jobs: Option<usize>,
}

/// Parses `i/n` with i < n.
fn parse_shard(text: &str) -> anyhow::Result<(usize, usize)> {
    let bad = || format!("invalid value for `--shard`: {text:?} (expected i/n with 0 ≤ i < n, e.g. 3/16)");
    let (i, n) = text.split_once('/').with_context(bad)?;
    let (i, n): (usize, usize) = (i.trim().parse().with_context(bad)?, n.trim().parse().with_context(bad)?);
    if n == 0 || i >= n {
        bail!(bad());
    }
    Ok((i, n))
}

/// Runs the subcommand.
pub fn run(args: Args) -> anyhow::Result<()> {
    let start = Instant::now();
    // Everything is checked before anything is written.
    let cfg = DatasetConfig::load(&args.config)?;
    if args.count == 0 {
        bail!("invalid value for `--count`: 0 (must be at least 1)");
    }
    let (shard, shards) = args.shard.as_deref().map(parse_shard).transpose()?.unwrap_or((0, 1));
    check_scene_in_shard(&args, shard, shards)?;
    let jobs = args.jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    if jobs == 0 {
        bail!("invalid value for `--jobs`: 0 (must be at least 1)");
    }
    let hash = cfg.hash();
    manifest::check_existing(&args.out, &hash)?;
    let records = manifest::load_records(&args.out, args.count, &hash)?;
    let mine: Vec<usize> =
        (0..args.count).filter(|k| k % shards == shard).filter(|k| args.scene.is_none_or(|s| s == *k)).collect();
    let pending: Vec<usize> = mine.iter().copied().filter(|&k| records[k].is_none()).collect();
    let skipped = mine.len() - pending.len();

    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    // A run stopped between a scene's record and the removal of its staging folder left the folder.
    for &k in mine.iter().filter(|&&k| records[k].is_some()) {
        let stale = args.out.join(".staging").join(scene::folder(k));
        if stale.exists() {
            std::fs::remove_dir_all(&stale).with_context(|| format!("removing {}", stale.display()))?;
        }
    }
    manifest::write_static_files(&args.out, &cfg)?;
    let bar = Progress::new(
        "generate",
        pending.len() as u64,
        "scenes",
        "{bar:40} {pos}/{len} scenes  {elapsed} (eta {eta}, {per_sec})  {msg}",
    );
    if skipped > 0 {
        bar.println(&format!("{skipped} scene(s) of this share already finished: skipped"));
    }
    let failures = generate_scenes(&cfg, &hash, &args.out, &pending, jobs, &bar)?;
    bar.finish();
    // Empty once every scene in flight is done (another shard may still be using it).
    std::fs::remove_dir(args.out.join(".staging")).ok();
    let seconds = start.elapsed().as_secs_f64();
    let generated = pending.len() - failures.len();
    let run = RunSummary {
        shard: format!("{shard}/{shards}"),
        only_scene: args.scene,
        jobs,
        generated,
        skipped,
        seconds,
        scenes_per_hour: (generated > 0).then(|| generated as f64 * 3600.0 / seconds),
    };
    // Other shards may have finished scenes meanwhile: rebuild from what is on disk.
    let records = manifest::load_records(&args.out, args.count, &hash)?;
    let m = manifest::finish(&args.out, &cfg, &hash, &records, run.clone())?;
    println!(
        "generated {generated} scene(s), skipped {skipped}, in {seconds:.1} s with {jobs} job(s): {} scenes per hour; dataset {}/{} finished{} in {}",
        run.scenes_per_hour.map_or("-".into(), |s| format!("{s:.1}")),
        m.finished,
        m.count,
        if m.complete { " (complete)" } else { "" },
        args.out.display()
    );
    if let Some(first) = failures.first() {
        for f in &failures[1..] {
            eprintln!("error: {f}");
        }
        bail!("{first}");
    }
    Ok(())
}

/// `--scene k` must be below `--count` and in this shard.
fn check_scene_in_shard(args: &Args, shard: usize, shards: usize) -> anyhow::Result<()> {
    let Some(k) = args.scene else { return Ok(()) };
    if k >= args.count {
        bail!("invalid value for `--scene`: {k} (must be below --count {})", args.count);
    }
    if k % shards != shard {
        bail!(
            "--scene {k} is not in --shard {shard}/{shards} (that shard makes the scenes ≡ {shard} mod {shards}): give its shard {}/{shards}, or leave out --shard",
            k % shards
        );
    }
    Ok(())
}

/// Generates the scenes `pending` on `jobs` threads; returns the failures, each naming its
/// scene and seed.
fn generate_scenes(
    cfg: &DatasetConfig,
    hash: &str,
    out: &Path,
    pending: &[usize],
    jobs: usize,
    bar: &Progress,
) -> anyhow::Result<Vec<String>> {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(jobs).build().context("starting the worker threads")?;
    let results: Vec<(usize, anyhow::Result<scene::SceneRecord>)> = pool.install(|| {
        pending
            .par_iter()
            .map(|&k| {
                let r = scene::generate(cfg, hash, out, k);
                bar.set_message(format!("scene {k} done"));
                bar.inc(1);
                (k, r)
            })
            .collect()
    });
    Ok(results
        .into_iter()
        .filter_map(|(k, r)| {
            r.err().map(|e| format!("scene {k} (seed {}): {e:#}", crate::dataset::config::scene_seed(cfg.seed, k)))
        })
        .collect())
}
