//! Helpers shared by the CLI integration tests: run the built binary, expect success or a clear
//! failure, scratch folders, and the JSONL files a run or replay writes.
#![allow(dead_code)]
#![allow(clippy::unwrap_used)] // tests and benchmarks: a failed unwrap is a failed test

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Runs the `diversign` binary with `args`.
pub fn run(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_diversign")).args(args).output().unwrap()
}

/// Borrowed views of owned arguments, for [`run`], [`ok`] and [`fail`].
pub fn strs(args: &[String]) -> Vec<&str> {
    args.iter().map(String::as_str).collect()
}

/// Runs `args`, asserts success, returns stdout.
pub fn ok(args: &[&str]) -> String {
    let o = run(args);
    assert!(o.status.success(), "{args:?}: {}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// Runs `args`, asserts a non-zero exit whose stderr contains `needle` and no panic.
pub fn fail(args: &[&str], needle: &str) {
    let o = run(args);
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "expected failure: {args:?}");
    assert!(e.contains(needle), "stderr {e:?} lacks {needle:?}");
    assert!(!e.contains("panicked"), "{e}");
}

/// A fresh scratch folder, unique to this test binary, process and `name`.
pub fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!(
        "diversign-{}-{}-{name}",
        env!("CARGO_CRATE_NAME"),
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The repository root.
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Every line of a JSONL file, parsed.
pub fn lines(p: &Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(p).unwrap().lines().map(|l| serde_json::from_str(l).unwrap()).collect()
}

/// (t, command) of every line of a commands.jsonl.
pub fn commands(p: &Path) -> Vec<(f64, String)> {
    lines(p)
        .into_iter()
        .map(|v| (v["t"].as_f64().unwrap(), v["command"].as_str().unwrap().to_string()))
        .collect()
}

/// `diversign replay --log LOG --condition C --out OUT`, asserted to succeed.
pub fn replay(log: &Path, condition: &str, out: &Path) {
    ok(&["replay", "--log", log.to_str().unwrap(), "--condition", condition, "--out", out.to_str().unwrap()]);
}

/// `diversign run --source SOURCE --vehicle log --record REC`, asserted to succeed; returns the
/// recorded recognitions.
pub fn record(source: &Path, rec: &Path) -> Vec<serde_json::Value> {
    ok(&["run", "--source", source.to_str().unwrap(), "--vehicle", "log", "--record", rec.to_str().unwrap()]);
    lines(&rec.join("recognitions.jsonl"))
}
