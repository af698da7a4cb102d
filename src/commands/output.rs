//! Where a command's output file goes, and what it must never replace.
//!
//! - `-` is stdout.
//! - Links are resolved before anything is written: a symlink stays a symlink and its target
//!   gets the output. A link to one of this process's own descriptors (`/dev/stdout`,
//!   `/dev/fd/N`, `/proc/self/fd/N`) is written through that descriptor, as `> out.csv` meant.
//! - An existing FIFO or character device is written in place (never replaced).
//! - A regular file (or a new name) is written to a temporary file beside the resolved target
//!   and renamed over it only when complete; where that directory is not writable but the file
//!   is, the file is rewritten in place.
//! - Nothing that a command reads may be replaced ([`Protected`]): the input file itself (also
//!   through another link or name), and every file of a session directory being read, including
//!   the names a session owns that are not there yet.
//!
//! Owns the output rules of `export`, `process` and `fuse` (see `docs/RELIABILITY.md`). Must
//! not know any format.

use std::fs;
use std::io::{BufWriter, Write};
use std::os::unix::fs::MetadataExt as _;
use std::path::{Component, Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use anyhow::Context as _;

/// What a producer writes into.
pub type Sink = BufWriter<Box<dyn Write>>;

/// The error a write to a closed stdout (`armcap export … -o - | head`) turns into; the
/// binary exits 0 quietly on it, as `cat` would under `head` without SIGPIPE.
#[derive(Debug, thiserror::Error)]
#[error("stdout was closed by the reader")]
pub struct StdoutClosed;

/// Temporary files made by this process, so two exports of one target never share a name.
static PARTIALS: AtomicU64 = AtomicU64::new(0);

/// Longest chain of symbolic links followed (as the kernel's `MAXSYMLINKS`).
const MAX_LINKS: usize = 40;

/// What an output must not replace: the inputs of the command.
#[derive(Clone, Debug, Default)]
pub struct Protected {
    /// Input files, by device and inode (so a hard link or another name is caught too), with
    /// the words that name them in a refusal.
    files: Vec<((u64, u64), String)>,
    /// Input session directories (device, inode), with the names the session owns.
    dirs: Vec<((u64, u64), PathBuf, &'static [&'static str])>,
}

impl Protected {
    /// Nothing protected (an output with no file input).
    pub fn none() -> Protected {
        Protected::default()
    }

    /// Protect the input file `path` (nothing if it does not exist).
    pub fn file(mut self, path: &Path) -> Protected {
        if let Ok(m) = fs::metadata(path) {
            let what = format!("the input file {}", path.display());
            self.files.push(((m.dev(), m.ino()), what));
        }
        self
    }

    /// Protect the session directory `dir`: every file in it now, and the file names a
    /// session owns (`owned`) even where they do not exist yet.
    pub fn session(mut self, dir: &Path, owned: &'static [&'static str]) -> Protected {
        if let Ok(m) = fs::metadata(dir) {
            self.dirs
                .push(((m.dev(), m.ino()), dir.to_path_buf(), owned));
        }
        for entry in fs::read_dir(dir).into_iter().flatten().flatten() {
            if let Some(m) = fs::metadata(entry.path()).ok().filter(|m| m.is_file()) {
                let what = format!(
                    "{} of the session being read ({})",
                    entry.file_name().to_string_lossy(),
                    dir.display()
                );
                self.files.push(((m.dev(), m.ino()), what));
            }
        }
        self
    }

    /// Why writing to `target` (a resolved path, existing or not) would destroy an input.
    fn refusal(&self, target: &Path) -> Option<String> {
        if let Ok(m) = fs::metadata(target) {
            let key = (m.dev(), m.ino());
            if let Some((_, what)) = self.files.iter().find(|(k, _)| *k == key) {
                return Some(what.clone());
            }
        }
        let name = target.file_name()?.to_string_lossy();
        let parent = fs::metadata(parent_of(target)).ok()?;
        let key = (parent.dev(), parent.ino());
        self.dirs
            .iter()
            .find(|(k, _, owned)| *k == key && owned.contains(&name.as_ref()))
            .map(|(_, dir, _)| format!("{name} of the session being read ({})", dir.display()))
    }
}

/// Where an output path really leads.
#[derive(Debug, PartialEq)]
enum Target {
    /// One of this process's open descriptors (`/dev/stdout`, `/proc/self/fd/N`).
    Descriptor(i32),
    /// A path that is not a symbolic link (it may not exist yet).
    Path(PathBuf),
}

/// The directory holding `path` (`.` for a bare name).
fn parent_of(path: &Path) -> &Path {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

/// The descriptor number `path` names if it is one of this process's own descriptor links.
fn own_descriptor(path: &Path) -> Option<i32> {
    let parts: Vec<String> = path
        .components()
        .filter_map(|c| match c {
            Component::Normal(s) => Some(s.to_string_lossy().into_owned()),
            _ => None,
        })
        .collect();
    let parts: Vec<&str> = parts.iter().map(String::as_str).collect();
    let me = std::process::id().to_string();
    let n = match parts.as_slice() {
        ["dev", "stdin"] => "0",
        ["dev", "stdout"] => "1",
        ["dev", "stderr"] => "2",
        ["dev", "fd", n] => n,
        ["proc", pid, "fd", n] if *pid == "self" || *pid == me => n,
        _ => return None,
    };
    n.parse().ok().filter(|n: &i32| *n >= 0)
}

/// Follow `path`'s symbolic links (the last component's, repeatedly) to what it names.
fn resolve(path: &Path) -> anyhow::Result<Target> {
    let mut p = path.to_path_buf();
    for _ in 0..MAX_LINKS {
        if let Some(fd) = own_descriptor(&p).filter(|_| p.is_absolute()) {
            return Ok(Target::Descriptor(fd));
        }
        match fs::symlink_metadata(&p) {
            Ok(m) if m.file_type().is_symlink() => {
                let to =
                    fs::read_link(&p).with_context(|| format!("reading link {}", p.display()))?;
                p = if to.is_absolute() {
                    to
                } else {
                    parent_of(&p).join(to)
                };
            }
            _ => return Ok(Target::Path(p)),
        }
    }
    anyhow::bail!("{}: too many levels of symbolic links", path.display())
}

/// Refuse `path` as an output if it would replace what `protected` holds: the check
/// [`write_output`] makes, for a command to make before it spends time on its work.
pub fn check(path: &Path, protected: &Protected) -> anyhow::Result<()> {
    if path.as_os_str() == "-" {
        return Ok(());
    }
    let (target, via) = match resolve(path)? {
        // The kernel's link of a descriptor leads to its file, whatever its name.
        Target::Descriptor(fd) => (PathBuf::from(format!("/proc/self/fd/{fd}")), String::new()),
        Target::Path(p) if p == path => (p, String::new()),
        Target::Path(p) => {
            let via = format!(" (a link to {})", p.display());
            (p, via)
        }
    };
    match protected.refusal(&target) {
        Some(what) => anyhow::bail!(
            "{}{via}: refusing to write the output over {what}; choose another output file",
            path.display()
        ),
        None => Ok(()),
    }
}

/// Write through `produce` to `path` by the rules in the module doc, refusing any target that
/// `protected` holds.
pub fn write_output<T>(
    path: &Path,
    protected: &Protected,
    produce: impl FnOnce(&mut Sink) -> anyhow::Result<T>,
) -> anyhow::Result<T> {
    if path.as_os_str() == "-" {
        return to_stdout(produce);
    }
    check(path, protected)?;
    let target = match resolve(path)? {
        Target::Descriptor(fd) => return to_descriptor(path, fd, produce),
        Target::Path(p) => p,
    };
    match fs::metadata(&target).map(|m| m.file_type()) {
        Ok(ft) if ft.is_dir() => anyhow::bail!("{}: is a directory", path.display()),
        Ok(ft) if ft.is_file() => to_temp_then_rename(&target, produce),
        Ok(ft) if is_stream(&ft) => in_place(&target, false, produce),
        Ok(_) => anyhow::bail!(
            "{}: not a regular file, FIFO or character device",
            path.display()
        ),
        Err(_) => to_temp_then_rename(&target, produce),
    }
}

fn is_stream(ft: &fs::FileType) -> bool {
    use std::os::unix::fs::FileTypeExt as _;
    ft.is_fifo() || ft.is_char_device()
}

/// Finish a sink: flush it, and say a closed pipe quietly.
fn finish<T>(mut sink: Sink, produced: anyhow::Result<T>, what: &str) -> anyhow::Result<T> {
    let r = produced.and_then(|v| {
        sink.flush()?;
        Ok(v)
    });
    r.map_err(|e| {
        let closed = e.chain().any(|c| {
            c.downcast_ref::<std::io::Error>()
                .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
        });
        if closed {
            StdoutClosed.into()
        } else {
            e.context(format!("writing to {what}"))
        }
    })
}

fn to_stdout<T>(produce: impl FnOnce(&mut Sink) -> anyhow::Result<T>) -> anyhow::Result<T> {
    let mut sink: Sink = BufWriter::new(Box::new(std::io::stdout()));
    let r = produce(&mut sink);
    finish(sink, r, "stdout")
}

/// One of this process's descriptors: written through a duplicate, so the offset and the
/// append mode the shell set up are shared (`> out.csv`, `>> log.csv`, a pipe, a terminal).
fn to_descriptor<T>(
    path: &Path,
    fd: i32,
    produce: impl FnOnce(&mut Sink) -> anyhow::Result<T>,
) -> anyhow::Result<T> {
    if fd == 1 {
        return to_stdout(produce);
    }
    // SAFETY: `dup` has no memory-safety preconditions; a negative result is checked.
    let dup = unsafe { libc::dup(fd) };
    if dup < 0 {
        return Err(std::io::Error::last_os_error())
            .with_context(|| format!("{}: descriptor {fd} is not open", path.display()));
    }
    // SAFETY: `dup` is a fresh descriptor owned by nothing else; the File takes ownership.
    let file = unsafe { <fs::File as std::os::fd::FromRawFd>::from_raw_fd(dup) };
    let mut sink: Sink = BufWriter::new(Box::new(file));
    let r = produce(&mut sink);
    finish(sink, r, &path.display().to_string())
}

/// A FIFO or a device (or a file whose directory is not writable): written directly, never
/// renamed over, so the node stays what it is.
fn in_place<T>(
    path: &Path,
    truncate: bool,
    produce: impl FnOnce(&mut Sink) -> anyhow::Result<T>,
) -> anyhow::Result<T> {
    let file = fs::OpenOptions::new()
        .write(true)
        .truncate(truncate)
        .open(path)
        .with_context(|| format!("opening {}", path.display()))?;
    let mut sink: Sink = BufWriter::new(Box::new(file));
    let v = produce(&mut sink).with_context(|| format!("writing {}", path.display()))?;
    sink.flush()
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(v)
}

/// A name beside `path` that no other export (of this or another process) uses.
fn partial_name(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map_or("out".into(), |n| n.to_string_lossy());
    let n = PARTIALS.fetch_add(1, Ordering::Relaxed);
    path.with_file_name(format!(".{name}.{}.{n}.partial", std::process::id()))
}

fn to_temp_then_rename<T>(
    path: &Path,
    produce: impl FnOnce(&mut Sink) -> anyhow::Result<T>,
) -> anyhow::Result<T> {
    let tmp = partial_name(path);
    let file = match fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&tmp)
    {
        Ok(f) => f,
        // A directory we may not create in, holding a file we may write: rewrite it in place.
        Err(e) if e.kind() == std::io::ErrorKind::PermissionDenied && path.is_file() => {
            return in_place(path, true, produce);
        }
        Err(e) => return Err(e).with_context(|| format!("creating {}", tmp.display())),
    };
    let synced = file.try_clone().context("duplicating a file handle")?;
    let mut sink: Sink = BufWriter::new(Box::new(file));
    let result = produce(&mut sink)
        .and_then(|v| {
            sink.flush()?;
            synced.sync_all()?;
            Ok(v)
        })
        .with_context(|| format!("writing {}", path.display()))
        .and_then(|v| {
            fs::rename(&tmp, path).with_context(|| format!("renaming into {}", path.display()))?;
            Ok(v)
        });
    if result.is_err() {
        // Best effort: the error being reported matters more than a failed clean-up.
        let _ = fs::remove_file(&tmp);
    }
    result
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn descriptor_links_are_recognised_by_their_path() {
        let me = std::process::id();
        assert_eq!(own_descriptor(Path::new("/dev/stdout")), Some(1));
        assert_eq!(own_descriptor(Path::new("/dev/stderr")), Some(2));
        assert_eq!(own_descriptor(Path::new("/dev/fd/7")), Some(7));
        assert_eq!(own_descriptor(Path::new("/proc/self/fd/3")), Some(3));
        assert_eq!(
            own_descriptor(Path::new(&format!("/proc/{me}/fd/4"))),
            Some(4)
        );
        assert_eq!(own_descriptor(Path::new("/proc/1/fd/4")), None);
        assert_eq!(own_descriptor(Path::new("/dev/null")), None);
        assert_eq!(own_descriptor(Path::new("/dev/fd/x")), None);
    }

    #[test]
    fn a_chain_of_links_resolves_to_its_end_even_when_dangling() {
        let dir = tempfile::tempdir().expect("tempdir");
        let end = dir.path().join("sub/end.csv");
        fs::create_dir(dir.path().join("sub")).expect("mkdir");
        std::os::unix::fs::symlink("sub/end.csv", dir.path().join("a")).expect("link a");
        std::os::unix::fs::symlink(dir.path().join("a"), dir.path().join("b")).expect("link b");
        let got = resolve(&dir.path().join("b")).expect("resolves");
        assert_eq!(got, Target::Path(dir.path().join("sub/end.csv")));
        assert!(!end.exists());
        std::os::unix::fs::symlink("loop", dir.path().join("loop")).expect("loop");
        assert!(resolve(&dir.path().join("loop")).is_err());
    }
}
