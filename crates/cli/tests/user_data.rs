//! Nothing a user made is deleted or overwritten without `--force` (issue: never lose a user's
//! data): the demo's output folder, a recording folder, the annotated-frames folder, result
//! folders and single output files. (`hands --out` is covered in hands_parity.rs.)
#![allow(clippy::unwrap_used)] // tests and benchmarks: a failed unwrap is a failed test

mod common;
use common::*;

fn playlist() -> String {
    format!("playlist:{}", root().join("data/demo/session.txt").display())
}

#[test]
fn demo_keeps_what_is_in_its_output_folder() {
    let out = tmp("demo-keep");
    std::fs::create_dir_all(out.join("run")).unwrap();
    std::fs::write(out.join("run/my-notes.txt"), "mine").unwrap();
    std::fs::write(out.join("other.txt"), "also mine").unwrap();
    fail(&["demo", "--out", out.to_str().unwrap()], "already exist(s) (an earlier demo?); add --force");
    assert_eq!(std::fs::read_to_string(out.join("run/my-notes.txt")).unwrap(), "mine");
    // --force replaces the demo's own outputs only.
    ok(&["demo", "--out", out.to_str().unwrap(), "--force"]);
    assert!(out.join("run/recognitions.jsonl").exists());
    assert_eq!(std::fs::read_to_string(out.join("other.txt")).unwrap(), "also mine");
    // A demo that cannot run (no models where it is told to look) deletes nothing, even with
    // --force: the earlier results are all still there.
    let before: Vec<_> =
        ["input", "run/recognitions.jsonl", "annotated", "report.html"].iter().map(|p| out.join(p)).collect();
    assert!(before.iter().all(|p| p.exists()));
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_diversign"))
        .args(["demo", "--out", out.to_str().unwrap(), "--force"])
        .env("DIVERSIGN_MODELS", out.join("no-models-here"))
        .output()
        .unwrap();
    assert!(!o.status.success(), "ran without models");
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("no-models-here") && !e.contains("panicked"), "{e}");
    for p in &before {
        assert!(p.exists(), "{} deleted by a demo that could not run", p.display());
    }
}

#[test]
fn a_recording_never_goes_into_a_folder_that_holds_anything() {
    let dir = tmp("rec-keep");
    let rec = dir.join("rec");
    std::fs::create_dir_all(&rec).unwrap();
    std::fs::write(rec.join("config.json"), "{\"mine\": true}").unwrap();
    std::fs::write(rec.join("commands.jsonl"), "{\"t\":0,\"command\":\"hold\"}\n").unwrap();
    fail(
        &[
            "run",
            "--source",
            &playlist(),
            "--vehicle",
            "log",
            "--max-frames",
            "3",
            "--record",
            rec.to_str().unwrap(),
        ],
        "is not empty (it holds",
    );
    assert_eq!(std::fs::read_to_string(rec.join("config.json")).unwrap(), "{\"mine\": true}");
    assert_eq!(std::fs::read_to_string(rec.join("commands.jsonl")).unwrap().lines().count(), 1);
    // The annotated-frames folder too.
    let ann = dir.join("ann");
    std::fs::create_dir_all(&ann).unwrap();
    std::fs::write(ann.join("00000000.jpg"), "not a frame").unwrap();
    fail(
        &[
            "run",
            "--source",
            &playlist(),
            "--vehicle",
            "log",
            "--max-frames",
            "3",
            "--annotate",
            ann.to_str().unwrap(),
        ],
        "is not empty",
    );
    assert_eq!(std::fs::read(ann.join("00000000.jpg")).unwrap(), b"not a frame");
}

#[test]
fn result_folders_and_files_are_kept_without_force() {
    let dir = tmp("results");
    let log = root().join("data/sessions/example/recognitions.jsonl");
    let trials = root().join("data/sessions/example/trials.csv");
    let out = dir.join("replay");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("metrics.json"), "mine").unwrap();
    let args = |extra: &[&str]| {
        let mut v = vec![
            "replay",
            "--log",
            log.to_str().unwrap(),
            "--trials",
            trials.to_str().unwrap(),
            "--condition",
            "full",
            "--out",
            out.to_str().unwrap(),
        ];
        v.extend_from_slice(extra);
        v.iter().map(|s| s.to_string()).collect::<Vec<_>>()
    };
    fail(&strs(&args(&[])), "is not empty");
    assert_eq!(std::fs::read_to_string(out.join("metrics.json")).unwrap(), "mine");
    ok(&strs(&args(&["--force"])));
    assert_ne!(std::fs::read_to_string(out.join("metrics.json")).unwrap(), "mine");
    // A single output file.
    let pred = dir.join("pred.csv");
    std::fs::write(&pred, "mine").unwrap();
    let lm = root().join("data/landmarks/sparrow/landmarks.csv");
    fail(
        &["classify", "--landmarks", lm.to_str().unwrap(), "--out", pred.to_str().unwrap()],
        "already exists; add --force",
    );
    assert_eq!(std::fs::read_to_string(&pred).unwrap(), "mine");
    let html = dir.join("r.html");
    std::fs::write(&html, "mine").unwrap();
    fail(&["report", out.to_str().unwrap(), "--out", html.to_str().unwrap()], "already exists; add --force");
    assert_eq!(std::fs::read_to_string(&html).unwrap(), "mine");
}

#[test]
fn an_installed_binary_works_from_any_folder_without_the_source() {
    // A copy of the binary outside the source tree, run from an unrelated folder.
    let dir = tmp("installed");
    let bin = dir.join("bin/diversign");
    std::fs::create_dir_all(bin.parent().unwrap()).unwrap();
    std::fs::copy(env!("CARGO_BIN_EXE_diversign"), &bin).unwrap();
    let work = dir.join("elsewhere");
    std::fs::create_dir_all(&work).unwrap();
    let lm = work.join("lm.csv");
    std::fs::copy(root().join("data/landmarks/sparrow/landmarks.csv"), &lm).unwrap();
    let go = |args: &[&str]| {
        // Another test thread forking while the copy was open for writing holds it open in the
        // child until that child execs: the kernel says "text file busy" for a moment. Bounded
        // retry.
        let mut tries = 0;
        let o = loop {
            match std::process::Command::new(&bin).args(args).current_dir(&work).output() {
                Err(e) if e.kind() == std::io::ErrorKind::ExecutableFileBusy && tries < 100 => {
                    tries += 1;
                    std::thread::sleep(std::time::Duration::from_millis(20));
                }
                r => break r.unwrap(),
            }
        };
        assert!(o.status.success(), "{args:?}: {}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8_lossy(&o.stdout).into_owned()
    };
    assert!(go(&["refset", "stats"]).contains("| Hold |"), "the bundled reference set");
    go(&["classify", "--landmarks", "lm.csv", "--out", "pred.csv"]);
    assert_eq!(std::fs::read_to_string(work.join("pred.csv")).unwrap().lines().count(), 301);
    let out = go(&["demo", "--out", "demo"]);
    assert!(out.contains("| full |"), "{out}");
    assert!(work.join("demo/report.html").exists() && work.join("demo/input/session.txt").exists());
}

#[test]
fn the_vehicle_log_is_never_added_to_a_users_file_without_force() {
    let dir = tmp("vlog");
    let mine = dir.join("mine.jsonl");
    std::fs::write(&mine, "{\"my\": \"reference\"}\n").unwrap();
    let vehicle = format!("log:{}", mine.display());
    let args = ["run", "--source", &playlist(), "--max-frames", "30", "--vehicle", &vehicle];
    fail(&args, "exists, and diversign does not add to a file it did not create");
    assert_eq!(std::fs::read_to_string(&mine).unwrap(), "{\"my\": \"reference\"}\n");
    // A folder is named as such (not as a MAVLink connection).
    let as_dir = format!("log:{}", dir.display());
    let o = run(&["run", "--source", &playlist(), "--max-frames", "5", "--vehicle", &as_dir]);
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && e.contains("is a folder") && !e.contains("MAVLink"), "{e}");
    // With --force it appends, after what was there.
    ok(&[&args[..], &["--force"]].concat());
    let text = std::fs::read_to_string(&mine).unwrap();
    assert!(text.starts_with("{\"my\": \"reference\"}\n") && text.contains("\"command\":\"hold\""), "{text}");
}

#[test]
fn a_name_a_reference_set_cannot_hold_is_refused_before_writing() {
    // Rows without group and session columns are grouped by file and line: a file named `x,y.csv`
    // would give groups with a comma, which the written set could not be read back with.
    let dir = tmp("names");
    let src = std::fs::read_to_string(root().join("data/landmarks/sparrow/landmarks.csv")).unwrap();
    let header: Vec<&str> = src.lines().next().unwrap().split(',').collect();
    let keep: Vec<usize> =
        (0..header.len()).filter(|&i| header[i] != "group" && header[i] != "session").collect();
    let text: String = src
        .lines()
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            keep.iter().map(|&i| f[i]).collect::<Vec<_>>().join(",") + "\n"
        })
        .collect();
    let input = dir.join("x,y.csv");
    std::fs::write(&input, text).unwrap();
    let out = dir.join("set.csv");
    fail(
        &["refset", "build", "--from", input.to_str().unwrap(), "--out", out.to_str().unwrap()],
        "contains a comma, which a reference set's CSV cannot hold",
    );
    assert!(!out.exists(), "a set that could not be read back was written");
    // The same rows from a plain file name build a set that loads again.
    let plain = dir.join("plain.csv");
    std::fs::copy(&input, &plain).unwrap();
    ok(&["refset", "build", "--from", plain.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    ok(&["refset", "stats", out.to_str().unwrap()]);
}
