//! The model files: where they are cached, how they are fetched (the pinned `mediapipe==0.10.14`
//! wheel from PyPI, through pip), and their SHA-256 check.

use crate::HandsError;
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};
use std::process::Command;

/// The pinned wheel the models come from.
pub const WHEEL: &str = "mediapipe==0.10.14";
/// pip platform tag of the wheel (the `.tflite` files are the same on every platform).
pub const WHEEL_PLATFORM: &str = "manylinux_2_17_x86_64";
/// Python version of the wheel.
pub const WHEEL_PYTHON: &str = "3.11";

/// `(file name, path inside the wheel, SHA-256)` of every model (digests from `models.sha256`).
pub const MODELS: [(&str, &str, &str); 4] = [
    (
        "hand_landmark_full.tflite",
        "mediapipe/modules/hand_landmark/hand_landmark_full.tflite",
        "11c272b891e1a99ab034208e23937a8008388cf11ed2a9d776ed3d01d0ba00e3",
    ),
    (
        "hand_landmark_lite.tflite",
        "mediapipe/modules/hand_landmark/hand_landmark_lite.tflite",
        "048edd3645c9bf7397d19a9f6e3a42957d6e414c9bea6598030a2e9b624156e6",
    ),
    (
        "palm_detection_full.tflite",
        "mediapipe/modules/palm_detection/palm_detection_full.tflite",
        "1b14e9422c6ad006cde6581a46c8b90dd573c07ab7f3934b5589e7cea3f89a54",
    ),
    (
        "palm_detection_lite.tflite",
        "mediapipe/modules/palm_detection/palm_detection_lite.tflite",
        "e9a4aaddf90dda56a87235303cf00e4c2d3fb28725f68fd88772997dac905c18",
    ),
];

/// The model cache: `$DIVERSIGN_MODELS`, else `$XDG_CACHE_HOME/diversign/models`, else
/// `~/.cache/diversign/models`.
pub fn default_dir() -> PathBuf {
    if let Some(d) = std::env::var_os("DIVERSIGN_MODELS").filter(|d| !d.is_empty()) {
        return PathBuf::from(d);
    }
    let base = std::env::var_os("XDG_CACHE_HOME")
        .filter(|d| !d.is_empty())
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cache")))
        .unwrap_or_else(|| PathBuf::from(".cache"));
    base.join("diversign").join("models")
}

/// Hex SHA-256 of bytes.
pub fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes).iter().map(|b| format!("{b:02x}")).collect()
}

fn missing(dir: &Path, name: &str, why: &str) -> HandsError {
    HandsError::Model(format!(
        "{}: {why}; run `diversign models fetch{}` to download and verify the models",
        dir.join(name).display(),
        if dir == default_dir() { String::new() } else { format!(" --dir {}", dir.display()) }
    ))
}

/// Reads one model from `dir` and checks its digest.
pub fn load(dir: &Path, name: &str) -> Result<Vec<u8>, HandsError> {
    let (_, _, digest) = MODELS
        .iter()
        .find(|(n, _, _)| *n == name)
        .ok_or_else(|| HandsError::Model(format!("unknown model {name}")))?;
    let bytes = std::fs::read(dir.join(name)).map_err(|e| missing(dir, name, &e.to_string()))?;
    let got = sha256_hex(&bytes);
    if got != *digest {
        return Err(missing(
            dir,
            name,
            &format!("SHA-256 {got} is not the pinned {digest} (corrupt or wrong file)"),
        ));
    }
    Ok(bytes)
}

/// Checks that every model is present and intact.
pub fn verify(dir: &Path) -> Result<(), HandsError> {
    for (name, _, _) in MODELS {
        load(dir, name)?;
    }
    Ok(())
}

/// Downloads the pinned wheel with `python` (`python3 -m pip download …`), extracts the four
/// models into `dir`, and verifies them. Does nothing when they are already there and intact.
pub fn fetch(dir: &Path, python: &str) -> Result<Vec<String>, HandsError> {
    if verify(dir).is_ok() {
        return Ok(Vec::new());
    }
    let io = |file: &Path| {
        let file = file.display().to_string();
        move |source| HandsError::Io { file, err: source }
    };
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let dl = dir.join(".download");
    std::fs::create_dir_all(&dl).map_err(io(&dl))?;
    let status = Command::new(python)
        .args(["-m", "pip", "download", "--no-deps", "--only-binary=:all:", "--platform", WHEEL_PLATFORM])
        .args(["--python-version", WHEEL_PYTHON, "--implementation", "cp", "--quiet", "-d"])
        .arg(&dl)
        .arg(WHEEL)
        .status()
        .map_err(|e| {
            HandsError::Model(format!("cannot run `{python} -m pip`: {e} (install Python 3 and pip)"))
        })?;
    if !status.success() {
        return Err(HandsError::Model(format!("`{python} -m pip download {WHEEL}` failed ({status})")));
    }
    let wheel = std::fs::read_dir(&dl)
        .map_err(io(&dl))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .find(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with("mediapipe-0.10.14") && n.ends_with(".whl"))
        })
        .ok_or_else(|| {
            HandsError::Model(format!("pip left no mediapipe-0.10.14 wheel in {}", dl.display()))
        })?;
    // A wheel is a zip; Python (needed for pip anyway) extracts the four members.
    let script = "import sys, zipfile\nz = zipfile.ZipFile(sys.argv[1])\nfor m, out in zip(sys.argv[3::2], sys.argv[4::2]):\n    open(sys.argv[2] + '/' + out, 'wb').write(z.read(m))\n";
    let mut cmd = Command::new(python);
    cmd.arg("-c").arg(script).arg(&wheel).arg(&dl);
    for (name, member, _) in MODELS {
        cmd.arg(member).arg(name);
    }
    let status = cmd.status().map_err(|e| HandsError::Model(format!("cannot run {python}: {e}")))?;
    if !status.success() {
        return Err(HandsError::Model(format!(
            "extracting the models from {} failed ({status})",
            wheel.display()
        )));
    }
    let mut done = Vec::new();
    for (name, _, digest) in MODELS {
        let tmp = dl.join(name);
        let bytes = std::fs::read(&tmp).map_err(io(&tmp))?;
        let got = sha256_hex(&bytes);
        if got != digest {
            return Err(HandsError::Model(format!(
                "{name} from {WHEEL} has SHA-256 {got}, expected {digest}"
            )));
        }
        let dst = dir.join(name);
        std::fs::rename(&tmp, &dst).map_err(io(&dst))?;
        done.push(name.to_string());
    }
    let _ = std::fs::remove_dir_all(&dl);
    Ok(done)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn corrupt_or_missing_models_say_how_to_fix_it() {
        let dir = std::env::temp_dir().join(format!("diversign-models-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let e = load(&dir, "palm_detection_full.tflite").unwrap_err().to_string();
        assert!(e.contains("diversign models fetch"), "{e}");
        std::fs::write(dir.join("palm_detection_full.tflite"), b"garbage").unwrap();
        let e = load(&dir, "palm_detection_full.tflite").unwrap_err().to_string();
        assert!(e.contains("SHA-256") && e.contains("diversign models fetch"), "{e}");
        assert!(load(&dir, "nope.tflite").is_err());
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn digest_of_known_bytes() {
        assert_eq!(sha256_hex(b"abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
    }
}
