//! The marble trajectory format, versions 1 and 2 (spec: `docs/trajectory-format.md`; version
//! 2 only for runs with several colloids).
//!
//! Two files per run, same layout: `frames.mtrj` (one small record per `output.every` steps)
//! and `snapshots.mtrj` (the whole solvent, only when `output.snapshot_every` > 0).
//!
//! ```text
//! offset size  field
//!  0     8     magic: b"MRBLTRJ\0" (frames) or b"MRBLSNP\0" (snapshots)
//!  8     4     version u32 = 1 (2: several colloids)
//! 12     4     header_bytes u32: total header length, a multiple of 8
//! 16     4     record_bytes u32: size of every record
//! 20     4     n_fields u32 (frames: record_bytes = 8 n_fields)
//! 24     8     n_solvent u64
//! 32     4     flags u32: bit 0 = a colloid is present
//! 36     4     fields_len u32: bytes of the field-name list
//! 40     4     scene_len u32: bytes of the resolved scene (TOML, UTF-8)
//! 44     4     reserved (0); version 2: n_colloids
//! 48     ...   field names, comma separated; then the scene TOML; zero padding to header_bytes
//! header_bytes + k·record_bytes: record k
//! ```
//! All numbers little-endian. A frames record is `n_fields` 8-byte slots: slot 0 is the step
//! (u64), every other slot an f64. The fields are [`SOLVENT_LAYOUT`] and, with a colloid,
//! [`COLLOID_LAYOUT`]: the writer encodes a [`FrameSample`] by these tables and the reader
//! types the slots by them. Records are appended whole and never rewritten, so a run that
//! is killed leaves a readable prefix; a reader ignores a trailing partial record and says so.
//! Nothing in a file depends on the wall clock, the host or the thread count.

use std::fs::File;
use std::io::{BufWriter, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::mpsc::{sync_channel, SyncSender};
use std::thread::JoinHandle;

/// Magic of the frames file.
pub const FRAMES_MAGIC: [u8; 8] = *b"MRBLTRJ\0";
/// Magic of the snapshots file.
pub const SNAPSHOT_MAGIC: [u8; 8] = *b"MRBLSNP\0";
/// Current format version: 1 for a run with at most one colloid (its files are bit for bit
/// those of version 1), 2 with several colloids (the header's word at offset 44 holds the
/// number of colloids, and the fields of colloids 1, 2, … follow those of version 1).
pub const VERSION: u32 = 2;
/// The format of runs with no colloid or one colloid.
pub const VERSION_ONE_COLLOID: u32 = 1;
/// File name of the frames in a run directory.
pub const FRAMES_FILE: &str = "frames.mtrj";
/// File name of the snapshots in a run directory.
pub const SNAPSHOTS_FILE: &str = "snapshots.mtrj";

/// Largest header a reader accepts (a corrupt header must never cause a huge allocation).
pub const MAX_HEADER_BYTES: u64 = 16 << 20;
/// Largest number of fields in a frame.
pub const MAX_FIELDS: u32 = 4096;

/// The type of an 8-byte slot of a frame record.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SlotType {
    /// An unsigned integer (the step).
    U64,
    /// A float.
    F64,
}

/// What a frame records of the state at one step, gathered by
/// [`crate::sim::Simulation::frame_sample`]. The colloid's part is zero without a colloid (and
/// then not written).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FrameSample {
    /// Global step (equilibration included).
    pub step: u64,
    /// step · dt (τ).
    pub t: f64,
    /// Solvent kinetic temperature (ε).
    pub temperature: f64,
    /// Total momentum, solvent and colloid (mσ/τ).
    pub momentum: [f64; 3],
    /// Pressure tensor (xx, yy, zz, xy, xz, yz) (ε/σ³).
    pub pressure: [f64; 6],
    /// Unwrapped colloid centre (σ).
    pub position: [f64; 3],
    /// Colloid velocity (σ/τ).
    pub velocity: [f64; 3],
    /// Colloid angular velocity (1/τ).
    pub omega: [f64; 3],
    /// Rotation vector ∫ω dt (rad).
    pub rotation_vector: [f64; 3],
    /// Orientation quaternion (w, x, y, z), body → lab.
    pub orientation: [f64; 4],
    /// Total force on the colloid (ε/σ).
    pub force: [f64; 3],
    /// Torque on the colloid (ε).
    pub torque: [f64; 3],
    /// Solvent mean velocity (σ/τ).
    pub solvent_velocity: [f64; 3],
}

/// Where a frame slot's value comes from.
#[derive(Clone, Copy, Debug)]
pub enum Getter {
    /// The step, a u64.
    Step,
    /// A float of the sample.
    F64(fn(&FrameSample) -> f64),
}

/// One field of a frame record: its name in the header, its unit and its value.
#[derive(Clone, Copy, Debug)]
pub struct FrameField {
    pub name: &'static str,
    pub unit: &'static str,
    pub get: Getter,
}

impl FrameField {
    /// The slot's type.
    pub const fn slot_type(&self) -> SlotType {
        match self.get {
            Getter::Step => SlotType::U64,
            Getter::F64(_) => SlotType::F64,
        }
    }

    /// The slot's 8 bytes for a sample.
    pub fn encode(&self, s: &FrameSample) -> [u8; 8] {
        match self.get {
            Getter::Step => s.step.to_le_bytes(),
            Getter::F64(g) => g(s).to_le_bytes(),
        }
    }
}

const fn field(name: &'static str, unit: &'static str, get: fn(&FrameSample) -> f64) -> FrameField {
    FrameField {
        name,
        unit,
        get: Getter::F64(get),
    }
}

/// The fields of every frame, in record order: the one table the writer encodes from, the
/// reader types its slots by and `docs/trajectory-format.md` describes.
pub const SOLVENT_LAYOUT: &[FrameField] = &[
    FrameField {
        name: "step",
        unit: "-",
        get: Getter::Step,
    },
    field("t", "τ", |s| s.t),
    field("temperature", "ε", |s| s.temperature),
    field("px", "mσ/τ", |s| s.momentum[0]),
    field("py", "mσ/τ", |s| s.momentum[1]),
    field("pz", "mσ/τ", |s| s.momentum[2]),
    field("pxx", "ε/σ³", |s| s.pressure[0]),
    field("pyy", "ε/σ³", |s| s.pressure[1]),
    field("pzz", "ε/σ³", |s| s.pressure[2]),
    field("pxy", "ε/σ³", |s| s.pressure[3]),
    field("pxz", "ε/σ³", |s| s.pressure[4]),
    field("pyz", "ε/σ³", |s| s.pressure[5]),
];

/// The fields added after [`SOLVENT_LAYOUT`] when a colloid is present.
pub const COLLOID_LAYOUT: &[FrameField] = &[
    field("x", "σ", |s| s.position[0]),
    field("y", "σ", |s| s.position[1]),
    field("z", "σ", |s| s.position[2]),
    field("vx", "σ/τ", |s| s.velocity[0]),
    field("vy", "σ/τ", |s| s.velocity[1]),
    field("vz", "σ/τ", |s| s.velocity[2]),
    field("wx", "1/τ", |s| s.omega[0]),
    field("wy", "1/τ", |s| s.omega[1]),
    field("wz", "1/τ", |s| s.omega[2]),
    field("rx", "rad", |s| s.rotation_vector[0]),
    field("ry", "rad", |s| s.rotation_vector[1]),
    field("rz", "rad", |s| s.rotation_vector[2]),
    field("qw", "-", |s| s.orientation[0]),
    field("qx", "-", |s| s.orientation[1]),
    field("qy", "-", |s| s.orientation[2]),
    field("qz", "-", |s| s.orientation[3]),
    field("fx", "ε/σ", |s| s.force[0]),
    field("fy", "ε/σ", |s| s.force[1]),
    field("fz", "ε/σ", |s| s.force[2]),
    field("tx", "ε", |s| s.torque[0]),
    field("ty", "ε", |s| s.torque[1]),
    field("tz", "ε", |s| s.torque[2]),
    field("ux", "σ/τ", |s| s.solvent_velocity[0]),
    field("uy", "σ/τ", |s| s.solvent_velocity[1]),
    field("uz", "σ/τ", |s| s.solvent_velocity[2]),
];

const fn names<const N: usize>(layout: &[FrameField]) -> [&'static str; N] {
    let mut out = [""; N];
    let mut i = 0;
    while i < N {
        out[i] = layout[i].name;
        i += 1;
    }
    out
}

/// Names of [`SOLVENT_LAYOUT`].
pub const SOLVENT_FIELDS: &[&str] = &names::<{ SOLVENT_LAYOUT.len() }>(SOLVENT_LAYOUT);
/// Names of [`COLLOID_LAYOUT`].
pub const COLLOID_FIELDS: &[&str] = &names::<{ COLLOID_LAYOUT.len() }>(COLLOID_LAYOUT);

/// The fields recorded for every colloid after the first (with several colloids): the colloid
/// fields of [`COLLOID_LAYOUT`] but the solvent's mean velocity, named `x.k`, `vx.k`, … for
/// colloid k ≥ 1 by [`frame_fields_n`].
pub fn per_colloid_layout() -> &'static [FrameField] {
    &COLLOID_LAYOUT[..COLLOID_LAYOUT.len() - 3]
}

/// The field names of a frame with `n_colloids` colloids: [`frame_fields`], then for colloid
/// k = 1 … n − 1 the names of [`per_colloid_layout`] with the suffix `.k`.
pub fn frame_fields_n(n_colloids: usize) -> Vec<String> {
    let mut f: Vec<String> = frame_fields(n_colloids > 0)
        .iter()
        .map(|s| s.to_string())
        .collect();
    for k in 1..n_colloids {
        f.extend(
            per_colloid_layout()
                .iter()
                .map(|x| format!("{}.{k}", x.name)),
        );
    }
    f
}

/// The fields of a frame, in record order.
pub fn frame_layout(colloid: bool) -> impl Iterator<Item = &'static FrameField> {
    let extra: &[FrameField] = if colloid { COLLOID_LAYOUT } else { &[] };
    SOLVENT_LAYOUT.iter().chain(extra)
}

/// The field names of a frame.
pub fn frame_fields(colloid: bool) -> Vec<&'static str> {
    let mut f = SOLVENT_FIELDS.to_vec();
    if colloid {
        f.extend_from_slice(COLLOID_FIELDS);
    }
    f
}

/// The type of the slot of a named field: from the layout tables; a name they do not know (a
/// field of a later version) is an f64, as the format prescribes for every slot but the step.
pub fn slot_type(name: &str) -> SlotType {
    frame_layout(true)
        .find(|f| f.name == name)
        .map_or(SlotType::F64, FrameField::slot_type)
}

/// Encodes a frame record of a sample: the slots of [`frame_layout`] in order.
pub fn encode_sample(sample: &FrameSample, colloid: bool) -> Vec<u8> {
    let mut b = Vec::with_capacity(8 * (SOLVENT_LAYOUT.len() + COLLOID_LAYOUT.len()));
    for f in frame_layout(colloid) {
        b.extend_from_slice(&f.encode(sample));
    }
    b
}

/// Bytes of a snapshot record before the beads: step (u64), t, colloid x y z (f64).
pub const SNAPSHOT_HEAD_BYTES: u64 = 40;
/// Bytes per bead of a snapshot record: x y z vx vy vz as f32.
pub const SNAPSHOT_BEAD_BYTES: u64 = 24;
/// Most beads whose snapshot record size fits the header's u32 `record_bytes` (178 956 968;
/// a scene asking for snapshots of more is refused).
pub const MAX_SNAPSHOT_BEADS: u64 = (u32::MAX as u64 - SNAPSHOT_HEAD_BYTES) / SNAPSHOT_BEAD_BYTES;

/// Size of a snapshot record of `n_solvent` beads, computed in u64 (no overflow for any
/// `n_solvent`); `None` when it does not fit the u32 `record_bytes` of the header.
pub fn snapshot_record_bytes(n_solvent: u64) -> Option<u32> {
    n_solvent
        .checked_mul(SNAPSHOT_BEAD_BYTES)
        .and_then(|b| b.checked_add(SNAPSHOT_HEAD_BYTES))
        .and_then(|b| u32::try_from(b).ok())
}

/// The decoded header of a trajectory file.
#[derive(Clone, Debug, PartialEq)]
pub struct Header {
    pub magic: [u8; 8],
    pub version: u32,
    pub header_bytes: u32,
    pub record_bytes: u32,
    pub n_fields: u32,
    pub n_solvent: u64,
    pub colloid: bool,
    /// Number of colloids (version 1: 0 or 1, from the flag).
    pub n_colloids: u32,
    pub fields: Vec<String>,
    pub scene: String,
}

impl Header {
    /// A header for a frames file.
    pub fn frames(n_solvent: u64, colloid: bool, scene: &str) -> Header {
        Header::frames_n(n_solvent, colloid as u32, scene)
    }

    /// A header for the frames file of a run with `n_colloids` colloids (version 2 when there
    /// are several).
    pub fn frames_n(n_solvent: u64, n_colloids: u32, scene: &str) -> Header {
        let fields = frame_fields_n(n_colloids as usize);
        let mut h = Header::new(
            FRAMES_MAGIC,
            8 * fields.len() as u32,
            fields,
            n_solvent,
            n_colloids > 0,
            scene,
        );
        h.n_colloids = n_colloids;
        if n_colloids > 1 {
            h.version = VERSION;
        }
        h
    }

    /// A header for a snapshots file: step (u64), t, colloid x y z (f64), then per bead in id
    /// order x y z vx vy vz (f32).
    ///
    /// # Errors
    /// More than [`MAX_SNAPSHOT_BEADS`] beads: the record size does not fit the format.
    pub fn try_snapshots(
        n_solvent: u64,
        colloid: bool,
        scene: &str,
    ) -> Result<Header, FormatError> {
        let record_bytes = snapshot_record_bytes(n_solvent).ok_or_else(|| {
            FormatError(format!(
                "a snapshot of {n_solvent} beads does not fit the trajectory format (at most {MAX_SNAPSHOT_BEADS} beads: the record size is a u32)"
            ))
        })?;
        let fields = ["step", "t", "cx", "cy", "cz", "beads(x;y;z;vx;vy;vz):f32"]
            .map(String::from)
            .to_vec();
        Ok(Header::new(
            SNAPSHOT_MAGIC,
            record_bytes,
            fields,
            n_solvent,
            colloid,
            scene,
        ))
    }

    /// [`Header::try_snapshots`] for a bead count that fits (a validated scene that asks for
    /// snapshots has at most [`MAX_SNAPSHOT_BEADS`]). Above that the header's `record_bytes`
    /// is 0, which every reader refuses, so such a header can never describe a readable file.
    pub fn snapshots(n_solvent: u64, colloid: bool, scene: &str) -> Header {
        Header::try_snapshots(n_solvent, colloid, scene).unwrap_or_else(|_| {
            let mut h = Header::try_snapshots(0, colloid, scene).expect("an empty snapshot fits");
            h.n_solvent = n_solvent;
            h.record_bytes = 0;
            h
        })
    }

    fn new(
        magic: [u8; 8],
        record_bytes: u32,
        fields: Vec<String>,
        n_solvent: u64,
        colloid: bool,
        scene: &str,
    ) -> Header {
        let fl = fields.join(",").len();
        let hb = (48 + fl + scene.len()).div_ceil(8) * 8;
        Header {
            magic,
            version: VERSION_ONE_COLLOID,
            header_bytes: hb as u32,
            record_bytes,
            n_fields: fields.len() as u32,
            n_solvent,
            colloid,
            n_colloids: colloid as u32,
            fields,
            scene: scene.to_string(),
        }
    }

    /// Serialises the header.
    pub fn to_bytes(&self) -> Vec<u8> {
        let names = self.fields.join(",");
        let mut b = Vec::with_capacity(self.header_bytes as usize);
        b.extend_from_slice(&self.magic);
        b.extend_from_slice(&self.version.to_le_bytes());
        b.extend_from_slice(&self.header_bytes.to_le_bytes());
        b.extend_from_slice(&self.record_bytes.to_le_bytes());
        b.extend_from_slice(&self.n_fields.to_le_bytes());
        b.extend_from_slice(&self.n_solvent.to_le_bytes());
        b.extend_from_slice(&(self.colloid as u32).to_le_bytes());
        b.extend_from_slice(&(names.len() as u32).to_le_bytes());
        b.extend_from_slice(&(self.scene.len() as u32).to_le_bytes());
        let word44 = if self.version >= 2 {
            self.n_colloids
        } else {
            0
        };
        b.extend_from_slice(&word44.to_le_bytes());
        b.extend_from_slice(names.as_bytes());
        b.extend_from_slice(self.scene.as_bytes());
        b.resize(self.header_bytes as usize, 0);
        b
    }
}

/// A trajectory file that cannot be read: one line naming the file.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FormatError(pub String);

impl std::fmt::Display for FormatError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}
impl std::error::Error for FormatError {}

fn u32_at(b: &[u8], o: usize) -> u32 {
    u32::from_le_bytes(b[o..o + 4].try_into().unwrap())
}

/// Random-access reader of a trajectory file; never loads the file whole.
pub struct TrajectoryReader {
    path: PathBuf,
    file: File,
    /// The type of each frame slot (from the field names and [`slot_type`]).
    slots: Vec<SlotType>,
    pub header: Header,
    /// Complete records in the file.
    pub n_records: u64,
    /// Bytes after the last complete record (a run killed mid-write); 0 normally.
    pub trailing_bytes: u64,
}

impl TrajectoryReader {
    /// Opens and checks a frames or snapshots file.
    ///
    /// # Errors
    /// Missing file, wrong magic, unknown version, or a header whose sizes do not fit the file.
    pub fn open(path: &Path) -> Result<TrajectoryReader, FormatError> {
        let name = path.display();
        let mut file =
            File::open(path).map_err(|e| FormatError(format!("{name}: cannot open: {e}")))?;
        let len = file
            .metadata()
            .map_err(|e| FormatError(format!("{name}: {e}")))?
            .len();
        let mut fixed = [0u8; 48];
        if len < 48 || file.read_exact(&mut fixed).is_err() {
            return Err(FormatError(format!(
                "{name}: not a marble trajectory (shorter than the 48-byte header)"
            )));
        }
        let magic: [u8; 8] = fixed[0..8].try_into().unwrap();
        if magic != FRAMES_MAGIC && magic != SNAPSHOT_MAGIC {
            return Err(FormatError(format!("{name}: not a marble trajectory (magic {:02x?}, expected \"MRBLTRJ\\0\" or \"MRBLSNP\\0\")", magic)));
        }
        let version = u32_at(&fixed, 8);
        if version != VERSION && version != VERSION_ONE_COLLOID {
            return Err(FormatError(format!("{name}: trajectory format version {version} is not supported (this marble reads versions {VERSION_ONE_COLLOID} and {VERSION})")));
        }
        let header_bytes = u32_at(&fixed, 12);
        let record_bytes = u32_at(&fixed, 16);
        let n_fields = u32_at(&fixed, 20);
        let n_solvent = u64::from_le_bytes(fixed[24..32].try_into().unwrap());
        let flags = u32_at(&fixed, 32);
        let fields_len = u32_at(&fixed, 36) as u64;
        let scene_len = u32_at(&fixed, 40) as u64;
        let corrupt = |what: String| FormatError(format!("{name}: corrupt header: {what}"));
        if (header_bytes as u64) > len
            || (header_bytes as u64) > MAX_HEADER_BYTES
            || !header_bytes.is_multiple_of(8)
            || header_bytes < 48
        {
            return Err(corrupt(format!(
                "header_bytes = {header_bytes} does not fit the file of {len} bytes"
            )));
        }
        if 48 + fields_len + scene_len > header_bytes as u64 {
            return Err(corrupt(format!("fields ({fields_len} B) and scene ({scene_len} B) exceed header_bytes = {header_bytes}")));
        }
        if n_fields == 0 || n_fields > MAX_FIELDS || record_bytes == 0 {
            return Err(corrupt(format!(
                "n_fields = {n_fields}, record_bytes = {record_bytes}"
            )));
        }
        if magic == FRAMES_MAGIC && record_bytes != 8 * n_fields {
            return Err(corrupt(format!(
                "record_bytes = {record_bytes} is not 8 × n_fields = {}",
                8 * n_fields
            )));
        }
        if magic == SNAPSHOT_MAGIC && snapshot_record_bytes(n_solvent) != Some(record_bytes) {
            return Err(corrupt(format!(
                "record_bytes = {record_bytes} does not hold {n_solvent} beads"
            )));
        }
        let mut rest = vec![0u8; (fields_len + scene_len) as usize];
        file.read_exact(&mut rest)
            .map_err(|e| corrupt(e.to_string()))?;
        let fields_txt = std::str::from_utf8(&rest[..fields_len as usize])
            .map_err(|_| corrupt("field names are not UTF-8".into()))?;
        let scene = std::str::from_utf8(&rest[fields_len as usize..])
            .map_err(|_| corrupt("scene is not UTF-8".into()))?;
        let fields: Vec<String> = fields_txt.split(',').map(String::from).collect();
        if fields.len() != n_fields as usize {
            return Err(corrupt(format!(
                "{} field names for n_fields = {n_fields}",
                fields.len()
            )));
        }
        if magic == FRAMES_MAGIC && fields[0] != "step" {
            return Err(corrupt(format!(
                "slot 0 is `{}`, not `step`",
                fields[0].escape_debug()
            )));
        }
        if version >= 2 && (flags & 1 == 0 || u32_at(&fixed, 44) < 2) {
            return Err(corrupt(format!(
                "version {version} with {} colloids (flags {flags}): version 2 is for several colloids",
                u32_at(&fixed, 44)
            )));
        }
        if magic == FRAMES_MAGIC && version >= 2 {
            let want = frame_fields_n(u32_at(&fixed, 44) as usize).len();
            if fields.len() < want {
                return Err(corrupt(format!(
                    "{} fields for {} colloids (at least {want})",
                    fields.len(),
                    u32_at(&fixed, 44)
                )));
            }
        }
        let slots = fields.iter().map(|f| slot_type(f)).collect();
        let body = len - header_bytes as u64;
        Ok(TrajectoryReader {
            path: path.to_path_buf(),
            file,
            slots,
            header: Header {
                magic,
                version,
                header_bytes,
                record_bytes,
                n_fields,
                n_solvent,
                colloid: flags & 1 == 1,
                n_colloids: if version >= 2 {
                    u32_at(&fixed, 44)
                } else {
                    flags & 1
                },
                fields,
                scene: scene.to_string(),
            },
            n_records: body / record_bytes as u64,
            trailing_bytes: body % record_bytes as u64,
        })
    }

    /// Path of the file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Index of a named field in a frame.
    pub fn field(&self, name: &str) -> Option<usize> {
        self.header.fields.iter().position(|f| f == name)
    }

    /// Raw bytes of record k.
    ///
    /// # Errors
    /// k out of range or a read error.
    pub fn record_bytes(&mut self, k: u64) -> Result<Vec<u8>, FormatError> {
        if k >= self.n_records {
            return Err(FormatError(format!(
                "{}: record {k} out of range (the file holds {})",
                self.path.display(),
                self.n_records
            )));
        }
        let rb = self.header.record_bytes as u64;
        self.file
            .seek(SeekFrom::Start(self.header.header_bytes as u64 + k * rb))
            .map_err(|e| FormatError(format!("{}: {e}", self.path.display())))?;
        let mut buf = vec![0u8; rb as usize];
        self.file
            .read_exact(&mut buf)
            .map_err(|e| FormatError(format!("{}: {e}", self.path.display())))?;
        Ok(buf)
    }

    /// Frame k decoded: the step and the f64 fields (slot 0, the step, is also given as f64).
    ///
    /// # Errors
    /// Not a frames file, k out of range.
    pub fn frame(&mut self, k: u64) -> Result<Frame, FormatError> {
        if self.header.magic != FRAMES_MAGIC {
            return Err(FormatError(format!(
                "{}: a snapshots file, not frames",
                self.path.display()
            )));
        }
        let b = self.record_bytes(k)?;
        Ok(decode_frame(&b, &self.slots))
    }

    /// Streams all complete frames from the start (buffered sequential reads).
    ///
    /// # Errors
    /// Not a frames file.
    pub fn frames(&self) -> Result<FrameIter, FormatError> {
        if self.header.magic != FRAMES_MAGIC {
            return Err(FormatError(format!(
                "{}: a snapshots file, not frames",
                self.path.display()
            )));
        }
        let mut f = File::open(&self.path)
            .map_err(|e| FormatError(format!("{}: {e}", self.path.display())))?;
        f.seek(SeekFrom::Start(self.header.header_bytes as u64))
            .map_err(|e| FormatError(e.to_string()))?;
        Ok(FrameIter {
            reader: std::io::BufReader::with_capacity(1 << 16, f),
            record: self.header.record_bytes as usize,
            left: self.n_records,
            slots: self.slots.clone(),
        })
    }

    /// Snapshot k: step, time, colloid centre (unwrapped) and per-bead (position, velocity).
    ///
    /// # Errors
    /// Not a snapshots file, k out of range.
    pub fn snapshot(&mut self, k: u64) -> Result<Snapshot, FormatError> {
        if self.header.magic != SNAPSHOT_MAGIC {
            return Err(FormatError(format!(
                "{}: a frames file, not snapshots",
                self.path.display()
            )));
        }
        let b = self.record_bytes(k)?;
        let f64_at = |o: usize| f64::from_le_bytes(b[o..o + 8].try_into().unwrap());
        let f32_at = |o: usize| f32::from_le_bytes(b[o..o + 4].try_into().unwrap());
        let n = self.header.n_solvent as usize;
        let mut beads = Vec::with_capacity(n);
        for i in 0..n {
            let o = (SNAPSHOT_HEAD_BYTES + SNAPSHOT_BEAD_BYTES * i as u64) as usize;
            beads.push([0, 1, 2, 3, 4, 5].map(|a| f32_at(o + 4 * a)));
        }
        Ok(Snapshot {
            step: u64::from_le_bytes(b[0..8].try_into().unwrap()),
            t: f64_at(8),
            colloid: [f64_at(16), f64_at(24), f64_at(32)],
            beads,
        })
    }
}

/// One decoded frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    pub step: u64,
    /// All slots as f64 (slot 0 is the step converted).
    pub values: Vec<f64>,
}

/// One decoded snapshot.
#[derive(Clone, Debug, PartialEq)]
pub struct Snapshot {
    pub step: u64,
    pub t: f64,
    pub colloid: [f64; 3],
    /// x, y, z (wrapped, σ), vx, vy, vz (σ/τ) per bead in id order.
    pub beads: Vec<[f32; 6]>,
}

/// Decodes a frame record by the types of its slots (slot 0 is the step).
fn decode_frame(b: &[u8], slots: &[SlotType]) -> Frame {
    let word = |c: &[u8]| -> [u8; 8] { c.try_into().expect("chunks of 8 bytes") };
    let values: Vec<f64> = b
        .chunks_exact(8)
        .zip(slots)
        .map(|(c, t)| match t {
            SlotType::U64 => u64::from_le_bytes(word(c)) as f64,
            SlotType::F64 => f64::from_le_bytes(word(c)),
        })
        .collect();
    Frame {
        step: u64::from_le_bytes(word(&b[0..8])),
        values,
    }
}

/// Sequential frame iterator.
pub struct FrameIter {
    reader: std::io::BufReader<File>,
    record: usize,
    left: u64,
    slots: Vec<SlotType>,
}

impl Iterator for FrameIter {
    type Item = Frame;
    fn next(&mut self) -> Option<Frame> {
        if self.left == 0 {
            return None;
        }
        let mut buf = vec![0u8; self.record];
        self.reader.read_exact(&mut buf).ok()?;
        self.left -= 1;
        Some(decode_frame(&buf, &self.slots))
    }
}

/// Encodes a frame from the step and the f64 slots that follow it (the values of
/// [`frame_layout`] after the step, as [`crate::sim::Simulation::frame_values`] gives them);
/// [`encode_sample`] does the same from a [`FrameSample`].
pub fn encode_frame(step: u64, values: &[f64]) -> Vec<u8> {
    let mut b = Vec::with_capacity(8 * (values.len() + 1));
    b.extend_from_slice(&step.to_le_bytes());
    for v in values {
        b.extend_from_slice(&v.to_le_bytes());
    }
    b
}

enum Message {
    Record(usize, Vec<u8>),
    /// Flush every file to the disk and answer with the first write error so far.
    Flush(std::sync::mpsc::SyncSender<Option<String>>),
}

/// The first write error of a writer thread: the file's index and the error.
type WriteFailure = (usize, std::io::Error);

/// Writes records on its own thread, fed through a bounded channel so that the force loop never
/// waits on the disk (unless the disk falls 256 records behind).
pub struct FrameWriter {
    tx: Option<SyncSender<Message>>,
    handle: Option<JoinHandle<Result<(), WriteFailure>>>,
    paths: Vec<PathBuf>,
}

/// "path: write failed: error" for file `k` of `paths`.
fn failure_text(paths: &[PathBuf], (k, e): &WriteFailure) -> String {
    format!(
        "{}: write failed: {e}",
        paths
            .get(*k)
            .map(|p| p.display().to_string())
            .unwrap_or_default()
    )
}

impl FrameWriter {
    /// Creates the files (truncating) and writes their headers. `files[k]` is (path, header,
    /// append): append = true continues an existing file (resume) without rewriting its header.
    ///
    /// # Errors
    /// A file cannot be created or written.
    pub fn create(files: Vec<(PathBuf, Header, bool)>) -> std::io::Result<FrameWriter> {
        let mut outs = Vec::new();
        let mut paths = Vec::new();
        for (p, h, append) in files {
            let f = if append {
                std::fs::OpenOptions::new().append(true).open(&p)?
            } else {
                let mut f = File::create(&p)?;
                f.write_all(&h.to_bytes())?;
                f
            };
            outs.push(BufWriter::with_capacity(1 << 16, f));
            paths.push(p);
        }
        let (tx, rx) = sync_channel::<Message>(256);
        let names = paths.clone();
        let handle = std::thread::Builder::new()
            .name("marble-frames".into())
            .spawn(move || {
                // After the first failure nothing more is written (the failed record may be
                // written in part; a resumed run cuts the files to its checkpoint's count).
                let mut result: Result<(), WriteFailure> = Ok(());
                for m in rx {
                    match m {
                        Message::Record(k, b) => {
                            if result.is_ok() {
                                result = outs[k].write_all(&b).map_err(|e| (k, e));
                            }
                        }
                        Message::Flush(done) => {
                            for (k, o) in outs.iter_mut().enumerate() {
                                if result.is_ok() {
                                    result = o
                                        .flush()
                                        .and_then(|_| o.get_ref().sync_data())
                                        .map_err(|e| (k, e));
                                }
                            }
                            let _ =
                                done.send(result.as_ref().err().map(|f| failure_text(&names, f)));
                        }
                    }
                }
                for (k, o) in outs.iter_mut().enumerate() {
                    if result.is_ok() {
                        result = o.flush().map_err(|e| (k, e));
                    }
                }
                result
            })?;
        Ok(FrameWriter {
            tx: Some(tx),
            handle: Some(handle),
            paths,
        })
    }

    /// Queues a record for file k.
    pub fn write(&self, k: usize, record: Vec<u8>) {
        if let Some(tx) = &self.tx {
            let _ = tx.send(Message::Record(k, record));
        }
    }

    /// Waits until everything queued is on disk (used before a checkpoint).
    ///
    /// # Errors
    /// The first write error of the writer thread so far, naming the file (a checkpoint
    /// written after it would count records that are not in the file).
    pub fn flush(&self) -> Result<(), String> {
        if let Some(tx) = &self.tx {
            let (dtx, drx) = sync_channel(1);
            if tx.send(Message::Flush(dtx)).is_ok() {
                return match drx.recv() {
                    Ok(None) => Ok(()),
                    Ok(Some(e)) => Err(e),
                    Err(_) => Err("the frame writer thread stopped".into()),
                };
            }
            return Err("the frame writer thread stopped".into());
        }
        Ok(())
    }

    /// Flushes and closes the files.
    ///
    /// # Errors
    /// The first write error of the writer thread, naming the file.
    pub fn finish(mut self) -> Result<(), String> {
        self.close()
    }

    fn close(&mut self) -> Result<(), String> {
        drop(self.tx.take());
        if let Some(h) = self.handle.take() {
            match h.join() {
                Ok(Ok(())) => Ok(()),
                Ok(Err(f)) => Err(failure_text(&self.paths, &f)),
                Err(_) => Err("frame writer thread panicked".into()),
            }
        } else {
            Ok(())
        }
    }
}

impl Drop for FrameWriter {
    fn drop(&mut self) {
        let _ = self.close();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A sample whose every frame value is different (so a getter that reads the wrong
    /// quantity cannot go unnoticed).
    fn distinct_sample() -> FrameSample {
        let mut next = 0.0;
        let mut v = || {
            next += 1.25;
            next
        };
        FrameSample {
            step: 123_456_789_012,
            t: v(),
            temperature: v(),
            momentum: [v(), v(), v()],
            pressure: [v(), v(), v(), v(), v(), v()],
            position: [v(), v(), v()],
            velocity: [v(), v(), v()],
            omega: [v(), v(), v()],
            rotation_vector: [v(), v(), v()],
            orientation: [v(), v(), v(), v()],
            force: [v(), v(), v()],
            torque: [v(), v(), v()],
            solvent_velocity: [v(), v(), v()],
        }
    }

    /// A write that fails (a full disk: /dev/full answers every write with ENOSPC, and a sync
    /// with EINVAL) is reported by the next flush, naming the file that failed and not the
    /// first one, and again by finish; a healthy file's flush is Ok.
    #[test]
    fn a_failed_write_is_reported_by_flush_with_its_file() {
        let dir = std::env::temp_dir().join(format!("marble-frames-full-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let good = dir.join("frames.mtrj");
        let full = PathBuf::from("/dev/full");
        if !full.exists() {
            return;
        }
        let h = || Header::frames(5, false, "x = 1");
        let ok = FrameWriter::create(vec![(good.clone(), h(), false)]).unwrap();
        ok.write(0, vec![0u8; 100]);
        assert_eq!(ok.flush(), Ok(()));
        assert_eq!(ok.finish(), Ok(()));
        let w = FrameWriter::create(vec![(good.clone(), h(), false), (full, h(), true)]).unwrap();
        w.write(0, vec![0u8; 100]);
        w.write(1, vec![0u8; 100]);
        let e = w.flush().unwrap_err();
        assert!(e.starts_with("/dev/full: write failed:"), "{e}");
        let e = w.finish().unwrap_err();
        assert!(e.starts_with("/dev/full: write failed:"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// Every field written through the layout table is read back, by name, with its value
    /// (the step exactly as a u64, every other slot bit for bit), with and without a colloid.
    #[test]
    fn every_frame_field_written_is_read_back_by_name() {
        let s = distinct_sample();
        let dir = std::env::temp_dir().join(format!("marble-frames-unit-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        for colloid in [false, true] {
            let path = dir.join(format!("frames-{colloid}.mtrj"));
            let w = FrameWriter::create(vec![(
                path.clone(),
                Header::frames(5, colloid, "x = 1"),
                false,
            )])
            .unwrap();
            w.write(0, encode_sample(&s, colloid));
            w.finish().unwrap();
            let mut r = TrajectoryReader::open(&path).unwrap();
            assert_eq!(r.n_records, 1);
            let frame = r.frame(0).unwrap();
            assert_eq!(frame.step, s.step);
            let layout: Vec<&FrameField> = frame_layout(colloid).collect();
            assert_eq!(r.header.fields.len(), layout.len());
            let mut seen = Vec::new();
            for f in &layout {
                let k = r.field(f.name).unwrap();
                let want = match f.get {
                    Getter::Step => s.step as f64,
                    Getter::F64(g) => g(&s),
                };
                assert_eq!(frame.values[k].to_bits(), want.to_bits(), "{}", f.name);
                assert!(!seen.contains(&want), "{} repeats a value", f.name);
                seen.push(want);
            }
            // Spot checks of the table against the format document.
            let at = |name: &str| frame.values[r.field(name).unwrap()];
            assert_eq!(at("t"), s.t);
            assert_eq!(at("pz"), s.momentum[2]);
            assert_eq!(at("pxz"), s.pressure[4]);
            if colloid {
                assert_eq!(at("y"), s.position[1]);
                assert_eq!(at("qw"), s.orientation[0]);
                assert_eq!(at("tz"), s.torque[2]);
                assert_eq!(at("ux"), s.solvent_velocity[0]);
            }
            // The sequential reader decodes the same.
            assert_eq!(r.frames().unwrap().next().unwrap(), frame);
        }
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// The layout names are the frame's field names, unique.
    #[test]
    fn layout_names_are_the_field_names() {
        let names: Vec<&str> = frame_layout(true).map(|f| f.name).collect();
        assert_eq!(names, frame_fields(true));
        assert_eq!(frame_fields(false), SOLVENT_FIELDS);
        for (k, n) in names.iter().enumerate() {
            assert!(!names[..k].contains(n), "{n} twice");
        }
        assert_eq!(slot_type("step"), SlotType::U64);
        assert_eq!(slot_type("x"), SlotType::F64);
        assert_eq!(slot_type("a-later-field"), SlotType::F64);
    }

    /// The snapshot record size is computed without overflow up to and beyond the format's
    /// limit: the largest bead count fits u32 exactly, one more does not, and the 2e8 beads a
    /// scene allows (which 32-bit arithmetic wrapped to a small size) are refused.
    #[test]
    fn snapshot_record_size_at_the_format_limit() {
        assert_eq!(snapshot_record_bytes(0), Some(40));
        assert_eq!(snapshot_record_bytes(1000), Some(24_040));
        let max = MAX_SNAPSHOT_BEADS;
        assert_eq!(max, 178_956_968);
        let top = snapshot_record_bytes(max).unwrap();
        assert_eq!(top as u64, 40 + 24 * max);
        assert!(u32::MAX - top < 24);
        assert_eq!(snapshot_record_bytes(max + 1), None);
        assert_eq!(snapshot_record_bytes(200_000_000), None);
        assert_eq!(snapshot_record_bytes(u64::MAX), None);
        assert!(
            (max as f64) < crate::scene::MAX_BEADS,
            "the scene check is needed"
        );
        let e = Header::try_snapshots(200_000_000, true, "").unwrap_err().0;
        assert!(e.contains("at most 178956968 beads"), "{e}");
        assert_eq!(Header::snapshots(max, true, "").record_bytes, top);
        assert_eq!(Header::snapshots(max + 1, true, "").record_bytes, 0);
    }
}
