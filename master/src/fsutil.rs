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
    let mut tmp = builder.tempfile_in(dir).map_err(AtomicError::Io)?;
    fill(tmp.as_file_mut()).map_err(AtomicError::Inner)?;
    tmp.as_file_mut().flush().map_err(AtomicError::Io)?;
    tmp.persist(path).map_err(|e| AtomicError::Io(e.error))?;
    Ok(())
}

/// Options for an archive entry whose bytes depend on its contents only: deflated, with a
/// fixed timestamp (so `package`, `ssp` and `identify` write the same archive twice alike).
pub fn reproducible_entry() -> zip::write::SimpleFileOptions {
    zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated)
        .last_modified_time(zip::DateTime::default())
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
/// hidden `.<name>.*.tmp` folder beside it, which the next successful replacement removes),
/// never a mix of old and new files. An existing
/// `path` is replaced (moved aside, then removed once the new folder is in place) only if it
/// is a folder holding nothing but files named in `replaceable` and leftover `.*.tmp` files.
pub fn replace_dir<T, E>(path: &Path, replaceable: &[&str], fill: impl FnOnce(&Path) -> Result<T, E>) -> Result<T, AtomicError<E>> {
    let name = path
        .file_name()
        .ok_or_else(|| std::io::Error::new(std::io::ErrorKind::InvalidInput, format!("{}: not a folder name", path.display())));
    let name = name.map_err(AtomicError::Io)?.to_string_lossy().into_owned();
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    std::fs::create_dir_all(dir).map_err(|e| with_path(dir, e))?;
    let exists = check_replaceable(path, replaceable).map_err(AtomicError::Io)?;
    let temp_dir = |tag: &str| {
        let prefix = format!(".{name}.{tag}");
        let mut builder = tempfile::Builder::new();
        builder.prefix(&prefix).suffix(".tmp");
        builder.tempdir_in(dir).map_err(|e| with_path(dir, e))
    };
    let fresh = temp_dir("")?;
    let value = fill(fresh.path()).map_err(AtomicError::Inner)?;
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        // A temporary folder is private (0700); the result is as readable as any folder.
        let mode = std::fs::Permissions::from_mode(0o755);
        std::fs::set_permissions(fresh.path(), mode).map_err(|e| with_path(fresh.path(), e))?;
    }
    // The old folder goes onto an empty folder of its own (rename may replace an empty one),
    // which removes it when dropped.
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
    remove_leftovers(dir, &name);
    Ok(value)
}

/// Removes the hidden `.<name>.*.tmp` folders beside `<name>` that writers killed while
/// filling (a Slurm task cancelled or pre-empted mid-write) left behind. Run once the new
/// folder is in place, so a leftover is never what a reader sees; two writers of one folder
/// at once are not supported by [`replace_dir`] anyway (the last rename wins). Best effort: a
/// leftover that cannot be removed stays, as it did before.
fn remove_leftovers(dir: &Path, name: &str) {
    let prefix = format!(".{name}.");
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    for entry in entries.flatten() {
        let file_name = entry.file_name();
        let file_name = file_name.to_string_lossy();
        let is_dir = entry.file_type().is_ok_and(|t| t.is_dir());
        if is_dir && file_name.starts_with(&prefix) && file_name.ends_with(".tmp") {
            let _ = std::fs::remove_dir_all(entry.path());
        }
    }
}

fn with_path<E>(path: &Path, e: std::io::Error) -> AtomicError<E> {
    AtomicError::Io(std::io::Error::new(e.kind(), format!("{}: {e}", path.display())))
}

/// Whether `path` exists as a folder that [`replace_dir`] may replace; an error if it exists
/// and may not.
fn check_replaceable(path: &Path, replaceable: &[&str]) -> std::io::Result<bool> {
    let refuse = |why: String| Err(std::io::Error::new(std::io::ErrorKind::AlreadyExists, why));
    let context = |e: std::io::Error| std::io::Error::new(e.kind(), format!("{}: {e}", path.display()));
    match std::fs::symlink_metadata(path) {
        Ok(m) if m.is_dir() => {}
        Ok(_) => {
            return refuse(format!("{} exists and is not a folder; not replacing it", path.display()));
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(false),
        Err(e) => return Err(context(e)),
    }
    for entry in std::fs::read_dir(path).map_err(context)? {
        let entry = entry.map_err(context)?;
        let name = entry.file_name().to_string_lossy().into_owned();
        let leftover = name.starts_with('.') && name.ends_with(".tmp");
        let ours = replaceable.contains(&name.as_str()) || leftover;
        if !(ours && entry.file_type().map_err(context)?.is_file()) {
            let what = "which this command does not write; not replacing the folder";
            return refuse(format!("{} holds {name:?}, {what}", path.display()));
        }
    }
    Ok(true)
}
