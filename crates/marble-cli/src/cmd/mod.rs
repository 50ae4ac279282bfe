//! One module per command: a clap `Args` struct and `run(args)`. Shared helpers in [`common`].

pub mod analyze;
pub mod bench;
pub mod common;
pub mod export;
pub mod reproduce;
pub mod scene;
pub mod simulate;
pub mod suspensions;
pub mod sweep;
pub mod validate;
pub mod viscosity;
