//! Restart checkpoints: the complete mutable state of a run, written atomically (temporary
//! file, fsync, rename), so that a resumed run continues bit for bit.
//!
//! Layout (little-endian): magic `MRBLCKP\0`, version u32, then length-prefixed sections of
//! u64/f64/u32 values in a fixed order (see `write`). The colloid's state and the velocity
//! moments are sections of f64 laid out by one table each (`COLLOID_LAYOUT`,
//! `MOMENTS_LAYOUT`) that both `write` and `read` go through. A checkpoint holds no
//! wall-clock time.

use crate::colloid::ColloidState;
use crate::sim::{Moments, Simulation};
use nalgebra::{Quaternion, UnitQuaternion};
use std::io::Write;
use std::path::Path;

/// File name of the checkpoint in a run directory.
pub const CHECKPOINT_FILE: &str = "checkpoint.bin";
const MAGIC: [u8; 8] = *b"MRBLCKP\0";
const VERSION: u32 = 1;

/// Run bookkeeping stored beside the state.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RunState {
    pub frames_written: u64,
    pub snapshots_written: u64,
    pub momentum_max: f64,
    /// Block accumulators: (block, sum, count, means) for solvent, translational, rotational T.
    pub blocks: Vec<(u64, f64, u64, Vec<f64>)>,
}

/// One field of a struct stored as consecutive f64 slots of a checkpoint section.
struct Field<T> {
    /// Name (for error messages).
    name: &'static str,
    /// Number of f64 slots.
    width: usize,
    /// Appends the field's slots.
    put: fn(&T, &mut Vec<f64>),
    /// Restores the field from its `width` slots.
    take: fn(&mut T, &[f64]),
}

fn three(w: &[f64]) -> [f64; 3] {
    [w[0], w[1], w[2]]
}

/// The colloid's state in checkpoint order. The image counts are stored as f64, exact for
/// |image| ≤ 2⁵³ (a colloid crossing the box once per step would need 9 × 10¹⁵ steps to leave
/// that range).
const COLLOID_LAYOUT: &[Field<ColloidState>] = &[
    Field {
        name: "position",
        width: 3,
        put: |c, v| v.extend_from_slice(&c.position),
        take: |c, w| c.position = three(w),
    },
    Field {
        name: "image",
        width: 3,
        put: |c, v| v.extend(c.image.map(|i| i as f64)),
        take: |c, w| c.image = three(w).map(|x| x as i64),
    },
    Field {
        name: "velocity",
        width: 3,
        put: |c, v| v.extend_from_slice(&c.velocity),
        take: |c, w| c.velocity = three(w),
    },
    Field {
        name: "omega",
        width: 3,
        put: |c, v| v.extend_from_slice(&c.omega),
        take: |c, w| c.omega = three(w),
    },
    Field {
        name: "orientation (w, i, j, k)",
        width: 4,
        put: |c, v| {
            let q = c.orientation.quaternion();
            v.extend_from_slice(&[q.w, q.i, q.j, q.k]);
        },
        take: |c, w| {
            c.orientation = UnitQuaternion::new_unchecked(Quaternion::new(w[0], w[1], w[2], w[3]))
        },
    },
    Field {
        name: "rotation_vector",
        width: 3,
        put: |c, v| v.extend_from_slice(&c.rotation_vector),
        take: |c, w| c.rotation_vector = three(w),
    },
    Field {
        name: "force",
        width: 3,
        put: |c, v| v.extend_from_slice(&c.force),
        take: |c, w| c.force = three(w),
    },
    Field {
        name: "torque",
        width: 3,
        put: |c, v| v.extend_from_slice(&c.torque),
        take: |c, w| c.torque = three(w),
    },
];

/// The velocity moments of the last full step, in checkpoint order.
const MOMENTS_LAYOUT: &[Field<Moments>] = &[
    Field {
        name: "momentum",
        width: 3,
        put: |m, v| v.extend_from_slice(&m.momentum),
        take: |m, w| m.momentum = three(w),
    },
    Field {
        name: "kinetic",
        width: 6,
        put: |m, v| v.extend_from_slice(&m.kinetic),
        take: |m, w| m.kinetic = [w[0], w[1], w[2], w[3], w[4], w[5]],
    },
    Field {
        name: "max_v2",
        width: 1,
        put: |m, v| v.push(m.max_v2),
        take: |m, w| m.max_v2 = w[0],
    },
];

/// Total slots of a layout.
fn width<T>(layout: &[Field<T>]) -> usize {
    layout.iter().map(|f| f.width).sum()
}

/// The slots of `t` in layout order.
fn pack<T>(layout: &[Field<T>], t: &T) -> Vec<f64> {
    let mut v = Vec::with_capacity(width(layout));
    for f in layout {
        (f.put)(t, &mut v);
    }
    v
}

/// Restores `t` from the slots of [`pack`].
///
/// # Errors
/// The number of slots is not the layout's (names the fields expected).
fn unpack<T>(layout: &[Field<T>], t: &mut T, v: &[f64]) -> Result<(), String> {
    if v.len() != width(layout) {
        let fields: Vec<String> = layout
            .iter()
            .map(|f| format!("{} {}", f.name, f.width))
            .collect();
        return Err(format!(
            "{} values where {} are expected ({})",
            v.len(),
            width(layout),
            fields.join(", ")
        ));
    }
    let mut at = 0;
    for f in layout {
        (f.take)(t, &v[at..at + f.width]);
        at += f.width;
    }
    Ok(())
}

struct Out(Vec<u8>);
impl Out {
    fn u64(&mut self, v: u64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn f64(&mut self, v: f64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn f64s(&mut self, v: &[f64]) {
        self.u64(v.len() as u64);
        for x in v {
            self.f64(*x);
        }
    }
}

struct In<'a> {
    b: &'a [u8],
    at: usize,
    name: String,
}
impl In<'_> {
    fn take(&mut self, n: usize) -> Result<&[u8], String> {
        if self.at + n > self.b.len() {
            return Err(format!(
                "{}: checkpoint is cut short or corrupt (at byte {})",
                self.name, self.at
            ));
        }
        let s = &self.b[self.at..self.at + n];
        self.at += n;
        Ok(s)
    }
    fn u64(&mut self) -> Result<u64, String> {
        Ok(u64::from_le_bytes(self.take(8)?.try_into().unwrap()))
    }
    fn f64(&mut self) -> Result<f64, String> {
        Ok(f64::from_le_bytes(self.take(8)?.try_into().unwrap()))
    }
    fn len(&mut self, max: u64) -> Result<usize, String> {
        let n = self.u64()?;
        if n > max {
            return Err(format!(
                "{}: corrupt checkpoint (a length of {n} where at most {max} fit)",
                self.name
            ));
        }
        Ok(n as usize)
    }
    fn f64s(&mut self, max: u64) -> Result<Vec<f64>, String> {
        let n = self.len(max)?;
        (0..n).map(|_| self.f64()).collect()
    }
}

/// Writes the checkpoint atomically.
///
/// # Errors
/// A file error, naming the file.
pub fn write(dir: &Path, sim: &Simulation, st: &RunState) -> Result<(), String> {
    let mut o = Out(Vec::with_capacity(80 * sim.n_solvent() + 4096));
    o.0.extend_from_slice(&MAGIC);
    o.0.extend_from_slice(&VERSION.to_le_bytes());
    o.u64(sim.step);
    for a in [
        &sim.x, &sim.y, &sim.z, &sim.vx, &sim.vy, &sim.vz, &sim.fx, &sim.fy, &sim.fz,
    ] {
        o.f64s(a);
    }
    o.u64(sim.id.len() as u64);
    for i in &sim.id {
        o.0.extend_from_slice(&i.to_le_bytes());
    }
    // The number of colloids, then each colloid's state (0 or 1 in files of a single colloid).
    o.u64(sim.colloids.len() as u64);
    for c in &sim.colloids {
        o.f64s(&pack(COLLOID_LAYOUT, c));
    }
    o.f64s(&sim.virial);
    o.f64s(&pack(MOMENTS_LAYOUT, &sim.moments));
    o.u64(st.frames_written);
    o.u64(st.snapshots_written);
    o.f64(st.momentum_max);
    o.u64(st.blocks.len() as u64);
    for (b, s, c, means) in &st.blocks {
        o.u64(*b);
        o.f64(*s);
        o.u64(*c);
        o.f64s(means);
    }
    let path = dir.join(CHECKPOINT_FILE);
    let tmp = dir.join(format!("{CHECKPOINT_FILE}.tmp"));
    let e = |e: std::io::Error| format!("{}: cannot write checkpoint: {e}", tmp.display());
    let mut f = std::fs::File::create(&tmp).map_err(e)?;
    f.write_all(&o.0).map_err(e)?;
    f.sync_all().map_err(e)?;
    drop(f);
    std::fs::rename(&tmp, &path)
        .map_err(|e| format!("{}: cannot write checkpoint: {e}", path.display()))?;
    Ok(())
}

/// Restores the state saved by [`write`] into a simulation built from the same scene.
///
/// # Errors
/// Missing, corrupt or mismatched checkpoint (one line naming the file).
pub fn read(dir: &Path, sim: &mut Simulation) -> Result<RunState, String> {
    let path = dir.join(CHECKPOINT_FILE);
    let name = path.display().to_string();
    let b = std::fs::read(&path).map_err(|e| format!("{name}: cannot read checkpoint: {e}"))?;
    if b.len() < 12 || b[..8] != MAGIC {
        return Err(format!("{name}: not a marble checkpoint"));
    }
    let version = u32::from_le_bytes(b[8..12].try_into().unwrap());
    if version != VERSION {
        return Err(format!(
            "{name}: checkpoint version {version} is not supported (this marble reads {VERSION})"
        ));
    }
    let max = (b.len() / 8) as u64;
    let mut r = In {
        b: &b,
        at: 12,
        name: name.clone(),
    };
    let step = r.u64()?;
    let n = sim.n_solvent();
    let mut arrays = Vec::new();
    for _ in 0..9 {
        let a = r.f64s(max)?;
        if a.len() != n {
            return Err(format!(
                "{name}: checkpoint holds {} beads, the scene {n}",
                a.len()
            ));
        }
        arrays.push(a);
    }
    let nid = r.len(max)?;
    if nid != n {
        return Err(format!(
            "{name}: checkpoint holds {nid} ids, the scene {n} beads"
        ));
    }
    let ids: Vec<u32> = r
        .take(4 * nid)?
        .chunks_exact(4)
        .map(|c| u32::from_le_bytes(c.try_into().unwrap()))
        .collect();
    let n_colloids = r.u64()?;
    if n_colloids != sim.colloids.len() as u64 {
        return Err(format!(
            "{name}: checkpoint holds {n_colloids} colloids, the scene {} (colloid.enabled, colloid.lattice)",
            sim.colloids.len()
        ));
    }
    let mut colloids = Vec::with_capacity(sim.colloids.len());
    for c in &sim.colloids {
        let mut c = c.clone();
        let v = r.f64s(width(COLLOID_LAYOUT) as u64)?;
        unpack(COLLOID_LAYOUT, &mut c, &v)
            .map_err(|e| format!("{name}: corrupt colloid state: {e}"))?;
        colloids.push(c);
    }
    let vir = r.f64s(6)?;
    let mut moments = Moments::default();
    let mv = r.f64s(width(MOMENTS_LAYOUT) as u64)?;
    if vir.len() != 6 {
        return Err(format!("{name}: corrupt checkpoint tail (virial)"));
    }
    unpack(MOMENTS_LAYOUT, &mut moments, &mv)
        .map_err(|e| format!("{name}: corrupt checkpoint tail (moments): {e}"))?;
    let mut st = RunState {
        frames_written: r.u64()?,
        snapshots_written: r.u64()?,
        momentum_max: r.f64()?,
        blocks: Vec::new(),
    };
    let nb = r.len(16)?;
    for _ in 0..nb {
        let blk = r.u64()?;
        let s = r.f64()?;
        let c = r.u64()?;
        st.blocks.push((blk, s, c, r.f64s(max)?));
    }
    let mut it = arrays.into_iter();
    sim.x = it.next().unwrap();
    sim.y = it.next().unwrap();
    sim.z = it.next().unwrap();
    sim.vx = it.next().unwrap();
    sim.vy = it.next().unwrap();
    sim.vz = it.next().unwrap();
    sim.fx = it.next().unwrap();
    sim.fy = it.next().unwrap();
    sim.fz = it.next().unwrap();
    sim.id = ids;
    sim.step = step;
    sim.virial = [vir[0], vir[1], vir[2], vir[3], vir[4], vir[5]];
    sim.moments = moments;
    sim.colloids = colloids;
    sim.rebuild_cells();
    Ok(st)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::Scene;

    fn scene() -> Scene {
        Scene::builtin()
            .with_overrides(&["box.length=10.5".into()])
            .unwrap()
    }

    /// Bit patterns of every field of a colloid state. The destructuring is exhaustive, so a
    /// field added to `ColloidState` does not compile here until the test (and the layout) has
    /// it.
    fn bits(c: &ColloidState) -> Vec<u64> {
        let ColloidState {
            position,
            image,
            velocity,
            omega,
            orientation,
            rotation_vector,
            force,
            torque,
        } = c;
        let q = orientation.quaternion();
        let mut out: Vec<u64> = image.iter().map(|i| *i as u64).collect();
        for v in [position, velocity, omega, rotation_vector, force, torque] {
            out.extend(v.iter().map(|x| x.to_bits()));
        }
        out.extend([q.w, q.i, q.j, q.k].map(f64::to_bits));
        out
    }

    /// Write → read restores every colloid field and the velocity moments bit for bit, with
    /// values that a lossy layout would change: image counts of ±10¹² and ±2⁵³, −0, a
    /// subnormal, a quaternion that is not normalised.
    #[test]
    fn checkpoint_round_trip_restores_every_colloid_field_bit_exactly() {
        let sc = scene();
        let mut sim = Simulation::new(&sc).unwrap();
        let c = &mut sim.colloids[0];
        c.position = [1.0 / 3.0, -0.0, 10.499_999_999_999_998];
        c.image = [1_000_000_000_000, -(1 << 53), 1 << 53];
        c.velocity = [f64::MIN_POSITIVE / 8.0, -1e-300, 0.1];
        c.omega = [0.7, -0.2, 3e-17];
        c.orientation =
            UnitQuaternion::new_unchecked(Quaternion::new(0.9, -0.3, 0.2, 0.1 + f64::EPSILON));
        c.rotation_vector = [12.5, -7.25, 1e10];
        c.force = [f64::MAX, -5.5, 2.0];
        c.torque = [-1.0 / 7.0, 0.0, 9.75];
        sim.moments.max_v2 = 1.0 / 9.0;
        let dir = std::env::temp_dir().join(format!("marble-ckpt-unit-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let st = RunState {
            frames_written: 17,
            snapshots_written: 2,
            momentum_max: 1e-13,
            blocks: vec![(4, 1.5, 3, vec![0.25, 0.5])],
        };
        write(&dir, &sim, &st).unwrap();
        let mut back = Simulation::new(&sc).unwrap();
        assert_ne!(bits(&back.colloids[0]), bits(&sim.colloids[0]));
        let st_back = read(&dir, &mut back).unwrap();
        assert_eq!(bits(&back.colloids[0]), bits(&sim.colloids[0]));
        let m = |s: &Simulation| {
            let Moments {
                momentum,
                kinetic,
                max_v2,
            } = s.moments;
            let mut v: Vec<u64> = momentum
                .iter()
                .chain(&kinetic)
                .map(|x| x.to_bits())
                .collect();
            v.push(max_v2.to_bits());
            v
        };
        assert_eq!(m(&back), m(&sim));
        assert_eq!(st_back, st);
        assert_eq!(back.step, sim.step);
        assert!(back.x == sim.x && back.vz == sim.vz && back.id == sim.id);
        // The colloid section is the 25 slots of format version 1.
        assert_eq!(width(COLLOID_LAYOUT), 25);
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// A colloid section of the wrong length is refused with a line naming the fields.
    #[test]
    fn a_short_colloid_section_is_refused() {
        let mut c = ColloidState::at_centre([10.0; 3]);
        let e = unpack(COLLOID_LAYOUT, &mut c, &[0.0; 24]).unwrap_err();
        assert_eq!(
            e,
            "24 values where 25 are expected (position 3, image 3, velocity 3, omega 3, orientation (w, i, j, k) 4, rotation_vector 3, force 3, torque 3)"
        );
    }
}
