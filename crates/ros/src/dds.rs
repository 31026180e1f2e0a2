//! Building the DDS participant: a stock ROS 2 node by default, loopback-only when asked.

use std::net::{IpAddr, Ipv4Addr};
use std::path::PathBuf;

use ros2_client::Context;
use rustdds::{DomainParticipantBuilder, DomainParticipantSecurityConfigFiles};

use crate::security::SecurityEnv;

/// Which network interfaces the participant uses for discovery and data.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Network {
    /// Every interface RustDDS finds usable, like a stock ROS 2 node.
    AllInterfaces,
    /// Only the interfaces with these addresses. `[127.0.0.1]` keeps all traffic on loopback.
    Only(Vec<IpAddr>),
}

/// How to join the ROS 2 graph: the domain, the network interfaces, and the SROS2 enclave to
/// authenticate with (`None`: unsecured).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DdsConfig {
    pub domain_id: u16,
    pub network: Network,
    pub enclave: Option<PathBuf>,
}

#[derive(Debug, thiserror::Error)]
pub enum DdsError {
    #[error("ROS_DOMAIN_ID='{0}' is not a domain id (an integer from 0 to 232)")]
    BadDomainId(String),
    #[error("--domain {0} is not a domain id (an integer from 0 to 232)")]
    BadDomainArg(u16),
    #[error("WGAIL_DDS_INTERFACES entry '{0}' is not an IP address")]
    BadInterface(String),
    #[error("bad ROS name '{name}': {reason}")]
    BadName { name: String, reason: String },
    #[error(
        "node {0}: its context already spins a node, which would take some of this node's match events; \
         give it a context of its own"
    )]
    SecondSpinner(String),
    #[error("ROS_SECURITY_STRATEGY='{0}' is neither Enforce nor Permissive")]
    BadStrategy(String),
    #[error("ROS_SECURITY_ENABLE=true, but ROS_SECURITY_KEYSTORE is not set")]
    NoKeystore,
    #[error(
        "ROS_SECURITY_ENABLE=true, but no enclave: pass --enclave /wgail/<node> (or set ROS_SECURITY_ENCLAVE_OVERRIDE)"
    )]
    NoEnclave,
    #[error("enclave {enclave} in keystore {}: {source}", keystore.display())]
    Credentials { keystore: PathBuf, enclave: String, source: Box<wgail_security::SecurityError> },
    #[error("enclave {}: {source}", dir.display())]
    EnclaveDir { dir: PathBuf, source: Box<wgail_security::SecurityError> },
    #[error("could not create the {what}: {source}")]
    Create { what: String, source: Box<dyn std::error::Error + Send + Sync> },
    #[error(
        "the DDS participant in domain {domain_id} has stopped: RustDDS ends its threads when the \
         process is stopped and continued (SIGSTOP or Ctrl-Z, then SIGCONT or fg); restart the node"
    )]
    ParticipantStopped { domain_id: u16 },
}

impl DdsError {
    pub(crate) fn create(what: String, source: impl std::error::Error + Send + Sync + 'static) -> Self {
        DdsError::Create { what, source: Box::new(source) }
    }
}

impl DdsConfig {
    /// The highest domain id ROS 2 allows on Linux with the default port mapping.
    pub const MAX_DOMAIN_ID: u16 = 232;

    /// Loopback only: nothing leaves this host. Used by every test and by the demo.
    pub fn loopback(domain_id: u16) -> Self {
        DdsConfig { domain_id, network: Network::Only(vec![IpAddr::V4(Ipv4Addr::LOCALHOST)]), enclave: None }
    }

    /// This configuration, authenticating with the enclave in `dir` (checked when the context is made).
    pub fn secured(self, dir: impl Into<PathBuf>) -> Self {
        DdsConfig { enclave: Some(dir.into()), ..self }
    }

    /// The configuration a stock ROS 2 node would take from its environment:
    /// - `ROS_DOMAIN_ID` (default 0);
    /// - `ROS_LOCALHOST_ONLY=1` or `ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`: loopback only;
    /// - `WGAIL_DDS_INTERFACES=10.0.0.5,192.168.1.7`: only those interfaces;
    /// - otherwise all interfaces;
    /// - `ROS_SECURITY_ENABLE=true`: SROS2, with the enclave `enclave` (see [`SecurityEnv`]).
    pub fn from_env(enclave: Option<&str>) -> Result<Self, DdsError> {
        Self::from_vars(|name| std::env::var(name).ok(), enclave)
    }

    /// [`DdsConfig::from_env`] over any variable lookup, so it can be tested without the process env.
    pub fn from_vars(var: impl Fn(&str) -> Option<String>, enclave: Option<&str>) -> Result<Self, DdsError> {
        let domain_id = match var("ROS_DOMAIN_ID").map(|v| v.trim().to_owned()).filter(|v| !v.is_empty()) {
            None => 0,
            Some(text) => {
                text.parse::<u16>().ok().filter(|id| *id <= Self::MAX_DOMAIN_ID).ok_or(DdsError::BadDomainId(text))?
            }
        };
        let localhost_only = var("ROS_LOCALHOST_ONLY").as_deref() == Some("1")
            || var("ROS_AUTOMATIC_DISCOVERY_RANGE").is_some_and(|v| v.eq_ignore_ascii_case("LOCALHOST"));
        let network = if localhost_only {
            Network::Only(vec![IpAddr::V4(Ipv4Addr::LOCALHOST)])
        } else if let Some(list) = var("WGAIL_DDS_INTERFACES").filter(|v| !v.trim().is_empty()) {
            let addrs = list
                .split(',')
                .map(|entry| {
                    entry.trim().parse::<IpAddr>().map_err(|_| DdsError::BadInterface(entry.trim().to_owned()))
                })
                .collect::<Result<Vec<_>, _>>()?;
            Network::Only(addrs)
        } else {
            Network::AllInterfaces
        };
        let enclave = match SecurityEnv::from_vars(&var)? {
            Some(security) => security.enclave_dir(enclave)?,
            None => None,
        };
        Ok(DdsConfig { domain_id, network, enclave })
    }

    /// Whether every interface used is a loopback address.
    pub fn is_loopback_only(&self) -> bool {
        matches!(&self.network, Network::Only(addrs) if !addrs.is_empty() && addrs.iter().all(IpAddr::is_loopback))
    }

    /// Builds the participant and the ros2-client context over it.
    pub fn context(&self) -> Result<Context, DdsError> {
        let mut builder = DomainParticipantBuilder::new(self.domain_id);
        if let Network::Only(addrs) = &self.network {
            builder = builder.with_only_networks(addrs.iter().copied());
        }
        if let Some(dir) = &self.enclave {
            // RustDDS checks no expiry and names no file in its errors: check first.
            let warnings = wgail_security::check_enclave(dir)
                .map_err(|source| DdsError::EnclaveDir { dir: dir.clone(), source: Box::new(source) })?;
            for warning in warnings {
                tracing::warn!("{warning}");
            }
            builder = builder
                .builtin_security(DomainParticipantSecurityConfigFiles::with_ros_default_names(dir, String::new()));
        }
        let participant = crate::watch::build_recorded(self.domain_id, || builder.build())
            .map_err(|e| DdsError::create(format!("DDS participant in domain {}", self.domain_id), e))?;
        Context::from_domain_participant(participant).map_err(|e| DdsError::create("ROS 2 context".to_owned(), e))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashMap;

    fn config(vars: &[(&str, &str)]) -> Result<DdsConfig, DdsError> {
        let vars: HashMap<String, String> = vars.iter().map(|(k, v)| (k.to_string(), v.to_string())).collect();
        DdsConfig::from_vars(|name| vars.get(name).cloned(), None)
    }

    #[test]
    fn defaults_behave_like_stock_ros2() {
        assert_eq!(config(&[]).unwrap(), DdsConfig { domain_id: 0, network: Network::AllInterfaces, enclave: None });
        assert!(!config(&[]).unwrap().is_loopback_only());
    }

    #[test]
    fn reads_domain_localhost_and_interfaces() {
        assert_eq!(config(&[("ROS_DOMAIN_ID", "42")]).unwrap().domain_id, 42);
        assert!(config(&[("ROS_LOCALHOST_ONLY", "1")]).unwrap().is_loopback_only());
        assert!(config(&[("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")]).unwrap().is_loopback_only());
        let chosen = config(&[("WGAIL_DDS_INTERFACES", "10.1.2.3, 127.0.0.1")]).unwrap();
        assert_eq!(chosen.network, Network::Only(vec!["10.1.2.3".parse().unwrap(), "127.0.0.1".parse().unwrap()]));
        assert!(!chosen.is_loopback_only());
        assert!(DdsConfig::loopback(7).is_loopback_only());
    }

    #[test]
    fn bad_values_are_named() {
        let err = config(&[("ROS_DOMAIN_ID", "300")]).unwrap_err();
        assert_eq!(err.to_string(), "ROS_DOMAIN_ID='300' is not a domain id (an integer from 0 to 232)");
        let err = config(&[("WGAIL_DDS_INTERFACES", "10.0.0.1,eth0")]).unwrap_err();
        assert_eq!(err.to_string(), "WGAIL_DDS_INTERFACES entry 'eth0' is not an IP address");
    }
}
