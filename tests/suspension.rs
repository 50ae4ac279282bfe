//! Several colloids: the lattice scene, the colloid–colloid repulsion, and the engine's
//! periodicity (a lattice of n³ colloids in a box of side nL is n³ copies of one colloid in L).
#![allow(clippy::needless_range_loop)]

mod common;
use common::*;
use marble_core::colloid::{all_pairs, contact_forces, contact_pairs, lj_force, ColloidState};
use marble_core::frames::{frame_fields_n, TrajectoryReader, FRAMES_FILE};
use marble_core::run::{run, RunConfig};
use marble_core::scene::{Scene, WCA_CUTOFF};
use marble_core::sim::Simulation;

/// The one-line refusal of the built-in scene with these overrides.
fn refusal(sets: &[&str]) -> String {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    Scene::builtin()
        .with_overrides(&sets)
        .unwrap_err()
        .to_string()
}

/// A radius for which 4πR³ρ/3 at ρ = 3 is the whole number 339 (4πR³ = 339), so that a box of
/// side 2L with 8 colloids holds exactly 8 times the beads of the box of side L with one.
fn whole_bead_radius() -> f64 {
    (339.0 / (4.0 * std::f64::consts::PI)).cbrt()
}

/// Periodicity, exactly: with the noise switched off (kT = 10⁻³⁰⁰, so every random force and
/// initial velocity is below 10⁻¹⁴⁰ of the flow), a box of side 2L holding 8 colloids on the
/// lattice and 8 periodic copies of the beads of a box of side L with one colloid evolves as
/// that box: each colloid follows the single colloid (shifted by its lattice vector) to
/// rounding, with the colloid driven by a constant force so that the solvent flows. The
/// periodic images of a one-colloid box are such a lattice, so this is what the lattice's
/// colloid shells, force balance (−8F/(8N_s) = −F/N_s per bead) and bookkeeping must give.
/// Velocity Verlet, whose forces are sums over pairs (another order of the same terms, so equal
/// to rounding); the Shardlow sweep updates pairs one after another in the cell order of its
/// box, which differs between the two boxes, so its results differ at O((γΔt)²) and cannot be
/// compared this way.
#[test]
fn a_lattice_of_colloids_evolves_as_the_periodic_images_of_one() {
    let r = whole_bead_radius();
    for integrator in ["velocity-verlet"] {
        let common = [
            format!("colloid.radius={r}"),
            "run.kT=1e-300".to_string(),
            "colloid.external_force=[3.0, 1.0, -2.0]".to_string(),
            "colloid.gamma=5.0".to_string(),
            format!("run.integrator=\"{integrator}\""),
            "run.dt=0.02".to_string(),
        ];
        let one = Scene::builtin()
            .with_overrides(&[common.to_vec(), vec!["box.length=11.0".into()]].concat())
            .unwrap();
        let eight = Scene::builtin()
            .with_overrides(
                &[
                    common.to_vec(),
                    vec!["box.length=22.0".into(), "colloid.lattice=2".into()],
                ]
                .concat(),
            )
            .unwrap();
        let mut a = Simulation::new(&one).unwrap();
        let mut b = Simulation::new(&eight).unwrap();
        let n = a.n_solvent();
        assert_eq!(b.n_solvent(), 8 * n);
        assert_eq!(b.colloids.len(), 8);
        // B's beads: 8 copies of A's, copy (i, j, k) shifted by (i, j, k) L; ids in copy order.
        let l = 11.0;
        let mut k = 0;
        for i in 0..2 {
            for j in 0..2 {
                for m in 0..2 {
                    for q in 0..n {
                        b.x[k] = a.x[q] + i as f64 * l;
                        b.y[k] = a.y[q] + j as f64 * l;
                        b.z[k] = a.z[q] + m as f64 * l;
                        b.vx[k] = a.vx[q];
                        b.vy[k] = a.vy[q];
                        b.vz[k] = a.vz[q];
                        b.id[k] = k as u32;
                        k += 1;
                    }
                }
            }
        }
        for c in b.colloids.iter_mut() {
            let site = c.position;
            *c = ColloidState {
                position: site,
                ..a.colloids[0].clone()
            };
        }
        b.rebuild_cells();
        b.compute_forces(false).unwrap();
        let steps = 300;
        for _ in 0..steps {
            a.step(false).unwrap();
            b.step(false).unwrap();
        }
        let ca = &a.colloids[0];
        let speed = ca.velocity.iter().map(|v| v * v).sum::<f64>().sqrt();
        assert!(
            speed > 1e-3,
            "{integrator}: the driven colloid moves ({speed})"
        );
        let sites = eight.colloid_sites();
        for (k, cb) in b.colloids.iter().enumerate() {
            let ua = ca.unwrapped([l; 3]);
            let ub = cb.unwrapped([2.0 * l; 3]);
            for x in 0..3 {
                let shift = sites[k][x] - 0.5 * l;
                assert!(
                    (ub[x] - shift - ua[x]).abs() < 1e-9,
                    "{integrator}: colloid {k} at {ub:?} against the single one at {ua:?} + {shift}"
                );
                assert!(
                    (cb.velocity[x] - ca.velocity[x]).abs() < 1e-9 * speed.max(1.0),
                    "{integrator}: colloid {k} velocity {:?} against {:?}",
                    cb.velocity,
                    ca.velocity
                );
                assert!(
                    (cb.omega[x] - ca.omega[x]).abs() < 1e-9,
                    "{integrator}: colloid {k} ω {:?} against {:?}",
                    cb.omega,
                    ca.omega
                );
            }
        }
    }
}

/// The colloid–colloid repulsion is the shifted LJ of the surface gap: zero while the surfaces
/// are apart (r ≥ 2R), U'(s) of the WCA at s = r − 2R + 2^(1/6)σ inside, equal and opposite on
/// the two colloids (Newton's third law), across the periodic boundary too; and a pair inside
/// the core is an error naming the two colloids.
#[test]
fn colloid_contact_force_is_the_wca_of_the_surface_gap() {
    let (radius, eps, sigma, l) = (3.0, 1.5, 0.8, 20.0);
    let at = |x: f64, y: f64| ColloidState {
        position: [x, y, 5.0],
        ..ColloidState::at_centre([l; 3])
    };
    // Apart: no force.
    let r2 = [radius; 2];
    let p2 = all_pairs(2);
    let (f, vir) =
        contact_forces(&[at(2.0, 5.0), at(8.0, 5.0)], &r2, &p2, eps, sigma, [l; 3]).unwrap();
    assert_eq!(f, vec![[0.0; 3]; 2]);
    assert_eq!(vir, [0.0; 6]);
    // Overlapping by 0.3 σ across the boundary at x = 0: centre distance 5.7 σ.
    let (f, _) =
        contact_forces(&[at(1.0, 5.0), at(15.3, 5.0)], &r2, &p2, eps, sigma, [l; 3]).unwrap();
    let cutoff = WCA_CUTOFF * sigma;
    let expected = lj_force(5.7, eps, sigma, 2.0 * radius - cutoff, cutoff);
    let s = 5.7 - 2.0 * radius + cutoff;
    let by_hand = 24.0 * eps / s * (2.0 * (sigma / s).powi(12) - (sigma / s).powi(6));
    assert!((expected - by_hand).abs() < 1e-9 * by_hand);
    assert!(by_hand > 0.0);
    // Colloid 0 at x = 1 is pushed to +x (its neighbour is at x = −4.7 through the boundary).
    assert!((f[0][0] - by_hand).abs() < 1e-9 * by_hand, "{:?}", f);
    assert_eq!(f[1][0], -f[0][0]);
    assert_eq!([f[0][1], f[0][2], f[1][1], f[1][2]], [0.0; 4]);
    // Inside the core.
    let e = contact_forces(
        &[at(5.0, 5.0), at(9.0, 5.0), at(5.0, 9.5)],
        &[radius; 3],
        &all_pairs(3),
        eps,
        sigma,
        [l; 3],
    )
    .unwrap_err();
    assert_eq!(e.pair, (0, 1));
    assert!((e.distance - 4.0).abs() < 1e-12);
    // Unequal radii 2 and 3: the gap is measured from R_a + R_b = 5 σ. Apart at 5.0 σ,
    // overlapping by 0.2 σ at 4.8 σ.
    let r23 = [2.0, 3.0];
    let (f, _) = contact_forces(
        &[at(5.0, 5.0), at(10.0, 5.0)],
        &r23,
        &p2,
        eps,
        sigma,
        [l; 3],
    )
    .unwrap();
    assert_eq!(f, vec![[0.0; 3]; 2]);
    let (f, _) =
        contact_forces(&[at(5.0, 5.0), at(9.8, 5.0)], &r23, &p2, eps, sigma, [l; 3]).unwrap();
    let s = 4.8 - 5.0 + cutoff;
    let by_hand = 24.0 * eps / s * (2.0 * (sigma / s).powi(12) - (sigma / s).powi(6));
    assert!(
        (f[1][0] - by_hand).abs() < 1e-9 * by_hand,
        "{:?} against {by_hand}",
        f
    );
}

/// The colloid cell list ([`contact_pairs`]) against all pairs: for 300 random colloids of
/// radii 1–3 σ in boxes from one too small for three cells to one of 30 cells per side, the
/// forces over the cell list's pairs are bit-identical to those over all pairs, and every pair
/// the cell list leaves out is beyond the reach.
#[test]
fn colloid_cell_list_gives_the_all_pairs_forces_bit_for_bit() {
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut uniform = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    for l in [15.0, 19.0, 40.0, 180.0] {
        let n = 300;
        let radii: Vec<f64> = (0..n).map(|_| 1.0 + 2.0 * uniform()).collect();
        let reach = 2.0 * radii.iter().fold(0.0f64, |m, &r| m.max(r));
        // Random centres, kept only where no pair is inside the core (so the forces exist).
        let mut states: Vec<ColloidState> = Vec::new();
        let mut kept = Vec::new();
        for &r in &radii {
            let p = [uniform() * l, uniform() * l, uniform() * l];
            let clear = states
                .iter()
                .zip(&kept)
                .all(|(c, &rc): (&ColloidState, &f64)| {
                    let d2: f64 = (0..3)
                        .map(|a| {
                            let d = p[a] - c.position[a];
                            (d - l * (d / l).round()).powi(2)
                        })
                        .sum();
                    d2.sqrt() > r + rc - 0.5
                });
            if clear {
                states.push(ColloidState {
                    position: p,
                    ..ColloidState::at_centre([l; 3])
                });
                kept.push(r);
            }
        }
        assert!(
            states.len() > 20,
            "L = {l}: {} colloids placed",
            states.len()
        );
        let positions: Vec<[f64; 3]> = states.iter().map(|c| c.position).collect();
        let cells = contact_pairs(&positions, reach, [l; 3]);
        let all = all_pairs(states.len());
        let a = contact_forces(&states, &kept, &cells, 1.0, 1.0, [l; 3]).unwrap();
        let b = contact_forces(&states, &kept, &all, 1.0, 1.0, [l; 3]).unwrap();
        assert_eq!(a, b, "L = {l}");
        let touching = b.0.iter().filter(|f| f.iter().any(|&x| x != 0.0)).count();
        assert!(touching > 0 || l > 100.0, "L = {l}: no contacts exercised");
        for &(i, j) in &all {
            if cells.binary_search(&(i, j)).is_err() {
                let d2: f64 = (0..3)
                    .map(|k| {
                        let d = positions[i][k] - positions[j][k];
                        (d - l * (d / l).round()).powi(2)
                    })
                    .sum();
                assert!(
                    d2.sqrt() >= reach,
                    "L = {l}: pair ({i}, {j}) at {} left out",
                    d2.sqrt()
                );
            }
        }
        if l >= 4.0 * reach {
            assert!(
                cells.len() < all.len(),
                "L = {l}: the cell list pruned nothing"
            );
        }
    }
}

/// Two colloids sent at each other (2 σ/τ apart, across a surface gap of 0.9 σ) are stopped by
/// the contact repulsion: their surfaces meet (centre distance below 2R, so the repulsion
/// acted), never reach its core (no overlap error, no blow-up), and the total momentum, zero at
/// the start, stays zero (the repulsion is a pair force).
#[test]
fn colloids_sent_at_each_other_are_held_apart_by_the_contact_repulsion() {
    // A lattice of 8 in a box of 2 · 6.9 σ: spacings 6.9 σ > 2R = 6 σ.
    let sc = scene(&[
        "box.length=13.8",
        "colloid.lattice=2",
        "run.integrator=\"shardlow\"",
        "run.dt=0.01",
    ]);
    let mut sim = Simulation::new(&sc).unwrap();
    // Colloids 0 (site z = 3.45) and 1 (site z = 10.35) head for each other along z.
    let (v0, v1) = (sim.colloids[0].velocity[2], sim.colloids[1].velocity[2]);
    let mean = 0.5 * (v0 + v1);
    sim.colloids[0].velocity[2] = mean + 1.0;
    sim.colloids[1].velocity[2] = mean - 1.0;
    sim.compute_forces(false).unwrap();
    let p_start = sim.observables().momentum;
    let mut closest = f64::INFINITY;
    for _ in 0..300 {
        if let Err(e) = sim.step(false) {
            panic!("{e}");
        }
        let dz = sim.colloids[1].position[2] - sim.colloids[0].position[2];
        let dz = dz - 13.8 * (dz / 13.8).round();
        let dx = [0, 1].map(|a| sim.colloids[1].position[a] - sim.colloids[0].position[a]);
        closest = closest.min((dz * dz + dx[0] * dx[0] + dx[1] * dx[1]).sqrt());
        let p = sim.observables().momentum;
        for a in 0..3 {
            assert!(
                (p[a] - p_start[a]).abs() < 1e-8,
                "momentum {p:?} from {p_start:?}"
            );
        }
    }
    assert!(
        closest < 6.0,
        "the surfaces never met (closest {closest} σ)"
    );
    assert!(closest > 6.0 - WCA_CUTOFF, "closest {closest} σ");
}

/// Lattice scenes: n³ colloids at ((i + ½)L/n, …), beads for the volume outside all of them,
/// and a one-line refusal of a lattice whose colloids would overlap, of n = 0 and of snapshots
/// (which record one colloid).
#[test]
fn lattice_scenes_place_their_colloids_and_refuse_bad_lattices() {
    let sc = scene(&["box.length=24.0", "colloid.lattice=2"]);
    assert_eq!(sc.n_colloids(), 8);
    let sites = sc.colloid_sites();
    assert_eq!(sites[0], [6.0, 6.0, 6.0]);
    assert_eq!(sites[1], [6.0, 6.0, 18.0]);
    assert_eq!(sites[7], [18.0, 18.0, 18.0]);
    let v = 4.0 / 3.0 * std::f64::consts::PI * 27.0;
    assert_eq!(
        sc.n_solvent(),
        (3.0 * (24f64.powi(3) - 8.0 * v)).round() as usize
    );
    let one = scene(&["box.length=24.0"]);
    assert_eq!(one.colloid_sites(), vec![[12.0; 3]]);
    assert_eq!(scene(&["colloid.enabled=false"]).n_colloids(), 0);
    let sim = Simulation::new(&sc).unwrap();
    for k in 0..sim.n_solvent() {
        for s in &sites {
            let d2: f64 = [sim.x[k] - s[0], sim.y[k] - s[1], sim.z[k] - s[2]]
                .iter()
                .map(|d| {
                    let d = d - 24.0 * (d / 24.0).round();
                    d * d
                })
                .sum();
            assert!(d2 >= 9.0, "bead {k} inside the colloid at {s:?}");
        }
    }
    assert!(refusal(&["box.length=20.0", "colloid.lattice=4"])
        .starts_with("scene key `colloid.lattice` = 4: the lattice spacing box.length/n = 5 σ must exceed the diameter 2·colloid.radius = 6 σ"));
    assert!(refusal(&["colloid.lattice=0"])
        .starts_with("scene key `colloid.lattice` = 0: must be a whole number ≥ 1"));
    assert!(refusal(&[
        "box.length=24.0",
        "colloid.lattice=2",
        "output.snapshot_every=15"
    ])
    .starts_with("scene key `output.snapshot_every` = 15: with 8 colloids a snapshot takes their centres from the frame at its step, so it must be a multiple of output.every = 10"));
}

/// `colloid.lattice = [n_x, n_y, n_z]`: n_x n_y n_z colloids at ((i + ½)L_x/n_x, …) in any box;
/// [n, n, n] is the scalar n; the lattice [1, 1, 4] of an a × a × 4a box evolves as the same
/// four colloids listed in `[[colloids]]`, to the bit; counts of 0, too many colloids along an
/// axis and the scalar form in a non-cubic box are refused in one line.
#[test]
fn a_lattice_per_axis_places_its_sites_along_each_axis() {
    let long = [
        "box.length=[10.5, 10.5, 42.0]",
        "colloid.external_force=[1.0, 0.0, 0.0]",
        "run.equilibration=0",
    ];
    let sc = scene(&[&long[..], &["colloid.lattice=[1, 1, 4]"]].concat());
    assert_eq!(sc.n_colloids(), 4);
    let sites = sc.colloid_sites();
    for (k, s) in sites.iter().enumerate() {
        assert_eq!(*s, [5.25, 5.25, 5.25 + 10.5 * k as f64]);
    }
    let cube = |l: &str| scene(&["box.length=24.0", l]).colloid_sites();
    assert_eq!(cube("colloid.lattice=[2, 2, 2]"), cube("colloid.lattice=2"));
    let mixed = scene(&["box.length=[24.0, 12.0, 36.0]", "colloid.lattice=[2, 1, 3]"]);
    assert_eq!(mixed.n_colloids(), 6);
    assert_eq!(mixed.colloid_sites()[5], [18.0, 6.0, 30.0]);
    let listed: String = sites
        .iter()
        .map(|p| format!("[[colloids]]\nposition = [{}, {}, {}]\n", p[0], p[1], p[2]))
        .collect();
    let text = format!(
        "box.length = [10.5, 10.5, 42.0]\nrun.equilibration = 0\n[colloid]\nexternal_force = [1.0, 0.0, 0.0]\n{listed}"
    );
    let list = Scene::from_toml_str(&text).unwrap();
    let (mut a, mut b) = (
        Simulation::new(&sc).unwrap(),
        Simulation::new(&list).unwrap(),
    );
    a.compute_forces(false).unwrap();
    b.compute_forces(false).unwrap();
    for _ in 0..20 {
        a.step(false).unwrap();
        b.step(false).unwrap();
    }
    assert_eq!(a.colloids.len(), b.colloids.len());
    for (ca, cb) in a.colloids.iter().zip(&b.colloids) {
        assert_eq!(ca.position, cb.position);
        assert_eq!(ca.velocity, cb.velocity);
    }
    for (c, s) in a.colloids.iter().zip(&sites) {
        assert_ne!(c.position, *s, "the colloids have left their sites");
    }
    assert!(refusal(&["box.length=[10.5, 10.5, 42.0]", "colloid.lattice=[1, 1, 8]"])
        .starts_with("scene key `colloid.lattice` = [1, 1, 8]: the spacing along z is 5.25 σ (the box side over 8) and must exceed the diameter 2·colloid.radius = 6 σ"));
    assert!(refusal(&["colloid.lattice=[1, 0, 4]"]).starts_with(
        "scene key `colloid.lattice` = [1, 0, 4]: every count must be a whole number ≥ 1"
    ));
    assert!(refusal(&["box.length=[20.0, 20.0, 40.0]", "colloid.lattice=2"])
        .starts_with("scene key `colloid.lattice` = 2 with `box.length` = [20, 20, 40]: n colloids per side needs a cubic box; give the counts per axis"));
    assert!(refusal(&["colloid.lattice=[1, 4]"])
        .starts_with("scene key `colloid.lattice` = [1, 4]: must be a whole number ≥ 0 (per side) or an array of three"));
}

/// A run of a lattice writes version 2 frames whose fields hold every colloid (`x.k`, …),
/// readable by name, with the first colloid's fields named as in version 1; the colloids'
/// columns agree with the state; the same scene gives the same bytes on 1 and 2 threads, and a
/// run continued from its checkpoint gives the bytes of an uninterrupted one.
#[test]
fn a_lattice_run_records_every_colloid_and_is_reproducible() {
    let sc = scene(&[
        "box.length=14.0",
        "colloid.lattice=2",
        "colloid.radius=2.5",
        "colloid.lj.offset=1.5",
        "run.steps=60",
        "run.equilibration=0",
        "output.every=5",
        "run.integrator=\"shardlow\"",
        "run.dt=0.03",
    ]);
    let base = std::env::temp_dir().join(format!("marble-lattice-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&base);
    let pool = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
    };
    let cfg = |name: &str, threads: usize| RunConfig {
        out_dir: Some(base.join(name)),
        stop: None,
        threads,
        program: String::new(),
    };
    let go = |name: &str, threads: usize, sc: &Scene| {
        pool(threads)
            .install(|| run(sc, &cfg(name, threads), &mut |_| {}))
            .unwrap();
        std::fs::read(base.join(name).join(FRAMES_FILE)).unwrap()
    };
    let one = go("t1", 1, &sc);
    let two = go("t2", 2, &sc);
    assert!(one == two, "frames differ between 1 and 2 threads");
    // 30 steps with a checkpoint, continued to 60: the bytes of the uninterrupted run.
    let short = sc
        .with_overrides(&["run.steps=30".into(), "output.checkpoint_every=30".into()])
        .unwrap();
    go("half", 2, &short);
    pool(2)
        .install(|| {
            marble_core::run::resume(&["run.steps=60".into()], &cfg("half", 2), &mut |_| {})
        })
        .unwrap();
    let resumed = std::fs::read(base.join("half").join(FRAMES_FILE)).unwrap();
    let header = |b: &[u8]| u32::from_le_bytes(b[12..16].try_into().unwrap()) as usize;
    assert!(
        resumed[header(&resumed)..] == one[header(&one)..],
        "the resumed lattice run's frames differ from the uninterrupted run's"
    );
    let mut r = TrajectoryReader::open(&base.join("t1").join(FRAMES_FILE)).unwrap();
    assert_eq!(r.header.version, 2);
    assert_eq!(r.header.n_colloids, 8);
    assert_eq!(r.header.fields, frame_fields_n(8));
    assert_eq!(r.n_records, 13);
    let (x0, x7, vz3) = (
        r.field("x").unwrap(),
        r.field("x.7").unwrap(),
        r.field("vz.3").unwrap(),
    );
    let f = r.frame(0).unwrap();
    let sites = sc.colloid_sites();
    assert_eq!(f.values[x0], sites[0][0]);
    assert_eq!(f.values[x7], sites[7][0]);
    assert!(f.values[vz3].abs() > 0.0 && f.values[vz3].abs() < 1.0);
    // The analysis reads one trajectory per colloid, grouped together (one lattice group).
    let ts = marble_analysis::input::load_all(
        &base.join("t1"),
        &[],
        &marble_analysis::input::Foreign::default(),
    )
    .unwrap();
    assert_eq!(ts.len(), 8);
    for (k, t) in ts.iter().enumerate() {
        assert!(
            t.source.ends_with(&format!("(colloid {k})")),
            "{}",
            t.source
        );
        assert_eq!([t.r[0][0], t.r[1][0], t.r[2][0]], sites[k]);
        assert_eq!(t.params.lattice, [2; 3]);
        assert_eq!(t.params.group_key(), ts[0].params.group_key());
    }
    assert_eq!(ts[3].v[2][0], f.values[vz3]);
    // The centre of mass of the 8 (equal masses), relative to the solvent, on the first only.
    let c = ts[0]
        .collective
        .as_ref()
        .expect("a lattice run has a centre of mass");
    assert_eq!((c.colloids, c.force), (8, [0.0; 3]));
    assert!(ts[1..].iter().all(|t| t.collective.is_none()));
    let u = ts[0].u.as_ref().unwrap();
    for i in [0, 6, 12] {
        for a in 0..3 {
            let mean = ts.iter().map(|t| t.v[a][i]).sum::<f64>() / 8.0;
            assert!((c.velocity[a][i] - (mean - u[a][i])).abs() < 1e-12);
        }
    }
    assert!(ts[0].params.group_key().ends_with("colloids=8 lattice=2"));
    // `marble analyze --per-colloid` marks each colloid as its own group.
    let keys: std::collections::BTreeSet<String> = ts
        .iter()
        .enumerate()
        .map(|(k, t)| {
            let mut p = t.params.clone();
            p.colloid = Some(k as u64);
            p.group_key()
        })
        .collect();
    assert_eq!(keys.len(), 8);
    assert_eq!(ts[0].warnings.len(), 2);
    assert!(ts[0].warnings[1].contains("share one box"));
    let _ = std::fs::remove_dir_all(&base);
}

/// Random placement (`colloid.random` = N): N colloids whose centres lie at least
/// 2R + colloid.contact.sigma apart (minimum image), the same for the same seed and others for
/// another, no bead inside any of them, the run going; refused above φ = 0.3, together with a
/// lattice, and when the box is too full to place them.
#[test]
fn random_placement_keeps_the_colloids_apart_and_depends_on_the_seed_only() {
    let sc = scene(&["box.length=30.0", "colloid.random=12", "run.seed=5"]);
    assert_eq!(sc.n_colloids(), 12);
    let sites = sc.colloid_sites();
    assert_eq!(sites.len(), 12);
    assert_eq!(
        sites,
        scene(&["box.length=30.0", "colloid.random=12", "run.seed=5"]).colloid_sites()
    );
    assert_ne!(
        sites,
        scene(&["box.length=30.0", "colloid.random=12", "run.seed=6"]).colloid_sites()
    );
    let d = |p: &[f64; 3], q: &[f64; 3]| {
        (0..3)
            .map(|a| {
                let x = p[a] - q[a];
                let x = x - 30.0 * (x / 30.0).round();
                x * x
            })
            .sum::<f64>()
            .sqrt()
    };
    for a in 0..12 {
        for b in a + 1..12 {
            assert!(
                d(&sites[a], &sites[b]) >= 7.0,
                "{a}, {b}: {}",
                d(&sites[a], &sites[b])
            );
        }
    }
    let mut sim = Simulation::new(&sc).unwrap();
    for k in 0..sim.n_solvent() {
        for s in &sites {
            assert!(d(&[sim.x[k], sim.y[k], sim.z[k]], s) >= 3.0);
        }
    }
    for _ in 0..20 {
        sim.step(false).unwrap();
    }
    assert!(refusal(&["box.length=20.0", "colloid.random=30"])
        .starts_with("scene key `colloid.random` = 30: volume fraction 0.424"));
    assert!(
        refusal(&["box.length=30.0", "colloid.random=4", "colloid.lattice=2"]).starts_with(
            "scene keys `colloid.random` = 4 and `colloid.lattice` = 2: choose one placement"
        )
    );
    // φ = 0.29 with surfaces kept 10 σ apart cannot be placed.
    assert!(refusal(&[
        "box.length=30.0",
        "colloid.random=69",
        "colloid.contact.sigma=10"
    ])
    .contains("found no place"));
}

/// A `[[colloids]]` scene: each entry sets its own radius, γ, mass and force and takes the rest
/// from `[colloid]`; the beads start outside each colloid's own radius, the balance force is
/// −ΣF_k/N_s, the resolved scene parses back to the same list, and bad entries are refused in
/// one line naming the entry.
#[test]
fn a_colloids_list_gives_each_colloid_its_own_parameters_and_refuses_bad_entries() {
    let text = "box.length = 16.0\n\
                run.steps = 20\n\
                [colloid]\ngamma = 5.0\n\
                [[colloids]]\nposition = [4.0, 8.0, 8.0]\n\
                [[colloids]]\nposition = [12.0, 8.0, 8.0]\nradius = 2.5\ngamma = 0.0\n\
                external_force = [1.0, 0.0, 0.0]\n";
    let scene = Scene::from_toml_str(text).unwrap();
    assert_eq!(scene.n_colloids(), 2);
    let (a, b) = (scene.colloid_spec(0), scene.colloid_spec(1));
    assert_eq!((a.radius, a.gamma, a.external_force), (3.0, 5.0, [0.0; 3]));
    assert_eq!(
        (b.radius, b.gamma, b.external_force),
        (2.5, 0.0, [1.0, 0.0, 0.0])
    );
    let v = |r: f64| 4.0 / 3.0 * std::f64::consts::PI * r * r * r;
    assert!(
        (b.mass - 3.0 * v(2.5)).abs() < 1e-9,
        "auto mass follows the entry's radius"
    );
    assert!((b.inertia - 0.4 * b.mass * 6.25).abs() < 1e-9);
    let expected_n = (3.0 * (16.0f64.powi(3) - v(3.0) - v(2.5))).round() as usize;
    assert_eq!(scene.n_solvent(), expected_n);
    let back = Scene::from_toml_str(&scene.to_resolved_toml()).unwrap();
    assert_eq!(back.colloid_list, scene.colloid_list);

    let sim = Simulation::new(&scene).unwrap();
    assert_eq!(sim.balance, [-1.0 / expected_n as f64, 0.0, 0.0]);
    let closest = |c: [f64; 3]| {
        (0..sim.x.len())
            .map(|i| {
                let p = [sim.x[i], sim.y[i], sim.z[i]];
                (0..3)
                    .map(|a| {
                        let d = p[a] - c[a];
                        (d - 16.0 * (d / 16.0).round()).powi(2)
                    })
                    .sum::<f64>()
                    .sqrt()
            })
            .fold(f64::INFINITY, f64::min)
    };
    let (d0, d1) = (closest([4.0, 8.0, 8.0]), closest([12.0, 8.0, 8.0]));
    assert!(
        (3.0..3.1).contains(&d0),
        "closest bead to colloid 0 at {d0}"
    );
    assert!(
        (2.5..2.6).contains(&d1),
        "closest bead to colloid 1 at {d1}"
    );
    // Colloid 1 has γ = 0: its only bead force is the central LJ, with no torque (to
    // rounding); colloid 0's surface friction gives it one.
    let mut sim = sim;
    sim.step(false).unwrap();
    let norm = |t: [f64; 3]| (t[0] * t[0] + t[1] * t[1] + t[2] * t[2]).sqrt();
    assert!(
        norm(sim.colloids[1].torque) < 1e-9,
        "{:?}",
        sim.colloids[1].torque
    );
    assert!(
        norm(sim.colloids[0].torque) > 1e-3,
        "{:?}",
        sim.colloids[0].torque
    );

    let list = |entries: &str| {
        Scene::from_toml_str(&format!("box.length = 16.0\n{entries}"))
            .unwrap_err()
            .to_string()
    };
    assert_eq!(
        list("[[colloids]]\nposition = [4.0, 8.0, 8.0]\n[[colloids]]\nposition = [9.5, 8.0, 8.0]\n"),
        "scene key `colloids[1].position` = [9.5, 8, 8]: its surface overlaps colloid 0's (centre distance 5.5000 σ < R_1 + R_0 = 6 σ, minimum image); move it apart"
    );
    assert_eq!(
        list("[[colloids]]\nposition = [16.0, 8.0, 8.0]\n"),
        "scene key `colloids[0].position` = [16, 8, 8]: every coordinate must lie in [0, box.length) = [0, 16) σ"
    );
    assert_eq!(
        list("[[colloids]]\nposition = [4.0, 8.0, 8.0]\nlj = 2.0\n"),
        "unknown scene key `colloids[0].lj`: allowed keys here are position, radius, mass, inertia, gamma, coupling, weight, coupling_cutoff, torque_arm, external_force"
    );
    assert_eq!(
        list("[[colloids]]\nradius = 2.0\n"),
        "scene key `colloids[0].position` is missing: every [[colloids]] entry needs position = [x, y, z] (σ)"
    );
    assert_eq!(
        list("[[colloids]]\nposition = [4.0, 8.0, 8.0]\ngamma = \"x\"\n"),
        "scene key `colloids[0].gamma` = \"x\": must be a finite number"
    );
    assert_eq!(
        list("[[colloids]]\nposition = [4.0, 8.0, 8.0]\nradius = -1.0\n"),
        "scene key `colloids[0].radius` = -1: must exceed colloid.radius − colloid.lj.offset = 1 σ (the LJ wall's hard core r₀ = R − 1 σ moves with the radius)"
    );
    assert!(
        list("[[colloids]]\nposition = [4.0, 8.0, 8.0]\nradius = 6.5\n").starts_with(
            "scene keys `box.length` = 16 and `colloids[0].radius` = 6.5: the colloid's reach"
        )
    );
    assert!(
        list("colloid.lattice = 2\n[[colloids]]\nposition = [4.0, 8.0, 8.0]\n")
            .contains("choose one placement"),
    );
    assert!(list("colloids = 3\n")
        .starts_with("scene key `colloids` = 3: must be a non-empty array of tables"));
    assert!(list("colloid.pair_spring = 10.0\n").starts_with(
        "scene key `colloid.pair_spring` = 10: holds a pair, and this scene places 1 colloid(s)"
    ));
}

/// `colloid.tether` holds a lattice at its sites relative to the colloids' mean: a colloid
/// displaced by δ feels −kδ(1 − 1/N) and the others +kδ/N each (the forces sum to zero), a
/// lattice shifted as a whole by L/2 in every direction feels nothing (no flip of the minimum
/// image), and in a run of 8 driven colloids with noise the colloids' distances from their
/// sites follow equipartition of the tether's energy (3(1 − 1/N) kT/k per colloid). Refused
/// with one colloid and beside `colloid.pair_spring`.
#[test]
fn the_tether_holds_a_lattice_while_it_drifts() {
    let sets = [
        "box.length=14.0",
        "colloid.lattice=2",
        "colloid.tether=50.0",
        "colloid.external_force=[6.0,0.0,0.0]",
        "run.integrator=\"shardlow\"",
        "run.dt=0.03",
    ];
    let scene = Scene::builtin()
        .with_overrides(&sets.map(String::from))
        .unwrap();
    let mut sim = Simulation::new(&scene).unwrap();
    let sites: Vec<[f64; 3]> = sim.colloids.iter().map(|c| c.position).collect();
    let tether = |st: &[ColloidState]| marble_core::colloid::tether(st, &sites, 50.0, [14.0; 3]).0;
    let mut st = sim.colloids.clone();
    st[3].position[1] += 0.2;
    let f = tether(&st);
    for (k, fk) in f.iter().enumerate() {
        let want = if k == 3 {
            -10.0 * 7.0 / 8.0
        } else {
            10.0 / 8.0
        };
        assert!(
            (fk[1] - want).abs() < 1e-9 && fk[0].abs() < 1e-12,
            "{k}: {fk:?}"
        );
    }
    let total: f64 = f.iter().map(|x| x[1]).sum();
    assert!(total.abs() < 1e-12);
    for c in st.iter_mut().zip(&sites) {
        c.0.position = [0, 1, 2].map(|a| (c.1[a] + 7.0) % 14.0);
    }
    assert!(tether(&st).iter().flatten().all(|x| x.abs() < 1e-9));
    // Equipartition of U = ½k Σ_k |e_k − ē|² (3(N − 1) quadratic degrees of freedom):
    // ⟨|e_k − ē|²⟩ = 3(1 − 1/N) kT/k = 0.0525 σ² per colloid at k = 50, N = 8. Sampled over
    // 1200 steps after 300 (the tether relaxes in ζ/k ≈ 3 τ = 100 steps): about 300 independent
    // values, so ±8 %; the bound is ±30 %. Free colloids wander ≈ √(6 D_rel t) ≈ 1 σ in the time.
    let (mut sum, mut count, mut worst) = (0.0, 0usize, 0.0f64);
    for step in 0..1500 {
        sim.step(false).unwrap();
        if step < 300 {
            continue;
        }
        let e: Vec<[f64; 3]> = (0..8)
            .map(|k| {
                [0, 1, 2].map(|a| {
                    let d = sim.colloids[k].position[a]
                        - sim.colloids[0].position[a]
                        - (sites[k][a] - sites[0][a]);
                    d - 14.0 * (d / 14.0).round()
                })
            })
            .collect();
        let mean = [0, 1, 2].map(|a| e.iter().map(|x| x[a]).sum::<f64>() / 8.0);
        for x in &e {
            let r2 = (0..3).map(|a| (x[a] - mean[a]).powi(2)).sum::<f64>();
            sum += r2;
            count += 1;
            worst = worst.max(r2.sqrt());
        }
    }
    let msd = sum / count as f64;
    eprintln!("tether: ⟨|e − ē|²⟩ = {msd:.4} σ² (equipartition 0.0525), largest {worst:.2} σ");
    assert!(
        (msd / 0.0525 - 1.0).abs() < 0.3,
        "⟨|e − ē|²⟩ = {msd} σ², expected 0.0525"
    );
    assert!(worst < 1.2, "largest distance from the site {worst}");
    let one = refusal(&["colloid.tether=5.0"]);
    assert!(
        one.starts_with("scene key `colloid.tether` = 5: holds colloids at their sites"),
        "{one}"
    );
    let both = refusal(&[
        "colloid.tether=5.0",
        "colloid.pair_spring=5.0",
        "colloids=[{position=[4.0,10.0,10.0]},{position=[12.0,10.0,10.0]}]",
    ]);
    assert!(
        both.starts_with(
            "scene keys `colloid.tether` = 5 and `colloid.pair_spring` = 5: choose one"
        ),
        "{both}"
    );
}

/// `colloid.pair_spring` holds two colloids at their initial separation vector d₀ = r₁ − r₀
/// (also at d₀ = L/2): the spring force is −k(d − d₀) on colloid 1 and the
/// opposite on colloid 0 (so the total force on the pair is the sum of the external forces
/// alone), and in a run driven by F on both, the separation stays within a few kT/k of d₀
/// while the pair moves.
#[test]
fn the_pair_spring_holds_two_colloids_at_their_separation() {
    let text = "box.length = 16.0\nrun.dt = 0.02\nrun.integrator = \"shardlow\"\n\
                colloid.pair_spring = 50.0\ncolloid.external_force = [0.0, 5.0, 0.0]\n\
                [[colloids]]\nposition = [1.0, 8.0, 8.0]\n\
                [[colloids]]\nposition = [8.5, 8.0, 8.0]\n";
    let scene = Scene::from_toml_str(text).unwrap();
    let mut sim = Simulation::new(&scene).unwrap();
    // d₀ = 7.5 σ along x. Displace colloid 1 by (0.2, −0.1, 0.05): spring −k Δ on it.
    let mut st = sim.colloids.clone();
    st[1].position = [8.7, 7.9, 8.05];
    let (f, _) = marble_core::colloid::pair_spring(&st, [7.5, 0.0, 0.0], 50.0, [16.0; 3]);
    for (a, want) in [-10.0, 5.0, -2.5].iter().enumerate() {
        assert!((f[1][a] - want).abs() < 1e-9, "{:?}", f);
        assert_eq!(f[0][a], -f[1][a]);
    }
    // A rest vector of exactly L/2, whose minimum image is ambiguous, is held too: colloid 1
    // at +L/2 + 0.1 (minimum image −L/2 + 0.1) is pulled back by −0.1k, not by a box length.
    st[1].position = [1.0 + 8.1, 8.0, 8.0];
    let (f, _) = marble_core::colloid::pair_spring(&st, [8.0, 0.0, 0.0], 50.0, [16.0; 3]);
    assert!((f[1][0] + 5.0).abs() < 1e-9, "{:?}", f);
    st[1].position = [1.0 + 7.9, 8.0, 8.0];
    let (f, _) = marble_core::colloid::pair_spring(&st, [-8.0, 0.0, 0.0], 50.0, [16.0; 3]);
    assert!((f[1][0] - 5.0).abs() < 1e-9, "{:?}", f);
    let start = sim.colloids[0].position[1];
    let mut worst: f64 = 0.0;
    for _ in 0..1500 {
        sim.step(false).unwrap();
        let d: Vec<f64> = (0..3)
            .map(|a| {
                let dd = sim.colloids[1].position[a] - sim.colloids[0].position[a];
                dd - 16.0 * (dd / 16.0).round()
            })
            .collect();
        let dev = ((d[0] - 7.5).powi(2) + d[1].powi(2) + d[2].powi(2)).sqrt();
        worst = worst.max(dev);
    }
    // kT/k = 0.02 σ²: the thermal deviation is √(3 · 2kT/k) ≈ 0.35 σ r.m.s. of d − d₀ (the
    // relative coordinate feels k from both ends); a bound of 1.2 σ is 3.5 of those.
    assert!(worst < 1.2, "separation left d₀ by {worst} σ");
    // Held at exactly L/2 along x (as in the pair-mobility check): the spring acts on the
    // departure from d₀, so the ambiguous minimum image of the separation does not matter (a
    // spring on the separation's own minimum image kicked the pair by kL and blew the run up).
    let half = text.replace("[8.5, 8.0, 8.0]", "[9.0, 8.0, 8.0]");
    let mut sim = Simulation::new(&Scene::from_toml_str(&half).unwrap()).unwrap();
    let mut worst: f64 = 0.0;
    for _ in 0..400 {
        sim.step(false).unwrap();
        let dev2: f64 = (0..3)
            .map(|a| {
                let d0 = if a == 0 { 8.0 } else { 0.0 };
                let dd = sim.colloids[1].position[a] - sim.colloids[0].position[a] - d0;
                (dd - 16.0 * (dd / 16.0).round()).powi(2)
            })
            .sum();
        worst = worst.max(dev2.sqrt());
    }
    assert!(worst < 1.2, "at L/2 the separation left d₀ by {worst} σ");
    // The spring does not pin the pair: it moved along +y under F. Expected: 30 τ at a drift
    // of order F/(6πηR) × (1 − 2.84R/L) ≈ 0.09 × 0.47 σ/τ, less the start from rest (M/ζ ≈
    // 5 τ), against a Brownian spread of the pair's centre √(Dt) ≈ 0.5 σ; the bound 0.2 σ
    // tells a pinned pair from a moving one.
    let moved = sim.colloids[0].position[1] + 16.0 * sim.colloids[0].image[1] as f64 - start;
    assert!(moved > 0.2, "the pair moved {moved} σ along F");
}

/// A run of listed colloids exported for the ecosystem: the colloid table has one row per frame
/// and colloid with a `colloid` column, and reads back as one trajectory per colloid with the
/// run's values; the GSD and XYZ snapshots hold every colloid after the beads, each with its
/// own diameter 2R_k and its centre from the frames; the analysis takes each colloid's own
/// parameters.
#[test]
fn listed_colloids_are_exported_one_by_one_and_analysed_with_their_own_parameters() {
    use marble_analysis::input::{export_colloid_table, load_all, Foreign};
    use marble_core::export::{export_snapshots, SnapshotFormat};
    let text = "box.length = 16.0\nrun.steps = 80\nrun.equilibration = 0\n\
                run.integrator = \"shardlow\"\nrun.dt = 0.03\n\
                output.every = 5\noutput.snapshot_every = 10\n\
                [[colloids]]\nposition = [4.0, 4.0, 4.0]\n\
                [[colloids]]\nposition = [12.0, 4.0, 4.0]\nradius = 2.0\ngamma = 20.0\n\
                [[colloids]]\nposition = [8.0, 12.0, 12.0]\nradius = 2.5\n";
    let sc = Scene::from_toml_str(text).unwrap();
    let base = std::env::temp_dir().join(format!("marble-listed-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&base);
    let dir = base.join("run");
    let cfg = RunConfig {
        out_dir: Some(dir.clone()),
        stop: None,
        threads: 1,
        program: String::new(),
    };
    run(&sc, &cfg, &mut |_| {}).unwrap();
    let runs = load_all(&dir, &[], &Foreign::default()).unwrap();
    assert_eq!(runs.len(), 3);
    assert_eq!(
        runs.iter().map(|t| t.params.radius).collect::<Vec<_>>(),
        [3.0, 2.0, 2.5]
    );
    assert_eq!(runs[1].params.gamma, 20.0);
    assert!(runs[0].params.group_key().ends_with("colloids=3 list"));
    assert_ne!(runs[0].params.group_key(), runs[1].params.group_key());

    // The colloid table, read back.
    let csv = base.join("colloid.csv");
    let rows = export_colloid_table(&dir, &csv, false).unwrap();
    assert_eq!(rows, 17 * 3);
    let text = std::fs::read_to_string(&csv).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    assert_eq!(&header[..4], ["step", "t", "colloid", "x"]);
    let second: Vec<&str> = text.lines().nth(2).unwrap().split(',').collect();
    assert_eq!((second[0], second[2]), ("0", "1"));
    let back = load_all(&csv, &[], &Foreign::default()).unwrap();
    assert_eq!(back.len(), 3);
    for (a, b) in runs.iter().zip(&back) {
        assert_eq!(a.r, b.r);
        assert_eq!(a.v, b.v);
        assert_eq!(b.params.colloids, 3);
    }

    // GSD and XYZ: beads, then the three colloids.
    let n = sc.n_solvent();
    let gsd = base.join("t.gsd");
    let rep = export_snapshots(&dir, &gsd, SnapshotFormat::Gsd).unwrap();
    assert_eq!((rep.frames, rep.without_colloid_motion), (9, 0));
    for (k, t) in runs.iter().enumerate() {
        let foreign = Foreign {
            id: Some((n + k) as u64),
            ..Foreign::default()
        };
        let g = marble_analysis::foreign::load_gsd(&gsd, &[], &foreign).unwrap();
        // Every other frame of the run (snapshots every 10 steps, frames every 5), to f32.
        for (j, x) in g.r[0].iter().enumerate() {
            assert!(
                (x - t.r[0][2 * j]).abs() < 1e-4,
                "colloid {k} frame {j}: {x}"
            );
        }
    }
    let xyz = base.join("t.xyz");
    export_snapshots(&dir, &xyz, SnapshotFormat::Xyz).unwrap();
    let text = std::fs::read_to_string(&xyz).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines[0].parse::<usize>().unwrap(), n + 3);
    for (k, r) in [3.0, 2.0, 2.5].iter().enumerate() {
        let cells: Vec<&str> = lines[2 + n + k].split_whitespace().collect();
        assert_eq!(cells[0], "colloid");
        assert_eq!(
            cells[7].parse::<f64>().unwrap(),
            *r,
            "radius of colloid {k}"
        );
    }
    let _ = std::fs::remove_dir_all(&base);
}

/// With `solvent.shear_colloids` the periodic shear acts on a colloid as on the fluid it
/// displaces: A is a force per unit mass, so the colloid at height z feels A M cos(kz) along x
/// (bead mass 1: A cos(kz)), and nothing else in its force changes; without it, the colloid
/// feels no shear. Expected value: the body force density ρ_m A cos(kz) of
/// the Stokes problem whose response defines η (docs/viscosity.md).
#[test]
fn the_shear_force_on_a_colloid_is_a_times_its_mass_times_cos_kz() {
    let base = [
        "box.length=[12.0, 12.0, 24.0]",
        "colloids=[{position=[6.0, 6.0, 3.0]},{position=[6.0, 6.0, 15.0], mass=50.0}]",
    ];
    let plain = common::scene(&base);
    let sheared = common::scene(
        &[
            &base[..],
            &[
                "solvent.shear_force=0.2",
                "solvent.shear_mode=2",
                "solvent.shear_colloids=true",
            ],
        ]
        .concat(),
    );
    let k = 2.0 * std::f64::consts::PI * 2.0 / 24.0;
    assert!((sheared.shear_wavenumber() - k).abs() < 1e-15);
    let mut a = Simulation::new(&plain).unwrap();
    let mut b = Simulation::new(&sheared).unwrap();
    a.compute_forces(false).unwrap();
    b.compute_forces(false).unwrap();
    for (j, (ca, cb)) in a.colloids.iter().zip(&b.colloids).enumerate() {
        let m = plain.colloid_spec(j).mass;
        let want = 0.2 * m * (k * ca.position[2]).cos();
        assert!(
            (cb.force[0] - ca.force[0] - want).abs() < 1e-9 * want.abs().max(1.0),
            "colloid {j}: {} − {} against {want}",
            cb.force[0],
            ca.force[0]
        );
        assert_eq!(cb.force[1..], ca.force[1..], "colloid {j}");
    }
    // Without solvent.shear_colloids the shear acts on the beads only, as it always did.
    let beads_only = common::scene(
        &[
            &base[..],
            &["solvent.shear_force=0.2", "solvent.shear_mode=2"],
        ]
        .concat(),
    );
    let mut c = Simulation::new(&beads_only).unwrap();
    c.compute_forces(false).unwrap();
    for (ca, cc) in a.colloids.iter().zip(&c.colloids) {
        assert_eq!(ca.force, cc.force);
    }
    // Each bead: A cos(kz) more along x.
    for i in (0..a.fx.len()).step_by(97) {
        let want = 0.2 * (k * a.z[i]).cos();
        assert!((b.fx[i] - a.fx[i] - want).abs() < 1e-12, "bead {i}");
    }
}

/// The flow amplitude of a suspension is the mode of its whole momentum density: a state whose
/// every velocity (beads and colloids) is u cos(kz) x̂ has u₀ = 2 Σ m u cos² kz / Σ m ≈ u (the
/// beads fill the box, so 2⟨cos²⟩ = 1 within their sampling, 1/√N); a colloid moving against
/// the flow lowers it by its share of the mass; without colloids it is the beads' mode.
#[test]
fn the_flow_amplitude_of_a_suspension_counts_the_colloids_mass() {
    let sc = common::scene(&[
        "box.length=[12.0, 12.0, 24.0]",
        "colloids=[{position=[6.0, 6.0, 0.5]}]",
    ]);
    let mut sim = Simulation::new(&sc).unwrap();
    let k = 2.0 * std::f64::consts::PI / 24.0;
    let u = 0.7;
    for i in 0..sim.vx.len() {
        sim.vx[i] = u * (k * sim.z[i]).cos();
    }
    let m = sc.colloid_spec(0).mass;
    let z = sim.colloids[0].position[2];
    sim.colloids[0].velocity = [u * (k * z).cos(), 0.0, 0.0];
    let n = sim.vx.len() as f64;
    let u0 = marble_core::viscosity::system_mode_amplitude(&sim, k);
    let beads = marble_core::viscosity::mode_amplitude(&sim.vx, &sim.z, k);
    let expected = (n * beads + 2.0 * m * u * (k * z).cos().powi(2)) / (n + m);
    assert!((u0 - expected).abs() < 1e-12, "{u0} against {expected}");
    assert!((u0 - u).abs() < 5.0 * u / n.sqrt(), "{u0} against {u}");
    // The colloid moving against the flow.
    sim.colloids[0].velocity[0] = -u * (k * z).cos();
    let against = marble_core::viscosity::system_mode_amplitude(&sim, k);
    let drop = 4.0 * m * u * (k * z).cos().powi(2) / (n + m);
    assert!((u0 - against - drop).abs() < 1e-12);
    assert!(drop > 0.02 * u, "the test sees the colloid: {drop}");
    let pure = common::scene(&["box.length=[12.0, 12.0, 24.0]", "colloid.enabled=false"]);
    let s = Simulation::new(&pure).unwrap();
    assert_eq!(
        marble_core::viscosity::system_mode_amplitude(&s, k),
        marble_core::viscosity::mode_amplitude(&s.vx, &s.z, k)
    );
}

/// Colloids whose reaches share no bead run their shells at once, level by level
/// (`colloid::levels`); every bead still gets the colloids' updates in colloid order, so the
/// state after 30 steps of a random suspension of 14 colloids in 20³ σ³ (φ = 0.2, several
/// levels, some with several colloids) is bit for bit that of the colloids one after another,
/// for the Shardlow sweep and for velocity Verlet's explicit coupling, on 1 and 3 threads.
#[test]
fn colloids_that_share_no_bead_run_at_once_with_the_trajectory_of_one_after_another() {
    for integrator in ["\"shardlow\"", "\"velocity-verlet\""] {
        let sc = scene(&[
            "box.length=20.0",
            "colloid.random=14",
            "colloid.gamma=20.0",
            "colloid.external_force=[2.0, 0.0, -1.0]",
            &format!("run.integrator={integrator}"),
            "run.dt=0.01",
        ]);
        let go = |threads: usize, serial: bool| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| {
                    let mut sim = Simulation::new(&sc).unwrap();
                    sim.set_serial_colloids(serial);
                    for _ in 0..30 {
                        sim.step(true).unwrap();
                    }
                    sim
                })
        };
        let reference = go(1, true);
        let mut levelled = Simulation::new(&sc).unwrap();
        levelled.step(false).unwrap();
        let sizes = levelled.colloid_level_sizes();
        assert!(sizes.len() > 1 && sizes.iter().any(|&s| s > 1), "{sizes:?}");
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        for (threads, serial) in [(1, false), (3, false), (3, true)] {
            let sim = go(threads, serial);
            assert!(
                bits(&sim.vx) == bits(&reference.vx)
                    && bits(&sim.z) == bits(&reference.z)
                    && bits(&sim.virial) == bits(&reference.virial),
                "{integrator}: solvent differs ({threads} threads, serial {serial})"
            );
            for (c, r) in sim.colloids.iter().zip(&reference.colloids) {
                assert!(
                    bits(&c.position) == bits(&r.position)
                        && bits(&c.velocity) == bits(&r.velocity)
                        && bits(&c.omega) == bits(&r.omega),
                    "{integrator}: colloids differ ({threads} threads, serial {serial})"
                );
            }
        }
    }
}
