//! Long physics validation runs, `#[ignore]`d so that CI stays fast:
//! `cargo test --release --test validation -- --ignored --nocapture`.

use marble_analysis::viscosity_study::{
    self, DEFAULT_GK_CUTOFF, DEFAULT_GK_STEPS, DEFAULT_SHEAR_RATES, DEFAULT_WAVES,
};

/// The solvent viscosity of the built-in solvent (ρ = 3, γ = 5, r_c = 1, kT = 1), measured as
/// `marble viscosity` does (L = 20 with n = 1, 2, 3 and L = 10 with n = 1, two shear rates
/// each, the k → 0 fit, Green–Kubo at L = 10): the two shear rates agree at every wavelength
/// within 2.5σ (linear response), η₀ and Green–Kubo agree within 2.5 combined σ, and kinetic
/// theory (0.90) is excluded. About an hour on one core.
#[test]
#[ignore]
fn viscosity_methods_agree_at_k_to_zero() {
    let plan = viscosity_study::plan(
        &[],
        &DEFAULT_WAVES,
        &DEFAULT_SHEAR_RATES,
        DEFAULT_GK_CUTOFF,
        DEFAULT_GK_STEPS,
    )
    .unwrap();
    let r = plan.measure(None, &mut |_| {}).unwrap();
    for w in &r.wavelengths {
        println!(
            "k = {:.3}: η(k) = {} ± {:?}, linear response z = {:?}",
            w.k, w.eta.value, w.eta.stderr, w.linear_response_z
        );
        assert!(
            w.linear_response_z.unwrap() < 2.5,
            "linear response at k = {}",
            w.k
        );
    }
    let eta0 = (r.eta.value, r.eta.stderr.unwrap());
    let gk = (
        r.methods.green_kubo.value,
        r.methods.green_kubo.stderr.unwrap(),
    );
    println!("η₀ = {eta0:?}, Green-Kubo = {gk:?}");
    assert!(
        (eta0.0 - gk.0).abs() < 2.5 * (eta0.1 * eta0.1 + gk.1 * gk.1).sqrt(),
        "η₀ vs Green-Kubo"
    );
    assert!(
        (eta0.0 - 0.90).abs() > 10.0 * eta0.1,
        "kinetic theory is not excluded"
    );
}
