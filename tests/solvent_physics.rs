//! Physical laws of the pure DPD solvent (paper Eqs. 1–4), checked on small systems.
#![allow(clippy::needless_range_loop)]

mod common;
use common::*;
use marble_core::solvent::{
    forces_all_pairs, forces_cells, forces_half, forces_half_keyed, shardlow_sweep, BeadView,
    PairParams, SweepParams,
};
use marble_core::stats::{block_mean, difference, mean_and_stderr};

const SOLVENT: &[&str] = &["colloid.enabled=false", "box.length=10.0", "run.seed=7"];

/// Both cell-list kernels (the half-stencil loop in coloured blocks used by the step, here with
/// the references' per-pair keyed noise, and the full stencil) equal the plain all-pairs
/// reference (forces and virial), noise included, on the same state and step; for 10, 5 and 3
/// cells per side (many blocks, an odd count, one block) and boxes elongated along each axis. The step's own noise (one Philox
/// block per four pairs) is checked by `pair_noise_has_the_fluctuation_dissipation_covariance`
/// and, without noise, the step's kernel equals the keyed one bit for bit.
#[test]
fn cell_list_forces_match_all_pairs_reference() {
    for extra in [
        &[][..],
        &["solvent.conservative=25.0"][..],
        &["box.length=5.5"][..],
        &["box.length=3.3"][..],
        &["box.length=[3.3, 4.6, 9.5]"][..],
        &["box.length=[8.2, 3.4, 4.1]"][..],
        &["box.length=[4.5, 10.0, 3.2]"][..],
    ] {
        let mut sets = SOLVENT.to_vec();
        sets.extend_from_slice(extra);
        for half in [true, false] {
            let sc = scene(&sets);
            let sim = run_steps(&sc, 20, 2);
            let view = sim.beads();
            let (mut fx, mut fy, mut fz) = (
                vec![0.0; sim.x.len()],
                vec![0.0; sim.x.len()],
                vec![0.0; sim.x.len()],
            );
            let kernel = if half {
                forces_half_keyed::<true>
            } else {
                forces_cells::<true>
            };
            let vir = kernel(
                &sim.cells, &view, &sim.pair, &sim.key, sim.step, &mut fx, &mut fy, &mut fz,
            );
            let (f_ref, vir_ref) =
                forces_all_pairs(sc.box_lengths, &view, &sim.pair, &sim.key, sim.step);
            let scale = f_ref
                .iter()
                .flat_map(|f| f.iter())
                .fold(0.0f64, |m, v| m.max(v.abs()));
            let mut worst = 0.0f64;
            for i in 0..fx.len() {
                for (a, f) in [&fx, &fy, &fz].iter().enumerate() {
                    worst = worst.max((f[i] - f_ref[i][a]).abs());
                }
            }
            assert!(
                worst <= 1e-12 * scale,
                "largest force difference {worst:e} (scale {scale})"
            );
            for a in 0..6 {
                assert!(
                    (vir[a] - vir_ref[a]).abs() <= 1e-12 * vir_ref[a].abs().max(scale),
                    "virial {a}: {} vs {}",
                    vir[a],
                    vir_ref[a]
                );
            }
        }
    }
}

/// Without noise the step's kernel ([`forces_half`]) and the keyed-noise loop of the reference
/// comparison are the same computation: identical forces and virial, bit for bit.
#[test]
fn step_kernel_equals_the_reference_loop_without_noise() {
    let sc = scene(&[SOLVENT, &["solvent.conservative=25.0"][..]].concat());
    let sim = run_steps(&sc, 20, 2);
    let pair = PairParams {
        noise: 0.0,
        ..sim.pair
    };
    let n = sim.x.len();
    let mut out = Vec::new();
    for keyed in [false, true] {
        let (mut fx, mut fy, mut fz) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        let kernel = if keyed {
            forces_half_keyed::<true>
        } else {
            forces_half::<true>
        };
        let vir = kernel(
            &sim.cells,
            &sim.beads(),
            &pair,
            &sim.key,
            sim.step,
            &mut fx,
            &mut fy,
            &mut fz,
        );
        out.push((fx, fy, fz, vir));
    }
    assert!(out[0] == out[1], "the kernels differ without noise");
}

/// The step's pair noise (one Philox block per four pairs of a bead's list, `forces_half`) has
/// the covariance Eq. 4 prescribes. With all velocities zero and no conservative force,
/// F_i = Σ_j (σ/√Δt) w_R(r_ij) θ_ij r̂_ij, so over independent steps, with θ_ij = θ_ji of unit
/// variance and independent of every other pair,
/// ⟨Σ_i |F_i|²⟩ = 2S and ⟨Σ_pairs F_i·F_j⟩ = −S, S = (σ²/Δt) Σ_pairs w_R(r_ij)²
/// (pairs from the all-pairs geometry). 400 steps; tolerance 4 standard errors of the step
/// means. Noise drawn separately for the two beads of a pair would give ⟨F_i·F_j⟩ = 0 (about
/// 10³ standard errors away); two pairs sharing a number would add cross terms to ⟨|F_i|²⟩.
#[test]
fn pair_noise_has_the_fluctuation_dissipation_covariance() {
    let sc = scene(SOLVENT);
    let sim = run_steps(&sc, 20, 2);
    let n = sim.x.len();
    let zero = vec![0.0; n];
    let view = BeadView {
        x: &sim.x,
        y: &sim.y,
        z: &sim.z,
        vx: &zero,
        vy: &zero,
        vz: &zero,
        id: &sim.id,
    };
    let pair = PairParams::new(sc.cutoff, sc.solvent_gamma, 0.0, sc.kt, sc.dt);
    let l = sc.box_lengths[0];
    assert_eq!(sc.cubic_length(), Some(l));
    let image = |d: f64| d - l * (d / l).round();
    let mut pairs = Vec::new();
    let mut s = 0.0;
    for i in 0..n {
        for j in (i + 1)..n {
            let d = [
                image(sim.x[i] - sim.x[j]),
                image(sim.y[i] - sim.y[j]),
                image(sim.z[i] - sim.z[j]),
            ];
            let r = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
            if r < sc.cutoff {
                pairs.push((i, j));
                let w = 1.0 - r / sc.cutoff;
                s += pair.noise * pair.noise * w * w;
            }
        }
    }
    let (mut a, mut b) = (Vec::new(), Vec::new());
    let (mut fx, mut fy, mut fz) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    for step in 0..400 {
        forces_half::<false>(
            &sim.cells, &view, &pair, &sim.key, step, &mut fx, &mut fy, &mut fz,
        );
        a.push(
            (0..n)
                .map(|i| fx[i] * fx[i] + fy[i] * fy[i] + fz[i] * fz[i])
                .sum::<f64>(),
        );
        b.push(
            pairs
                .iter()
                .map(|&(i, j)| fx[i] * fx[j] + fy[i] * fy[j] + fz[i] * fz[j])
                .sum::<f64>(),
        );
    }
    let stats = |v: &[f64]| {
        let e = mean_and_stderr(v);
        (e.value, e.stderr.unwrap())
    };
    let ((ma, ea), (mb, eb)) = (stats(&a), stats(&b));
    println!(
        "{} pairs: ⟨Σ|F_i|²⟩ = {ma:.1} ± {ea:.1} (2S = {:.1}); ⟨Σ F_i·F_j⟩ = {mb:.1} ± {eb:.1} (−S = {:.1})",
        pairs.len(),
        2.0 * s,
        -s
    );
    assert!(
        (ma - 2.0 * s).abs() < 4.0 * ea,
        "⟨Σ|F_i|²⟩ = {ma} ± {ea}, expected {}",
        2.0 * s
    );
    assert!(
        (mb + s).abs() < 4.0 * eb,
        "⟨Σ F_i·F_j⟩ = {mb} ± {eb}, expected {}",
        -s
    );
}

/// Newton's third law with symmetric pair noise: the total momentum stays at its initial
/// round-off level (≤ 1e-10 per particle) over 1000 steps.
#[test]
fn dpd_conserves_total_momentum() {
    for integrator in ["velocity-verlet", "shardlow"] {
        let mut sets = SOLVENT.to_vec();
        let choice = format!("run.integrator={integrator}");
        sets.push(&choice);
        let sc = scene(&sets);
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap();
        let worst = pool.install(|| {
            let mut sim = marble_core::sim::Simulation::new(&sc).unwrap();
            let mut worst = 0.0f64;
            for _ in 0..1000 {
                sim.step(false).unwrap();
                for p in sim.observables().momentum {
                    worst = worst.max(p.abs());
                }
            }
            worst / sim.n_solvent() as f64
        });
        println!("{integrator}: largest |P_a|/N over 1000 steps: {worst:.3e}");
        assert!(
            worst < 1e-10,
            "{integrator}: momentum per particle {worst:e}"
        );
    }
}

/// Kinetic temperature at dt = 0.01 (L = 10, 3000 beads) is within 1 % of kT.
/// Velocity Verlet with the half-step dissipative force has a small known bias, which LAMMPS
/// (fix nve + dpd/tstat, the same scheme, on this fluid) measures as T = 1.00786 ± 0.00040
/// (`data/reference/lammps.toml`): marble's T (block averages) must agree with it within 4
/// combined standard errors.
///
/// The run was 20 000 steps (σ_T ≈ 0.0010), which put the 1 % bound only 2.1σ above the
/// expected 1.0079: a trajectory with another pair order (bins of r_c/4 along z, tried for
/// speed; every pair and force the same, as `cell_list_forces_match_all_pairs_reference`
/// showed) gave T = 1.01002 ± 0.00101 at seed 7 (2.0σ from LAMMPS) and 1.00784, 1.00703,
/// 1.00611, 1.00806 (± 0.0011) at seeds 8–11. The bounds are unchanged; the run is 80 000
/// steps (σ_T ≈ 0.0005, the 1 % bound 4σ above the expectation).
#[test]
fn thermostat_reaches_target_temperature() {
    let sc = scene(SOLVENT);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    let temps = pool.install(|| {
        let mut sim = marble_core::sim::Simulation::new(&sc).unwrap();
        for _ in 0..1000 {
            sim.step(false).unwrap();
        }
        (0..80000)
            .map(|_| {
                sim.step(false).unwrap();
                sim.observables().temperature
            })
            .collect::<Vec<f64>>()
    });
    let e = block_mean(&temps, 20);
    let (t, err) = (e.value, e.stderr.unwrap());
    let lammps = lammps_temperature(0.01);
    let lammps_err = lammps.stderr.unwrap();
    println!(
        "T_kin = {t:.5} ± {err:.5} at dt = 0.01 (LAMMPS: {:.5} ± {lammps_err:.5}); bias {:+.3} %",
        lammps.value,
        100.0 * (t - 1.0)
    );
    assert!((t - 1.0).abs() < 0.01, "T = {t} ± {err}");
    // Same scheme as LAMMPS fix nve + dpd/tstat: agree within 4 combined standard errors.
    let d = difference(&e, &lammps);
    assert!(
        d.value.abs() < 4.0 * d.stderr.unwrap(),
        "T = {t} ± {err} differs from LAMMPS {} ± {lammps_err}",
        lammps.value
    );
}

/// The velocity distribution stays Maxwell–Boltzmann: Kolmogorov–Smirnov test of every
/// velocity component against a Gaussian of variance kT/m (critical value at α = 0.001:
/// 1.95/√n), on three snapshots 2 τ apart after equilibration.
/// Also for the Shardlow integrator at dt = 0.05 (5× the default step, uniform pair noise).
/// A Gaussian of variance 1.21 kT must fail the same test (the test has the power to see it).
#[test]
fn velocities_follow_maxwell_boltzmann() {
    for sets in [
        SOLVENT.to_vec(),
        [SOLVENT, &["run.integrator=shardlow", "run.dt=0.05"][..]].concat(),
    ] {
        let sc = scene(&sets);
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap();
        let mut samples = pool.install(|| {
            let mut sim = marble_core::sim::Simulation::new(&sc).unwrap();
            let mut v = Vec::new();
            for _ in 0..3 {
                for _ in 0..200 {
                    sim.step(false).unwrap();
                }
                v.extend_from_slice(&sim.vx);
                v.extend_from_slice(&sim.vy);
                v.extend_from_slice(&sim.vz);
            }
            v
        });
        samples.sort_by(|a, b| a.partial_cmp(b).unwrap());
        let n = samples.len() as f64;
        let sd = 1.0f64; // √(kT/m)
        let mut d = 0.0f64;
        for (k, v) in samples.iter().enumerate() {
            let cdf = 0.5 * (1.0 + erf(v / (sd * std::f64::consts::SQRT_2)));
            d = d
                .max((cdf - k as f64 / n).abs())
                .max((cdf - (k + 1) as f64 / n).abs());
        }
        let crit = 1.95 / n.sqrt();
        println!("KS statistic D = {d:.5}, critical {crit:.5} (n = {n})");
        assert!(d < crit, "KS D = {d} ≥ {crit}");
        // And a distribution that is not Maxwell–Boltzmann at this temperature must fail it.
        let mut d_wrong = 0.0f64;
        for (k, v) in samples.iter().enumerate() {
            let cdf = 0.5 * (1.0 + erf(v / (1.1 * std::f64::consts::SQRT_2)));
            d_wrong = d_wrong.max((cdf - k as f64 / n).abs());
        }
        assert!(
            d_wrong > crit,
            "the test cannot tell kT = 1.21 from kT = 1: D = {d_wrong}"
        );
    }
}

/// Without noise (k_BT = 0) and for a tiny Δt, the Shardlow sweep's velocity change equals
/// Δt × the dissipative force of Eq. 2 from the plain all-pairs reference, to first order in
/// Δt (the sequential updates and the exponential differ at O(Δt²)): every pair within r_c is
/// visited exactly once, with the right sign and weight.
#[test]
fn shardlow_sweep_is_the_dissipative_force_at_small_dt() {
    for box_length in [
        "box.length=10.0",
        "box.length=3.3",
        "box.length=[3.3, 4.4, 12.0]",
    ] {
        let sc = scene(&[SOLVENT, &[box_length][..]].concat());
        let sim = run_steps(&sc, 20, 2);
        let dt = 1e-7;
        let pair = PairParams::new(sc.cutoff, sc.solvent_gamma, 0.0, 0.0, dt);
        let (f_ref, _) = forces_all_pairs(sc.box_lengths, &sim.beads(), &pair, &sim.key, 0);
        let p = SweepParams {
            cutoff: sc.cutoff,
            gamma: sc.solvent_gamma,
            kt: 0.0,
            dt,
        };
        let (mut vx, mut vy, mut vz) = (sim.vx.clone(), sim.vy.clone(), sim.vz.clone());
        shardlow_sweep::<false>(
            &sim.cells,
            [&sim.x, &sim.y, &sim.z],
            [&mut vx, &mut vy, &mut vz],
            &sim.id,
            &p,
            &sim.key,
            0,
        );
        let scale = f_ref
            .iter()
            .flat_map(|f| f.iter())
            .fold(0.0f64, |m, v| m.max(v.abs()));
        let mut worst = 0.0f64;
        for i in 0..vx.len() {
            let dv = [vx[i] - sim.vx[i], vy[i] - sim.vy[i], vz[i] - sim.vz[i]];
            for a in 0..3 {
                worst = worst.max((dv[a] / dt - f_ref[i][a]).abs());
            }
        }
        println!("{box_length}: largest |Δv/Δt − F_D| = {worst:.3e} (max |F_D| = {scale:.3})");
        assert!(worst < 1e-4 * scale, "{worst:e} against {scale}");
    }
}

/// The Shardlow integrator samples k_BT exactly at any Δt for this purely dissipative fluid
/// (each pair update leaves the Maxwell–Boltzmann distribution invariant; free streaming does
/// not change velocities). At Δt = 0.05, where velocity Verlet is 4.9 % hot (LAMMPS, same
/// fluid: T = 1.04914 ± 0.00047, `data/reference/lammps.toml`), T must equal 1 within
/// 4 standard errors (block averages over 200 τ, L = 10).
#[test]
fn shardlow_temperature_is_exact_at_large_dt() {
    let sc = scene(&[SOLVENT, &["run.integrator=shardlow", "run.dt=0.05"][..]].concat());
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    let temps = pool.install(|| {
        let mut sim = marble_core::sim::Simulation::new(&sc).unwrap();
        for _ in 0..200 {
            sim.step(false).unwrap();
        }
        (0..4000)
            .map(|_| {
                sim.step(false).unwrap();
                sim.observables().temperature
            })
            .collect::<Vec<f64>>()
    });
    let e = block_mean(&temps, 20);
    let (t, err) = (e.value, e.stderr.unwrap());
    println!(
        "shardlow, dt = 0.05: T_kin = {t:.5} ± {err:.5} (LAMMPS' velocity Verlet: {:.5})",
        lammps_temperature(0.05).value
    );
    assert!((t - 1.0).abs() < 4.0 * err, "T = {t} ± {err}");
    assert!(err < 0.002, "too noisy to tell: ± {err}");
}
