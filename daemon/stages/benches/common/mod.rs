//! What the bench binaries share: steps timed in interleaved rounds, and
//! their Markdown tables; [`time`] for a single step, wall-clock and
//! on-CPU.

// Each bench uses a part.
#![allow(dead_code, unused_imports)]

use std::time::Instant;

pub use caric_testkit::timing::{Timing, time};

use caric_stages::FaceFit;
use glam::Vec3;

/// A step that times itself and returns milliseconds, so that it can do
/// untimed set-up (cloning a fresh state) first.
pub type Step<'a> = (&'a str, Box<dyn FnMut() -> f64 + 'a>);

/// Times all of `f`.
pub fn timed<'a>(mut f: impl FnMut() + 'a) -> Box<dyn FnMut() -> f64 + 'a> {
    Box::new(move || {
        let t = Instant::now();
        f();
        ms(t)
    })
}

pub fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

/// Runs every step once per round, in order, round after round (after a
/// tenth as many warm-up rounds), so that all steps see the same machine
/// noise; returns each step's median, 10th and 90th percentile in ms.
pub fn time_round_robin(rounds: usize, steps: &mut [Step<'_>]) -> Vec<[f64; 3]> {
    let mut ms = vec![Vec::with_capacity(rounds); steps.len()];
    for round in 0..rounds + rounds / 10 {
        for (k, (_, f)) in steps.iter_mut().enumerate() {
            let t = f();
            if round >= rounds / 10 {
                ms[k].push(t);
            }
        }
    }
    ms.into_iter()
        .map(|mut v| {
            v.sort_by(f64::total_cmp);
            [v[v.len() / 2], v[v.len() / 10], v[v.len() * 9 / 10]]
        })
        .collect()
}

pub fn print_table(title: &str, steps: &[Step<'_>], results: &[[f64; 3]]) {
    println!("{title}");
    println!();
    println!("| step | median ms | p10 | p90 |");
    println!("|---|---|---|---|");
    for ((name, _), [m, lo, hi]) in steps.iter().zip(results) {
        println!("| {name} | {m:.3} | {lo:.3} | {hi:.3} |");
    }
    println!();
}

/// λ for every vertex of `fit`'s skirted mesh: a smooth bump on the nose,
/// `1 + gain` at the tip, `sigma_mm` wide (canonical mm), 1 far from it.
pub fn nose_bump(fit: &FaceFit, gain: f64, sigma_mm: f64) -> Vec<f64> {
    let canonical = |p: [f32; 3]| fit.frame.to_canonical(Vec3::from(p));
    let tip_mm = canonical(fit.landmarks.vtx2xyz[4]);
    let bump = |p: [f32; 3]| (-f64::from(canonical(p).distance_squared(tip_mm)) / (2.0 * sigma_mm * sigma_mm)).exp();
    fit.mesh.vtx2xyz.iter().map(|&p| 1.0 + gain * bump(p)).collect()
}
