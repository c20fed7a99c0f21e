//! Fuzz: the vocabulary parser on thousands of mutants of the bundled vocabulary; none may panic,
//! and through a file every refusal names the file and line.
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

#[test]
fn vocabulary_refusals_name_the_file_and_line_through_a_file() {
    let text = include_str!("../../../data/vocabulary.csv");
    let utf8 = std::cell::Cell::new(0);
    let (ok, at_line, _) = mutate::file_campaign(
        "vocabulary-file",
        &[text.as_bytes().to_vec()],
        mutate::iterations(3000),
        "csv",
        |p| {
            diversign_core::Vocabulary::load(p).map(|_| ()).map_err(|e| {
                let m = e.to_string();
                utf8.set(utf8.get() + m.contains("is not UTF-8") as usize);
                m
            })
        },
    );
    assert!(
        ok > 0 && at_line > 0 && utf8.get() > 0,
        "ok {ok}, at a line {at_line}, not UTF-8 {}",
        utf8.get()
    );
}
