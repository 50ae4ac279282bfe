//! The only module that touches polars: tables to CSV and Parquet, tables from CSV and Parquet.
//!
//! Every table carries its metadata ([`Meta`]: what it is, the unit of each column, the
//! parameters it was made with): in a Parquet file as key-value metadata (keys
//! [`META_KEYS`], each value JSON), beside a CSV file as the sidecar `FILE.meta.json` holding
//! the same keys (so the CSV itself stays a plain table for any reader). String columns are
//! written as Arrow `large_string` (polars' default view type, `string_view`, is unreadable by
//! pyarrow before 15), integer columns as int64.

use polars::prelude::*;
use std::fs::File;
use std::path::{Path, PathBuf};

/// The metadata keys of every table (Parquet key-value metadata, sidecar JSON keys).
pub const META_KEYS: [&str; 4] = [
    "marble.version",
    "marble.description",
    "marble.units",
    "marble.parameters",
];

/// A column's values.
#[derive(Clone, Debug, PartialEq)]
pub enum Values {
    F64(Vec<f64>),
    I64(Vec<i64>),
    Str(Vec<String>),
}

impl Values {
    fn len(&self) -> usize {
        match self {
            Values::F64(v) => v.len(),
            Values::I64(v) => v.len(),
            Values::Str(v) => v.len(),
        }
    }
}

impl From<Vec<f64>> for Values {
    fn from(v: Vec<f64>) -> Values {
        Values::F64(v)
    }
}
impl From<Vec<i64>> for Values {
    fn from(v: Vec<i64>) -> Values {
        Values::I64(v)
    }
}
impl From<Vec<String>> for Values {
    fn from(v: Vec<String>) -> Values {
        Values::Str(v)
    }
}

/// What a table is: a description, the unit of each column (σ, τ, …; `-` for none) and the
/// parameters it was made with (any JSON).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Meta {
    pub description: String,
    pub units: Vec<(String, String)>,
    pub parameters: serde_json::Value,
}

impl Meta {
    /// A table's metadata from its description, (column, unit) pairs and parameters.
    pub fn new(description: &str, units: &[(&str, &str)], parameters: serde_json::Value) -> Meta {
        Meta {
            description: description.into(),
            units: units
                .iter()
                .map(|(c, u)| (c.to_string(), u.to_string()))
                .collect(),
            parameters,
        }
    }

    /// The key-value pairs (values JSON) of [`META_KEYS`].
    pub fn key_values(&self) -> Vec<(String, String)> {
        let units: serde_json::Map<String, serde_json::Value> = self
            .units
            .iter()
            .map(|(c, u)| (c.clone(), serde_json::Value::String(u.clone())))
            .collect();
        let json = |v: serde_json::Value| v.to_string();
        vec![
            (META_KEYS[0].into(), json(env!("CARGO_PKG_VERSION").into())),
            (META_KEYS[1].into(), json(self.description.clone().into())),
            (META_KEYS[2].into(), json(units.into())),
            (META_KEYS[3].into(), json(self.parameters.clone())),
        ]
    }
}

/// The sidecar of a CSV file: `FILE.meta.json`.
pub fn sidecar(csv: &Path) -> PathBuf {
    let mut s = csv.as_os_str().to_owned();
    s.push(".meta.json");
    PathBuf::from(s)
}

fn frame(columns: &[(&str, Values)], what: &str) -> Result<DataFrame, String> {
    let height = columns.first().map(|c| c.1.len()).unwrap_or(0);
    let cols: Vec<Column> = columns
        .iter()
        .map(|(n, v)| match v {
            Values::F64(x) => Column::new((*n).into(), x.as_slice()),
            Values::I64(x) => Column::new((*n).into(), x.as_slice()),
            Values::Str(x) => Column::new((*n).into(), x.as_slice()),
        })
        .collect();
    DataFrame::new(height, cols).map_err(|e| format!("{what}: {e}"))
}

/// Writes a table as `stem.csv` (with its sidecar `stem.csv.meta.json`) and `stem.parquet`
/// in `dir`.
///
/// # Errors
/// Unequal column lengths or a file that cannot be written.
pub fn write_table(
    dir: &Path,
    stem: &str,
    columns: &[(&str, Values)],
    meta: &Meta,
) -> Result<(), String> {
    let mut df = frame(columns, &format!("table {stem}"))?;
    for (ext, parquet) in [("csv", false), ("parquet", true)] {
        write_frame(&dir.join(format!("{stem}.{ext}")), &mut df, meta, parquet)?;
    }
    Ok(())
}

/// Writes a table to one file, CSV (with its sidecar) or Parquet by `parquet`.
///
/// # Errors
/// A file that cannot be written.
pub fn write_single(
    path: &Path,
    columns: &[(&str, Values)],
    meta: &Meta,
    parquet: bool,
) -> Result<(), String> {
    let mut df = frame(columns, &path.display().to_string())?;
    write_frame(path, &mut df, meta, parquet)
}

fn write_frame(path: &Path, df: &mut DataFrame, meta: &Meta, parquet: bool) -> Result<(), String> {
    let e = |err: &dyn std::fmt::Display| format!("{}: {err}", path.display());
    let mut f = File::create(path).map_err(|x| e(&x))?;
    if parquet {
        let mut kv = vec![("ARROW:schema".to_string(), arrow_schema(df, meta))];
        kv.extend(meta.key_values());
        ParquetWriter::new(f)
            .with_key_value_metadata(Some(KeyValueMetadata::from_static(kv)))
            .finish(df)
            .map(|_| ())
            .map_err(|x| e(&x))
    } else {
        CsvWriter::new(&mut f)
            .include_header(true)
            .finish(df)
            .map_err(|x| e(&x))?;
        let map: serde_json::Map<String, serde_json::Value> = meta
            .key_values()
            .into_iter()
            .map(|(k, v)| {
                (
                    k,
                    serde_json::from_str(&v).unwrap_or(serde_json::Value::Null),
                )
            })
            .collect();
        let side = sidecar(path);
        let text =
            serde_json::to_string_pretty(&serde_json::Value::Object(map)).map_err(|x| e(&x))?;
        std::fs::write(&side, text + "\n").map_err(|x| format!("{}: {x}", side.display()))
    }
}

/// The `ARROW:schema` value of a Parquet file (base64 of the length-prefixed IPC schema, as
/// Arrow writes it) with the oldest Arrow types of the frame (large_string, not polars' own
/// string_view, which pyarrow before 15 cannot read) and the table's metadata as the schema's
/// metadata (where pyarrow's `schema.metadata` finds it). Given to polars' writer, it replaces
/// polars' own.
fn arrow_schema(df: &DataFrame, meta: &Meta) -> String {
    use base64::Engine as _;
    use polars_arrow::io::ipc::write::{default_ipc_fields, schema_to_bytes};
    let arrow = df.schema().to_arrow(CompatLevel::oldest());
    let md: polars_arrow::datatypes::Metadata = meta
        .key_values()
        .into_iter()
        .map(|(k, v)| (k.into(), v.into()))
        .collect();
    let ipc = schema_to_bytes(&arrow, &default_ipc_fields(arrow.iter_values()), Some(&md));
    let mut b = Vec::with_capacity(ipc.len() + 8);
    b.extend_from_slice(&[255, 255, 255, 255]);
    b.extend_from_slice(&(ipc.len() as u32).to_le_bytes());
    b.extend_from_slice(&ipc);
    base64::engine::general_purpose::STANDARD.encode(b)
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
            .map_parse_options(|o| o.with_comment_prefix(Some("#")))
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

#[cfg(test)]
mod tests {
    use super::*;

    /// A table written with string, integer and float columns reads back (numbers as f64),
    /// its CSV has the sidecar with every metadata key, and the Parquet file's metadata holds
    /// the keys and an Arrow schema with large_string, not string_view.
    #[test]
    fn tables_carry_metadata_and_old_string_types() {
        let dir = std::env::temp_dir().join(format!("marble-table-unit-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let meta = Meta::new(
            "test table",
            &[("name", "-"), ("group", "-"), ("t", "τ")],
            serde_json::json!({"dt": 0.01}),
        );
        let cols = [
            ("name", Values::Str(vec!["a".into(), "b".into()])),
            ("group", Values::I64(vec![0, 1])),
            ("t", Values::F64(vec![0.1, 0.3])),
        ];
        write_table(&dir, "x", &cols, &meta).unwrap();
        let csv = std::fs::read_to_string(dir.join("x.csv")).unwrap();
        assert_eq!(csv, "name,group,t\na,0,0.1\nb,1,0.3\n");
        let side: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("x.csv.meta.json")).unwrap())
                .unwrap();
        for k in META_KEYS {
            assert!(!side[k].is_null(), "{k}");
        }
        assert_eq!(side["marble.units"]["t"], "τ");
        assert_eq!(side["marble.parameters"]["dt"], 0.01);
        let f = File::open(dir.join("x.parquet")).unwrap();
        let mut r = ParquetReader::new(f);
        let md = r.get_metadata().unwrap().clone();
        let kv = md.key_value_metadata().clone().unwrap();
        for k in META_KEYS {
            assert!(kv.iter().any(|e| e.key == k), "{k}");
        }
        // The Arrow schema stored is ours (oldest types, large_string), not polars' own.
        let stored = kv.iter().find(|e| e.key == "ARROW:schema").unwrap();
        let df = frame(&cols, "x").unwrap();
        assert_eq!(
            stored.value.as_deref(),
            Some(arrow_schema(&df, &meta).as_str())
        );
        // (pyarrow reads it as large_string with the metadata keys: tests of the binary.)
        for p in [dir.join("x.csv"), dir.join("x.parquet")] {
            let c = read_columns(&p).unwrap();
            assert_eq!(c.len(), 2, "{}", p.display());
            assert_eq!(c[0], ("group".into(), vec![0.0, 1.0]));
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}
