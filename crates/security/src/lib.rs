//! SROS2 security without ROS installed: policies, keystores and the credential checks a node
//! makes before it joins a secured domain.
//!
//! - [`policy`]: the SROS2 policy format and the DDS topics each rule grants;
//! - [`documents`]: governance and permissions XML;
//! - [`keystore`]: the CA, enclave identities and signed documents, in SROS2's layout;
//! - [`credentials`]: the checks of an enclave that RustDDS does not make.

pub mod credentials;
pub mod documents;
pub mod keystore;
pub mod policy;

pub use credentials::{check_enclave, check_enclave_at, ENCLAVE_FILES};
pub use keystore::{enclave_dir, validate_enclave_name, Keystore, Validity, DEFAULT_VALID_DAYS};
pub use policy::{allow_all, EnclavePolicy, Policy, PolicyError};

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum SecurityError {
    #[error("{}: {source}", path.display())]
    Io { path: PathBuf, source: std::io::Error },
    #[error("could not {what}: {source}")]
    Crypto { what: String, source: openssl::error::ErrorStack },
    #[error(transparent)]
    Policy(#[from] PolicyError),
    #[error("{} already holds a keystore", .0.display())]
    KeystoreExists(PathBuf),
    #[error("{} is not a keystore: it has no {} (make one with `wgail security create-keystore`)", path.display(), missing.display())]
    NotAKeystore { path: PathBuf, missing: PathBuf },
    #[error("enclave name '{name}': {reason}")]
    BadEnclaveName { name: String, reason: String },
    #[error("enclave {} has no {file} (make it with `wgail security create-enclave`)", enclave.display())]
    MissingFile { enclave: PathBuf, file: &'static str },
    #[error("certificate {} expired on {not_after}", file.display())]
    Expired { file: PathBuf, not_after: String },
    #[error("certificate {} is not valid before {not_before}", file.display())]
    NotYetValid { file: PathBuf, not_before: String },
    #[error("certificate {} was not issued by the identity CA {}", cert.display(), ca.display())]
    WrongIssuer { cert: PathBuf, ca: PathBuf },
    #[error("key {}: {reason}", path.display())]
    UnusableKey { path: PathBuf, reason: String },
    #[error("{} is not signed by the permissions CA {}: {reason}", file.display(), ca.display())]
    BadSignature { file: PathBuf, ca: PathBuf, reason: String },
    #[error("{} grants nothing to {subject}: {why}", permissions.display())]
    NoGrant { permissions: PathBuf, subject: String, why: String },
}

impl SecurityError {
    pub(crate) fn crypto(what: impl Into<String>, source: openssl::error::ErrorStack) -> Self {
        SecurityError::Crypto { what: what.into(), source }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn keystore_with(dir: &Path, enclave: &str, validity: &Validity) -> (Keystore, PathBuf) {
        let keystore = Keystore::create(dir, 5).unwrap();
        let enclave_dir = keystore.create_enclave(&allow_all(enclave), 5, validity).unwrap();
        (keystore, enclave_dir)
    }

    #[test]
    fn a_new_enclave_passes_its_checks_in_sros2_layout() {
        let tmp = tempfile::tempdir().unwrap();
        let (keystore, dir) = keystore_with(tmp.path(), "/wgail/trainer", &Validity::days_from_now(30));
        assert_eq!(dir, tmp.path().join("enclaves/wgail/trainer"));
        assert_eq!(check_enclave(&dir).unwrap(), Vec::<String>::new());
        for link in ["identity_ca.cert.pem", "permissions_ca.cert.pem", "governance.p7s"] {
            assert!(dir.join(link).symlink_metadata().unwrap().file_type().is_symlink(), "{link}");
        }
        use std::os::unix::fs::PermissionsExt;
        assert_eq!(std::fs::metadata(dir.join("key.pem")).unwrap().permissions().mode() & 0o777, 0o600);
        assert!(matches!(Keystore::create(tmp.path(), 5), Err(SecurityError::KeystoreExists(_))));
        Keystore::open(keystore.root()).unwrap();
        // Remaking an enclave keeps its identity and re-signs its permissions.
        let cert = std::fs::read(dir.join("cert.pem")).unwrap();
        keystore.create_enclave(&allow_all("/wgail/trainer"), 5, &Validity::days_from_now(30)).unwrap();
        assert_eq!(std::fs::read(dir.join("cert.pem")).unwrap(), cert);
        check_enclave(&dir).unwrap();
    }

    #[test]
    fn bad_credentials_are_refused_by_name() {
        let tmp = tempfile::tempdir().unwrap();
        let (keystore, dir) = keystore_with(&tmp.path().join("a"), "/wgail/operator", &Validity::days_from_now(30));

        // A permissions file changed after signing.
        let signed = std::fs::read_to_string(dir.join("permissions.p7s")).unwrap();
        std::fs::write(dir.join("permissions.p7s"), signed.replace("rt/*", "rt/wgail/*")).unwrap();
        let err = check_enclave(&dir).unwrap_err().to_string();
        assert!(err.contains("permissions.p7s is not signed by the permissions CA"), "{err}");
        std::fs::write(dir.join("permissions.p7s"), signed).unwrap();
        check_enclave(&dir).unwrap();

        // A certificate from another CA.
        let (_, other) = keystore_with(&tmp.path().join("b"), "/wgail/operator", &Validity::days_from_now(30));
        for file in ["cert.pem", "key.pem"] {
            std::fs::copy(other.join(file), dir.join(file)).unwrap();
        }
        let err = check_enclave(&dir).unwrap_err().to_string();
        assert!(err.contains("cert.pem was not issued by the identity CA"), "{err}");

        // A missing file, and a key that is not the identity's.
        std::fs::remove_file(dir.join("cert.pem")).unwrap();
        let err = check_enclave(&dir).unwrap_err().to_string();
        assert!(err.ends_with("has no cert.pem (make it with `wgail security create-enclave`)"), "{err}");
        keystore.create_enclave(&allow_all("/wgail/operator"), 5, &Validity::days_from_now(30)).unwrap();
        check_enclave(&dir).unwrap();
        std::fs::copy(other.join("key.pem"), dir.join("key.pem")).unwrap();
        let err = check_enclave(&dir).unwrap_err().to_string();
        assert!(err.contains("key.pem: it is not the key of"), "{err}");
    }

    #[test]
    fn expiry_is_checked_for_the_identity_and_its_grant() {
        let tmp = tempfile::tempdir().unwrap();
        let now = keystore::unix_now();
        let expired = Validity { not_before: now - 10 * 86_400, not_after: now - 3_600 };
        let (_, dir) = keystore_with(tmp.path(), "/wgail/sim", &expired);
        let err = check_enclave(&dir).unwrap_err().to_string();
        assert!(err.contains("cert.pem expired on"), "{err}");
        // The grant lasts as long as the identity.
        let earlier = check_enclave_at(&dir, now - 7_200);
        assert!(earlier.is_ok(), "{earlier:?}");
        let err = check_enclave_at(&dir, now - 20 * 86_400).unwrap_err().to_string();
        assert!(err.contains("is not valid before"), "{err}");
    }

    #[test]
    fn enclave_names_are_ros_namespaces() {
        validate_enclave_name("/wgail/trainer").unwrap();
        for (bad, reason) in [
            ("wgail", "must start with '/'"),
            ("/", "below '/'"),
            ("/wgail/", "empty part"),
            ("/wgail/2nd", "starts with a digit"),
            ("/wgail/a-b", "only letters"),
        ] {
            let err = validate_enclave_name(bad).unwrap_err().to_string();
            assert!(err.contains(reason), "{bad}: {err}");
        }
    }

    #[test]
    fn a_governance_that_encrypts_payloads_alone_is_warned_about() {
        let tmp = tempfile::tempdir().unwrap();
        let (keystore, dir) = keystore_with(tmp.path(), "/wgail/echo", &Validity::days_from_now(1));
        let path = keystore.root().join("enclaves/governance.xml");
        let governance = std::fs::read_to_string(&path).unwrap();
        let stock = governance.replace("<data_protection_kind>NONE<", "<data_protection_kind>ENCRYPT<");
        std::fs::write(keystore.root().join("enclaves/governance.p7s"), keystore.sign_for_tests(stock.as_bytes()))
            .unwrap();
        let warnings = check_enclave(&dir).unwrap();
        assert_eq!(warnings.len(), 1);
        assert!(warnings[0].contains("governance.p7s: data_protection_kind ENCRYPT: RustDDS 0.15.1"), "{warnings:?}");
    }
}
