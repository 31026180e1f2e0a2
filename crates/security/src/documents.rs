//! The two DDS Security documents of a keystore, written as SROS2 writes them: the domain's
//! governance (everything authenticated, discovery and data encrypted, messages signed) and an
//! enclave's permissions from its policy.

use crate::policy::{DdsTopics, EnclavePolicy, Qualifier};
use std::fmt::Write;

const GOVERNANCE_SCHEMA: &str = "http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_governance.xsd";
const PERMISSIONS_SCHEMA: &str = "http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_permissions.xsd";

/// The topic ROS 2 middlewares publish their node graph on; SROS2 grants it to every enclave.
pub const ROS_DISCOVERY_TOPIC: &str = "ros_discovery_info";

/// SROS2's default governance for one domain (no unauthenticated participants, access control on
/// every topic, discovery and liveliness encrypted, RTPS messages signed), except that payloads are
/// encrypted with their whole submessage (`metadata_protection_kind`) rather than on their own
/// (`data_protection_kind`): RustDDS 0.15.1 fails to decrypt service requests protected the
/// second way (BENCHMARKS.md, "Security"), and the first hides the payload just as well.
pub fn governance_xml(domain_id: u16) -> String {
    format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="{GOVERNANCE_SCHEMA}">
  <domain_access_rules>
    <domain_rule>
      <domains>
        <id>{domain_id}</id>
      </domains>
      <allow_unauthenticated_participants>false</allow_unauthenticated_participants>
      <enable_join_access_control>true</enable_join_access_control>
      <discovery_protection_kind>ENCRYPT</discovery_protection_kind>
      <liveliness_protection_kind>ENCRYPT</liveliness_protection_kind>
      <rtps_protection_kind>SIGN</rtps_protection_kind>
      <topic_access_rules>
        <topic_rule>
          <topic_expression>*</topic_expression>
          <enable_discovery_protection>true</enable_discovery_protection>
          <enable_liveliness_protection>true</enable_liveliness_protection>
          <enable_read_access_control>true</enable_read_access_control>
          <enable_write_access_control>true</enable_write_access_control>
          <metadata_protection_kind>ENCRYPT</metadata_protection_kind>
          <data_protection_kind>NONE</data_protection_kind>
        </topic_rule>
      </topic_access_rules>
    </domain_rule>
  </domain_access_rules>
</dds>
"#
    )
}

/// The validity of a grant, as XML Schema dateTimes in UTC (`2026-12-21T17:00:00`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct GrantValidity {
    pub not_before: String,
    pub not_after: String,
}

/// The permissions document of one enclave: one grant for the subject `CN=<enclave path>`, its
/// denials first, then its allowances and [`ROS_DISCOVERY_TOPIC`], and DENY for everything else.
pub fn permissions_xml(enclave: &EnclavePolicy, domain_id: u16, validity: &GrantValidity) -> String {
    let mut grant = String::new();
    let denied = enclave.dds_topics(Qualifier::Deny);
    if !denied.is_empty() {
        write_rule(&mut grant, "deny_rule", domain_id, &denied);
    }
    let allowed = enclave.dds_topics(Qualifier::Allow);
    if !allowed.is_empty() {
        write_rule(&mut grant, "allow_rule", domain_id, &allowed);
    }
    let discovery = DdsTopics {
        publish: [ROS_DISCOVERY_TOPIC.to_owned()].into(),
        subscribe: [ROS_DISCOVERY_TOPIC.to_owned()].into(),
    };
    write_rule(&mut grant, "allow_rule", domain_id, &discovery);
    let path = escape(&enclave.path);
    format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="{PERMISSIONS_SCHEMA}">
  <permissions>
    <grant name="{path}">
      <subject_name>CN={path}</subject_name>
      <validity>
        <not_before>{}</not_before>
        <not_after>{}</not_after>
      </validity>
{grant}      <default>DENY</default>
    </grant>
  </permissions>
</dds>
"#,
        validity.not_before, validity.not_after
    )
}

fn write_rule(out: &mut String, tag: &str, domain_id: u16, topics: &DdsTopics) {
    let _ = writeln!(out, "      <{tag}>\n        <domains>\n          <id>{domain_id}</id>\n        </domains>");
    for (direction, names) in [("publish", &topics.publish), ("subscribe", &topics.subscribe)] {
        if names.is_empty() {
            continue;
        }
        let _ = writeln!(out, "        <{direction}>\n          <topics>");
        for name in names {
            let _ = writeln!(out, "            <topic>{}</topic>", escape(name));
        }
        let _ = writeln!(out, "          </topics>\n        </{direction}>");
    }
    let _ = writeln!(out, "      </{tag}>");
}

fn escape(text: &str) -> String {
    text.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

/// The subject and validity of each grant in a permissions document.
pub fn grants(permissions: &str) -> Result<Vec<(String, GrantValidity)>, String> {
    let doc = roxmltree::Document::parse(permissions).map_err(|e| format!("not XML: {e}"))?;
    let text = |node: roxmltree::Node, tag: &str| {
        node.descendants()
            .find(|n| n.has_tag_name(tag))
            .and_then(|n| n.text())
            .map(|t| t.trim().to_owned())
            .ok_or_else(|| format!("a <grant> has no <{tag}>"))
    };
    doc.descendants()
        .filter(|n| n.has_tag_name("grant"))
        .map(|grant| {
            Ok((
                text(grant, "subject_name")?,
                GrantValidity { not_before: text(grant, "not_before")?, not_after: text(grant, "not_after")? },
            ))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::policy::Policy;

    #[test]
    fn permissions_list_the_mapped_topics_under_one_grant() {
        let policy = Policy::parse(
            r#"<policy version="0.2.0"><enclaves><enclave path="/wgail/operator"><profiles>
               <profile ns="/" node="operator">
                 <topics publish="ALLOW"><topic>sim0/command</topic></topics>
                 <topics publish="DENY"><topic>/wgail/demo_weights</topic></topics>
               </profile></profiles></enclave></enclaves></policy>"#,
        )
        .unwrap();
        let validity =
            GrantValidity { not_before: "2026-12-20T00:00:00".into(), not_after: "2036-12-20T00:00:00".into() };
        let xml = permissions_xml(policy.enclave("/wgail/operator").unwrap(), 7, &validity);
        let doc = roxmltree::Document::parse(&xml).unwrap();
        let rules: Vec<&str> = doc
            .descendants()
            .filter(|n| n.has_tag_name("allow_rule") || n.has_tag_name("deny_rule"))
            .map(|n| n.tag_name().name())
            .collect();
        assert_eq!(rules, ["deny_rule", "allow_rule", "allow_rule"]);
        let topics: Vec<&str> =
            doc.descendants().filter(|n| n.has_tag_name("topic")).filter_map(|n| n.text()).collect();
        assert_eq!(topics, ["rt/wgail/demo_weights", "rt/sim0/command", ROS_DISCOVERY_TOPIC, ROS_DISCOVERY_TOPIC]);
        assert!(doc.descendants().filter(|n| n.has_tag_name("id")).all(|n| n.text() == Some("7")));
        assert_eq!(grants(&xml).unwrap(), [("CN=/wgail/operator".to_owned(), validity)]);
        assert!(governance_xml(7).contains("<id>7</id>"));
    }
}
