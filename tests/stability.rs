//! Stability map. `#[ignore]`: run with
//! `cargo test --release --test stability -- --ignored --nocapture`; it prints the markdown
//! table kept in docs/stability.md. Each case: L = 12 box, 2000 steps after the initial state;
//! "stable" = no overlap, no blow-up detection; T error = ⟨T_kin⟩ − kT over the last 1000
//! steps; drift = largest |P_a|/N seen.

mod common;
use marble_core::sim::Simulation;

fn case(label: &str, sets: &[&str], straddle: bool) -> String {
    let mut all = vec!["box.length=12.0", "run.seed=3"];
    all.extend_from_slice(sets);
    let sc = common::scene(&all);
    let mut sim = Simulation::new(&sc).unwrap();
    if straddle {
        // Translate everything so that the colloid sits on a box corner (a pure relabelling of
        // the periodic images; physics unchanged).
        let l = sc.cubic_length().unwrap();
        let shift = 0.5 * l - 0.5;
        let wrap = |x: f64| x - l * (x / l).floor();
        for v in [&mut sim.x, &mut sim.y, &mut sim.z] {
            v.iter_mut().for_each(|x| *x = wrap(*x + shift));
        }
        if let Some(c) = sim.colloids.first_mut() {
            c.position = c.position.map(|x| wrap(x + shift));
        }
        sim.rebuild_cells();
        sim.compute_forces(false).unwrap();
    }
    let (mut t_sum, mut t_n, mut drift) = (0.0, 0, 0.0f64);
    let n = (sim.n_solvent() + 1) as f64;
    let mut failure = None;
    for k in 0..2000 {
        if let Err(e) = sim.step(false) {
            failure = Some(e.to_string());
            break;
        }
        let o = sim.observables();
        for p in o.momentum {
            drift = drift.max(p.abs() / n);
        }
        if k >= 1000 {
            t_sum += o.temperature;
            t_n += 1;
        }
    }
    match failure {
        None => format!(
            "| {label} | stable | {:+.4} | {drift:.1e} |",
            t_sum / t_n as f64 - sc.kt
        ),
        Some(e) => format!(
            "| {label} | **fails**: {} | – | – |",
            e.split(';').next().unwrap_or("")
        ),
    }
}

#[test]
#[ignore]
fn stability_map() {
    let mut rows = vec![
        "| case | result | T error (ε) | max |P|/N |".to_string(),
        "|---|---|---|---|".to_string(),
    ];
    for dt in ["0.01", "0.02", "0.04", "0.06", "0.08", "0.1", "0.15"] {
        let s = format!("run.dt={dt}");
        rows.push(case(
            &format!("solvent, γ = 5, dt = {dt}"),
            &["colloid.enabled=false", &s],
            false,
        ));
        rows.push(case(&format!("colloid (paper), dt = {dt}"), &[&s], false));
    }
    for g in ["20", "50", "100"] {
        for dt in ["0.01", "0.02", "0.04"] {
            let (a, b) = (format!("solvent.gamma={g}"), format!("run.dt={dt}"));
            rows.push(case(
                &format!("solvent γ = {g}, dt = {dt}"),
                &["colloid.enabled=false", &a, &b],
                false,
            ));
        }
    }
    for g in ["20", "50", "100"] {
        for dt in ["0.01", "0.02"] {
            let (a, b) = (format!("colloid.gamma={g}"), format!("run.dt={dt}"));
            rows.push(case(
                &format!("surface γ = {g}, dt = {dt}"),
                &[&a, &b],
                false,
            ));
        }
    }
    for m in ["100", "30", "10"] {
        for dt in ["0.01", "0.005"] {
            let (a, b) = (format!("colloid.mass={m}"), format!("run.dt={dt}"));
            rows.push(case(
                &format!("colloid M = {m} (I = 2/5 MR²), dt = {dt}"),
                &[&a, &b],
                false,
            ));
        }
    }
    for dt in ["0.04", "0.06", "0.08"] {
        let s = format!("run.dt={dt}");
        rows.push(case(
            &format!("colloid, WCA cutoff (continuous), dt = {dt}"),
            &["colloid.lj.cutoff=wca", &s],
            false,
        ));
    }
    rows.push(case("colloid straddling the periodic corner", &[], true));
    for f in ["10", "50", "200"] {
        let a = format!("colloid.external_force=[{f}, 0, 0]");
        rows.push(case(&format!("external force {f} ε/σ"), &[&a], false));
    }
    println!("{}", rows.join("\n"));
}
