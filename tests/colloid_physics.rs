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
        let c = sim.colloid.clone().unwrap();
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
            length: sc.box_length,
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
/// reaction, and the torque is r_OA × F_Ai (surface arm) or (r_i − r_O) × F_Ai (bead arm).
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
            let mut c = colloid::ColloidState::at_centre(20.0);
            c.velocity = [0.05, 0.02, -0.03];
            c.omega = [0.01, -0.04, 0.02];
            let key = marble_core::philox::NoiseKey::new(99);
            let p = ColloidParams {
                spec: &spec,
                kt: 1.5,
                dt: 0.02,
                length: 20.0,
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
            let v_a = [0, 1, 2].map(|k| c.velocity[k] + cross(c.omega, r_oa)[k]);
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
            let lever = if arm == "surface" { r_oa } else { d };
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
    let w0 = sim.colloid.as_ref().unwrap().omega;
    assert!(w0.iter().any(|w| *w != 0.0));
    for _ in 0..300 {
        sim.step(false).unwrap();
        let c = sim.colloid.as_ref().unwrap();
        assert_eq!(c.torque, [0.0; 3]);
        assert_eq!(c.omega, w0);
    }
    // The colloid still feels the solvent through the repulsion.
    assert!(sim
        .colloid
        .as_ref()
        .unwrap()
        .force
        .iter()
        .any(|f| *f != 0.0));
}

/// Equipartition (fluctuation–dissipation of the surface coupling): M⟨v²⟩/3 and I⟨ω²⟩/3 equal
/// kT within 3 standard errors. With zero total momentum the translational value is
/// kT (1 − M/(M + N m)); both carry the solvent's small velocity-Verlet bias (+0.6–0.8 % at
/// dt = 0.01, see `thermostat_reaches_target_temperature`). A lighter colloid (M = 100, the
/// paper's I = 1221.45) relaxes in about 0.3 τ, which makes the test affordable; much lighter
/// ones need a smaller dt (the surface friction rate ζ/M times dt must stay ≪ 1: at I = 40,
/// ζ_r Δt/I ≈ 1.2 and I⟨ω²⟩/3 came out 2 % low).
#[test]
fn colloid_equipartition_translation_and_rotation() {
    let sc = scene(&[
        SMALL[0],
        SMALL[1],
        "colloid.mass=100.0",
        "colloid.inertia=1221.45",
    ]);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    let (tt, tr, ts) = pool.install(|| {
        let mut sim = Simulation::new(&sc).unwrap();
        for _ in 0..1000 {
            sim.step(false).unwrap();
        }
        let (mut tt, mut tr, mut ts) = (Vec::new(), Vec::new(), Vec::new());
        for _ in 0..30000 {
            sim.step(false).unwrap();
            let o = sim.observables();
            tt.push(o.colloid_translational);
            tr.push(o.colloid_rotational);
            ts.push(o.temperature);
        }
        (tt, tr, ts)
    });
    let n = sc.n_solvent() as f64;
    let block_mean = |x: &[f64]| {
        let e = marble_core::stats::block_mean(x, 20);
        (e.value, e.stderr.unwrap())
    };
    let (t_s, _) = block_mean(&ts);
    let expect_t = t_s * (1.0 - 100.0 / (100.0 + n));
    let (a, ea) = block_mean(&tt);
    let (b, eb) = block_mean(&tr);
    println!("M<v²>/3 = {a:.4} ± {ea:.4} (expected {expect_t:.4}); I<ω²>/3 = {b:.4} ± {eb:.4} (expected {t_s:.4})");
    assert!(
        (a - expect_t).abs() < 3.0 * ea,
        "translational {a} ± {ea} vs {expect_t}"
    );
    assert!((b - t_s).abs() < 3.0 * eb, "rotational {b} ± {eb} vs {t_s}");
    assert!(ea < 0.05 && eb < 0.05, "too noisy to test: {ea}, {eb}");
}

/// A bead inside the hard core (r ≤ r₀) stops the run with an error naming the step and the
/// bead, never a NaN.
#[test]
fn bead_inside_hard_core_is_a_fatal_overlap() {
    let sc = scene(SMALL);
    let mut sim = Simulation::new(&sc).unwrap();
    let c = sim.colloid.as_ref().unwrap().position;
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
    b.colloid.as_mut().unwrap().image = [1_000_000_000_000, -1_000_000_000_000, 7];
    for _ in 0..200 {
        a.step(false).unwrap();
        b.step(false).unwrap();
    }
    let (ca, cb) = (a.colloid.unwrap(), b.colloid.unwrap());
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
    let mut c = colloid::ColloidState::at_centre(11.3);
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
        let u = c.unwrapped(length);
        for a in 0..3 {
            fused_misses += !is_correctly_rounded(u[a], c.position[a], c.image[a], length) as u32;
            let plain = c.position[a] + c.image[a] as f64 * length;
            plain_misses += !is_correctly_rounded(plain, c.position[a], c.image[a], length) as u32;
        }
    }
    assert_eq!(fused_misses, 0);
    assert!(plain_misses > 0, "the exactness check never fails");
}
