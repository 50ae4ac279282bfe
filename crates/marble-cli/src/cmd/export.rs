//! `marble export`: snapshots as GSD or extended XYZ, the colloid table as CSV or Parquet.

use super::common::{bad_input, claim_export_file, existing, Failure};
use marble_core::export::{export_snapshots, SnapshotFormat};
use marble_core::frames::FRAMES_FILE;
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
            let path = args
                .out
                .unwrap_or_else(|| run_dir.join(format!("trajectory.{format}")));
            claim_export_file(&path, format, args.force)?;
            let fmt = if format == "gsd" {
                SnapshotFormat::Gsd
            } else {
                SnapshotFormat::Xyz
            };
            let r = export_snapshots(run_dir, &path, fmt).map_err(bad_input)?;
            let interval = r
                .snapshot_interval
                .map(|d| format!(", {d} τ apart from t = {} τ", r.first_time.unwrap_or(0.0)))
                .unwrap_or_default();
            println!("wrote {} frames to {}{interval}", r.frames, path.display());
            if r.far_moves > 0 {
                eprintln!("marble: warning: {}: {} bead moves between snapshots exceed 0.4 L along an axis; their periodic images may be off by one box (take snapshots more often: smaller output.snapshot_every)", path.display(), r.far_moves);
            }
            if r.without_colloid_motion > 0 {
                eprintln!("marble: warning: {}: {} snapshots fall between frames; the colloid's velocity is written as 0 and its orientation as the identity there (make output.snapshot_every a multiple of output.every)", path.display(), r.without_colloid_motion);
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}
