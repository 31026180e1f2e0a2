//! Where the MuJoCo model XMLs of the tasks live, and loading them.

use std::path::{Path, PathBuf};

use mujoco_rs::wrappers::MjModel;

use crate::tasks::Task;

#[derive(Debug, thiserror::Error)]
pub enum ModelError {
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
    option_env!("WGAIL_DEPS_DIR").map(|deps| Path::new(deps).join("models")).ok_or(ModelError::NoModelsDir)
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
