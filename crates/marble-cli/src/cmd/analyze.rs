//! `marble analyze`: D three ways with errors, Hasimoto, the rotational D_r two ways with
//! Stokes and the rotational slip length, tables and figures.

use super::common::{
    bad_input, claim_analysis_dir, existing, positive_arg, read_viscosity, Failure,
};
use marble_analysis::diffusion::Options;
use marble_analysis::report::{significant, slip_text, with_error};
use marble_analysis::result::{GroupResult, MethodEstimate};
use marble_analysis::Settings;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(clap::Args)]
pub struct Args {
    /// Run directories, colloid tables (.csv, .parquet), HOOMD GSD files (.gsd) or LAMMPS
    /// dumps (.dump, .lammpstrj); inputs with equal parameters form one group of independent
    /// runs.
    #[arg(required = true)]
    pub inputs: Vec<PathBuf>,
    /// The inputs' format when their names do not tell: run, table, gsd or lammps.
    #[arg(long)]
    pub format: Option<String>,
    /// GSD and LAMMPS inputs: the colloid is the one particle of this type (GSD type name,
    /// LAMMPS type; GSD default `colloid`).
    #[arg(long = "type", value_name = "TYPE")]
    pub type_name: Option<String>,
    /// GSD and LAMMPS inputs: the colloid's particle index (GSD, from 0) or atom id (LAMMPS).
    #[arg(long, conflicts_with = "type_name")]
    pub id: Option<u64>,
    /// GSD and LAMMPS inputs: time per step (τ), t = step · DT (a LAMMPS dump needs it; a GSD
    /// file without log/marble/time too).
    #[arg(long, value_name = "DT", allow_negative_numbers = true)]
    pub dt: Option<f64>,
    /// Output directory: new, empty, or an earlier analysis (whose files are replaced).
    #[arg(long, default_value = "marble-analysis")]
    pub out: PathBuf,
    /// Write into an --out directory that holds other files (files of the analysis's names
    /// are replaced).
    #[arg(long)]
    pub force: bool,
    /// Runs with several colloids (colloid.lattice, colloid.random): analyse each colloid as its
    /// own group instead of the colloids of a run (and of runs with the same parameters) as the
    /// runs of one group.
    #[arg(long)]
    pub per_colloid: bool,
    /// Parameters of table inputs as scene keys, e.g. --set colloid.gamma=5 --set box.length=20.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
    /// Solvent viscosity η (m/(στ)) for theory; default the paper's 1.23.
    #[arg(long, allow_negative_numbers = true)]
    pub eta: Option<f64>,
    /// Take η from a `marble viscosity` result (DIR/viscosity.json).
    #[arg(long, value_name = "FILE", conflicts_with = "eta")]
    pub viscosity: Option<PathBuf>,
    /// Start of the MSD fit (τ): the fit is over [t_min, 4 t_min]; `auto`: per group, the first
    /// window from which no later MSD slope rises more than 2σ above it (see the window scan,
    /// windows.svg).
    #[arg(long, allow_negative_numbers = true, default_value = "25")]
    pub msd_t_min: String,
    /// Green–Kubo cut-off t_c (τ): D averages the running integral over [t_c, 2 t_c]; `auto`:
    /// per group, the first window from which no later plateau rises more than 2σ above it.
    #[arg(long, allow_negative_numbers = true, default_value = "25")]
    pub gk_cutoff: String,
    /// Discarded start of a driven run before the drift is averaged (τ).
    #[arg(long, allow_negative_numbers = true, default_value_t = 25.0)]
    pub drag_transient: f64,
    /// Blocks for the within-run error of a single run.
    #[arg(long, allow_negative_numbers = true, default_value_t = 5)]
    pub blocks: usize,
    /// Also report Green–Kubo and MSD with the periodic box's hydrodynamic tail beyond the
    /// window added from η (a model: 7 % of D at L = 18, 10 % at L = 20 for the default
    /// window), as `green_kubo_corrected` and `msd_corrected` beside the plain values. Needs
    /// the box size and η; the plain values are the default.
    #[arg(long)]
    pub tail_correction: bool,
    /// The plain estimators (the default; accepted for older scripts).
    #[arg(long, hide = true, conflicts_with = "tail_correction")]
    pub no_tail_correction: bool,
    /// Rotational Green–Kubo cut-off (τ): D_r averages the running integral of ω over
    /// [t_c, 2 t_c].
    #[arg(long, allow_negative_numbers = true, default_value_t = 25.0)]
    pub rotation_gk_cutoff: f64,
    /// Start of the orientation-correlation and rotation-vector MSD fits (τ); they end at
    /// 4 times this.
    #[arg(long, allow_negative_numbers = true, default_value_t = 25.0)]
    pub rotation_t_min: f64,
}

impl Args {
    /// The estimators' options, checked.
    fn options(&self) -> Result<Options, Failure> {
        let (msd_t_min, msd_t_min_auto) = window_arg("--msd-t-min", &self.msd_t_min)?;
        let (gk_cutoff, gk_cutoff_auto) = window_arg("--gk-cutoff", &self.gk_cutoff)?;
        if !(self.drag_transient >= 0.0 && self.drag_transient.is_finite()) {
            return Err(bad_input(format!(
                "--drag-transient {}: must be a finite number ≥ 0",
                self.drag_transient
            )));
        }
        if self.blocks < 2 {
            return Err(bad_input(format!(
                "--blocks {}: must be at least 2",
                self.blocks
            )));
        }
        Ok(Options {
            msd_t_min,
            gk_cutoff,
            drag_transient: self.drag_transient,
            blocks: self.blocks,
            tail_correction: self.tail_correction,
            gk_cutoff_auto,
            msd_t_min_auto,
        })
    }
}

/// A window option: a positive time (τ), or `auto` (the default time 25 τ is kept as the
/// fallback when no flat window is found).
fn window_arg(name: &str, text: &str) -> Result<(f64, bool), Failure> {
    if text.trim() == "auto" {
        return Ok((25.0, true));
    }
    match text.trim().parse::<f64>() {
        Ok(x) if x > 0.0 && x.is_finite() => Ok((x, false)),
        _ => Err(bad_input(format!(
            "{name} {text}: must be a positive time in τ or `auto`"
        ))),
    }
}

/// `v ± s` with the digits the error supports, `v (no error)` or `–`.
fn estimate(e: Option<&MethodEstimate>) -> String {
    match e {
        Some(e) => with_error(e.value, e.stderr),
        None => "–".into(),
    }
}

pub fn run(args: Args) -> Result<ExitCode, Failure> {
    let eta = match (args.eta, &args.viscosity) {
        (Some(e), _) => Some((e, "--eta".to_string())),
        (None, Some(p)) => Some(read_viscosity(p)?),
        (None, None) => None,
    };
    positive_arg("--rotation-gk-cutoff", args.rotation_gk_cutoff)?;
    positive_arg("--rotation-t-min", args.rotation_t_min)?;
    let mut settings = Settings {
        options: args.options()?,
        rotation: marble_analysis::rotation::Options {
            gk_cutoff: args.rotation_gk_cutoff,
            t_min: args.rotation_t_min,
        },
        ..Default::default()
    };
    if let Some((e, source)) = eta {
        positive_arg("--eta", e)?;
        settings.eta = e;
        settings.eta_source = source;
        settings.eta_stated = true;
    }
    for p in &args.inputs {
        existing(p)?;
    }
    claim_analysis_dir(&args.out, args.force)?;
    let mut trajectories = Vec::new();
    if let (Some(set), Some(dir)) = (args.sets.first(), args.inputs.iter().find(|p| p.is_dir())) {
        return Err(bad_input(format!(
            "--set {set}: {} is a run directory, whose parameters are its scene's; --set describes tables and other engines' files only",
            dir.display()
        )));
    }
    let foreign = marble_analysis::input::Foreign {
        format: args
            .format
            .as_deref()
            .map(marble_analysis::input::Format::parse)
            .transpose()
            .map_err(bad_input)?,
        type_name: args.type_name.clone(),
        id: args.id,
        dt: args.dt,
    };
    if let Some(dt) = args.dt {
        positive_arg("--dt", dt)?;
    }
    for p in &args.inputs {
        for (k, mut t) in marble_analysis::input::load_all(p, &args.sets, &foreign)
            .map_err(bad_input)?
            .into_iter()
            .enumerate()
        {
            if args.per_colloid && t.params.colloids > 1 {
                // Each colloid alone: the centre of mass of them all belongs to no one group.
                t.params.colloid = Some(k as u64);
                t.collective = None;
            }
            for w in &t.warnings {
                eprintln!("marble: warning: {w}");
            }
            trajectories.push(t);
        }
    }
    let result =
        marble_analysis::analyze(&trajectories, &settings, &args.out).map_err(|e| Failure(1, e))?;
    println!("analysis directory: {}", args.out.display());
    if result.groups.iter().any(|g| g.hasimoto.is_some()) {
        println!("η = {} m/(στ) ({})", settings.eta, settings.eta_source);
    }
    for g in &result.groups {
        let (p, d) = (&g.params, &g.diffusion);
        let box_ = if p.box_length.is_finite() {
            format!("L = {} σ", p.box_length)
        } else if let Some([x, y, z]) = p.box_lengths {
            format!("box {x} × {y} × {z} σ")
        } else {
            "L not stated".into()
        };
        // With --per-colloid a group is one colloid: name it (its input `DIR (colloid k)`).
        let which = match (args.per_colloid, g.inputs.as_slice()) {
            (true, [one]) if one.ends_with(')') => {
                format!(
                    ", {}",
                    one.rsplit_once('(')
                        .map_or("", |x| x.1)
                        .trim_end_matches(')')
                )
            }
            _ => String::new(),
        };
        println!(
            "γ = {} m/τ, {box_}{which}, {} run(s): D (σ²/τ) Green–Kubo {}, MSD {}, drag {}",
            p.gamma,
            g.inputs.len(),
            estimate(Some(&d.green_kubo)),
            estimate(Some(&d.msd)),
            estimate(d.drag.as_ref()),
        );
        if let Some(c) = &g.collective_drag {
            println!(
                "  centre of mass of each run's colloids: drift as a D (kT V·F̂/|F|) {} σ²/τ",
                estimate(Some(c))
            );
        }
        if let (Some(gk), Some(msd)) = (&g.collective_green_kubo, &g.collective_msd) {
            println!(
                "  centre of mass of each run's colloids, N × its diffusion (the drift a drive would give): Green–Kubo {}, MSD {} σ²/τ",
                estimate(Some(gk)),
                estimate(Some(msd))
            );
        }
        if let (Some(gk), Some(msd)) = (&d.green_kubo_corrected, &d.msd_corrected) {
            println!(
                "  with the tail model beyond the window (a correction, not a measurement): Green–Kubo {}, MSD {}",
                estimate(Some(gk)),
                estimate(Some(msd))
            );
        }
        match (&g.hasimoto, g.slip_length) {
            (Some(h), Some(slip)) => println!(
                "  Hasimoto no slip {} σ²/τ (marble's frame {}), perfect slip {}; slip length {}",
                significant(h.value, 4),
                significant(h.relative_frame, 4),
                significant(h.full_slip, 4),
                slip_text(Some(slip), g.slip_length_range)
            ),
            _ => println!(
                "  {}",
                g.theory_omitted
                    .as_deref()
                    .unwrap_or("no theory comparison")
            ),
        }
        for w in &g.warnings {
            eprintln!("marble: warning: {w}");
        }
        if let Some(line) = rotation_line(g) {
            println!("  {line}");
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// The rotational line of a group: D_r two ways, value and error to the error's 2 significant
/// digits, the no-slip theory and the slip lengths from rotation and from translation.
fn rotation_line(g: &GroupResult) -> Option<String> {
    let r = g.diffusion_rotational.as_ref()?;
    let show = |e: Option<&MethodEstimate>| {
        e.map_or("-".to_string(), |e| {
            format!("{} 1/τ", with_error(e.value, e.stderr))
        })
    };
    let b_rot = g
        .slip_length_rotational
        .as_ref()
        .map_or("-".to_string(), |b| {
            format!("{} σ ({})", with_error(b.value, b.stderr), b.from)
        });
    let b_trans = slip_text(g.slip_length, g.slip_length_range);
    let measured = format!(
        "rotation: D_r,GK = {}, D_r,orientation = {}, D_r,MSD(∫ω) = {}",
        show(Some(&r.green_kubo)),
        show(r.orientation.as_ref()),
        show(r.rotation_vector_msd.as_ref()),
    );
    if !r.theory.no_slip.is_finite() {
        return Some(measured);
    }
    Some(format!(
        "{measured}; no slip kT/(8πηR³) − kT/(6ηL³) = {} 1/τ (unbounded {}); slip length from rotation {}, from translation {}",
        significant(r.theory.no_slip, 4),
        significant(r.theory.no_slip_unbounded, 4),
        b_rot,
        b_trans,
    ))
}
