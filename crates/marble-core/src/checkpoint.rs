//! Restart checkpoints: the complete mutable state of a run, written atomically (temporary
//! file, fsync, rename), so that a resumed run continues bit for bit.
//!
//! Layout (little-endian): magic `MRBLCKP\0`, version u32, then length-prefixed sections of
//! u64/f64/u32 values in a fixed order (see `write`). A checkpoint holds no wall-clock time.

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
    match &sim.colloid {
        Some(c) => {
            o.u64(1);
            let q = c.orientation.quaternion();
            let mut v: Vec<f64> = Vec::new();
            v.extend_from_slice(&c.position);
            v.extend(c.image.iter().map(|i| *i as f64));
            v.extend_from_slice(&c.velocity);
            v.extend_from_slice(&c.omega);
            v.extend_from_slice(&[q.w, q.i, q.j, q.k]);
            v.extend_from_slice(&c.rotation_vector);
            v.extend_from_slice(&c.force);
            v.extend_from_slice(&c.torque);
            o.f64s(&v);
        }
        None => o.u64(0),
    }
    o.f64s(&sim.virial);
    let m = &sim.moments;
    let mut mv = m.momentum.to_vec();
    mv.extend_from_slice(&m.kinetic);
    mv.push(m.max_v2);
    o.f64s(&mv);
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
    let has_colloid = r.u64()? == 1;
    if has_colloid != sim.colloid.is_some() {
        return Err(format!(
            "{name}: checkpoint and scene disagree on colloid.enabled"
        ));
    }
    if has_colloid {
        let v = r.f64s(64)?;
        if v.len() != 25 {
            return Err(format!("{name}: corrupt colloid state"));
        }
        let c: &mut ColloidState = sim.colloid.as_mut().unwrap();
        c.position = [v[0], v[1], v[2]];
        c.image = [v[3] as i64, v[4] as i64, v[5] as i64];
        c.velocity = [v[6], v[7], v[8]];
        c.omega = [v[9], v[10], v[11]];
        c.orientation = UnitQuaternion::new_unchecked(Quaternion::new(v[12], v[13], v[14], v[15]));
        c.rotation_vector = [v[16], v[17], v[18]];
        c.force = [v[19], v[20], v[21]];
        c.torque = [v[22], v[23], v[24]];
    }
    let vir = r.f64s(6)?;
    let mv = r.f64s(10)?;
    if vir.len() != 6 || mv.len() != 10 {
        return Err(format!("{name}: corrupt checkpoint tail"));
    }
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
    sim.moments = Moments {
        momentum: [mv[0], mv[1], mv[2]],
        kinetic: [mv[3], mv[4], mv[5], mv[6], mv[7], mv[8]],
        max_v2: mv[9],
    };
    sim.rebuild_cells();
    Ok(st)
}
