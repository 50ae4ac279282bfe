//! `marble simulate`: one run (or the continuation of one) into a run directory.

use super::common::{
    bad_input, claim_run_dir, load_scene, pool, progress_bar, Failure, SceneArgs, Signals,
};
use marble_core::run::{self, Progress, RunConfig};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub scene: SceneArgs,
    /// Run directory; it must not hold a run already (see --resume, --force).
    #[arg(long, default_value = "marble-run")]
    pub out: PathBuf,
    /// Replace the run already in --out: its directory is emptied first (frames, snapshots,
    /// checkpoint, exports, analyses). A directory that holds no marble run is never emptied.
    #[arg(long, conflicts_with = "resume")]
    pub force: bool,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// Start or continue the run in DIR (its scene.toml): continue from its checkpoint (e.g.
    /// with --set run.steps=N, larger), start it if it has none, do nothing if it is finished.
    #[arg(long, value_name = "DIR")]
    pub resume: Option<PathBuf>,
}

pub fn run(args: Args) -> Result<ExitCode, Failure> {
    let resume = args.resume.as_deref();
    let out = resume.unwrap_or(args.out.as_path());
    let scene = match resume {
        Some(dir) => {
            if args.scene.scene.is_some() {
                return Err(bad_input(
                    "--resume DIR takes its scene from DIR/scene.toml; give no SCENE file",
                ));
            }
            run::resume_scene(dir, &args.scene.sets).map_err(|e| bad_input(e.to_string()))?
        }
        None => {
            let scene = load_scene(&args.scene)?;
            claim_run_dir(out, args.force)?;
            scene
        }
    };
    // --resume is "start or continue": a finished run is left alone, a run without a
    // checkpoint (never started, or killed before its first checkpoint) starts from its scene.
    let mut resume = resume;
    if let Some(dir) = resume {
        match run::status(dir, &scene) {
            run::RunStatus::Finished(s) => {
                println!(
                    "{}: finished ({} production steps); nothing to do",
                    dir.display(),
                    s.steps
                );
                return Ok(ExitCode::SUCCESS);
            }
            run::RunStatus::NotStarted
            | run::RunStatus::Partial {
                checkpoint: false, ..
            } => {
                resume = None;
            }
            _ => {}
        }
    }
    let pool = pool(args.scene.threads)?;
    let signals = Signals::register();
    let total = scene.equilibration + scene.steps;
    let bar = progress_bar(
        total,
        "{spinner} [{elapsed_precise}] {wide_bar} {pos}/{len} steps  {per_sec}  ETA {eta}",
        args.quiet,
    );
    let threads = pool.current_num_threads();
    let cfg = RunConfig {
        out_dir: Some(out.to_path_buf()),
        stop: Some(signals.stop.clone()),
        threads,
        program: format!("marble {}", crate::VERSION),
    };
    if !args.quiet {
        eprintln!(
            "marble: L = {} σ, {} solvent beads{}, {} + {} steps of {} τ, {} threads → {}",
            marble_core::scene::show_box(scene.box_lengths),
            scene.n_solvent(),
            match scene.n_colloids() {
                0 => String::new(),
                1 => " + 1 colloid".to_string(),
                n => format!(" + {n} colloids"),
            },
            scene.equilibration,
            scene.steps,
            scene.dt,
            threads,
            out.display()
        );
    }
    let result = pool.install(|| match resume {
        Some(_) => run::resume(&args.scene.sets, &cfg, &mut |p: Progress| {
            bar.set_position(p.done)
        })
        .map(|r| r.1),
        None => run::run(&scene, &cfg, &mut |p: Progress| bar.set_position(p.done)),
    });
    bar.finish_and_clear();
    let outcome = result.map_err(|e| {
        if e.is_input() {
            bad_input(e.to_string())
        } else {
            Failure(
                1,
                format!("{e} (frames written so far are in {})", out.display()),
            )
        }
    })?;
    let s = &outcome.summary;
    println!("run directory: {}", out.display());
    println!(
        "steps: {} production ({} equilibration), {:.3e} particle-steps/s on {} threads, {:.1} s",
        s.steps, s.equilibration, s.particle_steps_per_second, threads, s.wall_seconds
    );
    let t = &s.temperature;
    println!(
        "solvent temperature: {:.5} ± {:.5} ε (target {})",
        t.solvent.mean, t.solvent.stderr, scene.kt
    );
    if let (Some(a), Some(b)) = (t.colloid_translational, t.colloid_rotational) {
        println!(
            "colloid temperature: translational {:.4} ± {:.4} (lab frame, M⟨V²⟩/3), rotational {:.4} ± {:.4} ε",
            a.mean, a.stderr, b.mean, b.stderr
        );
        if let Some((t, e)) = temperature_about_drift(out, s.n_solvent) {
            println!(
                "colloid translational temperature about its drift, relative to the solvent: {t:.4} ± {e:.4} ε (from the frames)"
            );
        }
    }
    println!(
        "largest |total momentum| component: {:.3e}",
        s.momentum_max_abs
    );
    if s.interrupted {
        eprintln!(
            "marble: interrupted after {} steps; frames so far are readable in {}",
            outcome.steps_done,
            out.display()
        );
        return Ok(ExitCode::from(signals.exit_code()));
    }
    if !args.quiet {
        eprintln!("marble: {}", longer_run_hint(&scene, s.wall_seconds));
    }
    Ok(ExitCode::SUCCESS)
}

/// The closing hint: ten times the production steps, and the time that would take at this
/// run's speed (the equilibration is run once either way).
fn longer_run_hint(scene: &marble_core::scene::Scene, wall_seconds: f64) -> String {
    let steps = (scene.steps * 10).max(1000);
    let total = (scene.equilibration + scene.steps).max(1) as f64;
    let per_step = wall_seconds / total;
    let estimate = per_step * (scene.equilibration + steps) as f64;
    format!(
        "for a longer run: --set run.steps={steps} (now {}; about {} at this speed)",
        scene.steps,
        super::common::duration_text(estimate)
    )
}

/// The colloids' translational temperature about their drift relative to the solvent, from
/// the run's frames ([`marble_analysis::acceptance::frames_temperature_about_drift`]); None
/// without enough frames. The lab-frame M⟨V²⟩/3 of summary.json is kT M_s/(M + M_s) at rest
/// and holds the drift's M|V̄|²/3 under a force (0.1–0.3 ε at the paper's forces).
fn temperature_about_drift(out: &std::path::Path, n_solvent: u64) -> Option<(f64, f64)> {
    let trajs =
        marble_analysis::input::load_all(out, &[], &marble_analysis::input::Foreign::default())
            .ok()?;
    let colloids: Vec<([&[f64]; 3], f64)> = trajs
        .iter()
        .map(|t| ([&t.v[0][..], &t.v[1][..], &t.v[2][..]], t.params.mass))
        .collect();
    let system = n_solvent as f64 + colloids.iter().map(|c| c.1).sum::<f64>();
    marble_analysis::acceptance::frames_temperature_about_drift(&colloids, system)
}
