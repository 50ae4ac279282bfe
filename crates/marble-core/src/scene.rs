//! Scenes: the TOML description of a run, its keys, defaults, units and validation.
//!
//! One table, [`KEYS`], drives everything: the defaults of the built-in scene, the commented
//! TOML that `marble scene` prints, the type check of every key and the error messages. A scene
//! file is merged over the built-in scene; `--set KEY=VALUE` overrides single keys. Everything
//! is validated before a run starts, and every refusal is one line naming the key, the value and
//! what is allowed.
//!
//! Reading a scene is three passes over the merged table: every key's TOML type is checked
//! against its [`Kind`] (for the error message), the table is deserialised into typed structs
//! (one per TOML table, `deny_unknown_fields`, the choices as enums), and the typed values are
//! checked against each other and resolved into a [`Scene`]. A test keeps [`KEYS`] and the
//! structs in agreement.
//!
//! Units are reduced: σ (length), m (mass), ε (energy), τ = σ√(m/ε) (time).

use serde::{Deserialize, Serialize};
use std::fmt;
use toml::{Table, Value};

/// What a key accepts.
#[derive(Clone, Copy, Debug)]
pub enum Kind {
    /// A finite float (integers are accepted and widened).
    Float,
    /// A whole number ≥ 0.
    Count,
    /// true or false.
    Bool,
    /// One of the listed strings.
    Choice(&'static [&'static str]),
    /// An array of three floats.
    Vec3,
    /// A float, or the string "auto" (derived from other keys).
    FloatOrAuto,
    /// A float, or the string "wca" (2^(1/6) σ).
    FloatOrWca,
    /// A float, or an array of three floats (`box.length`: a cube, or the sides along x, y, z).
    FloatOrVec3,
    /// A whole number ≥ 0, or an array of three (`colloid.lattice`: per side, or per axis).
    CountOrVec3,
}

/// One scene key: dotted path, default (as TOML), unit, kind and a one-line meaning.
#[derive(Clone, Copy, Debug)]
pub struct KeySpec {
    pub path: &'static str,
    pub default: &'static str,
    pub unit: &'static str,
    pub kind: Kind,
    pub doc: &'static str,
}

const fn key(
    path: &'static str,
    default: &'static str,
    unit: &'static str,
    kind: Kind,
    doc: &'static str,
) -> KeySpec {
    KeySpec {
        path,
        default,
        unit,
        kind,
        doc,
    }
}

/// Every scene key with its default (the paper's values, Zhou & Schmid).
pub const KEYS: &[KeySpec] = &[
    key("box.length", "20.0", "σ", Kind::FloatOrVec3, "side L of the periodic cubic box, or [L_x, L_y, L_z] for a box elongated along an axis (e.g. [8.0, 8.0, 40.0] for the shear viscosity at small k); the Hasimoto comparisons of the analysis need a cube"),
    key("run.dt", "0.01", "τ", Kind::Float, "time step"),
    key("run.steps", "20000", "steps", Kind::Count, "production steps (frames and averages)"),
    key("run.equilibration", "1000", "steps", Kind::Count, "steps before production, excluded from frames and averages"),
    key("run.seed", "20150623", "-", Kind::Count, "master seed of all noise (counter-based Philox4x32-10)"),
    key("run.kT", "1.0", "ε", Kind::Float, "temperature k_B T"),
    key("run.integrator", "\"velocity-verlet\"", "-", Kind::Choice(Integrator::NAMES), "velocity-verlet: half-step velocity in the dissipative force, as ESPResSo and LAMMPS; shardlow: Shardlow's S1 splitting, each solvent pair's and each bead-surface pair's dissipation and noise solved implicitly in a sequential sweep (solvent: no temperature drift with dt; colloid surface: exact update with the colloid's M and I, stable at any colloid.gamma·dt), then velocity Verlet for the rest (LJ wall, conservative, external and shear forces); docs/surface-coupling.md"),
    key("solvent.density", "3.0", "σ⁻³", Kind::Float, "number density ρ of solvent beads (bead mass m = 1)"),
    key("solvent.gamma", "5.0", "m/τ", Kind::Float, "DPD friction γ (Eq. 2)"),
    key("solvent.cutoff", "1.0", "σ", Kind::Float, "DPD cutoff r_c (Eq. 3)"),
    key("solvent.conservative", "0.0", "ε/σ", Kind::Float, "Groot-Warren repulsion a (1 - r/r_c); the paper uses none"),
    key("solvent.shear_force", "0.0", "ε/σ", Kind::Float, "amplitude A of a body force A cos(kz) along x on every bead, k = 2π·shear_mode/L_z (viscosity measurement); 0 = none"),
    key("solvent.shear_mode", "1", "-", Kind::Count, "mode n ≥ 1 of the shear body force: wavenumber k = 2πn/L_z"),
    key("solvent.shear_colloids", "false", "-", Kind::Bool, "true: the shear's force acts per unit mass on the colloids too, A·M cos(kz) on a colloid of mass M at height z (a sheared suspension, marble viscosity with colloids); false: on the beads only"),
    key("colloid.enabled", "true", "-", Kind::Bool, "false: pure solvent, no colloid cost at all"),
    key("colloid.radius", "3.0", "σ", Kind::Float, "R: distance from the centre O to the surface point A"),
    key("colloid.mass", "\"auto\"", "m", Kind::FloatOrAuto, "M; \"auto\" = ρ(4π/3)R³ (density-matched, 339.29 for R = 3)"),
    key("colloid.inertia", "\"auto\"", "mσ²", Kind::FloatOrAuto, "I; \"auto\" = (2/5)MR² (solid sphere)"),
    key("colloid.gamma", "5.0", "m/τ", Kind::Float, "surface friction γ: 0 = full slip, ≳ 20 practically no slip"),
    key("colloid.coupling", "\"tunable-slip\"", "-", Kind::Choice(Coupling::NAMES), "surface force: tunable-slip (Eqs. 12-13), transverse (10-11), central (8-9)"),
    key("colloid.weight", "\"squared\"", "-", Kind::Choice(Weight::NAMES), "surface weight w(r_iA): squared (1 - r/r_c)² of Eq. 3, or linear (1 - r/r_c) of ESPResSo's planar code"),
    key("colloid.coupling_cutoff", "1.0", "σ", Kind::Float, "range r_c of the surface coupling, measured from the surface"),
    key("colloid.torque_arm", "\"surface\"", "-", Kind::Choice(TorqueArm::NAMES), "lever arm of the torque: surface (r_A - r_O, Eq. 15) or bead (r_i - r_O, conserves angular momentum)"),
    key("colloid.external_force", "[0.0, 0.0, 0.0]", "ε/σ", Kind::Vec3, "constant force on each colloid; -N_c F/N_s on every bead balances it (N_c colloids, N_s beads)"),
    key("colloid.lattice", "1", "-", Kind::CountOrVec3, "n: n³ identical colloids on a simple-cubic lattice of a cubic box, centres at ((i + ½)L/n, (j + ½)L/n, (k + ½)L/n); [n_x, n_y, n_z]: n_x n_y n_z colloids at ((i + ½)L_x/n_x, (j + ½)L_y/n_y, (k + ½)L_z/n_z), in any box (e.g. [1, 1, 4] in an a × a × 4a box: a simple-cubic lattice of spacing a); 1 = one colloid at the box centre"),
    key("colloid.random", "0", "-", Kind::Count, "N > 0: N identical colloids at random positions (drawn from run.seed, surfaces at least colloid.contact.sigma apart), instead of the lattice; 0 = the lattice"),
    key("colloid.tether", "0.0", "ε/σ²", Kind::Float, "k > 0 with two or more colloids: holds each colloid at its initial site relative to the others, the force −k(e_k − ⟨e⟩) on colloid k with e_k = r_k − r₀ − (s_k − s₀) (minimum image) and s the initial sites; the forces sum to zero, so the colloids' mean drifts freely while their arrangement (a lattice) stays; 0 = none"),
    key("colloid.pair_spring", "0.0", "ε/σ²", Kind::Float, "k > 0 with exactly two colloids: a spring U = ½k|r₁ - r₀ - d₀|² on their separation vector (minimum image), d₀ the initial one, holds the pair at its separation and orientation; internal, so the pair's mean drift under equal forces is its mobility (b₁₁ + b₁₂)F; 0 = none"),
    key("colloid.lj.epsilon", "1.0", "ε", Kind::Float, "ε of the shifted LJ repulsion (Eq. 5)"),
    key("colloid.lj.sigma", "1.0", "σ", Kind::Float, "σ of the shifted LJ repulsion (Eq. 5)"),
    key("colloid.lj.offset", "2.0", "σ", Kind::Float, "r₀ of Eq. 5: a bead at r ≤ r₀ is a fatal overlap"),
    key("colloid.lj.cutoff", "1.0", "σ", Kind::FloatOrWca, "cutoff of r - r₀; 1.0 as printed (force jumps by 24 ε/σ), \"wca\" = 2^(1/6) σ (continuous)"),
    key("colloid.contact.epsilon", "1.0", "ε", Kind::Float, "colloid-colloid repulsion (several colloids only): WCA of the surface gap, U = 4ε[(σ/s)¹² - (σ/s)⁶ + ¼] for s = r - R_i - R_j + 2^(1/6)σ < 2^(1/6)σ, i.e. from surface contact inwards"),
    key("colloid.contact.sigma", "1.0", "σ", Kind::Float, "σ of the colloid-colloid repulsion: it diverges when two surfaces overlap by 2^(1/6)σ"),
    key("output.every", "10", "steps", Kind::Count, "steps between frames"),
    key("output.snapshot_every", "0", "steps", Kind::Count, "steps between full solvent snapshots; 0 = none"),
    key("output.checkpoint_every", "0", "steps", Kind::Count, "steps between restart checkpoints; 0 = only at the end"),
];

/// A refused scene: one line naming the key, the value and what is allowed.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SceneError(pub String);

impl fmt::Display for SceneError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for SceneError {}

fn err<T>(msg: String) -> Result<T, SceneError> {
    Err(SceneError(msg))
}

/// Defines a scene choice: the enum, its one name table (`NAMES`, [`name`](Coupling::name),
/// `FromStr`, `Display`) and serde through that table, so the spelling of every choice lives in
/// one place.
macro_rules! choice {
    ($(#[$meta:meta])* $vis:vis enum $ty:ident { $($(#[$vmeta:meta])* $variant:ident = $text:literal,)+ }) => {
        $(#[$meta])*
        #[derive(Clone, Copy, Debug, PartialEq, Eq)]
        $vis enum $ty {
            $($(#[$vmeta])* $variant,)+
        }

        impl $ty {
            /// The scene names of the variants, in declaration order.
            pub const NAMES: &'static [&'static str] = &[$($text),+];

            /// The variant's name in a scene file.
            pub fn name(&self) -> &'static str {
                match self {
                    $($ty::$variant => $text,)+
                }
            }
        }

        impl std::str::FromStr for $ty {
            type Err = SceneError;

            /// The variant named `s`; the error names the value and the allowed names.
            fn from_str(s: &str) -> Result<$ty, SceneError> {
                match s {
                    $($text => Ok($ty::$variant),)+
                    _ => err(format!("\"{s}\": must be one of {}", quote_list($ty::NAMES))),
                }
            }
        }

        impl fmt::Display for $ty {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str(self.name())
            }
        }

        impl Serialize for $ty {
            fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
                s.serialize_str(self.name())
            }
        }

        impl<'de> Deserialize<'de> for $ty {
            fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<$ty, D::Error> {
                let s = String::deserialize(d)?;
                s.parse().map_err(|e: SceneError| serde::de::Error::custom(e.0))
            }
        }
    };
}

choice! {
    /// Surface coupling of the colloid (paper Eqs. 8–13).
    pub enum Coupling {
        /// Eqs. 12–13: friction on the full relative velocity, three-component noise.
        TunableSlip = "tunable-slip",
        /// Eqs. 10–11: friction and noise projected perpendicular to r̂_iA.
        Transverse = "transverse",
        /// Eqs. 8–9: traditional DPD along r̂_iA.
        Central = "central",
    }
}

choice! {
    /// Weight of the surface coupling as a function of the distance from the surface.
    pub enum Weight {
        /// (1 − r/r_c)², Eq. 3.
        Squared = "squared",
        /// 1 − r/r_c, ESPResSo's planar tunable-slip code.
        Linear = "linear",
    }
}

choice! {
    /// Lever arm of the surface torque.
    pub enum TorqueArm {
        /// r_A − r_O (paper Eq. 15): |arm| = R.
        Surface = "surface",
        /// r_i − r_O: total angular momentum is conserved exactly.
        Bead = "bead",
    }
}

choice! {
    /// Time integrator.
    pub enum Integrator {
        /// Velocity Verlet with the dissipative force at the half-step velocity (Groot–Warren λ = ½).
        VelocityVerlet = "velocity-verlet",
        /// Shardlow splitting (S1): a sweep over all pairs in which each pair's dissipative and
        /// random forces are integrated over Δt by the implicit midpoint rule (an Ornstein–Uhlenbeck
        /// step of the pair's relative velocity along r̂_ij that keeps its variance exact), then
        /// velocity Verlet for the conservative and colloid forces.
        Shardlow = "shardlow",
    }
}

choice! {
    /// The word "auto" where a number may be derived from other keys.
    enum AutoWord {
        Auto = "auto",
    }
}

choice! {
    /// The word "wca" for the LJ cutoff 2^(1/6) σ.
    enum WcaWord {
        Wca = "wca",
    }
}

/// `colloid.mass` and `colloid.inertia`: a number, or "auto" (derived).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
enum OrAuto {
    Auto(AutoWord),
    Value(f64),
}

/// `colloid.lj.cutoff`: a length, or "wca" (2^(1/6) σ).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
enum LjCutoff {
    Wca(WcaWord),
    Value(f64),
}

/// The scene file's tables as typed structs (field names are the TOML keys of [`KEYS`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct SceneFile {
    #[serde(rename = "box")]
    box_: BoxTable,
    run: RunTable,
    solvent: SolventTable,
    colloid: ColloidTable,
    output: OutputTable,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    colloids: Vec<ColloidEntryTable>,
}

/// One `[[colloids]]` entry: a centre, and any of [`COLLOIDS_KEYS`] (else `[colloid]`'s).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct ColloidEntryTable {
    position: [f64; 3],
    radius: Option<f64>,
    mass: Option<OrAuto>,
    inertia: Option<OrAuto>,
    gamma: Option<f64>,
    coupling: Option<Coupling>,
    weight: Option<Weight>,
    coupling_cutoff: Option<f64>,
    torque_arm: Option<TorqueArm>,
    external_force: Option<[f64; 3]>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct BoxTable {
    length: BoxLength,
}

/// `colloid.lattice`: colloids per side (n³), or per axis.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
enum LatticeCounts {
    Side(u64),
    Axes([u64; 3]),
}

impl LatticeCounts {
    fn axes(self) -> [u64; 3] {
        match self {
            LatticeCounts::Side(n) => [n; 3],
            LatticeCounts::Axes(a) => a,
        }
    }

    /// As the scene gave it: `n` or `[n_x, n_y, n_z]`.
    fn shown(self) -> String {
        match self {
            LatticeCounts::Side(n) => n.to_string(),
            LatticeCounts::Axes([a, b, c]) => format!("[{a}, {b}, {c}]"),
        }
    }
}

/// `box.length`: one side (a cube), or the three sides.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
enum BoxLength {
    Cube(f64),
    Sides([f64; 3]),
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RunTable {
    dt: f64,
    steps: u64,
    equilibration: u64,
    seed: u64,
    #[serde(rename = "kT")]
    kt: f64,
    integrator: Integrator,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct SolventTable {
    density: f64,
    gamma: f64,
    cutoff: f64,
    conservative: f64,
    shear_force: f64,
    shear_mode: u64,
    shear_colloids: bool,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct ColloidTable {
    enabled: bool,
    radius: f64,
    mass: OrAuto,
    inertia: OrAuto,
    gamma: f64,
    coupling: Coupling,
    weight: Weight,
    coupling_cutoff: f64,
    torque_arm: TorqueArm,
    external_force: [f64; 3],
    lj: LjTable,
    lattice: LatticeCounts,
    random: u64,
    pair_spring: f64,
    tether: f64,
    contact: ContactTable,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct ContactTable {
    epsilon: f64,
    sigma: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct LjTable {
    epsilon: f64,
    sigma: f64,
    offset: f64,
    cutoff: LjCutoff,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct OutputTable {
    every: u64,
    snapshot_every: u64,
    checkpoint_every: u64,
}

impl SceneFile {
    /// Deserialises a merged table whose keys and types [`check_kind`] has accepted.
    fn from_table(table: &Table) -> Result<SceneFile, SceneError> {
        Value::Table(table.clone())
            .try_into()
            .map_err(|e: toml::de::Error| {
                let msg = e.message().split_whitespace().collect::<Vec<_>>().join(" ");
                SceneError(format!("scene: {msg}"))
            })
    }
}

/// The colloid's parameters, resolved.
#[derive(Clone, Debug, PartialEq)]
pub struct ColloidSpec {
    pub radius: f64,
    pub mass: f64,
    pub inertia: f64,
    pub gamma: f64,
    pub coupling: Coupling,
    pub weight: Weight,
    pub coupling_cutoff: f64,
    pub torque_arm: TorqueArm,
    pub external_force: [f64; 3],
    pub lj_epsilon: f64,
    pub lj_sigma: f64,
    pub lj_offset: f64,
    pub lj_cutoff: f64,
}

impl ColloidSpec {
    /// Largest centre–bead distance at which any colloid force acts.
    pub fn range(&self) -> f64 {
        (self.radius + self.coupling_cutoff).max(self.lj_offset + self.lj_cutoff)
    }
}

/// One colloid of a `[[colloids]]` list: its own parameters and its initial centre.
#[derive(Clone, Debug, PartialEq)]
pub struct ColloidEntry {
    pub spec: ColloidSpec,
    /// Initial centre (σ), inside the box [0, L)³.
    pub position: [f64; 3],
}

/// The keys of a `[[colloids]]` entry: `position` (required) and the `colloid.*` keys it may
/// set for itself (the rest of `[colloid]`, the LJ wall and the contact, is shared; the LJ
/// wall's hard core r₀ moves with the entry's radius, r₀ = R + colloid.lj.offset −
/// colloid.radius, so the wall sits where it sits on the `[colloid]` sphere).
pub const COLLOIDS_KEYS: &[&str] = &[
    "position",
    "radius",
    "mass",
    "inertia",
    "gamma",
    "coupling",
    "weight",
    "coupling_cutoff",
    "torque_arm",
    "external_force",
];

/// A validated scene: everything a run needs, in reduced units.
#[derive(Clone, Debug, PartialEq)]
pub struct Scene {
    /// The box's sides L_x, L_y, L_z (σ); equal for the usual cube ([`Scene::cubic_length`]).
    pub box_lengths: [f64; 3],
    pub dt: f64,
    pub steps: u64,
    pub equilibration: u64,
    pub seed: u64,
    pub kt: f64,
    pub integrator: Integrator,
    pub density: f64,
    pub solvent_gamma: f64,
    pub cutoff: f64,
    pub conservative: f64,
    /// Amplitude of the sinusoidal shear body force (ε/σ); 0 = none.
    pub shear_force: f64,
    /// Mode n ≥ 1 of the shear body force (wavenumber 2πn/L).
    pub shear_mode: u64,
    /// Whether the shear force acts on the colloids too (A M cos kz; `solvent.shear_colloids`).
    pub shear_colloids: bool,
    /// The `[colloid]` parameters: every colloid's for a lattice or random placement, the
    /// defaults of a `[[colloids]]` list; `None`: pure solvent.
    pub colloid: Option<ColloidSpec>,
    /// The `[[colloids]]` list, each with its own parameters and centre; empty: the colloids
    /// are placed by `colloid.lattice` or `colloid.random` and share `colloid`.
    pub colloid_list: Vec<ColloidEntry>,
    /// Colloids of the lattice along x, y and z (`colloid.lattice`: n gives [n, n, n]; [1, 1, 1]
    /// = one at the centre).
    pub colloid_lattice: [u64; 3],
    /// Colloids at random positions instead of the lattice (0 = the lattice).
    pub colloid_random: u64,
    /// Colloid–colloid repulsion: ε (ε) and σ (σ) of the WCA of the surface gap.
    pub contact_epsilon: f64,
    pub contact_sigma: f64,
    /// Stiffness of the spring on two colloids' separation vector (ε/σ²); 0 = none.
    pub pair_spring: f64,
    /// Stiffness of `colloid.tether` (ε/σ²); 0 = none.
    pub tether: f64,
    pub output_every: u64,
    pub snapshot_every: u64,
    pub checkpoint_every: u64,
    /// The merged TOML table the scene came from (kept for the run directory and the header).
    pub table: Table,
}

/// The 2^(1/6) σ cutoff at which the shifted LJ force vanishes (WCA).
pub const WCA_CUTOFF: f64 = 1.122_462_048_309_373;

impl Scene {
    /// The built-in scene: the paper's colloid in the paper's solvent.
    pub fn builtin() -> Scene {
        Scene::from_table(builtin_table()).expect("the built-in scene is valid")
    }

    /// Parses a scene file's text and merges it over the built-in scene.
    ///
    /// # Errors
    /// A TOML syntax error, an unknown key, a wrong type or an impossible value.
    pub fn from_toml_str(text: &str) -> Result<Scene, SceneError> {
        let user: Table = text.parse().map_err(|e: toml::de::Error| {
            let msg = e.message().to_string();
            SceneError(format!("not valid TOML: {}", msg.trim()))
        })?;
        let mut table = builtin_table();
        merge(&mut table, &user, "")?;
        Scene::from_table(table)
    }

    /// Applies `--set KEY=VALUE` overrides, then validates again.
    ///
    /// # Errors
    /// A malformed assignment, an unknown key or an invalid value.
    pub fn with_overrides(&self, sets: &[String]) -> Result<Scene, SceneError> {
        let mut table = self.table.clone();
        for s in sets {
            let (k, v) = parse_assignment(s)?;
            set_path(&mut table, &k, v)?;
        }
        Scene::from_table(table)
    }

    /// The side L of a cubic box; `None` for a box elongated along an axis.
    pub fn cubic_length(&self) -> Option<f64> {
        is_cube(self.box_lengths).then_some(self.box_lengths[0])
    }

    /// The box's volume L_x L_y L_z (σ³).
    pub fn volume(&self) -> f64 {
        self.box_lengths.iter().product()
    }

    /// Number of solvent beads: ρ (V − Σ_k V_k), V_k = (4π/3)R_k³ per colloid.
    pub fn n_solvent(&self) -> usize {
        let mut volume = self.volume();
        let v = |r: f64| 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
        if !self.colloid_list.is_empty() {
            for e in &self.colloid_list {
                volume -= v(e.spec.radius);
            }
        } else if let Some(c) = &self.colloid {
            volume -= self.n_colloids() as f64 * v(c.radius);
        }
        (self.density * volume).round() as usize
    }

    /// Colloid k's parameters: its `[[colloids]]` entry, else the shared `[colloid]`.
    ///
    /// # Panics
    /// k ≥ [`Scene::n_colloids`].
    pub fn colloid_spec(&self, k: usize) -> &ColloidSpec {
        match self.colloid_list.get(k) {
            Some(e) => &e.spec,
            None => {
                assert!(
                    k < self.n_colloids(),
                    "colloid {k} of {}",
                    self.n_colloids()
                );
                self.colloid
                    .as_ref()
                    .expect("a scene with colloids has a spec")
            }
        }
    }

    /// Every colloid's parameters, in colloid order.
    pub fn colloid_specs(&self) -> Vec<&ColloidSpec> {
        (0..self.n_colloids())
            .map(|k| self.colloid_spec(k))
            .collect()
    }

    /// Number of colloids: the `[[colloids]]` list's length, else `colloid.random`, else
    /// the lattice's n_x n_y n_z; 0 without a colloid.
    pub fn n_colloids(&self) -> usize {
        if self.colloid.is_none() {
            0
        } else if !self.colloid_list.is_empty() {
            self.colloid_list.len()
        } else if self.colloid_random > 0 {
            self.colloid_random as usize
        } else {
            self.colloid_lattice.iter().product::<u64>() as usize
        }
    }

    /// The colloids' initial centres (σ), in colloid order: the sites of the lattice
    /// ((i + ½)L_x/n_x, (j + ½)L_y/n_y, (k + ½)L_z/n_z), with i slowest and k fastest; one
    /// colloid sits at the box centre.
    ///
    /// With `colloid.random` = N the sites are random instead ([`random_sites`]); a
    /// `[[colloids]]` list gives its own.
    pub fn colloid_sites(&self) -> Vec<[f64; 3]> {
        let n = self.colloid_lattice;
        let Some(c) = &self.colloid else {
            return Vec::new();
        };
        if !self.colloid_list.is_empty() {
            return self.colloid_list.iter().map(|e| e.position).collect();
        }
        if self.colloid_random > 0 {
            return random_sites(self, c.radius).expect("a validated scene places its colloids");
        }
        if n == [1; 3] {
            return vec![self.box_lengths.map(|l| 0.5 * l)];
        }
        let site =
            |axis: usize, i: u64| (i as f64 + 0.5) * (self.box_lengths[axis] / n[axis] as f64);
        let mut out = Vec::with_capacity(self.n_colloids());
        for i in 0..n[0] {
            for j in 0..n[1] {
                for k in 0..n[2] {
                    out.push([site(0, i), site(1, j), site(2, k)]);
                }
            }
        }
        out
    }

    /// Wavenumber k = 2πn/L_z (σ⁻¹) of the shear body force, n = `solvent.shear_mode`.
    pub fn shear_wavenumber(&self) -> f64 {
        2.0 * std::f64::consts::PI * self.shear_mode as f64 / self.box_lengths[2]
    }

    /// The resolved scene as TOML: every key, with derived values ("auto") replaced by numbers.
    pub fn to_resolved_toml(&self) -> String {
        let mut t = self.table.clone();
        if let Some(c) = &self.colloid {
            set_path_unchecked(&mut t, "colloid.mass", Value::Float(c.mass));
            set_path_unchecked(&mut t, "colloid.inertia", Value::Float(c.inertia));
        }
        if let Some(Value::Array(list)) = t.get_mut("colloids") {
            for (v, e) in list.iter_mut().zip(&self.colloid_list) {
                if let Value::Table(entry) = v {
                    entry.insert("mass".into(), Value::Float(e.spec.mass));
                    entry.insert("inertia".into(), Value::Float(e.spec.inertia));
                }
            }
        }
        toml::to_string(&t).expect("a table of TOML values serialises")
    }

    /// Validates a merged table (all keys present and known) into a scene.
    fn from_table(table: Table) -> Result<Scene, SceneError> {
        for k in KEYS {
            match get_path(&table, k.path) {
                Some(v) => check_kind(k, v)?,
                None => return err(format!("scene key `{}` is missing", k.path)),
            }
        }
        let file = SceneFile::from_table(&table)?;
        let SceneFile {
            box_,
            run,
            solvent,
            colloid: c,
            output,
            colloids: entries,
        } = file;
        let box_lengths = match box_.length {
            BoxLength::Cube(l) => [l; 3],
            BoxLength::Sides(sides) => sides,
        };
        for l in box_lengths {
            positive("box.length", l, "σ")?;
        }
        let shown = show_box(box_lengths);
        let shortest = box_lengths.iter().copied().fold(f64::INFINITY, f64::min);
        let volume = box_lengths.iter().product::<f64>();
        let dt = run.dt;
        positive("run.dt", dt, "τ")?;
        positive("run.kT", run.kt, "ε")?;
        let density = solvent.density;
        positive("solvent.density", density, "σ⁻³")?;
        non_negative("solvent.gamma", solvent.gamma)?;
        let cutoff = solvent.cutoff;
        positive("solvent.cutoff", cutoff, "σ")?;
        let cubic = is_cube(box_lengths);
        if cutoff > shortest / 3.0 {
            return err(format!(
                "scene keys `box.length` = {shown} and `solvent.cutoff` = {cutoff}: the cell list needs three cells per side, {} ≥ 3 solvent.cutoff = {}",
                if cubic { "box.length" } else { "every side of the box" },
                3.0 * cutoff
            ));
        }
        non_negative("solvent.conservative", solvent.conservative)?;
        if solvent.shear_mode == 0 {
            return err("scene key `solvent.shear_mode` = 0: must be a whole number ≥ 1 (the shear force's wavenumber is k = 2πn/L)".into());
        }
        if output.every == 0 {
            return err("scene key `output.every` = 0: must be a whole number ≥ 1".into());
        }
        let n_beads_guess = density * volume;
        if n_beads_guess > MAX_BEADS {
            return err(format!(
                "scene key `box.length` = {shown} with solvent.density = {density}: {n_beads_guess:.3e} beads; at most 2e8 are allowed"
            ));
        }
        if n_beads_guess < 2.0 {
            return err(format!(
                "scene key `box.length` = {shown} with solvent.density = {density}: fewer than 2 solvent beads; make the box or the density larger"
            ));
        }

        let colloid = if c.enabled {
            let spec = resolve_colloid(&c, "colloid", box_lengths, density, cutoff)?;
            let radius = spec.radius;
            let lattice = c.lattice.axes();
            match c.lattice {
                LatticeCounts::Side(0) => {
                    return err("scene key `colloid.lattice` = 0: must be a whole number ≥ 1 (colloids per side of the lattice; for no colloid set colloid.enabled = false)".into());
                }
                LatticeCounts::Axes(a) if a.contains(&0) => {
                    return err(format!(
                        "scene key `colloid.lattice` = {}: every count must be a whole number ≥ 1 (colloids along x, y and z; for no colloid set colloid.enabled = false)",
                        c.lattice.shown()
                    ));
                }
                LatticeCounts::Side(n) if n > 1 && !cubic => {
                    return err(format!(
                        "scene key `colloid.lattice` = {n} with `box.length` = {shown}: n colloids per side needs a cubic box; give the counts per axis, e.g. [n_x, n_y, n_z], or list the centres in [[colloids]]"
                    ));
                }
                _ => {}
            }
            // One spacing rule for both forms: along each axis with more than one colloid the
            // spacing must exceed the diameter (a scalar n has reached here in a cube only).
            for (axis, &n) in lattice.iter().enumerate() {
                let spacing = box_lengths[axis] / n as f64;
                if n > 1 && spacing <= 2.0 * radius {
                    let (diameter, side) = (2.0 * radius, 2.0 * radius * n as f64);
                    return err(match c.lattice {
                        LatticeCounts::Side(_) => format!(
                            "scene key `colloid.lattice` = {n}: the lattice spacing box.length/n = {spacing} σ must exceed the diameter 2·colloid.radius = {diameter} σ, or the colloids overlap; make the box larger than {side} σ or n smaller"
                        ),
                        LatticeCounts::Axes(_) => format!(
                            "scene key `colloid.lattice` = {}: the spacing along {} is {spacing} σ (the box side over {n}) and must exceed the diameter 2·colloid.radius = {diameter} σ, or the colloids overlap; make that side larger than {side} σ or its count smaller",
                            c.lattice.shown(),
                            ["x", "y", "z"][axis]
                        ),
                    });
                }
            }
            non_negative("colloid.contact.epsilon", c.contact.epsilon)?;
            positive("colloid.contact.sigma", c.contact.sigma, "σ")?;
            if c.random > 0 {
                if lattice != [1; 3] {
                    return err(format!(
                        "scene keys `colloid.random` = {} and `colloid.lattice` = {}: choose one placement (colloid.lattice = 1 with random placement)",
                        c.random,
                        c.lattice.shown()
                    ));
                }
                let phi =
                    c.random as f64 * 4.0 / 3.0 * std::f64::consts::PI * radius.powi(3) / volume;
                if phi > MAX_RANDOM_VOLUME_FRACTION {
                    return err(format!(
                        "scene key `colloid.random` = {}: volume fraction {phi:.3} in a box of {shown} σ; random placement goes up to {MAX_RANDOM_VOLUME_FRACTION}",
                        c.random
                    ));
                }
            }
            Some(spec)
        } else {
            None
        };
        let colloid_list = if entries.is_empty() {
            Vec::new()
        } else if !c.enabled {
            return err(format!(
                "scene key `colloids` lists {} colloid(s) while colloid.enabled = false; remove the list or set colloid.enabled = true",
                entries.len()
            ));
        } else if c.lattice.axes() != [1; 3] || c.random != 0 {
            return err(format!(
                "scene key `colloids` lists {} colloid(s) with colloid.lattice = {} and colloid.random = {}: choose one placement (colloid.lattice = 1 and colloid.random = 0 with a list)",
                entries.len(),
                c.lattice.shown(),
                c.random
            ));
        } else {
            resolve_list(&c, &entries, box_lengths, density, cutoff)?
        };
        let scene = Scene {
            box_lengths,
            dt,
            steps: run.steps,
            equilibration: run.equilibration,
            seed: run.seed,
            kt: run.kt,
            integrator: run.integrator,
            density,
            solvent_gamma: solvent.gamma,
            cutoff,
            conservative: solvent.conservative,
            shear_force: solvent.shear_force,
            shear_mode: solvent.shear_mode,
            shear_colloids: solvent.shear_colloids,
            colloid,
            colloid_list,
            colloid_lattice: c.lattice.axes(),
            colloid_random: c.random,
            contact_epsilon: c.contact.epsilon,
            contact_sigma: c.contact.sigma,
            pair_spring: c.pair_spring,
            tether: c.tether,
            output_every: output.every,
            snapshot_every: output.snapshot_every,
            checkpoint_every: output.checkpoint_every,
            table,
        };
        if let (Some(c), true) = (&scene.colloid, scene.colloid_random > 0) {
            random_sites(&scene, c.radius)?;
        }
        non_negative("colloid.pair_spring", scene.pair_spring)?;
        if scene.pair_spring > 0.0 && scene.n_colloids() != 2 {
            return err(format!(
                "scene key `colloid.pair_spring` = {}: holds a pair, and this scene places {} colloid(s); list exactly two in [[colloids]] or set it to 0",
                scene.pair_spring,
                scene.n_colloids()
            ));
        }
        non_negative("colloid.tether", scene.tether)?;
        if scene.tether > 0.0 && scene.n_colloids() < 2 {
            return err(format!(
                "scene key `colloid.tether` = {}: holds colloids at their sites relative to each other, and this scene places {} colloid(s); place two or more (colloid.lattice, colloid.random, [[colloids]]) or set it to 0",
                scene.tether,
                scene.n_colloids()
            ));
        }
        if scene.tether > 0.0 && scene.pair_spring > 0.0 {
            return err(format!(
                "scene keys `colloid.tether` = {} and `colloid.pair_spring` = {}: choose one (both hold the colloids' arrangement)",
                scene.tether, scene.pair_spring
            ));
        }
        if scene.snapshot_every > 0
            && scene.n_colloids() > 1
            && !scene.snapshot_every.is_multiple_of(scene.output_every)
        {
            return err(format!(
                "scene key `output.snapshot_every` = {}: with {} colloids a snapshot takes their centres from the frame at its step, so it must be a multiple of output.every = {}",
                scene.snapshot_every,
                scene.n_colloids(),
                scene.output_every
            ));
        }
        let n = scene.n_solvent() as u64;
        if scene.snapshot_every > 0 && n > crate::frames::MAX_SNAPSHOT_BEADS {
            return err(format!(
                "scene key `output.snapshot_every` = {}: a snapshot holds at most {} beads (its record size is a u32 of the trajectory format) and this scene has {n}; set it to 0 or make the box smaller",
                scene.snapshot_every,
                crate::frames::MAX_SNAPSHOT_BEADS
            ));
        }
        Ok(scene)
    }
}

/// Resolves one colloid's parameters from its table: `p` names the table in error messages
/// (`colloid`, or `colloids[k]` for an entry of the list).
fn resolve_colloid(
    c: &ColloidTable,
    p: &str,
    box_lengths: [f64; 3],
    density: f64,
    cutoff: f64,
) -> Result<ColloidSpec, SceneError> {
    let shortest = box_lengths.iter().copied().fold(f64::INFINITY, f64::min);
    let shown = show_box(box_lengths);
    let radius = c.radius;
    positive(&format!("{p}.radius"), radius, "σ")?;
    let lj_offset = c.lj.offset;
    non_negative("colloid.lj.offset", lj_offset)?;
    if radius <= lj_offset {
        return err(format!(
            "scene key `{p}.radius` = {radius}: must be larger than colloid.lj.offset = {lj_offset} (r₀ is the hard core inside the surface)"
        ));
    }
    let coupling_cutoff = c.coupling_cutoff;
    positive(&format!("{p}.coupling_cutoff"), coupling_cutoff, "σ")?;
    let lj_cutoff = match c.lj.cutoff {
        LjCutoff::Wca(WcaWord::Wca) => WCA_CUTOFF,
        LjCutoff::Value(x) => x,
    };
    positive("colloid.lj.cutoff", lj_cutoff, "σ")?;
    non_negative("colloid.lj.epsilon", c.lj.epsilon)?;
    positive("colloid.lj.sigma", c.lj.sigma, "σ")?;
    let reach = (radius + coupling_cutoff).max(lj_offset + lj_cutoff);
    if reach + cutoff >= shortest / 2.0 {
        let (half, larger) = if is_cube(box_lengths) {
            ("box.length/2", "box.length")
        } else {
            ("half the shortest side", "every side of the box")
        };
        return err(format!(
            "scene keys `box.length` = {shown} and `{p}.radius` = {radius}: the colloid's reach {reach} σ plus the solvent cutoff {cutoff} σ must stay below {half} or the colloid touches its periodic image; make {larger} larger than {}",
            2.0 * (reach + cutoff)
        ));
    }
    let volume = 4.0 / 3.0 * std::f64::consts::PI * radius.powi(3);
    let mass = match c.mass {
        OrAuto::Auto(AutoWord::Auto) => density * volume,
        OrAuto::Value(x) => x,
    };
    positive(&format!("{p}.mass"), mass, "m")?;
    let inertia = match c.inertia {
        OrAuto::Auto(AutoWord::Auto) => 0.4 * mass * radius * radius,
        OrAuto::Value(x) => x,
    };
    positive(&format!("{p}.inertia"), inertia, "mσ²")?;
    non_negative(&format!("{p}.gamma"), c.gamma)?;
    Ok(ColloidSpec {
        radius,
        mass,
        inertia,
        gamma: c.gamma,
        coupling: c.coupling,
        weight: c.weight,
        coupling_cutoff,
        torque_arm: c.torque_arm,
        external_force: c.external_force,
        lj_epsilon: c.lj.epsilon,
        lj_sigma: c.lj.sigma,
        lj_offset,
        lj_cutoff,
    })
}

/// The `[[colloids]]` list, resolved over the `[colloid]` table `base`: each entry's keys
/// replace the table's, and its centre must lie in the box with no two surfaces overlapping
/// (centre distance ≥ R_i + R_j, minimum image).
fn resolve_list(
    base: &ColloidTable,
    entries: &[ColloidEntryTable],
    box_lengths: [f64; 3],
    density: f64,
    cutoff: f64,
) -> Result<Vec<ColloidEntry>, SceneError> {
    let mut out: Vec<ColloidEntry> = Vec::with_capacity(entries.len());
    for (k, e) in entries.iter().enumerate() {
        let mut t = base.clone();
        t.radius = e.radius.unwrap_or(t.radius);
        t.mass = e.mass.unwrap_or(t.mass);
        t.inertia = e.inertia.unwrap_or(t.inertia);
        t.gamma = e.gamma.unwrap_or(t.gamma);
        t.coupling = e.coupling.unwrap_or(t.coupling);
        t.weight = e.weight.unwrap_or(t.weight);
        t.coupling_cutoff = e.coupling_cutoff.unwrap_or(t.coupling_cutoff);
        t.torque_arm = e.torque_arm.unwrap_or(t.torque_arm);
        t.external_force = e.external_force.unwrap_or(t.external_force);
        // The LJ wall keeps its place relative to the surface: r₀ − R as in [colloid].
        t.lj.offset = base.lj.offset + (t.radius - base.radius);
        let p = format!("colloids[{k}]");
        let shell = base.radius - base.lj.offset;
        if t.lj.offset < 0.0 || t.radius <= shell {
            return err(format!(
                "scene key `{p}.radius` = {}: must exceed colloid.radius − colloid.lj.offset = {shell} σ (the LJ wall's hard core r₀ = R − {shell} σ moves with the radius)",
                t.radius
            ));
        }
        let spec = resolve_colloid(&t, &p, box_lengths, density, cutoff)?;
        let x = e.position;
        if !(0..3).all(|a| (0.0..box_lengths[a]).contains(&x[a])) {
            return err(format!(
                "scene key `{p}.position` = [{}, {}, {}]: every coordinate must lie in [0, box.length) = [0, {}) σ{}",
                x[0],
                x[1],
                x[2],
                show_box(box_lengths),
                if is_cube(box_lengths) {
                    ""
                } else {
                    " along its axis"
                }
            ));
        }
        for (j, o) in out.iter().enumerate() {
            let d2: f64 = (0..3)
                .map(|a| crate::colloid::min_image(x[a] - o.position[a], box_lengths[a]).powi(2))
                .sum();
            let min = spec.radius + o.spec.radius;
            if d2 < min * min {
                return err(format!(
                    "scene key `{p}.position` = [{}, {}, {}]: its surface overlaps colloid {j}'s (centre distance {:.4} σ < R_{k} + R_{j} = {min} σ, minimum image); move it apart",
                    x[0],
                    x[1],
                    x[2],
                    d2.sqrt()
                ));
            }
        }
        out.push(ColloidEntry { spec, position: x });
    }
    Ok(out)
}

/// Whether a box of these sides is a cube (all three equal).
pub fn is_cube(sides: [f64; 3]) -> bool {
    sides[0] == sides[1] && sides[1] == sides[2]
}

/// `box.length` as written in messages: `20` for a cube, `[8, 8, 40]` otherwise.
pub fn show_box(sides: [f64; 3]) -> String {
    if is_cube(sides) {
        format!("{}", sides[0])
    } else {
        format!("[{}, {}, {}]", sides[0], sides[1], sides[2])
    }
}

/// Attempts per colloid of [`random_sites`] before the placement is given up.
const PLACEMENT_ATTEMPTS: u64 = 100_000;

/// Highest volume fraction random placement is asked to reach (random sequential addition
/// jams near φ = 0.38).
pub const MAX_RANDOM_VOLUME_FRACTION: f64 = 0.3;

/// `colloid.random` = N sites, deterministic in the seed: colloid k, attempt t = 0, 1, … draws
/// the words (t, Initial, colloid id k, 3) of Philox (x, y, z = L · word/2³²) and keeps the
/// first position whose centre lies at least 2R + `colloid.contact.sigma` (minimum image) from
/// every colloid placed before it.
///
/// # Errors
/// A colloid not placed within 100 000 attempts (the box too full).
pub fn random_sites(scene: &Scene, radius: f64) -> Result<Vec<[f64; 3]>, SceneError> {
    let key = crate::philox::NoiseKey::new(scene.seed);
    let l = scene.box_lengths;
    let min = 2.0 * radius + scene.contact_sigma;
    let n = scene.colloid_random as usize;
    let mut out: Vec<[f64; 3]> = Vec::with_capacity(n);
    for k in 0..n {
        let id = crate::colloid::colloid_id(k);
        let mut placed = false;
        for t in 0..PLACEMENT_ATTEMPTS {
            let w = key.initial(t, id, 3);
            let p = [0, 1, 2].map(|a| l[a] * crate::philox::unit_interval(w[a]));
            let clear = out.iter().all(|q| {
                let d2: f64 = (0..3)
                    .map(|a| {
                        let d = p[a] - q[a];
                        let d = d - l[a] * (d / l[a]).round();
                        d * d
                    })
                    .sum();
                d2 >= min * min
            });
            if clear {
                out.push(p);
                placed = true;
                break;
            }
        }
        if !placed {
            return err(format!(
                "scene key `colloid.random` = {n}: colloid {k} found no place {min} σ from the others in {PLACEMENT_ATTEMPTS} attempts; use fewer colloids or a larger box"
            ));
        }
    }
    Ok(out)
}

/// Most solvent beads a scene may have (ρ L³); bead ids stay far below 2³¹ (the noise counter
/// layout of [`crate::philox::NoiseKey::pair_block`] needs that).
pub const MAX_BEADS: f64 = 2.0e8;

/// The built-in scene as a TOML table (from [`KEYS`]).
pub fn builtin_table() -> Table {
    let mut t = Table::new();
    for k in KEYS {
        let v: Value = parse_value(k.default).expect("defaults parse");
        set_path_unchecked(&mut t, k.path, v);
    }
    t
}

/// The built-in scene as commented TOML: every key with its default, unit and meaning.
pub fn builtin_scene_text() -> String {
    let mut out = String::from(
        "# marble built-in scene: the colloid of Zhou & Schmid in their DPD solvent.\n\
         # Units: σ (length), m (mass), ε (energy), τ = σ√(m/ε) (time). Bead mass m = 1.\n\
         # Use as a template: marble simulate THIS_FILE.toml, or override keys with --set KEY=VALUE.\n",
    );
    let mut table = "";
    for k in KEYS {
        let (tab, leaf) = k.path.rsplit_once('.').unwrap();
        if tab != table {
            out.push_str(&format!("\n[{tab}]\n"));
            table = tab;
        }
        let line = format!("{leaf} = {}", k.default);
        out.push_str(&format!("{line:<40} # [{}] {}\n", k.unit, k.doc));
    }
    out.push_str(&format!(
        "\n# Colloids one by one, instead of colloid.lattice or colloid.random: one [[colloids]] table\n\
         # per colloid, with its centre and any of {} (the rest from [colloid]).\n\
         # [[colloids]]\n\
         # position = [5.0, 10.0, 10.0]           # [σ] initial centre, in [0, box.length)\n\
         # gamma = 20.0\n",
        COLLOIDS_KEYS[1..].join(", ")
    ));
    out
}

fn positive(key: &str, v: f64, unit: &str) -> Result<(), SceneError> {
    if v > 0.0 && v.is_finite() {
        Ok(())
    } else {
        err(format!(
            "scene key `{key}` = {v}: must be a finite number > 0 (in {unit})"
        ))
    }
}

fn non_negative(key: &str, v: f64) -> Result<(), SceneError> {
    if v >= 0.0 && v.is_finite() {
        Ok(())
    } else {
        err(format!(
            "scene key `{key}` = {v}: must be a finite number ≥ 0"
        ))
    }
}

fn as_f64(v: &Value) -> Option<f64> {
    match v {
        Value::Float(x) => Some(*x),
        Value::Integer(i) => Some(*i as f64),
        _ => None,
    }
}

fn show(v: &Value) -> String {
    let s = v.to_string();
    if s.len() > 60 {
        format!(
            "{}…",
            &s[..s.char_indices().nth(57).map(|c| c.0).unwrap_or(s.len())]
        )
    } else {
        s
    }
}

fn check_kind(k: &KeySpec, v: &Value) -> Result<(), SceneError> {
    check_kind_at(k.path, k.kind, v)
}

/// A whole number ≥ 0, as an integer or a float without a fraction (e.g. `steps = 1e4`).
fn is_count(v: &Value) -> bool {
    match v {
        Value::Integer(i) => *i >= 0,
        Value::Float(x) => x.fract() == 0.0 && (0.0..9.0e15).contains(x),
        _ => false,
    }
}

/// The check of [`check_kind`] for the key `path` of kind `kind`.
fn check_kind_at(path: &str, kind: Kind, v: &Value) -> Result<(), SceneError> {
    let bad = |allowed: String| err(format!("scene key `{path}` = {}: {allowed}", show(v)));
    match kind {
        Kind::Float => match as_f64(v) {
            Some(x) if x.is_finite() => Ok(()),
            _ => bad("must be a finite number".into()),
        },
        Kind::Count if is_count(v) => Ok(()),
        Kind::Count => bad("must be a whole number ≥ 0".into()),
        Kind::Bool => match v {
            Value::Boolean(_) => Ok(()),
            _ => bad("must be true or false".into()),
        },
        Kind::Choice(opts) => match v.as_str() {
            Some(s) if opts.contains(&s) => Ok(()),
            _ => bad(format!("must be one of {}", quote_list(opts))),
        },
        Kind::Vec3 => match v.as_array() {
            Some(a) if a.len() == 3 && a.iter().all(|x| as_f64(x).is_some_and(f64::is_finite)) => {
                Ok(())
            }
            _ => bad("must be an array of three finite numbers, e.g. [5.0, 0.0, 0.0]".into()),
        },
        Kind::FloatOrAuto => match v {
            Value::String(s) if s == "auto" => Ok(()),
            _ if as_f64(v).is_some_and(f64::is_finite) => Ok(()),
            _ => bad("must be a finite number or \"auto\"".into()),
        },
        Kind::FloatOrWca => match v {
            Value::String(s) if s == "wca" => Ok(()),
            _ if as_f64(v).is_some_and(f64::is_finite) => Ok(()),
            _ => bad("must be a finite number or \"wca\"".into()),
        },
        Kind::CountOrVec3 => match v.as_array() {
            Some(a) if a.len() == 3 && a.iter().all(is_count) => Ok(()),
            None if is_count(v) => Ok(()),
            _ => bad("must be a whole number ≥ 0 (per side) or an array of three, e.g. [1, 1, 4] (along x, y, z)".into()),
        },
        Kind::FloatOrVec3 => match v.as_array() {
            Some(a) if a.len() == 3 && a.iter().all(|x| as_f64(x).is_some_and(f64::is_finite)) => {
                Ok(())
            }
            None if as_f64(v).is_some_and(f64::is_finite) => Ok(()),
            _ => bad("must be a finite number (a cube) or an array of three finite numbers [L_x, L_y, L_z]".into()),
        },
    }
}

fn quote_list(opts: &[&str]) -> String {
    opts.iter()
        .map(|o| format!("\"{o}\""))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Normalises a float given where a count is expected (e.g. `steps = 1e4`) and checks the kind.
fn normalise(path: &str, v: Value) -> Value {
    let whole = |v: Value| match v {
        Value::Float(x) if is_count(&v) => Value::Integer(x as i64),
        v => v,
    };
    match KEYS.iter().find(|k| k.path == path).map(|k| k.kind) {
        Some(Kind::Count) => whole(v),
        Some(Kind::CountOrVec3) => match v {
            Value::Array(a) => Value::Array(a.into_iter().map(whole).collect()),
            v => whole(v),
        },
        _ => v,
    }
}

fn known_children(prefix: &str) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for k in KEYS {
        let rest = if prefix.is_empty() {
            Some(k.path)
        } else {
            k.path
                .strip_prefix(prefix)
                .and_then(|r| r.strip_prefix('.'))
        };
        if let Some(r) = rest {
            let head = r.split('.').next().unwrap().to_string();
            if !out.contains(&head) {
                out.push(head);
            }
        }
    }
    if prefix.is_empty() {
        out.push("colloids".into());
    }
    out
}

fn is_leaf(path: &str) -> bool {
    KEYS.iter().any(|k| k.path == path)
}

fn unknown(path: &str, prefix: &str) -> SceneError {
    SceneError(format!(
        "unknown scene key `{path}`: allowed keys here are {}",
        known_children(prefix).join(", ")
    ))
}

/// Merges `user` over `base`, refusing keys that are not in [`KEYS`].
fn merge(base: &mut Table, user: &Table, prefix: &str) -> Result<(), SceneError> {
    for (k, v) in user {
        let path = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        if path == "colloids" {
            check_colloids(v)?;
            base.insert(path, v.clone());
        } else if is_leaf(&path) {
            set_path_unchecked(base, &path, normalise(&path, v.clone()));
        } else if known_children(&path).is_empty() {
            return Err(unknown(&path, prefix));
        } else if let Value::Table(sub) = v {
            merge(base, sub, &path)?;
        } else {
            return err(format!(
                "scene key `{path}` = {}: must be a table with keys {}",
                show(v),
                known_children(&path).join(", ")
            ));
        }
    }
    Ok(())
}

/// Checks a `[[colloids]]` array: a non-empty array of tables, each with `position` and only
/// [`COLLOIDS_KEYS`], each key of the kind of its `colloid.*` namesake.
fn check_colloids(v: &Value) -> Result<(), SceneError> {
    let Some(list) = v.as_array().filter(|a| !a.is_empty()) else {
        return err(format!(
            "scene key `colloids` = {}: must be a non-empty array of tables ([[colloids]] with position = [x, y, z] and any of {})",
            show(v),
            COLLOIDS_KEYS[1..].join(", ")
        ));
    };
    for (k, e) in list.iter().enumerate() {
        let Some(t) = e.as_table() else {
            return err(format!(
                "scene key `colloids[{k}]` = {}: must be a table ([[colloids]] with position = [x, y, z])",
                show(e)
            ));
        };
        for (key, val) in t {
            if !COLLOIDS_KEYS.contains(&key.as_str()) {
                return err(format!(
                    "unknown scene key `colloids[{k}].{key}`: allowed keys here are {}",
                    COLLOIDS_KEYS.join(", ")
                ));
            }
            let path = format!("colloids[{k}].{key}");
            let kind = if key == "position" {
                Kind::Vec3
            } else {
                KEYS.iter()
                    .find(|s| s.path.strip_prefix("colloid.") == Some(key.as_str()))
                    .expect("every entry key but position is a colloid key")
                    .kind
            };
            check_kind_at(&path, kind, val)?;
        }
        if !t.contains_key("position") {
            return err(format!(
                "scene key `colloids[{k}].position` is missing: every [[colloids]] entry needs position = [x, y, z] (σ)"
            ));
        }
    }
    Ok(())
}

fn get_path<'a>(t: &'a Table, path: &str) -> Option<&'a Value> {
    let mut parts = path.split('.').peekable();
    let mut cur = t;
    while let Some(p) = parts.next() {
        let v = cur.get(p)?;
        if parts.peek().is_none() {
            return Some(v);
        }
        cur = v.as_table()?;
    }
    None
}

fn set_path_unchecked(t: &mut Table, path: &str, v: Value) {
    let mut parts: Vec<&str> = path.split('.').collect();
    let leaf = parts.pop().unwrap();
    let mut cur = t;
    for p in parts {
        cur = cur
            .entry(p.to_string())
            .or_insert_with(|| Value::Table(Table::new()))
            .as_table_mut()
            .expect("scene tables hold tables");
    }
    cur.insert(leaf.to_string(), v);
}

fn set_path(t: &mut Table, path: &str, v: Value) -> Result<(), SceneError> {
    // The `[[colloids]]` list as one value (an array of inline tables), checked as the file's.
    if path == "colloids" {
        check_colloids(&v)?;
        set_path_unchecked(t, path, v);
        return Ok(());
    }
    if !is_leaf(path) {
        let prefix = path.rsplit_once('.').map(|p| p.0).unwrap_or("");
        let prefix = if known_children(prefix).is_empty() {
            ""
        } else {
            prefix
        };
        return Err(unknown(path, prefix));
    }
    set_path_unchecked(t, path, normalise(path, v));
    Ok(())
}

fn parse_value(text: &str) -> Result<Value, String> {
    let doc = format!("v = {text}");
    let t: Table = doc
        .parse()
        .map_err(|e: toml::de::Error| e.message().to_string())?;
    t.get("v").cloned().ok_or_else(|| "no value".to_string())
}

/// Parses `KEY=VALUE` (VALUE a TOML value; a bare word is taken as a string).
///
/// # Errors
/// No `=`, an empty key.
pub fn parse_assignment(s: &str) -> Result<(String, Value), SceneError> {
    let Some((k, v)) = s.split_once('=') else {
        return err(format!(
            "--set `{s}`: expected KEY=VALUE with a dotted scene key, e.g. --set colloid.gamma=2.0"
        ));
    };
    let (k, v) = (k.trim(), v.trim());
    if k.is_empty() {
        return err(format!("--set `{s}`: the key before `=` is empty"));
    }
    if v.is_empty() {
        return err(format!("--set `{s}`: the value after `=` is empty"));
    }
    let value = match parse_value(v) {
        Ok(x) => x,
        Err(_)
            if v.chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_') =>
        {
            Value::String(v.to_string())
        }
        Err(e) => {
            return err(format!(
                "--set `{s}`: the value `{v}` is not a TOML value ({})",
                e.trim()
            ))
        }
    };
    Ok((k.to_string(), value))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtin_scene_text_parses_back_to_the_builtin_scene() {
        let s = Scene::from_toml_str(&builtin_scene_text()).unwrap();
        assert_eq!(s, Scene::builtin());
        let c = s.colloid.as_ref().unwrap();
        assert!((c.mass - 339.292).abs() < 1e-3);
        assert!((c.inertia - 1221.45).abs() < 1e-2);
    }

    #[test]
    fn resolved_scene_parses_back_to_itself() {
        let s = Scene::builtin()
            .with_overrides(&["colloid.gamma=2".into()])
            .unwrap();
        let back = Scene::from_toml_str(&s.to_resolved_toml()).unwrap();
        assert_eq!(back.colloid, s.colloid);
        assert_eq!(back.steps, s.steps);
    }

    fn msg(text: &str) -> String {
        Scene::from_toml_str(text).unwrap_err().0
    }

    fn set(s: &str) -> String {
        Scene::builtin()
            .with_overrides(&[s.to_string()])
            .unwrap_err()
            .0
    }

    #[test]
    fn bad_scene_values_are_refused_with_their_exact_messages() {
        assert_eq!(
            msg("[solvent]\ndensity = -1.0"),
            "scene key `solvent.density` = -1: must be a finite number > 0 (in σ⁻³)"
        );
        assert_eq!(
            msg("[run]\ndt = 0"),
            "scene key `run.dt` = 0: must be a finite number > 0 (in τ)"
        );
        assert_eq!(
            msg("[run]\nsteps = 1.5"),
            "scene key `run.steps` = 1.5: must be a whole number ≥ 0"
        );
        assert_eq!(
            msg("[solvent]\ndensty = 3.0"),
            "unknown scene key `solvent.densty`: allowed keys here are density, gamma, cutoff, conservative, shear_force, shear_mode, shear_colloids"
        );
        assert_eq!(
            set("solvent.shear_mode=0"),
            "scene key `solvent.shear_mode` = 0: must be a whole number ≥ 1 (the shear force's wavenumber is k = 2πn/L)"
        );
        assert_eq!(
            msg("[solvent]\ndensity = \"three\""),
            "scene key `solvent.density` = \"three\": must be a finite number"
        );
        assert!(msg("[solvent]\ncutoff = 8.0")
            .starts_with("scene keys `box.length` = 20 and `solvent.cutoff` = 8: the cell list needs three cells per side"));
        assert_eq!(
            set("colloid.coupling=sideways"),
            "scene key `colloid.coupling` = \"sideways\": must be one of \"tunable-slip\", \"transverse\", \"central\""
        );
        assert_eq!(
            set("colloid.gama=1"),
            "unknown scene key `colloid.gama`: allowed keys here are enabled, radius, mass, inertia, gamma, coupling, weight, coupling_cutoff, torque_arm, external_force, lattice, random, tether, pair_spring, lj, contact"
        );
        assert_eq!(
            set("colloid.gamma"),
            "--set `colloid.gamma`: expected KEY=VALUE with a dotted scene key, e.g. --set colloid.gamma=2.0"
        );
        assert_eq!(
            set("colloid.gamma=-1"),
            "scene key `colloid.gamma` = -1: must be a finite number ≥ 0"
        );
        assert_eq!(
            set("colloid.mass=-5"),
            "scene key `colloid.mass` = -5: must be a finite number > 0 (in m)"
        );
        assert_eq!(
            set("colloid.radius=1.5"),
            "scene key `colloid.radius` = 1.5: must be larger than colloid.lj.offset = 2 (r₀ is the hard core inside the surface)"
        );
        assert!(set("box.length=9").starts_with(
            "scene keys `box.length` = 9 and `colloid.radius` = 3: the colloid's reach"
        ));
        assert_eq!(
            set("colloid.external_force=[1,2]"),
            "scene key `colloid.external_force` = [1, 2]: must be an array of three finite numbers, e.g. [5.0, 0.0, 0.0]"
        );
        assert!(msg("[run\n").starts_with("not valid TOML"));
        assert_eq!(
            set("run.steps=nan"),
            "scene key `run.steps` = nan: must be a whole number ≥ 0"
        );
        // Elongated boxes: three sides, each checked.
        assert_eq!(
            set("box.length=[8, 8]"),
            "scene key `box.length` = [8, 8]: must be a finite number (a cube) or an array of three finite numbers [L_x, L_y, L_z]"
        );
        assert_eq!(
            set("box.length=[8, -1, 30]"),
            "scene key `box.length` = -1: must be a finite number > 0 (in σ)"
        );
        assert!(set("box.length=[20, 20, 2.5]").starts_with(
            "scene keys `box.length` = [20, 20, 2.5] and `solvent.cutoff` = 1: the cell list needs three cells per side"
        ));
        assert!(set("box.length=[9, 20, 20]").starts_with(
            "scene keys `box.length` = [9, 20, 20] and `colloid.radius` = 3: the colloid's reach"
        ));
        let lattice = Scene::builtin()
            .with_overrides(&["box.length=[20, 20, 40]".into(), "colloid.lattice=2".into()])
            .unwrap_err()
            .0;
        assert!(lattice.contains("needs a cubic box"), "{lattice}");
    }

    /// `box.length = [L_x, L_y, L_z]` sets the three sides; the bead count, the single colloid's
    /// centre and the shear wavenumber follow them, and a cube written as three equal sides is
    /// the cube.
    #[test]
    fn an_elongated_box_has_its_three_sides() {
        let s = Scene::builtin()
            .with_overrides(&["box.length=[12, 11, 30]".into()])
            .unwrap();
        assert_eq!(s.box_lengths, [12.0, 11.0, 30.0]);
        assert_eq!(s.cubic_length(), None);
        assert_eq!(s.volume(), 3960.0);
        let expected = 3.0 * (3960.0 - 4.0 / 3.0 * std::f64::consts::PI * 27.0);
        assert_eq!(s.n_solvent(), expected.round() as usize);
        assert_eq!(s.colloid_sites(), vec![[6.0, 5.5, 15.0]]);
        assert!((s.shear_wavenumber() - 2.0 * std::f64::consts::PI / 30.0).abs() < 1e-15);
        let cube = Scene::builtin()
            .with_overrides(&["box.length=[20, 20, 20]".into()])
            .unwrap();
        assert_eq!(cube.cubic_length(), Some(20.0));
        assert_eq!(cube.box_lengths, Scene::builtin().box_lengths);
        // The resolved scene keeps the sides.
        let back = Scene::from_toml_str(&s.to_resolved_toml()).unwrap();
        assert_eq!(back.box_lengths, s.box_lengths);
    }

    #[test]
    fn set_accepts_toml_values_and_bare_words() {
        let s = Scene::builtin()
            .with_overrides(&[
                "colloid.coupling=central".into(),
                "colloid.external_force=[5.0,0,0]".into(),
                "colloid.enabled=false".into(),
                "run.steps=1e3".into(),
                "colloid.lj.cutoff=wca".into(),
            ])
            .unwrap();
        assert!(s.colloid.is_none());
        assert_eq!(s.steps, 1000);
        let s = Scene::builtin()
            .with_overrides(&["colloid.lj.cutoff=\"wca\"".into()])
            .unwrap();
        assert_eq!(s.colloid.unwrap().lj_cutoff, WCA_CUTOFF);
    }

    /// The leaf paths of a table (arrays are leaves), dotted.
    fn leaves(t: &Table, prefix: &str, out: &mut Vec<String>) {
        for (k, v) in t {
            let path = if prefix.is_empty() {
                k.clone()
            } else {
                format!("{prefix}.{k}")
            };
            match v {
                Value::Table(sub) => leaves(sub, &path, out),
                _ => out.push(path),
            }
        }
    }

    /// [`KEYS`] and the typed structs describe the same keys: the defaults of every KEYS path
    /// deserialise (`deny_unknown_fields` refuses a KEYS path the structs lack, a missing field
    /// one they have beyond KEYS), and the structs serialise back to exactly the KEYS paths.
    #[test]
    fn key_table_and_typed_structs_have_the_same_keys() {
        let file = SceneFile::from_table(&builtin_table()).expect("the defaults deserialise");
        let mut from_structs = Vec::new();
        leaves(&Table::try_from(&file).unwrap(), "", &mut from_structs);
        let mut from_keys: Vec<String> = KEYS.iter().map(|k| k.path.to_string()).collect();
        from_structs.sort();
        from_keys.sort();
        assert_eq!(from_structs, from_keys);
        // Each key is required: without it the table does not deserialise.
        for k in KEYS {
            let mut t = builtin_table();
            let (tab, leaf) = k.path.rsplit_once('.').unwrap();
            let mut cur = &mut t;
            for part in tab.split('.') {
                cur = cur.get_mut(part).unwrap().as_table_mut().unwrap();
            }
            cur.remove(leaf);
            assert!(SceneFile::from_table(&t).is_err(), "{} is optional", k.path);
        }
    }

    /// Every key's [`Kind`] accepts exactly the TOML types its struct field deserialises from:
    /// for a set of probe values of every type, the kind check and serde agree.
    #[test]
    fn key_kinds_agree_with_the_typed_fields() {
        let mut probes: Vec<&str> = vec![
            "1",
            "2.0",
            "1.5",
            "-1",
            "true",
            "\"auto\"",
            "\"wca\"",
            "\"x\"",
            "[1.0, 2.0, 3.0]",
            "[1, 2, 3]",
            "[1.0, 2.0]",
            "{}",
        ];
        let names: Vec<String> = [
            Coupling::NAMES,
            Weight::NAMES,
            TorqueArm::NAMES,
            Integrator::NAMES,
        ]
        .concat()
        .iter()
        .map(|n| format!("\"{n}\""))
        .collect();
        probes.extend(names.iter().map(String::as_str));
        let mut accepted = 0;
        for k in KEYS {
            for p in &probes {
                let v = normalise(k.path, parse_value(p).unwrap());
                let mut t = builtin_table();
                set_path_unchecked(&mut t, k.path, v.clone());
                let by_kind = check_kind(k, &v).is_ok();
                let by_serde = SceneFile::from_table(&t).is_ok();
                assert_eq!(by_kind, by_serde, "{} = {p}", k.path);
                accepted += by_kind as usize;
            }
        }
        assert!(accepted > KEYS.len(), "the probes exercised only refusals");
    }

    /// One spelling per choice: `name`, `FromStr` and serde use the same table, and a wrong
    /// name is refused with the allowed ones.
    #[test]
    fn choice_names_round_trip() {
        for c in [
            Coupling::TunableSlip,
            Coupling::Transverse,
            Coupling::Central,
        ] {
            assert_eq!(c.name().parse::<Coupling>(), Ok(c));
            assert_eq!(Value::try_from(c).unwrap(), Value::String(c.name().into()));
        }
        assert_eq!(Coupling::TunableSlip.name(), "tunable-slip");
        assert_eq!(Integrator::VelocityVerlet.to_string(), "velocity-verlet");
        assert_eq!(
            "sideways".parse::<Coupling>().unwrap_err().0,
            "\"sideways\": must be one of \"tunable-slip\", \"transverse\", \"central\""
        );
        let s = Scene::builtin()
            .with_overrides(&[
                "colloid.coupling=central".into(),
                "colloid.weight=linear".into(),
                "colloid.torque_arm=bead".into(),
                "run.integrator=shardlow".into(),
            ])
            .unwrap();
        let c = s.colloid.unwrap();
        assert_eq!(
            (c.coupling, c.weight, c.torque_arm, s.integrator),
            (
                Coupling::Central,
                Weight::Linear,
                TorqueArm::Bead,
                Integrator::Shardlow
            )
        );
    }

    /// A scene whose snapshot record would not fit the format's u32 record size is refused
    /// when it asks for snapshots, and allowed without them.
    #[test]
    fn snapshots_of_too_many_beads_are_refused() {
        let big = ["box.length=395".to_string(), "colloid.enabled=false".into()];
        let s = Scene::builtin().with_overrides(&big).unwrap();
        assert!(s.n_solvent() as u64 > crate::frames::MAX_SNAPSHOT_BEADS);
        let e = s
            .with_overrides(&["output.snapshot_every=100".into()])
            .unwrap_err()
            .0;
        assert!(
            e.starts_with(
                "scene key `output.snapshot_every` = 100: a snapshot holds at most 178956968 beads"
            ),
            "{e}"
        );
    }

    /// `--set colloids=[...]` gives the list a scene file's `[[colloids]]` gives, and its
    /// entries are checked the same way (an overlap is refused naming the entry).
    #[test]
    fn colloids_set_as_one_value_are_the_files_list() {
        let set = "colloids=[{position=[5.0,10.0,10.0]},{position=[15.0,10.0,10.0],gamma=2.0}]";
        let a = Scene::builtin().with_overrides(&[set.into()]).unwrap();
        let file = "[[colloids]]\nposition = [5.0, 10.0, 10.0]\n[[colloids]]\nposition = [15.0, 10.0, 10.0]\ngamma = 2.0\n";
        let b = Scene::from_toml_str(file).unwrap();
        assert_eq!(a.colloid_list.len(), 2);
        assert_eq!(a.to_resolved_toml(), b.to_resolved_toml());
        let e = Scene::builtin()
            .with_overrides(&[
                "colloids=[{position=[5.0,10.0,10.0]},{position=[9.0,10.0,10.0]}]".into(),
            ])
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("scene key `colloids[1].position`"), "{e}");
        for bad in [
            "colloids=[]",
            "colloids=3",
            "colloids=[{position=[5.0,10.0,10.0],external_force=[nan,0.0,0.0]}]",
        ] {
            let e = Scene::builtin()
                .with_overrides(&[bad.into()])
                .unwrap_err()
                .to_string();
            assert!(e.starts_with("scene key `colloids"), "{bad}: {e}");
        }
    }
}
