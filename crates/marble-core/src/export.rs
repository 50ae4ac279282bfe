//! Exports of snapshots to the ecosystem: GSD (HOOMD-blue's format, read by OVITO, freud,
//! MDAnalysis) and extended XYZ. The colloid is its own particle type ("C", diameter 2R);
//! solvent beads are type "S" with diameter 1 σ.
//!
//! GSD is written from its public file-layer specification (version 2.0): a 256-byte header
//! (`QQQQQII64s64s80s`: magic 0x65DF65DF65DF65DF, index location and allocated entries,
//! namelist location and allocated 64-byte entries, schema and file-layer versions,
//! application, schema, reserved), the data chunks, an index of 32-byte entries
//! (`QQqIHBB`: frame, N, location, M, name id, type, flags) sorted by frame and ended by a
//! zero location, and the name list as NUL-terminated strings. Chunks follow the "hoomd"
//! schema 1.4 (configuration/step, configuration/box, particles/N, types, typeid, diameter,
//! mass, position, velocity); HOOMD boxes are centred on the origin, so positions are shifted
//! by −L/2.

use crate::frames::Snapshot;
use std::io::{Seek, SeekFrom, Write};
use std::path::Path;

const GSD_MAGIC: u64 = 0x65DF_65DF_65DF_65DF;

/// What a snapshot export needs besides the snapshots.
pub struct ExportInfo {
    pub box_length: f64,
    pub colloid_radius: Option<f64>,
    pub colloid_mass: f64,
}

enum Data {
    U8(Vec<u8>),
    I8(Vec<i8>),
    U32(Vec<u32>),
    U64(Vec<u64>),
    F32(Vec<f32>),
}

impl Data {
    fn type_id(&self) -> u8 {
        match self {
            Data::U8(_) => 1,
            Data::U32(_) => 3,
            Data::U64(_) => 4,
            Data::I8(_) => 5,
            Data::F32(_) => 9,
        }
    }
    fn bytes(&self) -> Vec<u8> {
        match self {
            Data::U8(v) => v.clone(),
            Data::I8(v) => v.iter().map(|x| *x as u8).collect(),
            Data::U32(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            Data::U64(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            Data::F32(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
        }
    }
}

/// Positions, velocities, type ids, diameters and masses of the exported particles.
type Particles = (Vec<[f32; 3]>, Vec<[f32; 3]>, Vec<u32>, Vec<f32>, Vec<f32>);

/// The particles of one snapshot in export order: beads (by id), then the colloid.
fn particles(s: &Snapshot, info: &ExportInfo) -> Particles {
    let l = info.box_length;
    let wrap = |x: f64| x - l * (x / l).floor();
    let mut pos: Vec<[f32; 3]> = s.beads.iter().map(|b| [b[0], b[1], b[2]]).collect();
    let mut vel: Vec<[f32; 3]> = s.beads.iter().map(|b| [b[3], b[4], b[5]]).collect();
    let mut typeid = vec![0u32; s.beads.len()];
    let mut diameter = vec![1.0f32; s.beads.len()];
    let mut mass = vec![1.0f32; s.beads.len()];
    if let Some(r) = info.colloid_radius {
        pos.push([
            wrap(s.colloid[0]) as f32,
            wrap(s.colloid[1]) as f32,
            wrap(s.colloid[2]) as f32,
        ]);
        vel.push([0.0; 3]);
        typeid.push(1);
        diameter.push(2.0 * r as f32);
        mass.push(info.colloid_mass as f32);
    }
    (pos, vel, typeid, diameter, mass)
}

/// Writes the snapshots as a GSD file (hoomd schema).
///
/// # Errors
/// A file error, naming the file.
pub fn write_gsd(path: &Path, snapshots: &[Snapshot], info: &ExportInfo) -> Result<(), String> {
    let e = |err: std::io::Error| format!("{}: {err}", path.display());
    let mut f = std::io::BufWriter::new(std::fs::File::create(path).map_err(e)?);
    f.write_all(&[0u8; 256]).map_err(e)?;
    let mut names: Vec<&str> = Vec::new();
    let mut index: Vec<(u64, u64, u64, u32, u16, u8)> = Vec::new();
    let mut at = 256u64;
    let l = info.box_length as f32;
    let half = 0.5 * l;
    for (frame, s) in snapshots.iter().enumerate() {
        let (pos, vel, typeid, diameter, mass) = particles(s, info);
        let n = pos.len() as u64;
        let mut types: Vec<i8> = b"S\0C\0".iter().map(|c| *c as i8).collect();
        if info.colloid_radius.is_none() {
            types.truncate(2);
        }
        let n_types = types.len() as u64 / 2;
        let chunks: Vec<(&str, u64, u32, Data)> = vec![
            ("configuration/step", 1, 1, Data::U64(vec![s.step])),
            ("configuration/dimensions", 1, 1, Data::U8(vec![3])),
            (
                "configuration/box",
                6,
                1,
                Data::F32(vec![l, l, l, 0.0, 0.0, 0.0]),
            ),
            ("particles/N", 1, 1, Data::U32(vec![n as u32])),
            ("particles/types", n_types, 2, Data::I8(types)),
            ("particles/typeid", n, 1, Data::U32(typeid)),
            ("particles/diameter", n, 1, Data::F32(diameter)),
            ("particles/mass", n, 1, Data::F32(mass)),
            (
                "particles/position",
                n,
                3,
                Data::F32(
                    pos.iter()
                        .flat_map(|p| [p[0] - half, p[1] - half, p[2] - half])
                        .collect(),
                ),
            ),
            (
                "particles/velocity",
                n,
                3,
                Data::F32(vel.iter().flat_map(|v| *v).collect()),
            ),
        ];
        for (name, rows, cols, data) in chunks {
            let id = match names.iter().position(|x| *x == name) {
                Some(i) => i,
                None => {
                    names.push(name);
                    names.len() - 1
                }
            };
            let bytes = data.bytes();
            f.write_all(&bytes).map_err(e)?;
            index.push((frame as u64, rows, at, cols, id as u16, data.type_id()));
            at += bytes.len() as u64;
        }
    }
    let index_location = at;
    let index_entries = (index.len() as u64 + 1).max(snapshots.len() as u64 + 1);
    for (frame, n, loc, m, id, ty) in &index {
        f.write_all(&frame.to_le_bytes()).map_err(e)?;
        f.write_all(&n.to_le_bytes()).map_err(e)?;
        f.write_all(&(*loc as i64).to_le_bytes()).map_err(e)?;
        f.write_all(&m.to_le_bytes()).map_err(e)?;
        f.write_all(&id.to_le_bytes()).map_err(e)?;
        f.write_all(&[*ty, 0]).map_err(e)?;
    }
    f.write_all(&vec![0u8; 32 * (index_entries as usize - index.len())])
        .map_err(e)?;
    let namelist_location = index_location + 32 * index_entries;
    let mut namelist: Vec<u8> = Vec::new();
    for n in &names {
        namelist.extend_from_slice(n.as_bytes());
        namelist.push(0);
    }
    let namelist_entries = (namelist.len() as u64).div_ceil(64) + 1;
    namelist.resize(64 * namelist_entries as usize, 0);
    f.write_all(&namelist).map_err(e)?;
    let mut h: Vec<u8> = Vec::with_capacity(256);
    for v in [
        GSD_MAGIC,
        index_location,
        index_entries,
        namelist_location,
        namelist_entries,
    ] {
        h.extend_from_slice(&v.to_le_bytes());
    }
    h.extend_from_slice(&((1u32 << 16) | 4).to_le_bytes()); // schema_version 1.4
    h.extend_from_slice(&(2u32 << 16).to_le_bytes()); // gsd_version 2.0
    let mut app = format!("marble {}", env!("CARGO_PKG_VERSION")).into_bytes();
    app.resize(64, 0);
    h.extend_from_slice(&app);
    let mut schema = b"hoomd".to_vec();
    schema.resize(64, 0);
    h.extend_from_slice(&schema);
    h.resize(256, 0);
    f.seek(SeekFrom::Start(0)).map_err(e)?;
    f.write_all(&h).map_err(e)?;
    f.flush().map_err(e)?;
    Ok(())
}

/// Writes the snapshots as extended XYZ (OVITO, ASE): species, position (σ, wrapped into the
/// box [0, L)) and radius per particle; the box in the comment line.
///
/// # Errors
/// A file error, naming the file.
pub fn write_xyz(path: &Path, snapshots: &[Snapshot], info: &ExportInfo) -> Result<(), String> {
    let e = |err: std::io::Error| format!("{}: {err}", path.display());
    let mut f = std::io::BufWriter::new(std::fs::File::create(path).map_err(e)?);
    let l = info.box_length;
    for s in snapshots {
        let (pos, _, typeid, diameter, _) = particles(s, info);
        writeln!(f, "{}", pos.len()).map_err(e)?;
        writeln!(f, "Lattice=\"{l} 0 0 0 {l} 0 0 0 {l}\" Properties=species:S:1:pos:R:3:radius:R:1 Time={} Step={} pbc=\"T T T\"", s.t, s.step).map_err(e)?;
        for k in 0..pos.len() {
            let sp = if typeid[k] == 0 { "S" } else { "C" };
            writeln!(
                f,
                "{sp} {} {} {} {}",
                pos[k][0],
                pos[k][1],
                pos[k][2],
                0.5 * diameter[k]
            )
            .map_err(e)?;
        }
    }
    f.flush().map_err(e)?;
    Ok(())
}
