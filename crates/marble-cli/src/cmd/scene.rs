//! `marble scene`: the built-in scene as TOML.

use super::common::Failure;
use marble_core::scene::builtin_scene_text;
use std::process::ExitCode;

#[derive(clap::Args)]
pub struct Args {}

pub fn run(_: Args) -> Result<ExitCode, Failure> {
    print!("{}", builtin_scene_text());
    Ok(ExitCode::SUCCESS)
}
