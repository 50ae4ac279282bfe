//! The only module that touches polars: tables to CSV and Parquet, tables from CSV and Parquet.

use polars::prelude::*;
use std::fs::File;
use std::path::Path;

/// Writes named f64 columns as `stem.csv` and `stem.parquet` in `dir`.
///
/// # Errors
/// Unequal column lengths or a file that cannot be written.
pub fn write_table(dir: &Path, stem: &str, columns: &[(&str, Vec<f64>)]) -> Result<(), String> {
    let height = columns.first().map(|c| c.1.len()).unwrap_or(0);
    let cols: Vec<Column> = columns
        .iter()
        .map(|(n, v)| Column::new((*n).into(), v.as_slice()))
        .collect();
    write_both(
        dir,
        stem,
        DataFrame::new(height, cols).map_err(|e| format!("table {stem}: {e}"))?,
    )
}

/// Writes a table of string and f64 columns (the per-group summary) as CSV and Parquet.
///
/// # Errors
/// A file that cannot be written.
pub fn write_mixed_table(
    dir: &Path,
    stem: &str,
    text: &[(&str, Vec<String>)],
    numbers: &[(&str, Vec<f64>)],
) -> Result<(), String> {
    let height = numbers
        .first()
        .map(|c| c.1.len())
        .or(text.first().map(|c| c.1.len()))
        .unwrap_or(0);
    let mut cols: Vec<Column> = text
        .iter()
        .map(|(n, v)| Column::new((*n).into(), v.as_slice()))
        .collect();
    cols.extend(
        numbers
            .iter()
            .map(|(n, v)| Column::new((*n).into(), v.as_slice())),
    );
    write_both(
        dir,
        stem,
        DataFrame::new(height, cols).map_err(|e| format!("table {stem}: {e}"))?,
    )
}

/// Reads every numeric column of a CSV or Parquet file as f64 (name, values).
///
/// # Errors
/// Unreadable file, a column with nulls or text.
pub fn read_columns(path: &Path) -> Result<Vec<(String, Vec<f64>)>, String> {
    let name = path.display();
    let parquet = path
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("parquet"));
    let df = if parquet {
        let f = File::open(path).map_err(|e| format!("{name}: cannot open: {e}"))?;
        ParquetReader::new(f)
            .finish()
            .map_err(|e| format!("{name}: not a readable Parquet file: {e}"))?
    } else {
        CsvReadOptions::default()
            .with_has_header(true)
            .try_into_reader_with_file_path(Some(path.to_path_buf()))
            .map_err(|e| format!("{name}: cannot open: {e}"))?
            .finish()
            .map_err(|e| format!("{name}: not a readable CSV table: {e}"))?
    };
    let mut out = Vec::new();
    for c in df.columns() {
        let n = c.name().to_string();
        let cast = match c.cast(&DataType::Float64) {
            Ok(x) => x,
            Err(_) => continue,
        };
        let ca = cast
            .f64()
            .map_err(|e| format!("{name}: column `{n}`: {e}"))?;
        if ca.null_count() > 0 {
            if c.dtype().is_primitive_numeric() || matches!(c.dtype(), DataType::Null) {
                return Err(format!(
                    "{name}: column `{n}` has {} empty or non-numeric cells",
                    ca.null_count()
                ));
            }
            continue;
        }
        out.push((n, ca.into_no_null_iter().collect()));
    }
    Ok(out)
}

/// Writes a frame as `stem.csv` and `stem.parquet` in `dir`.
fn write_both(dir: &Path, stem: &str, mut df: DataFrame) -> Result<(), String> {
    for (ext, parquet) in [("csv", false), ("parquet", true)] {
        let path = dir.join(format!("{stem}.{ext}"));
        write_frame(&path, &mut df, parquet)?;
    }
    Ok(())
}

fn write_frame(path: &Path, df: &mut DataFrame, parquet: bool) -> Result<(), String> {
    let mut f = File::create(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let r = if parquet {
        ParquetWriter::new(f).finish(df).map(|_| ())
    } else {
        CsvWriter::new(&mut f).include_header(true).finish(df)
    };
    r.map_err(|e| format!("{}: {e}", path.display()))
}

/// Writes named f64 columns to one file, CSV or Parquet by `parquet`.
///
/// # Errors
/// A file that cannot be written.
pub fn write_single(
    path: &Path,
    columns: &[(&str, Vec<f64>)],
    parquet: bool,
) -> Result<(), String> {
    let height = columns.first().map(|c| c.1.len()).unwrap_or(0);
    let cols: Vec<Column> = columns
        .iter()
        .map(|(n, v)| Column::new((*n).into(), v.as_slice()))
        .collect();
    let mut df = DataFrame::new(height, cols).map_err(|e| format!("{}: {e}", path.display()))?;
    write_frame(path, &mut df, parquet)
}
