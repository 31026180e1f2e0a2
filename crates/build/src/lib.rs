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
