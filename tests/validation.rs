//! Long physics validation runs, `#[ignore]`d so that CI stays fast:
//! `cargo test --release --test validation -- --ignored --nocapture`.

use marble_analysis::viscosity_study::{self, DEFAULT_AMPLITUDES, DEFAULT_GK_CUTOFF};

/// The solvent viscosity of the built-in solvent (ρ = 3, γ = 5, r_c = 1, kT = 1), measured as
/// `marble viscosity` does (L = 10, 2000 + 20000 steps per run): periodic shear at two
/// amplitudes and Green–Kubo agree with each other within 2σ (linear response and method
/// independence), and with the paper's η = 1.23 ± 0.01 (Zhou & Schmid) within 3 combined σ.
/// Kinetic theory (0.90) is excluded.
#[test]
#[ignore]
fn viscosity_methods_agree_with_the_paper() {
    let plan = viscosity_study::plan(&[], &DEFAULT_AMPLITUDES, DEFAULT_GK_CUTOFF).unwrap();
    let r = plan.measure(&mut |_| {}).unwrap();
    let shear: Vec<(f64, f64)> = DEFAULT_AMPLITUDES
        .iter()
        .map(|a| {
            let e = &r.methods.sinusoidal_shear.amplitudes[&format!("A={a}")];
            (e.value, e.stderr.unwrap())
        })
        .collect();
    let gk = (
        r.methods.green_kubo.value,
        r.methods.green_kubo.stderr.unwrap(),
    );
    println!(
        "shear A={}: {:?}\nshear A={}: {:?}\nGreen-Kubo: {gk:?}",
        DEFAULT_AMPLITUDES[0], shear[0], DEFAULT_AMPLITUDES[1], shear[1]
    );
    let close = |a: (f64, f64), b: (f64, f64), n: f64| {
        (a.0 - b.0).abs() < n * (a.1 * a.1 + b.1 * b.1).sqrt()
    };
    assert!(close(shear[0], shear[1], 2.0), "linear response");
    assert!(close(shear[1], gk, 2.0), "shear vs Green-Kubo");
    assert!(close(shear[1], (1.23, 0.01), 3.0), "shear vs paper");
    assert!(
        (shear[1].0 - 0.90).abs() > 10.0 * shear[1].1,
        "kinetic theory is not excluded"
    );
}
