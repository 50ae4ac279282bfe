//! Inputs of the analysis: run directories (frames.mtrj + resolved scene) and colloid
//! trajectory tables (CSV or Parquet, the columns of `marble export --format csv`) from marble or other engines.

use crate::table;
use marble_core::frames::{TrajectoryReader, FRAMES_FILE};
use marble_core::scene::Scene;
use std::path::Path;

/// Physical parameters a trajectory was made with.
#[derive(Clone, Debug, PartialEq)]
pub struct Params {
    pub gamma: f64,
    /// Side L of the periodic box (σ); NaN when a table does not state it (no `--set
    /// box.length`): then no finite-size theory is compared and no tail model applied.
    pub box_length: f64,
    /// The box's sides L_x, L_y, L_z (σ; NaN when not stated). A box that is not a cube has no
    /// single L (`box_length` is NaN) and gets no finite-size theory.
    pub box_sides: [f64; 3],
    pub radius: f64,
    pub kt: f64,
    pub mass: f64,
    pub inertia: f64,
    pub density: f64,
    pub coupling: String,
    pub external_force: [f64; 3],
    /// The solvent is the paper's (ρ = 3, r_c = 1, γ_s = 5, kT = 1: a marble run with the
    /// built-in solvent), whose viscosity 1.23 the analysis may assume when none is given. False
    /// for tables (another engine's solvent is not known).
    pub paper_solvent: bool,
    /// Colloids of the run's lattice along x, y and z (`colloid.lattice`; [1, 1, 1] for one
    /// colloid and for tables, [0, 0, 0] for colloids at random positions or listed). With
    /// several colloids the trajectory is one of them, and the group is that of the runs with
    /// the same placement.
    pub lattice: [u64; 3],
    /// Colloids in the run (1 for one colloid and for tables).
    pub colloids: u64,
    /// The colloids were listed one by one (`[[colloids]]`; `lattice` is then [0, 0, 0]).
    pub listed: bool,
    /// The colloid's index when each colloid of a run with several is its own group
    /// (`marble analyze --per-colloid`); `None`: the colloids of a run form one group.
    pub colloid: Option<u64>,
}

impl Params {
    /// From a (resolved) scene with a colloid: its first colloid's parameters.
    ///
    /// # Errors
    /// The scene has no colloid.
    pub fn from_scene(s: &Scene, origin: &str) -> Result<Params, String> {
        Params::from_scene_colloid(s, origin, 0)
    }

    /// From a (resolved) scene with a colloid: colloid k's parameters (its `[[colloids]]`
    /// entry's, else `[colloid]`'s).
    ///
    /// # Errors
    /// The scene has no colloid k.
    pub fn from_scene_colloid(s: &Scene, origin: &str, k: usize) -> Result<Params, String> {
        if s.colloid.is_none() {
            return Err(format!(
                "{origin}: the run has no colloid (colloid.enabled = false); nothing to analyse"
            ));
        }
        if k >= s.n_colloids() {
            return Err(format!(
                "{origin}: the run has {} colloid(s), no colloid {k}",
                s.n_colloids()
            ));
        }
        let c = s.colloid_spec(k);
        Ok(Params {
            gamma: c.gamma,
            // An elongated box has no single L: the Hasimoto comparisons are left out.
            box_length: s.cubic_length().unwrap_or(f64::NAN),
            box_sides: s.box_lengths,
            radius: c.radius,
            kt: s.kt,
            mass: c.mass,
            inertia: c.inertia,
            density: s.density,
            coupling: c.coupling.name().into(),
            external_force: c.external_force,
            paper_solvent: is_paper_solvent(s),
            lattice: if s.colloid_random > 0 || !s.colloid_list.is_empty() {
                [0; 3]
            } else {
                s.colloid_lattice
            },
            colloids: s.n_colloids() as u64,
            listed: !s.colloid_list.is_empty(),
            colloid: None,
        })
    }

    /// The order of groups: by γ, L, R, kT, M as numbers (a NaN, unknown, last), then the
    /// coupling's name.
    pub fn order(&self, other: &Params) -> std::cmp::Ordering {
        let numbers = |p: &Params| [p.gamma, p.box_length, p.radius, p.kt, p.mass];
        numbers(self)
            .iter()
            .zip(&numbers(other))
            .map(|(x, y)| match (x.is_nan(), y.is_nan()) {
                (false, false) => x.total_cmp(y),
                (x_nan, y_nan) => x_nan.cmp(&y_nan),
            })
            .find(|o| o.is_ne())
            .unwrap_or_else(|| self.coupling.cmp(&other.coupling))
    }

    /// Key of the group of independent runs this belongs to (the external force is not part of
    /// it: a driven run also gives Green–Kubo and MSD from its fluctuations).
    pub fn group_key(&self) -> String {
        let mut lattice = match (self.colloids, self.lattice) {
            (0 | 1, _) => String::new(),
            (n, [0, ..]) if self.listed => format!(" colloids={n} list"),
            (n, [0, ..]) => format!(" colloids={n} random"),
            (n, [a, b, c]) if a == b && b == c => format!(" colloids={n} lattice={a}"),
            (n, [a, b, c]) => format!(" colloids={n} lattice={a}x{b}x{c}"),
        };
        if let Some(k) = self.colloid {
            lattice.push_str(&format!(" colloid={k}"));
        }
        if self.box_length.is_nan() && self.box_sides.iter().all(|l| l.is_finite()) {
            let [x, y, z] = self.box_sides;
            lattice.push_str(&format!(" box={x}x{y}x{z}"));
        }
        format!(
            "gamma={} L={} R={} kT={} M={} coupling={}{lattice}",
            self.gamma, self.box_length, self.radius, self.kt, self.mass, self.coupling
        )
    }
}

/// Whether the scene's solvent is the built-in one (the paper's: ρ, r_c, γ_s and kT as built in).
pub fn is_paper_solvent(s: &Scene) -> bool {
    let b = Scene::builtin();
    s.density == b.density
        && s.cutoff == b.cutoff
        && s.solvent_gamma == b.solvent_gamma
        && s.kt == b.kt
}

/// One colloid trajectory at equal time spacing.
#[derive(Clone, Debug)]
pub struct Trajectory {
    pub source: String,
    pub params: Params,
    /// Frame spacing (τ).
    pub dt: f64,
    pub t: Vec<f64>,
    pub r: [Vec<f64>; 3],
    pub v: [Vec<f64>; 3],
    /// Angular velocity ω (1/τ), lab frame.
    pub w: Option<[Vec<f64>; 3]>,
    /// Orientation quaternion (qw, qx, qy, qz), body → lab (columns `qw qx qy qz`).
    pub q: Option<[Vec<f64>; 4]>,
    /// Rotation vector ∫ω dt (rad; columns `rx ry rz`).
    pub phi: Option<[Vec<f64>; 3]>,
    pub f: Option<[Vec<f64>; 3]>,
    pub u: Option<[Vec<f64>; 3]>,
    /// Notes for the user (e.g. a truncated frames file).
    pub warnings: Vec<String>,
    /// A run of several colloids, on its first colloid's trajectory only: the velocity of the
    /// centre of mass of all its colloids, V = Σ M_k v_k / Σ M_k, relative to the solvent's
    /// mean velocity (σ/τ), and the mean external force per colloid ΣF_k/N (ε/σ).
    pub collective: Option<Collective>,
    /// The input of several colloids in one box this trajectory is one of (its run directory
    /// or table); None for an input of one colloid. A group averages such colloids within
    /// their box first, so that its error comes from independent boxes (or from the blocks of
    /// the box's colloid mean), not from colloids that share a solvent.
    pub shared_box: Option<String>,
}

/// The centre-of-mass motion of the colloids of one run ([`Trajectory::collective`]).
#[derive(Clone, Debug, PartialEq)]
pub struct Collective {
    pub velocity: [Vec<f64>; 3],
    /// The centre of mass R = Σ M_k r_k / Σ M_k of the unwrapped centres, less the solvent's
    /// displacement ∫u dt (trapezoid rule on the frames), σ: the position whose rate is
    /// `velocity`.
    pub position: [Vec<f64>; 3],
    pub force: [f64; 3],
    pub colloids: usize,
    /// Whether all the colloids have one mass (the fluctuation form of the collective drift,
    /// N times the centre of mass's diffusion, holds for equal masses).
    pub equal_masses: bool,
    /// Whether all the colloids feel one external force (the same condition).
    pub equal_forces: bool,
}

/// The kinds of input `analyze` reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// A marble run directory (frames.mtrj and its scene).
    Run,
    /// A colloid table, CSV or Parquet (the columns of `marble export --format csv`).
    Table,
    /// A HOOMD GSD file (hoomd schema): the colloid is one of its particles.
    Gsd,
    /// A LAMMPS `dump custom` text file: the colloid is one of its atoms.
    LammpsDump,
}

/// Names of the formats for `--format`, as the user writes them.
pub const FORMAT_NAMES: &str = "run, table, gsd, lammps";

impl Format {
    /// From a `--format` value.
    ///
    /// # Errors
    /// An unknown name, with the allowed ones.
    pub fn parse(s: &str) -> Result<Format, String> {
        match s {
            "run" => Ok(Format::Run),
            "table" | "csv" | "parquet" => Ok(Format::Table),
            "gsd" => Ok(Format::Gsd),
            "lammps" | "dump" | "lammpstrj" => Ok(Format::LammpsDump),
            _ => Err(format!("--format {s}: must be one of {FORMAT_NAMES}")),
        }
    }

    /// The format of a path: a directory is a run; else by extension (.csv and .parquet
    /// tables, .gsd, .dump and .lammpstrj).
    ///
    /// # Errors
    /// Another extension, naming the file and the ones allowed.
    pub fn of(path: &Path) -> Result<Format, String> {
        if path.is_dir() {
            return Ok(Format::Run);
        }
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .unwrap_or("")
            .to_ascii_lowercase();
        match ext.as_str() {
            "csv" | "parquet" => Ok(Format::Table),
            "gsd" => Ok(Format::Gsd),
            "dump" | "lammpstrj" => Ok(Format::LammpsDump),
            _ => Err(format!(
                "{}: not a run directory, a .csv or .parquet table, a .gsd file or a LAMMPS dump (.dump, .lammpstrj); name the format with --format {FORMAT_NAMES}",
                path.display()
            )),
        }
    }
}

/// How to read another engine's particle file: which particle is the colloid, and the time
/// step when the file holds steps, not times.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Foreign {
    /// `--format`; `None`: from the path.
    pub format: Option<Format>,
    /// The colloid's type name (GSD `particles/types`, LAMMPS `type`).
    pub type_name: Option<String>,
    /// The colloid's particle index (GSD, from 0) or atom id (LAMMPS).
    pub id: Option<u64>,
    /// Time per step (τ): time = step · dt.
    pub dt: Option<f64>,
}

/// Loads a run directory or a table. `overrides` are scene keys (`colloid.gamma=5`, …) that
/// describe a table's parameters (for a run directory they are ignored: its scene is known).
///
/// # Errors
/// A missing or unreadable input, missing columns, unequal spacing, too few frames.
pub fn load(path: &Path, overrides: &[String]) -> Result<Trajectory, String> {
    load_with(path, overrides, &Foreign::default())
}

/// [`load`] of any [`Format`], other engines' particle files included.
///
/// # Errors
/// As [`load`]; for particle files also no such type or id, no velocities, no time.
pub fn load_with(
    path: &Path,
    overrides: &[String],
    foreign: &Foreign,
) -> Result<Trajectory, String> {
    let name = path.display().to_string();
    let format = match foreign.format {
        Some(f) => f,
        None => Format::of(path)?,
    };
    if format != Format::Run && !path.is_file() {
        return Err(format!("{name}: no such file"));
    }
    match format {
        Format::Run => return load_run(path),
        Format::Gsd => return crate::foreign::load_gsd(path, overrides, foreign),
        Format::LammpsDump => return crate::foreign::load_lammps_dump(path, overrides, foreign),
        Format::Table => {}
    }
    let params = stated_params(&name, overrides)?;
    let cols = table::read_columns(path)?;
    table_trajectory(name, params, &cols, None)
}

/// One colloid's trajectory from a table's columns: the rows whose `colloid` column is
/// `colloid` (`None`: every row; a table of several colloids has one row per frame and colloid).
fn table_trajectory(
    name: String,
    params: Params,
    cols: &[(String, Vec<f64>)],
    colloid: Option<f64>,
) -> Result<Trajectory, String> {
    let rows: Option<Vec<bool>> = colloid.map(|k| {
        cols.iter()
            .find(|(n, _)| n == "colloid")
            .map(|(_, v)| v.iter().map(|&c| c == k).collect())
            .unwrap_or_default()
    });
    let get = |k: &str| {
        cols.iter().find(|(n, _)| n == k).map(|(_, v)| match &rows {
            Some(keep) => v
                .iter()
                .zip(keep)
                .filter(|(_, &k)| k)
                .map(|(&x, _)| x)
                .collect(),
            None => v.clone(),
        })
    };
    let need = |k: &str| {
        get(k).ok_or_else(|| format!("{name}: missing column `{k}` (required: t, x, y, z, vx, vy, vz; optional: colloid, wx wy wz, qw qx qy qz, rx ry rz, fx fy fz, ux uy uz)"))
    };
    let triple =
        |a: &str, b: &str, c: &str| -> Option<[Vec<f64>; 3]> { Some([get(a)?, get(b)?, get(c)?]) };
    let t = need("t")?;
    let r = [need("x")?, need("y")?, need("z")?];
    let v = [need("vx")?, need("vy")?, need("vz")?];
    let q = (|| Some([get("qw")?, get("qx")?, get("qy")?, get("qz")?]))();
    let name = match colloid {
        Some(k) => format!("{name} (colloid {k})"),
        None => name,
    };
    finish(
        name,
        params,
        t,
        r,
        v,
        Rotation {
            w: triple("wx", "wy", "wz"),
            q,
            phi: triple("rx", "ry", "rz"),
        },
        triple("fx", "fy", "fz"),
        triple("ux", "uy", "uz"),
        Vec::new(),
    )
}

/// The distinct values of a table's `colloid` column in ascending order (empty without one).
fn table_colloids(cols: &[(String, Vec<f64>)]) -> Vec<f64> {
    let mut ks: Vec<f64> = cols
        .iter()
        .find(|(n, _)| n == "colloid")
        .map(|(_, v)| v.clone())
        .unwrap_or_default();
    ks.sort_by(f64::total_cmp);
    ks.dedup();
    ks
}

/// The parameters of an input that is not a marble run: the built-in scene's under the
/// `--set` keys, the box unknown (NaN) unless `box.length` is set, another engine's solvent.
pub(crate) fn stated_params(name: &str, overrides: &[String]) -> Result<Params, String> {
    let scene = Scene::builtin()
        .with_overrides(overrides)
        .map_err(|e| format!("{name}: {e}"))?;
    let mut params = Params::from_scene(&scene, name)?;
    if !is_set(overrides, "box.length") {
        params.box_length = f64::NAN;
        params.box_sides = [f64::NAN; 3];
    }
    params.paper_solvent = false;
    Ok(params)
}

/// Whether a scene key is among the `--set` overrides.
pub(crate) fn is_set(overrides: &[String], key: &str) -> bool {
    overrides
        .iter()
        .any(|o| o.split_once('=').map(|(k, _)| k.trim()) == Some(key))
}

/// [`load_with`] for inputs that may hold several colloids: a run of a lattice of
/// n_x n_y n_z > 1 colloids (`colloid.lattice`), at random or listed, gives one trajectory per colloid, in colloid order
/// (source `DIR (colloid k)`, `shared_box` the run), which the analysis puts in one group
/// (colloids of different parameters in different groups): the group's values are the means
/// over the colloids, averaged within each run first, and its errors come from the runs'
/// scatter, or for one run from the blocks of its colloids' mean. Every other input gives one
/// trajectory.
///
/// # Errors
/// As [`load_with`].
pub fn load_all(
    path: &Path,
    overrides: &[String],
    foreign: &Foreign,
) -> Result<Vec<Trajectory>, String> {
    let format = match foreign.format {
        Some(f) => f,
        None => Format::of(path)?,
    };
    if format == Format::Table && path.is_file() {
        let name = path.display().to_string();
        let cols = table::read_columns(path)?;
        let ks = table_colloids(&cols);
        if ks.len() > 1 {
            let params = stated_params(&name, overrides)?;
            return ks
                .iter()
                .map(|&k| {
                    let mut p = params.clone();
                    p.colloids = ks.len() as u64;
                    p.lattice = [0; 3];
                    p.listed = true;
                    let mut t = table_trajectory(name.clone(), p, &cols, Some(k))?;
                    t.shared_box = Some(name.clone());
                    Ok(t)
                })
                .collect();
        }
    }
    if format != Format::Run {
        return Ok(vec![load_with(path, overrides, foreign)?]);
    }
    let frames = path.join(FRAMES_FILE);
    let reader = TrajectoryReader::open(&frames).map_err(|e| e.0)?;
    let n = reader.header.n_colloids.max(1) as usize;
    let scene = Scene::from_toml_str(&reader.header.scene)
        .map_err(|e| format!("{}: scene in the header: {e}", frames.display()))?;
    drop(reader);
    let mut out = Vec::with_capacity(n);
    for k in 0..n {
        let mut t = load_colloid(path, k)?;
        if n > 1 {
            t.shared_box = Some(t.source.clone());
            t.source = format!("{} (colloid {k})", t.source);
            let [lx, ly, lz] = t.params.lattice;
            if k == 0 && lx > 1 && lx == ly && ly == lz && t.params.box_length.is_finite() {
                let a = t.params.box_length / lx as f64;
                t.warnings.push(format!(
                    "{}: a lattice of {n} colloids in a box of L = {} σ, analysed as {n} runs of one group; its finite-size theory is that of one colloid in the box L, while the drag of the lattice, all colloids driven alike, is that of one colloid in a box of the lattice spacing L/n = {a} σ (compare with a one-colloid run there)",
                    path.display(),
                    t.params.box_length
                ));
            } else if k == 0 && lx * ly * lz > 1 {
                let s = t.params.box_sides;
                let cell = [0, 1, 2].map(|x| s[x] / t.params.lattice[x] as f64);
                let theory = if t.params.box_length.is_finite() {
                    format!(
                        "; its finite-size theory is that of one colloid in the box L = {} σ",
                        t.params.box_length
                    )
                } else {
                    String::new()
                };
                t.warnings.push(format!(
                    "{}: a lattice of {lx} × {ly} × {lz} colloids in a box of {} × {} × {} σ, analysed as {n} runs of one group{theory}; the drag of the lattice, all colloids driven alike, is that of one colloid in a box of the lattice cell {} × {} × {} σ",
                    path.display(),
                    s[0],
                    s[1],
                    s[2],
                    cell[0],
                    cell[1],
                    cell[2]
                ));
            } else if k == 0 && t.params.listed {
                t.warnings.push(format!(
                    "{}: {n} listed colloids in a box of L = {} σ, grouped by their parameters; its finite-size theory is that of one colloid in the box L, not of the colloids together",
                    path.display(),
                    t.params.box_length
                ));
            } else if k == 0 {
                t.warnings.push(format!(
                    "{}: {n} colloids at random positions in a box of L = {} σ, analysed as {n} runs of one group; its finite-size theory is that of one colloid in the box L, not of a suspension",
                    path.display(),
                    t.params.box_length
                ));
            }
            if k == 0 {
                t.warnings.push(format!(
                    "{}: the {n} colloids share one box and one solvent, so a group averages them within the run first and takes its errors from independent runs (or, for one run, from the blocks of the colloids' mean), which carry their correlation; give several seeds for errors that do not rest on blocks",
                    path.display()
                ));
            }
        }
        out.push(t);
    }
    if n > 1 {
        out[0].collective = Some(collective(&out, &scene));
    }
    Ok(out)
}

/// The centre-of-mass velocity of a run's colloids relative to the solvent, and their mean
/// force, from their trajectories (in colloid order) and the run's scene.
fn collective(ts: &[Trajectory], scene: &Scene) -> Collective {
    let specs = scene.colloid_specs();
    let total: f64 = specs.iter().map(|c| c.mass).sum();
    let n = ts.iter().map(|t| t.t.len()).min().unwrap_or(0);
    let mut velocity: [Vec<f64>; 3] = Default::default();
    for a in 0..3 {
        velocity[a] = (0..n)
            .map(|i| {
                let p: f64 = ts.iter().zip(&specs).map(|(t, c)| c.mass * t.v[a][i]).sum();
                p / total - ts[0].u.as_ref().map_or(0.0, |u| u[a][i])
            })
            .collect();
    }
    let mut position: [Vec<f64>; 3] = Default::default();
    for a in 0..3 {
        let mut shift = 0.0;
        position[a] = (0..n)
            .map(|i| {
                if i > 0 {
                    if let Some(u) = ts[0].u.as_ref() {
                        shift += 0.5 * ts[0].dt * (u[a][i - 1] + u[a][i]);
                    }
                }
                let p: f64 = ts.iter().zip(&specs).map(|(t, c)| c.mass * t.r[a][i]).sum();
                p / total - shift
            })
            .collect();
    }
    let mut force = [0.0; 3];
    for c in &specs {
        for (f, x) in force.iter_mut().zip(c.external_force) {
            *f += x / specs.len() as f64;
        }
    }
    Collective {
        velocity,
        position,
        force,
        colloids: ts.len(),
        equal_masses: specs.iter().all(|c| c.mass == specs[0].mass),
        equal_forces: specs
            .iter()
            .all(|c| c.external_force == specs[0].external_force),
    }
}

fn load_run(dir: &Path) -> Result<Trajectory, String> {
    load_colloid(dir, 0)
}

/// Colloid k of a run: the frame fields `x`, `vx`, … for k = 0, `x.k`, `vx.k`, … beyond (the
/// solvent's mean velocity `ux uy uz` is the run's, the same for all).
fn load_colloid(dir: &Path, colloid: usize) -> Result<Trajectory, String> {
    let path = dir.join(FRAMES_FILE);
    let name = dir.display().to_string();
    let reader = TrajectoryReader::open(&path).map_err(|e| e.0)?;
    let scene = Scene::from_toml_str(&reader.header.scene)
        .map_err(|e| format!("{}: scene in the header: {e}", path.display()))?;
    let params = Params::from_scene_colloid(&scene, &name, colloid)?;
    let mut warnings = Vec::new();
    if reader.trailing_bytes > 0 {
        warnings.push(format!("{}: {} complete frames and {} trailing bytes of a cut record (run stopped mid-write); using the complete frames", path.display(), reader.n_records, reader.trailing_bytes));
    }
    let field = |k: &str| -> Result<usize, String> {
        reader
            .field(k)
            .ok_or_else(|| format!("{}: frames lack field `{k}`", path.display()))
    };
    let idx = |k: &str| {
        if colloid == 0 || matches!(k, "ux" | "uy" | "uz") {
            field(k)
        } else {
            field(&format!("{k}.{colloid}"))
        }
    };
    let ti = field("t")?;
    let ri = [idx("x")?, idx("y")?, idx("z")?];
    let vi = [idx("vx")?, idx("vy")?, idx("vz")?];
    let wi = [idx("wx")?, idx("wy")?, idx("wz")?];
    let fi = [idx("fx")?, idx("fy")?, idx("fz")?];
    let ui = [idx("ux")?, idx("uy")?, idx("uz")?];
    let qi = [idx("qw")?, idx("qx")?, idx("qy")?, idx("qz")?];
    let pi = [idx("rx")?, idx("ry")?, idx("rz")?];
    let n = reader.n_records as usize;
    let mut t = Vec::with_capacity(n);
    let mk = || -> [Vec<f64>; 3] {
        [
            Vec::with_capacity(n),
            Vec::with_capacity(n),
            Vec::with_capacity(n),
        ]
    };
    let (mut r, mut v, mut w, mut f, mut u, mut phi) = (mk(), mk(), mk(), mk(), mk(), mk());
    let mut q: [Vec<f64>; 4] = std::array::from_fn(|_| Vec::with_capacity(n));
    for fr in reader.frames().map_err(|e| e.0)? {
        t.push(fr.values[ti]);
        for a in 0..4 {
            q[a].push(fr.values[qi[a]]);
        }
        for a in 0..3 {
            phi[a].push(fr.values[pi[a]]);
            r[a].push(fr.values[ri[a]]);
            v[a].push(fr.values[vi[a]]);
            w[a].push(fr.values[wi[a]]);
            f[a].push(fr.values[fi[a]]);
            u[a].push(fr.values[ui[a]]);
        }
    }
    let rotation = Rotation {
        w: Some(w),
        q: Some(q),
        phi: Some(phi),
    };
    finish(name, params, t, r, v, rotation, Some(f), Some(u), warnings)
}

/// The rotational columns of a trajectory, each optional.
pub(crate) struct Rotation {
    pub w: Option<[Vec<f64>; 3]>,
    pub q: Option<[Vec<f64>; 4]>,
    pub phi: Option<[Vec<f64>; 3]>,
}

#[allow(clippy::too_many_arguments)]
pub(crate) fn finish(
    source: String,
    params: Params,
    t: Vec<f64>,
    r: [Vec<f64>; 3],
    v: [Vec<f64>; 3],
    rotation: Rotation,
    f: Option<[Vec<f64>; 3]>,
    u: Option<[Vec<f64>; 3]>,
    warnings: Vec<String>,
) -> Result<Trajectory, String> {
    let Rotation { w, q, phi } = rotation;
    if t.len() < 8 {
        return Err(format!(
            "{source}: {} frames; at least 8 are needed",
            t.len()
        ));
    }
    let dt = (t[t.len() - 1] - t[0]) / (t.len() - 1) as f64;
    if !(dt > 0.0 && dt.is_finite()) {
        return Err(format!(
            "{source}: time column does not increase (t from {} to {})",
            t[0],
            t[t.len() - 1]
        ));
    }
    for k in 1..t.len() {
        if ((t[k] - t[k - 1]) - dt).abs() > 1e-6 * dt.max(1.0) {
            return Err(format!("{source}: rows are not at equal time spacing (t[{}] = {}, t[{k}] = {}, expected spacing {dt})", k - 1, t[k - 1], t[k]));
        }
    }
    let all = [&r, &v]
        .into_iter()
        .chain(w.iter())
        .chain(phi.iter())
        .chain(f.iter())
        .chain(u.iter());
    for arr in all {
        for c in arr.iter() {
            if let Some(k) = c.iter().position(|x| !x.is_finite()) {
                return Err(format!("{source}: non-finite value in row {k}"));
            }
        }
    }
    if let Some(c) = q
        .iter()
        .flatten()
        .find(|c| c.iter().any(|x| !x.is_finite()))
    {
        let k = c.iter().position(|x| !x.is_finite()).unwrap_or(0);
        return Err(format!("{source}: non-finite quaternion in row {k}"));
    }
    Ok(Trajectory {
        source,
        params,
        dt,
        t,
        r,
        v,
        w,
        q,
        phi,
        f,
        u,
        warnings,
        collective: None,
        shared_box: None,
    })
}

/// Writes a run's colloid trajectory as a table, CSV (with its sidecar `FILE.meta.json`) or
/// Parquet (key-value metadata): `step`, `t` (step · dt, rounded to the decimals of dt),
/// `colloid` (its index, 0 for a one-colloid run), then every colloid field of the frames in
/// their order (x y z unwrapped centre, vx vy vz, wx wy wz, rx ry rz, qw qx qy qz, fx fy fz,
/// tx ty tz, ux uy uz), with their units and the run's parameters and scene. One row per frame
/// and colloid, frame by frame and within a frame by colloid. Returns the number of rows.
///
/// # Errors
/// The run cannot be read or the file written.
pub fn export_colloid_table(run_dir: &Path, out: &Path, parquet: bool) -> Result<usize, String> {
    let path = run_dir.join(FRAMES_FILE);
    let reader = TrajectoryReader::open(&path).map_err(|e| e.0)?;
    let scene = Scene::from_toml_str(&reader.header.scene)
        .map_err(|e| format!("{}: scene in the header: {e}", path.display()))?;
    let params = Params::from_scene(&scene, &run_dir.display().to_string())?;
    let n_colloids = scene.n_colloids().max(1);
    let fields: Vec<&marble_core::frames::FrameField> =
        marble_core::frames::COLLOID_LAYOUT.iter().collect();
    let field = |name: &str| {
        reader
            .field(name)
            .ok_or_else(|| format!("{}: frames lack field `{name}`", path.display()))
    };
    // idx[k][j]: the frame index of field j of colloid k (`x`, or `x.k` beyond colloid 0; the
    // solvent's mean velocity is the run's).
    let idx: Vec<Vec<usize>> = (0..n_colloids)
        .map(|k| {
            fields
                .iter()
                .map(|f| {
                    if k == 0 || matches!(f.name, "ux" | "uy" | "uz") {
                        field(f.name)
                    } else {
                        field(&format!("{}.{k}", f.name))
                    }
                })
                .collect::<Result<Vec<_>, _>>()
        })
        .collect::<Result<_, _>>()?;
    let digits = marble_core::export::decimals(scene.dt);
    let mut step: Vec<i64> = Vec::new();
    let mut t: Vec<f64> = Vec::new();
    let mut colloid: Vec<i64> = Vec::new();
    let mut values: Vec<Vec<f64>> = vec![Vec::new(); fields.len()];
    for fr in reader.frames().map_err(|e| e.0)? {
        let time = marble_core::export::round_decimals(fr.step as f64 * scene.dt, digits);
        for (k, ik) in idx.iter().enumerate() {
            step.push(fr.step as i64);
            t.push(time);
            colloid.push(k as i64);
            for (c, &i) in values.iter_mut().zip(ik) {
                c.push(fr.values[i]);
            }
        }
    }
    let n = t.len();
    let mut cols: Vec<(&str, table::Values)> = vec![
        ("step", step.into()),
        ("t", t.into()),
        ("colloid", colloid.into()),
    ];
    let mut units: Vec<(&str, &str)> = vec![("step", "-"), ("t", "τ"), ("colloid", "-")];
    for (f, v) in fields.iter().zip(values) {
        cols.push((f.name, v.into()));
        units.push((f.name, f.unit));
    }
    let per_colloid: Vec<serde_json::Value> = scene
        .colloid_specs()
        .iter()
        .map(|c| {
            serde_json::json!({
                "gamma": c.gamma, "radius": c.radius, "mass": c.mass, "inertia": c.inertia,
                "coupling": c.coupling.name(), "external_force": c.external_force,
            })
        })
        .collect();
    let parameters = serde_json::json!({
        "source": run_dir.display().to_string(),
        "dt": scene.dt,
        "output_every": scene.output_every,
        "frame_spacing": marble_core::export::round_decimals(scene.output_every as f64 * scene.dt, digits),
        "box_length": params.box_length,
        "box_lengths": scene.box_lengths,
        "kT": params.kt,
        "gamma": params.gamma,
        "radius": params.radius,
        "mass": params.mass,
        "inertia": params.inertia,
        "density": params.density,
        "coupling": params.coupling,
        "external_force": params.external_force,
        "colloids": per_colloid,
        "scene": reader.header.scene,
    });
    let meta = table::Meta::new(
        "colloid trajectory of a marble run: one row per frame and colloid; x y z the unwrapped centre",
        &units,
        parameters,
    );
    table::write_single(out, &cols, &meta, parquet)?;
    Ok(n)
}
