//! Stage 1, **parse**: read a mission file and its includes with located diagnostics.
//!
//! Files are read with [`crate::source`] (every error names file, line and column and
//! shows the line). Mission files always allow a bare value for an optional field (RON's
//! `implicit_some`), so `name: "approach"` needs no `Some(...)`, and a step is written
//! `Straight(length: ...)` (`unwrap_variant_newtypes`). Includes are resolved
//! relative to the including file; a missing or cyclic include is reported at the
//! include's text. A file included twice (a diamond) is read once.

use std::path::{Path, PathBuf};

use serde::de::DeserializeOwned;

use crate::mission::ast::{Library, Mission, Text};
use crate::source::{self, Diagnostic, Diagnostics, SourceFile};

/// A mission and everything it includes.
#[derive(Debug, Clone)]
pub struct Loaded {
    /// The files read: `files[0]` is the mission, then the includes in the order met.
    pub files: Vec<SourceFile>,
    /// Their paths (the mission's own may be a display name for text given in memory).
    pub paths: Vec<PathBuf>,
    /// The mission.
    pub mission: Mission,
    /// The included libraries, each with the index of its file.
    pub libraries: Vec<(usize, Library)>,
}

/// Read a RON value of the mission language from `file` (with `implicit_some`).
pub fn read<T: DeserializeOwned>(file: &SourceFile) -> Result<T, Diagnostic> {
    let doc = source::parse_document(file)?;
    let mut ext = doc.extensions;
    ext.implicit_some = true;
    ext.unwrap_variant_newtypes = true;
    source::from_node_with(&doc.root, file, ext)
}

/// Load a mission file and its includes.
pub fn load_file(path: &Path) -> Result<Loaded, Diagnostics> {
    let file = SourceFile::read(path).map_err(one)?;
    load(file, path.to_path_buf())
}

/// Load a mission from text; includes are resolved relative to `path`'s directory.
pub fn load_str(path: &Path, text: &str) -> Result<Loaded, Diagnostics> {
    load(
        SourceFile::new(path.display().to_string(), text),
        path.to_path_buf(),
    )
}

fn one(d: Diagnostic) -> Diagnostics {
    let mut ds = Diagnostics::new();
    ds.push(d);
    ds
}

fn load(file: SourceFile, path: PathBuf) -> Result<Loaded, Diagnostics> {
    let mission: Mission = read(&file).map_err(one)?;
    let mut loaded = Loaded {
        files: vec![file],
        paths: vec![path.clone()],
        mission,
        libraries: Vec::new(),
    };
    let mut diags = Diagnostics::new();
    let includes = loaded.mission.include.clone();
    let mut stack = vec![canonical(&path)];
    for inc in &includes {
        include(&mut loaded, 0, inc, &mut stack, &mut diags);
    }
    diags.into_result()?;
    Ok(loaded)
}

fn canonical(p: &Path) -> PathBuf {
    std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf())
}

/// Resolve a path written in file `from` (relative to its directory).
pub fn resolve(loaded: &Loaded, from: usize, written: &str) -> PathBuf {
    let base = loaded.paths[from].parent().unwrap_or(Path::new("."));
    base.join(written)
}

fn include(
    loaded: &mut Loaded,
    from: usize,
    inc: &Text,
    stack: &mut Vec<PathBuf>,
    diags: &mut Diagnostics,
) {
    let path = resolve(loaded, from, inc);
    let canon = canonical(&path);
    if let Some(pos) = stack.iter().position(|p| *p == canon) {
        let cycle: Vec<String> = stack[pos..]
            .iter()
            .chain(std::iter::once(&canon))
            .map(|p| {
                p.file_name().map_or_else(
                    || p.display().to_string(),
                    |n| n.to_string_lossy().into_owned(),
                )
            })
            .collect();
        diags.push(
            Diagnostic::at(
                &loaded.files[from],
                inc.span(),
                format!("include cycle: {}", cycle.join(" → ")),
            )
            .with_help("a file cannot include itself, directly or through other files"),
        );
        return;
    }
    if loaded.paths.iter().any(|p| canonical(p) == canon) {
        return; // already read (a diamond)
    }
    let file = match SourceFile::read(&path) {
        Ok(f) => f,
        Err(e) => {
            diags.push(
                Diagnostic::at(
                    &loaded.files[from],
                    inc.span(),
                    format!(
                        "cannot read included file `{}`: {}",
                        path.display(),
                        e.message()
                    ),
                )
                .with_help("include paths are relative to the file that includes them"),
            );
            return;
        }
    };
    let lib: Library = match read(&file) {
        Ok(l) => l,
        Err(e) => {
            diags.push(e);
            return;
        }
    };
    let idx = loaded.files.len();
    loaded.files.push(file);
    loaded.paths.push(path);
    let nested = lib.include.clone();
    loaded.libraries.push((idx, lib));
    stack.push(canon);
    for n in &nested {
        include(loaded, idx, n, stack, diags);
    }
    stack.pop();
}

/// The robot file a mission names, resolved relative to the mission.
pub fn robot_path(loaded: &Loaded) -> PathBuf {
    resolve(loaded, 0, &loaded.mission.robot)
}

/// Load the robot file the mission names (or `override_path`) with `load` (the engine's
/// part, [`crate::robot::load_file`], or a caller's whole file), reporting a failure at
/// the mission's `robot` field.
pub fn load_robot<R>(
    loaded: &Loaded,
    override_path: Option<&Path>,
    load: impl FnOnce(&Path) -> Result<R, Diagnostics>,
) -> Result<R, Diagnostics> {
    let path = override_path.map_or_else(|| robot_path(loaded), Path::to_path_buf);
    load(&path).map_err(|e| {
        let d = match override_path {
            Some(_) => Diagnostic::without_position(
                path.display().to_string(),
                source::DiagnosticKind::Semantic,
                format!("cannot load the robot file: {e}"),
            ),
            None => Diagnostic::at(
                &loaded.files[0],
                loaded.mission.robot.span(),
                format!("cannot load the robot file `{}`: {e}", path.display()),
            )
            .with_help("the robot path is relative to the mission file"),
        };
        one(d)
    })
}
