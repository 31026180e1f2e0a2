//! SROS2 settings from the environment, as rcl reads them: `ROS_SECURITY_ENABLE=true` and
//! `ROS_SECURITY_KEYSTORE` switch security on, `ROS_SECURITY_STRATEGY` says what a node without
//! valid credentials does, and `--enclave` (or `ROS_SECURITY_ENCLAVE_OVERRIDE`) picks its identity.

use crate::dds::DdsError;
use std::path::PathBuf;

/// What a node does when security is on but its credentials are missing or invalid.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Strategy {
    /// Refuse to start.
    Enforce,
    /// Warn and run unsecured (rcl's default).
    Permissive,
}

/// Security as the environment asks for it, before the enclave is looked up.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SecurityEnv {
    pub keystore: Option<PathBuf>,
    pub strategy: Strategy,
    pub enclave_override: Option<String>,
}

impl SecurityEnv {
    /// `None` unless `ROS_SECURITY_ENABLE` is `true`.
    pub fn from_vars(var: &impl Fn(&str) -> Option<String>) -> Result<Option<SecurityEnv>, DdsError> {
        if var("ROS_SECURITY_ENABLE").as_deref().map(str::trim) != Some("true") {
            return Ok(None);
        }
        let strategy = match var("ROS_SECURITY_STRATEGY").as_deref().map(str::trim) {
            None | Some("") | Some("Permissive") => Strategy::Permissive,
            Some("Enforce") => Strategy::Enforce,
            Some(other) => return Err(DdsError::BadStrategy(other.to_owned())),
        };
        let nonempty = |name| var(name).map(|v| v.trim().to_owned()).filter(|v| !v.is_empty());
        Ok(Some(SecurityEnv {
            keystore: nonempty("ROS_SECURITY_KEYSTORE").map(PathBuf::from),
            strategy,
            enclave_override: nonempty("ROS_SECURITY_ENCLAVE_OVERRIDE"),
        }))
    }

    /// The checked enclave directory to authenticate with, or `None` to run unsecured, which
    /// only [`Strategy::Permissive`] allows (with a warning).
    pub fn enclave_dir(&self, enclave_flag: Option<&str>) -> Result<Option<PathBuf>, DdsError> {
        match (self.checked_enclave(enclave_flag), self.strategy) {
            (Ok(dir), _) => Ok(Some(dir)),
            (Err(e), Strategy::Enforce) => Err(e),
            (Err(e), Strategy::Permissive) => {
                tracing::warn!("{e}; running unsecured, as ROS_SECURITY_STRATEGY is not Enforce");
                Ok(None)
            }
        }
    }

    fn checked_enclave(&self, enclave_flag: Option<&str>) -> Result<PathBuf, DdsError> {
        let keystore = self.keystore.as_ref().ok_or(DdsError::NoKeystore)?;
        let enclave = self.enclave_override.as_deref().or(enclave_flag).ok_or(DdsError::NoEnclave)?;
        let failed = |source| DdsError::Credentials {
            keystore: keystore.clone(),
            enclave: enclave.to_owned(),
            source: Box::new(source),
        };
        let dir = wgail_security::enclave_dir(keystore, enclave).map_err(failed)?;
        wgail_security::check_enclave(&dir).map_err(failed)?;
        Ok(dir)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashMap;

    fn env(vars: &[(&str, &str)]) -> Result<Option<SecurityEnv>, DdsError> {
        let vars: HashMap<String, String> = vars.iter().map(|(k, v)| (k.to_string(), v.to_string())).collect();
        SecurityEnv::from_vars(&|name| vars.get(name).cloned())
    }

    #[test]
    fn off_unless_enabled_and_strict_about_the_strategy() {
        assert_eq!(env(&[("ROS_SECURITY_KEYSTORE", "/ks")]).unwrap(), None);
        assert_eq!(env(&[("ROS_SECURITY_ENABLE", "false")]).unwrap(), None);
        let on = env(&[("ROS_SECURITY_ENABLE", "true"), ("ROS_SECURITY_KEYSTORE", "/ks")]).unwrap().unwrap();
        assert_eq!(on.strategy, Strategy::Permissive);
        let err = env(&[("ROS_SECURITY_ENABLE", "true"), ("ROS_SECURITY_STRATEGY", "enforce")]).unwrap_err();
        assert_eq!(err.to_string(), "ROS_SECURITY_STRATEGY='enforce' is neither Enforce nor Permissive");
    }

    #[test]
    fn enforce_names_what_is_missing_and_permissive_runs_unsecured() {
        let enforce = SecurityEnv { keystore: None, strategy: Strategy::Enforce, enclave_override: None };
        let err = enforce.enclave_dir(Some("/wgail/sim")).unwrap_err().to_string();
        assert_eq!(err, "ROS_SECURITY_ENABLE=true, but ROS_SECURITY_KEYSTORE is not set");
        let tmp = tempfile::tempdir().unwrap();
        let enforce = SecurityEnv { keystore: Some(tmp.path().to_owned()), ..enforce };
        let err = enforce.enclave_dir(None).unwrap_err().to_string();
        assert!(err.contains("no enclave: pass --enclave"), "{err}");
        let err = enforce.enclave_dir(Some("/wgail/sim")).unwrap_err().to_string();
        assert!(err.contains("enclave /wgail/sim in keystore") && err.contains("has no identity_ca.cert.pem"), "{err}");
        let permissive = SecurityEnv { strategy: Strategy::Permissive, ..enforce.clone() };
        assert_eq!(permissive.enclave_dir(Some("/wgail/sim")).unwrap(), None);

        let keystore = wgail_security::Keystore::create(tmp.path(), 3).unwrap();
        let made = keystore
            .create_enclave(&wgail_security::allow_all("/wgail/sim"), 3, &wgail_security::Validity::days_from_now(1))
            .unwrap();
        assert_eq!(enforce.enclave_dir(Some("/wgail/sim")).unwrap(), Some(made.clone()));
        let overridden = SecurityEnv { enclave_override: Some("/wgail/sim".into()), ..enforce };
        assert_eq!(overridden.enclave_dir(Some("/wgail/other")).unwrap(), Some(made));
    }
}
