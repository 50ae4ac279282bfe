//! Physical laws of the marble colloid (paper Eqs. 5–15).
#![allow(clippy::needless_range_loop)]

mod common;
use common::*;
use marble_core::colloid::{self, cross, dot, lj_force, surface_weight, ColloidParams, COLLOID_ID};
use marble_core::scene::{Coupling, Weight};
use marble_core::sim::{Simulation, StepError};
use marble_core::solvent::forces_half;

const SMALL: &[&str] = &["box.length=12.0", "run.seed=11"];

/// The fast path's colloid part (the cell-list colloid shell inside the step's force pass)
/// equals the plain reference (every bead checked against the colloid) for each coupling,
/// weight and lever arm: the step's bead forces minus the step's solvent pair forces (whose own
/// check against the all-pairs reference is in solvent_physics.rs) are the reference's.
#[test]
fn colloid_forces_match_all_beads_reference() {
    for extra in [
        &["colloid.coupling=tunable-slip"][..],
        &["colloid.coupling=transverse", "colloid.weight=linear"][..],
        &[
            "colloid.coupling=central",
            "colloid.torque_arm=bead",
            "colloid.lj.cutoff=wca",
        ][..],
    ] {
        let mut sets = SMALL.to_vec();
        sets.extend_from_slice(extra);
        let sc = scene(&sets);
        let mut sim = run_steps(&sc, 30, 2);
        sim.compute_forces(true).unwrap();
        let c = sim.colloids[0].clone();
        let spec = sc.colloid.as_ref().unwrap();
        let view = sim.beads();
        let n = sim.x.len();
        let (mut px, mut py, mut pz) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        forces_half::<false>(
            &sim.cells, &view, &sim.pair, &sim.key, sim.step, &mut px, &mut py, &mut pz,
        );
        let f_pairs: Vec<[f64; 3]> = (0..n).map(|i| [px[i], py[i], pz[i]]).collect();
        let p = ColloidParams {
            spec,
            kt: sc.kt,
            dt: sc.dt,
            length: sc.box_lengths,
            explicit_surface: true,
            id: COLLOID_ID,
        };
        let (f_col, total) = colloid::forces_all_beads(
            &p,
            &c,
            [&sim.x, &sim.y, &sim.z],
            [&sim.vx, &sim.vy, &sim.vz],
            &sim.id,
            &sim.key,
            sim.step,
        )
        .unwrap();
        let mut worst = 0.0f64;
        for i in 0..sim.x.len() {
            for (a, f) in [&sim.fx, &sim.fy, &sim.fz].iter().enumerate() {
                worst = worst.max((f[i] - f_pairs[i][a] - f_col[i][a]).abs());
            }
        }
        assert!(worst < 1e-10, "{extra:?}: bead force difference {worst:e}");
        for a in 0..3 {
            let fc = total.force[a] + spec.external_force[a];
            assert!(
                (c.force[a] - fc).abs() < 1e-9 * fc.abs().max(1.0),
                "{extra:?}: colloid force {} vs {fc}",
                c.force[a]
            );
            assert!((c.torque[a] - total.torque[a]).abs() < 1e-9 * total.torque[a].abs().max(1.0));
        }
        // The shell is not empty: the comparison tested something.
        assert!(f_col.iter().filter(|f| f.iter().any(|v| *v != 0.0)).count() > 100);
    }
}

/// Each coupling's force on a hand-placed bead equals a direct evaluation of its equation
/// (Eqs. 8–9, 10–11, 12–13 with v_A of Eq. 6), noise included; the colloid receives exactly the
/// reaction, and the torque is r_OA × F_Ai (surface arm) or (r_i − r_O) × F_Ai (bead arm), the
/// same lever as in v_A = v_O + ω × r.
#[test]
fn surface_coupling_forces_follow_their_equations() {
    let r_o = [10.0, 10.0, 10.0];
    let bead = [12.6, 11.6, 9.4]; // r = 3.11: inside the coupling shell, beyond the LJ cutoff
    let v_i = [0.3, -1.1, 0.7];
    for (name, coupling) in [
        ("tunable-slip", Coupling::TunableSlip),
        ("transverse", Coupling::Transverse),
        ("central", Coupling::Central),
    ] {
        for arm in ["surface", "bead"] {
            let coupling_set = format!("colloid.coupling={name}");
            let arm_set = format!("colloid.torque_arm={arm}");
            let sc = scene(&[
                &coupling_set,
                &arm_set,
                "colloid.gamma=4.0",
                "run.kT=1.5",
                "run.dt=0.02",
            ]);
            let spec = sc.colloid.clone().unwrap();
            let mut c = colloid::ColloidState::at_centre([20.0; 3]);
            c.velocity = [0.05, 0.02, -0.03];
            c.omega = [0.01, -0.04, 0.02];
            let key = marble_core::philox::NoiseKey::new(99);
            let p = ColloidParams {
                spec: &spec,
                kt: 1.5,
                dt: 0.02,
                length: [20.0; 3],
                explicit_surface: true,
                id: COLLOID_ID,
            };
            let (f_bead, total) = colloid::forces_all_beads(
                &p,
                &c,
                [&[bead[0]], &[bead[1]], &[bead[2]]],
                [&[v_i[0]], &[v_i[1]], &[v_i[2]]],
                &[5],
                &key,
                17,
            )
            .unwrap();
            // Direct evaluation.
            let d = [bead[0] - r_o[0], bead[1] - r_o[1], bead[2] - r_o[2]];
            let r = dot(d, d).sqrt();
            let e = d.map(|q| q / r);
            let r_oa = e.map(|q| 3.0 * q);
            // The contact-point velocity uses the torque's lever (module doc of colloid).
            let lever = if arm == "surface" { r_oa } else { d };
            let v_a = [0, 1, 2].map(|k| c.velocity[k] + cross(c.omega, lever)[k]);
            let dv = [0, 1, 2].map(|k| v_i[k] - v_a[k]);
            let w = (1.0 - (r - 3.0) / 1.0).powi(2);
            let xi = key.surface(17, 5, COLLOID_ID);
            let amp = (2.0 * 1.5 * 4.0 * w).sqrt() / 0.02f64.sqrt();
            let expected: [f64; 3] = match coupling {
                Coupling::TunableSlip => [0, 1, 2].map(|k| -4.0 * w * dv[k] + amp * xi[k]),
                Coupling::Transverse => {
                    // P = I − e⊗e applied to both terms.
                    let p_dv = [0, 1, 2].map(|k| dv[k] - dot(dv, e) * e[k]);
                    let p_xi = [0, 1, 2].map(|k| xi[k] - dot(xi, e) * e[k]);
                    [0, 1, 2].map(|k| -4.0 * w * p_dv[k] + amp * p_xi[k])
                }
                Coupling::Central => {
                    [0, 1, 2].map(|k| (-4.0 * w * dot(dv, e) + amp * xi[0]) * e[k])
                }
            };
            for k in 0..3 {
                assert!(
                    (f_bead[0][k] - expected[k]).abs() < 1e-12,
                    "{name}: F_iA[{k}] {} vs {}",
                    f_bead[0][k],
                    expected[k]
                );
                assert_eq!(total.force[k], -f_bead[0][k], "{name}: reaction");
            }
            let tq = cross(lever, expected.map(|q| -q));
            for k in 0..3 {
                assert!(
                    (total.torque[k] - tq[k]).abs() < 1e-12,
                    "{name}/{arm}: torque"
                );
            }
        }
    }
    // The weights and the repulsion at their special points.
    assert_eq!(surface_weight(1.0, 1.0, Weight::Squared), 0.0);
    assert!((surface_weight(0.25, 1.0, Weight::Squared) - 0.5625).abs() < 1e-15);
    assert!((surface_weight(0.25, 1.0, Weight::Linear) - 0.75).abs() < 1e-15);
    assert!((lj_force(3.0, 1.0, 1.0, 2.0, 1.0) - 24.0).abs() < 1e-12);
    // Force = −dV/dr by central finite difference inside the range.
    for r in [2.3, 2.6, 2.9] {
        let h = 1e-6;
        let fd = -(colloid::lj_energy(r + h, 1.0, 1.0, 2.0, 1.0)
            - colloid::lj_energy(r - h, 1.0, 1.0, 2.0, 1.0))
            / (2.0 * h);
        assert!((fd - lj_force(r, 1.0, 1.0, 2.0, 1.0)).abs() < 1e-5 * fd.abs().max(1.0));
    }
}

/// Reaction forces on the beads sum to minus the colloid's solvent force, so the total linear
/// momentum (beads + colloid) is conserved to round-off, with and without an external force
/// (balanced by −F/N_s on every bead).
#[test]
fn linear_momentum_conserved_with_colloid() {
    for extra in [
        &[][..],
        &["colloid.external_force=[5.0, -2.0, 1.0]"][..],
        &["colloid.coupling=transverse", "colloid.torque_arm=bead"][..],
    ] {
        let mut sets = SMALL.to_vec();
        sets.extend_from_slice(extra);
        let sc = scene(&sets);
        let mut sim = Simulation::new(&sc).unwrap();
        let mut worst = 0.0f64;
        for _ in 0..500 {
            sim.step(false).unwrap();
            for p in sim.observables().momentum {
                worst = worst.max(p.abs());
            }
        }
        let per = worst / (sim.n_solvent() + 1) as f64;
        println!("{extra:?}: largest |P_a|/N = {per:.3e}");
        assert!(per < 1e-10, "{extra:?}: momentum per particle {per:e}");
    }
}

/// With γ = 0 the surface exerts no tangential force: the torque is exactly zero and ω keeps
/// its initial value bit for bit (the repulsion is central).
#[test]
fn full_slip_colloid_keeps_its_angular_velocity() {
    let sc = scene(&[SMALL[0], SMALL[1], "colloid.gamma=0.0"]);
    let mut sim = Simulation::new(&sc).unwrap();
    let w0 = sim.colloids[0].omega;
    assert!(w0.iter().any(|w| *w != 0.0));
    for _ in 0..300 {
        sim.step(false).unwrap();
        let c = &sim.colloids[0];
        assert_eq!(c.torque, [0.0; 3]);
        assert_eq!(c.omega, w0);
    }
    // The colloid still feels the solvent through the repulsion.
    assert!(sim.colloids[0].force.iter().any(|f| *f != 0.0));
}

/// Block means of the colloid's kinetic temperatures in one run.
struct Temperatures {
    /// M⟨v²⟩/3 (ε) ± block error.
    trans: (f64, f64),
    /// I⟨ω²⟩/3 (ε) ± block error.
    rot: (f64, f64),
    /// The solvent's kinetic temperature (ε) ± block error.
    solvent: (f64, f64),
    /// kT_s (1 − M/(M + N_s m)): equipartition of M v²/2 with the total momentum held at
    /// zero (N_s + 1 particles, 3 constraints), at the solvent's measured temperature T_s.
    expect_trans: f64,
    /// I ω²/3 of the first and the last step (ε), for couplings without torque.
    rot_first_last: (f64, f64),
}

/// Runs `equilibration` then `steps` steps of the scene on one thread and block-averages the
/// colloid's M v²/3 and I ω²/3 and the solvent temperature over 20 blocks (blocks of ≥ 200
/// steps, long against the few-step velocity relaxation of the colloids used here).
fn temperatures(sets: &[&str], equilibration: usize, steps: usize) -> Temperatures {
    let sc = scene(sets);
    let spec = sc.colloid.clone().unwrap();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let (tt, tr, ts) = pool.install(|| {
        let mut sim = Simulation::new(&sc).unwrap();
        for _ in 0..equilibration {
            sim.step(false).unwrap();
        }
        let (mut tt, mut tr, mut ts) = (Vec::new(), Vec::new(), Vec::new());
        for _ in 0..steps {
            sim.step(false).unwrap();
            let o = sim.observables();
            tt.push(o.colloid_translational);
            tr.push(o.colloid_rotational);
            ts.push(o.temperature);
        }
        (tt, tr, ts)
    });
    let block = |x: &[f64]| {
        let e = marble_core::stats::block_mean(x, 20);
        (e.value, e.stderr.unwrap())
    };
    let solvent = block(&ts);
    let n = sc.n_solvent() as f64;
    Temperatures {
        trans: block(&tt),
        rot: block(&tr),
        solvent,
        expect_trans: solvent.0 * (1.0 - spec.mass / (spec.mass + n)),
        rot_first_last: (tr[0], tr[tr.len() - 1]),
    }
}

/// Asserts |value − expected| < 4 block errors and that the error is below `max_err` (the
/// test must be able to see a 10 % deviation).
fn assert_within(what: &str, (value, err): (f64, f64), expected: f64, max_err: f64) {
    assert!(
        (value - expected).abs() < 4.0 * err,
        "{what}: {value:.4} ± {err:.4}, expected {expected:.4} ({:.1} σ)",
        (value - expected) / err
    );
    assert!(err < max_err, "{what}: too noisy to test (± {err:.4})");
}

/// The explicit (velocity-Verlet) surface coupling of one coupling: equipartition of the
/// colloid's translation and rotation for both weights and both torque arms, the
/// fluctuation–dissipation test of the coupling (module doc of marble_core::colloid: friction
/// and noise use the same lever). Expected values: M⟨v²⟩/3 = T_s (1 − M/(M + N_s)) and
/// I⟨ω²⟩/3 = T_s (equipartition at the solvent's measured temperature T_s, which carries
/// velocity Verlet's own +0.8 % at dt = 0.01, `thermostat_reaches_target_temperature`).
/// Tolerance 4 block errors (each about 2.5 %), and the error must be below 4 %. A light
/// colloid (M = 25, I = 150) relaxes within a few steps, which makes 4000 steps in the
/// smallest box (L = 10.2; the colloid's reach plus r_c must stay below L/2) enough; its
/// surface friction rates ζΔt/M and ζ_rΔt/I are 0.1–0.35 (squared and linear weight), where
/// the explicit coupling is still accurate (at ζ_rΔt/I ≈ 1.2 it ran 2 % cold). The central coupling
/// (force along r̂, lever along r̂) exerts no torque: ω is not thermalised and must keep its
/// initial value.
fn explicit_equipartition(coupling: &str) {
    let coupling_set = format!("colloid.coupling={coupling}");
    for weight in ["squared", "linear"] {
        for arm in ["surface", "bead"] {
            let weight_set = format!("colloid.weight={weight}");
            let arm_set = format!("colloid.torque_arm={arm}");
            let t = temperatures(
                &[
                    "box.length=10.2",
                    "run.seed=11",
                    "colloid.mass=25.0",
                    "colloid.inertia=150.0",
                    &coupling_set,
                    &weight_set,
                    &arm_set,
                ],
                300,
                4_000,
            );
            let tag = format!("{coupling}/{weight}/{arm}");
            println!(
                "{tag}: M<v²>/3 = {:.4} ± {:.4} (expected {:.4}), I<ω²>/3 = {:.4} ± {:.4}, T_s = {:.4} ± {:.4}",
                t.trans.0, t.trans.1, t.expect_trans, t.rot.0, t.rot.1, t.solvent.0, t.solvent.1
            );
            assert_within(
                &format!("{tag}: translation"),
                t.trans,
                t.expect_trans,
                0.04,
            );
            if coupling == "central" {
                // Only the rounding of r̂ × r̂ ≠ 0 is left.
                let (first, last) = t.rot_first_last;
                assert!(
                    (first - last).abs() < 1e-9 * first,
                    "{tag}: I ω²/3 went from {first} to {last}"
                );
            } else {
                assert_within(&format!("{tag}: rotation"), t.rot, t.solvent.0, 0.04);
            }
        }
    }
}

#[test]
fn explicit_tunable_slip_equipartition_for_both_weights_and_arms() {
    explicit_equipartition("tunable-slip");
}

#[test]
fn explicit_transverse_equipartition_for_both_weights_and_arms() {
    explicit_equipartition("transverse");
}

#[test]
fn explicit_central_equipartition_for_both_weights_and_arms() {
    explicit_equipartition("central");
}

/// The implicit surface coupling of the Shardlow integrator samples equipartition where the
/// explicit one cannot be used: γ = 20 and 100 at Δt = 0.03 and 0.05 (γΔt up to 5 per pair),
/// with the light colloid of the explicit tests (M = 25, I = 150: colloid friction rates
/// ζΔt/M up to 20 per step; tunable slip, squared weight; bead arm at γ = 100). The paper's
/// colloid relaxes hydrodynamically in I/(8πηR³) ≈ 1.5 τ and M/(6πηR) ≈ 5 τ, too slowly for a
/// short test; the light one in 0.2–0.4 τ. Expected values: M⟨v²⟩/3 = T_s (1 − M/(M + N_s)),
/// I⟨ω²⟩/3 = T_s, and the solvent's T_s = kT (Shardlow's sweep keeps the Maxwell–Boltzmann
/// distribution; with the colloid, T_s is 0.15–0.25 % low at Δt ≥ 0.03 in long runs,
/// docs/surface-coupling.md, below these runs' resolution). Tolerance 4 block errors, errors
/// below 4 % (4000 steps at L = 10.2). At Δt = 0.05 the LJ wall has the
/// continuous WCA cutoff: with the printed cutoff (force jump 24 ε/σ) the velocity-Verlet part
/// blows up at Δt = 0.05 within a few hundred steps for either integrator
/// (docs/surface-coupling.md); that limit is the wall's, not the coupling's.
#[test]
fn shardlow_surface_coupling_samples_equipartition_at_large_dt() {
    for (gamma, dt, arm, lj_cutoff) in [
        ("20.0", "0.03", "surface", "1.0"),
        ("20.0", "0.05", "surface", "\"wca\""),
        ("100.0", "0.03", "bead", "1.0"),
        ("100.0", "0.05", "bead", "\"wca\""),
    ] {
        let sets = [
            "box.length=10.2".to_string(),
            "run.seed=12".to_string(),
            "run.integrator=shardlow".to_string(),
            "colloid.mass=25.0".to_string(),
            "colloid.inertia=150.0".to_string(),
            format!("colloid.gamma={gamma}"),
            format!("run.dt={dt}"),
            format!("colloid.torque_arm={arm}"),
            format!("colloid.lj.cutoff={lj_cutoff}"),
        ];
        let sets: Vec<&str> = sets.iter().map(|s| s.as_str()).collect();
        let t = temperatures(&sets, 200, 4_000);
        let tag = format!("shardlow γ = {gamma}, dt = {dt}, {arm} arm, LJ cutoff {lj_cutoff}");
        println!(
            "{tag}: M<v²>/3 = {:.4} ± {:.4} (expected {:.4}), I<ω²>/3 = {:.4} ± {:.4}, T_s = {:.5} ± {:.5}",
            t.trans.0, t.trans.1, t.expect_trans, t.rot.0, t.rot.1, t.solvent.0, t.solvent.1
        );
        assert_within(
            &format!("{tag}: translation"),
            t.trans,
            t.expect_trans,
            0.04,
        );
        assert_within(&format!("{tag}: rotation"), t.rot, t.solvent.0, 0.04);
        assert_within(&format!("{tag}: solvent"), t.solvent, 1.0, 0.01);
    }
}

/// The Shardlow sweep of the surface coupling alone (one call on a state after 20 steps at
/// γ = 20, Δt = 0.05) exchanges momentum between the beads and the colloid: the total
/// Σ m Δv_i + M Δv_O is zero to rounding (1e-12 of Σ|m Δv_i|), for both arms and all three
/// couplings; with the bead arm (and for the torque-free central coupling) so is the change of
/// the angular momentum about O, Σ d_i × m Δv_i + I Δω (1e-12 of Σ|d_i||m Δv_i| + I|Δω|),
/// while the surface arm (Eq. 15) changes it by more than 10⁻³ of that (the check can fail). The sweep touches a few hundred beads.
#[test]
fn shardlow_surface_sweep_conserves_momentum_and_bead_arm_angular_momentum() {
    for coupling in ["tunable-slip", "transverse", "central"] {
        for arm in ["surface", "bead"] {
            let coupling_set = format!("colloid.coupling={coupling}");
            let arm_set = format!("colloid.torque_arm={arm}");
            let sc = scene(&[
                "box.length=11.0",
                "run.integrator=shardlow",
                "run.dt=0.05",
                "colloid.gamma=20.0",
                &coupling_set,
                &arm_set,
            ]);
            let mut sim = run_steps(&sc, 20, 1);
            let spec = sc.colloid.clone().unwrap();
            let before = sim.colloids[0].clone();
            let mut after = before.clone();
            let (vx0, vy0, vz0) = (sim.vx.clone(), sim.vy.clone(), sim.vz.clone());
            let p = ColloidParams {
                spec: &spec,
                kt: sc.kt,
                dt: sc.dt,
                length: sc.box_lengths,
                explicit_surface: false,
                id: COLLOID_ID,
            };
            colloid::shardlow_sweep(
                &p,
                &mut after,
                &sim.cells,
                [&sim.x, &sim.y, &sim.z],
                [&mut sim.vx, &mut sim.vy, &mut sim.vz],
                &sim.id,
                &sim.key,
                sim.step,
                false,
            );
            let l = sc.cubic_length().unwrap();
            let (mut dp, mut scale_p, mut dl, mut scale_l, mut touched) =
                ([0.0; 3], 0.0, [0.0; 3], 0.0, 0);
            for i in 0..sim.x.len() {
                let dv = [sim.vx[i] - vx0[i], sim.vy[i] - vy0[i], sim.vz[i] - vz0[i]];
                if dv == [0.0; 3] {
                    continue;
                }
                touched += 1;
                let d = [sim.x[i], sim.y[i], sim.z[i]]
                    .iter()
                    .zip(before.position)
                    .map(|(q, o)| {
                        let dd = q - o;
                        dd - l * (dd / l).round()
                    })
                    .collect::<Vec<f64>>();
                let d = [d[0], d[1], d[2]];
                let tq = cross(d, dv);
                for k in 0..3 {
                    dp[k] += dv[k];
                    dl[k] += tq[k];
                }
                scale_p += dot(dv, dv).sqrt();
                scale_l += (dot(d, d) * dot(dv, dv)).sqrt();
            }
            let dw = [0, 1, 2].map(|k| after.omega[k] - before.omega[k]);
            for k in 0..3 {
                dp[k] += spec.mass * (after.velocity[k] - before.velocity[k]);
                dl[k] += spec.inertia * dw[k];
            }
            scale_l += spec.inertia * dot(dw, dw).sqrt();
            let (dp, dl) = (dot(dp, dp).sqrt(), dot(dl, dl).sqrt());
            let tag = format!("{coupling}/{arm}");
            println!("{tag}: {touched} beads, |ΔP| = {dp:.2e} of {scale_p:.2e}, |ΔL| = {dl:.2e} of {scale_l:.2e}");
            assert!(touched > 100, "{tag}: only {touched} beads changed");
            assert!(dp < 1e-12 * scale_p, "{tag}: momentum changed by {dp:e}");
            match (arm, coupling) {
                ("bead", _) | (_, "central") => {
                    assert!(
                        dl < 1e-12 * scale_l,
                        "{tag}: angular momentum changed by {dl:e}"
                    )
                }
                _ => assert!(dl > 1e-3 * scale_l, "{tag}: ΔL = {dl:e} unexpectedly small"),
            }
        }
    }
}

/// A bead inside the hard core (r ≤ r₀) stops the run with an error naming the step and the
/// bead, never a NaN.
#[test]
fn bead_inside_hard_core_is_a_fatal_overlap() {
    let sc = scene(SMALL);
    let mut sim = Simulation::new(&sc).unwrap();
    let c = sim.colloids[0].position;
    sim.x[0] = c[0] + 1.5;
    sim.y[0] = c[1];
    sim.z[0] = c[2];
    let bead = sim.id[0];
    // Re-sort happens inside step(); place it so it stays inside after one drift.
    sim.vx[0] = 0.0;
    sim.vy[0] = 0.0;
    sim.vz[0] = 0.0;
    match sim.step(false) {
        Err(StepError::Overlap {
            step,
            bead: b,
            distance,
        }) => {
            assert_eq!(step, 1);
            assert_eq!(b, bead);
            assert!(distance < 2.0);
            let msg = StepError::Overlap {
                step,
                bead: b,
                distance,
            }
            .to_string();
            assert!(
                msg.starts_with(&format!(
                    "step 1: solvent bead {bead} entered the colloid's hard core"
                )),
                "{msg}"
            );
        }
        other => panic!("expected an overlap, got {other:?}"),
    }
}

/// The colloid is integrated in wrapped coordinates with integer image counts, so a colloid
/// that has crossed the box 10¹² times follows exactly the same trajectory: wrapped position
/// and velocity bit for bit, image counts offset by exactly the initial offset.
#[test]
fn colloid_trajectory_does_not_depend_on_its_image_count() {
    let sc = scene(SMALL);
    let mut a = Simulation::new(&sc).unwrap();
    let mut b = Simulation::new(&sc).unwrap();
    b.colloids[0].image = [1_000_000_000_000, -1_000_000_000_000, 7];
    for _ in 0..200 {
        a.step(false).unwrap();
        b.step(false).unwrap();
    }
    let (ca, cb) = (a.colloids[0].clone(), b.colloids[0].clone());
    assert_eq!(ca.position, cb.position);
    assert_eq!(ca.velocity, cb.velocity);
    let off = [1_000_000_000_000i64, -1_000_000_000_000, 7];
    for k in 0..3 {
        assert_eq!(cb.image[k] - ca.image[k], off[k]);
    }
}

/// An f64 as m · 2^e with an integer m (|m| < 2⁵³).
fn exact_parts(x: f64) -> (i128, i32) {
    let b = x.to_bits();
    let sign = if b >> 63 == 1 { -1 } else { 1 };
    let e = ((b >> 52) & 0x7ff) as i32;
    let f = (b & ((1 << 52) - 1)) as i128;
    if e == 0 {
        (sign * f, -1074)
    } else {
        (sign * (f | 1 << 52), e - 1075)
    }
}

/// Whether `r` is the f64 nearest to position + image · L, computed exactly in integers.
fn is_correctly_rounded(r: f64, position: f64, image: i64, length: f64) -> bool {
    let ((mp, ep), (ml, el), (mr, er)) =
        (exact_parts(position), exact_parts(length), exact_parts(r));
    let e0 = ep.min(el).min(er);
    let exact = (mp << (ep - e0)) + image as i128 * (ml << (el - e0));
    let d = exact - (mr << (er - e0));
    // Half an ulp of r, or of the next f64 towards zero when r is a power of two and the
    // exact value lies below it in magnitude (the spacing halves there).
    let toward_zero = d != 0 && d.signum() != mr.signum();
    let below = (mr.abs() == 1 << 52 && toward_zero) as i32;
    4 * d.abs() <= 1i128 << (er - e0 + 1 - below)
}

/// `ColloidState::unwrapped` is the nearest f64 to the exact position + image · L for image
/// counts up to 10¹² and both signs (checked against exact integer arithmetic on 2000 random
/// cases); the plain `position + image as f64 * L`, rounded twice, is not (it misses in some of
/// the same cases, which shows that the check can fail).
#[test]
fn unwrapped_colloid_position_is_correctly_rounded_for_large_image_counts() {
    let mut c = colloid::ColloidState::at_centre([11.3; 3]);
    let (mut fused_misses, mut plain_misses) = (0, 0);
    for k in 0..2000u32 {
        let w = marble_core::philox::philox4x32_10([k, 0, 0, 0], [5, 6]);
        let length = 8.0 + 7.9 * (w[3] as f64 / 4_294_967_296.0);
        c.position = [0, 1, 2].map(|a| length * (0.5 + 0.49 * (w[a] as f64 / 4_294_967_296.0)));
        c.image = [0, 1, 2].map(|a| {
            let m = (w[a] as i64 * 232_831) % 1_000_000_000_000;
            if (w[3] >> a) & 1 == 1 {
                -m
            } else {
                m
            }
        });
        let u = c.unwrapped([length; 3]);
        for a in 0..3 {
            fused_misses += !is_correctly_rounded(u[a], c.position[a], c.image[a], length) as u32;
            let plain = c.position[a] + c.image[a] as f64 * length;
            plain_misses += !is_correctly_rounded(plain, c.position[a], c.image[a], length) as u32;
        }
    }
    assert_eq!(fused_misses, 0);
    assert!(plain_misses > 0, "the exactness check never fails");
}
