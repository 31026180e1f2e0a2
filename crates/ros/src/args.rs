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
}

impl DdsArgs {
    /// The DDS configuration: the environment's (ROS_DOMAIN_ID, ROS_LOCALHOST_ONLY,
    /// WGAIL_DDS_INTERFACES), overridden by the flags.
    pub fn config(&self) -> Result<DdsConfig, DdsError> {
        let from_env = DdsConfig::from_env()?;
        let domain_id = self.domain.unwrap_or(from_env.domain_id);
        if domain_id > DdsConfig::MAX_DOMAIN_ID {
            return Err(DdsError::BadDomainArg(domain_id));
        }
        Ok(if self.loopback { DdsConfig::loopback(domain_id) } else { DdsConfig { domain_id, ..from_env } })
    }
}
