//! `marble`: the command line of the marble toolkit. Glue over marble-core (simulation) and
//! marble-analysis (analysis); it owns all terminal output. This file parses the arguments
//! and dispatches; each command lives in its module under `cmd/`.

use clap::{Parser, Subcommand};
use cmd::common::Failure;
use std::process::ExitCode;

mod cmd;
mod plan;
mod sweep;

/// `marble --version`: the package version and the git revision of the build.
pub(crate) const VERSION: &str = concat!(
    env!("CARGO_PKG_VERSION"),
    " (",
    env!("MARBLE_GIT_REVISION"),
    ")"
);

#[derive(Parser)]
#[command(
    name = "marble",
    version = VERSION,
    about = "Colloids in a DPD solvent with the marble model of Zhou & Schmid: simulate, analyze, benchmark."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scene and write a run directory (scene.toml, frames.mtrj, summary.json).
    Simulate(cmd::simulate::Args),
    /// Print the built-in scene as TOML, every key with its default, unit and meaning.
    Scene(cmd::scene::Args),
    /// Run a grid of scenes (sweep file and/or --grid KEY=V1,V2,...), resumable, then analyze.
    Sweep(cmd::sweep::Args),
    /// The paper's study: viscosity, D against γ (Fig. 4) and L (Fig. 5), figures and REPORT.md.
    Reproduce(cmd::reproduce::Args),
    /// Physics acceptance (long): drag D at γ = 5 against Hasimoto, the three methods against
    /// each other, D decreasing with γ (0, 5, 20), D(L) against Hasimoto; PASS/FAIL lines and
    /// DIR/VALIDATION.md, exit code 1 if a check fails. Resumable like `sweep`. About 45 min
    /// on 2 cores with the defaults.
    Validate(cmd::validate::Args),
    /// Measure the solvent's shear viscosity η₀ = η(k → 0) (periodic shear at several
    /// wavenumbers and two shear rates each, fitted η₀(1 − c k²); Green–Kubo on the pressure
    /// tensor); writes DIR/viscosity.json.
    Viscosity(cmd::viscosity::Args),
    /// Export a run: snapshots as GSD (HOOMD) or extended XYZ, the colloid table as CSV or Parquet.
    Export(cmd::export::Args),
    /// Diffusion three ways (Green–Kubo, MSD, drag) with errors, Hasimoto, tables and figures.
    Analyze(cmd::analyze::Args),
    /// Throughput of whole steps (no frames written); the last line is particle-steps/s.
    Bench(cmd::bench::Args),
    /// Print a shell completion script, e.g. `marble completions bash > ~/.local/share/bash-completion/completions/marble`.
    Completions(CompletionsArgs),
}

#[derive(clap::Args)]
struct CompletionsArgs {
    /// The shell.
    shell: clap_complete::Shell,
}

fn dispatch(cmd: Command) -> Result<ExitCode, Failure> {
    match cmd {
        Command::Simulate(a) => cmd::simulate::run(a),
        Command::Scene(a) => cmd::scene::run(a),
        Command::Sweep(a) => cmd::sweep::run(a),
        Command::Reproduce(a) => cmd::reproduce::run(a),
        Command::Validate(a) => cmd::validate::run(a),
        Command::Viscosity(a) => cmd::viscosity::run(a),
        Command::Export(a) => cmd::export::run(a),
        Command::Analyze(a) => cmd::analyze::run(a),
        Command::Bench(a) => cmd::bench::run(a),
        Command::Completions(a) => {
            use clap::CommandFactory;
            clap_complete::generate(
                a.shell,
                &mut Cli::command(),
                "marble",
                &mut std::io::stdout(),
            );
            Ok(ExitCode::SUCCESS)
        }
    }
}

fn main() -> ExitCode {
    std::panic::set_hook(Box::new(|info| {
        let msg = info
            .payload()
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| info.payload().downcast_ref::<String>().cloned())
            .unwrap_or_default();
        // `marble … | head`: the reader has gone. Leave as a Unix tool does on SIGPIPE
        // (which Rust ignores, so a print fails instead): quietly, with the shell's 128 + 13.
        if msg.starts_with("failed printing to stdout") && msg.contains("Broken pipe") {
            std::process::exit(141);
        }
        let loc = info
            .location()
            .map(|l| format!(" at {}:{}", l.file(), l.line()))
            .unwrap_or_default();
        eprintln!(
            "marble: internal error: {}{loc} (this is a bug; please report it)",
            msg.lines().next().unwrap_or("")
        );
    }));
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            use clap::error::ErrorKind;
            if matches!(
                e.kind(),
                ErrorKind::DisplayHelp
                    | ErrorKind::DisplayVersion
                    | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand
            ) {
                let _ = e.print();
                return ExitCode::from(
                    if e.kind() == ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand {
                        2
                    } else {
                        0
                    },
                );
            }
            let text = e.to_string();
            let first = text
                .lines()
                .next()
                .unwrap_or("invalid arguments")
                .trim_start_matches("error: ");
            // clap puts what is allowed on a line of its own: keep it on the one line.
            let allowed = text
                .lines()
                .map(str::trim)
                .find(|l| l.starts_with("[possible values:"))
                .map(|l| format!(" {l}"))
                .unwrap_or_default();
            eprintln!("marble: {first}{allowed} (see marble --help)");
            return ExitCode::from(2);
        }
    };
    match dispatch(cli.command) {
        Ok(code) => code,
        Err(Failure(code, msg)) => {
            eprintln!("marble: {msg}");
            ExitCode::from(code)
        }
    }
}
