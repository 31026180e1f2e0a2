//! Where the MuJoCo model XMLs of the tasks live, and loading them.

use std::path::{Path, PathBuf};
use std::str::FromStr;

use mujoco_rs::wrappers::MjModel;

/// The tasks of the paper (plus a fast smoke task), by their Gymnasium ids.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Task {
    HalfCheetah,
    Hopper,
    Walker2d,
    Ant,
    InvertedPendulum,
}

impl Task {
    pub const ALL: [Task; 5] =
        [Task::HalfCheetah, Task::Hopper, Task::Walker2d, Task::Ant, Task::InvertedPendulum];

    /// The Gymnasium environment id.
    pub fn id(self) -> &'static str {
        match self {
            Task::HalfCheetah => "HalfCheetah-v5",
            Task::Hopper => "Hopper-v5",
            Task::Walker2d => "Walker2d-v5",
            Task::Ant => "Ant-v5",
            Task::InvertedPendulum => "InvertedPendulum-v5",
        }
    }

    /// The model file Gymnasium 1.4.0 loads for this id by default.
    pub fn xml_file(self) -> &'static str {
        match self {
            Task::HalfCheetah => "half_cheetah.xml",
            Task::Hopper => "hopper.xml",
            Task::Walker2d => "walker2d_v5.xml",
            Task::Ant => "ant.xml",
            Task::InvertedPendulum => "inverted_pendulum.xml",
        }
    }
}

impl std::fmt::Display for Task {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.id())
    }
}

// Serialized as the Gymnasium id, so files stay readable and survive reordering the enum.
impl serde::Serialize for Task {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.serialize_str(self.id())
    }
}

impl<'de> serde::Deserialize<'de> for Task {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let id = String::deserialize(deserializer)?;
        id.parse().map_err(serde::de::Error::custom)
    }
}

impl FromStr for Task {
    type Err = ModelError;

    fn from_str(id: &str) -> Result<Self, Self::Err> {
        Task::ALL
            .into_iter()
            .find(|task| task.id() == id)
            .ok_or_else(|| ModelError::UnknownTask(id.to_owned()))
    }
}

#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    #[error("unknown task '{0}'; known tasks: HalfCheetah-v5, Hopper-v5, Walker2d-v5, Ant-v5, InvertedPendulum-v5")]
    UnknownTask(String),
    #[error("model directory not configured: set WGAIL_MODELS_DIR, or run scripts/setup and build through cargo")]
    NoModelsDir,
    #[error("model file {} not found (run scripts/setup to extract the models from the gymnasium wheel)", .0.display())]
    Missing(PathBuf),
    #[error("MuJoCo could not load {}: {message}", path.display())]
    Load { path: PathBuf, message: String },
}

/// The directory holding the model XMLs: `WGAIL_MODELS_DIR` at run time if set,
/// else `.deps/models` of the checkout this was built from.
pub fn models_dir() -> Result<PathBuf, ModelError> {
    if let Some(dir) = std::env::var_os("WGAIL_MODELS_DIR") {
        return Ok(PathBuf::from(dir));
    }
    option_env!("WGAIL_DEPS_DIR")
        .map(|deps| Path::new(deps).join("models"))
        .ok_or(ModelError::NoModelsDir)
}

/// The path of a task's model XML, checked to exist.
pub fn model_path(task: Task) -> Result<PathBuf, ModelError> {
    let path = models_dir()?.join(task.xml_file());
    if path.is_file() {
        Ok(path)
    } else {
        Err(ModelError::Missing(path))
    }
}

/// Loads a task's model with MuJoCo.
pub fn load_model(task: Task) -> Result<MjModel, ModelError> {
    let path = model_path(task)?;
    MjModel::from_xml(&path).map_err(|err| ModelError::Load { path, message: err.to_string() })
}

#[cfg(test)]
mod tests {
    use super::*;
    use mujoco_rs::wrappers::MjData;

    #[test]
    fn task_ids_round_trip_and_unknown_ids_are_named() {
        for task in Task::ALL {
            assert_eq!(task.id().parse::<Task>().unwrap(), task);
        }
        let err = "Humanoid-v5".parse::<Task>().unwrap_err();
        assert!(err.to_string().contains("'Humanoid-v5'"), "{err}");
    }

    #[test]
    fn every_task_model_loads_and_steps() {
        for task in Task::ALL {
            let model = load_model(task).unwrap_or_else(|e| panic!("{task}: {e}"));
            let mut data = MjData::new(&model);
            data.step();
            assert!(data.ffi().time > 0.0, "{task}: time did not advance");
        }
    }

    #[test]
    fn links_the_pinned_mujoco() {
        assert_eq!(crate::mujoco_version(), "3.17.0");
    }
}
