//! `marble simulate`: one run (or the continuation of one) into a run directory.

use super::common::{
    bad_input, load_scene, pool, progress_bar, Failure, SceneArgs, Signals, SummaryView,
};
use marble_core::run::{self, Progress, RunConfig};
use marble_core::scene::Scene;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub scene: SceneArgs,
    /// Run directory.
    #[arg(long, default_value = "marble-run")]
    pub out: PathBuf,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// Continue the run in DIR from its checkpoint (e.g. with --set run.steps=N, larger).
    #[arg(long, value_name = "DIR")]
    pub resume: Option<PathBuf>,
}

/// The scene of a resumed run: DIR/scene.toml with the --set keys a continuation may change.
fn resumed_scene(dir: &std::path::Path, args: &SceneArgs) -> Result<Scene, Failure> {
    if args.scene.is_some() {
        return Err(bad_input(
            "--resume DIR takes its scene from DIR/scene.toml; give no SCENE file",
        ));
    }
    for s in &args.sets {
        let key = s.split('=').next().unwrap_or("").trim();
        if key != "run.steps" && key != "output.checkpoint_every" {
            return Err(bad_input(format!("--resume with --set {key}: only run.steps and output.checkpoint_every may change when a run continues")));
        }
    }
    let sp = dir.join("scene.toml");
    let text = std::fs::read_to_string(&sp).map_err(|e| {
        bad_input(format!(
            "{}: cannot read: {e} (is {} a run directory?)",
            sp.display(),
            dir.display()
        ))
    })?;
    Scene::from_toml_str(&text)
        .map_err(|e| bad_input(format!("{}: {e}", sp.display())))?
        .with_overrides(&args.sets)
        .map_err(|e| bad_input(e.to_string()))
}

pub fn run(args: Args) -> Result<ExitCode, Failure> {
    let resume = args.resume.as_deref();
    let out = resume.unwrap_or(args.out.as_path());
    let scene = match resume {
        Some(dir) => resumed_scene(dir, &args.scene)?,
        None => load_scene(&args.scene)?,
    };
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
    };
    if !args.quiet {
        eprintln!(
            "marble: L = {} σ, {} solvent beads{}, {} + {} steps of {} τ, {} threads → {}",
            scene.box_length,
            scene.n_solvent(),
            if scene.colloid.is_some() {
                " + 1 colloid"
            } else {
                ""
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
    let summary = result.map_err(|e| {
        Failure(
            1,
            format!("{e} (frames written so far are in {})", out.display()),
        )
    })?;
    let j: SummaryView = serde_json::from_value(summary.json.clone())
        .map_err(|e| Failure(1, format!("the run's summary: {e}")))?;
    let count = |n: Option<u64>| n.map(|n| n.to_string()).unwrap_or("null".into());
    let t = &j.temperature;
    println!("run directory: {}", out.display());
    println!(
        "steps: {} production ({} equilibration), {:.3e} particle-steps/s on {} threads, {:.1} s",
        count(j.steps),
        count(j.equilibration),
        summary.particle_steps_per_second,
        threads,
        j.wall_seconds.unwrap_or(0.0)
    );
    println!(
        "solvent temperature: {:.5} ± {:.5} ε (target {})",
        t.solvent.mean.unwrap_or(0.0),
        t.solvent.stderr.unwrap_or(0.0),
        scene.kt
    );
    if scene.colloid.is_some() {
        println!(
            "colloid temperature: translational {:.4} ± {:.4}, rotational {:.4} ± {:.4} ε",
            t.colloid_translational.mean.unwrap_or(0.0),
            t.colloid_translational.stderr.unwrap_or(0.0),
            t.colloid_rotational.mean.unwrap_or(0.0),
            t.colloid_rotational.stderr.unwrap_or(0.0)
        );
    }
    println!(
        "largest |total momentum| component: {:.3e}",
        j.momentum_max_abs.unwrap_or(0.0)
    );
    if summary.interrupted {
        eprintln!(
            "marble: interrupted after {} steps; frames so far are readable in {}",
            summary.steps_done,
            out.display()
        );
        return Ok(ExitCode::from(signals.exit_code()));
    }
    if !args.quiet {
        eprintln!("marble: for a longer run: --set run.steps=200000 (about 10× the time)");
    }
    Ok(ExitCode::SUCCESS)
}
