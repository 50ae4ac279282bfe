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

/// LAMMPS' kinetic temperature of marble's solvent at time step `dt`
/// (`data/reference/lammps.toml`, section `temperature`: LAMMPS `fix nve` + `dpd/tstat`, the same
/// scheme as marble's velocity Verlet, L = 10).
pub fn lammps_temperature(dt: f64) -> marble_core::stats::Estimate {
    let r: toml::Table = toml::from_str(include_str!("../data/reference/lammps.toml"))
        .expect("data/reference/lammps.toml parses");
    let t = r["temperature"].as_table().expect("[temperature]");
    let col = |k: &str| -> Vec<f64> {
        t[k].as_array()
            .expect("an array")
            .iter()
            .map(|v| v.as_float().expect("a number"))
            .collect()
    };
    let (dts, mean, stderr) = (col("dt"), col("mean"), col("stderr"));
    let k = dts
        .iter()
        .position(|&d| (d - dt).abs() < 1e-12)
        .unwrap_or_else(|| {
            panic!("no LAMMPS temperature at dt = {dt} in data/reference/lammps.toml")
        });
    marble_core::stats::Estimate {
        value: mean[k],
        stderr: Some(stderr[k]),
    }
}
