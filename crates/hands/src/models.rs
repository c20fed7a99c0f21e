//! The model files and the LiteRT runtime: where they are cached, how they are fetched (the pinned
//! `mediapipe==0.10.14` and `ai-edge-litert==2.2.0` wheels from PyPI, through pip), and their
//! SHA-256 check.

use crate::HandsError;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The pinned wheel the models come from.
pub const WHEEL: &str = "mediapipe==0.10.14";
/// pip platform tag of the wheel (the `.tflite` files are the same on every platform).
pub const WHEEL_PLATFORM: &str = "manylinux_2_17_x86_64";
/// Python version of the wheel.
pub const WHEEL_PYTHON: &str = "3.11";

/// `(file name, path inside the wheel, SHA-256)` of every model (the digests of the files in the pinned wheel).
pub const MODELS: [(&str, &str, &str); 7] = [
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
    (
        "pose_detection.tflite",
        "mediapipe/modules/pose_detection/pose_detection.tflite",
        "9ba9dd3d42efaaba86b4ff0122b06f29c4122e756b329d89dca1e297fd8f866c",
    ),
    (
        "pose_landmark_full.tflite",
        "mediapipe/modules/pose_landmark/pose_landmark_full.tflite",
        "e9a5c5cb17f736fafd4c2ec1da3b3d331d6edbe8a0d32395855aeb2cdfd64b9f",
    ),
    (
        "hand_recrop.tflite",
        "mediapipe/modules/holistic_landmark/hand_recrop.tflite",
        "67d996ce96f9d36fe17d2693022c6da93168026ab2f028f9e2365398d8ac7d5d",
    ),
];

/// The pinned LiteRT runtime wheel (its `libLiteRt.so` matches the v2.2.0 C headers).
pub const LITERT_WHEEL: &str = "ai-edge-litert==2.2.0";
/// File name of the LiteRT library in the cache.
pub const LITERT_LIB: &str = "libLiteRt.so";
const LITERT_MEMBER: &str = "ai_edge_litert/libLiteRt.so";

/// pip platform tag and SHA-256 of `libLiteRt.so` for this machine's architecture.
pub fn litert_target() -> Option<(&'static str, &'static str)> {
    match std::env::consts::ARCH {
        "x86_64" => Some((
            "manylinux_2_27_x86_64",
            "0eb5067e9fc86a622953fd3fb077db95b1010e5e5fd4dc5d31ec52bcd045c9fd",
        )),
        "aarch64" => Some((
            "manylinux_2_27_aarch64",
            "fb21752e51cb9def7e154ccc65c7a12460d2c3c3116a50b4bb42e24dbc96128c",
        )),
        _ => None,
    }
}

/// The cached LiteRT library, if present and intact.
pub fn litert_library(dir: &Path) -> Result<PathBuf, HandsError> {
    let (_, digest) = litert_target()
        .ok_or_else(|| HandsError::Model(format!("no LiteRT build for {}", std::env::consts::ARCH)))?;
    let p = dir.join(LITERT_LIB);
    let bytes = std::fs::read(&p).map_err(|e| missing(dir, LITERT_LIB, &e.to_string()))?;
    let got = sha256_hex(&bytes);
    if got != digest {
        return Err(missing(dir, LITERT_LIB, &format!("SHA-256 {got} is not the pinned {digest}")));
    }
    Ok(p)
}

/// Where an installed package keeps the models it carries, verified when it was built (the
/// topside .deb: deploy/topside/README.md).
pub const PACKAGE_DIR: &str = "/usr/share/diversign/models";

/// The models read by default: `$DIVERSIGN_MODELS`, else the user's cache ([`cache_dir`]), else
/// a package's [`PACKAGE_DIR`] when the cache holds no models and the package's folder does.
pub fn default_dir() -> PathBuf {
    if let Some(d) = std::env::var_os("DIVERSIGN_MODELS").filter(|d| !d.is_empty()) {
        return PathBuf::from(d);
    }
    let cache = cache_dir();
    let first = MODELS[0].0;
    if !cache.join(first).exists() && Path::new(PACKAGE_DIR).join(first).exists() {
        return PathBuf::from(PACKAGE_DIR);
    }
    cache
}

/// Where `models fetch` writes by default: `$DIVERSIGN_MODELS`, else
/// `$XDG_CACHE_HOME/diversign/models`, else `~/.cache/diversign/models`.
pub fn cache_dir() -> PathBuf {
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

pub use crate::digest::sha256_hex;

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

/// `(float model, activation ranges (JSON), SHA-256 of the int8 model derived from both)`: the
/// ranges are measured by `scripts/calibrate-int8` on real photos and bundled; the int8 model is
/// made from them and the verified float file ([`crate::tflite::int8::quantize`]) and cached.
pub const INT8: [(&str, &str, &str); 4] = [
    (
        "hand_landmark_full.tflite",
        include_str!("../calibration/hand_landmark_full.json"),
        "b5452bcbd2bb48fa70232d4309e8c20cd0c0633e39670c1005c9167d1fa72d13",
    ),
    (
        "hand_landmark_lite.tflite",
        include_str!("../calibration/hand_landmark_lite.json"),
        "2db57d3aa6e267d088abf77d39a8726ad90769680f46494dc3436a9688282f53",
    ),
    (
        "palm_detection_full.tflite",
        include_str!("../calibration/palm_detection_full.json"),
        "5407fe920d6cc19b70f2d2b61c9685cd9575718daa3cef4ef334829445bddde6",
    ),
    (
        "palm_detection_lite.tflite",
        include_str!("../calibration/palm_detection_lite.json"),
        "6f42518bbffd9bd08945b26dd1b65d163795a563f503f86e1a1c23e4f2cc3d97",
    ),
];

/// The cache file of a model's int8 version: `hand_landmark_full.int8.tflite`.
pub fn int8_name(name: &str) -> String {
    format!("{}.int8.tflite", name.trim_end_matches(".tflite"))
}

/// The int8 version of model `name` from `dir`: the cached file when its digest is the pinned
/// one, else derived again from the verified float model and the bundled ranges, checked against
/// the pin and cached (temporary name, then rename).
pub fn load_int8(dir: &Path, name: &str) -> Result<Vec<u8>, HandsError> {
    let (_, ranges, digest) = INT8
        .iter()
        .find(|(n, _, _)| *n == name)
        .ok_or_else(|| HandsError::Model(format!("no int8 version of {name}")))?;
    let path = dir.join(int8_name(name));
    if let Ok(bytes) = std::fs::read(&path) {
        if sha256_hex(&bytes) == *digest {
            return Ok(bytes);
        }
    }
    let ranges: crate::tflite::int8::Ranges = serde_json::from_str(ranges)
        .map_err(|e| HandsError::Model(format!("bundled int8 ranges of {name}: {e}")))?;
    let bytes = crate::tflite::int8::quantize(&load(dir, name)?, &ranges)?;
    let got = sha256_hex(&bytes);
    if got != *digest {
        return Err(HandsError::Model(format!(
            "the int8 version of {name} came out with SHA-256 {got}, not the pinned {digest}"
        )));
    }
    // The cache is an optimisation: a read-only cache still gets the (verified) model.
    let _ = diversign_core::files::write_new(&path, &bytes, true);
    Ok(bytes)
}

/// Checks that every model is present and intact.
pub fn verify(dir: &Path) -> Result<(), HandsError> {
    for (name, _, _) in MODELS {
        load(dir, name)?;
    }
    Ok(())
}

/// Downloads `wheel` for `platform` with pip into `dl` and returns its path.
fn download_wheel(
    python: &str,
    wheel: &str,
    platform: &str,
    prefix: &str,
    dl: &Path,
) -> Result<PathBuf, HandsError> {
    let status = Command::new(python)
        .args(["-m", "pip", "download", "--no-deps", "--only-binary=:all:", "--platform", platform])
        .args(["--python-version", WHEEL_PYTHON, "--implementation", "cp", "--quiet", "-d"])
        .arg(dl)
        .arg(wheel)
        .status()
        .map_err(|e| {
            HandsError::Model(format!("cannot run `{python} -m pip`: {e} (install Python 3 and pip)"))
        })?;
    if !status.success() {
        return Err(HandsError::Model(format!("`{python} -m pip download {wheel}` failed ({status})")));
    }
    std::fs::read_dir(dl)
        .map_err(|e| HandsError::Io { file: dl.display().to_string(), err: e })?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .find(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with(prefix) && n.ends_with(".whl"))
        })
        .ok_or_else(|| HandsError::Model(format!("pip left no {prefix} wheel in {}", dl.display())))
}

/// Extracts `(member, file name)` pairs of a wheel (a zip) into `dl` with Python's zipfile.
fn extract(python: &str, wheel: &Path, dl: &Path, members: &[(&str, &str)]) -> Result<(), HandsError> {
    let script = "import sys, zipfile\nz = zipfile.ZipFile(sys.argv[1])\nfor m, out in zip(sys.argv[3::2], sys.argv[4::2]):\n    open(sys.argv[2] + '/' + out, 'wb').write(z.read(m))\n";
    let mut cmd = Command::new(python);
    cmd.arg("-c").arg(script).arg(wheel).arg(dl);
    for (member, name) in members {
        cmd.arg(member).arg(name);
    }
    let status = cmd.status().map_err(|e| HandsError::Model(format!("cannot run {python}: {e}")))?;
    if !status.success() {
        return Err(HandsError::Model(format!("extracting from {} failed ({status})", wheel.display())));
    }
    Ok(())
}

/// Checks `dl/name` against `digest` and moves it into `dir`.
fn install(dl: &Path, dir: &Path, name: &str, digest: &str, origin: &str) -> Result<(), HandsError> {
    let tmp = dl.join(name);
    let bytes =
        std::fs::read(&tmp).map_err(|e| HandsError::Io { file: tmp.display().to_string(), err: e })?;
    let got = sha256_hex(&bytes);
    if got != digest {
        return Err(HandsError::Model(format!("{name} from {origin} has SHA-256 {got}, expected {digest}")));
    }
    let dst = dir.join(name);
    std::fs::rename(&tmp, &dst).map_err(|e| HandsError::Io { file: dst.display().to_string(), err: e })
}

/// Downloads the pinned wheels with `python` (`python3 -m pip download …`), extracts the
/// models (and, with `litert`, the LiteRT library where LiteRT has a build for this architecture:
/// [`litert_target`]) into `dir`, and verifies them. What is already there and intact is not
/// fetched again. Returns the files fetched.
pub fn fetch(dir: &Path, python: &str, litert: bool) -> Result<Vec<String>, HandsError> {
    let need_models = verify(dir).is_err();
    let need_litert = litert && litert_target().is_some() && litert_library(dir).is_err();
    if !need_models && !need_litert {
        return Ok(Vec::new());
    }
    let io = |file: &Path, err| HandsError::Io { file: file.display().to_string(), err };
    std::fs::create_dir_all(dir).map_err(|e| io(dir, e))?;
    let dl = dir.join(".download");
    std::fs::create_dir_all(&dl).map_err(|e| io(&dl, e))?;
    let mut done = Vec::new();
    if need_models {
        let wheel = download_wheel(python, WHEEL, WHEEL_PLATFORM, "mediapipe-0.10.14", &dl)?;
        let members: Vec<(&str, &str)> = MODELS.iter().map(|(n, m, _)| (*m, *n)).collect();
        extract(python, &wheel, &dl, &members)?;
        for (name, _, digest) in MODELS {
            install(&dl, dir, name, digest, WHEEL)?;
            done.push(name.to_string());
        }
    }
    if need_litert {
        let (platform, digest) = litert_target()
            .ok_or_else(|| HandsError::Model(format!("no LiteRT wheel for {}", std::env::consts::ARCH)))?;
        let wheel = download_wheel(python, LITERT_WHEEL, platform, "ai_edge_litert-2.2.0", &dl)?;
        extract(python, &wheel, &dl, &[(LITERT_MEMBER, LITERT_LIB)])?;
        install(&dl, dir, LITERT_LIB, digest, LITERT_WHEEL)?;
        done.push(LITERT_LIB.to_string());
    }
    let _ = std::fs::remove_dir_all(&dl);
    Ok(done)
}

/// `models fetch`: fetches what is missing into `dir` and says what was done, one line each.
pub fn fetch_report(dir: &Path, python: &str, litert: bool) -> Result<Vec<String>, HandsError> {
    let got = fetch(dir, python, litert)?;
    let mut lines = vec![if got.is_empty() {
        format!("models already present and verified in {}", dir.display())
    } else {
        format!("fetched and verified {} into {}", got.join(", "), dir.display())
    }];
    if litert && litert_target().is_none() {
        lines.push(format!(
            "no LiteRT build exists for {}: the tract backend runs the same models",
            std::env::consts::ARCH
        ));
    }
    Ok(lines)
}

/// `models verify`: the models present and intact, and the runtime library absent (the system's
/// XNNPACK or tract is used) or present and loadable — wrong is an error. One line per finding.
pub fn verify_report(dir: &Path) -> Result<Vec<String>, HandsError> {
    verify(dir)?;
    let mut lines = vec![format!("all {} models present and verified in {}", MODELS.len(), dir.display())];
    if !dir.join(LITERT_LIB).exists() {
        let fallback = match crate::xnnpack::library() {
            Ok(lib) => format!("the system's XNNPACK will be used: {lib}"),
            Err(_) => "the tract backend will be used: no system XNNPACK either".to_string(),
        };
        lines.push(format!(
            "LiteRT runtime not in {} ({fallback}; `diversign models fetch` gets LiteRT where it has a build)",
            dir.display()
        ));
    } else {
        let p = litert_library(dir)?;
        crate::litert::LiteRt::load(&p).map_err(|e| {
            HandsError::Model(format!("{}: the LiteRT runtime does not load: {e}", p.display()))
        })?;
        lines.push(format!("LiteRT runtime present, verified and loadable: {}", p.display()));
    }
    Ok(lines)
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
}
