//! Study design: which scenes a sweep, `reproduce` or `validate` runs.
//!
//! A [`Plan`] is base overrides (scene keys with TOML values, applied to every run) and grid
//! axes (a key and its values); its runs are the product of the axes ([`expand`]), each with a
//! directory name made of its grid values. The paper's drag study ([`DragStudy`]: D against γ
//! in one box, Fig. 4, and against the box side L at one γ, Fig. 5) is the one plan builder
//! behind both [`reproduce_plan`] and [`validate_plan`]. Running the plans is the caller's
//! business (the `marble` binary runs them on local cores).

use crate::viscosity_study::Wave;
use marble_core::scene::Scene;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Base overrides and grid axes (key, values as TOML text).
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Plan {
    pub base: Vec<String>,
    pub grid: Vec<(String, Vec<String>)>,
}

/// Splits `KEY=V1,V2,...` at top-level commas (arrays such as [1,0,0] stay whole).
///
/// # Errors
/// No `=` or no values.
pub fn parse_grid(s: &str) -> Result<(String, Vec<String>), String> {
    let (k, v) = s.split_once('=').ok_or_else(|| {
        format!("--grid `{s}`: expected KEY=V1,V2,... e.g. --grid colloid.gamma=0,1,5")
    })?;
    let (mut depth, mut cur, mut out) = (0i32, String::new(), Vec::new());
    for c in v.chars() {
        match c {
            '[' => depth += 1,
            ']' => depth -= 1,
            _ => {}
        }
        if c == ',' && depth == 0 {
            out.push(cur.trim().to_string());
            cur.clear();
        } else {
            cur.push(c);
        }
    }
    out.push(cur.trim().to_string());
    out.retain(|x| !x.is_empty());
    if k.trim().is_empty() || out.is_empty() {
        return Err(format!("--grid `{s}`: needs a key and at least one value"));
    }
    Ok((k.trim().to_string(), out))
}

/// Reads a sweep file: `[base]` with dotted keys and values, `[grid]` with dotted keys and arrays.
///
/// ```toml
/// [base]
/// "run.steps" = 20000
/// [grid]
/// "colloid.gamma" = [0.0, 1.0, 5.0]
/// "run.seed" = [1, 2, 3]
/// ```
///
/// # Errors
/// Unreadable file, bad TOML, a grid entry that is not an array, an unknown table.
pub fn load_plan(path: &Path) -> Result<Plan, String> {
    let name = path.display();
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("{name}: cannot read sweep file: {e}"))?;
    parse_plan(&text).map_err(|e| format!("{name}: {e}"))
}

/// [`load_plan`] on the text of a sweep file.
///
/// # Errors
/// Bad TOML, a grid entry that is not an array, an unknown table.
pub fn parse_plan(text: &str) -> Result<Plan, String> {
    let t: toml::Table = text
        .parse()
        .map_err(|e: toml::de::Error| format!("not valid TOML: {}", e.message().trim()))?;
    let mut plan = Plan::default();
    for (k, v) in &t {
        match (k.as_str(), v) {
            ("base", toml::Value::Table(b)) => {
                plan.base.extend(b.iter().map(|(k, v)| format!("{k}={v}")))
            }
            ("grid", toml::Value::Table(g)) => {
                for (k, v) in g {
                    let a = v.as_array().ok_or_else(|| {
                        format!("grid key `{k}` = {v}: must be an array of values")
                    })?;
                    plan.grid
                        .push((k.clone(), a.iter().map(|x| x.to_string()).collect()));
                }
            }
            _ => {
                return Err(format!(
                    "unknown table `{k}`: a sweep file has [base] and [grid]"
                ))
            }
        }
    }
    Ok(plan)
}

/// The runs of the grid: each one's directory name and its overrides (base, then one value of
/// every axis). Without axes, one run with an empty name.
pub fn expand(plan: &Plan) -> Vec<(String, Vec<String>)> {
    let mut runs: Vec<(String, Vec<String>)> = vec![(String::new(), plan.base.clone())];
    for (k, values) in &plan.grid {
        let mut next = Vec::new();
        for (name, sets) in &runs {
            for v in values {
                let clean: String = v
                    .chars()
                    .map(|c| {
                        if c.is_ascii_alphanumeric() || c == '.' || c == '-' {
                            c
                        } else {
                            '_'
                        }
                    })
                    .collect();
                let n = if name.is_empty() {
                    format!("{k}={clean}")
                } else {
                    format!("{name}__{k}={clean}")
                };
                let mut s = sets.clone();
                s.push(format!("{k}={v}"));
                next.push((n, s));
            }
        }
        runs = next;
    }
    runs
}

/// Equilibration before production in every run of the drag study (τ).
pub const EQUILIBRATION_TIME: f64 = 20.0;
/// Spacing of the colloid frames in the drag study (τ).
pub const FRAME_INTERVAL: f64 = 0.1;

/// The paper's drag study: the colloid under a constant force F (drag D = kT V/F; Green–Kubo
/// and MSD from the fluctuations about the drift), at each γ of `gammas` in the box
/// `box_length` (Fig. 4), and at `box_gamma` in each box of `boxes` (Fig. 5), `seeds`
/// independent runs (seeds 1, 2, …) per point.
#[derive(Clone, Debug, PartialEq)]
pub struct DragStudy {
    /// Keys every run gets besides those of the study (e.g. the integrator); may be empty.
    pub overrides: Vec<String>,
    /// The time step the runs use (τ): it converts the study's times into steps.
    pub dt: f64,
    /// Production steps per run.
    pub steps: u64,
    /// |F| along x (ε/σ).
    pub force: f64,
    /// The box of the γ series (σ).
    pub box_length: f64,
    pub gammas: Vec<f64>,
    /// The further boxes of the L series (σ).
    pub boxes: Vec<f64>,
    /// The γ of the L series.
    pub box_gamma: f64,
    pub seeds: usize,
}

impl DragStudy {
    /// The overrides every run shares.
    pub fn base(&self) -> Vec<String> {
        let mut base = vec![
            format!("run.steps={}", self.steps),
            format!(
                "run.equilibration={}",
                (EQUILIBRATION_TIME / self.dt).round() as u64
            ),
            format!("colloid.external_force=[{:?}, 0.0, 0.0]", self.force),
            format!(
                "output.every={}",
                (FRAME_INTERVAL / self.dt).round().max(1.0) as u64
            ),
        ];
        base.extend(self.overrides.iter().cloned());
        base
    }

    fn seed_values(&self) -> Vec<String> {
        (1..=self.seeds).map(|s| s.to_string()).collect()
    }

    /// The two plans: γ × seed in the main box, then box × seed at `box_gamma` (none without
    /// further boxes).
    pub fn plans(&self) -> Vec<Plan> {
        let values = |x: &[f64]| x.iter().map(|v| format!("{v:?}")).collect::<Vec<_>>();
        let mut by_gamma = Plan {
            base: self.base(),
            grid: vec![
                ("colloid.gamma".into(), values(&self.gammas)),
                ("run.seed".into(), self.seed_values()),
            ],
        };
        by_gamma
            .base
            .push(format!("box.length={:?}", self.box_length));
        if self.boxes.is_empty() {
            return vec![by_gamma];
        }
        let mut by_box = Plan {
            base: self.base(),
            grid: vec![
                ("box.length".into(), values(&self.boxes)),
                ("run.seed".into(), self.seed_values()),
            ],
        };
        by_box
            .base
            .push(format!("colloid.gamma={:?}", self.box_gamma));
        vec![by_gamma, by_box]
    }

    /// The study's points, each with all its seeds, run into `dir`: the γ series in the main
    /// box, then the further boxes at `box_gamma`. A point's runs are named as in
    /// [`DragStudy::plans`] with `run.seed` first (`run.seed=<s>__colloid.gamma=<γ>`,
    /// `run.seed=<s>__box.length=<L>`).
    pub fn points(&self, dir: &str) -> Vec<Point> {
        let seeds = ("run.seed".to_string(), self.seed_values());
        let point = |name: String, gamma: f64, l: f64, key: &str, value: f64, fixed: String| {
            let mut base = self.base();
            base.push(fixed);
            Point {
                dir: dir.to_string(),
                name,
                gamma,
                box_length: l,
                force: self.force,
                plan: Plan {
                    base,
                    grid: vec![seeds.clone(), (key.into(), vec![format!("{value:?}")])],
                },
            }
        };
        let suffix = if dir.is_empty() {
            String::new()
        } else {
            format!("_F={:?}", self.force)
        };
        let mut out: Vec<Point> = self
            .gammas
            .iter()
            .map(|&g| {
                point(
                    format!("gamma={g:?}_L={:?}{suffix}", self.box_length),
                    g,
                    self.box_length,
                    "colloid.gamma",
                    g,
                    format!("box.length={:?}", self.box_length),
                )
            })
            .collect();
        out.extend(self.boxes.iter().map(|&l| {
            point(
                format!("gamma={:?}_L={l:?}{suffix}", self.box_gamma),
                self.box_gamma,
                l,
                "box.length",
                l,
                format!("colloid.gamma={:?}", self.box_gamma),
            )
        }));
        out
    }

    /// Every box of the L series (the main box included), ascending.
    pub fn all_boxes(&self) -> Vec<f64> {
        let mut ls = self.boxes.clone();
        ls.push(self.box_length);
        ls.sort_by(f64::total_cmp);
        ls.dedup();
        ls
    }

    /// The scene of the main box at `box_gamma` (seed 1): what the runs share, e.g. the colloid.
    ///
    /// # Errors
    /// An override is not a valid scene key or value.
    pub fn scene(&self) -> Result<Scene, String> {
        let mut sets = self.base();
        sets.push(format!("box.length={:?}", self.box_length));
        sets.push(format!("colloid.gamma={:?}", self.box_gamma));
        Scene::builtin()
            .with_overrides(&sets)
            .map_err(|e| e.to_string())
    }

    /// Production time per run (τ).
    pub fn production_time(&self) -> f64 {
        self.steps as f64 * self.dt
    }
}

/// The profiles of `marble reproduce`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Profile {
    /// L = 14 (and 11, 18), 3 seeds × 1000 τ per point, Shardlow at dt = 0.03, F = 3.
    Quick,
    /// L = 20 (and 11, 14, 30), 8 seeds × 3000 τ per point, Shardlow at dt = 0.03, F = 6,
    /// run point by point; F = 3 at γ = 0 beside it (linear response).
    Paper,
    /// The paper profile's pipeline in half a minute on 2 cores: L = 11 (and 12), γ = 0, 5, 20,
    /// 2 seeds × 90 τ, point by point with F = 3 at γ = 0 beside it; a check that a machine
    /// runs it, not a measurement.
    Smoke,
}

impl Profile {
    /// `quick` or `paper`.
    pub fn from_name(name: &str) -> Option<Profile> {
        match name {
            "quick" => Some(Profile::Quick),
            "paper" => Some(Profile::Paper),
            "smoke" => Some(Profile::Smoke),
            _ => None,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Profile::Quick => "quick",
            Profile::Paper => "paper",
            Profile::Smoke => "smoke",
        }
    }
}

/// What `marble reproduce` runs: the viscosity with the study's integrator and dt (everything
/// is compared with Hasimoto through η), then the drag study.
#[derive(Clone, Debug, PartialEq)]
pub struct ReproducePlan {
    pub profile: Profile,
    /// `run.integrator` of every run.
    pub integrator: &'static str,
    /// Production steps of each viscosity run (at least 6 τ_k are run whatever this says).
    /// The relative error of one run at peak shear rate γ̇ is √(4kTρ/(NmηT))/γ̇ (docs/viscosity.md),
    /// 0.8 % at L = 20, γ̇ = 0.2 τ⁻¹ and T = 150 τ (quick: 5 000 steps of 0.03 τ, which is also
    /// 6 τ_k at k = 2π/20) and 0.6 % at T = 300 τ (paper: 10 000 steps of 0.03 τ), for η₀ to
    /// about 1–2 % and 0.7 %.
    pub viscosity_steps: u64,
    /// Wavelengths of the viscosity study (`marble viscosity --waves`).
    pub viscosity_waves: Vec<Wave>,
    /// Steps of the viscosity's Green–Kubo run (`--gk-steps`), a cross-check of the shear
    /// result: its error does not depend on the box and is ±4 % after 600 τ, ±1.4 % after
    /// 18 000 τ (docs/viscosity.md).
    pub viscosity_gk_steps: u64,
    pub study: DragStudy,
    /// Run the study point by point ([`ReproducePlan::points`]), each point analysed on its
    /// own as soon as its seeds are finished: a finished point is kept as its analysis
    /// (`points/<name>/`, small enough to keep with a report) without its runs, so that a
    /// study accumulates over several invocations on machines whose run directories do not
    /// survive between them.
    pub by_point: bool,
    /// (F, its study: the main box at γ = 0, where the drift is fastest), in the directory
    /// `force-<F>`: the linear-response check beside the study's force.
    pub linear_response: Vec<(f64, DragStudy)>,
}

/// One step of a reproduce study: plans run into `dir` (relative to the study's directory).
#[derive(Clone, Debug, PartialEq)]
pub struct Round {
    pub dir: String,
    pub plans: Vec<Plan>,
}

/// One point of a study run point by point: a (γ, L, F) with all its seeds, its runs in
/// `dir` (relative to the study's directory: `""`, or `force-<F>` for a further force).
#[derive(Clone, Debug, PartialEq)]
pub struct Point {
    pub dir: String,
    /// `gamma=<γ>_L=<L>`, with `_F=<F>` for a further force: its directory under `points/`.
    pub name: String,
    pub gamma: f64,
    pub box_length: f64,
    pub force: f64,
    /// Its runs, one per seed.
    pub plan: Plan,
}

/// What `points/<name>/point.json` keeps of a finished point beside its analysis
/// (`points/<name>/analysis/`): what it ran, the colloid temperatures of its group, and the
/// runs' own wall time. A point is finished when this file exists; a record whose plan is
/// not the study's is refused, not merged.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PointRecord {
    pub name: String,
    pub profile: String,
    /// The plan its runs were made from (scene overrides shared by every run, and the grid).
    pub base: Vec<String>,
    pub grid: Vec<(String, Vec<String>)>,
    /// The marble that analysed it: its version and git revision ("0.1.0 (git …)"; records
    /// kept before the revision was added hold the version alone). The marbles that ran its
    /// runs are in each run's summary.json (`marble`).
    pub marble: String,
    /// The runs' own wall times added up (s; a run continued from a checkpoint counts its
    /// last invocation only), and their core-seconds over all their invocations (each run's
    /// summary.json `core_seconds`; records kept before hold wall time × threads of the last
    /// invocation).
    pub wall_seconds: f64,
    pub core_seconds: f64,
    pub temperatures: Vec<crate::acceptance::GroupTemperatures>,
}

impl PointRecord {
    /// The directory of a point under a study's directory: its record and its analysis.
    pub fn dir(study: &Path, point: &Point) -> PathBuf {
        study.join("points").join(&point.name)
    }

    /// The record of `point` if the study has it: Ok(None) when the point is not finished.
    ///
    /// # Errors
    /// The file cannot be read, is not a point record, or records another plan.
    pub fn read(study: &Path, point: &Point) -> Result<Option<PointRecord>, String> {
        let path = Self::dir(study, point).join("point.json");
        if !path.is_file() {
            return Ok(None);
        }
        let text = std::fs::read_to_string(&path)
            .map_err(|e| format!("{}: cannot read: {e}", path.display()))?;
        let r: PointRecord = serde_json::from_str(&text)
            .map_err(|e| format!("{}: not a marble point record: {e}", path.display()))?;
        if r.base != point.plan.base || r.grid != point.plan.grid {
            return Err(format!(
                "{}: made by another plan than this study's point {} (its runs: {:?} over {:?}; the study's: {:?} over {:?}); remove its directory to run the point again",
                path.display(),
                point.name,
                r.base,
                r.grid,
                point.plan.base,
                point.plan.grid
            ));
        }
        Ok(Some(r))
    }
}

impl ReproducePlan {
    /// Overrides of the viscosity runs (the defaults of `marble viscosity` otherwise).
    pub fn viscosity_overrides(&self) -> Vec<String> {
        let mut sets = self.study.overrides.clone();
        sets.push(format!("run.steps={}", self.viscosity_steps));
        sets
    }

    /// The plans of the main study (in the study's directory), in the order they run.
    pub fn plans(&self) -> Vec<Plan> {
        if self.by_point {
            self.points()
                .into_iter()
                .filter(|p| p.dir.is_empty())
                .map(|p| p.plan)
                .collect()
        } else {
            self.study.plans()
        }
    }

    /// The directory of a further force's runs.
    pub fn force_dir(force: f64) -> String {
        format!("force-{force}")
    }

    /// Every point of the study, the main study's and each further force's, cheapest first
    /// (the box volume; among equal ones the order of [`DragStudy::points`], each further
    /// force's point right after the main point of its γ and L), so that a study accumulated
    /// over several invocations finishes points as early as it can, and the linear response
    /// of a point is known as soon as the point.
    pub fn points(&self) -> Vec<Point> {
        let mut further: Vec<Point> = Vec::new();
        for (f, st) in &self.linear_response {
            further.extend(st.points(&Self::force_dir(*f)));
        }
        let mut out = Vec::new();
        for p in self.study.points("") {
            let same = |q: &Point| q.gamma == p.gamma && q.box_length == p.box_length;
            let (now, rest): (Vec<Point>, Vec<Point>) = further.into_iter().partition(same);
            further = rest;
            out.push(p);
            out.extend(now);
        }
        out.extend(further);
        out.sort_by(|a, b| a.box_length.total_cmp(&b.box_length));
        out
    }

    /// Everything the study runs, in order: point by point with `by_point`, else the main
    /// study and then each further force. Consecutive rounds into the same directory are
    /// merged.
    pub fn rounds(&self) -> Vec<Round> {
        let mut out: Vec<Round> = Vec::new();
        let mut push = |dir: String, plans: Vec<Plan>| match out.last_mut() {
            Some(r) if r.dir == dir => r.plans.extend(plans),
            _ => out.push(Round { dir, plans }),
        };
        if self.by_point {
            for p in self.points() {
                push(p.dir, vec![p.plan]);
            }
        } else {
            push(String::new(), self.study.plans());
            for (f, st) in &self.linear_response {
                push(Self::force_dir(*f), st.plans());
            }
        }
        out
    }

    /// The same study cut to its first `seeds` seeds (the main study and every further force):
    /// what a study holds after the runs of those seeds.
    pub fn at_seeds(&self, seeds: usize) -> ReproducePlan {
        let mut p = self.clone();
        p.study.seeds = seeds;
        for (_, st) in &mut p.linear_response {
            st.seeds = seeds;
        }
        p
    }

    /// The plans that run into `dir` (all of them, in order): what `marble sweep --status`
    /// of that directory lists.
    pub fn plans_in(&self, dir: &str) -> Vec<Plan> {
        self.rounds()
            .into_iter()
            .filter(|r| r.dir == dir)
            .flat_map(|r| r.plans)
            .collect()
    }
}

/// The seven frictions of the paper's Fig. 4 (m/τ).
pub const PAPER_GAMMAS: [f64; 7] = [0.0, 0.5, 1.0, 2.0, 5.0, 10.0, 20.0];

/// Steps between restart checkpoints in the paper profile's runs (300 τ at dt = 0.03): a run
/// stopped by a signal checkpoints where it stops; this bounds what a crash or a killed job
/// loses.
pub const PAPER_CHECKPOINT_EVERY: u64 = 10_000;

/// The plan of `marble reproduce --profile <profile>`.
///
/// Every profile runs the Shardlow integrator at dt = 0.03 (its temperature does not drift with
/// dt, the surface friction is inside its sweep, and D and the colloid temperatures are flat in
/// dt up to 0.04 at γ = 0–100: `marble validate`'s time-step study; the paper itself ran
/// velocity Verlet at dt = 0.01).
///
/// quick: L = 14 with L = 11 and 18 at γ = 5, 3 seeds × 1000 τ, F = 3 ε/σ (errors 10–20 %).
///
/// paper: L = 20 with L = 11, 14 and 30 at γ = 5, sized for errors ≤ 5 % at every point. The
/// full validation (3 seeds × 1500 τ = 4500 τ per point at L = 14 and F = 3) had relative
/// errors of 5.7–12 % for Green–Kubo and 5.1–16 % for the drag; errors fall as 1/√τ and the
/// drag's also as 1/F. 8 seeds × 3000 τ = 24 000 τ per point brings the worst Green–Kubo
/// (12 %, γ = 20) to 5.2 % and, at F = 6 ε/σ, the worst drag (16 % at F = 3) to 3.5 %; with 8
/// seeds the error bars are the seeds' scatter alone. F = 6 held linear response at γ = 5,
/// L = 14 (F = 1.5, 3, 6 agree within 1.3σ, Re = 0.57); the fastest drift is at γ = 0
/// (V ≈ 0.11 σ/τ, Re = ρV·2R/η ≈ 1.5 at L = 20), so F = 3 runs there beside the study.
pub fn reproduce_plan(profile: Profile) -> ReproducePlan {
    let dt = 0.03;
    let integrator = "shardlow";
    let mut overrides = vec![
        format!("run.integrator=\"{integrator}\""),
        format!("run.dt={dt:?}"),
    ];
    // Production steps: 3000 τ and 1000 τ (33 334 steps since the quick profile's first runs).
    let (box_length, steps, boxes, force, seeds, viscosity_steps) = match profile {
        Profile::Paper => {
            overrides.push(format!("output.checkpoint_every={PAPER_CHECKPOINT_EVERY}"));
            (20.0, 100_000, vec![11.0, 14.0, 30.0], 6.0, 8, 10_000)
        }
        Profile::Quick => (14.0, 33_334, vec![11.0, 18.0], 3.0, 3, 5_000),
        Profile::Smoke => {
            // Checkpoints within a run, as the paper profile's.
            overrides.push("output.checkpoint_every=1000".into());
            (11.0, 3_000, vec![12.0], 6.0, 2, 1_000)
        }
    };
    // quick: k σ = 0.45, 0.63 and 1.26 in boxes of 14 and 10 (an eighth of the default study's
    // particle-steps: the L = 20 runs are most of its cost) and 600 τ of Green–Kubo; paper:
    // k σ = 0.31, 0.45, 0.63 and 1.26 and 18 000 τ of Green–Kubo (the measurement in
    // docs/viscosity-shardlow-0.03).
    let small = [
        Wave::cube(14.0, 1),
        Wave::cube(10.0, 1),
        Wave::cube(10.0, 2),
    ];
    let (viscosity_waves, viscosity_gk_steps) = match profile {
        Profile::Paper => {
            let mut w = vec![Wave::cube(20.0, 1)];
            w.extend(small);
            (w, 600_000)
        }
        Profile::Quick => (small.to_vec(), 20_000),
        Profile::Smoke => (vec![Wave::cube(10.0, 1)], 2_000),
    };
    let study = DragStudy {
        overrides,
        dt,
        steps,
        force,
        box_length,
        gammas: match profile {
            Profile::Smoke => vec![0.0, 5.0, 20.0],
            _ => PAPER_GAMMAS.to_vec(),
        },
        boxes,
        box_gamma: 5.0,
        seeds,
    };
    let linear_response = match profile {
        Profile::Paper | Profile::Smoke => vec![(
            3.0,
            DragStudy {
                force: 3.0,
                gammas: vec![0.0],
                boxes: Vec::new(),
                ..study.clone()
            },
        )],
        Profile::Quick => Vec::new(),
    };
    ReproducePlan {
        profile,
        integrator,
        viscosity_steps,
        viscosity_waves,
        viscosity_gk_steps,
        by_point: profile != Profile::Quick,
        linear_response,
        study,
    }
}

/// The choices of `marble validate`.
#[derive(Clone, Debug, PartialEq)]
pub struct ValidateOptions {
    /// Box of the γ series (σ).
    pub box_length: f64,
    /// Further boxes at γ = 5 (σ).
    pub boxes: Vec<f64>,
    /// Production time per run (τ).
    pub tau: f64,
    pub seeds: usize,
    /// Constant force on the colloid (ε/σ).
    pub force: f64,
    /// Further forces at γ = 5 in the main box, for the linear-response check (ε/σ).
    pub forces: Vec<f64>,
    /// The integrator and time step of the drag study (None: the built-in scene's).
    pub integrator: Option<String>,
    pub dt: Option<f64>,
    /// The time-step study (None: not run).
    pub time_steps: Option<TimeStepOptions>,
}

/// The time-step study of `marble validate`: the drag study's runs in one box at each γ, time
/// step and integrator (velocity Verlet only where γ·dt ≤ `explicit_limit`: beyond it the
/// explicit surface friction is unstable).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimeStepOptions {
    pub box_length: f64,
    pub gammas: Vec<f64>,
    pub dts: Vec<f64>,
    pub integrators: Vec<String>,
    pub explicit_limit: f64,
    pub seeds: usize,
    /// Production time per run (τ), the same at every dt.
    pub tau: f64,
    pub force: f64,
    /// The fixed windows of the analysis (τ): Green–Kubo over [t_c, 2t_c], MSD over
    /// [t_min, 4t_min], the same at every dt so that only the time step differs.
    pub gk_cutoff: f64,
    pub msd_t_min: f64,
}

/// One series of the time-step study: an integrator at one dt, its γ series.
#[derive(Clone, Debug, PartialEq)]
pub struct TimeStepSeries {
    pub integrator: String,
    pub dt: f64,
    /// Where its runs go, relative to the validation directory.
    pub dir: String,
    pub study: DragStudy,
}

impl TimeStepOptions {
    /// A drag study per (integrator, dt), each with the γ it can run.
    pub fn series(&self) -> Vec<TimeStepSeries> {
        let mut out = Vec::new();
        for integrator in &self.integrators {
            for &dt in &self.dts {
                let gammas: Vec<f64> = self
                    .gammas
                    .iter()
                    .copied()
                    .filter(|g| integrator != "velocity-verlet" || g * dt <= self.explicit_limit)
                    .collect();
                if gammas.is_empty() {
                    continue;
                }
                out.push(TimeStepSeries {
                    integrator: integrator.clone(),
                    dt,
                    dir: format!("time-steps/{integrator}-dt{dt}"),
                    study: DragStudy {
                        overrides: vec![
                            format!("run.integrator=\"{integrator}\""),
                            format!("run.dt={dt:?}"),
                        ],
                        dt,
                        steps: (self.tau / dt).round() as u64,
                        force: self.force,
                        box_length: self.box_length,
                        gammas,
                        boxes: Vec::new(),
                        box_gamma: self.gammas.first().copied().unwrap_or(0.0),
                        seeds: self.seeds,
                    },
                });
            }
        }
        out
    }
}

/// What `marble validate` runs: the drag study (γ = 0, 5, 20 in the main box, γ = 5 in the
/// further boxes), the main box's γ = 5 at further forces, and the time-step study.
#[derive(Clone, Debug, PartialEq)]
pub struct ValidatePlan {
    pub options: ValidateOptions,
    pub study: DragStudy,
    /// (F, its study: γ = 5 in the main box), in the directory `force-<F>`.
    pub linear_response: Vec<(f64, DragStudy)>,
    pub time_steps: Vec<TimeStepSeries>,
}

impl ValidatePlan {
    pub fn plans(&self) -> Vec<Plan> {
        self.study.plans()
    }
}

/// The frictions of the validation: perfect slip, the paper's default, no slip (m/τ).
pub const VALIDATE_GAMMAS: [f64; 3] = [0.0, 5.0, 20.0];

/// The plan of `marble validate` for its options.
pub fn validate_plan(options: &ValidateOptions) -> ValidatePlan {
    let dt = options.dt.unwrap_or(Scene::builtin().dt);
    let mut overrides = Vec::new();
    if let Some(i) = &options.integrator {
        overrides.push(format!("run.integrator=\"{i}\""));
    }
    if options.dt.is_some() {
        overrides.push(format!("run.dt={dt:?}"));
    }
    let study = DragStudy {
        overrides,
        dt,
        steps: (options.tau / dt).round() as u64,
        force: options.force,
        box_length: options.box_length,
        gammas: VALIDATE_GAMMAS.to_vec(),
        boxes: options.boxes.clone(),
        box_gamma: 5.0,
        seeds: options.seeds,
    };
    let linear_response = options
        .forces
        .iter()
        .map(|&f| {
            (
                f,
                DragStudy {
                    force: f,
                    gammas: vec![study.box_gamma],
                    boxes: Vec::new(),
                    ..study.clone()
                },
            )
        })
        .collect();
    ValidatePlan {
        options: options.clone(),
        linear_response,
        time_steps: options
            .time_steps
            .as_ref()
            .map(TimeStepOptions::series)
            .unwrap_or_default(),
        study,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(plans: &[Plan]) -> Vec<String> {
        plans.iter().flat_map(expand).map(|r| r.0).collect()
    }

    #[test]
    fn grid_values_split_at_top_level_commas_only() {
        assert_eq!(
            parse_grid("colloid.external_force=[1,0,0],[2,0,0]").unwrap(),
            (
                "colloid.external_force".into(),
                vec!["[1,0,0]".into(), "[2,0,0]".into()]
            )
        );
        assert!(parse_grid("colloid.gamma")
            .unwrap_err()
            .contains("expected KEY=V1,V2,..."));
        assert!(parse_grid("colloid.gamma=")
            .unwrap_err()
            .contains("at least one value"));
    }

    #[test]
    fn a_sweep_file_gives_base_and_grid_and_refuses_other_tables() {
        let p = parse_plan("[base]\n\"run.steps\" = 300\n[grid]\n\"run.seed\" = [1, 2]\n").unwrap();
        assert_eq!(p.base, vec!["run.steps=300".to_string()]);
        assert_eq!(
            p.grid,
            vec![(
                "run.seed".to_string(),
                vec!["1".to_string(), "2".to_string()]
            )]
        );
        assert!(parse_plan("[grid]\n\"run.seed\" = 1\n")
            .unwrap_err()
            .contains("must be an array"));
        assert!(parse_plan("[runs]\n")
            .unwrap_err()
            .contains("unknown table `runs`"));
    }

    #[test]
    fn the_grid_is_the_product_of_its_axes_with_one_directory_per_run() {
        let p = Plan {
            base: vec!["run.steps=10".into()],
            grid: vec![
                ("colloid.gamma".into(), vec!["0".into(), "5".into()]),
                ("run.seed".into(), vec!["1".into(), "2".into(), "3".into()]),
            ],
        };
        let runs = expand(&p);
        assert_eq!(runs.len(), 6);
        assert_eq!(runs[0].0, "colloid.gamma=0__run.seed=1");
        assert_eq!(
            runs[5].1,
            vec!["run.steps=10", "colloid.gamma=5", "run.seed=3"]
        );
        assert_eq!(
            expand(&Plan::default()),
            vec![(String::new(), Vec::<String>::new())]
        );
    }

    #[test]
    fn reproduce_quick_runs_seven_gammas_and_two_boxes_with_three_seeds() {
        let p = reproduce_plan(Profile::Quick);
        let n = names(&p.plans());
        assert_eq!(n.len(), (7 + 2) * 3);
        assert_eq!(n[0], "colloid.gamma=0.0__run.seed=1");
        assert!(n.contains(&"box.length=18.0__run.seed=3".to_string()));
        let plans = p.plans();
        let [by_gamma, by_box] = &plans[..] else {
            panic!("two plans")
        };
        for k in [
            "run.steps=33334",
            "run.equilibration=667",
            "colloid.external_force=[3.0, 0.0, 0.0]",
            "output.every=3",
            "run.integrator=\"shardlow\"",
            "run.dt=0.03",
        ] {
            assert!(by_gamma.base.contains(&k.to_string()), "{k}");
            assert!(by_box.base.contains(&k.to_string()), "{k}");
        }
        assert!(by_gamma.base.contains(&"box.length=14.0".to_string()));
        assert!(by_box.base.contains(&"colloid.gamma=5.0".to_string()));
        assert_eq!(
            p.viscosity_overrides(),
            vec![
                "run.integrator=\"shardlow\"",
                "run.dt=0.03",
                "run.steps=5000"
            ]
        );
        let lengths: Vec<f64> = p.viscosity_waves.iter().map(|w| w.length).collect();
        assert_eq!(lengths, [14.0, 10.0, 10.0]);
        assert_eq!(p.viscosity_gk_steps, 20_000);
        // Every run is a valid scene.
        for plan in p.plans() {
            for (name, sets) in expand(&plan) {
                Scene::builtin()
                    .with_overrides(&sets)
                    .unwrap_or_else(|e| panic!("{name}: {e}"));
            }
        }
    }

    #[test]
    fn reproduce_paper_runs_the_papers_boxes_point_by_point() {
        let p = reproduce_plan(Profile::Paper);
        let lengths: Vec<f64> = p.viscosity_waves.iter().map(|w| w.length).collect();
        assert_eq!(lengths, [20.0, 14.0, 10.0, 10.0]);
        assert_eq!(p.viscosity_gk_steps, 600_000);
        // Eleven points: the seven γ and three further boxes of the study, and F = 3 at γ = 0,
        // cheapest (smallest box) first, F = 3 right after F = 6 at its γ and L, each with its
        // eight seeds.
        let points = p.points();
        let pn: Vec<&str> = points.iter().map(|x| x.name.as_str()).collect();
        assert_eq!(
            pn,
            [
                "gamma=5.0_L=11.0",
                "gamma=5.0_L=14.0",
                "gamma=0.0_L=20.0",
                "gamma=0.0_L=20.0_F=3.0",
                "gamma=0.5_L=20.0",
                "gamma=1.0_L=20.0",
                "gamma=2.0_L=20.0",
                "gamma=5.0_L=20.0",
                "gamma=10.0_L=20.0",
                "gamma=20.0_L=20.0",
                "gamma=5.0_L=30.0",
            ]
        );
        assert_eq!(points[3].dir, "force-3");
        assert_eq!(points[3].force, 3.0);
        assert_eq!((points[0].gamma, points[0].box_length), (5.0, 11.0));
        assert_eq!(
            names(&[points[0].plan.clone()]),
            (1..=8)
                .map(|s| format!("run.seed={s}__box.length=11.0"))
                .collect::<Vec<_>>()
        );
        let n = names(&p.plans());
        assert_eq!(n.len(), (7 + 3) * 8);
        assert_eq!(n[0], "run.seed=1__box.length=11.0");
        assert_eq!(n[8], "run.seed=1__box.length=14.0");
        assert_eq!(n[16], "run.seed=1__colloid.gamma=0.0");
        assert_eq!(n.last().unwrap(), "run.seed=8__box.length=30.0");
        let mut unique = n.clone();
        unique.sort();
        unique.dedup();
        assert_eq!(unique.len(), n.len());
        // The same runs, scene for scene, as the study's plans: a point's plan only regroups them.
        let mut by_point: Vec<(String, Vec<String>)> = p.plans().iter().flat_map(expand).collect();
        let mut by_study: Vec<(String, Vec<String>)> = p
            .study
            .plans()
            .iter()
            .flat_map(expand)
            .map(|(name, sets)| {
                // The study's plans name their runs γ (or L) first.
                let (a, b) = name.split_once("__").unwrap();
                (format!("{b}__{a}"), sets)
            })
            .collect();
        let scene_of = |sets: &[String]| Scene::builtin().with_overrides(sets).unwrap();
        by_point.sort_by(|x, y| x.0.cmp(&y.0));
        by_study.sort_by(|x, y| x.0.cmp(&y.0));
        assert_eq!(by_point.len(), by_study.len());
        for (x, y) in by_point.iter().zip(&by_study) {
            assert_eq!(x.0, y.0);
            assert_eq!(scene_of(&x.1), scene_of(&y.1), "{}", x.0);
        }
        let base = &p.plans()[0].base;
        for k in [
            "run.steps=100000",
            "run.equilibration=667",
            "output.every=3",
            "run.integrator=\"shardlow\"",
            "run.dt=0.03",
            "output.checkpoint_every=10000",
            "colloid.external_force=[6.0, 0.0, 0.0]",
            "colloid.gamma=5.0",
        ] {
            assert!(base.contains(&k.to_string()), "{k}: {base:?}");
        }
        assert_eq!(p.study.all_boxes(), vec![11.0, 14.0, 20.0, 30.0]);
        assert_eq!(p.study.production_time(), 3000.0);
        // The rounds follow the points, consecutive ones into one directory merged: the main
        // study up to the further force's point, that point, then the rest of the main study.
        let rounds = p.rounds();
        assert_eq!(rounds.len(), 3);
        assert_eq!(rounds[0].dir, "");
        assert_eq!(rounds[0].plans.len(), 3);
        assert_eq!(rounds[2].dir, "");
        assert_eq!(rounds[2].plans.len(), 7);
        assert_eq!(rounds[1].dir, "force-3");
        assert_eq!(
            names(&rounds[1].plans),
            (1..=8)
                .map(|s| format!("run.seed={s}__colloid.gamma=0.0"))
                .collect::<Vec<_>>()
        );
        assert!(rounds[1].plans[0]
            .base
            .contains(&"colloid.external_force=[3.0, 0.0, 0.0]".to_string()));
        assert_eq!(names(&p.plans_in("")), n);
        assert_eq!(names(&p.plans_in("force-3")).len(), 8);
        for plan in p.plans().iter().chain(&p.plans_in("force-3")) {
            for (name, sets) in expand(plan) {
                Scene::builtin()
                    .with_overrides(&sets)
                    .unwrap_or_else(|e| panic!("{name}: {e}"));
            }
        }
        // The quick profile runs its study in one round, point by point.
        let q = reproduce_plan(Profile::Quick);
        assert!(!q.by_point);
        assert_eq!(q.rounds().len(), 1);
        assert_eq!(names(&q.plans())[0], "colloid.gamma=0.0__run.seed=1");
    }

    /// A kept point is read back when its record's plan is the point's, refused when it is
    /// another's, and absent before it is written.
    #[test]
    fn a_point_record_is_read_back_only_for_its_own_plan() {
        let dir = std::env::temp_dir().join(format!("marble-point-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let p = reproduce_plan(Profile::Paper);
        let points = p.points();
        let point = &points[0];
        assert_eq!(PointRecord::read(&dir, point).unwrap(), None);
        let record = PointRecord {
            name: point.name.clone(),
            profile: "paper".into(),
            base: point.plan.base.clone(),
            grid: point.plan.grid.clone(),
            marble: "0.1.0".into(),
            wall_seconds: 12.5,
            core_seconds: 12.5,
            temperatures: vec![crate::acceptance::GroupTemperatures {
                gamma: 5.0,
                box_length: 11.0,
                kt: 1.0,
                translational: Some((1.01, 0.02)),
                rotational: None,
                rotation_free: false,
            }],
        };
        let path = PointRecord::dir(&dir, point).join("point.json");
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, serde_json::to_string_pretty(&record).unwrap()).unwrap();
        assert_eq!(
            PointRecord::read(&dir, point).unwrap(),
            Some(record.clone())
        );
        // The same record under another point's plan (other steps) is refused, naming it.
        let mut other = point.clone();
        other.plan.base[0] = "run.steps=50000".into();
        let e = PointRecord::read(&dir, &other).unwrap_err();
        assert!(
            e.contains("point.json") && e.contains("another plan"),
            "{e}"
        );
        std::fs::write(&path, "{").unwrap();
        let e = PointRecord::read(&dir, point).unwrap_err();
        assert!(e.contains("not a marble point record"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn validate_plan_runs_three_gammas_and_the_extra_boxes_per_seed() {
        let p = validate_plan(&ValidateOptions {
            box_length: 14.0,
            boxes: vec![11.0, 18.0],
            tau: 1500.0,
            seeds: 4,
            force: 2.5,
            forces: Vec::new(),
            integrator: None,
            dt: None,
            time_steps: None,
        });
        let n = names(&p.plans());
        assert_eq!(n.len(), (3 + 2) * 4);
        assert_eq!(n[0], "colloid.gamma=0.0__run.seed=1");
        assert_eq!(n.last().unwrap(), "box.length=18.0__run.seed=4");
        assert_eq!(
            p.plans()[0].base,
            vec![
                "run.steps=150000",
                "run.equilibration=2000",
                "colloid.external_force=[2.5, 0.0, 0.0]",
                "output.every=10",
                "box.length=14.0",
            ]
        );
        let scene = p.study.scene().unwrap();
        assert_eq!(scene.colloid.unwrap().external_force, [2.5, 0.0, 0.0]);
        assert_eq!(Profile::from_name("paper"), Some(Profile::Paper));
        assert_eq!(Profile::from_name("slow"), None);
    }

    /// The time-step study: velocity Verlet only where γ·dt ≤ the explicit limit, one drag study
    /// per (integrator, dt) in its own directory; the linear-response runs are the main box's
    /// γ = 5 at the further forces; --integrator and --dt reach every run of the drag study.
    #[test]
    fn validate_plan_adds_forces_and_time_steps() {
        let p = validate_plan(&ValidateOptions {
            box_length: 14.0,
            boxes: vec![11.0],
            tau: 600.0,
            seeds: 2,
            force: 3.0,
            forces: vec![1.5, 6.0],
            integrator: Some("shardlow".into()),
            dt: Some(0.03),
            time_steps: Some(TimeStepOptions {
                box_length: 11.0,
                gammas: vec![0.0, 5.0, 100.0],
                dts: vec![0.01, 0.03],
                integrators: vec!["shardlow".into(), "velocity-verlet".into()],
                explicit_limit: 1.0,
                seeds: 1,
                tau: 600.0,
                force: 3.0,
                gk_cutoff: 10.0,
                msd_t_min: 10.0,
            }),
        });
        assert_eq!(p.study.steps, 20_000);
        assert!(p.plans()[0]
            .base
            .contains(&"run.integrator=\"shardlow\"".to_string()));
        assert!(p.plans()[1].base.contains(&"run.dt=0.03".to_string()));
        assert_eq!(p.linear_response.len(), 2);
        let (f, lr) = &p.linear_response[1];
        assert_eq!(
            (*f, lr.gammas.clone(), lr.plans().len()),
            (6.0, vec![5.0], 1)
        );
        assert!(lr.plans()[0]
            .base
            .contains(&"colloid.external_force=[6.0, 0.0, 0.0]".to_string()));
        let t: Vec<(String, f64, Vec<f64>, u64)> = p
            .time_steps
            .iter()
            .map(|s| {
                (
                    s.integrator.clone(),
                    s.dt,
                    s.study.gammas.clone(),
                    s.study.steps,
                )
            })
            .collect();
        assert_eq!(
            t,
            vec![
                ("shardlow".into(), 0.01, vec![0.0, 5.0, 100.0], 60_000),
                ("shardlow".into(), 0.03, vec![0.0, 5.0, 100.0], 20_000),
                (
                    "velocity-verlet".into(),
                    0.01,
                    vec![0.0, 5.0, 100.0],
                    60_000
                ),
                ("velocity-verlet".into(), 0.03, vec![0.0, 5.0], 20_000),
            ]
        );
        assert_eq!(p.time_steps[3].dir, "time-steps/velocity-verlet-dt0.03");
        let names = names(&p.time_steps[3].study.plans());
        assert_eq!(
            names,
            vec![
                "colloid.gamma=0.0__run.seed=1",
                "colloid.gamma=5.0__run.seed=1"
            ]
        );
    }
}
