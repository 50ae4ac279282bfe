//! Long physics validation runs, `#[ignore]`d so that CI stays fast:
//! `cargo test --release --test validation -- --ignored --nocapture`.

mod common;
use marble_analysis::viscosity::{from_shear, green_kubo};

/// The solvent viscosity (ρ = 3, γ = 5, r_c = 1, kT = 1) by periodic shear at two amplitudes
/// and by Green–Kubo agree with each other within 2σ (linear response and method
/// independence), and with the paper's η = 1.23 ± 0.01 (Zhou & Schmid) within 3 combined σ.
/// Kinetic theory (0.90, theory.md) is excluded.
#[test]
#[ignore]
fn viscosity_methods_agree_with_the_paper() {
    let base = [
        "colloid.enabled=false",
        "box.length=10.0",
        "run.steps=20000",
        "run.equilibration=2000",
    ];
    let mut shear = Vec::new();
    for a in ["0.05", "0.1"] {
        let set = format!("solvent.shear_force={a}");
        let mut sets = base.to_vec();
        sets.push(&set);
        let sc = common::scene(&sets);
        let u0 = marble_core::viscosity::shear_profile_amplitude(&sc, &mut |_| {}).unwrap();
        shear.push(from_shear(&u0, a.parse().unwrap(), 3.0, 10.0, 10));
    }
    let sc = common::scene(&base);
    let p = marble_core::viscosity::off_diagonal_pressure(&sc, &mut |_| {}).unwrap();
    let (gk, _) = green_kubo([&p[0], &p[1], &p[2]], 0.01, 1000.0, 1.0, 1.0, 10);
    println!(
        "shear A=0.05: {:?}\nshear A=0.1: {:?}\nGreen-Kubo: {gk:?}",
        shear[0], shear[1]
    );
    let close = |a: &marble_analysis::diffusion::Estimate,
                 b: &marble_analysis::diffusion::Estimate,
                 n: f64| {
        let s = (a.stderr.unwrap().powi(2) + b.stderr.unwrap().powi(2)).sqrt();
        (a.value - b.value).abs() < n * s
    };
    assert!(close(&shear[0], &shear[1], 2.0), "linear response");
    assert!(close(&shear[1], &gk, 2.0), "shear vs Green-Kubo");
    let paper = marble_analysis::diffusion::Estimate {
        value: 1.23,
        stderr: Some(0.01),
    };
    assert!(close(&shear[1], &paper, 3.0), "shear vs paper");
    assert!(
        (shear[1].value - 0.90).abs() > 10.0 * shear[1].stderr.unwrap(),
        "kinetic theory is not excluded"
    );
}
