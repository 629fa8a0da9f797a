//! Figures of the CPU NeRF on the analytic test scene (two solids over a checkered plane, ray-cast
//! by `pipeline/tests/nerf_support`, not path-traced): trained samples per second, the share of time in encoding, MLP and
//! marching, and held-out PSNR after given training times.
//!
//! `cargo run --release -p pipeline --example nerf_analytic -- [out_dir] [views] [width] [height] [seconds,...]`
//! (defaults `/tmp/nerf-analytic 24 160 120 30,60,120`); uses `NerfConfig::default()`.
#[path = "../tests/nerf_support/mod.rs"]
mod nerf_support;
use nerf_support::write_scene;
use pipeline::nerf::{Dataset, LoadOptions, NerfConfig, Trainer, psnr, render_view_bg};
use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let dir = PathBuf::from(args.first().map(String::as_str).unwrap_or("/tmp/nerf-analytic"));
    let num = |i: usize, d: u32| args.get(i).and_then(|s| s.parse().ok()).unwrap_or(d);
    let (n, w, h) = (num(1, 24) as usize, num(2, 160), num(3, 120));
    let marks: Vec<f64> = args.get(4).map_or(vec![30.0, 60.0, 120.0], |s| s.split(',').filter_map(|x| x.parse().ok()).collect());
    let (path, _) = write_scene(&dir, n, w, h);
    let data = Dataset::load(&path, LoadOptions::default())?;
    let (train, held) = data.split(8);
    let mut t = Trainer::new(NerfConfig::default(), &data, train)?;
    println!(
        "{} training views, held out {:?}, {}x{} px, {} threads",
        t.train_views.len(),
        held,
        w,
        h,
        rayon::current_num_threads()
    );
    let (mut secs, mut samples, mut sh) = (0.0f64, 0u64, [0.0f64; 4]);
    for &mark in &marks {
        while secs < mark {
            let s = t.step(&data)?;
            secs += s.seconds;
            samples += s.samples as u64;
            sh[0] += s.t_encoding;
            sh[1] += s.t_mlp;
            sh[2] += s.t_march;
            sh[3] += s.t_composite + s.t_adam + s.t_grid;
        }
        let p: Vec<f32> = held
            .iter()
            .map(|&v| {
                let truth: Vec<[f32; 3]> = data.views[v].rgba.iter().map(|p| [p[0], p[1], p[2]]).collect();
                psnr(&render_view_bg(&t.model, &t.grid, &data.views[v].camera, None).rgb, &truth)
            })
            .collect();
        let mean = p.iter().sum::<f32>() / p.len().max(1) as f32;
        println!(
            "{:6.0} s, step {:5}: {:.0} k samples/s (encoding {:.0} %, MLP {:.0} %, marching {:.0} %, other {:.0} %), occupancy {:.3}, held-out PSNR {:.2} dB {:?}",
            secs,
            t.step,
            samples as f64 / secs / 1e3,
            100.0 * sh[0] / secs,
            100.0 * sh[1] / secs,
            100.0 * sh[2] / secs,
            100.0 * sh[3] / secs,
            t.grid.occupancy(),
            mean,
            p
        );
    }
    Ok(())
}
