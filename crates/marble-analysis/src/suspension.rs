//! The acceptance of several colloids (data/acceptance-suspensions.toml): each check's runs as
//! sweep plans and its evaluation from their analyses, for `marble validate --suspensions`.
//!
//! Every runnable check compares a drift with a drift: the drag D of one colloid (part
//! `single`) against the collective drift (the centre of mass of a run's colloids,
//! [`crate::result::GroupResult::collective_drag`]) of a lattice, a random suspension or a held
//! pair in a box of the same kind, each part a sweep of its own whose analysis has one group.
//! The criteria (rule and tolerance) are read from the committed file, so a check is judged by
//! the criterion that was written before its runs.

use crate::result::AnalysisResult;
use crate::study::Plan;
use crate::theory;
use serde::{Deserialize, Serialize};

/// The committed criteria file.
pub const CRITERIA_TOML: &str = include_str!("../../../data/acceptance-suspensions.toml");

/// One criterion of the file (`[[check]]`).
#[derive(Clone, Debug, Deserialize)]
pub struct Criterion {
    pub id: String,
    pub compares: String,
    pub statistic: String,
    pub rule: String,
    pub tolerance: f64,
    pub status: String,
    pub runs: String,
}

#[derive(Deserialize)]
struct File {
    written: String,
    check: Vec<Criterion>,
}

/// The committed criteria: (the date they were written, the checks).
///
/// # Panics
/// If the committed file does not parse (a test guards it).
pub fn committed() -> (String, Vec<Criterion>) {
    let f: File = toml::from_str(CRITERIA_TOML).expect("data/acceptance-suspensions.toml parses");
    (f.written, f.check)
}

/// What a part's runs are compared by.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Quantity {
    /// The drag D of the group (one colloid).
    Drag,
    /// The collective drift of the runs' colloids.
    Collective,
}

/// One part of a check: a sweep in `DIR/<check id>/<name>`, or in `DIR/<shared>/<name>` when
/// it is the same part of another check (`shared`: that check's id).
#[derive(Clone, Debug)]
pub struct Part {
    pub name: &'static str,
    pub plan: Plan,
    pub quantity: Quantity,
    pub shared: Option<&'static str>,
}

/// One comparison of a check: the ratio of part `part`'s D to part `reference`'s, against
/// `expected` (a ratio), or, with `difference`, D(part) − D(reference) against 0.
#[derive(Clone, Debug)]
pub struct Comparison {
    /// e.g. `hindered_settling(φ=0.1007)`.
    pub name: String,
    pub part: &'static str,
    pub reference: &'static str,
    pub expected: f64,
    /// Where `expected` comes from.
    pub source: String,
    pub difference: bool,
}

/// A runnable check: its parts and comparisons.
#[derive(Clone, Debug)]
pub struct Check {
    pub id: &'static str,
    pub parts: Vec<Part>,
    pub comparisons: Vec<Comparison>,
}

/// The ids of the checks [`checks`] builds, in order; the planned ones marble cannot run yet
/// are not among them ([`NOT_RUNNABLE`]).
pub const RUNNABLE: [&str; 5] = [
    "lattice_periodicity",
    "lattice_periodicity_tethered",
    "pair_mobility_reduced",
    "hindered_settling",
    "pair_mobility",
];

/// The criteria that marble cannot run yet, with the reason (none now: dilute_viscosity is
/// run by `marble viscosity`, [`crate::dilute_viscosity`], not as sweeps of [`checks`]).
pub const NOT_RUNNABLE: [(&str, &str); 0] = [];

fn sets(v: &[&str]) -> Vec<String> {
    v.iter().map(|s| s.to_string()).collect()
}

fn part(name: &'static str, base: Vec<String>, n_seeds: u64, quantity: Quantity) -> Part {
    seeded_part(name, base, 1..=n_seeds, quantity)
}

fn seeded_part(
    name: &'static str,
    base: Vec<String>,
    seeds: std::ops::RangeInclusive<u64>,
    quantity: Quantity,
) -> Part {
    Part {
        name,
        plan: Plan {
            base,
            grid: vec![("run.seed".into(), seeds.map(|s| s.to_string()).collect())],
        },
        quantity,
        shared: None,
    }
}

/// The held pair of `pair_mobility*`: the shared keys, then the two entries at
/// (c − d/2, c, c) and (c + d/2, c, c), c = L/2.
fn pair_scene(common: &[&str], box_length: f64, d: f64, force: [f64; 3]) -> Vec<String> {
    let c = box_length / 2.0;
    let mut v = sets(common);
    v.push(format!(
        "colloid.external_force=[{:?},{:?},{:?}]",
        force[0], force[1], force[2]
    ));
    v.push("colloid.pair_spring=50.0".into());
    v.push(format!(
        "colloids=[{{position=[{:?},{c:?},{c:?}]}},{{position=[{:?},{c:?},{c:?}]}}]",
        c - d / 2.0,
        c + d / 2.0
    ));
    v
}

fn pair_comparison(id: &str, part: &'static str, l: f64, d: f64, across: bool) -> Comparison {
    let along = if across {
        [0.0, 1.0, 0.0]
    } else {
        [1.0, 0.0, 0.0]
    };
    Comparison {
        name: format!(
            "{id}(L={l}, d={d}, {})",
            if across { "across" } else { "along" }
        ),
        part,
        reference: "single",
        expected: theory::pair_mobility_periodic_drift(3.0, [d, 0.0, 0.0], along, l),
        source: "theory::pair_mobility_periodic_drift (periodic RPY sum with Batchelor's two-sphere terms beyond RPY)".into(),
        difference: false,
    }
}

/// The volume fraction of `n` spheres of radius `r` in a cube of side `l`.
pub fn volume_fraction(n: u64, r: f64, l: f64) -> f64 {
    n as f64 * 4.0 / 3.0 * std::f64::consts::PI * r.powi(3) / l.powi(3)
}

/// Batchelor's hindered settling of no-slip hard spheres, U/U₀ = 1 − 6.55 φ (G. K. Batchelor,
/// J. Fluid Mech. 52, 245 (1972)).
pub fn batchelor_settling(phi: f64) -> f64 {
    1.0 - 6.55 * phi
}

/// The runnable checks with the runs named in their criteria.
pub fn checks() -> Vec<Check> {
    let shardlow = ["run.integrator=\"shardlow\"", "run.dt=0.03"];
    let with = |extra: &[&str]| {
        let mut v = sets(&shardlow);
        v.extend(sets(extra));
        v
    };
    // lattice_periodicity: L = 11 and 2L = 22, γ = 5, F = 3, 1500 τ.
    let lattice = Check {
        id: "lattice_periodicity",
        parts: vec![
            part(
                "lattice",
                with(&[
                    "box.length=22.0",
                    "colloid.lattice=2",
                    "colloid.gamma=5.0",
                    "colloid.external_force=[3.0,0.0,0.0]",
                    "run.steps=50000",
                ]),
                4,
                Quantity::Collective,
            ),
            part(
                "single",
                with(&[
                    "box.length=11.0",
                    "colloid.gamma=5.0",
                    "colloid.external_force=[3.0,0.0,0.0]",
                    "run.steps=50000",
                ]),
                8,
                Quantity::Drag,
            ),
        ],
        comparisons: vec![Comparison {
            name: "lattice_periodicity(L=11, 2L=22)".into(),
            part: "lattice",
            reference: "single",
            expected: 0.0,
            source:
                "periodicity: the lattice of a box of 2L is the periodic image of one colloid in L"
                    .into(),
            difference: true,
        }],
    };
    // lattice_periodicity_tethered: the lattice held by colloid.tether = 50 on seeds 5–8;
    // the single colloid's runs are lattice_periodicity's.
    let lattice_base = lattice.parts[0].plan.base.clone();
    let mut tethered_base = lattice_base;
    tethered_base.push("colloid.tether=50.0".into());
    let tethered = Check {
        id: "lattice_periodicity_tethered",
        parts: vec![
            seeded_part("lattice", tethered_base, 5..=8, Quantity::Collective),
            Part {
                shared: Some("lattice_periodicity"),
                ..lattice.parts[1].clone()
            },
        ],
        comparisons: vec![Comparison {
            name: "lattice_periodicity_tethered(L=11, 2L=22)".into(),
            ..lattice.comparisons[0].clone()
        }],
    };
    // pair_mobility_reduced: L = 20, d = 10, γ = 20, F = 5, seed 1, 1000 τ.
    let reduced_common = with(&["box.length=20.0", "colloid.gamma=20.0", "run.steps=33334"]);
    let rc: Vec<&str> = reduced_common.iter().map(String::as_str).collect();
    let reduced = Check {
        id: "pair_mobility_reduced",
        parts: vec![
            part(
                "single",
                with(&[
                    "box.length=20.0",
                    "colloid.gamma=20.0",
                    "run.steps=33334",
                    "colloid.external_force=[5.0,0.0,0.0]",
                ]),
                1,
                Quantity::Drag,
            ),
            part(
                "along",
                pair_scene(&rc, 20.0, 10.0, [5.0, 0.0, 0.0]),
                1,
                Quantity::Collective,
            ),
            part(
                "across",
                pair_scene(&rc, 20.0, 10.0, [0.0, 5.0, 0.0]),
                1,
                Quantity::Collective,
            ),
        ],
        comparisons: vec![
            pair_comparison("pair_mobility_reduced", "along", 20.0, 10.0, false),
            pair_comparison("pair_mobility_reduced", "across", 20.0, 10.0, true),
        ],
    };
    // hindered_settling: L = 40, γ = 20, F = 5, 1000 τ; N = 28 and 57 at random.
    let settle = |extra: &[&str]| {
        let mut v = with(&[
            "box.length=40.0",
            "colloid.gamma=20.0",
            "colloid.external_force=[5.0,0.0,0.0]",
            "run.steps=33334",
            "output.checkpoint_every=2000",
        ]);
        v.extend(sets(extra));
        v
    };
    let settling_comparison = |part: &'static str, n: u64| {
        let phi = volume_fraction(n, 3.0, 40.0);
        Comparison {
            name: format!("hindered_settling(N={n}, φ={phi:.4})"),
            part,
            reference: "single",
            expected: batchelor_settling(phi),
            source: "Batchelor (1972): U/U₀ = 1 − 6.55 φ".into(),
            difference: false,
        }
    };
    let settling = Check {
        id: "hindered_settling",
        parts: vec![
            part("single", settle(&[]), 2, Quantity::Drag),
            part(
                "random-57",
                settle(&["colloid.random=57"]),
                1,
                Quantity::Collective,
            ),
            part(
                "random-28",
                settle(&["colloid.random=28"]),
                1,
                Quantity::Collective,
            ),
        ],
        comparisons: vec![
            settling_comparison("random-57", 57),
            settling_comparison("random-28", 28),
        ],
    };
    // pair_mobility: L = 30, d = 8, 10, 14, γ = 20, F = 5, 2 seeds × 1000 τ.
    let full_common = with(&[
        "box.length=30.0",
        "colloid.gamma=20.0",
        "run.steps=33334",
        "output.checkpoint_every=2000",
    ]);
    let fc: Vec<&str> = full_common.iter().map(String::as_str).collect();
    let mut full_parts = vec![part(
        "single",
        {
            let mut v = full_common.clone();
            v.push("colloid.external_force=[5.0,0.0,0.0]".into());
            v
        },
        2,
        Quantity::Drag,
    )];
    let mut full_comparisons = Vec::new();
    const NAMES: [(&str, &str, f64); 3] = [
        ("along-8", "across-8", 8.0),
        ("along-10", "across-10", 10.0),
        ("along-14", "across-14", 14.0),
    ];
    for (along, across, d) in NAMES {
        full_parts.push(part(
            along,
            pair_scene(&fc, 30.0, d, [5.0, 0.0, 0.0]),
            2,
            Quantity::Collective,
        ));
        full_parts.push(part(
            across,
            pair_scene(&fc, 30.0, d, [0.0, 5.0, 0.0]),
            2,
            Quantity::Collective,
        ));
        full_comparisons.push(pair_comparison("pair_mobility", along, 30.0, d, false));
        full_comparisons.push(pair_comparison("pair_mobility", across, 30.0, d, true));
    }
    let full = Check {
        id: "pair_mobility",
        parts: full_parts,
        comparisons: full_comparisons,
    };
    vec![lattice, tethered, reduced, settling, full]
}

/// One comparison judged.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Verdict {
    pub check: String,
    pub name: String,
    /// D of the part and of the reference (σ²/τ), each (value, stderr).
    pub part: (f64, f64),
    pub reference: (f64, f64),
    /// The ratio part/reference or the difference, with its error.
    pub measured: (f64, f64),
    pub expected: f64,
    pub source: String,
    pub sigmas: f64,
    pub tolerance: f64,
    pub pass: bool,
}

/// The D a part is compared by, (value, stderr), from its analysis' single group.
///
/// # Errors
/// No group, several groups, or no such estimate with an error.
pub fn part_value(a: &AnalysisResult, quantity: Quantity) -> Result<(f64, f64), String> {
    let [g] = a.groups.as_slice() else {
        return Err(format!(
            "expected one group in the part's analysis, found {}",
            a.groups.len()
        ));
    };
    let m = match quantity {
        Quantity::Drag => g.diffusion.drag.as_ref(),
        Quantity::Collective => g.collective_drag.as_ref(),
    };
    m.and_then(|m| m.with_error())
        .filter(|(v, e)| v.is_finite() && e.is_finite())
        .ok_or_else(|| {
            format!(
                "the part's analysis has no {} with an error",
                match quantity {
                    Quantity::Drag => "drag D",
                    Quantity::Collective => "collective drift",
                }
            )
        })
}

/// The committed criterion `id`, which must have the rule `abs_below` (|measured −
/// expected|/error below the tolerance), the one rule of this file.
///
/// # Errors
/// No committed criterion of that id, or another rule.
pub fn abs_below(id: &str) -> Result<Criterion, String> {
    let (_, criteria) = committed();
    let k = criteria
        .into_iter()
        .find(|k| k.id == id)
        .ok_or_else(|| format!("no criterion `{id}` in data/acceptance-suspensions.toml"))?;
    if k.rule != "abs_below" {
        return Err(format!(
            "criterion `{id}`: rule `{}` is not abs_below",
            k.rule
        ));
    }
    Ok(k)
}

/// Judges comparison `c` of check `id` from the parts' values, by the committed criterion's
/// rule (`abs_below`: |measured − expected|/error below the tolerance). The ratio's error is
/// the two relative errors in quadrature; the difference's the two errors in quadrature.
///
/// # Errors
/// No committed criterion of that id, or a rule other than `abs_below`.
pub fn judge(
    id: &str,
    c: &Comparison,
    part: (f64, f64),
    reference: (f64, f64),
) -> Result<Verdict, String> {
    let k = abs_below(id)?;
    let measured = if c.difference {
        (part.0 - reference.0, part.1.hypot(reference.1))
    } else {
        let r = part.0 / reference.0;
        (
            r,
            r.abs() * (part.1 / part.0).hypot(reference.1 / reference.0),
        )
    };
    let sigmas = (measured.0 - c.expected) / measured.1;
    Ok(Verdict {
        check: id.into(),
        name: c.name.clone(),
        part,
        reference,
        measured,
        expected: c.expected,
        source: c.source.clone(),
        sigmas,
        tolerance: k.tolerance,
        pass: sigmas.abs() < k.tolerance,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every runnable check has a committed criterion with a finite tolerance, every
    /// comparison names parts of its check, each part's base makes a valid scene, and every
    /// criterion of the file is either runnable or listed as not runnable with its reason.
    #[test]
    fn every_check_has_its_committed_criterion_and_valid_scenes() {
        let (written, criteria) = committed();
        assert!(!written.is_empty());
        let ids: Vec<&str> = checks().iter().map(|c| c.id).collect();
        assert_eq!(ids, RUNNABLE);
        for c in checks() {
            let k = criteria.iter().find(|k| k.id == c.id).unwrap();
            assert!(k.tolerance.is_finite() && k.rule == "abs_below");
            for cmp in &c.comparisons {
                assert!(c.parts.iter().any(|p| p.name == cmp.part));
                assert!(c.parts.iter().any(|p| p.name == cmp.reference));
                assert!(cmp.expected.is_finite());
            }
            for p in &c.parts {
                let mut s = p.plan.base.clone();
                s.push("run.seed=1".into());
                marble_core::scene::Scene::builtin()
                    .with_overrides(&s)
                    .unwrap_or_else(|e| panic!("{} / {}: {e}", c.id, p.name));
            }
        }
        for (id, _) in NOT_RUNNABLE {
            assert!(criteria.iter().any(|k| k.id == id));
        }
        for k in &criteria {
            assert!(
                RUNNABLE.contains(&k.id.as_str())
                    || k.id == crate::dilute_viscosity::ID
                    || NOT_RUNNABLE.iter().any(|(id, _)| *id == k.id),
                "criterion {} is neither run nor listed as not runnable",
                k.id
            );
        }
    }

    /// The predictions are those the criteria state: 1.252 along and 0.846 across at L = 20,
    /// d = 10 (data/acceptance-suspensions.toml, pair_mobility_reduced), and Batchelor's
    /// 1 − 6.55 φ at the suspensions' φ = 28 and 57 spheres of R = 3 σ in 40³ σ³.
    #[test]
    fn the_predictions_are_those_the_criteria_state() {
        let c = &checks()[2];
        assert!((c.comparisons[0].expected - 1.252).abs() < 5e-4);
        assert!((c.comparisons[1].expected - 0.846).abs() < 5e-4);
        let s = &checks()[3];
        assert!((volume_fraction(57, 3.0, 40.0) - 0.10073).abs() < 1e-4);
        assert!((s.comparisons[0].expected - (1.0 - 6.55 * 0.100727)).abs() < 1e-4);
    }

    /// The ratio's error is the relative errors in quadrature and the verdict follows the
    /// tolerance: 0.8 ± 0.05 against 1.0 (with an exact reference) is 4 σ off, a FAIL; the
    /// lattice's difference 0.0102 − 0.0100 with errors 0.0003 and 0.0004 is 0.4 σ, a PASS.
    #[test]
    fn verdicts_combine_errors_and_apply_the_tolerance() {
        let c = Comparison {
            name: "x".into(),
            part: "a",
            reference: "single",
            expected: 1.0,
            source: String::new(),
            difference: false,
        };
        let v = judge("hindered_settling", &c, (0.8, 0.05), (1.0, 0.0)).unwrap();
        assert!((v.measured.1 - 0.05).abs() < 1e-12);
        assert!((v.sigmas + 4.0).abs() < 1e-9 && !v.pass);
        let v = judge("hindered_settling", &c, (0.8, 0.08), (1.0, 0.06)).unwrap();
        assert!((v.measured.1 - 0.8 * 0.1f64.hypot(0.06)).abs() < 1e-12);
        let d = Comparison {
            expected: 0.0,
            difference: true,
            ..c
        };
        let v = judge(
            "lattice_periodicity",
            &d,
            (0.0102, 0.0003),
            (0.0100, 0.0004),
        )
        .unwrap();
        assert!((v.sigmas - 0.4).abs() < 1e-9 && v.pass);
        assert!(judge("no_such_check", &d, (1.0, 0.1), (1.0, 0.1)).is_err());
    }
}
