//! marble-analysis end to end: groups, tables, figures and analysis.json.

use marble_analysis::input::{Params, Trajectory};
use marble_analysis::{analyze, Settings};
use std::path::PathBuf;

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("marble-analysis-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// The text of an SVG document, tags left out and white space collapsed (a legend label may
/// be wrapped over two lines).
fn text_of(svg: &str) -> String {
    let mut out = String::new();
    let mut in_tag = false;
    for c in svg.chars() {
        match c {
            '<' => {
                in_tag = true;
                out.push(' ');
            }
            '>' => in_tag = false,
            c if !in_tag => out.push(c),
            _ => {}
        }
    }
    out.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// Analysis settings for synthetic Ornstein–Uhlenbeck colloids: their velocity correlation is
/// a single exponential, without the hydrodynamic tail of a periodic fluid, so the tail
/// correction (tested in marble-analysis) is off.
fn ou_settings() -> Settings {
    let mut s = Settings::default();
    s.options.tail_correction = false;
    s
}

/// Exact Ornstein–Uhlenbeck colloid (velocity relaxation τ_v, ⟨v_a²⟩ = kT/M) with a drift
/// `drift` added to the velocity (a driven run): D = (kT/M) τ_v.
fn synthetic(gamma: f64, l: f64, force: f64, seed: u64, n: usize) -> Trajectory {
    let (dt, tau, s2): (f64, f64, f64) = (0.5, 2.0, 0.01);
    let mut state = seed.wrapping_mul(0x9E3779B97F4A7C15) | 1;
    let mut uni = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut gauss = move || {
        let (a, b) = (1.0 - uni(), uni());
        (-2.0 * a.ln()).sqrt() * (2.0 * std::f64::consts::PI * b).cos()
    };
    let a = (-dt / tau).exp();
    let b = (s2 * (1.0 - a * a)).sqrt();
    let drift = force * s2 * tau; // v = D F / kT with kT = 1
    let mut r: [Vec<f64>; 3] = Default::default();
    let mut v: [Vec<f64>; 3] = Default::default();
    for c in 0..3 {
        let (mut x, mut pos) = (s2.sqrt() * gauss(), 0.0);
        for _ in 0..n {
            let vel = x + if c == 0 { drift } else { 0.0 };
            v[c].push(vel);
            r[c].push(pos);
            let xn = a * x + b * gauss();
            pos += 0.5 * dt * (x + xn) + if c == 0 { drift * dt } else { 0.0 };
            x = xn;
        }
    }
    let w = [v[1].clone(), v[2].clone(), v[0].clone()];
    let zero = vec![0.0; n];
    Trajectory {
        source: format!("synthetic-{gamma}-{l}-{seed}"),
        params: Params {
            gamma,
            box_length: l,
            box_sides: [l; 3],
            radius: 3.0,
            kt: 1.0,
            mass: 100.0,
            inertia: 360.0,
            density: 3.0,
            coupling: "tunable-slip".into(),
            external_force: [force, 0.0, 0.0],
            paper_solvent: true,
            lattice: [1; 3],
            colloids: 1,
            colloid: None,
            listed: false,
        },
        dt,
        t: (0..n).map(|k| k as f64 * dt).collect(),
        r,
        v,
        w: Some(w),
        q: None,
        phi: None,
        f: None,
        u: Some([zero.clone(), zero.clone(), zero]),
        warnings: Vec::new(),
        collective: None,
        shared_box: None,
    }
}

/// Three independent runs per group, three γ (0, 1, 5) and two L, given in no order: the groups
/// come out ordered by γ, then L; every figure is written as
/// SVG with its series and as PNG and PDF beside it, the tables have the interface's columns, and the three methods
/// recover the synthetic D = 0.02 within 3 standard errors.
#[test]
fn analysis_writes_tables_figures_and_recovers_known_diffusion() {
    let mut trs = Vec::new();
    for (g, l) in [(5.0, 20.0), (1.0, 20.0), (0.0, 20.0), (5.0, 30.0)] {
        for seed in 0..3 {
            trs.push(synthetic(
                g,
                l,
                0.5,
                seed + 10 * g as u64 + l as u64,
                40_000,
            ));
        }
    }
    let out = tmp("figs");
    let result = serde_json::to_value(analyze(&trs, &ou_settings(), &out).unwrap()).unwrap();
    let groups = result["groups"].as_array().unwrap();
    assert_eq!(groups.len(), 4);
    // Groups in the order of their parameters as numbers, whatever the input's order.
    let order: Vec<(f64, f64)> = groups
        .iter()
        .map(|g| {
            (
                g["params"]["gamma"].as_f64().unwrap(),
                g["params"]["box_length"].as_f64().unwrap(),
            )
        })
        .collect();
    assert_eq!(order, [(0.0, 20.0), (1.0, 20.0), (5.0, 20.0), (5.0, 30.0)]);
    for g in groups {
        assert_eq!(g["inputs"].as_array().unwrap().len(), 3);
        for m in ["green_kubo", "msd", "drag"] {
            let v = g["diffusion"][m]["value"].as_f64().unwrap();
            let s = g["diffusion"][m]["stderr"].as_f64().unwrap();
            assert!((v - 0.02).abs() < 3.0 * s, "{m}: {v} ± {s} vs 0.02");
            let from = g["diffusion"][m]["error_from"].as_str().unwrap();
            assert!(from.starts_with("runs"), "{from}");
        }
        assert!(g["hasimoto"]["value"].as_f64().unwrap() > 0.0);
        // The slip lengths of D ∓ its error bracket the slip length of D ("infinite" = +∞).
        let b = |v: &serde_json::Value| v.as_f64().unwrap_or(f64::INFINITY);
        let range = g["slip_length_range"]
            .as_array()
            .expect("slip_length_range");
        let (lo, mid, hi) = (b(&range[0]), b(&g["slip_length"]), b(&range[1]));
        assert!(lo <= mid && mid <= hi, "{lo} {mid} {hi}");
        for k in ["gamma", "box_length", "radius", "kT"] {
            assert!(g["params"][k].is_number());
        }
    }
    // MARBLE_KEEP_FIGURES=DIR keeps the figures (SVG, PNG, PDF) for a look.
    if let Ok(keep) = std::env::var("MARBLE_KEEP_FIGURES") {
        let _ = std::fs::create_dir_all(&keep);
        for stem in [
            "vacf",
            "msd",
            "diffusion_vs_gamma",
            "diffusion_vs_box",
            "windows",
        ] {
            for ext in ["svg", "png", "pdf"] {
                let f = format!("{stem}.{ext}");
                let _ = std::fs::copy(out.join(&f), std::path::Path::new(&keep).join(&f));
            }
        }
    }
    for (file, series) in [
        (
            "vacf.svg",
            vec![
                "t^(−3/2) tail (Alder–Wainwright), γ = 0, L = 20: η = 1.23 m/(στ)",
                "t^(−5/2) tail (no slip)",
                "γ = 5, L = 20",
            ],
        ),
        ("msd.svg", vec!["γ = 1, L = 20: fit over [25, 100] τ, D = "]),
        (
            "diffusion_vs_gamma.svg",
            vec![
                "Green–Kubo (VACF)",
                "MSD",
                "constant force (drag)",
                "no slip, Hasimoto Eq. 22: η = 1.23 m/(στ), R = 3 σ, L = 20 σ",
                "perfect slip",
            ],
        ),
        (
            "diffusion_vs_box.svg",
            vec![
                "Hasimoto, Eq. 22: η = 1.23 m/(στ), R = 3 σ",
                "constant force (drag)",
            ],
        ),
        ("windows.svg", vec!["Green–Kubo: the running integral"]),
    ] {
        let svg = std::fs::read_to_string(out.join(file)).unwrap();
        assert!(
            svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"),
            "{file} is not an SVG document"
        );
        assert!(svg.contains("<text"), "{file}: no text elements");
        let text = text_of(&svg);
        for s in series {
            assert!(text.contains(s), "{file}: series {s:?} missing in {text}");
        }
        for ext in ["png", "pdf"] {
            // PDF is marble-analysis' default feature `pdf`, on in this package's build.
            let f = out.join(file).with_extension(ext);
            assert!(
                std::fs::metadata(&f).is_ok_and(|m| m.len() > 1000),
                "{} missing or empty",
                f.display()
            );
        }
    }
    for (stem, cols) in [
        ("vacf", "group,t,cv,cw"),
        ("msd", "group,t,msd"),
        ("green_kubo", "group,t,d_running"),
    ] {
        let csv = std::fs::read_to_string(out.join(format!("{stem}.csv"))).unwrap();
        assert_eq!(csv.lines().next().unwrap(), cols);
        assert!(out.join(format!("{stem}.parquet")).exists());
    }
    let summary = std::fs::read_to_string(out.join("summary.csv")).unwrap();
    assert_eq!(summary.lines().count(), 5);
    let _ = std::fs::remove_dir_all(&out);
}

/// With zero total momentum the solvent moves as u = −(M/N_s m) V, and Hasimoto's D (like the
/// drag) refers to the colloid's motion relative to the solvent (`theory::hasimoto_relative`): Green–Kubo and MSD
/// of a run with that u give (1 + M/N_s m)² times the lab-frame D, to round-off.
#[test]
fn green_kubo_and_msd_use_motion_relative_to_the_solvent() {
    let lab = synthetic(5.0, 20.0, 0.0, 11, 40_000);
    let mu = 0.0928; // M/(N_s m) at L = 11 for the paper's colloid
    let mut rel = synthetic(5.0, 20.0, 0.0, 11, 40_000);
    rel.u = Some(std::array::from_fn(|a| {
        rel.v[a].iter().map(|v| -mu * v).collect()
    }));
    let run = |t: Trajectory, name: &str| {
        let out = tmp(name);
        let a = serde_json::to_value(marble_analysis::analyze(&[t], &ou_settings(), &out).unwrap())
            .unwrap();
        let d = &a["groups"][0]["diffusion"];
        let _ = std::fs::remove_dir_all(&out);
        (
            d["green_kubo"]["value"].as_f64().unwrap(),
            d["msd"]["value"].as_f64().unwrap(),
        )
    };
    let (g0, m0) = run(lab, "frame-lab");
    let (g1, m1) = run(rel, "frame-rel");
    let k = (1.0 + mu) * (1.0 + mu);
    assert!(
        (g1 / g0 - k).abs() < 1e-9,
        "GK ratio {} against {k}",
        g1 / g0
    );
    // The MSD integrates u by the trapezoid rule on frames 0.5 τ apart: ratio within 1e-3.
    assert!(
        (m1 / m0 - k).abs() < 1e-3 * k,
        "MSD ratio {} against {k}",
        m1 / m0
    );
}
