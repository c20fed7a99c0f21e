//! `diversign serve DIR`: recordings and reports browsed offline. Lists the recordings under a
//! folder (any folder holding a `recognitions.jsonl`, four levels deep at most), and for one
//! recording its summary, its timeline (label, nearest class, gate ratio and the logic's phase per
//! frame), its commands and markers, and its annotated frames; serves the reports and figures
//! under the folder as files. Read-only: nothing under the folder is written.
//!
//! Memory stays bounded for any recording: files are read line by line, timelines are thinned to
//! [`MAX_POINTS`] points, frame lists to [`MAX_FRAMES`] names.

use crate::http::{Handler, Reply, Request, Response, Server};
use crate::ConsoleError;
use diversign_wire::{
    as_written, files, CommandRecord, EndRecord, LabelLine, MarkRecord, RunInfo, StateRecord,
};
use serde::Serialize;
use serde_json::{json, Value};
use std::io::{BufRead, Read, Write};
use std::net::SocketAddr;
use std::path::{Path, PathBuf};

/// Points of a timeline at most (longer recordings are thinned evenly).
pub const MAX_POINTS: usize = 20_000;
/// Annotated frames listed at most.
pub const MAX_FRAMES: usize = 100_000;
/// Folder levels searched for recordings.
pub const MAX_DEPTH: usize = 4;
/// Folders visited at most when looking for recordings.
pub const MAX_DIRS: usize = 10_000;
/// Largest file served, bytes.
pub const MAX_FILE: u64 = 256 * 1024 * 1024;

/// A recording found under the folder.
#[derive(Clone, Debug, Serialize)]
pub struct SessionSummary {
    /// Its path relative to the folder (`/`-separated): the id in URLs.
    pub id: String,
    /// The source it ran on.
    pub source: Option<String>,
    /// The interaction condition.
    pub condition: Option<String>,
    /// The vehicle sink.
    pub vehicle: Option<String>,
    /// Frames recorded.
    pub frames: usize,
    /// First and last frame times, seconds.
    pub span_s: Option<[f64; 2]>,
    /// Commands recorded.
    pub commands: usize,
    /// Why the run ended (absent: it did not end cleanly, or it is not a run's recording).
    pub end: Option<String>,
    /// Annotated frames found for it.
    pub annotated: usize,
    /// A run's recording (it has the `config.json` a run writes first); `false`: a recognition log
    /// only (an evaluation input such as the demo's real-clip sessions), which has no end to miss.
    pub recording: bool,
}

/// Thins a growing series to at most `max` points: every `stride`-th point is kept, and the
/// stride doubles whenever the kept points reach `max`.
struct Thinner<T> {
    points: Vec<T>,
    stride: usize,
    seen: usize,
    max: usize,
}

impl<T> Thinner<T> {
    fn new(max: usize) -> Thinner<T> {
        Thinner { points: Vec::new(), stride: 1, seen: 0, max: max.max(2) }
    }

    fn push(&mut self, p: T) {
        if self.seen.is_multiple_of(self.stride) {
            self.points.push(p);
            if self.points.len() >= self.max {
                let mut i = 0;
                self.points.retain(|_| {
                    i += 1;
                    i % 2 == 1
                });
                self.stride *= 2;
            }
        }
        self.seen += 1;
    }
}

/// One frame of a timeline.
#[derive(Clone, Debug, Serialize)]
pub struct TimelinePoint {
    /// Seconds.
    pub t: f64,
    /// The label handed to the logic.
    pub label: String,
    /// The class decided about.
    pub candidate: Option<String>,
    /// Distance over the class's gates.
    pub gate_ratio: Option<f64>,
    /// The frame's name.
    pub name: Option<String>,
}

impl TimelinePoint {
    /// A recording's line, read as the wire's [`LabelLine`]: the frame's name from `name`, or
    /// from an older recording's `frame`.
    fn read(line: &str) -> Result<TimelinePoint, serde_json::Error> {
        use serde::de::Error as _;
        let l: LabelLine = serde_json::from_str(line)?;
        let t = l.seconds().ok_or_else(|| serde_json::Error::missing_field("t"))?;
        let name = l.frame_name();
        let label = l.label.ok_or_else(|| serde_json::Error::missing_field("label"))?.into_owned();
        Ok(TimelinePoint {
            t,
            label,
            candidate: l.candidate.map(|c| c.into_owned()),
            gate_ratio: l.gate_ratio,
            name,
        })
    }
}

/// The logic's state at a frame.
#[derive(Clone, Debug, Serialize)]
pub struct PhasePoint {
    /// Seconds.
    pub t: f64,
    /// Phase.
    pub phase: String,
    /// Holding station.
    pub holding: bool,
    /// Depth of the simulated vehicle, when known.
    pub depth: Option<f64>,
}

fn read_lines(path: &Path, mut each: impl FnMut(&str)) -> (usize, usize) {
    let Ok(f) = std::fs::File::open(path) else { return (0, 0) };
    let (mut n, mut bad) = (0, 0);
    let mut r = std::io::BufReader::new(f);
    let mut line = String::new();
    loop {
        line.clear();
        // Lines are bounded by what a recorder writes; a longer one (not ours) is skipped.
        match std::io::Read::take(&mut r, 4 * 1024 * 1024).read_line(&mut line) {
            Ok(0) | Err(_) => break,
            Ok(_) if !line.ends_with('\n') && line.len() >= 4 * 1024 * 1024 => {
                bad += 1;
                line.clear();
                // Skip the rest of the over-long line, a buffer at a time (never holding it).
                if skip_line(&mut r).is_err() {
                    break;
                }
            }
            Ok(_) => {
                let l = line.trim();
                if !l.is_empty() {
                    n += 1;
                    each(l);
                }
            }
        }
    }
    (n, bad)
}

/// Consumes the rest of a line without keeping it.
fn skip_line(r: &mut impl BufRead) -> std::io::Result<()> {
    loop {
        let buf = r.fill_buf()?;
        if buf.is_empty() {
            return Ok(());
        }
        match buf.iter().position(|&b| b == b'\n') {
            Some(i) => {
                r.consume(i + 1);
                return Ok(());
            }
            None => {
                let n = buf.len();
                r.consume(n);
            }
        }
    }
}

fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> Option<T> {
    let meta = std::fs::metadata(path).ok()?;
    if meta.len() > 1024 * 1024 {
        return None;
    }
    serde_json::from_str(&std::fs::read_to_string(path).ok()?).ok()
}

/// Serves a folder of recordings and reports.
pub struct Browser {
    root: PathBuf,
    /// Served on loopback: requests must name a loopback Host.
    loopback: bool,
}

impl Browser {
    /// Browses `root` (an existing folder).
    pub fn new(root: &Path) -> Result<Browser, ConsoleError> {
        let root = root
            .canonicalize()
            .map_err(|e| ConsoleError::Folder { path: root.display().to_string(), why: e.to_string() })?;
        if !root.is_dir() {
            return Err(ConsoleError::Folder {
                path: root.display().to_string(),
                why: "not a folder".into(),
            });
        }
        Ok(Browser { root, loopback: true })
    }

    /// The same browser answering only to a loopback `Host` (`true`) or to any (`false`): what
    /// a console that mounts it decided for itself.
    pub fn on_loopback(mut self, loopback: bool) -> Browser {
        self.loopback = loopback;
        self
    }

    /// Starts serving on `addr`.
    pub fn serve(mut self, addr: SocketAddr) -> Result<Server, ConsoleError> {
        // On loopback, answer only to a loopback Host (as the live console does): a page on
        // another site that rebinds its name to 127.0.0.1 gets 403, not the recordings.
        self.loopback = addr.ip().is_loopback();
        Server::start(addr, std::sync::Arc::new(self))
    }

    /// The recordings (folders with a `recognitions.jsonl`) and the reports (`.html` files) under
    /// the folder, each as a path relative to it.
    pub fn scan(&self) -> (Vec<String>, Vec<String>) {
        let (mut sessions, mut reports) = (Vec::new(), Vec::new());
        let mut stack = vec![(self.root.clone(), 0usize)];
        let mut visited = 0;
        while let Some((dir, depth)) = stack.pop() {
            visited += 1;
            if visited > MAX_DIRS {
                break;
            }
            let Ok(rd) = std::fs::read_dir(&dir) else { continue };
            let mut entries: Vec<_> = rd.flatten().collect();
            entries.sort_by_key(|e| e.file_name());
            for e in entries {
                let name = e.file_name().to_string_lossy().into_owned();
                if name.starts_with('.') {
                    continue;
                }
                let Ok(ft) = e.file_type() else { continue };
                let p = e.path();
                if ft.is_dir() && depth < MAX_DEPTH {
                    stack.push((p, depth + 1));
                } else if ft.is_file() && name == files::RECOGNITIONS {
                    sessions.push(self.rel(&dir));
                } else if ft.is_file() && name.ends_with(".html") {
                    reports.push(self.rel(&p));
                }
            }
        }
        sessions.sort();
        reports.sort();
        (sessions, reports)
    }

    fn rel(&self, p: &Path) -> String {
        let r = p.strip_prefix(&self.root).unwrap_or(p);
        let s = r.components().map(|c| c.as_os_str().to_string_lossy()).collect::<Vec<_>>().join("/");
        if s.is_empty() {
            ".".into()
        } else {
            s
        }
    }

    /// The folder of a recording named by its id, if the id is one of the recordings found.
    fn session_dir(&self, id: &str) -> Option<PathBuf> {
        let (sessions, _) = self.scan();
        sessions.iter().find(|s| *s == id)?;
        Some(if id == "." { self.root.clone() } else { self.root.join(id) })
    }

    /// The folder of a recording's annotated frames: `annotated/` inside it or beside it (the
    /// demo's layout), or the `annotate` folder its config names, when under the browsed folder.
    fn annotated_dir(&self, dir: &Path) -> Option<PathBuf> {
        let mut cands = vec![dir.join("annotated")];
        if let Some(parent) = dir.parent() {
            cands.push(parent.join("annotated"));
        }
        if let Some(a) = read_json::<RunInfo>(&dir.join(files::CONFIG)).and_then(|c| c.annotate) {
            cands.push(if a.is_absolute() { a } else { self.root.join(a) });
        }
        cands
            .into_iter()
            .filter_map(|c| c.canonicalize().ok())
            .find(|c| c.is_dir() && c.starts_with(&self.root))
    }

    fn frames(&self, dir: &Path) -> Vec<String> {
        let Some(a) = self.annotated_dir(dir) else { return Vec::new() };
        let Ok(rd) = std::fs::read_dir(&a) else { return Vec::new() };
        let mut v: Vec<String> = rd
            .flatten()
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| frame_name_ok(n))
            .take(MAX_FRAMES)
            .collect();
        v.sort();
        v
    }

    /// A recording's summary.
    pub fn summary(&self, id: &str, dir: &Path) -> SessionSummary {
        // A run's recording has the config.json a run writes first, whatever this build reads in it.
        let recording = dir.join(files::CONFIG).is_file();
        let config: RunInfo = read_json(&dir.join(files::CONFIG)).unwrap_or_default();
        let end: Option<EndRecord> = read_json(&dir.join(files::END));
        let (mut first, mut last) = (None, None);
        let (frames, _) = read_lines(&dir.join(files::RECOGNITIONS), |l| {
            if let Some(t) = serde_json::from_str::<LabelLine>(l).ok().and_then(|v| v.seconds()) {
                first.get_or_insert(t);
                last = Some(t);
            }
        });
        let (commands, _) = read_lines(&dir.join(files::COMMANDS), |_| {});
        let s = |v: &str| (!v.is_empty()).then(|| v.to_string());
        SessionSummary {
            id: id.to_string(),
            source: s(&config.source),
            condition: s(&config.condition),
            vehicle: s(&config.vehicle),
            frames,
            span_s: first.zip(last).map(|(a, b)| [a, b]),
            commands,
            end: end.map(|e| e.reason.to_string()),
            annotated: self.frames(dir).len(),
            recording,
        }
    }

    /// A recording in full: summary, config, timeline, phases, commands, markers, frames.
    pub fn session(&self, id: &str, dir: &Path) -> Value {
        let mut timeline = Thinner::new(MAX_POINTS);
        let mut unparsed = 0;
        let (_, too_long) = read_lines(&dir.join(files::RECOGNITIONS), |l| match TimelinePoint::read(l) {
            Ok(p) => timeline.push(p),
            Err(_) => unparsed += 1,
        });
        let mut phases = Thinner::new(MAX_POINTS);
        read_lines(&dir.join(files::STATES), |l| {
            if let Ok(v) = serde_json::from_str::<StateRecord>(l) {
                phases.push(PhasePoint {
                    t: v.t,
                    phase: v.state.phase.to_string(),
                    holding: v.state.holding,
                    depth: v.pose.map(|p| as_written(p[2])),
                });
            }
        });
        let mut commands: Vec<CommandRecord> = Vec::new();
        read_lines(&dir.join(files::COMMANDS), |l| {
            if commands.len() < 10_000 {
                if let Ok(v) = serde_json::from_str(l) {
                    commands.push(v);
                }
            }
        });
        let mut marks = Vec::new();
        read_lines(&dir.join(files::MARKS), |l| {
            if marks.len() < 10_000 {
                if let Ok(v) = serde_json::from_str::<MarkRecord>(l) {
                    marks.push(v);
                }
            }
        });
        json!({
            "summary": self.summary(id, dir),
            // The files as they are (an older recording's fields too).
            "config": read_json::<Value>(&dir.join(files::CONFIG)),
            "end": read_json::<Value>(&dir.join(files::END)),
            "timeline": timeline.points,
            "thinned_every": timeline.stride,
            "unreadable_lines": unparsed + too_long,
            "phases": phases.points,
            "commands": commands,
            "marks": marks,
            "frames": self.frames(dir),
        })
    }

    fn file(&self, rel: &str) -> Reply {
        let bad = rel.split('/').any(|c| c.is_empty() || c == ".." || c.starts_with('.'));
        if bad {
            return Response::error(404, "no such file").into();
        }
        let Ok(p) = self.root.join(rel).canonicalize() else {
            return Response::error(404, "no such file").into();
        };
        if !p.starts_with(&self.root) || !p.is_file() {
            return Response::error(404, "no such file").into();
        }
        let ext = p.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
        let Some(ct) = content_type(&ext) else {
            return Response::error(404, "not a kind of file this browser serves").into();
        };
        serve_file(&p, ct)
    }
}

/// Content type of the files the browser serves (others are not served).
fn content_type(ext: &str) -> Option<&'static str> {
    Some(match ext {
        "html" => "text/html; charset=utf-8",
        "svg" => "image/svg+xml",
        "png" => "image/png",
        "jpg" | "jpeg" => "image/jpeg",
        "csv" => "text/csv; charset=utf-8",
        "md" | "txt" => "text/plain; charset=utf-8",
        "json" => "application/json",
        "jsonl" => "application/x-ndjson",
        _ => return None,
    })
}

/// A file, streamed from disk a buffer at a time (any number of slow downloads hold a few KiB
/// each, not the file).
fn serve_file(p: &Path, ct: &'static str) -> Reply {
    let Ok(f) = std::fs::File::open(p) else { return Response::error(404, "no such file").into() };
    let len = match f.metadata() {
        Ok(m) if m.len() > MAX_FILE => return Response::error(413, "file too large to serve").into(),
        Ok(m) => m.len(),
        Err(e) => return Response::error(500, &format!("reading the file: {e}")).into(),
    };
    Reply::Stream(Box::new(move |s: &mut std::net::TcpStream| {
        crate::http::write_head(s, 200, ct, len, &[])?;
        std::io::copy(&mut std::io::BufReader::with_capacity(64 * 1024, f).take(len), s)?;
        s.flush()
    }))
}

/// Files an archive holds at most.
pub const MAX_ARCHIVE_FILES: usize = MAX_FRAMES + 100;

/// The files of recording folder `dir` and its sub-folders (three levels), as (path inside the
/// archive, file, size), sorted; none larger than [`MAX_FILE`], [`MAX_ARCHIVE_FILES`] at most.
fn archive_files(dir: &Path, name: &str) -> Result<Vec<(String, PathBuf, u64)>, String> {
    let mut out = Vec::new();
    let mut todo = vec![(dir.to_path_buf(), name.to_string(), 0)];
    while let Some((d, inside, depth)) = todo.pop() {
        let entries = std::fs::read_dir(&d).map_err(|e| format!("reading the recording: {e}"))?;
        for e in entries.flatten() {
            let (Ok(ft), Some(n)) = (e.file_type(), e.file_name().to_str().map(str::to_string)) else {
                continue;
            };
            let path = format!("{inside}/{n}");
            if ft.is_dir() && depth < 3 {
                todo.push((e.path(), path, depth + 1));
            } else if ft.is_file() {
                let len = e.metadata().map_err(|e| format!("reading the recording: {e}"))?.len();
                if len > MAX_FILE {
                    return Err(format!("{path}: too large to archive"));
                }
                out.push((path, e.path(), len));
                if out.len() > MAX_ARCHIVE_FILES {
                    return Err("too many files to archive".into());
                }
            }
        }
    }
    out.sort();
    Ok(out)
}

/// A ustar header for a file of `size` bytes at `path` (`prefix/name` split where the name is
/// longer than 100 bytes), or None when the path cannot be held (over 255 bytes).
fn tar_header(path: &str, size: u64) -> Option<[u8; 512]> {
    let (prefix, name) = if path.len() <= 100 {
        ("", path)
    } else {
        // (Bytes, not a str slice: byte 156 may fall inside a character; '/' is one byte.)
        let cut = path.as_bytes()[..path.len().min(156)].iter().rposition(|&b| b == b'/')?;
        (&path[..cut], &path[cut + 1..])
    };
    if name.len() > 100 || prefix.len() > 155 || name.is_empty() {
        return None;
    }
    let mut h = [0u8; 512];
    let put = |h: &mut [u8; 512], at: usize, s: &[u8]| h[at..at + s.len()].copy_from_slice(s);
    put(&mut h, 0, name.as_bytes());
    put(&mut h, 100, b"0000644\0");
    put(&mut h, 108, b"0000000\0");
    put(&mut h, 116, b"0000000\0");
    put(&mut h, 124, format!("{size:011o}\0").as_bytes());
    put(&mut h, 136, b"00000000000\0");
    put(&mut h, 148, b"        ");
    h[156] = b'0';
    put(&mut h, 257, b"ustar\0");
    put(&mut h, 263, b"00");
    put(&mut h, 345, prefix.as_bytes());
    let sum: u32 = h.iter().map(|&b| u32::from(b)).sum();
    put(&mut h, 148, format!("{sum:06o}\0 ").as_bytes());
    Some(h)
}

/// `GET /api/archive?id=ID`: the recording as one tar archive (`ID.tar`, its folder inside),
/// streamed file by file: the sizes are taken first, so a file that grows meanwhile (a recording
/// still being written) is cut at that size and one that shrinks is padded with zeros.
fn archive(dir: &Path, id: &str) -> Reply {
    let name = if id == "." {
        dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "recording".into())
    } else {
        id.rsplit('/').next().unwrap_or(id).to_string()
    };
    let files = match archive_files(dir, &name) {
        Ok(f) => f,
        Err(e) => return Response::error(500, &e).into(),
    };
    let mut heads = Vec::with_capacity(files.len());
    for (path, _, size) in &files {
        match tar_header(path, *size) {
            Some(h) => heads.push(h),
            None => return Response::error(500, &format!("{path}: a name too long for the archive")).into(),
        }
    }
    let len: u64 = files.iter().map(|(_, _, n)| 512 + n.div_ceil(512) * 512).sum::<u64>() + 1024;
    let disposition = format!("attachment; filename=\"{}.tar\"", name.replace(['"', '\\'], "_"));
    Reply::Stream(Box::new(move |s: &mut std::net::TcpStream| {
        crate::http::write_head(
            s,
            200,
            "application/x-tar",
            len,
            &[("Content-Disposition", disposition.clone())],
        )?;
        let zeros = [0u8; 512];
        for ((_, file, size), head) in files.iter().zip(&heads) {
            s.write_all(head)?;
            // A file gone since the listing is sent as zeros: the length said stays true.
            let copied = match std::fs::File::open(file) {
                Ok(f) => std::io::copy(&mut std::io::BufReader::with_capacity(64 * 1024, f).take(*size), s)?,
                Err(_) => 0,
            };
            let mut left = size - copied + (512 - size % 512) % 512;
            while left > 0 {
                let n = left.min(512) as usize;
                s.write_all(&zeros[..n])?;
                left -= n as u64;
            }
        }
        s.write_all(&zeros)?;
        s.write_all(&zeros)?;
        s.flush()
    }))
}

/// An annotated frame's name: milliseconds, `.jpg`.
fn frame_name_ok(n: &str) -> bool {
    n.strip_suffix(".jpg")
        .is_some_and(|d| !d.is_empty() && d.len() <= 12 && d.bytes().all(|c| c.is_ascii_digit()))
}

impl Handler for Browser {
    fn handle(&self, req: &Request) -> Reply {
        if self.loopback && req.header("host").is_some_and(|h| !crate::live::loopback_host(h)) {
            return Response::error(403, "this browser answers only to localhost (Host header)").into();
        }
        if req.method != "GET" {
            return Response::error(405, "this browser is read-only: GET only").with("Allow", "GET").into();
        }
        let path = req.path.as_str();
        match path {
            "/" | "/index.html" => {
                Response::new(200, "text/html; charset=utf-8", crate::assets::browser_page()).into()
            }
            "/icon.svg" => Response::new(200, "image/svg+xml", crate::assets::ICON).into(),
            "/api/sessions" => {
                let (sessions, reports) = self.scan();
                let list: Vec<SessionSummary> = sessions
                    .iter()
                    .map(|id| {
                        self.summary(id, &if id == "." { self.root.clone() } else { self.root.join(id) })
                    })
                    .collect();
                Response::json(
                    200,
                    // The folder's name only: no absolute path of the machine in an answer.
                    &json!({"root": self.root.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default(), "sessions": list, "reports": reports}),
                )
                .into()
            }
            "/api/archive" => {
                let id = req.param("id").unwrap_or("");
                match self.session_dir(id) {
                    Some(d) => archive(&d, id),
                    None => Response::error(404, "no such recording").into(),
                }
            }
            "/api/session" => {
                let id = req.param("id").unwrap_or("");
                match self.session_dir(id) {
                    Some(d) => Response::json(200, &self.session(id, &d)).into(),
                    None => Response::error(404, "no such recording").into(),
                }
            }
            "/api/frame" => {
                let (id, name) = (req.param("id").unwrap_or(""), req.param("name").unwrap_or(""));
                if !frame_name_ok(name) {
                    return Response::error(400, "a frame is named like 00012345.jpg").into();
                }
                match self.session_dir(id).and_then(|d| self.annotated_dir(&d)) {
                    // The frame itself must resolve inside the folder (not a link out of it).
                    Some(a) => match a.join(name).canonicalize() {
                        Ok(p) if p.starts_with(&self.root) && p.is_file() => serve_file(&p, "image/jpeg"),
                        _ => Response::error(404, "no such frame").into(),
                    },
                    None => Response::error(404, "no annotated frames for this recording").into(),
                }
            }
            _ => match path.strip_prefix("/files/") {
                Some(rel) => self.file(rel),
                None => Response::error(404, "no such page").into(),
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tar_names_split_at_a_slash_and_never_inside_a_character() {
        // 150 bytes of two-byte characters, then a name: byte 156 falls inside a character.
        let long = format!("{}/frames/{}.jpg", "é".repeat(75), "1".repeat(12));
        let h = tar_header(&long, 5).unwrap();
        let field =
            |a: usize, n: usize| String::from_utf8_lossy(&h[a..a + n]).trim_end_matches('\0').to_string();
        assert_eq!(format!("{}/{}", field(345, 155), field(0, 100)), long);
        assert_eq!(field(124, 12), "00000000005");
        // Too long for ustar: refused, not cut.
        assert!(tar_header(&"x".repeat(300), 1).is_none());
        assert!(tar_header(&format!("{}/{}", "é".repeat(100), "n".repeat(20)), 1).is_none());
    }

    #[test]
    fn thinning_keeps_the_span_and_bounds_the_points() {
        let mut t = Thinner::new(100);
        for i in 0..100_000 {
            t.push(i);
        }
        assert!(t.points.len() < 100 && t.points.len() >= 50, "{}", t.points.len());
        assert_eq!(t.points[0], 0);
        assert!(*t.points.last().unwrap_or(&0) > 90_000);
        let gaps: Vec<i32> = t.points.windows(2).map(|w| w[1] - w[0]).collect();
        assert!(gaps.iter().all(|g| *g == gaps[0]), "even spacing");
    }

    #[test]
    fn recordings_from_before_the_one_schema_still_make_a_timeline() {
        // Before, `frame` was the frame's name; now it is its index and `name` the name.
        let old = TimelinePoint::read(r#"{"t":0.1,"label":"Hold","frame":"0001.jpg"}"#)
            .unwrap_or_else(|e| panic!("{e}"));
        let new = TimelinePoint::read(r#"{"t":0.1,"label":"Hold","frame":1,"name":"0001.jpg"}"#)
            .unwrap_or_else(|e| panic!("{e}"));
        assert_eq!((old.t, old.label.as_str(), old.name.as_deref()), (0.1, "Hold", Some("0001.jpg")));
        assert_eq!(new.name.as_deref(), Some("0001.jpg"));
        assert!(!serde_json::to_string(&new).unwrap_or_default().contains("\"frame\""), "not served back");
        // An old shore recording's state line before the vehicle was heard: a neutral setpoint.
        let st: StateRecord = serde_json::from_str(
            r#"{"t":0.1,"state":{"phase":"idle","holding":false},"setpoint":null,"pose":null}"#,
        )
        .unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(st.setpoint, diversign_vehicle::Setpoint::default());
    }

    #[test]
    fn only_frame_names_and_known_types() {
        assert!(frame_name_ok("00012345.jpg"));
        for n in ["../x.jpg", "a.jpg", ".jpg", "0001.png", "1234567890123.jpg"] {
            assert!(!frame_name_ok(n), "{n}");
        }
        assert!(content_type("html").is_some());
        assert!(content_type("sh").is_none());
    }
}
