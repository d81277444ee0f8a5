//! Files that are never torn, and reads that stay bounded.
//!
//! - [`write_atomic`] / [`write_all_atomic`]: every file the bridge writes
//!   (policy.safetensors, sigma.json, train.json, MCAP, results.json/md/svg)
//!   is written to a temporary file in the same folder, `fsync`ed, renamed
//!   over the target and the folder `fsync`ed. A crash or a full disk leaves
//!   the old file or the new one, never a truncated one.
//! - [`read_lines_bounded`]: JSON Lines files are read line by line with a
//!   limit on one line's length ([`tawdi::dataset::MAX_LINE_BYTES`], 16 MiB),
//!   so a hostile file (one 1 GiB line) fails fast with bounded memory.
//! - [`read_regular_bounded`]: a whole file read only if it is a regular
//!   file (through a symlink, the file it names) no larger than a limit: a
//!   FIFO is refused before it is opened (opening one blocks until a writer
//!   comes), a device such as `/dev/zero` is refused, and the read itself
//!   stops at the limit whatever the size reported.
//! - [`same_file`]: whether two paths name one file (through symlinks, `..`
//!   or hard links), so that no command writes over its own input.

use std::fs::{File, OpenOptions};
use std::io::{BufRead, BufReader, Read, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

pub use tawdi::dataset::MAX_LINE_BYTES;

fn parent_of(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

fn temp_path(path: &Path) -> PathBuf {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "out".into());
    parent_of(path).join(format!(".{name}.tmp-{}-{n}", std::process::id()))
}

/// `fsync` a directory (makes a rename durable). Errors are ignored where
/// the platform cannot open directories.
pub fn sync_dir(dir: &Path) {
    if let Ok(d) = File::open(dir) {
        let _ = d.sync_all();
    }
}

fn write_temp(path: &Path, bytes: &[u8]) -> std::io::Result<PathBuf> {
    let tmp = temp_path(path);
    let result = (|| {
        let mut f = OpenOptions::new().write(true).create_new(true).open(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()
    })();
    match result {
        Ok(()) => Ok(tmp),
        Err(e) => {
            let _ = std::fs::remove_file(&tmp);
            Err(e)
        }
    }
}

/// Write `bytes` to `path` atomically: temporary file in the same folder,
/// `fsync`, rename, `fsync` of the folder.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    write_all_atomic(&[(path.to_path_buf(), bytes.to_vec())])
}

/// Write several files, all or none: every temporary file is written and
/// `fsync`ed first; only if all of them succeeded are they renamed into
/// place (then the folders are `fsync`ed). If any write fails (a full disk),
/// no target is touched.
pub fn write_all_atomic(files: &[(PathBuf, Vec<u8>)]) -> std::io::Result<()> {
    write_all_atomic_with(files, &mut |_| {})
}

/// [`write_all_atomic`], renaming the files in their order and calling
/// `step("temporary NAME")` before each temporary file is written,
/// `step(NAME)` before each rename and `step("done")` after the folders are
/// synced: the seam where a test stops the sequence as a
/// kill would (a hook that panics leaves what a kill leaves; no clean-up
/// runs on the way out).
pub fn write_all_atomic_with(files: &[(PathBuf, Vec<u8>)], step: &mut dyn FnMut(&str)) -> std::io::Result<()> {
    let mut temps: Vec<(PathBuf, &Path)> = Vec::new();
    for (path, bytes) in files {
        step(&format!("temporary {}", path.file_name().map(|n| n.to_string_lossy()).unwrap_or_default()));
        match write_temp(path, bytes) {
            Ok(tmp) => temps.push((tmp, path)),
            Err(e) => {
                for (t, _) in &temps {
                    let _ = std::fs::remove_file(t);
                }
                return Err(std::io::Error::new(e.kind(), format!("{}: {e}", path.display())));
            }
        }
    }
    let mut dirs: Vec<PathBuf> = Vec::new();
    for (i, (tmp, path)) in temps.iter().enumerate() {
        step(&path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default());
        if let Err(e) = std::fs::rename(tmp, path) {
            for (t, _) in &temps[i..] {
                let _ = std::fs::remove_file(t);
            }
            return Err(std::io::Error::new(e.kind(), format!("{}: {e}", path.display())));
        }
        let d = parent_of(path);
        if !dirs.contains(&d) {
            dirs.push(d);
        }
    }
    for d in &dirs {
        sync_dir(d);
    }
    step("done");
    Ok(())
}

/// Whether `a` and `b` are the same file (same device and inode on Unix;
/// same canonical path elsewhere). A path that does not exist is nobody's
/// file.
pub fn same_file(a: &Path, b: &Path) -> bool {
    let (Ok(ma), Ok(mb)) = (std::fs::metadata(a), std::fs::metadata(b)) else { return false };
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        ma.dev() == mb.dev() && ma.ino() == mb.ino()
    }
    #[cfg(not(unix))]
    {
        let _ = (ma, mb);
        matches!((a.canonicalize(), b.canonicalize()), (Ok(x), Ok(y)) if x == y)
    }
}

/// Why [`read_regular_bounded`] refused a path.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    #[error("{path}: {source}")]
    Io { path: String, source: std::io::Error },
    /// A directory, FIFO, socket or device: only regular files are read.
    #[error("{path}: not a regular file ({kind}); only regular files are read")]
    NotRegular { path: String, kind: &'static str },
    #[error("{path}: larger than {limit} bytes; a {what} has at most {limit}")]
    TooLarge { path: String, limit: u64, what: &'static str },
}

fn file_kind(t: std::fs::FileType) -> &'static str {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if t.is_fifo() {
            return "a FIFO";
        }
        if t.is_char_device() || t.is_block_device() {
            return "a device";
        }
        if t.is_socket() {
            return "a socket";
        }
    }
    if t.is_dir() { "a directory" } else { "not a file" }
}

/// The whole of `path`, if it is a regular file (a symlink is followed) of at
/// most `limit` bytes; `what` names it in the error ("shard file"). The type
/// is checked before the file is opened (a FIFO would block the open) and
/// again on the open file, and the read stops after `limit + 1` bytes, so a
/// file that grows, or lies about its size, costs at most that much.
pub fn read_regular_bounded(path: &Path, limit: u64, what: &'static str) -> Result<Vec<u8>, ReadError> {
    let name = || path.display().to_string();
    let io = |source| ReadError::Io { path: name(), source };
    let check = |m: &std::fs::Metadata| {
        if !m.is_file() {
            return Err(ReadError::NotRegular { path: name(), kind: file_kind(m.file_type()) });
        }
        if m.len() > limit {
            return Err(ReadError::TooLarge { path: name(), limit, what });
        }
        Ok(())
    };
    check(&std::fs::metadata(path).map_err(io)?)?;
    let f = File::open(path).map_err(io)?;
    check(&f.metadata().map_err(io)?)?;
    let mut bytes = Vec::new();
    f.take(limit + 1).read_to_end(&mut bytes).map_err(io)?;
    if bytes.len() as u64 > limit {
        return Err(ReadError::TooLarge { path: name(), limit, what });
    }
    Ok(bytes)
}

/// A file read up to its end or up to its first line longer than the limit.
#[derive(Debug, Default)]
pub struct BoundedRead {
    /// Every line before the first one over the limit (with newlines).
    pub bytes: Vec<u8>,
    /// The 1-based number of the first line over the limit, if any.
    pub line_too_long: Option<usize>,
}

/// Read `path` line by line, never holding more than `limit` bytes of one
/// line (plus the line ending): a longer line stops the reading.
pub fn read_lines_bounded(path: &Path, limit: usize) -> std::io::Result<BoundedRead> {
    // A FIFO would block the open, a device never end: regular files only.
    let m = std::fs::metadata(path)?;
    if !m.is_file() {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            format!("not a regular file ({}); only regular files are read", file_kind(m.file_type())),
        ));
    }
    let mut reader = BufReader::new(File::open(path)?);
    let mut out = BoundedRead::default();
    let mut line_no = 0usize;
    loop {
        let start = out.bytes.len();
        // Room for the limit and a "\r\n".
        let n = (&mut reader).take(limit as u64 + 2).read_until(b'\n', &mut out.bytes)?;
        if n == 0 {
            break;
        }
        line_no += 1;
        let line = &out.bytes[start..];
        let mut content = line.len();
        if line.ends_with(b"\n") {
            content -= 1;
            if line[..content].ends_with(b"\r") {
                content -= 1;
            }
        }
        if content > limit {
            out.bytes.truncate(start);
            out.line_too_long = Some(line_no);
            break;
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("tawdi-fsio-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn atomic_write_replaces_and_leaves_no_temporary_file() {
        let d = scratch("atomic");
        let p = d.join("policy.safetensors");
        write_atomic(&p, b"old").unwrap();
        write_atomic(&p, b"new contents").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"new contents");
        let names: Vec<_> = std::fs::read_dir(&d).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert_eq!(names.len(), 1, "{names:?}");
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn a_failed_write_of_one_file_writes_none() {
        let d = scratch("allornone");
        let a = d.join("sigma.json");
        write_atomic(&a, b"old sigma").unwrap();
        // The second target's folder does not exist: its temporary file
        // cannot be created, so the first target must stay as it was.
        let files = vec![(a.clone(), b"new sigma".to_vec()), (d.join("missing/train.json"), b"x".to_vec())];
        assert!(write_all_atomic(&files).is_err());
        assert_eq!(std::fs::read(&a).unwrap(), b"old sigma");
        let names: Vec<_> = std::fs::read_dir(&d).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert_eq!(names.len(), 1, "no temporary file left: {names:?}");
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn same_file_sees_through_other_paths_and_symlinks() {
        let d = scratch("same");
        let p = d.join("a.jsonl");
        std::fs::write(&p, b"x").unwrap();
        assert!(same_file(&p, &d.join("./a.jsonl")));
        std::fs::create_dir_all(d.join("sub")).unwrap();
        assert!(same_file(&p, &d.join("sub/../a.jsonl")));
        #[cfg(unix)]
        {
            std::os::unix::fs::symlink(&p, d.join("link.jsonl")).unwrap();
            assert!(same_file(&p, &d.join("link.jsonl")));
            std::fs::hard_link(&p, d.join("hard.jsonl")).unwrap();
            assert!(same_file(&p, &d.join("hard.jsonl")));
        }
        assert!(!same_file(&p, &d.join("other.mcap")));
        let _ = std::fs::remove_dir_all(&d);
    }

    /// Issue 34, item 6: only regular files, and only up to the limit: a
    /// symlink to /dev/zero (which reports size 0 and never ends) and a
    /// FIFO (whose open blocks until a writer comes) are refused at once, a
    /// file over the limit too; a symlink to a regular file is read.
    #[test]
    fn only_regular_files_within_the_limit_are_read() {
        let d = scratch("regular");
        let p = d.join("shard.json");
        std::fs::write(&p, b"{}").unwrap();
        assert_eq!(read_regular_bounded(&p, 2, "shard file").unwrap(), b"{}");
        assert!(matches!(read_regular_bounded(&p, 1, "shard file"), Err(ReadError::TooLarge { limit: 1, .. })));
        assert!(matches!(read_regular_bounded(&d, 100, "x"), Err(ReadError::NotRegular { kind: "a directory", .. })));
        assert!(matches!(read_regular_bounded(&d.join("none"), 100, "x"), Err(ReadError::Io { .. })));
        #[cfg(unix)]
        {
            std::os::unix::fs::symlink(&p, d.join("link.json")).unwrap();
            assert_eq!(read_regular_bounded(&d.join("link.json"), 10, "x").unwrap(), b"{}");
            std::os::unix::fs::symlink("/dev/zero", d.join("zero.json")).unwrap();
            let e = read_regular_bounded(&d.join("zero.json"), 1 << 20, "shard file").unwrap_err();
            assert!(e.to_string().contains("not a regular file (a device)"), "{e}");
            assert!(read_lines_bounded(&d.join("zero.json"), 1024).is_err());
            let fifo = d.join("fifo.json");
            let made = std::process::Command::new("mkfifo").arg(&fifo).status().is_ok_and(|s| s.success());
            if made {
                let e = read_regular_bounded(&fifo, 1 << 20, "shard file").unwrap_err();
                assert!(e.to_string().contains("a FIFO"), "{e}");
                assert!(read_lines_bounded(&fifo, 1024).is_err());
            } else {
                eprintln!("mkfifo not available: FIFO case not run");
            }
        }
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn a_line_over_the_limit_stops_the_read_with_bounded_memory() {
        let d = scratch("bounded");
        let p = d.join("big.jsonl");
        let mut f = File::create(&p).unwrap();
        f.write_all(b"{\"a\":1}\r\n{\"b\":2}\n").unwrap();
        // 64 KiB of one line against a 1 KiB limit: the reader stops after
        // at most limit + 2 bytes of it.
        f.write_all(&vec![b'x'; 64 << 10]).unwrap();
        f.write_all(b"\n{\"c\":3}\n").unwrap();
        drop(f);
        let r = read_lines_bounded(&p, 1024).unwrap();
        assert_eq!(r.line_too_long, Some(3));
        assert_eq!(r.bytes, b"{\"a\":1}\r\n{\"b\":2}\n");
        let r = read_lines_bounded(&p, 1 << 20).unwrap();
        assert_eq!(r.line_too_long, None);
        assert_eq!(r.bytes.len(), std::fs::metadata(&p).unwrap().len() as usize);
        // Exactly at the limit is fine, with or without a final newline.
        std::fs::write(&p, vec![b'y'; 1024]).unwrap();
        assert_eq!(read_lines_bounded(&p, 1024).unwrap().line_too_long, None);
        std::fs::write(&p, vec![b'y'; 1025]).unwrap();
        assert_eq!(read_lines_bounded(&p, 1024).unwrap().line_too_long, Some(1));
        let _ = std::fs::remove_dir_all(&d);
    }
}
