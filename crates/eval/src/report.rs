//! `diversign report`: one self-contained HTML page gathering the tables and figures of result
//! folders (Markdown as text, CSV as tables, SVG inline, PNG as data URIs), readable offline.

use crate::EvalError;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

/// Standard base64 of bytes.
pub fn base64(bytes: &[u8]) -> String {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for c in bytes.chunks(3) {
        let n = (c[0] as u32) << 16 | (*c.get(1).unwrap_or(&0) as u32) << 8 | *c.get(2).unwrap_or(&0) as u32;
        for k in 0..4 {
            if k <= c.len() {
                s.push(A[(n >> (18 - 6 * k) & 63) as usize] as char);
            } else {
                s.push('=');
            }
        }
    }
    s
}

fn csv_table(text: &str, max_rows: usize) -> String {
    let mut h = String::from("<table>");
    for (i, line) in text.lines().enumerate().take(max_rows + 1) {
        let tag = if i == 0 { "th" } else { "td" };
        h.push_str("<tr>");
        for cell in line.split(',') {
            let _ = write!(h, "<{tag}>{}</{tag}>", esc(cell));
        }
        h.push_str("</tr>");
    }
    let n = text.lines().count();
    if n > max_rows + 1 {
        let _ = write!(h, "<tr><td colspan=\"99\">… {} more rows</td></tr>", n - max_rows - 1);
    }
    h.push_str("</table>");
    h
}

fn md_block(text: &str) -> String {
    // Markdown tables become HTML tables; other lines stay text.
    let mut h = String::new();
    let mut rows: Vec<Vec<String>> = Vec::new();
    let flush = |rows: &mut Vec<Vec<String>>, h: &mut String| {
        if rows.is_empty() {
            return;
        }
        h.push_str("<table>");
        for (i, r) in rows.iter().enumerate() {
            let tag = if i == 0 { "th" } else { "td" };
            h.push_str("<tr>");
            for c in r {
                let _ = write!(h, "<{tag}>{}</{tag}>", esc(c));
            }
            h.push_str("</tr>");
        }
        h.push_str("</table>");
        rows.clear();
    };
    for line in text.lines() {
        let t = line.trim();
        if t.starts_with('|') && t.ends_with('|') {
            let cells: Vec<String> = t.trim_matches('|').split('|').map(|c| c.trim().to_string()).collect();
            if cells.iter().all(|c| c.chars().all(|ch| ch == '-' || ch == ':')) {
                continue;
            }
            rows.push(cells);
        } else {
            flush(&mut rows, &mut h);
            if let Some(x) = t.strip_prefix("# ") {
                let _ = write!(h, "<h3>{}</h3>", esc(x));
            } else if !t.is_empty() {
                let _ = write!(h, "<p>{}</p>", esc(t));
            }
        }
    }
    flush(&mut rows, &mut h);
    h
}

fn files(dir: &Path) -> Result<Vec<PathBuf>, EvalError> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| EvalError::io(dir, e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .collect();
    v.sort();
    Ok(v)
}

fn section(dir: &Path, title: &str, depth: usize, out: &mut String) -> Result<(), EvalError> {
    let _ = write!(out, "<section><h2>{}</h2>", esc(title));
    for p in files(dir)? {
        let name = p.file_name().and_then(|n| n.to_str()).unwrap_or("").to_string();
        let ext = p.extension().and_then(|e| e.to_str()).unwrap_or("");
        let read = |p: &Path| std::fs::read(p).map_err(|e| EvalError::io(p, e));
        match ext {
            "md" => out.push_str(&md_block(&String::from_utf8_lossy(&read(&p)?))),
            "svg" => {
                let _ = write!(
                    out,
                    "<figure>{}<figcaption>{}</figcaption></figure>",
                    String::from_utf8_lossy(&read(&p)?),
                    esc(&name)
                );
            }
            "png" => {
                let _ = write!(out, "<figure><img alt=\"{0}\" src=\"data:image/png;base64,{1}\"/><figcaption>{0}</figcaption></figure>", esc(&name), base64(&read(&p)?));
            }
            "jpg" | "jpeg" => {
                let _ = write!(out, "<figure style=\"display:inline-block\"><img alt=\"{0}\" src=\"data:image/jpeg;base64,{1}\"/><figcaption>{0}</figcaption></figure>", esc(&name), base64(&read(&p)?));
            }
            "csv" => {
                let _ = write!(
                    out,
                    "<h4>{}</h4>{}",
                    esc(&name),
                    csv_table(&String::from_utf8_lossy(&read(&p)?), 40)
                );
            }
            _ if p.is_dir() && depth < 2 => section(&p, &format!("{title}/{name}"), depth + 1, out)?,
            _ => {}
        }
    }
    out.push_str("</section>");
    Ok(())
}

/// The HTML page for `dirs`.
pub fn html(dirs: &[PathBuf], title: &str) -> Result<String, EvalError> {
    let mut out = format!(
        "<!doctype html><html><head><meta charset=\"utf-8\"><title>{0}</title><style>body{{font-family:sans-serif;max-width:1100px;margin:2em auto;}}table{{border-collapse:collapse;margin:0.5em 0;font-size:13px}}td,th{{border:1px solid #ccc;padding:2px 6px}}figure{{margin:1em 0}}section{{border-top:2px solid #888;margin-top:2em}}</style></head><body><h1>{0}</h1>",
        esc(title)
    );
    for d in dirs {
        section(d, &d.display().to_string(), 0, &mut out)?;
    }
    out.push_str("</body></html>\n");
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_known_values() {
        assert_eq!(base64(b""), "");
        assert_eq!(base64(b"f"), "Zg==");
        assert_eq!(base64(b"fo"), "Zm8=");
        assert_eq!(base64(b"foo"), "Zm9v");
        assert_eq!(base64(b"foobar"), "Zm9vYmFy");
    }

    #[test]
    fn markdown_tables_become_html() {
        let h = md_block("# T\n\n| a | b |\n|---|---|\n| 1 | <2> |\ntext");
        assert!(h.contains("<h3>T</h3>"));
        assert!(h.contains("<th>a</th>") && h.contains("<td>&lt;2&gt;</td>"));
        assert!(h.contains("<p>text</p>"));
    }
}
