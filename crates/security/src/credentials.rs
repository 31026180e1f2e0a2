//! Checking an enclave before RustDDS reads it. RustDDS 0.15.1 checks signatures and chains
//! with errors that name no file, and it does not check certificate expiry at all; these checks
//! refuse bad credentials at start, each with an error that names the file and what is wrong.

use crate::documents::grants;
use crate::keystore::{read, read_cert, unix_now, unix_of};
use crate::SecurityError;
use openssl::pkcs7::{Pkcs7, Pkcs7Flags};
use openssl::pkey::PKey;
use openssl::stack::Stack;
use openssl::x509::store::X509StoreBuilder;
use openssl::x509::{X509NameRef, X509};
use std::path::Path;

/// The files an enclave needs, by the names the ROS 2 layer uses (rmw_dds_common).
pub const ENCLAVE_FILES: [&str; 6] =
    ["identity_ca.cert.pem", "cert.pem", "key.pem", "permissions_ca.cert.pem", "governance.p7s", "permissions.p7s"];

/// Checks the enclave in `dir` now; see [`check_enclave_at`].
pub fn check_enclave(dir: &Path) -> Result<Vec<String>, SecurityError> {
    check_enclave_at(dir, unix_now())
}

/// Checks the enclave in `dir` at the Unix time `now`:
/// - every file of [`ENCLAVE_FILES`] is there;
/// - both certificates are valid at `now`, and the identity was issued by the identity CA;
/// - the key is unencrypted (RustDDS reads no other) and belongs to the identity;
/// - governance and permissions are signed by the permissions CA, untouched since;
/// - the permissions grant the identity's subject, valid at `now`.
///
/// Returns warnings about what will not work though the credentials are valid.
pub fn check_enclave_at(dir: &Path, now: i64) -> Result<Vec<String>, SecurityError> {
    if let Some(file) = ENCLAVE_FILES.iter().find(|f| !dir.join(f).is_file()) {
        return Err(SecurityError::MissingFile { enclave: dir.to_owned(), file });
    }
    let identity_ca_path = dir.join("identity_ca.cert.pem");
    let identity_ca = read_cert(&identity_ca_path)?;
    check_validity(&identity_ca, &identity_ca_path, now)?;
    let cert_path = dir.join("cert.pem");
    let cert = read_cert(&cert_path)?;
    check_validity(&cert, &cert_path, now)?;
    let ca_key = identity_ca.public_key().map_err(|e| SecurityError::crypto("read the identity CA's key", e))?;
    if !cert.verify(&ca_key).unwrap_or(false) {
        return Err(SecurityError::WrongIssuer { cert: cert_path, ca: identity_ca_path });
    }

    let key_path = dir.join("key.pem");
    let key_pem = read(&key_path)?;
    if String::from_utf8_lossy(&key_pem).contains("ENCRYPTED") {
        return Err(SecurityError::UnusableKey {
            path: key_path,
            reason: "it is encrypted, and RustDDS reads only unencrypted keys".to_owned(),
        });
    }
    let key = PKey::private_key_from_pem(&key_pem)
        .map_err(|e| SecurityError::UnusableKey { path: key_path.clone(), reason: e.to_string() })?;
    let cert_key = cert.public_key().map_err(|e| SecurityError::crypto("read the identity's key", e))?;
    if !key.public_eq(&cert_key) {
        return Err(SecurityError::UnusableKey {
            path: key_path,
            reason: format!("it is not the key of {}", cert_path.display()),
        });
    }

    let permissions_ca_path = dir.join("permissions_ca.cert.pem");
    let permissions_ca = read_cert(&permissions_ca_path)?;
    check_validity(&permissions_ca, &permissions_ca_path, now)?;
    let governance = verified_document(&dir.join("governance.p7s"), &permissions_ca, &permissions_ca_path)?;
    let permissions_path = dir.join("permissions.p7s");
    let permissions = verified_document(&permissions_path, &permissions_ca, &permissions_ca_path)?;
    check_grant(&permissions, &permissions_path, cert.subject_name(), now)?;
    Ok(governance_warnings(&governance, &dir.join("governance.p7s")))
}

/// What RustDDS 0.15.1 cannot do under a valid governance: decrypt service requests whose
/// payloads are encrypted on their own (BENCHMARKS.md, "Security").
fn governance_warnings(governance: &str, path: &Path) -> Vec<String> {
    let encrypts_payloads = roxmltree::Document::parse(governance).is_ok_and(|doc| {
        doc.descendants().any(|n| n.has_tag_name("data_protection_kind") && n.text().map(str::trim) == Some("ENCRYPT"))
    });
    if encrypts_payloads {
        vec![format!(
            "{}: data_protection_kind ENCRYPT: RustDDS 0.15.1 cannot decrypt service requests so protected, and \
             their calls go unanswered; use data_protection_kind NONE with metadata_protection_kind ENCRYPT, \
             which encrypts payloads too (as `wgail security create-keystore` writes it)",
            path.display()
        )]
    } else {
        Vec::new()
    }
}

fn check_validity(cert: &X509, path: &Path, now: i64) -> Result<(), SecurityError> {
    let (not_before, not_after) = (unix_of(cert.not_before())?, unix_of(cert.not_after())?);
    if now > not_after {
        return Err(SecurityError::Expired { file: path.to_owned(), not_after: cert.not_after().to_string() });
    }
    if now < not_before {
        return Err(SecurityError::NotYetValid { file: path.to_owned(), not_before: cert.not_before().to_string() });
    }
    Ok(())
}

/// The document inside an S/MIME file, if `ca` signed it and it was not changed since.
fn verified_document(path: &Path, ca: &X509, ca_path: &Path) -> Result<String, SecurityError> {
    let bad = |reason: String| SecurityError::BadSignature { file: path.to_owned(), ca: ca_path.to_owned(), reason };
    let (signature, content) = Pkcs7::from_smime(&read(path)?).map_err(|e| bad(format!("not S/MIME: {e}")))?;
    let content = content.ok_or_else(|| bad("the signed document is not in the file".to_owned()))?;
    // Only `ca` may be the signer (NOINTERN: certificates carried in the file do not count).
    let mut signers = Stack::new().map_err(|e| SecurityError::crypto("verify", e))?;
    signers.push(ca.clone()).map_err(|e| SecurityError::crypto("verify", e))?;
    let store = X509StoreBuilder::new().map_err(|e| SecurityError::crypto("verify", e))?.build();
    let mut document = Vec::new();
    let flags = Pkcs7Flags::TEXT | Pkcs7Flags::NOINTERN | Pkcs7Flags::NOVERIFY;
    signature.verify(&signers, &store, Some(&content), Some(&mut document), flags).map_err(|e| {
        bad(format!("its signature does not verify (changed since signing, or signed by another CA): {e}"))
    })?;
    String::from_utf8(document).map_err(|_| bad("the signed document is not UTF-8".to_owned()))
}

fn check_grant(permissions: &str, path: &Path, subject: &X509NameRef, now: i64) -> Result<(), SecurityError> {
    let subject_parts: Vec<(String, String)> = subject
        .entries()
        .map(|e| {
            let key = e.object().nid().short_name().unwrap_or_default().to_owned();
            (key, e.data().to_string().unwrap_or_default())
        })
        .collect();
    let subject_text = subject_parts.iter().map(|(k, v)| format!("{k}={v}")).collect::<Vec<_>>().join(",");
    let grants = grants(permissions).map_err(|reason| SecurityError::BadSignature {
        file: path.to_owned(),
        ca: path.to_owned(),
        reason: format!("the signed permissions are unreadable: {reason}"),
    })?;
    let no_grant =
        |why: String| SecurityError::NoGrant { permissions: path.to_owned(), subject: subject_text.clone(), why };
    let grant = grants.iter().find(|(name, _)| same_name(name, &subject_parts)).ok_or_else(|| {
        no_grant(format!(
            "its grants are for {}",
            grants.iter().map(|(n, _)| n.as_str()).collect::<Vec<_>>().join("; ")
        ))
    })?;
    let (from, until) = (parse_date_time(&grant.1.not_before), parse_date_time(&grant.1.not_after));
    match (from, until) {
        (Some(from), Some(until)) if from <= now && now <= until => Ok(()),
        (Some(_), Some(_)) => {
            Err(no_grant(format!("its grant is valid from {} to {} only", grant.1.not_before, grant.1.not_after)))
        }
        _ => Err(no_grant(format!(
            "its grant's validity '{}'..'{}' is unreadable",
            grant.1.not_before, grant.1.not_after
        ))),
    }
}

/// Whether a grant's `subject_name` (`CN=/wgail/trainer, O=lab`) names the same attributes.
fn same_name(grant: &str, subject: &[(String, String)]) -> bool {
    let mut parts: Vec<(String, String)> = grant
        .split(',')
        .filter_map(|part| part.split_once('='))
        .map(|(k, v)| (k.trim().to_owned(), v.trim().to_owned()))
        .collect();
    let mut subject = subject.to_vec();
    parts.sort();
    subject.sort();
    parts == subject
}

/// An XML Schema dateTime in Unix seconds; one without a zone is UTC, as RustDDS reads it.
fn parse_date_time(text: &str) -> Option<i64> {
    chrono::DateTime::parse_from_rfc3339(text).map(|t| t.timestamp()).ok().or_else(|| {
        chrono::NaiveDateTime::parse_from_str(text, "%Y-%m-%dT%H:%M:%S").ok().map(|t| t.and_utc().timestamp())
    })
}
