//! Helpers of the binary's end-to-end tests.

use std::path::PathBuf;
use std::process::Command;

/// Runs `marble ARGS`: (exit code, stdout, stderr).
pub fn marble(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_marble"))
        .args(args)
        .output()
        .expect("binary runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// A fresh temporary directory for test `name`.
pub fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("marble-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Standard normal numbers (Box–Muller on xorshift64 from `state`, which must not be 0): the
/// synthetic trajectories' reproducible noise.
#[allow(dead_code)]
pub fn gaussian(mut state: u64) -> impl FnMut() -> f64 {
    let mut uni = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    move || {
        let (a, b) = (1.0 - uni(), uni());
        (-2.0 * a.ln()).sqrt() * (2.0 * std::f64::consts::PI * b).cos()
    }
}
