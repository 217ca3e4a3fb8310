//! Retention: the logger deletes its own oldest closed parts to keep the directory within
//! `--max-total-mb` and its parts younger than `--keep-s`, the way journald keeps its
//! files within `SystemMaxUse`.
//!
//! Which files are the logger's own is never guessed from a name: every file of a part is
//! appended to the directory's manifest [`MANIFEST`] when the part is closed, so only
//! closed parts written by an arm-logger (this run or an earlier one, into the same
//! directory) can be deleted, oldest closed first. An open part is never in the manifest;
//! a file someone else put into the directory never is either. A file deleted by hand is
//! skipped. The budget counts the listed files that exist plus the open part.

use std::fs::{self, File, OpenOptions};
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, SystemTime};

/// One file name per line, in the order the files were closed.
pub const MANIFEST: &str = ".arm-logger-parts";

#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Limits {
    /// Most bytes the closed parts plus the open part may take.
    pub max_bytes: Option<u64>,
    /// Oldest a closed part may get (by the time it was closed, its modification time).
    pub keep: Option<Duration>,
}

impl Limits {
    pub fn any(&self) -> bool {
        self.max_bytes.is_some() || self.keep.is_some()
    }
}

/// What [`Retention::enforce`] deleted.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Deleted {
    pub files: Vec<PathBuf>,
    pub bytes: u64,
}

pub struct Retention {
    dir: PathBuf,
    limits: Limits,
}

impl Retention {
    pub fn new(dir: &Path, limits: Limits) -> Self {
        Self {
            dir: dir.to_path_buf(),
            limits,
        }
    }

    fn manifest(&self) -> PathBuf {
        self.dir.join(MANIFEST)
    }

    /// Lists closed files as deletable. One `write` in append mode: a crash leaves the
    /// manifest with whole lines (a torn last line names no file, and is skipped).
    pub fn closed(&self, files: &[PathBuf]) -> io::Result<()> {
        let mut lines = String::new();
        for f in files {
            if let Some(name) = f.file_name().and_then(|n| n.to_str()) {
                lines.push_str(name);
                lines.push('\n');
            }
        }
        OpenOptions::new()
            .create(true)
            .append(true)
            .open(self.manifest())?
            .write_all(lines.as_bytes())
    }

    /// The listed files that exist, oldest closed first, with their sizes and ages.
    fn listed(&self) -> Vec<(PathBuf, u64, Duration)> {
        let text = fs::read_to_string(self.manifest()).unwrap_or_default();
        let now = SystemTime::now();
        let mut out: Vec<(PathBuf, u64, Duration)> = Vec::new();
        for name in text.lines().filter(|n| is_part_name(n)) {
            let path = self.dir.join(name);
            if out.iter().any(|(p, _, _)| *p == path) {
                continue;
            }
            // `symlink_metadata`: a link put in place of a part is not followed.
            let Ok(meta) = fs::symlink_metadata(&path) else {
                continue;
            };
            if !meta.is_file() {
                continue;
            }
            let age = meta
                .modified()
                .ok()
                .and_then(|m| now.duration_since(m).ok())
                .unwrap_or_default();
            out.push((path, meta.len(), age));
        }
        out
    }

    /// Deletes the oldest closed parts until the closed ones plus `open_bytes` fit the
    /// budget and none is older than the limit; then rewrites the manifest without them.
    pub fn enforce(&self, open_bytes: u64) -> Deleted {
        let mut deleted = Deleted::default();
        if !self.limits.any() {
            return deleted;
        }
        let listed = self.listed();
        let mut total: u64 = open_bytes + listed.iter().map(|(_, len, _)| len).sum::<u64>();
        let mut kept = Vec::new();
        for (path, len, age) in listed {
            let over_budget = self.limits.max_bytes.is_some_and(|max| total > max);
            let too_old = self.limits.keep.is_some_and(|keep| age > keep);
            if (over_budget || too_old) && fs::remove_file(&path).is_ok() {
                total -= len;
                deleted.bytes += len;
                deleted.files.push(path);
            } else {
                kept.push(path);
            }
        }
        if !deleted.files.is_empty() {
            // Deleting came first, so this has room; if it still fails, the next pass skips
            // the names of files that are gone.
            let _ = self.rewrite(&kept);
        }
        deleted
    }

    /// Replaces the manifest atomically (a new file renamed over it).
    fn rewrite(&self, kept: &[PathBuf]) -> io::Result<()> {
        let tmp = self.dir.join(format!("{MANIFEST}.new"));
        let mut f = File::create(&tmp)?;
        for p in kept {
            if let Some(name) = p.file_name().and_then(|n| n.to_str()) {
                writeln!(f, "{name}")?;
            }
        }
        f.sync_data()?;
        fs::rename(&tmp, self.manifest())
    }
}

/// `BASE-NNN-NNN.csv` or `.mcap`, without a directory: the only names a manifest line
/// may give, whatever else the file holds.
fn is_part_name(name: &str) -> bool {
    let Some(stem) = name
        .strip_suffix(".csv")
        .or_else(|| name.strip_suffix(".mcap"))
    else {
        return false;
    };
    let digits = |s: &str| s.len() >= 3 && s.bytes().all(|b| b.is_ascii_digit());
    let mut parts = stem.rsplitn(3, '-');
    let (part, segment, base) = (parts.next(), parts.next(), parts.next());
    !name.contains('/')
        && part.is_some_and(digits)
        && segment.is_some_and(digits)
        && base.is_some_and(|b| !b.is_empty() && b != "." && b != "..")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(test: &str) -> PathBuf {
        let dir =
            std::env::temp_dir().join(format!("arm-logger-ret-{test}-{}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(&dir).unwrap();
        dir
    }

    fn put(dir: &Path, name: &str, len: usize) -> PathBuf {
        let p = dir.join(name);
        fs::write(&p, vec![b'x'; len]).unwrap();
        p
    }

    fn names(files: &[PathBuf]) -> Vec<String> {
        files
            .iter()
            .map(|f| f.file_name().unwrap().to_string_lossy().into_owned())
            .collect()
    }

    #[test]
    fn part_names() {
        for ok in [
            "arm-20250101T120000Z-001-002.csv",
            "x-001-001.mcap",
            "a-b-1000-001.csv",
        ] {
            assert!(is_part_name(ok), "{ok}");
        }
        for bad in [
            "notes.txt",
            "x-01-001.csv",
            "-001-001.csv",
            "x-001-001.csv.bak",
            "../x-001-001.csv",
            "001-001.mcap",
            MANIFEST,
        ] {
            assert!(!is_part_name(bad), "{bad}");
        }
    }

    #[test]
    fn the_oldest_closed_parts_go_first_until_the_budget_fits() {
        let dir = scratch("budget");
        let r = Retention::new(
            &dir,
            Limits {
                max_bytes: Some(1000),
                keep: None,
            },
        );
        let parts: Vec<PathBuf> = (1..=5)
            .map(|i| put(&dir, &format!("t-001-{i:03}.csv"), 300))
            .collect();
        for p in &parts {
            r.closed(std::slice::from_ref(p)).unwrap();
        }
        let foreign = put(&dir, "t-001-999.csv", 5000);
        let open = put(&dir, "t-001-006.csv", 100);
        // 1500 closed + 100 open > 1000: the two oldest go (900 + 100 = 1000 fits).
        let d = r.enforce(100);
        assert_eq!(names(&d.files), ["t-001-001.csv", "t-001-002.csv"]);
        assert_eq!(d.bytes, 600);
        assert!(foreign.exists() && open.exists(), "never an unlisted file");
        let manifest = fs::read_to_string(dir.join(MANIFEST)).unwrap();
        assert_eq!(manifest, "t-001-003.csv\nt-001-004.csv\nt-001-005.csv\n");
        // Within the budget: nothing more.
        assert_eq!(r.enforce(100), Deleted::default());
        // A file deleted by hand is skipped; an open part bigger than the budget leaves
        // nothing closed.
        fs::remove_file(&parts[2]).unwrap();
        let d = r.enforce(2000);
        assert_eq!(names(&d.files), ["t-001-004.csv", "t-001-005.csv"]);
        assert!(foreign.exists() && open.exists());
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn parts_older_than_the_limit_go_and_links_are_never_followed() {
        let dir = scratch("age");
        let r = Retention::new(
            &dir,
            Limits {
                max_bytes: None,
                keep: Some(Duration::from_secs(3600)),
            },
        );
        let old = put(&dir, "t-001-001.mcap", 10);
        let young = put(&dir, "t-001-002.mcap", 10);
        let two_hours_ago = SystemTime::now() - Duration::from_secs(7200);
        File::options()
            .write(true)
            .open(&old)
            .unwrap()
            .set_modified(two_hours_ago)
            .unwrap();
        let target = put(&dir, "precious.dat", 10);
        std::os::unix::fs::symlink(&target, dir.join("t-001-003.mcap")).unwrap();
        r.closed(&[old.clone(), young.clone(), dir.join("t-001-003.mcap")])
            .unwrap();
        // A hand-edited manifest naming something else is ignored too.
        OpenOptions::new()
            .append(true)
            .open(dir.join(MANIFEST))
            .unwrap()
            .write_all(b"precious.dat\n../escape-001-001.csv\n")
            .unwrap();
        let d = r.enforce(0);
        assert_eq!(names(&d.files), ["t-001-001.mcap"]);
        assert!(young.exists() && target.exists());
        assert!(dir.join("t-001-003.mcap").symlink_metadata().is_ok());
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn without_limits_nothing_is_deleted() {
        let dir = scratch("none");
        let r = Retention::new(&dir, Limits::default());
        let p = put(&dir, "t-001-001.csv", 10);
        r.closed(std::slice::from_ref(&p)).unwrap();
        assert_eq!(r.enforce(u64::MAX / 2), Deleted::default());
        assert!(p.exists());
        fs::remove_dir_all(&dir).unwrap();
    }
}
