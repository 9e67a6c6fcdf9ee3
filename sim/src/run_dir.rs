//! A run's output folder, written by one run at a time.
//!
//! A run holds an OS file lock on `DIR/.tvapf.lock` from before it writes
//! anything until it ends. The lock goes with the process however it ends
//! (SIGKILL, a crash, a node lost under a batch scheduler), so a dead run
//! never blocks its folder, and a live one is never disturbed: a second run
//! into the same folder stops at once with [`Error::InUse`], touching
//! nothing. Once the lock is held, a `.part` file of ours in the folder can
//! only be a leftover of a run that did not finish, and is removed.
//!
//! Also here: the default folder made from a scenario's name
//! ([`default_dir`]) and the write-then-rename of every output
//! ([`write_atomic`]).

use std::fs::{File, OpenOptions, TryLockError};
use std::io::{Read as _, Seek as _, Write as _};
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// The lock file in a run's folder (kept: removing it would let two runs
/// lock two different files of the same name).
pub const LOCK_FILE: &str = ".tvapf.lock";

/// The outputs of a run (`outputs::AUDIT_FILE`, `record::MCAP_FILE`,
/// `report::REPORT_FILE`, and a CommonRoad run's
/// `commonroad::SOLUTION_FILE`): a new run removes the previous run's, so
/// the folder never mixes two runs.
pub const OUTPUT_FILES: [&str; 4] = ["audit.json", "run.mcap", "report.html", "solution.xml"];

/// The temporary names a run writes: the outputs and a sweep case's
/// `scenario.toml`, with `.part`. Only these are ever removed as leftovers,
/// never other files of a folder the user chose with `--out`.
const PART_FILES: [&str; 5] = [
    "audit.json.part",
    "run.mcap.part",
    "report.html.part",
    "scenario.toml.part",
    "solution.xml.part",
];

/// A run's folder, locked for as long as this lives.
#[derive(Debug)]
pub struct RunDir {
    path: PathBuf,
    /// `None` on a file system without locks (then unguarded).
    _lock: Option<File>,
}

impl RunDir {
    /// Creates `path` if needed, locks it and removes its leftover `.part`
    /// files; [`Error::InUse`] when another live run holds it.
    pub fn lock(path: &Path) -> Result<Self> {
        std::fs::create_dir_all(path).map_err(|e| Error::io(path, e))?;
        let lock_path = path.join(LOCK_FILE);
        let mut file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&lock_path)
            .map_err(|e| Error::io(&lock_path, e))?;
        match file.try_lock() {
            Ok(()) => {}
            Err(TryLockError::WouldBlock) => {
                return Err(Error::InUse {
                    path: path.to_path_buf(),
                    holder: holder(&mut file),
                })
            }
            Err(TryLockError::Error(e)) if e.kind() == std::io::ErrorKind::Unsupported => {
                eprintln!(
                    "tvapf: {}: no file locks here ({e}); a concurrent run into this folder is not detected",
                    lock_path.display()
                );
                return Ok(Self {
                    path: path.to_path_buf(),
                    _lock: None,
                });
            }
            Err(TryLockError::Error(e)) => return Err(Error::io(&lock_path, e)),
        }
        write_pid(&mut file);
        remove_leftovers(path)?;
        Ok(Self {
            path: path.to_path_buf(),
            _lock: Some(file),
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Removes the previous run's outputs, once this run is sure to start
    /// (its inputs read, its live server bound).
    pub fn clear_previous(&self) -> Result<()> {
        for name in OUTPUT_FILES {
            remove_if_present(&self.path.join(name))?;
        }
        // A folder of instances belongs to the run that wrote it.
        let instances = self.path.join(crate::instance_export::INSTANCES_DIR);
        remove_dir_if_present(&instances)?;
        remove_dir_if_present(&part_path(&instances))
    }
}

/// The pid the holder wrote into the lock file, for the message.
fn holder(file: &mut File) -> Option<u32> {
    let mut text = String::new();
    file.read_to_string(&mut text).ok()?;
    text.trim().parse().ok()
}

/// Best effort: the pid only makes [`Error::InUse`] more helpful.
fn write_pid(file: &mut File) {
    let _ = file
        .set_len(0)
        .and_then(|()| file.rewind())
        .and_then(|()| writeln!(file, "{}", std::process::id()));
}

fn remove_leftovers(dir: &Path) -> Result<()> {
    for name in PART_FILES {
        let path = dir.join(name);
        if remove_if_present(&path)? {
            eprintln!(
                "tvapf: removed {}, left by a run that did not finish",
                path.display()
            );
        }
    }
    Ok(())
}

/// Whether there was a file to remove.
fn remove_if_present(path: &Path) -> Result<bool> {
    match std::fs::remove_file(path) {
        Ok(()) => Ok(true),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(false),
        Err(e) => Err(Error::io(path, e)),
    }
}

/// A folder and what it holds, if it is there (a previous run's
/// `instances/`: a run without `--instances` must not leave another run's
/// beside its outputs).
pub fn remove_dir_if_present(path: &Path) -> Result<()> {
    match std::fs::remove_dir_all(path) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(Error::io(path, e)),
        _ => Ok(()),
    }
}

/// `path` with `.part` appended: where its content is written first.
pub fn part_path(path: &Path) -> PathBuf {
    let mut s = path.as_os_str().to_owned();
    s.push(".part");
    PathBuf::from(s)
}

/// Writes `path` through [`part_path`] and a rename, so that a reader
/// never sees it half-written; a failure removes the `.part` too.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let part = part_path(path);
    let written = std::fs::write(&part, bytes).and_then(|()| std::fs::rename(&part, path));
    written.map_err(|e| {
        let _ = std::fs::remove_file(&part);
        Error::io(path, e)
    })
}

/// The longest folder name made from a scenario's name [chars] (file
/// systems allow 255 bytes).
const MAX_NAME_CHARS: usize = 100;

/// The default output folder of a scenario: `out/<folder_name(name)>`.
pub fn default_dir(name: &str) -> PathBuf {
    Path::new("out").join(folder_name(name))
}

/// A scenario name as one plain path component, so that the default
/// folder is always inside `out/`: the name's parts between `/` or `\`
/// joined with `_`, each without control characters (→ `_`), surrounding
/// spaces or leading dots (so no `..`, `.` or hidden folder), empty parts
/// dropped, at most 100 characters; `unnamed` when nothing is left.
/// `"../../x"` → `x`, `"/tmp/abs"` → `tmp_abs`, `""` → `unnamed`.
pub fn folder_name(name: &str) -> String {
    let parts: Vec<String> = name
        .split(['/', '\\'])
        .map(|p| {
            let p: String = p
                .chars()
                .map(|c| if c.is_control() { '_' } else { c })
                .collect();
            p.trim().trim_start_matches('.').trim().to_string()
        })
        .filter(|p| !p.is_empty())
        .collect();
    let joined: String = parts.join("_").chars().take(MAX_NAME_CHARS).collect();
    if joined.is_empty() {
        "unnamed".into()
    } else {
        joined
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmp(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("tvapf-dir-{}-{name}", std::process::id()));
        std::fs::remove_dir_all(&d).ok();
        d
    }

    #[test]
    fn names_become_one_plain_component() {
        for (name, folder) in [
            ("paper_overtake", "paper_overtake"),
            ("../../x", "x"),
            ("/tmp/abs", "tmp_abs"),
            ("", "unnamed"),
            ("..", "unnamed"),
            (" . / .. ", "unnamed"),
            (".hidden", "hidden"),
            ("a/b\\c", "a_b_c"),
            ("line\nbreak\0", "line_break_"),
            ("two words", "two words"),
        ] {
            assert_eq!(folder_name(name), folder, "{name:?}");
        }
        let long = folder_name(&"é".repeat(300));
        assert_eq!(long.chars().count(), MAX_NAME_CHARS);
        for name in ["../../x", "/abs", "", "a/../../b", "C:\\x"] {
            let dir = default_dir(name);
            let parts: Vec<_> = dir.components().collect();
            assert_eq!(parts.len(), 2, "{name:?} → {}", dir.display());
            assert!(
                matches!(parts[1], std::path::Component::Normal(_)),
                "{name:?}"
            );
        }
    }

    #[test]
    fn a_held_folder_is_refused_and_a_released_one_cleaned() {
        let dir = tmp("lock");
        let first = RunDir::lock(&dir).unwrap();
        std::fs::write(dir.join("run.mcap.part"), b"live").unwrap();
        let e = RunDir::lock(&dir).unwrap_err();
        assert!(matches!(e, Error::InUse { .. }), "{e}");
        assert!(
            e.to_string()
                .contains(&format!("(pid {})", std::process::id())),
            "{e}"
        );
        // The refused run touched nothing.
        assert_eq!(std::fs::read(dir.join("run.mcap.part")).unwrap(), b"live");
        drop(first);
        std::fs::write(dir.join("keep.part"), b"not ours").unwrap();
        let _second = RunDir::lock(&dir).unwrap();
        assert!(!dir.join("run.mcap.part").exists());
        assert!(dir.join("keep.part").exists(), "only our names are removed");
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn atomic_writes_leave_no_part() {
        let dir = tmp("atomic");
        std::fs::create_dir_all(&dir).unwrap();
        let f = dir.join("a.json");
        write_atomic(&f, b"1").unwrap();
        write_atomic(&f, b"2").unwrap();
        assert_eq!(std::fs::read(&f).unwrap(), b"2");
        assert!(!part_path(&f).exists());
        // A rename onto a folder fails: neither file is left half-written.
        let sub = dir.join("sub");
        std::fs::create_dir_all(sub.join("x")).unwrap();
        assert!(write_atomic(&sub, b"3").is_err());
        assert!(!part_path(&sub).exists());
        std::fs::remove_dir_all(&dir).ok();
    }
}
