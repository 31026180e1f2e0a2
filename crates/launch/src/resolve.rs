//! Finding each node's program before anything starts, so a typo fails the launch cleanly
//! instead of leaving half the nodes running.

use std::ffi::OsStr;
use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};

/// Where a program name was looked for and not found.
#[derive(Debug)]
pub(crate) struct NotFound {
    pub(crate) searched: Vec<PathBuf>,
}

/// A name with a '/' is a path (relative to the current directory); any other name is looked
/// up in `search_dirs`, then in each entry of `path_variable` (PATH).
pub(crate) fn program(
    executable: &str,
    search_dirs: &[PathBuf],
    path_variable: Option<&OsStr>,
) -> Result<PathBuf, NotFound> {
    if executable.contains('/') {
        let path = PathBuf::from(executable);
        return if is_executable_file(&path) { Ok(path) } else { Err(NotFound { searched: vec![path] }) };
    }
    let path_dirs = path_variable.map(|paths| std::env::split_paths(paths).collect::<Vec<_>>()).unwrap_or_default();
    let dirs: Vec<PathBuf> = search_dirs
        .iter()
        .cloned()
        .chain(path_dirs.into_iter().map(|dir| if dir.as_os_str().is_empty() { PathBuf::from(".") } else { dir }))
        .collect();
    dirs.iter()
        .map(|dir| dir.join(executable))
        .find(|candidate| is_executable_file(candidate))
        .ok_or(NotFound { searched: dirs })
}

fn is_executable_file(path: &Path) -> bool {
    path.metadata().is_ok_and(|metadata| metadata.is_file() && metadata.permissions().mode() & 0o111 != 0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn search_dirs_come_before_path() {
        let first = tempfile::tempdir().unwrap();
        let program_path = first.path().join("sh");
        std::fs::write(&program_path, "#!/bin/sh\n").unwrap();
        std::fs::set_permissions(&program_path, std::fs::Permissions::from_mode(0o755)).unwrap();
        let found = program("sh", &[first.path().to_owned()], Some(OsStr::new("/bin:/usr/bin"))).unwrap();
        assert_eq!(found, program_path);
    }

    #[test]
    fn not_found_lists_every_place_looked() {
        let error = program("no-such-program", &[PathBuf::from("/nowhere")], Some(OsStr::new("/a::/b"))).unwrap_err();
        let expected: Vec<PathBuf> = ["/nowhere", "/a", ".", "/b"].iter().map(PathBuf::from).collect();
        assert_eq!(error.searched, expected);
    }

    #[test]
    fn paths_are_not_searched() {
        let error = program("./no-such-program", &[PathBuf::from("/bin")], None).unwrap_err();
        assert_eq!(error.searched, vec![PathBuf::from("./no-such-program")]);
        assert!(program("/bin/sh", &[], None).is_ok());
    }
}
