//! Session recording: `recognitions.jsonl` (the replay format: t, label, distance, margin, hands,
//! stage timings), `commands.jsonl`, `states.jsonl`, `config.json`, and `end.json` (why and when
//! the run ended). Every record is appended and
//! flushed at once, so a killed process leaves valid files up to the last complete line.

use serde::Serialize;
use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};

/// An open recording.
pub struct Recorder {
    dir: PathBuf,
    recognitions: File,
    commands: File,
    states: File,
}

/// A new file for appending (never an existing one).
fn open(p: &Path) -> std::io::Result<File> {
    OpenOptions::new().create_new(true).append(true).open(p)
}

impl Recorder {
    /// Creates `dir`, which must not exist or be empty (a recording never mixes with other files
    /// or overwrites them), and writes `config`.
    pub fn create(dir: &Path, config: &impl serde::Serialize) -> std::io::Result<Recorder> {
        std::fs::create_dir_all(dir)?;
        if let Some(first) = std::fs::read_dir(dir)?.next() {
            let name = first?.file_name().to_string_lossy().into_owned();
            let what = if dir.join("recognitions.jsonl").exists() {
                "already holds a recording".to_string()
            } else {
                format!("is not empty (it holds {name})")
            };
            return Err(std::io::Error::new(
                std::io::ErrorKind::AlreadyExists,
                format!("{} {what}; record into a new or empty folder", dir.display()),
            ));
        }
        let mut c = open(&dir.join("config.json"))?;
        c.write_all((serde_json::to_string_pretty(config).unwrap_or_default() + "\n").as_bytes())?;
        c.flush()?;
        Ok(Recorder {
            dir: dir.to_path_buf(),
            recognitions: open(&dir.join("recognitions.jsonl"))?,
            commands: open(&dir.join("commands.jsonl"))?,
            states: open(&dir.join("states.jsonl"))?,
        })
    }

    /// Opens again a recording [`Recorder::create`] made in `dir` whose files were closed (its
    /// writer went away for a while): every record is appended after the last one; nothing is
    /// created or overwritten.
    pub fn reopen(dir: &Path) -> std::io::Result<Recorder> {
        let again = |f: &str| OpenOptions::new().append(true).open(dir.join(f));
        Ok(Recorder {
            dir: dir.to_path_buf(),
            recognitions: again("recognitions.jsonl")?,
            commands: again("commands.jsonl")?,
            states: again("states.jsonl")?,
        })
    }

    /// The recording's folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    fn line(f: &mut File, v: &impl Serialize) -> std::io::Result<()> {
        let mut s = serde_json::to_string(v).map_err(std::io::Error::other)?;
        s.push('\n');
        f.write_all(s.as_bytes())?;
        f.flush()
    }

    /// One frame's recognition.
    pub fn recognition(&mut self, v: &impl Serialize) -> std::io::Result<()> {
        Self::line(&mut self.recognitions, v)
    }

    /// One command.
    pub fn command(&mut self, v: &impl Serialize) -> std::io::Result<()> {
        Self::line(&mut self.commands, v)
    }

    /// The interaction state after a frame.
    pub fn state(&mut self, v: &impl Serialize) -> std::io::Result<()> {
        Self::line(&mut self.states, v)
    }

    /// An operator's marker, appended to `marks.jsonl` (created on the first one).
    pub fn mark(&mut self, v: &impl Serialize) -> std::io::Result<()> {
        let p = self.dir.join("marks.jsonl");
        let mut f = OpenOptions::new().create(true).append(true).open(p)?;
        Self::line(&mut f, v)
    }

    /// How the run ended (`end.json`: time, reason, frames, the final neutral setpoint).
    pub fn end(&mut self, v: &impl Serialize) -> std::io::Result<()> {
        let text = serde_json::to_string_pretty(v).map_err(std::io::Error::other)?;
        let mut f = open(&self.dir.join("end.json"))?;
        f.write_all((text + "\n").as_bytes())?;
        f.flush()
    }
}
