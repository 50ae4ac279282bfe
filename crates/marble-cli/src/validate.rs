//! `marble validate`: the physics acceptance of the paper's study, as checks with numbers.
//!
//! Runs (resumable, through the sweep machinery) the colloid at γ = 0, 5 and 20 in a box of
//! side L (default 14) and at γ = 5 in two more boxes, each with a constant force on the colloid
//! (drag) and several seeds, analyses them with the measured viscosity, and checks:
//! 1. at γ = 5 the drag D agrees with Hasimoto (Eq. 22, no slip, measured η) within 2σ, in
//!    marble's frame (Eq. 22 ÷ (1 − φ)², `theory::hasimoto_relative`; Eq. 22 as printed is
//!    reported beside it);
//! 2. Green–Kubo, MSD and drag agree with each other within 2σ in every group;
//! 3. D decreases with γ: D(0) near the perfect-slip value, D(20) no-slip-like (between the
//!    no-slip values of radius R and R + r_c, the edge of the friction shell), the drop
//!    significant;
//! 4. D(L) at γ = 5 follows Hasimoto (marble's frame, as in 1) in every box within 2σ.
//!
//! Each check prints PASS or FAIL with its numbers; the exit code is 1 if any check fails.

use crate::{read_viscosity, sweep, sweep_and_analyze, viscosity, Failure};
use marble_analysis::theory;
use serde_json::Value;
use std::path::PathBuf;
use std::process::ExitCode;

pub struct Options {
    pub out: PathBuf,
    pub box_length: f64,
    pub boxes: Vec<f64>,
    pub tau: f64,
    pub seeds: usize,
    pub force: f64,
    pub viscosity: Option<PathBuf>,
    pub quiet: bool,
}

/// (value, stderr) of a method in a group.
fn est(g: &Value, method: &str) -> Option<(f64, f64)> {
    let e = &g["diffusion"][method];
    Some((e["value"].as_f64()?, e["stderr"].as_f64()?))
}

fn group(a: &Value, gamma: f64, l: f64) -> Option<&Value> {
    a["groups"].as_array()?.iter().find(|g| {
        g["params"]["gamma"].as_f64() == Some(gamma)
            && g["params"]["box_length"].as_f64() == Some(l)
    })
}

struct Checks {
    lines: Vec<String>,
    failed: usize,
}

impl Checks {
    fn check(&mut self, ok: bool, text: String) {
        if !ok {
            self.failed += 1;
        }
        self.lines
            .push(format!("{} {text}", if ok { "PASS" } else { "FAIL" }));
    }
}

fn sigmas(a: (f64, f64), b: (f64, f64)) -> f64 {
    (a.0 - b.0) / (a.1 * a.1 + b.1 * b.1).sqrt().max(1e-300)
}

pub fn validate(o: &Options) -> Result<ExitCode, Failure> {
    let steps = (o.tau / 0.01).round() as u64;
    let eta = match &o.viscosity {
        Some(p) => read_viscosity(p)?,
        None => {
            let vdir = o.out.join("viscosity");
            if !vdir.join("viscosity.json").exists() {
                viscosity(&vdir, &[], None, &[0.05, 0.1], 1.0, o.quiet)?;
            }
            read_viscosity(&vdir.join("viscosity.json"))?
        }
    };
    let seeds: Vec<String> = (1..=o.seeds).map(|s| s.to_string()).collect();
    let base = vec![
        format!("run.steps={steps}"),
        "run.equilibration=2000".into(),
        format!("colloid.external_force=[{:?}, 0.0, 0.0]", o.force),
        "output.every=10".into(),
    ];
    let gammas = [0.0, 5.0, 20.0];
    let mut by_gamma = sweep::Plan {
        base: base.clone(),
        grid: vec![
            (
                "colloid.gamma".into(),
                gammas.iter().map(|g| format!("{g:?}")).collect(),
            ),
            ("run.seed".into(), seeds.clone()),
        ],
    };
    by_gamma.base.push(format!("box.length={:?}", o.box_length));
    let mut by_box = sweep::Plan {
        base,
        grid: vec![
            (
                "box.length".into(),
                o.boxes.iter().map(|l| format!("{l:?}")).collect(),
            ),
            ("run.seed".into(), seeds),
        ],
    };
    by_box.base.push("colloid.gamma=5.0".into());
    let a = sweep_and_analyze(
        &[by_gamma, by_box],
        &o.out,
        None,
        Some(eta.clone()),
        o.quiet,
    )?;
    // The built-in colloid: R = 3, surface coupling range r_c = 1.
    let (kt, r, r_c) = (1.0, 3.0, 1.0);
    let mut c = Checks {
        lines: Vec::new(),
        failed: 0,
    };
    let missing = |g: f64, l: f64| Failure(1, format!("no analysed group for γ = {g}, L = {l}"));
    // 1. Drag at γ = 5 against Hasimoto.
    let g5 = group(&a, 5.0, o.box_length).ok_or_else(|| missing(5.0, o.box_length))?;
    // Hasimoto in marble's frame (drift relative to the solvent, −F/N_s on each bead):
    // Eq. 22 ÷ (1 − φ)², see theory::hasimoto_relative; Eq. 22 as printed is given beside it.
    let h = theory::hasimoto(kt, eta.0, r, o.box_length);
    let hr = theory::hasimoto_relative(kt, eta.0, r, o.box_length);
    let drag5 = est(g5, "drag").ok_or_else(|| missing(5.0, o.box_length))?;
    let (n, n_plain) = (sigmas(drag5, (hr, 0.0)), sigmas(drag5, (h, 0.0)));
    c.check(
        n.abs() < 2.0,
        format!(
            "γ = 5, L = {}: drag D = {:.5} ± {:.5} against Hasimoto in marble's frame {hr:.5} (η = {:.4}): {n:+.2}σ (Eq. 22 as printed, {h:.5}: {n_plain:+.2}σ)",
            o.box_length, drag5.0, drag5.1, eta.0
        ),
    );
    // 2. The three methods agree in every group.
    for g in a["groups"].as_array().into_iter().flatten() {
        let (gamma, l) = (
            g["params"]["gamma"].as_f64().unwrap_or(f64::NAN),
            g["params"]["box_length"].as_f64().unwrap_or(f64::NAN),
        );
        let m: Vec<(&str, (f64, f64))> = ["green_kubo", "msd", "drag"]
            .iter()
            .filter_map(|k| est(g, k).map(|e| (*k, e)))
            .collect();
        let mut worst = 0.0f64;
        let mut text = Vec::new();
        for i in 0..m.len() {
            text.push(format!("{} {:.5} ± {:.5}", m[i].0, m[i].1 .0, m[i].1 .1));
            for j in i + 1..m.len() {
                worst = worst.max(sigmas(m[i].1, m[j].1).abs());
            }
        }
        c.check(
            m.len() == 3 && worst < 2.0,
            format!(
                "γ = {gamma}, L = {l}: methods agree within {worst:.2}σ ({})",
                text.join(", ")
            ),
        );
    }
    // 3. D decreases with γ from near perfect slip to near no slip.
    let drags: Vec<(f64, (f64, f64))> = gammas
        .iter()
        .map(|&g| {
            group(&a, g, o.box_length)
                .and_then(|x| est(x, "drag"))
                .map(|e| (g, e))
                .ok_or_else(|| missing(g, o.box_length))
        })
        .collect::<Result<_, _>>()?;
    // Both limits in marble's frame (the conversion holds for any surface condition).
    let frame = hr / h;
    let slip = theory::diffusion_with_slip(kt, eta.0, r, o.box_length, f64::INFINITY) * frame;
    let noslip = hr;
    for w in drags.windows(2) {
        let s = sigmas(w[0].1, w[1].1);
        c.check(
            s > -2.0,
            format!(
                "D(γ = {}) = {:.5} ± {:.5} ≥ D(γ = {}) = {:.5} ± {:.5} within 2σ ({s:+.2}σ)",
                w[0].0, w[0].1 .0, w[0].1 .1, w[1].0, w[1].1 .0, w[1].1 .1
            ),
        );
    }
    let drop = sigmas(drags[0].1, drags[drags.len() - 1].1);
    c.check(
        drop > 3.0,
        format!("the drop from γ = 0 to γ = 20 is significant: {drop:.2}σ"),
    );
    let s0 = sigmas(drags[0].1, (slip, 0.0));
    c.check(
        s0.abs() < 2.0,
        format!(
            "γ = 0: D = {:.5} ± {:.5} against perfect slip {slip:.5} (marble's frame): {s0:+.2}σ",
            drags[0].1 .0, drags[0].1 .1
        ),
    );
    // No slip for a marble: its friction acts on beads up to r_c beyond R, so a no-slip marble
    // is a no-slip sphere whose hydrodynamic radius lies in that shell, R ≤ R_h ≤ R + r_c
    // (docs/validation.md: R_h = 3.25 ± 0.1 σ at γ = 20 with 10 seeds). The check is that D
    // lies between the no-slip values of those two radii within 2σ; a slipping surface
    // (R_h < R) fails it. The deviation from the R = 3 value is printed beside it.
    let last = drags[drags.len() - 1];
    let s20 = sigmas(last.1, (noslip, 0.0));
    let outer = theory::hasimoto_relative(kt, eta.0, r + r_c, o.box_length);
    let s_outer = sigmas(last.1, (outer, 0.0));
    let rh = theory::hydrodynamic_radius_relative(kt, eta.0, o.box_length, last.1 .0)
        .map(|x| format!("{x:.2}"))
        .unwrap_or("–".into());
    c.check(
        s20 < 2.0 && s_outer > -2.0,
        format!(
            "γ = {}: D = {:.5} ± {:.5} lies between no slip at R = {r} ({noslip:.5}: {s20:+.2}σ) and at R + r_c = {} ({outer:.5}: {s_outer:+.2}σ), marble's frame; R_h = {rh} σ",
            last.0, last.1 .0, last.1 .1, r + r_c
        ),
    );
    // 4. D(L) at γ = 5 follows Hasimoto.
    let mut ls = o.boxes.clone();
    ls.push(o.box_length);
    ls.sort_by(f64::total_cmp);
    for l in ls {
        let g = group(&a, 5.0, l).ok_or_else(|| missing(5.0, l))?;
        let d = est(g, "drag").ok_or_else(|| missing(5.0, l))?;
        let hl = theory::hasimoto_relative(kt, eta.0, r, l);
        let plain = theory::hasimoto(kt, eta.0, r, l);
        let (s, s_plain) = (sigmas(d, (hl, 0.0)), sigmas(d, (plain, 0.0)));
        c.check(
            s.abs() < 2.0,
            format!(
                "γ = 5, L = {l}: drag D = {:.5} ± {:.5} against Hasimoto in marble's frame {hl:.5}: {s:+.2}σ (Eq. 22 as printed, {plain:.5}: {s_plain:+.2}σ)",
                d.0, d.1
            ),
        );
    }
    // Information, not a check: the no-slip hydrodynamic radius each method implies.
    let mut info = Vec::new();
    for g in a["groups"].as_array().into_iter().flatten() {
        let rh = ["green_kubo", "msd", "drag"].map(|m| {
            g["hydrodynamic_radius_relative_frame"][m]
                .as_f64()
                .map(|r| format!("{r:.2}"))
                .unwrap_or("–".into())
        });
        info.push(format!(
            "γ = {}, L = {}: no-slip hydrodynamic radius R_h in marble's frame (GK / MSD / drag) = {} / {} / {} σ (R = 3; the surface friction reaches r_c = 1 beyond R)",
            g["params"]["gamma"], g["params"]["box_length"], rh[0], rh[1], rh[2]
        ));
    }
    let text = format!(
        "# marble validate\n\nL = {} σ (γ = 0, 5, 20) and L = {:?} (γ = 5); {} seeds × {} τ per point; F = {} ε/σ; η = {} ({}).\n\n{}\n\n{} of {} checks failed.\n\n## Hydrodynamic radius\n\n{}\n",
        o.box_length,
        o.boxes,
        o.seeds,
        o.tau,
        o.force,
        eta.0,
        eta.1,
        c.lines.iter().map(|l| format!("- {l}")).collect::<Vec<_>>().join("\n"),
        c.failed,
        c.lines.len(),
        info.iter().map(|l| format!("- {l}")).collect::<Vec<_>>().join("\n")
    );
    let path = o.out.join("VALIDATION.md");
    std::fs::write(&path, &text).map_err(|e| Failure(1, format!("{}: {e}", path.display())))?;
    for l in c.lines.iter().chain(&info) {
        println!("{l}");
    }
    println!(
        "{} of {} checks failed; {}",
        c.failed,
        c.lines.len(),
        path.display()
    );
    Ok(if c.failed == 0 {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}
