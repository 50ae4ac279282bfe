//! Colloid trajectories from other engines' particle files: a HOOMD GSD file and a LAMMPS
//! `dump custom` text file. The colloid is one particle of the file, chosen by its type or its
//! id; the box comes from the file and the centre is unwrapped with the file's periodic images
//! (or, without them, by following the particle from frame to frame).

use crate::input::{finish, is_set, stated_params, Foreign, Params, Rotation, Trajectory};
use marble_core::gsd;
use std::io::BufRead;
use std::path::Path;

/// A cubic box's side, or NaN with a warning for another box (no finite-size theory then).
fn cube_side(name: &str, sides: [f64; 3], tilted: bool, warnings: &mut Vec<String>) -> f64 {
    let cubic = !tilted
        && (sides[1] - sides[0]).abs() <= 1e-9 * sides[0].abs()
        && (sides[2] - sides[0]).abs() <= 1e-9 * sides[0].abs();
    if cubic && sides[0] > 0.0 && sides[0].is_finite() {
        sides[0]
    } else {
        warnings.push(format!(
            "{name}: the box ({} × {} × {}{}) is not a cube; no finite-size theory is compared",
            sides[0],
            sides[1],
            sides[2],
            if tilted { ", tilted" } else { "" }
        ));
        f64::NAN
    }
}

/// Takes the box from the file (a differing `--set box.length` is overruled, with a warning)
/// and the mass and radius where the file has them and `--set` does not state them.
#[allow(clippy::too_many_arguments)]
fn file_params(
    name: &str,
    overrides: &[String],
    box_length: f64,
    sides: [f64; 3],
    tilted: bool,
    mass: Option<f64>,
    radius: Option<f64>,
    warnings: &mut Vec<String>,
) -> Result<Params, String> {
    let mut p = stated_params(name, overrides)?;
    let stated = p.box_sides;
    let finite = |b: &[f64; 3]| b.iter().all(|l| l.is_finite());
    if finite(&stated) && finite(&sides) && stated != sides {
        warnings.push(format!(
            "{name}: --set box.length={} differs from the file's box {}; using the file's",
            marble_core::scene::show_box(stated),
            marble_core::scene::show_box(sides)
        ));
    }
    p.box_length = box_length;
    // A tilted box has no sides of an orthorhombic one.
    p.box_sides = if tilted { [f64::NAN; 3] } else { sides };
    if let Some(m) = mass.filter(|m| *m > 0.0 && m.is_finite()) {
        if !is_set(overrides, "colloid.mass") {
            p.mass = m;
        }
    }
    if let Some(r) = radius.filter(|r| *r > 0.0 && r.is_finite()) {
        if !is_set(overrides, "colloid.radius") {
            p.radius = r;
        }
    }
    Ok(p)
}

/// Follows a wrapped coordinate from frame to frame by the nearest image (for files without
/// images): valid while the particle moves less than half a box between frames.
fn unwrap_by_following(x: &mut [f64], l: f64) {
    let mut shift = 0.0;
    for k in 1..x.len() {
        let raw = x[k];
        let prev_raw = x[k - 1] - shift;
        shift += -((raw - prev_raw) / l).round() * l;
        x[k] = raw + shift;
    }
}

/// The time step a file needs, or a one-line error naming the option.
fn need_dt(name: &str, foreign: &Foreign, what: &str) -> Result<f64, String> {
    match foreign.dt {
        Some(dt) if dt > 0.0 && dt.is_finite() => Ok(dt),
        Some(dt) => Err(format!(
            "--dt {dt}: must be a finite number > 0 (τ per step)"
        )),
        None => Err(format!(
            "{name}: {what}; give --dt DT, the time per step (τ), so that t = step · DT"
        )),
    }
}

/// Reads the colloid from a HOOMD GSD file: the particle `--id INDEX` (from 0), or the one
/// particle of type `--type NAME` (default `colloid`). Positions are unwrapped with
/// `particles/image` (and shifted by +L/2, marble's box [0, L)); velocities from
/// `particles/velocity`, the orientation from `particles/orientation`; the time from
/// `log/marble/time` (marble's export) or step · `--dt`.
///
/// # Errors
/// One line naming the file: not GSD, no such type or index, no velocities, no time.
pub fn load_gsd(
    path: &Path,
    overrides: &[String],
    foreign: &Foreign,
) -> Result<Trajectory, String> {
    let name = path.display().to_string();
    let mut g = gsd::Reader::open(path)?;
    if g.schema != "hoomd" {
        return Err(format!(
            "{name}: GSD schema `{}`; only the hoomd schema holds particles",
            g.schema
        ));
    }
    if g.n_frames == 0 {
        return Err(format!("{name}: the GSD file holds no frames"));
    }
    let n = match g.entry_or_first(0, "particles/N") {
        Some((_, e)) => g.read(&e)?[0] as u64,
        None => 0,
    };
    let types = match g.entry_or_first(0, "particles/types") {
        Some((_, e)) => g.read_strings(&e)?,
        None => vec!["A".to_string()],
    };
    let typeid: Vec<usize> = match g.entry_or_first(0, "particles/typeid") {
        Some((_, e)) => g.read(&e)?.into_iter().map(|x| x as usize).collect(),
        None => vec![0; n as usize],
    };
    let listing = || {
        types
            .iter()
            .enumerate()
            .map(|(k, t)| {
                format!(
                    "{t} ({} particles)",
                    typeid.iter().filter(|x| **x == k).count()
                )
            })
            .collect::<Vec<_>>()
            .join(", ")
    };
    let index = match (&foreign.id, &foreign.type_name) {
        (Some(id), _) => {
            if *id >= n {
                return Err(format!(
                    "{name}: --id {id}: no such particle (the file has particles 0 to {})",
                    n.saturating_sub(1)
                ));
            }
            *id
        }
        (None, t) => {
            let wanted = t.clone().unwrap_or_else(|| "colloid".into());
            let Some(k) = types.iter().position(|x| *x == wanted) else {
                return Err(match t {
                    Some(t) => format!(
                        "{name}: --type {t}: no such type (types in the file: {})",
                        listing()
                    ),
                    None => format!(
                        "{name}: no type `colloid`; choose the colloid with --type NAME or --id INDEX (types in the file: {})",
                        listing()
                    ),
                });
            };
            let members: Vec<usize> = (0..typeid.len()).filter(|i| typeid[*i] == k).collect();
            if members.len() != 1 {
                return Err(format!(
                    "{name}: type {wanted} has {} particles, not one; choose the colloid with --id INDEX",
                    members.len()
                ));
            }
            members[0] as u64
        }
    };
    let time_from_log = foreign.dt.is_none() && g.entry(0, "log/marble/time").is_some();
    let dt = if time_from_log {
        None
    } else {
        Some(need_dt(
            &name,
            foreign,
            "the file's frames carry steps, not times (no log/marble/time)",
        )?)
    };
    let frames = g.n_frames;
    let chunk = |g: &gsd::Reader, f: u64, what: &str| g.entry_or_first(f, what);
    for (what, hint) in [
        ("particles/position", "positions"),
        (
            "particles/velocity",
            "velocities (HOOMD: write.GSD(dynamic=['property', 'momentum']))",
        ),
    ] {
        if g.entry(0, what).is_none() {
            return Err(format!(
                "{name}: no {what}: the analysis needs the colloid's {hint}"
            ));
        }
        if frames > 1 && g.entry(frames - 1, what).is_none() {
            return Err(format!(
                "{name}: {what} only in frame 0, constant thereafter: the analysis needs the colloid's {hint} in every frame"
            ));
        }
    }
    let has_image = g.entry(0, "particles/image").is_some();
    let has_orientation = g.entry(0, "particles/orientation").is_some()
        && frames > 1
        && g.entry(frames - 1, "particles/orientation").is_some();
    let mut warnings = Vec::new();
    let (mut t, mut r, mut v) = (
        Vec::new(),
        [Vec::new(), Vec::new(), Vec::new()],
        [Vec::new(), Vec::new(), Vec::new()],
    );
    let mut q: [Vec<f64>; 4] = Default::default();
    let mut sides0 = [f64::NAN; 3];
    let mut tilted = false;
    for f in 0..frames {
        let step = match chunk(&g, f, "configuration/step") {
            Some((_, e)) => g.read(&e)?[0],
            None => 0.0,
        };
        let bx = match chunk(&g, f, "configuration/box") {
            Some((_, e)) => g.read(&e)?,
            None => vec![1.0, 1.0, 1.0, 0.0, 0.0, 0.0],
        };
        if f == 0 {
            sides0 = [bx[0], bx[1], bx[2]];
            tilted = bx.len() >= 6 && bx[3..6].iter().any(|x| *x != 0.0);
        }
        let row =
            |g: &mut gsd::Reader, what: &str, cols: u32| -> Result<Option<Vec<f64>>, String> {
                match g.entry_or_first(f, what) {
                    Some((_, e)) if e.cols == cols && index < e.rows => {
                        Ok(Some(g.read_rows(&e, index, 1)?))
                    }
                    Some((_, e)) => Err(format!(
                        "{name}: frame {f}: {what} is {} × {}, not N × {cols} with row {index}",
                        e.rows, e.cols
                    )),
                    None => Ok(None),
                }
            };
        let pos = row(&mut g, "particles/position", 3)?.unwrap_or_default();
        let vel = row(&mut g, "particles/velocity", 3)?.unwrap_or_default();
        let img = if has_image {
            row(&mut g, "particles/image", 3)?
        } else {
            None
        }
        .unwrap_or(vec![0.0; 3]);
        for a in 0..3 {
            r[a].push(pos[a] + 0.5 * bx[a] + img[a] * bx[a]);
            v[a].push(vel[a]);
        }
        if has_orientation {
            let o = row(&mut g, "particles/orientation", 4)?.unwrap_or(vec![1.0, 0.0, 0.0, 0.0]);
            for a in 0..4 {
                q[a].push(o[a]);
            }
        }
        t.push(match dt {
            Some(dt) => step * dt,
            None => match g.entry(f, "log/marble/time") {
                Some(e) => g.read(&e)?[0],
                None => {
                    return Err(format!(
                        "{name}: frame {f} has no log/marble/time; give --dt DT (τ per step) to take t = step · DT"
                    ))
                }
            },
        });
    }
    if !has_image {
        warnings.push(format!("{name}: no particles/image; the centre is unwrapped by following it from frame to frame (valid while it moves less than half a box between frames)"));
        for a in 0..3 {
            unwrap_by_following(&mut r[a], sides0[a]);
        }
    }
    let box_length = cube_side(&name, sides0, tilted, &mut warnings);
    let scalar = |g: &mut gsd::Reader, what: &str| -> Result<Option<f64>, String> {
        match g.entry_or_first(0, what) {
            Some((_, e)) if index < e.rows => Ok(Some(g.read_rows(&e, index, 1)?[0])),
            _ => Ok(None),
        }
    };
    let mass = scalar(&mut g, "particles/mass")?;
    let radius = scalar(&mut g, "particles/diameter")?.map(|d| 0.5 * d);
    let params = file_params(
        &name,
        overrides,
        box_length,
        sides0,
        tilted,
        mass,
        radius,
        &mut warnings,
    )?;
    let rotation = Rotation {
        w: None,
        q: has_orientation.then_some(q),
        phi: None,
    };
    finish(name, params, t, r, v, rotation, None, None, warnings)
}

/// A text file's lines, counted.
struct Lines {
    inner: std::io::Lines<std::io::BufReader<std::fs::File>>,
    no: usize,
    name: String,
}

impl Lines {
    fn next_line(&mut self, what: &str) -> Result<Option<String>, String> {
        match self.inner.next() {
            None => Ok(None),
            Some(Ok(l)) => {
                self.no += 1;
                Ok(Some(l))
            }
            Some(Err(e)) => Err(format!("{}: reading {what}: {e}", self.name)),
        }
    }
}

/// The columns of a LAMMPS dump's `ITEM: ATOMS` line that the colloid needs.
struct DumpColumns {
    id: usize,
    ty: Option<usize>,
    /// Per axis: column and kind (0 wrapped x, 1 unwrapped xu, 2 scaled xs, 3 scaled unwrapped xsu).
    pos: [(usize, u8); 3],
    image: Option<[usize; 3]>,
    vel: [usize; 3],
    mass: Option<usize>,
    radius: Option<(usize, f64)>,
}

fn dump_columns(name: &str, line_no: usize, cols: &[&str]) -> Result<DumpColumns, String> {
    let find = |k: &str| cols.iter().position(|c| *c == k);
    let allowed = "needed: id, x y z (or xu yu zu, xs ys zs, xsu ysu zsu), vx vy vz; optional: type, ix iy iz, mass, radius or diameter";
    let missing =
        |k: &str| format!("{name}: line {line_no}: ITEM: ATOMS has no `{k}` column ({allowed})");
    let id = find("id").ok_or_else(|| missing("id"))?;
    let mut pos = [(0, 0); 3];
    for (a, axis) in ["x", "y", "z"].into_iter().enumerate() {
        pos[a] = [("u", 1u8), ("", 0), ("s", 2), ("su", 3)]
            .iter()
            .find_map(|(suffix, kind)| find(&format!("{axis}{suffix}")).map(|c| (c, *kind)))
            .ok_or_else(|| missing(axis))?;
    }
    let vel = [
        find("vx").ok_or_else(|| missing("vx"))?,
        find("vy").ok_or_else(|| missing("vy"))?,
        find("vz").ok_or_else(|| missing("vz"))?,
    ];
    let image = match (find("ix"), find("iy"), find("iz")) {
        (Some(a), Some(b), Some(c)) => Some([a, b, c]),
        _ => None,
    };
    let radius = find("radius")
        .map(|c| (c, 1.0))
        .or_else(|| find("diameter").map(|c| (c, 0.5)));
    Ok(DumpColumns {
        id,
        ty: find("type"),
        pos,
        image,
        vel,
        mass: find("mass"),
        radius,
    })
}

/// Reads the colloid from a LAMMPS `dump custom` text file (`ITEM: TIMESTEP`, `NUMBER OF
/// ATOMS`, `BOX BOUNDS`, `ATOMS id type x y z vx vy vz …`): the atom `--id ID`, or the one
/// atom of `--type TYPE`. The box from `ITEM: BOX BOUNDS` (orthogonal; a tilted or non-cubic
/// box gives no finite-size theory); the centre from `xu yu zu`, or `x y z` + `ix iy iz` · L,
/// or (without images) by following it; scaled `xs …` too. Time = timestep · `--dt`.
///
/// # Errors
/// One line naming the file: no `--dt`, missing columns, no such id or type, a malformed line.
pub fn load_lammps_dump(
    path: &Path,
    overrides: &[String],
    foreign: &Foreign,
) -> Result<Trajectory, String> {
    let name = path.display().to_string();
    let dt = need_dt(&name, foreign, "a LAMMPS dump holds timesteps, not times")?;
    let file = std::fs::File::open(path).map_err(|e| format!("{name}: cannot open: {e}"))?;
    let mut lines = Lines {
        inner: std::io::BufReader::with_capacity(1 << 16, file).lines(),
        no: 0,
        name: name.clone(),
    };
    let bad = |line_no: usize, what: &str, got: &str| {
        format!(
            "{name}: line {line_no}: expected {what}, found `{}`",
            got.trim()
        )
    };
    let mut t = Vec::new();
    let (mut r, mut v) = (
        [Vec::new(), Vec::new(), Vec::new()],
        [Vec::new(), Vec::new(), Vec::new()],
    );
    let mut target: Option<String> = foreign.id.map(|i| i.to_string());
    let mut cols: Option<DumpColumns> = None;
    let (mut mass, mut radius) = (None, None);
    let mut sides0 = [f64::NAN; 3];
    let mut tilted = false;
    let mut has_image = true;
    let mut frame = 0usize;
    while let Some(l) = lines.next_line("ITEM: TIMESTEP")? {
        if l.trim().is_empty() {
            continue;
        }
        if l.trim() != "ITEM: TIMESTEP" {
            return Err(bad(
                lines.no,
                "ITEM: TIMESTEP (a LAMMPS dump custom file)",
                &l,
            ));
        }
        let s = lines.next_line("the timestep")?.unwrap_or_default();
        let step: f64 = s
            .trim()
            .parse::<u64>()
            .map_err(|_| bad(lines.no, "a timestep", &s))? as f64;
        let l = lines
            .next_line("ITEM: NUMBER OF ATOMS")?
            .unwrap_or_default();
        if l.trim() != "ITEM: NUMBER OF ATOMS" {
            return Err(bad(lines.no, "ITEM: NUMBER OF ATOMS", &l));
        }
        let s = lines.next_line("the number of atoms")?.unwrap_or_default();
        let n_atoms: usize = s
            .trim()
            .parse()
            .map_err(|_| bad(lines.no, "a number of atoms", &s))?;
        let l = lines.next_line("ITEM: BOX BOUNDS")?.unwrap_or_default();
        if !l.starts_with("ITEM: BOX BOUNDS") {
            return Err(bad(lines.no, "ITEM: BOX BOUNDS", &l));
        }
        let tri = l.contains("xy");
        let mut lo = [0.0; 3];
        let mut side = [0.0; 3];
        for a in 0..3 {
            let s = lines.next_line("box bounds")?.unwrap_or_default();
            let nums: Vec<f64> = s
                .split_whitespace()
                .filter_map(|x| x.parse().ok())
                .collect();
            if nums.len() < 2 || (tri && nums.len() < 3) {
                return Err(bad(
                    lines.no,
                    "box bounds `lo hi` (and a tilt for a triclinic box)",
                    &s,
                ));
            }
            lo[a] = nums[0];
            side[a] = nums[1] - nums[0];
            if tri && nums[2] != 0.0 {
                tilted = true;
            }
        }
        if frame == 0 {
            sides0 = side;
        }
        let l = lines.next_line("ITEM: ATOMS")?.unwrap_or_default();
        let Some(spec) = l.strip_prefix("ITEM: ATOMS") else {
            return Err(bad(
                lines.no,
                "ITEM: ATOMS followed by the column names",
                &l,
            ));
        };
        if cols.is_none() {
            let names: Vec<&str> = spec.split_whitespace().collect();
            let c = dump_columns(&name, lines.no, &names)?;
            has_image = c.image.is_some() || c.pos.iter().all(|p| p.1 == 1 || p.1 == 3);
            cols = Some(c);
        }
        let c = cols.as_ref().unwrap();
        let first_frame = frame == 0;
        let mut type_counts: Vec<(String, usize, String)> = Vec::new();
        let mut row: Option<Vec<String>> = None;
        for _ in 0..n_atoms {
            let s = lines.next_line("an atom")?.ok_or_else(|| {
                format!("{name}: the file ends inside the frame of timestep {step}")
            })?;
            let mut tok = s.split_whitespace();
            let id_tok = tok
                .clone()
                .nth(c.id)
                .ok_or_else(|| bad(lines.no, "an atom row", &s))?;
            if first_frame && target.is_none() {
                let ty =
                    c.ty.and_then(|k| s.split_whitespace().nth(k))
                        .unwrap_or("-")
                        .to_string();
                match type_counts.iter_mut().find(|x| x.0 == ty) {
                    Some(x) => x.1 += 1,
                    None => type_counts.push((ty, 1, id_tok.to_string())),
                }
            }
            if target.as_deref() == Some(id_tok) {
                row = Some(tok.by_ref().map(String::from).collect());
            }
        }
        if first_frame && target.is_none() {
            let listing = type_counts
                .iter()
                .map(|(t, k, _)| format!("{t} ({k} atoms)"))
                .collect::<Vec<_>>()
                .join(", ");
            let Some(ty) = &foreign.type_name else {
                return Err(format!("{name}: choose the colloid with --id ID or --type TYPE (types in the file: {listing})"));
            };
            if c.ty.is_none() {
                return Err(format!("{name}: --type {ty}: the dump has no `type` column; choose the colloid with --id ID"));
            }
            match type_counts.iter().find(|x| &x.0 == ty) {
                Some((_, 1, id)) => target = Some(id.clone()),
                Some((_, k, _)) => {
                    return Err(format!(
                        "{name}: type {ty} has {k} atoms, not one; choose the colloid with --id ID"
                    ))
                }
                None => {
                    return Err(format!(
                        "{name}: --type {ty}: no such type (types in the file: {listing})"
                    ))
                }
            }
            // The colloid's row of this first frame: read the frame again is not possible on a
            // stream, so the frame is re-read below from the start of the file.
            return load_lammps_dump(
                path,
                overrides,
                &Foreign {
                    id: target.as_deref().and_then(|x| x.parse().ok()),
                    type_name: None,
                    ..foreign.clone()
                },
            );
        }
        let row = row.ok_or_else(|| {
            format!(
                "{name}: the frame of timestep {step} has no atom with id {}",
                target.as_deref().unwrap_or("?")
            )
        })?;
        let num = |k: usize, what: &str| -> Result<f64, String> {
            row.get(k)
                .and_then(|x| x.parse::<f64>().ok())
                .ok_or_else(|| {
                    format!(
                        "{name}: timestep {step}: atom {}: {what} is not a number",
                        target.as_deref().unwrap_or("?")
                    )
                })
        };
        for a in 0..3 {
            let (k, kind) = c.pos[a];
            let x = num(k, "a position")?;
            let mut u = match kind {
                0 | 1 => x,
                _ => lo[a] + x * side[a],
            };
            if kind == 0 || kind == 2 {
                if let Some(im) = c.image {
                    u += num(im[a], "an image")? * side[a];
                }
            }
            r[a].push(u - lo[a]);
            v[a].push(num(c.vel[a], "a velocity")?);
        }
        if frame == 0 {
            mass = c.mass.map(|k| num(k, "the mass")).transpose()?;
            radius = c
                .radius
                .map(|(k, f)| num(k, "the radius").map(|x| f * x))
                .transpose()?;
        }
        t.push(step * dt);
        frame += 1;
    }
    if frame == 0 {
        return Err(format!(
            "{name}: no frames (not a LAMMPS dump custom file?)"
        ));
    }
    let mut warnings = Vec::new();
    if !has_image {
        warnings.push(format!("{name}: no ix iy iz or unwrapped xu yu zu columns; the centre is unwrapped by following it from frame to frame (valid while it moves less than half a box between frames)"));
        for a in 0..3 {
            unwrap_by_following(&mut r[a], sides0[a]);
        }
    }
    let box_length = cube_side(&name, sides0, tilted, &mut warnings);
    let params = file_params(
        &name,
        overrides,
        box_length,
        sides0,
        tilted,
        mass,
        radius,
        &mut warnings,
    )?;
    let rotation = Rotation {
        w: None,
        q: None,
        phi: None,
    };
    finish(name, params, t, r, v, rotation, None, None, warnings)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Following a wrapped coordinate across faces restores the continuous path.
    #[test]
    fn following_unwraps_a_drift_across_faces() {
        let l = 10.0;
        let truth: Vec<f64> = (0..50).map(|k| 0.7 * k as f64 - 3.0).collect();
        let mut x: Vec<f64> = truth.iter().map(|u| u - l * (u / l).floor()).collect();
        unwrap_by_following(&mut x, l);
        for (a, b) in x.iter().zip(&truth) {
            assert!((a - (b - truth[0] + x[0])).abs() < 1e-9, "{a} vs {b}");
        }
    }
}
