//! `wgail security`: SROS2 keystores without ROS installed, in the layout `ros2 security` makes.

use anyhow::Context;
use std::path::PathBuf;
use wgail_security::{Keystore, Policy, Validity};

#[derive(clap::Subcommand)]
pub enum Command {
    /// Make a keystore: one CA for identities and permissions, and the domain's signed governance.
    CreateKeystore {
        /// The keystore directory (ROS_SECURITY_KEYSTORE).
        dir: PathBuf,
        /// The DDS domain the governance covers; defaults to ROS_DOMAIN_ID, else 0.
        #[arg(long, value_name = "ID", env = "ROS_DOMAIN_ID", default_value_t = 0)]
        domain: u16,
    },
    /// Make an enclave: its identity and its signed permissions (all allowed without --policy).
    CreateEnclave {
        /// The keystore directory.
        dir: PathBuf,
        /// The enclave's name, e.g. /wgail/trainer.
        enclave: String,
        /// An SROS2 policy file with a profile for this enclave, e.g. configs/security/demo-policy.xml.
        #[arg(long, value_name = "FILE")]
        policy: Option<PathBuf>,
        /// The DDS domain the permissions cover; defaults to ROS_DOMAIN_ID, else 0.
        #[arg(long, value_name = "ID", env = "ROS_DOMAIN_ID", default_value_t = 0)]
        domain: u16,
        /// How many days a new identity certificate lasts.
        #[arg(long, value_name = "N", default_value_t = wgail_security::DEFAULT_VALID_DAYS)]
        days: u32,
    },
    /// Make every enclave of a policy file at once.
    CreateEnclaves {
        /// The keystore directory.
        dir: PathBuf,
        /// The SROS2 policy file, e.g. configs/security/demo-policy.xml.
        #[arg(long, value_name = "FILE")]
        policy: PathBuf,
        /// The DDS domain the permissions cover; defaults to ROS_DOMAIN_ID, else 0.
        #[arg(long, value_name = "ID", env = "ROS_DOMAIN_ID", default_value_t = 0)]
        domain: u16,
        /// How many days each new identity certificate lasts.
        #[arg(long, value_name = "N", default_value_t = wgail_security::DEFAULT_VALID_DAYS)]
        days: u32,
    },
    /// Check an enclave's credentials as a node does before it starts.
    Check {
        /// The keystore directory.
        dir: PathBuf,
        /// The enclave's name, e.g. /wgail/trainer.
        enclave: String,
    },
}

pub fn run(command: Command) -> anyhow::Result<()> {
    match command {
        Command::CreateKeystore { dir, domain } => {
            Keystore::create(&dir, domain)?;
            println!("keystore {} for domain {domain}", dir.display());
        }
        Command::CreateEnclave { dir, enclave, policy, domain, days } => {
            let keystore = Keystore::open(&dir)?;
            let enclave_policy = match policy {
                None => wgail_security::allow_all(&enclave),
                Some(file) => read_policy(&file)?
                    .enclave(&enclave)
                    .cloned()
                    .with_context(|| format!("policy {} has no <enclave path=\"{enclave}\">", file.display()))?,
            };
            let made = keystore.create_enclave(&enclave_policy, domain, &Validity::days_from_now(days))?;
            println!("enclave {enclave}: {}", made.display());
        }
        Command::CreateEnclaves { dir, policy, domain, days } => {
            let keystore = Keystore::open(&dir)?;
            for enclave in read_policy(&policy)?.enclaves {
                let made = keystore.create_enclave(&enclave, domain, &Validity::days_from_now(days))?;
                println!("enclave {}: {}", enclave.path, made.display());
            }
        }
        Command::Check { dir, enclave } => {
            let enclave_dir = Keystore::open(&dir)?.enclave_dir(&enclave)?;
            let warnings = wgail_security::check_enclave(&enclave_dir).with_context(|| format!("enclave {enclave}"))?;
            println!("enclave {enclave}: credentials valid");
            for warning in warnings {
                println!("warning: {warning}");
            }
        }
    }
    Ok(())
}

fn read_policy(file: &std::path::Path) -> anyhow::Result<Policy> {
    let text = std::fs::read_to_string(file).with_context(|| format!("read policy {}", file.display()))?;
    Policy::parse(&text).with_context(|| format!("policy {}", file.display()))
}
