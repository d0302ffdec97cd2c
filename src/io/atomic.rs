//! # Safe output writing
//!
//! Outputs are written to a temporary file in the target's folder and renamed over the
//! target only when complete, so an interrupted run never leaves a half-written file. An
//! existing file is replaced only when the caller says so ([`Overwrite::Replace`]):
//! nothing a user wrote is lost by accident. Report folders carry a marker file so
//! grindkin only refreshes folders it made itself.

use std::fs;
use std::io::{self, Write};
use std::path::{Path, PathBuf};

/// Whether an existing output may be replaced.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Overwrite {
    /// Refuse if the target exists.
    Refuse,
    /// Replace the target atomically.
    Replace,
}

/// Name of the marker file grindkin puts in report folders it creates.
pub const REPORT_MARKER: &str = ".grindkin-report";

/// Writes `bytes` to `path` through a temporary file and a rename.
pub fn write_atomic(path: &Path, bytes: &[u8], overwrite: Overwrite) -> io::Result<()> {
    if overwrite == Overwrite::Refuse && path.exists() {
        return Err(io::Error::new(
            io::ErrorKind::AlreadyExists,
            format!(
                "{} exists; refusing to overwrite it (pass --force to replace it)",
                path.display()
            ),
        ));
    }
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let name = path
        .file_name()
        .and_then(|n| n.to_str())
        .unwrap_or("output");
    let tmp = dir.join(format!(".{name}.tmp-{}", std::process::id()));
    let result = (|| {
        let mut f = fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    result.map_err(|e| io::Error::new(e.kind(), format!("writing {}: {e}", path.display())))
}

/// Prepares a report folder: creates it (with its marker) if missing; accepts it if it is
/// empty or carries the marker (a folder grindkin made); refuses any other existing
/// folder unless `overwrite` is [`Overwrite::Replace`].
pub fn prepare_report_dir(dir: &Path, overwrite: Overwrite) -> io::Result<()> {
    if dir.exists() {
        if !dir.is_dir() {
            return Err(io::Error::new(
                io::ErrorKind::AlreadyExists,
                format!("{} exists and is not a folder", dir.display()),
            ));
        }
        let ours = dir.join(REPORT_MARKER).exists();
        let empty = fs::read_dir(dir)?.next().is_none();
        if !ours && !empty && overwrite == Overwrite::Refuse {
            return Err(io::Error::new(
                io::ErrorKind::AlreadyExists,
                format!(
                    "{} exists and was not made by grindkin; refusing to write into it \
                     (pass --force, or choose a new folder)",
                    dir.display()
                ),
            ));
        }
    } else {
        fs::create_dir_all(dir)
            .map_err(|e| io::Error::new(e.kind(), format!("creating {}: {e}", dir.display())))?;
    }
    fs::write(
        dir.join(REPORT_MARKER),
        b"made by grindkin; files here are regenerated\n",
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refuses_to_clobber_and_replaces_on_request() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("out.txt");
        write_atomic(&p, b"one", Overwrite::Refuse).unwrap();
        let e = write_atomic(&p, b"two", Overwrite::Refuse).unwrap_err();
        assert!(e.to_string().contains("refusing to overwrite"));
        assert_eq!(fs::read(&p).unwrap(), b"one");
        write_atomic(&p, b"two", Overwrite::Replace).unwrap();
        assert_eq!(fs::read(&p).unwrap(), b"two");
        // No temporary file is left behind.
        assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn report_dirs_we_did_not_make_are_protected() {
        let dir = tempfile::tempdir().unwrap();
        let user = dir.path().join("mine");
        fs::create_dir(&user).unwrap();
        fs::write(user.join("notes.txt"), b"important").unwrap();
        assert!(prepare_report_dir(&user, Overwrite::Refuse).is_err());
        let ours = dir.path().join("report");
        prepare_report_dir(&ours, Overwrite::Refuse).unwrap();
        fs::write(ours.join("plot.svg"), b"x").unwrap();
        prepare_report_dir(&ours, Overwrite::Refuse).unwrap();
    }
}
