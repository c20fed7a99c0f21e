//! `diversign report`: one self-contained HTML page that a person reads, from result folders.
//!
//! Summary first (what ran, for how long, which commands, how many trials succeeded), then the
//! interaction table beside the paper's Table III, the recorded runs with their timeline, vehicle
//! plot and the camera's frame at each command, one row per trial with its frames (the label of
//! every frame of the trial window as a strip, the commands on it), and the other result folders
//! (Markdown rendered, figures inline). Tables of data stay in their CSV files, linked.
//!
//! Each folder is recognised by what it holds: a recording (`recognitions.jsonl` and
//! `config.json`), a replay (`metrics.json` per condition, or itself), or anything else.

mod interaction;
mod other;
mod recording;

use crate::EvalError;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// HTML-escapes text.
pub(crate) fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

/// Standard base64 of bytes (for images embedded in the page).
pub fn base64(bytes: &[u8]) -> String {
    use base64::Engine as _;
    base64::engine::general_purpose::STANDARD.encode(bytes)
}

/// Markdown rendered as HTML (tables included); raw HTML in it is shown as text.
pub fn markdown(text: &str) -> String {
    use pulldown_cmark::{Event, Options, Parser};
    let parser = Parser::new_ext(text, Options::ENABLE_TABLES).map(|e| match e {
        Event::Html(h) | Event::InlineHtml(h) => Event::Text(h),
        e => e,
    });
    let mut out = String::new();
    pulldown_cmark::html::push_html(&mut out, parser);
    out
}

/// How `to` is reached from a page in `from_dir`: a relative link when both are on the same
/// tree, else the absolute path.
pub(crate) fn link(from_dir: &Path, to: &Path) -> String {
    let (Ok(from), Ok(to_abs)) = (from_dir.canonicalize(), to.canonicalize()) else {
        return to.display().to_string();
    };
    let a: Vec<_> = from.components().collect();
    let b: Vec<_> = to_abs.components().collect();
    let common = a.iter().zip(&b).take_while(|(x, y)| x == y).count();
    let mut parts: Vec<String> = std::iter::repeat_n("..".to_string(), a.len() - common).collect();
    parts.extend(b[common..].iter().map(|c| c.as_os_str().to_string_lossy().into_owned()));
    parts.iter().map(|p| percent_path(p)).collect::<Vec<_>>().join("/")
}

fn percent_path(p: &str) -> String {
    p.bytes()
        .map(|b| match b {
            b'A'..=b'Z' | b'a'..=b'z' | b'0'..=b'9' | b'-' | b'_' | b'.' | b'~' => (b as char).to_string(),
            _ => format!("%{b:02X}"),
        })
        .collect()
}

/// What a result folder is.
enum Kind {
    Recording,
    Replay,
    Other,
}

fn kind(dir: &Path) -> Kind {
    if dir.join("recognitions.jsonl").is_file() && dir.join("config.json").is_file() {
        Kind::Recording
    } else if !interaction::conditions(dir).is_empty() {
        Kind::Replay
    } else {
        Kind::Other
    }
}

/// One section of the page and its line in the summary.
pub(crate) struct Section {
    /// Anchor.
    pub id: String,
    /// Heading.
    pub title: String,
    /// One or two sentences for the summary.
    pub summary: String,
    /// The section's HTML.
    pub body: String,
}

const STYLE: &str = "body{font:15px/1.45 system-ui,-apple-system,'Segoe UI',sans-serif;max-width:1150px;margin:2em auto;padding:0 1em;color:#1b2a33}\
h1{margin-bottom:.2em}h2{border-top:2px solid #9ab;padding-top:.6em;margin-top:2em}h3{margin-top:1.4em}\
table{border-collapse:collapse;margin:.6em 0;font-size:13.5px;font-variant-numeric:tabular-nums}td,th{border:1px solid #c8d3da;padding:3px 7px;text-align:left;vertical-align:top}\
th{background:#eef3f6}.num{text-align:right}.ok{color:#11733f}.bad{color:#b3261e}.dim{color:#667}\
.summary{background:#f3f8fb;border:1px solid #c8d3da;border-radius:8px;padding:.6em 1.2em}.summary li{margin:.3em 0}\
figure{margin:1em 0}figcaption{color:#556;font-size:13px}img.frame{width:240px;border-radius:4px;display:block}\
.cards{display:flex;flex-wrap:wrap;gap:.8em}.card{margin:0;width:240px}.card figcaption{color:#1b2a33}\
.side{display:flex;gap:2em;flex-wrap:wrap;align-items:flex-start}nav a{margin-right:1em}code{background:#eef3f6;padding:0 .2em}\
.note{border-left:4px solid #c9a227;padding:.2em .8em;background:#fbf6e6}";

/// The page for `dirs`, written to live in `out_dir` (links to files are relative to it), headed
/// by what `page` says of itself.
pub fn html(dirs: &[PathBuf], page: &Page, out_dir: &Path) -> Result<String, EvalError> {
    let mut sections = Vec::new();
    for (k, d) in dirs.iter().enumerate() {
        if !d.is_dir() {
            return Err(EvalError::io(d, std::io::Error::new(std::io::ErrorKind::NotFound, "not a folder")));
        }
        let id = format!("s{k}");
        let mut s = match kind(d) {
            Kind::Recording => recording::section(d, &id, out_dir)?,
            Kind::Replay => interaction::section(d, &id, out_dir)?,
            Kind::Other => other::section(d, &id, out_dir)?,
        };
        if let Some((_, note)) = page.notes.iter().find(|(p, _)| p == d) {
            let _ = write!(s.summary, " <i>{}</i>", esc(note));
            s.body = format!("<p class=\"note\">{}</p>{}", esc(note), s.body);
        }
        sections.push(s);
    }
    let mut out = format!(
        "<!doctype html><html lang=\"en\"><head><meta charset=\"utf-8\"><title>{0}</title><style>{STYLE}</style></head><body><h1>{0}</h1>\
         <p class=\"dim\">made {1} by diversign {2} (commit {3}) · {4} folder(s): {5}</p>",
        esc(&page.title),
        esc(&page.made),
        env!("CARGO_PKG_VERSION"),
        esc(&page.commit),
        dirs.len(),
        esc(&dirs.iter().map(|d| d.display().to_string()).collect::<Vec<_>>().join(", "))
    );
    out.push_str("<h2 id=\"summary\">Summary</h2><ul class=\"summary\">");
    for s in &sections {
        let _ = write!(out, "<li><a href=\"#{}\"><b>{}</b></a>: {}</li>", s.id, esc(&s.title), s.summary);
    }
    out.push_str("</ul><nav>");
    for s in &sections {
        let _ = write!(out, "<a href=\"#{}\">{}</a>", s.id, esc(&s.title));
    }
    out.push_str("</nav>");
    for s in &sections {
        let _ = write!(out, "<h2 id=\"{}\">{}</h2>{}", s.id, esc(&s.title), s.body);
    }
    out.push_str("</body></html>\n");
    Ok(out)
}

/// What a report page says of itself: its title, when it was made and from which commit (given
/// by the caller: nothing here reads a clock), and a note per folder (what its data is).
#[derive(Clone, Debug, Default)]
pub struct Page {
    /// The page's title.
    pub title: String,
    /// When it was made (`YYYY-MM-DD HH:MM UTC`).
    pub made: String,
    /// The commit diversign was built from.
    pub commit: String,
    /// Per folder, what a reader must know of its data (shown under its summary and section).
    pub notes: Vec<(PathBuf, String)>,
}

/// Percent with its count: `12.90% (12/93)`, or `–` without cases.
pub(crate) fn pct(k: usize, n: usize) -> String {
    if n == 0 {
        "–".into()
    } else {
        format!("{:.2}% ({k}/{n})", 100.0 * k as f64 / n as f64)
    }
}

/// The colour of a label in plots and strips.
pub(crate) fn label_colour(label: &str) -> &'static str {
    match label {
        "NONE" => "#d5dde2",
        "REJECT" => "#a58a8a",
        "Hold" => "#e3a21a",
        "Diving" => "#1f86c7",
        "Surfacing" => "#2f9e5f",
        "Tracking" => "#8e5bd1",
        "Left" => "#e0703a",
        "Right" => "#d0468f",
        "SurfacingTop" => "#6fb02c",
        _ => "#888888",
    }
}

/// A legend of label colours.
pub(crate) fn legend(labels: &[&str]) -> String {
    let mut h = String::from("<p class=\"dim\">");
    for l in labels {
        let _ = write!(h, "<span style=\"color:{}\">■</span> {} &nbsp;", label_colour(l), esc(l));
    }
    h.push_str("</p>");
    h
}

/// Reads a JSONL file line by line (at most `max` lines, each at most 4 MiB), calling `each` with
/// every line that parses as a `T`; a line that does not is skipped and counted.
pub(crate) fn jsonl<T: serde::de::DeserializeOwned>(
    path: &Path,
    max: usize,
    mut each: impl FnMut(T),
) -> Result<usize, EvalError> {
    lines(path, max, |l| serde_json::from_str(l).map(&mut each).is_ok())
}

/// Reads a JSONL file line by line (at most `max` lines, each at most 4 MiB), calling `each` with
/// every line that is not blank; a line `each` says it could not read is counted.
pub(crate) fn lines(path: &Path, max: usize, mut each: impl FnMut(&str) -> bool) -> Result<usize, EvalError> {
    use std::io::BufRead;
    let f = std::fs::File::open(path).map_err(|e| EvalError::io(path, e))?;
    let mut r = std::io::BufReader::new(f);
    let (mut bad, mut n) = (0, 0);
    let mut line = String::new();
    while n < max {
        line.clear();
        let got =
            std::io::Read::take(&mut r, 4 << 20).read_line(&mut line).map_err(|e| EvalError::io(path, e))?;
        if got == 0 {
            break;
        }
        n += 1;
        let l = line.trim();
        if !l.is_empty() && !each(l) {
            bad += 1;
        }
    }
    Ok(bad)
}

/// A small JSON file read as a `T`, or `None` when absent or unreadable.
pub(crate) fn json_file<T: serde::de::DeserializeOwned>(path: &Path) -> Option<T> {
    if std::fs::metadata(path).ok()?.len() > 64 << 20 {
        return None;
    }
    serde_json::from_str(&std::fs::read_to_string(path).ok()?).ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_known_values() {
        assert_eq!(base64(b""), "");
        assert_eq!(base64(b"f"), "Zg==");
        assert_eq!(base64(b"foobar"), "Zm9vYmFy");
    }

    #[test]
    fn markdown_tables_become_html_and_html_stays_text() {
        let h = markdown("# T\n\n| a | b |\n|---|---|\n| 1 | <2> |\n\ntext <script>x</script>");
        assert!(h.contains("<h1>T</h1>"), "{h}");
        assert!(h.contains("<th>a</th>") && h.contains("&lt;2&gt;"), "{h}");
        assert!(!h.contains("<script>"), "{h}");
    }

    #[test]
    fn links_are_relative_within_a_tree() {
        let d = std::env::temp_dir().join(format!("diversign-link-{}", std::process::id()));
        std::fs::create_dir_all(d.join("a/b")).unwrap_or_default();
        std::fs::write(d.join("a/b/t s.csv"), "x").unwrap_or_default();
        assert_eq!(link(&d, &d.join("a/b/t s.csv")), "a/b/t%20s.csv");
        assert_eq!(link(&d.join("a/b"), &d.join("a/b/t s.csv")), "t%20s.csv");
        std::fs::create_dir_all(d.join("c")).unwrap_or_default();
        assert_eq!(link(&d.join("c"), &d.join("a/b/t s.csv")), "../a/b/t%20s.csv");
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn percentages_carry_their_counts() {
        assert_eq!(pct(12, 93), "12.90% (12/93)");
        assert_eq!(pct(0, 0), "–");
    }
}
