//! Shared `build.rs` logic. Crates whose binaries or tests link libtorch or libmujoco
//! call [`emit_runtime_rpaths`] so nobody has to set `LD_LIBRARY_PATH`.

use std::path::PathBuf;

/// The native library directories, taken from the same variables the `-sys` crates read
/// (set by `.cargo/config.toml` after `scripts/setup`, or by the user's shell).
pub fn native_library_dirs() -> Vec<PathBuf> {
    let mut dirs = Vec::new();
    if let Some(libtorch) = std::env::var_os("LIBTORCH") {
        dirs.push(PathBuf::from(libtorch).join("lib"));
    }
    if let Some(mujoco) = std::env::var_os("MUJOCO_DYNAMIC_LINK_DIR") {
        dirs.push(PathBuf::from(mujoco));
    }
    dirs
}

/// Emits an rpath for each native library directory, for this package's binaries, tests,
/// examples and benchmarks.
pub fn emit_runtime_rpaths() {
    println!("cargo:rerun-if-env-changed=LIBTORCH");
    println!("cargo:rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    for dir in native_library_dirs() {
        println!("cargo:rustc-link-arg=-Wl,-rpath,{}", dir.display());
    }
}

/// Embeds the commit the binary is built from as `WGAIL_GIT_COMMIT` (with `-dirty` when the
/// tracked sources differ from it), so runs record the code that made them, even if the tree
/// moves on while they run. Empty outside a git checkout.
pub fn emit_git_commit() {
    let manifest = PathBuf::from(std::env::var_os("CARGO_MANIFEST_DIR").expect("cargo sets CARGO_MANIFEST_DIR"));
    let git = |args: &[&str]| {
        std::process::Command::new("git")
            .args(args)
            .current_dir(&manifest)
            .output()
            .ok()
            .filter(|out| out.status.success())
            .map(|out| String::from_utf8_lossy(&out.stdout).trim().to_owned())
    };
    let commit = git(&["rev-parse", "HEAD"]).unwrap_or_default();
    let dirty = git(&["status", "--porcelain", "--untracked-files=no"]).is_some_and(|s| !s.is_empty());
    let value = if commit.is_empty() || !dirty { commit } else { format!("{commit}-dirty") };
    println!("cargo:rustc-env=WGAIL_GIT_COMMIT={value}");
    if let (Some(git_dir), Some(root)) =
        (git(&["rev-parse", "--absolute-git-dir"]), git(&["rev-parse", "--show-toplevel"]))
    {
        for path in ["HEAD", "index"] {
            println!("cargo:rerun-if-changed={git_dir}/{path}");
        }
        for dir in ["crates", "nodes", "msgs", "tests", "Cargo.toml"] {
            println!("cargo:rerun-if-changed={root}/{dir}");
        }
    }
}
