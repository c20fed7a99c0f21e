//! Fuzz: the vocabulary parser on thousands of mutants of the bundled vocabulary; none may panic.
#![allow(clippy::unwrap_used)] // tests and benchmarks: a failed unwrap is a failed test

mod mutate;

#[test]
fn vocabulary_parser_never_panics() {
    let text = include_str!("../../../data/vocabulary.csv");
    let old =
        "gesture,command,hands,confirm_s,shape\nHold,hold,1,0,open palm\nDiving,descend,1,0,thumbs down\n";
    let inputs = vec![text.as_bytes().to_vec(), old.as_bytes().to_vec()];
    let (ok, refused) = mutate::campaign("vocabulary", &inputs, mutate::iterations(5000), |b| {
        diversign_core::Vocabulary::parse(&String::from_utf8_lossy(b), "v.csv").is_ok()
    });
    assert!(ok > 0 && refused > 0, "the mutants reach both outcomes");
}
