//! docs/cli.md is the binary's own help: regenerated here and compared, so the reference never
//! drifts from the flags.
#![allow(clippy::unwrap_used)] // tests and benchmarks: a failed unwrap is a failed test

mod common;
use common::*;

#[test]
fn cli_reference_matches_the_binary() {
    let out = tmp("cli-doc").join("cli.md");
    let o = std::process::Command::new(root().join("scripts/make-cli-doc"))
        .args([out.to_str().unwrap(), env!("CARGO_BIN_EXE_diversign")])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let built = std::fs::read_to_string(&out).unwrap();
    let committed = std::fs::read_to_string(root().join("docs/cli.md")).unwrap();
    assert!(built == committed, "docs/cli.md is stale: run scripts/make-cli-doc");
}
