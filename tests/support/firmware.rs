//! Builds the firmware's host programs with g++ for the `firmware_*` integration tests.
//!
//! Owns compiler invocation and output placement (under cargo's per-target temp dir). Must not
//! touch the library or the sources it compiles; the cargo build itself stays free of C++.

use std::collections::HashMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Mutex;

/// Programs already built by this test binary (tests run in parallel threads).
static BUILT: Mutex<Option<HashMap<String, PathBuf>>> = Mutex::new(None);

/// Warnings are errors, as in `firmware/Makefile`.
const CXX_FLAGS: &[&str] = &["-std=c++11", "-Wall", "-Wextra", "-Werror", "-O1"];

/// The repository's `firmware/` directory.
pub fn firmware_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("firmware")
}

/// True if `g++` runs; otherwise prints a loud skip notice.
pub fn have_gxx() -> bool {
    let ok = Command::new("g++")
        .arg("--version")
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false);
    if !ok {
        // Straight to stderr: libtest captures eprintln!, and a skip must not go unnoticed.
        let _ = writeln!(
            std::io::stderr(),
            "\n!!!!!!!!!! g++ NOT FOUND: firmware test SKIPPED (install g++; .ci/run does) !!!!!!!!!!\n"
        );
    }
    ok
}

/// Compile `sources` (relative to `firmware/`) with extra `flags` into an executable `name`.
/// Built once per test binary; panics with the compiler's output if the build fails.
pub fn build(name: &str, sources: &[&str], flags: &[&str]) -> PathBuf {
    let mut built = BUILT.lock().unwrap_or_else(|e| e.into_inner());
    let built = built.get_or_insert_with(HashMap::new);
    if let Some(p) = built.get(name) {
        return p.clone();
    }
    let exe = compile(name, sources, flags);
    built.insert(name.to_string(), exe.clone());
    exe
}

/// Newest modification time of any firmware source or header (the build inputs).
fn newest_input(fw: &Path) -> Option<std::time::SystemTime> {
    [
        "common",
        "armcap_due",
        "armcap_esp32",
        "armcap_dongle",
        "host",
        "test",
    ]
    .iter()
    .filter_map(|d| std::fs::read_dir(fw.join(d)).ok())
    .flatten()
    .filter_map(|e| e.ok()?.metadata().ok()?.modified().ok())
    .max()
}

/// True if `exe` exists and is newer than every input (repeat test runs skip g++).
fn up_to_date(exe: &Path, fw: &Path) -> bool {
    let built = std::fs::metadata(exe).and_then(|m| m.modified()).ok();
    matches!((built, newest_input(fw)), (Some(b), Some(i)) if b > i)
}

fn compile(name: &str, sources: &[&str], flags: &[&str]) -> PathBuf {
    let out = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("fw-{name}"));
    let fw = firmware_dir();
    if up_to_date(&out, &fw) {
        return out;
    }
    let output = Command::new("g++")
        .current_dir(&fw)
        .args(CXX_FLAGS)
        .args(flags)
        .arg("-o")
        .arg(&out)
        .args(sources.iter().map(|s| fw.join(s)))
        .output()
        .expect("run g++");
    assert!(
        output.status.success(),
        "g++ failed for {name}:\n{}",
        String::from_utf8_lossy(&output.stderr)
    );
    out
}

/// Run a built program with `args`, asserting it exits 0; returns its stdout.
pub fn run(exe: &Path, args: &[&Path]) -> Vec<u8> {
    let output = Command::new(exe).args(args).output().expect("run program");
    assert!(
        output.status.success(),
        "{} failed ({}):\n{}",
        exe.display(),
        output.status,
        String::from_utf8_lossy(&output.stderr)
    );
    output.stdout
}
