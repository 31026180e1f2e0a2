//! Where a run's code came from.

use wgail_rl::checkpoint::Provenance;

/// The commit this build was made from (`-dirty` if the tree had changes); `None` outside git.
pub fn git_commit() -> Option<String> {
    Some(env!("WGAIL_GIT_COMMIT")).filter(|c| !c.is_empty()).map(str::to_owned)
}

/// A checkpoint's provenance for a run starting now, from this build, on `dataset` (the bags
/// a learned reward trains on; `None` for the env reward).
pub fn provenance(dataset: Option<serde_json::Value>) -> Provenance {
    let created_unix_s = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_secs());
    Provenance { git_commit: git_commit(), created_unix_s, dataset }
}
