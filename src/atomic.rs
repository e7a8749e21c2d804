//! Whole-file writes that cannot tear: the contents go to a temporary file beside the target,
//! are flushed to disk, and replace the target by one rename, so an interrupted write (a kill,
//! a full disk, a crash) leaves the old file or the new one, never part of either. Files made by
//! other writers (recordings, plots) are written to [`temp_beside`] and then [`publish`]ed.
//! JSON-lines files grow by [`append_line`]: one whole line per write, synced.

use std::io::Write;
use std::path::{Path, PathBuf};

/// Writes `contents` to `path` atomically (see the module doc), creating its folder if
/// missing. On failure the target is as it was and the temporary file is removed.
pub fn write(path: &Path, contents: impl AsRef<[u8]>) -> std::io::Result<()> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)?;
    }
    let temp = temp_beside(path);
    match write_synced(&temp, contents.as_ref()) {
        Ok(()) => publish(&temp, path),
        Err(e) => {
            let _ = std::fs::remove_file(&temp);
            Err(e)
        }
    }
}

/// Appends `line` and a newline to `path` (created if missing) in one write, synced to disk, so
/// a kill leaves at most one torn last line.
pub fn append_line(path: &Path, line: &str) -> std::io::Result<()> {
    let mut f = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)?;
    f.write_all(format!("{line}\n").as_bytes())?;
    f.sync_data()
}

/// `dir/.name.tmp-PID.ext` beside `path` (the same file system, so the rename is atomic; the
/// same extension, for writers that choose the format by it).
pub fn temp_beside(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map_or_else(|| "output".into(), |n| n.to_string_lossy().into_owned());
    let ext = path
        .extension()
        .map_or_else(String::new, |e| format!(".{}", e.to_string_lossy()));
    path.with_file_name(format!(".{name}.tmp-{}{ext}", std::process::id()))
}

/// Flushes the finished file `temp` to disk and renames it over `path`; on failure `temp` is
/// removed and `path` is as it was.
pub fn publish(temp: &Path, path: &Path) -> std::io::Result<()> {
    let result = std::fs::File::open(temp)
        .and_then(|f| f.sync_all())
        .and_then(|()| std::fs::rename(temp, path));
    if result.is_err() {
        let _ = std::fs::remove_file(temp);
    }
    result
}

/// Creates `path` with `contents` and waits until they are on disk.
fn write_synced(path: &Path, contents: &[u8]) -> std::io::Result<()> {
    let mut file = std::fs::File::create(path)?;
    file.write_all(contents)?;
    file.sync_all()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("dexplan-atomic-{}-{tag}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn a_write_replaces_the_file_and_leaves_no_temporary() {
        let d = dir("replace");
        let path = d.join("out.json");
        write(&path, "old").unwrap();
        write(&path, "new").unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "new");
        assert_eq!(std::fs::read_dir(&d).unwrap().count(), 1);
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn a_write_into_a_missing_folder_creates_it() {
        // `table1 --out new/dir/report.md` lost a finished table to this.
        let d = dir("folder");
        let path = d.join("new").join("dir").join("report.md");
        write(&path, "table").unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "table");
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn a_failed_write_leaves_the_target_as_it_was() {
        let d = dir("failed");
        // The target is a non-empty directory: the rename fails after the data was written.
        let target = d.join("report.md");
        std::fs::create_dir_all(target.join("inside")).unwrap();
        assert!(write(&target, "new").is_err());
        assert!(target.join("inside").is_dir());
        assert_eq!(
            std::fs::read_dir(&d).unwrap().count(),
            1,
            "temporary removed"
        );
        // A folder that cannot be made (a file stands where it would be) is an error too,
        // and creates nothing.
        std::fs::write(d.join("file"), "").unwrap();
        assert!(write(&d.join("file/sub/out.json"), "x").is_err());
        assert_eq!(std::fs::read_dir(&d).unwrap().count(), 2);
        std::fs::remove_dir_all(&d).unwrap();
    }
}
