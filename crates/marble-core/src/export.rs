//! Exports of a run's snapshots to the ecosystem: GSD (HOOMD-blue's "hoomd" schema 1.4, read
//! by OVITO, freud, MDAnalysis and the `gsd` package) and extended XYZ (OVITO, ASE).
//!
//! Particles in export order: the solvent beads by id, then the colloids in colloid order.
//! Type names are `solvent` and `colloid` (not element symbols, so no reader assigns a
//! chemical mass), with their masses (bead m = 1, colloid k M_k) and diameters (bead 1 σ,
//! colloid k 2R_k) written out.
//!
//! Positions are wrapped into the box and carry the periodic image, so that
//! unwrapped = position + image · L:
//! * the colloid's image comes from the unwrapped centre the snapshots (and frames) hold;
//! * a bead's image is counted from snapshot to snapshot: the engine wraps beads without
//!   counting, so a bead's image changes by the nearest whole number of boxes between
//!   consecutive snapshots (its true image while no bead moves L/2 or more along an axis
//!   between two snapshots; moves beyond 0.4 L are counted in [`ExportReport::far_moves`]).
//!
//! GSD boxes are centred on the origin: a GSD position is marble's minus L/2 on each axis.
//! Velocities are the beads' (snapshots) and the colloids' (the frame at the snapshot's step);
//! a colloid's orientation quaternion (w, x, y, z), body → lab, is `particles/orientation`
//! and its principal moments of inertia `particles/moment_inertia`. With several colloids
//! their centres also come from the frame at the snapshot's step (a snapshot records the first
//! colloid's only), and a snapshot without a frame at its step is left out. Each frame has
//! `configuration/step` and the time in `log/marble/time` (τ) with the time step
//! `log/marble/dt` (τ).

use crate::frames::{Snapshot, TrajectoryReader, FRAMES_FILE, SNAPSHOTS_FILE};
use crate::gsd;
use crate::scene::Scene;
use std::collections::HashMap;
use std::io::Write;
use std::path::Path;

/// Type names of the exported particles (GSD `particles/types`, XYZ `species`).
pub const TYPE_NAMES: [&str; 2] = ["solvent", "colloid"];

/// What a snapshot export needs besides the snapshots.
#[derive(Clone, Debug)]
pub struct ExportInfo {
    /// Sides L_x, L_y, L_z of the periodic box (σ).
    pub box_lengths: [f64; 3],
    /// Time step of the run (τ).
    pub dt: f64,
    /// Every colloid's constants, in colloid order (empty: pure solvent).
    pub colloids: Vec<ColloidInfo>,
}

/// The colloid's constants.
#[derive(Clone, Copy, Debug)]
pub struct ColloidInfo {
    pub radius: f64,
    pub mass: f64,
    pub inertia: f64,
}

impl ExportInfo {
    /// From a (resolved) scene.
    pub fn from_scene(s: &Scene) -> ExportInfo {
        ExportInfo {
            box_lengths: s.box_lengths,
            dt: s.dt,
            colloids: s
                .colloid_specs()
                .iter()
                .map(|c| ColloidInfo {
                    radius: c.radius,
                    mass: c.mass,
                    inertia: c.inertia,
                })
                .collect(),
        }
    }
}

/// A colloid's state at a snapshot's step (from the frames file).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ColloidMotion {
    /// Unwrapped centre (σ).
    pub position: [f64; 3],
    pub velocity: [f64; 3],
    /// Orientation quaternion (w, x, y, z), body → lab.
    pub orientation: [f64; 4],
}

/// What an export wrote.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ExportReport {
    pub frames: u64,
    /// Bead moves between consecutive snapshots longer than 0.4 L along an axis: with any, a
    /// bead's image may be off by one (the nearest image was taken); fewer steps between
    /// snapshots make them vanish.
    pub far_moves: u64,
    /// Snapshots whose step has no frame (output.snapshot_every not a multiple of
    /// output.every, or a run stopped between the two): with one colloid its velocity is
    /// written as 0 and its orientation as the identity there; with several the snapshot is
    /// left out (their centres are in the frames only).
    pub without_colloid_motion: u64,
    /// Time between snapshots (τ), for readers that need it (MDAnalysis `dt=`).
    pub snapshot_interval: Option<f64>,
    /// Time of the first snapshot (τ).
    pub first_time: Option<f64>,
}

/// A position wrapped into [0, L) as f32 and its image: `p + image · L` is `u` to f32 rounding.
/// `centred` shifts the wrapped position by −L/2 (GSD's box on the origin).
pub fn wrap_with_image(u: f64, l: f64, centred: bool) -> (f32, i32) {
    let mut image = (u / l).floor();
    let mut p = u - image * l;
    if p >= l {
        p -= l;
        image += 1.0;
    }
    let (lo, l32) = if centred {
        (-0.5 * l as f32, l as f32)
    } else {
        (0.0f32, l as f32)
    };
    let mut p32 = (p + lo as f64) as f32;
    if p32 >= lo + l32 {
        p32 -= l32;
        image += 1.0;
    }
    (p32.max(lo), image as i32)
}

/// Counts the beads' periodic images from snapshot to snapshot.
#[derive(Clone, Debug, Default)]
pub struct BeadImages {
    prev: Vec<[f32; 3]>,
    image: Vec<[i64; 3]>,
    /// Moves longer than 0.4 L along an axis between two snapshots, so far.
    pub far_moves: u64,
}

impl BeadImages {
    /// Takes the next snapshot's wrapped bead positions; returns the unwrapped positions
    /// (wrapped position + counted image · L_a).
    pub fn update(&mut self, beads: &[[f32; 6]], box_lengths: [f64; 3]) -> Vec<[f64; 3]> {
        if self.prev.len() != beads.len() {
            self.prev = beads.iter().map(|b| [b[0], b[1], b[2]]).collect();
            self.image = vec![[0; 3]; beads.len()];
        }
        let mut out = Vec::with_capacity(beads.len());
        for (k, b) in beads.iter().enumerate() {
            let mut u = [0.0; 3];
            for a in 0..3 {
                let l = box_lengths[a];
                let d = b[a] as f64 - self.prev[k][a] as f64;
                let shift = (d / l).round();
                if (d - shift * l).abs() > 0.4 * l {
                    self.far_moves += 1;
                }
                self.image[k][a] -= shift as i64;
                self.prev[k][a] = b[a];
                u[a] = b[a] as f64 + self.image[k][a] as f64 * l;
            }
            out.push(u);
        }
        out
    }
}

/// One exported frame's particles: beads by id, then the colloid.
struct Particles {
    pos: Vec<f32>,
    image: Vec<i32>,
    vel: Vec<f32>,
    typeid: Vec<u32>,
    mass: Vec<f32>,
    diameter: Vec<f32>,
    orientation: Vec<f32>,
}

fn particles(
    s: &Snapshot,
    unwrapped: &[[f64; 3]],
    motion: Option<&Vec<ColloidMotion>>,
    info: &ExportInfo,
    centred: bool,
) -> Particles {
    let l = info.box_lengths;
    let n = s.beads.len() + info.colloids.len();
    let mut p = Particles {
        pos: Vec::with_capacity(3 * n),
        image: Vec::with_capacity(3 * n),
        vel: Vec::with_capacity(3 * n),
        typeid: vec![0; s.beads.len()],
        mass: vec![1.0; s.beads.len()],
        diameter: vec![1.0; s.beads.len()],
        orientation: Vec::new(),
    };
    for (b, u) in s.beads.iter().zip(unwrapped) {
        for a in 0..3 {
            let (x, i) = wrap_with_image(u[a], l[a], centred);
            p.pos.push(x);
            p.image.push(i);
            p.vel.push(b[3 + a]);
        }
    }
    if !info.colloids.is_empty() {
        p.orientation = [1.0f32, 0.0, 0.0, 0.0].repeat(s.beads.len());
    }
    for (k, c) in info.colloids.iter().enumerate() {
        let m = motion
            .and_then(|m| m.get(k))
            .copied()
            .unwrap_or(ColloidMotion {
                position: s.colloid,
                velocity: [0.0; 3],
                orientation: [1.0, 0.0, 0.0, 0.0],
            });
        // Colloid 0's centre is the snapshot's own; the others' come from the frame.
        let centre = if k == 0 { s.colloid } else { m.position };
        for a in 0..3 {
            let (x, i) = wrap_with_image(centre[a], l[a], centred);
            p.pos.push(x);
            p.image.push(i);
            p.vel.push(m.velocity[a] as f32);
        }
        p.typeid.push(1);
        p.mass.push(c.mass as f32);
        p.diameter.push(2.0 * c.radius as f32);
        p.orientation.extend(m.orientation.map(|q| q as f32));
    }
    p
}

/// Output formats of [`export_snapshots`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SnapshotFormat {
    Gsd,
    Xyz,
}

enum Sink {
    Gsd(gsd::Writer),
    Xyz(std::io::BufWriter<std::fs::File>),
}

/// Writes a run's snapshots (RUN_DIR/snapshots.mtrj) as GSD or extended XYZ, the colloid's
/// velocity and orientation taken from the frame of each snapshot's step.
///
/// # Errors
/// No snapshots, an unreadable run, or a file that cannot be written: one line naming it.
pub fn export_snapshots(
    run_dir: &Path,
    out: &Path,
    format: SnapshotFormat,
) -> Result<ExportReport, String> {
    let snap = run_dir.join(SNAPSHOTS_FILE);
    if !snap.exists() {
        return Err(format!(
            "{}: no snapshots in this run; {} needs output.snapshot_every > 0 (rerun with --set output.snapshot_every=1000)",
            run_dir.display(),
            match format {
                SnapshotFormat::Gsd => "gsd",
                SnapshotFormat::Xyz => "xyz",
            }
        ));
    }
    let mut r = TrajectoryReader::open(&snap).map_err(|e| e.0)?;
    let scene =
        Scene::from_toml_str(&r.header.scene).map_err(|e| format!("{}: {e}", snap.display()))?;
    let info = ExportInfo::from_scene(&scene);
    let motion = if info.colloids.is_empty() {
        HashMap::new()
    } else {
        colloid_motion(&run_dir.join(FRAMES_FILE), info.colloids.len())?
    };
    let mut sink = match format {
        SnapshotFormat::Gsd => Sink::Gsd(gsd::Writer::create(out, "hoomd", (1, 4))?),
        SnapshotFormat::Xyz => Sink::Xyz(std::io::BufWriter::new(
            std::fs::File::create(out).map_err(|e| format!("{}: {e}", out.display()))?,
        )),
    };
    let mut images = BeadImages::default();
    let mut report = ExportReport::default();
    let mut times = Vec::new();
    for k in 0..r.n_records {
        let s = r.snapshot(k).map_err(|e| e.0)?;
        let unwrapped = images.update(&s.beads, info.box_lengths);
        let m = motion.get(&s.step);
        if !info.colloids.is_empty() && m.is_none() {
            report.without_colloid_motion += 1;
            if info.colloids.len() > 1 {
                continue;
            }
        }
        match &mut sink {
            Sink::Gsd(w) => gsd_frame(w, &s, &unwrapped, m, &info)?,
            Sink::Xyz(f) => xyz_frame(f, &s, &unwrapped, m, &info)
                .map_err(|e| format!("{}: {e}", out.display()))?,
        }
        times.push(round_decimals(s.t, decimals(info.dt)));
        report.frames += 1;
    }
    match sink {
        Sink::Gsd(w) => w.finish(&format!("marble {}", env!("CARGO_PKG_VERSION")))?,
        Sink::Xyz(mut f) => f.flush().map_err(|e| format!("{}: {e}", out.display()))?,
    }
    report.far_moves = images.far_moves;
    report.first_time = times.first().copied();
    if times.len() > 1 {
        report.snapshot_interval = Some(round_decimals(times[1] - times[0], decimals(info.dt)));
    }
    Ok(report)
}

/// Each colloid's centre, velocity and orientation by step, from a frames file of
/// `n_colloids` colloids (fields `x`, … of colloid 0 and `x.k`, … of colloid k).
fn colloid_motion(
    path: &Path,
    n_colloids: usize,
) -> Result<HashMap<u64, Vec<ColloidMotion>>, String> {
    let r = TrajectoryReader::open(path).map_err(|e| e.0)?;
    let idx = |k: usize, name: &str| {
        let f = if k == 0 {
            name.to_string()
        } else {
            format!("{name}.{k}")
        };
        r.field(&f)
            .ok_or_else(|| format!("{}: frames lack field `{f}`", path.display()))
    };
    let mut fields = Vec::with_capacity(n_colloids);
    for k in 0..n_colloids {
        let x = [idx(k, "x")?, idx(k, "y")?, idx(k, "z")?];
        let v = [idx(k, "vx")?, idx(k, "vy")?, idx(k, "vz")?];
        let q = [idx(k, "qw")?, idx(k, "qx")?, idx(k, "qy")?, idx(k, "qz")?];
        fields.push((x, v, q));
    }
    let mut out = HashMap::new();
    for f in r.frames().map_err(|e| e.0)? {
        let per: Vec<ColloidMotion> = fields
            .iter()
            .map(|(x, v, q)| ColloidMotion {
                position: x.map(|i| f.values[i]),
                velocity: v.map(|i| f.values[i]),
                orientation: q.map(|i| f.values[i]),
            })
            .collect();
        out.insert(f.step, per);
    }
    Ok(out)
}

/// The decimal digits of a time step as printed (0.01 → 2, 0.005 → 3), at most 12.
pub fn decimals(dt: f64) -> usize {
    let s = format!("{}", dt);
    match s.split_once('.') {
        _ if s.contains('e') => 12,
        Some((_, frac)) => frac.len().min(12),
        None => 0,
    }
}

/// `x` rounded to `digits` decimals (step · dt without the binary tail: 3 · 0.1 → 0.3).
pub fn round_decimals(x: f64, digits: usize) -> f64 {
    format!("{x:.digits$}").parse().unwrap_or(x)
}

fn gsd_frame(
    w: &mut gsd::Writer,
    s: &Snapshot,
    unwrapped: &[[f64; 3]],
    motion: Option<&Vec<ColloidMotion>>,
    info: &ExportInfo,
) -> Result<(), String> {
    use gsd::Data;
    let p = particles(s, unwrapped, motion, info, true);
    let n = p.typeid.len() as u64;
    let l = info.box_lengths.map(|l| l as f32);
    let n_types = if info.colloids.is_empty() { 1 } else { 2 };
    let width = TYPE_NAMES.iter().map(|t| t.len() + 1).max().unwrap_or(1);
    let mut types: Vec<i8> = Vec::new();
    for t in &TYPE_NAMES[..n_types] {
        let mut b: Vec<i8> = t.bytes().map(|c| c as i8).collect();
        b.resize(width, 0);
        types.extend(b);
    }
    let t = round_decimals(s.t, decimals(info.dt));
    w.chunk("configuration/step", 1, 1, &Data::U64(vec![s.step]))?;
    w.chunk("configuration/dimensions", 1, 1, &Data::U8(vec![3]))?;
    w.chunk(
        "configuration/box",
        6,
        1,
        &Data::F32(vec![l[0], l[1], l[2], 0.0, 0.0, 0.0]),
    )?;
    w.chunk("particles/N", 1, 1, &Data::U32(vec![n as u32]))?;
    w.chunk(
        "particles/types",
        n_types as u64,
        width as u32,
        &Data::I8(types),
    )?;
    w.chunk("particles/typeid", n, 1, &Data::U32(p.typeid))?;
    w.chunk("particles/mass", n, 1, &Data::F32(p.mass))?;
    w.chunk("particles/diameter", n, 1, &Data::F32(p.diameter))?;
    w.chunk("particles/position", n, 3, &Data::F32(p.pos))?;
    w.chunk("particles/image", n, 3, &Data::I32(p.image))?;
    w.chunk("particles/velocity", n, 3, &Data::F32(p.vel))?;
    if !info.colloids.is_empty() {
        w.chunk("particles/orientation", n, 4, &Data::F32(p.orientation))?;
        let mut inertia = vec![0.0f32; 3 * s.beads.len()];
        for c in &info.colloids {
            inertia.extend([c.inertia as f32; 3]);
        }
        w.chunk("particles/moment_inertia", n, 3, &Data::F32(inertia))?;
    }
    w.chunk("log/marble/time", 1, 1, &Data::F64(vec![t]))?;
    w.chunk("log/marble/dt", 1, 1, &Data::F64(vec![info.dt]))?;
    w.end_frame();
    Ok(())
}

/// The extended-XYZ comment line's property list: OVITO's names (species, pos, velo, radius,
/// map_shift = periodic image) and ASE's (Z, masses, momenta; ASE needs Z because the species
/// are not element symbols: Z = 0 is its dummy atom X).
pub const XYZ_PROPERTIES: &str =
    "species:S:1:pos:R:3:velo:R:3:radius:R:1:map_shift:I:3:Z:I:1:masses:R:1:momenta:R:3";

fn xyz_frame(
    f: &mut impl Write,
    s: &Snapshot,
    unwrapped: &[[f64; 3]],
    motion: Option<&Vec<ColloidMotion>>,
    info: &ExportInfo,
) -> std::io::Result<()> {
    let p = particles(s, unwrapped, motion, info, false);
    let [lx, ly, lz] = info.box_lengths;
    let t = round_decimals(s.t, decimals(info.dt));
    writeln!(f, "{}", p.typeid.len())?;
    writeln!(
        f,
        "Lattice=\"{lx} 0 0 0 {ly} 0 0 0 {lz}\" Properties={XYZ_PROPERTIES} Time={t} Step={} dt={} pbc=\"T T T\"",
        s.step, info.dt
    )?;
    for k in 0..p.typeid.len() {
        let m = p.mass[k];
        let (x, v, i) = (&p.pos[3 * k..], &p.vel[3 * k..], &p.image[3 * k..]);
        writeln!(
            f,
            "{} {} {} {} {} {} {} {} {} {} {} 0 {} {} {} {}",
            TYPE_NAMES[p.typeid[k] as usize],
            x[0],
            x[1],
            x[2],
            v[0],
            v[1],
            v[2],
            0.5 * p.diameter[k],
            i[0],
            i[1],
            i[2],
            m,
            m * v[0],
            m * v[1],
            m * v[2],
        )?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Wrapping keeps p + image·L = u to f32 rounding, with p in [0, L) (or [−L/2, L/2)),
    /// also where u lies a rounding away from a box edge.
    #[test]
    fn wrapped_position_and_image_give_the_unwrapped_position() {
        let l = 11.0;
        for u in [
            0.0,
            5.5,
            10.999_999_999,
            11.0,
            -1e-12,
            -11.0,
            34.2,
            -25.75,
            1e6 + 0.3,
        ] {
            for centred in [false, true] {
                let (p, i) = wrap_with_image(u, l, centred);
                let lo: f32 = if centred { -5.5 } else { 0.0 };
                assert!(p >= lo && p < lo + 11.0, "{u}: {p}");
                let back = (p - lo) as f64 + i as f64 * l;
                assert!((back - u).abs() <= 1e-6 * u.abs().max(l), "{u}: {back}");
            }
        }
    }

    /// A bead crossing a box face between snapshots changes its image by one; one that stays
    /// keeps it; a move past 0.4 L is counted.
    #[test]
    fn bead_images_follow_crossings() {
        let mut im = BeadImages::default();
        let b = |x: f32| [x, 5.0, 5.0, 0.0, 0.0, 0.0];
        assert_eq!(im.update(&[b(9.8), b(3.0)], [10.0; 3])[0][0], 9.8f32 as f64);
        let u = im.update(&[b(0.3), b(3.5)], [10.0; 3]);
        assert!((u[0][0] - 10.3).abs() < 1e-6 && (u[1][0] - 3.5).abs() < 1e-6);
        let u = im.update(&[b(9.9), b(8.0)], [10.0; 3]);
        assert!((u[0][0] - 9.9).abs() < 1e-6 && (u[1][0] - 8.0).abs() < 1e-6);
        assert_eq!(im.far_moves, 1);
    }

    #[test]
    fn times_without_binary_tails() {
        assert_eq!(decimals(0.01), 2);
        assert_eq!(decimals(0.005), 3);
        assert_eq!(decimals(1.0), 0);
        assert_eq!(round_decimals(3.0 * 0.1, decimals(0.1)), 0.3);
        assert_eq!(format!("{}", round_decimals(1001.0 * 0.01, 2)), "10.01");
    }
}
