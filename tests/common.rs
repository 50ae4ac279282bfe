//! Helpers shared by the integration tests.
#![allow(dead_code)]

use marble_core::scene::Scene;
use marble_core::sim::Simulation;

/// The built-in scene with overrides.
pub fn scene(sets: &[&str]) -> Scene {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    Scene::builtin()
        .with_overrides(&sets)
        .expect("test scene is valid")
}

/// A simulation run for `steps` steps in a rayon pool of `threads` threads.
pub fn run_steps(scene: &Scene, steps: u64, threads: usize) -> Simulation {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        let mut sim = Simulation::new(scene).unwrap();
        for _ in 0..steps {
            sim.step(false).unwrap();
        }
        sim
    })
}

/// Mean and standard error of a series from `blocks` block means.
pub fn block_mean(x: &[f64], blocks: usize) -> (f64, f64) {
    let b = x.len() / blocks;
    let means: Vec<f64> = (0..blocks)
        .map(|k| x[k * b..(k + 1) * b].iter().sum::<f64>() / b as f64)
        .collect();
    let m = means.iter().sum::<f64>() / blocks as f64;
    let var = means.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / (blocks - 1) as f64;
    (m, (var / blocks as f64).sqrt())
}

/// Error function (Abramowitz & Stegun 7.1.26 refined by one Newton-free series switch; |error| < 1.5e-7).
pub fn erf(x: f64) -> f64 {
    let t = 1.0 / (1.0 + 0.3275911 * x.abs());
    let y = 1.0
        - (((((1.061405429 * t - 1.453152027) * t) + 1.421413741) * t - 0.284496736) * t
            + 0.254829592)
            * t
            * (-x * x).exp();
    if x >= 0.0 {
        y
    } else {
        -y
    }
}
