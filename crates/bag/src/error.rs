//! What can go wrong with a bag, always naming the file.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum BagError {
    #[error("MCAP: {0}")]
    Mcap(#[from] mcap::McapError),
    #[error(transparent)]
    Definition(#[from] wgail_msgs::definitions::DefinitionError),
    #[error(transparent)]
    Cdr(#[from] wgail_msgs::cdr::CdrError),
    #[error("{}: {source}", path.display())]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{}: no such bag (neither a bag directory nor an .mcap file)", .0.display())]
    NotFound(PathBuf),
    #[error("{}: no metadata.yaml; a rosbag2 bag is a directory with metadata.yaml and .mcap files (or pass a single .mcap file)", .0.display())]
    MissingMetadata(PathBuf),
    #[error("{}: no metadata.yaml, but {mcap_files} .mcap file(s): the recording was never finished (the recorder crashed or was killed, or it is still running); `wgail bag recover {} -o NEW_BAG` rewrites what was flushed", path.display(), path.display())]
    UnfinishedRecording { path: PathBuf, mcap_files: usize },
    #[error("{}: bad metadata.yaml: {message}", path.display())]
    BadMetadata { path: PathBuf, message: String },
    #[error("{}: not a valid MCAP file ({message}); if the recorder crashed, `wgail bag recover` can rewrite what was flushed", path.display())]
    Corrupt { path: PathBuf, message: String },
    #[error("{}: topic {topic} has type {type_name} with a schema that differs from wgail-msgs' definition", path.display())]
    SchemaMismatch { path: PathBuf, topic: String, type_name: String },
    #[error("{}: topic {topic} has type '{type_name}', which wgail-msgs does not define; --salvage reads the rest", path.display())]
    UnknownType { path: PathBuf, topic: String, type_name: String },
    #[error("{}: message {index} on {topic} does not decode as {type_name}: {message}", path.display())]
    BadMessage { path: PathBuf, topic: String, type_name: String, index: usize, message: String },
    #[error("{}: holds no .mcap files to recover", .0.display())]
    NothingToRecover(PathBuf),
    #[error("{}: holds no demonstrations (no wgail_msgs/msg/StepRecord messages)", .0.display())]
    NoDemonstrations(PathBuf),
    #[error("{}: demonstration {demo_id} has no actions (an episode start, but no step records)", path.display())]
    DemoWithoutActions { path: PathBuf, demo_id: String },
    #[error("{}: demonstration {demo_id} step {step}: {what} has {got} values, earlier ones had {expected}", path.display())]
    DimensionChanged { path: PathBuf, demo_id: String, step: u64, what: &'static str, expected: usize, got: usize },
    #[error("{}, line {line}: {message}", path.display())]
    BadWeights { path: PathBuf, line: usize, message: String },
    #[error("{}: already exists and is not empty; choose a new bag directory", .0.display())]
    OutputExists(PathBuf),
    #[error("{} needs more pairs than {member} holds: record more of it", stage.display())]
    StageShort { stage: PathBuf, member: String },
    #[error("{}: {message}", bag.display())]
    StageMismatch { bag: PathBuf, message: String },
}

impl BagError {
    pub(crate) fn io(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> BagError {
        let path = path.into();
        move |source| BagError::Io { path, source }
    }
}
