//! Retrains the shipped prior from `priors/mug.toml` and writes `priors/mug.prior` — the same
//! functions `glassgrasp prior train --config priors/mug.toml` runs (so the same bytes on the
//! same CPU). Minutes of work, so ignored by default:
//! `cargo test --release -p pipeline --test complete_retrain -- --ignored --nocapture`.
use pipeline::complete::{PriorConfig, train_prior, training_set};
use pipeline::nn::fnv1a64;
use std::path::Path;
use std::time::Instant;

#[test]
#[ignore]
fn retrain_shipped_mug_prior() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../priors");
    let text = std::fs::read_to_string(dir.join("mug.toml")).unwrap();
    let config: PriorConfig = toml::from_str(&text).unwrap();
    let t0 = Instant::now();
    let set = training_set(&config).unwrap();
    eprintln!("sampled {} shapes in {:.1} s", set.shapes.len(), t0.elapsed().as_secs_f64());
    let t1 = Instant::now();
    let prior = train_prior(&config, &set, |p| {
        if p.epoch == 1 || p.epoch % 10 == 0 || p.epoch == p.epochs {
            eprintln!("epoch {}/{}: loss {:.5}, mean |z|² {:.4}", p.epoch, p.epochs, p.loss, p.code_norm2);
        }
    })
    .unwrap();
    let out = dir.join("mug.prior");
    prior.save(&out).unwrap();
    let bytes = std::fs::read(&out).unwrap();
    let r = prior.report.unwrap();
    eprintln!(
        "wrote {} ({} bytes, FNV-1a-64 {:016x}); loss {:.5} → {:.5}; training {:.1} s on {} threads",
        out.display(),
        bytes.len(),
        fnv1a64(&bytes),
        r.first_loss,
        r.final_loss,
        t1.elapsed().as_secs_f64(),
        rayon::current_num_threads()
    );
}
