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
