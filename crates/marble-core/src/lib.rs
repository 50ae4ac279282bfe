//! marble-core: the marble colloid model of Zhou & Schmid in a DPD solvent.
//!
//! Data flow: [`scene::Scene`] (validated, immutable) → [`sim::Simulation`] (mutable state and
//! the time step) → [`run::run`] (equilibration, production, statistics) → frames streamed by
//! [`frames::FrameWriter`] and read back by [`frames::TrajectoryReader`].
//!
//! Units are reduced: σ (length), m (mass, the bead mass is 1), ε (energy), τ = σ√(m/ε).
//!
//! # Determinism contract
//! For a given scene (seed included) the trajectory is a pure function of the scene:
//! * every random number is drawn from Philox4x32-10 keyed by the seed and counted by
//!   (step, stream, min id, max id) ([`philox`]), never from a sequential generator shared by
//!   threads; the initial state too (stream `Initial`, counted by bead id, see
//!   [`sim::Simulation::new`]), so it depends on no library's generator;
//! * every force is a sum in an order fixed by the state: the pair loop runs over blocks of
//!   cells in 8 colours whose blocks write to disjoint beads ([`colour`]), other parallel loops
//!   work on fixed chunks of [`solvent::CHUNK`] beads, and all reductions add per-block or
//!   per-chunk partial sums in a fixed order;
//! * so the frames are bit-identical for any thread count, and for a run resumed from a
//!   checkpoint. Nothing in the output depends on the wall clock, the host or the thread count.
//!
//! This crate prints nothing; the `marble` binary owns all output.

// Kernels index several parallel arrays by the same loop variable and take many slices.
#![allow(clippy::needless_range_loop, clippy::too_many_arguments)]

pub mod cells;
pub mod checkpoint;
pub mod colloid;
pub mod colour;
pub mod export;
pub mod frames;
pub mod gsd;
pub mod neighbours;
pub mod philox;
pub mod run;
pub mod scene;
pub mod sim;
pub mod solvent;
pub mod stats;
pub mod team;
pub mod viscosity;
