//! Making an SROS2 keystore: the layout `ros2 security create_keystore` and `create_enclave`
//! write, so a keystore from either tool works with both.
//!
//! ```text
//! KEYSTORE/public/{ca,identity_ca,permissions_ca}.cert.pem   (the last two link to ca.cert.pem)
//! KEYSTORE/private/{ca,identity_ca,permissions_ca}.key.pem
//! KEYSTORE/enclaves/governance.{xml,p7s}
//! KEYSTORE/enclaves/<enclave path>/{cert,key}.pem, permissions.{xml,p7s}, links to the CA certs and governance
//! ```

use crate::documents::{governance_xml, permissions_xml, GrantValidity};
use crate::policy::EnclavePolicy;
use crate::SecurityError;
use openssl::asn1::Asn1Time;
use openssl::bn::{BigNum, MsbOption};
use openssl::ec::{EcGroup, EcKey};
use openssl::hash::MessageDigest;
use openssl::nid::Nid;
use openssl::pkcs7::{Pkcs7, Pkcs7Flags};
use openssl::pkey::{PKey, Private};
use openssl::stack::Stack;
use openssl::x509::extension::BasicConstraints;
use openssl::x509::{X509NameBuilder, X509};
use std::path::{Path, PathBuf};

/// The common name of the CA, as SROS2 names its own.
const CA_COMMON_NAME: &str = "sros2CA";
/// How long SROS2's certificates last: ten years.
pub const DEFAULT_VALID_DAYS: u32 = 3650;

/// When a certificate and its grant are valid, in Unix seconds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Validity {
    pub not_before: i64,
    pub not_after: i64,
}

impl Validity {
    /// From a day ago (clocks differ between hosts) to `days` from now.
    pub fn days_from_now(days: u32) -> Validity {
        let now = unix_now();
        Validity { not_before: now - 86_400, not_after: now + i64::from(days) * 86_400 }
    }

    fn grant(&self) -> GrantValidity {
        GrantValidity { not_before: xsd_date_time(self.not_before), not_after: xsd_date_time(self.not_after) }
    }
}

pub(crate) fn unix_now() -> i64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_secs() as i64)
}

fn xsd_date_time(unix: i64) -> String {
    chrono::DateTime::from_timestamp(unix, 0).map_or_else(String::new, |t| t.format("%Y-%m-%dT%H:%M:%S").to_string())
}

/// A keystore on disk.
#[derive(Debug, Clone)]
pub struct Keystore {
    root: PathBuf,
}

impl Keystore {
    /// Makes a new keystore: one CA for identities and permissions (as SROS2 makes it), and the
    /// governance for `domain_id`, signed. Refuses a directory that already holds a keystore.
    pub fn create(root: &Path, domain_id: u16) -> Result<Keystore, SecurityError> {
        let keystore = Keystore { root: root.to_owned() };
        if keystore.missing_file().is_none() {
            return Err(SecurityError::KeystoreExists(root.to_owned()));
        }
        for dir in ["public", "private", "enclaves"] {
            create_dir(&root.join(dir))?;
        }
        let (ca_cert, ca_key) = issue(CA_COMMON_NAME, None, &Validity::days_from_now(DEFAULT_VALID_DAYS))?;
        write(&root.join("public/ca.cert.pem"), &pem(ca_cert.to_pem(), "CA certificate")?)?;
        write_private(&root.join("private/ca.key.pem"), &pem(ca_key.private_key_to_pem_pkcs8(), "CA key")?)?;
        for role in ["identity_ca", "permissions_ca"] {
            symlink("ca.cert.pem", &root.join(format!("public/{role}.cert.pem")))?;
            symlink("ca.key.pem", &root.join(format!("private/{role}.key.pem")))?;
        }
        let governance = governance_xml(domain_id);
        write(&root.join("enclaves/governance.xml"), governance.as_bytes())?;
        let signed = keystore.sign(governance.as_bytes())?;
        write(&root.join("enclaves/governance.p7s"), &signed)?;
        Ok(keystore)
    }

    /// Opens an existing keystore, naming the first file it lacks.
    pub fn open(root: &Path) -> Result<Keystore, SecurityError> {
        let keystore = Keystore { root: root.to_owned() };
        match keystore.missing_file() {
            None => Ok(keystore),
            Some(missing) => Err(SecurityError::NotAKeystore { path: root.to_owned(), missing }),
        }
    }

    pub fn root(&self) -> &Path {
        &self.root
    }

    fn missing_file(&self) -> Option<PathBuf> {
        [
            "public/identity_ca.cert.pem",
            "public/permissions_ca.cert.pem",
            "private/identity_ca.key.pem",
            "private/permissions_ca.key.pem",
            "enclaves/governance.p7s",
        ]
        .iter()
        .map(|f| self.root.join(f))
        .find(|p| !p.is_file())
    }

    /// Where an enclave's files live; see [`enclave_dir`].
    pub fn enclave_dir(&self, enclave: &str) -> Result<PathBuf, SecurityError> {
        enclave_dir(&self.root, enclave)
    }

    /// Makes (or remakes) an enclave: its identity, issued by the identity CA, unless it has one,
    /// and its permissions from `policy`, signed by the permissions CA. Returns its directory.
    pub fn create_enclave(
        &self,
        policy: &EnclavePolicy,
        domain_id: u16,
        validity: &Validity,
    ) -> Result<PathBuf, SecurityError> {
        let dir = self.enclave_dir(&policy.path)?;
        create_dir(&dir)?;
        let depth = policy.path.trim_start_matches('/').split('/').count();
        let up = "../".repeat(depth);
        symlink(&format!("{up}../public/identity_ca.cert.pem"), &dir.join("identity_ca.cert.pem"))?;
        symlink(&format!("{up}../public/permissions_ca.cert.pem"), &dir.join("permissions_ca.cert.pem"))?;
        symlink(&format!("{up}governance.p7s"), &dir.join("governance.p7s"))?;

        let (cert_path, key_path) = (dir.join("cert.pem"), dir.join("key.pem"));
        let cert = if cert_path.is_file() && key_path.is_file() {
            read_cert(&cert_path)?
        } else {
            let ca = (read_cert(&self.root.join("public/identity_ca.cert.pem"))?, self.key("identity_ca")?);
            let (cert, key) = issue(&policy.path, Some((&ca.0, &ca.1)), validity)?;
            write_private(&key_path, &pem(key.private_key_to_pem_pkcs8(), "enclave key")?)?;
            write(&cert_path, &pem(cert.to_pem(), "enclave certificate")?)?;
            cert
        };
        // The grant lasts as long as the identity, as SROS2 writes it.
        let lasts = Validity { not_before: unix_of(cert.not_before())?, not_after: unix_of(cert.not_after())? };
        let permissions = permissions_xml(policy, domain_id, &lasts.grant());
        write(&dir.join("permissions.xml"), permissions.as_bytes())?;
        write(&dir.join("permissions.p7s"), &self.sign(permissions.as_bytes())?)?;
        Ok(dir)
    }

    fn key(&self, role: &str) -> Result<PKey<Private>, SecurityError> {
        let path = self.root.join(format!("private/{role}.key.pem"));
        let bytes = read(&path)?;
        PKey::private_key_from_pem(&bytes).map_err(|e| SecurityError::crypto(format!("read {}", path.display()), e))
    }

    #[cfg(test)]
    pub(crate) fn sign_for_tests(&self, document: &[u8]) -> Vec<u8> {
        self.sign(document).unwrap()
    }

    /// S/MIME, detached and as text, signed by the permissions CA: what DDS Security reads.
    fn sign(&self, document: &[u8]) -> Result<Vec<u8>, SecurityError> {
        let cert = read_cert(&self.root.join("public/permissions_ca.cert.pem"))?;
        let key = self.key("permissions_ca")?;
        let flags = Pkcs7Flags::DETACHED | Pkcs7Flags::TEXT;
        let no_extra_certs = Stack::new().map_err(|e| SecurityError::crypto("sign", e))?;
        let signed = Pkcs7::sign(&cert, &key, &no_extra_certs, document, flags)
            .and_then(|p7| p7.to_smime(document, flags))
            .map_err(|e| SecurityError::crypto("sign a document", e))?;
        Ok(signed)
    }
}

/// Where an enclave's files live in the keystore at `root` (`enclaves/<path>`), for a valid
/// enclave name. A node needs only this part of a keystore, not its CA keys.
pub fn enclave_dir(root: &Path, enclave: &str) -> Result<PathBuf, SecurityError> {
    validate_enclave_name(enclave)?;
    Ok(root.join("enclaves").join(enclave.trim_start_matches('/')))
}

/// An enclave name is a ROS namespace below the root: `/wgail/trainer`.
pub fn validate_enclave_name(name: &str) -> Result<(), SecurityError> {
    let bad = |reason: &str| Err(SecurityError::BadEnclaveName { name: name.to_owned(), reason: reason.to_owned() });
    let Some(rest) = name.strip_prefix('/') else { return bad("it must start with '/'") };
    if rest.is_empty() {
        return bad("give the enclave a name below '/', such as /wgail/trainer");
    }
    for token in rest.split('/') {
        if token.is_empty() {
            return bad("it has an empty part ('//' or a trailing '/')");
        }
        if token.starts_with(|c: char| c.is_ascii_digit()) {
            return bad("a part starts with a digit");
        }
        if !token.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
            return bad("only letters, digits and '_' may be between the '/'");
        }
    }
    Ok(())
}

/// A fresh P-256 key (DDS Security 9.3.1) and its certificate, self-signed or issued by `ca`.
pub(crate) fn issue(
    common_name: &str,
    ca: Option<(&X509, &PKey<Private>)>,
    validity: &Validity,
) -> Result<(X509, PKey<Private>), SecurityError> {
    let build = || -> Result<(X509, PKey<Private>), openssl::error::ErrorStack> {
        let group = EcGroup::from_curve_name(Nid::X9_62_PRIME256V1)?;
        let key = PKey::from_ec_key(EcKey::generate(&group)?)?;
        let mut name = X509NameBuilder::new()?;
        name.append_entry_by_nid(Nid::COMMONNAME, common_name)?;
        let name = name.build();
        let mut serial = BigNum::new()?;
        serial.rand(159, MsbOption::MAYBE_ZERO, false)?;
        let mut cert = X509::builder()?;
        cert.set_version(2)?;
        let serial = serial.to_asn1_integer()?;
        cert.set_serial_number(&serial)?;
        cert.set_subject_name(&name)?;
        cert.set_issuer_name(ca.map_or(name.as_ref(), |(c, _)| c.subject_name()))?;
        let (not_before, not_after) =
            (Asn1Time::from_unix(validity.not_before)?, Asn1Time::from_unix(validity.not_after)?);
        cert.set_not_before(&not_before)?;
        cert.set_not_after(&not_after)?;
        cert.set_pubkey(&key)?;
        let constraints = match ca {
            None => BasicConstraints::new().critical().ca().pathlen(1).build()?,
            Some(_) => BasicConstraints::new().build()?,
        };
        cert.append_extension(constraints)?;
        cert.sign(ca.map_or(&key, |(_, k)| k), MessageDigest::sha256())?;
        Ok((cert.build(), key))
    };
    build().map_err(|e| SecurityError::crypto(format!("issue the certificate of {common_name}"), e))
}

pub(crate) fn unix_of(time: &openssl::asn1::Asn1TimeRef) -> Result<i64, SecurityError> {
    let epoch = Asn1Time::from_unix(0).map_err(|e| SecurityError::crypto("read a time", e))?;
    let diff = epoch.diff(time).map_err(|e| SecurityError::crypto("read a time", e))?;
    Ok(i64::from(diff.days) * 86_400 + i64::from(diff.secs))
}

pub(crate) fn read(path: &Path) -> Result<Vec<u8>, SecurityError> {
    std::fs::read(path).map_err(|source| SecurityError::Io { path: path.to_owned(), source })
}

pub(crate) fn read_cert(path: &Path) -> Result<X509, SecurityError> {
    X509::from_pem(&read(path)?)
        .map_err(|e| SecurityError::crypto(format!("read the certificate {}", path.display()), e))
}

fn pem(result: Result<Vec<u8>, openssl::error::ErrorStack>, what: &str) -> Result<Vec<u8>, SecurityError> {
    result.map_err(|e| SecurityError::crypto(format!("write the {what}"), e))
}

fn create_dir(path: &Path) -> Result<(), SecurityError> {
    std::fs::create_dir_all(path).map_err(|source| SecurityError::Io { path: path.to_owned(), source })
}

fn write(path: &Path, bytes: &[u8]) -> Result<(), SecurityError> {
    std::fs::write(path, bytes).map_err(|source| SecurityError::Io { path: path.to_owned(), source })
}

/// A private key, readable by its owner only.
fn write_private(path: &Path, bytes: &[u8]) -> Result<(), SecurityError> {
    use std::io::Write;
    use std::os::unix::fs::OpenOptionsExt;
    std::fs::OpenOptions::new()
        .write(true)
        .create(true)
        .truncate(true)
        .mode(0o600)
        .open(path)
        .and_then(|mut f| f.write_all(bytes))
        .map_err(|source| SecurityError::Io { path: path.to_owned(), source })
}

/// A relative link, replaced if it exists, as SROS2 links the CA files into each enclave.
fn symlink(target: &str, link: &Path) -> Result<(), SecurityError> {
    if link.symlink_metadata().is_ok() {
        std::fs::remove_file(link).map_err(|source| SecurityError::Io { path: link.to_owned(), source })?;
    }
    std::os::unix::fs::symlink(target, link).map_err(|source| SecurityError::Io { path: link.to_owned(), source })
}
