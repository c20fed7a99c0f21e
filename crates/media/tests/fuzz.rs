//! Fuzz: the playlist parser on thousands of mutants of the demo playlist (with absolute paths,
//! so that its images exist); none may panic.
#![allow(clippy::unwrap_used)] // tests and benchmarks: a failed unwrap is a failed test

#[path = "../../core/tests/mutate/mod.rs"]
mod mutate;

#[test]
fn playlist_parser_never_panics() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let text = std::fs::read_to_string(root.join("data/demo/session.txt")).unwrap();
    let abs = text.replace("../../", &format!("{}/", root.display()));
    let dir = std::env::temp_dir().join(format!("diversign-fuzz-playlist-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("p.txt");
    mutate::campaign("playlist", &[abs.into_bytes()], mutate::iterations(2000), |b| {
        std::fs::write(&p, b).unwrap();
        diversign_media::open_source(&format!("playlist:{}", p.display()), 10.0).is_ok()
    });
    let _ = std::fs::remove_dir_all(&dir);
}
