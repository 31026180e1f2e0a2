//! The DDS options every node takes on its command line.

use crate::dds::{DdsConfig, DdsError};

/// How a node joins the ROS 2 graph.
#[derive(Debug, Clone, clap::Args)]
pub struct DdsArgs {
    /// DDS domain (0-232); defaults to ROS_DOMAIN_ID, else 0.
    #[arg(long, value_name = "ID")]
    pub domain: Option<u16>,
    /// Keep all DDS traffic on 127.0.0.1 (as ROS_LOCALHOST_ONLY=1 does).
    #[arg(long)]
    pub loopback: bool,
    /// SROS2 enclave to authenticate as, e.g. /wgail/trainer; used when ROS_SECURITY_ENABLE=true
    /// (with ROS_SECURITY_KEYSTORE and ROS_SECURITY_STRATEGY).
    #[arg(long, value_name = "PATH")]
    pub enclave: Option<String>,
}

impl DdsArgs {
    /// `--domain DOMAIN --loopback`, unsecured unless the environment asks: what tests and benches run.
    pub fn loopback(domain: u16) -> Self {
        DdsArgs { domain: Some(domain), loopback: true, enclave: None }
    }

    /// The DDS configuration: the environment's (ROS_DOMAIN_ID, ROS_LOCALHOST_ONLY,
    /// WGAIL_DDS_INTERFACES, ROS_SECURITY_*), overridden by the flags.
    pub fn config(&self) -> Result<DdsConfig, DdsError> {
        let from_env = DdsConfig::from_env(self.enclave.as_deref())?;
        let domain_id = self.domain.unwrap_or(from_env.domain_id);
        if domain_id > DdsConfig::MAX_DOMAIN_ID {
            return Err(DdsError::BadDomainArg(domain_id));
        }
        let network = if self.loopback { DdsConfig::loopback(domain_id).network } else { from_env.network };
        Ok(DdsConfig { domain_id, network, enclave: from_env.enclave })
    }
}

/// A command-line duration in seconds: a finite number, at least 0 (`value_parser` of the nodes'
/// timeouts, which would otherwise panic on a negative one).
pub fn seconds(text: &str) -> Result<f64, String> {
    match text.trim().parse::<f64>() {
        Ok(value) if value.is_finite() && value >= 0.0 => Ok(value),
        _ => Err(format!("{text:?} is not a number of seconds (a finite number, 0 or more)")),
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn seconds_refuse_negative_and_non_finite_values() {
        assert_eq!(super::seconds("2.5"), Ok(2.5));
        assert_eq!(super::seconds("0"), Ok(0.0));
        for bad in ["-1", "nan", "inf", "soon", ""] {
            assert!(super::seconds(bad).unwrap_err().contains("not a number of seconds"), "{bad}");
        }
    }
}
