//! `marble export`: snapshots as GSD or extended XYZ, the colloid table as CSV or Parquet.

use super::common::{bad_input, claim_export_file, existing, Failure};
use marble_core::frames::{TrajectoryReader, FRAMES_FILE, SNAPSHOTS_FILE};
use marble_core::scene::Scene;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(clap::Args)]
pub struct Args {
    /// Run directory.
    pub run_dir: PathBuf,
    /// xyz, gsd (need output.snapshot_every > 0), csv or parquet (the colloid table).
    #[arg(long, value_parser = ["xyz", "gsd", "csv", "parquet"])]
    pub format: String,
    /// Output file (default: RUN_DIR/trajectory.<format> or RUN_DIR/colloid.<format>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Replace an --out file that is not an earlier export of this format (a run's own files
    /// are never replaced).
    #[arg(long)]
    pub force: bool,
}

pub fn run(args: Args) -> Result<ExitCode, Failure> {
    let (run_dir, format) = (&args.run_dir, args.format.as_str());
    existing(run_dir)?;
    if !run_dir.join(FRAMES_FILE).exists() {
        return Err(bad_input(format!(
            "{}: not a run directory (no {FRAMES_FILE})",
            run_dir.display(),
        )));
    }
    match format {
        "csv" | "parquet" => {
            let path = args
                .out
                .unwrap_or_else(|| run_dir.join(format!("colloid.{format}")));
            claim_export_file(&path, format, args.force)?;
            let n =
                marble_analysis::input::export_colloid_table(run_dir, &path, format == "parquet")
                    .map_err(bad_input)?;
            println!("wrote {n} rows to {}", path.display());
        }
        _ => {
            let snap = run_dir.join(SNAPSHOTS_FILE);
            if !snap.exists() {
                return Err(bad_input(format!(
                    "{}: no snapshots in this run; {format} needs output.snapshot_every > 0 (rerun with --set output.snapshot_every=1000)",
                    run_dir.display()
                )));
            }
            let path = args
                .out
                .clone()
                .unwrap_or_else(|| run_dir.join(format!("trajectory.{format}")));
            claim_export_file(&path, format, args.force)?;
            let mut r = TrajectoryReader::open(&snap).map_err(|e| bad_input(e.0))?;
            let scene = Scene::from_toml_str(&r.header.scene)
                .map_err(|e| bad_input(format!("{}: {e}", snap.display())))?;
            let info = marble_core::export::ExportInfo {
                box_length: scene.box_length,
                colloid_radius: scene.colloid.as_ref().map(|c| c.radius),
                colloid_mass: scene.colloid.as_ref().map(|c| c.mass).unwrap_or(0.0),
            };
            let mut snaps = Vec::new();
            for k in 0..r.n_records {
                snaps.push(r.snapshot(k).map_err(|e| bad_input(e.0))?);
            }
            if format == "gsd" {
                marble_core::export::write_gsd(&path, &snaps, &info).map_err(|e| Failure(1, e))?;
            } else {
                marble_core::export::write_xyz(&path, &snaps, &info).map_err(|e| Failure(1, e))?;
            }
            println!("wrote {} frames to {}", snaps.len(), path.display());
        }
    }
    Ok(ExitCode::SUCCESS)
}
