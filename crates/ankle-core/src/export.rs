//! Writing design files (cam profiles, design-search CSVs) without ever leaving a half-written
//! file: the body goes to a temporary sibling (`.<name>.tmp-<pid>`) in the same folder, is
//! flushed and synced, and is renamed over the target only when all of it was written. On any
//! error the temporary file is removed and the target is untouched (an earlier version stays).

use std::io::Write;
use std::path::{Path, PathBuf};

/// Writes `path` atomically with `body` (see the module docs).
pub fn write_file_atomically(
    path: &Path,
    body: impl FnOnce(&mut std::io::BufWriter<std::fs::File>) -> std::io::Result<()>,
) -> std::io::Result<()> {
    let tmp = temp_sibling(path)?;
    let r = (|| {
        let f = std::fs::File::create(&tmp)?;
        let mut w = std::io::BufWriter::new(f);
        body(&mut w)?;
        w.flush()?;
        w.get_ref().sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if r.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    r
}

fn temp_sibling(path: &Path) -> std::io::Result<PathBuf> {
    let name = path.file_name().ok_or_else(|| {
        std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            format!("{} names no file", path.display()),
        )
    })?;
    let mut tmp_name = std::ffi::OsString::from(".");
    tmp_name.push(name);
    tmp_name.push(format!(".tmp-{}", std::process::id()));
    Ok(path.with_file_name(tmp_name))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir(name: &str) -> PathBuf {
        let d =
            std::env::temp_dir().join(format!("ankle-core-export-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn a_failing_body_leaves_the_earlier_file_and_no_temporary() {
        let d = dir("fail");
        let p = d.join("profile.csv");
        std::fs::write(&p, "earlier\n").unwrap();
        let e = write_file_atomically(&p, |w| {
            w.write_all(b"half of a new ")?;
            Err(std::io::Error::other("disk full"))
        })
        .unwrap_err();
        assert_eq!(e.to_string(), "disk full");
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "earlier\n");
        let left: Vec<_> = std::fs::read_dir(&d).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert_eq!(left, vec![std::ffi::OsString::from("profile.csv")], "no temporary left");
    }

    #[test]
    fn a_complete_body_replaces_the_file() {
        let d = dir("ok");
        let p = d.join("profile.csv");
        std::fs::write(&p, "earlier\n").unwrap();
        write_file_atomically(&p, |w| w.write_all(b"new\n")).unwrap();
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "new\n");
        assert_eq!(std::fs::read_dir(&d).unwrap().count(), 1);
    }

    #[test]
    fn a_missing_folder_is_an_error_and_writes_nothing() {
        let d = dir("missing");
        let p = d.join("no/such/folder/profile.csv");
        assert!(write_file_atomically(&p, |w| w.write_all(b"x")).is_err());
        assert!(!p.exists());
    }
}
