//! Result files are written atomically: into a temporary file in the target's folder, then
//! renamed over the target. A reader sees the old file or the complete new one, never half.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;

#[derive(Debug)]
pub enum AtomicError<E> {
    Io(std::io::Error),
    Inner(E),
}

/// Creates `path` atomically from what `fill` writes into the temporary file.
pub fn atomic_write<E>(path: &Path, fill: impl FnOnce(&mut File) -> Result<(), E>) -> Result<(), AtomicError<E>> {
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let prefix = format!(".{name}.");
    let mut builder = tempfile::Builder::new();
    builder.prefix(&prefix).suffix(".tmp");
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        builder.permissions(std::fs::Permissions::from_mode(0o644));
    }
    let mut tmp = builder
        .tempfile_in(dir)
        .map_err(AtomicError::Io)?;
    fill(tmp.as_file_mut()).map_err(AtomicError::Inner)?;
    tmp.as_file_mut().flush().map_err(AtomicError::Io)?;
    tmp.persist(path).map_err(|e| AtomicError::Io(e.error))?;
    Ok(())
}

/// Writes bytes (or text) atomically.
pub fn write_file(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    atomic_write(path, |f| f.write_all(bytes)).map_err(|e| match e {
        AtomicError::Io(e) | AtomicError::Inner(e) => e,
    })
}

/// Writes through a buffered writer atomically.
pub fn write_with(path: &Path, fill: impl FnOnce(&mut BufWriter<&mut File>) -> std::io::Result<()>) -> std::io::Result<()> {
    atomic_write(path, |f| {
        let mut w = BufWriter::with_capacity(1 << 16, f);
        fill(&mut w)?;
        w.flush()
    })
    .map_err(|e| match e {
        AtomicError::Io(e) | AtomicError::Inner(e) => e,
    })
}

/// Creates the folder `path` whole: `fill` writes into a new temporary folder beside it, which
/// is then renamed to `path`. A process killed while filling leaves the previous folder (and a
/// hidden `.<name>.*.tmp` folder beside it), never a mix of old and new files. An existing
/// `path` is replaced (moved aside, then removed once the new folder is in place) only if it
/// is a folder holding nothing but files named in `replaceable` and leftover `.*.tmp` files.
pub fn replace_dir<T, E>(
    path: &Path,
    replaceable: &[&str],
    fill: impl FnOnce(&Path) -> Result<T, E>,
) -> Result<T, AtomicError<E>> {
    let with_path = |p: &Path, e: std::io::Error| AtomicError::Io(std::io::Error::new(e.kind(), format!("{}: {e}", p.display())));
    let refuse = |why: String| AtomicError::Io(std::io::Error::new(std::io::ErrorKind::AlreadyExists, why));
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).ok_or_else(|| {
        AtomicError::Io(std::io::Error::new(std::io::ErrorKind::InvalidInput, format!("{}: not a folder name", path.display())))
    })?;
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    std::fs::create_dir_all(dir).map_err(|e| with_path(dir, e))?;
    let exists = match std::fs::symlink_metadata(path) {
        Ok(m) if m.is_dir() => true,
        Ok(_) => return Err(refuse(format!("{} exists and is not a folder; not replacing it", path.display()))),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => false,
        Err(e) => return Err(with_path(path, e)),
    };
    if exists {
        if let Some(entry) = foreign_entry(path, replaceable).map_err(|e| with_path(path, e))? {
            return Err(refuse(format!("{} holds {entry:?}, which this command does not write; not replacing the folder", path.display())));
        }
    }
    let temp_dir = |tag: &str| {
        let prefix = format!(".{name}.{tag}");
        tempfile::Builder::new().prefix(&prefix).suffix(".tmp").tempdir_in(dir).map_err(|e| with_path(dir, e))
    };
    let fresh = temp_dir("")?;
    let value = fill(fresh.path()).map_err(AtomicError::Inner)?;
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        // A temporary folder is private (0700); the result is as readable as any folder.
        std::fs::set_permissions(fresh.path(), std::fs::Permissions::from_mode(0o755)).map_err(|e| with_path(fresh.path(), e))?;
    }
    // The old folder goes onto an empty folder of its own (rename may replace an empty one),
    // which then removes it when dropped.
    let aside = if exists { Some(temp_dir("old.")?) } else { None };
    if let Some(a) = &aside {
        std::fs::rename(path, a.path()).map_err(|e| with_path(path, e))?;
    }
    let fresh = fresh.keep();
    if let Err(e) = std::fs::rename(&fresh, path) {
        if let Some(a) = &aside {
            let _ = std::fs::rename(a.path(), path);
        }
        let _ = std::fs::remove_dir_all(&fresh);
        return Err(with_path(path, e));
    }
    Ok(value)
}

/// The first entry of `dir` that is neither a file named in `replaceable` nor a leftover
/// temporary file (`.*.tmp`).
fn foreign_entry(dir: &Path, replaceable: &[&str]) -> std::io::Result<Option<String>> {
    for entry in std::fs::read_dir(dir)? {
        let entry = entry?;
        let name = entry.file_name().to_string_lossy().into_owned();
        let is_file = entry.file_type()?.is_file();
        let leftover = name.starts_with('.') && name.ends_with(".tmp");
        if !(is_file && (replaceable.contains(&name.as_str()) || leftover)) {
            return Ok(Some(name));
        }
    }
    Ok(None)
}
