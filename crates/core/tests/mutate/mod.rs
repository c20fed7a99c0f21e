//! A deterministic mutator for the parser fuzz tests: real fixture bytes changed the ways files
//! go wrong (bits flipped, bytes overwritten, chunks cut, duplicated or moved, lines dropped or
//! doubled, numbers replaced by extreme values, a byte-order mark, the file cut short). Each test
//! feeds thousands of mutants to one parser and asserts that none panics; [`file_campaign`] also
//! feeds the raw bytes (invalid UTF-8 included) through a file and asserts that every refusal
//! names the file and a line it has. Shared by the crates'
//! `tests/fuzz.rs` through `#[path]`; `DIVERSIGN_FUZZ_ITERS` sets the count for a longer campaign
//! (`scripts/fuzz`).
#![allow(dead_code)]
#![allow(clippy::unwrap_used)] // tests and benchmarks: a failed unwrap is a failed test

/// The project's seeded generator.
pub use diversign_core::rng::SplitMix64 as Rng;

const EXTREMES: [&str; 14] = [
    "NaN",
    "inf",
    "-inf",
    "1e308",
    "-1e308",
    "1e-310",
    "0",
    "-0",
    "-1",
    "18446744073709551616",
    "",
    "x",
    "1e20",
    "0.0000001",
];

/// Iterations: `DIVERSIGN_FUZZ_ITERS`, else `default`.
pub fn iterations(default: usize) -> usize {
    std::env::var("DIVERSIGN_FUZZ_ITERS").ok().and_then(|v| v.parse().ok()).unwrap_or(default)
}

/// One mutant of `input`.
pub fn mutate(input: &[u8], rng: &mut Rng) -> Vec<u8> {
    let mut v = input.to_vec();
    let rounds = 1 + rng.below(4);
    for _ in 0..rounds {
        let n = v.len();
        match rng.below(12) {
            0 if n > 0 => {
                let i = rng.below(n);
                v[i] ^= 1 << rng.below(8);
            }
            1 if n > 0 => {
                let i = rng.below(n);
                v[i] = rng.next_u64() as u8;
            }
            2 if n > 0 => v.truncate(rng.below(n)),
            3 if n > 1 => {
                let a = rng.below(n);
                let b = (a + 1 + rng.below(256)).min(n);
                v.drain(a..b);
            }
            4 if n > 1 => {
                let a = rng.below(n);
                let b = (a + 1 + rng.below(512)).min(n);
                let chunk: Vec<u8> = v[a..b].to_vec();
                let at = rng.below(v.len());
                v.splice(at..at, chunk);
            }
            5 => {
                let at = rng.below(n + 1);
                let junk: Vec<u8> = (0..1 + rng.below(64)).map(|_| rng.next_u64() as u8).collect();
                v.splice(at..at, junk);
            }
            6 | 7 => {
                // Replace a number-looking token with an extreme value.
                let text = String::from_utf8_lossy(&v).into_owned();
                let starts: Vec<usize> = text
                    .char_indices()
                    .filter(|(i, c)| {
                        c.is_ascii_digit() && (*i == 0 || !text.as_bytes()[i - 1].is_ascii_alphanumeric())
                    })
                    .map(|(i, _)| i)
                    .collect();
                if !starts.is_empty() {
                    let s = starts[rng.below(starts.len())];
                    let e = text[s..]
                        .find(|c: char| !(c.is_ascii_digit() || c == '.' || c == 'e' || c == '-'))
                        .map_or(text.len(), |k| s + k);
                    let rep = EXTREMES[rng.below(EXTREMES.len())];
                    v = format!("{}{rep}{}", &text[..s], &text[e..]).into_bytes();
                }
            }
            8 => {
                // Drop, double or swap lines.
                let text = String::from_utf8_lossy(&v).into_owned();
                let mut lines: Vec<&str> = text.split('\n').collect();
                if lines.len() > 1 {
                    let i = rng.below(lines.len());
                    match rng.below(3) {
                        0 => {
                            lines.remove(i);
                        }
                        1 => lines.insert(i, lines[i]),
                        _ => {
                            let j = rng.below(lines.len());
                            lines.swap(i, j);
                        }
                    }
                    v = lines.join("\n").into_bytes();
                }
            }
            9 => v.splice(0..0, "\u{feff}".bytes()).for_each(drop),
            10 if n > 0 => {
                // A field separator or quote where it does not belong.
                let i = rng.below(n);
                v[i] = [b',', b'"', b'\n', b'{', b'}', b':', b'#', b' ', 0][rng.below(9)];
            }
            _ => {
                // A long run of one byte (an oversized value).
                let at = rng.below(n + 1);
                let b = [b'9', b'a', b',', b' '][rng.below(4)];
                let run = vec![b; 1 + rng.below(100_000)];
                v.splice(at..at, run);
            }
        }
    }
    v
}

/// Feeds `n` mutants of each input to `parse`; panics (with the mutant saved to a file) if one
/// makes it panic. Returns how many mutants were accepted and how many refused.
pub fn campaign(name: &str, inputs: &[Vec<u8>], n: usize, parse: impl Fn(&[u8]) -> bool) -> (usize, usize) {
    let mut rng = Rng(0x5EED ^ name.bytes().fold(0u64, |h, b| h.wrapping_mul(131).wrapping_add(b as u64)));
    let (mut ok, mut refused) = (0, 0);
    for i in 0..n {
        let input = &inputs[i % inputs.len()];
        let m = mutate(input, &mut rng);
        match std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| parse(&m))) {
            Ok(true) => ok += 1,
            Ok(false) => refused += 1,
            Err(e) => {
                let p = std::env::temp_dir().join(format!("diversign-fuzz-{name}-{i}.bin"));
                let _ = std::fs::write(&p, &m);
                let msg = e
                    .downcast_ref::<String>()
                    .cloned()
                    .or_else(|| e.downcast_ref::<&str>().map(|s| s.to_string()));
                panic!("{name}: mutant {i} panicked ({msg:?}); saved to {}", p.display());
            }
        }
    }
    eprintln!("{name}: {n} mutants, {ok} parsed, {refused} refused with an error, 0 panics");
    (ok, refused)
}

/// Like [`campaign`], through a file: each mutant's raw bytes (invalid UTF-8 included, never made
/// lossy) are written to a temporary `.{ext}` file that `read` loads. Every refusal must name
/// that file first (`FILE: …` or `FILE:LINE: …`) and, when it names a line, one the mutant has;
/// a panic or a message that does not say where fails the test with the mutant saved. Returns
/// how many mutants loaded, how many were refused naming a line, and how many naming the file.
pub fn file_campaign(
    name: &str,
    inputs: &[Vec<u8>],
    n: usize,
    ext: &str,
    read: impl Fn(&std::path::Path) -> Result<(), String>,
) -> (usize, usize, usize) {
    let dir = std::env::temp_dir().join(format!("diversign-fuzz-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!("input.{ext}"));
    let file = path.display().to_string();
    let mut rng = Rng(0xF11E ^ name.bytes().fold(0u64, |h, b| h.wrapping_mul(131).wrapping_add(b as u64)));
    let (mut ok, mut at_line, mut at_file) = (0, 0, 0);
    for i in 0..n {
        let m = mutate(&inputs[i % inputs.len()], &mut rng);
        std::fs::write(&path, &m).unwrap();
        let fail = |why: String| -> ! {
            let p = std::env::temp_dir().join(format!("diversign-fuzz-{name}-{i}.{ext}"));
            let _ = std::fs::write(&p, &m);
            panic!("{name}: mutant {i}: {why}; saved to {}", p.display());
        };
        let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| read(&path)));
        match r {
            Ok(Ok(())) => ok += 1,
            Ok(Err(msg)) => {
                let Some(rest) = msg.strip_prefix(&file).and_then(|r| r.strip_prefix(':')) else {
                    fail(format!("the refusal does not start with the file's name: {msg:?}"));
                };
                let digits: String = rest.chars().take_while(char::is_ascii_digit).collect();
                if digits.is_empty() {
                    at_file += 1;
                } else {
                    let line: usize = digits.parse().unwrap_or(usize::MAX);
                    let lines = m.split(|&b| b == b'\n').count();
                    if line == 0 || line > lines {
                        fail(format!("line {line} of a {lines}-line input: {msg:?}"));
                    }
                    at_line += 1;
                }
            }
            Err(e) => {
                let msg = e
                    .downcast_ref::<String>()
                    .cloned()
                    .or_else(|| e.downcast_ref::<&str>().map(|s| s.to_string()));
                fail(format!("panicked ({msg:?})"));
            }
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
    eprintln!("{name}: {n} mutants through a file, {ok} loaded, {at_line} refused at a line, {at_file} for the file, 0 panics");
    (ok, at_line, at_file)
}
