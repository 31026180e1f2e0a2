//! SROS2 access-control policies (`<policy version="0.2.0">`, the format `ros2 security
//! create_permission` reads) and the DDS topic names each rule grants, mapped as SROS2 maps them.

use std::collections::BTreeSet;

/// A parsed policy: what each enclave may publish, subscribe, call and serve.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Policy {
    pub enclaves: Vec<EnclavePolicy>,
}

/// One `<enclave path="...">` and its profiles.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct EnclavePolicy {
    pub path: String,
    pub profiles: Vec<Profile>,
}

/// One `<profile ns="..." node="...">`: relative names in its rules resolve against these.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Profile {
    pub namespace: String,
    pub node: String,
    pub rules: Vec<Rule>,
}

/// One `<topics>`, `<services>` or `<actions>` element: the names and the accesses granted or denied.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Rule {
    pub kind: Kind,
    pub accesses: Vec<(Access, Qualifier)>,
    pub names: Vec<String>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    Topics,
    Services,
    Actions,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Access {
    Publish,
    Subscribe,
    Request,
    Reply,
    Call,
    Execute,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Qualifier {
    Allow,
    Deny,
}

#[derive(Debug, thiserror::Error)]
#[error("policy: {0}")]
pub struct PolicyError(pub String);

/// The DDS topics one qualifier (allow or deny) covers, sorted and without repeats.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct DdsTopics {
    pub publish: BTreeSet<String>,
    pub subscribe: BTreeSet<String>,
}

impl DdsTopics {
    pub fn is_empty(&self) -> bool {
        self.publish.is_empty() && self.subscribe.is_empty()
    }
}

/// The policy SROS2's `create_enclave` gives an enclave without one: everything allowed.
pub fn allow_all(enclave: &str) -> EnclavePolicy {
    let everything = |kind, accesses: &[Access]| Rule {
        kind,
        accesses: accesses.iter().map(|a| (*a, Qualifier::Allow)).collect(),
        names: vec!["/*".to_owned()],
    };
    EnclavePolicy {
        path: enclave.to_owned(),
        profiles: vec![Profile {
            namespace: "/".to_owned(),
            node: "default".to_owned(),
            rules: vec![
                everything(Kind::Topics, &[Access::Publish, Access::Subscribe]),
                everything(Kind::Services, &[Access::Reply, Access::Request]),
                everything(Kind::Actions, &[Access::Call, Access::Execute]),
            ],
        }],
    }
}

impl Policy {
    pub fn parse(text: &str) -> Result<Policy, PolicyError> {
        let doc = roxmltree::Document::parse(text).map_err(|e| PolicyError(format!("not XML: {e}")))?;
        let root = doc.root_element();
        if root.tag_name().name() != "policy" {
            return Err(PolicyError(format!("the root element is <{}>, not <policy>", root.tag_name().name())));
        }
        match root.attribute("version") {
            Some("0.2.0") => {}
            other => return Err(PolicyError(format!("version {other:?} is not supported (only \"0.2.0\")"))),
        }
        let mut enclaves = Vec::new();
        for list in elements(root) {
            expect_tag(list, "enclaves", "<policy>")?;
            for enclave in elements(list) {
                expect_tag(enclave, "enclave", "<enclaves>")?;
                enclaves.push(parse_enclave(enclave)?);
            }
        }
        Ok(Policy { enclaves })
    }

    pub fn enclave(&self, path: &str) -> Option<&EnclavePolicy> {
        self.enclaves.iter().find(|e| e.path == path)
    }
}

impl EnclavePolicy {
    /// The DDS topics the enclave's rules allow, and those they deny, as SROS2's `permissions.xsl`
    /// maps them: topics as `rt/...`, services as `rq/...Request` and `rr/...Reply`, actions as
    /// their three services and two topics under `/_action/`.
    pub fn dds_topics(&self, qualifier: Qualifier) -> DdsTopics {
        let mut out = DdsTopics::default();
        for profile in &self.profiles {
            for rule in &profile.rules {
                for (access, _) in rule.accesses.iter().filter(|(_, q)| *q == qualifier) {
                    for name in &rule.names {
                        let fqn = fully_qualified(name, &profile.namespace, &profile.node);
                        add_access(&mut out, *access, &fqn);
                    }
                }
            }
        }
        out
    }
}

fn add_access(out: &mut DdsTopics, access: Access, fqn: &str) {
    const ACTION_SERVICES: [&str; 3] = ["cancel_goal", "get_result", "send_goal"];
    const ACTION_TOPICS: [&str; 2] = ["feedback", "status"];
    let requests = || ACTION_SERVICES.iter().map(move |s| format!("rq{fqn}/_action/{s}Request"));
    let replies = || ACTION_SERVICES.iter().map(move |s| format!("rr{fqn}/_action/{s}Reply"));
    let topics = || ACTION_TOPICS.iter().map(move |t| format!("rt{fqn}/_action/{t}"));
    match access {
        Access::Publish => _ = out.publish.insert(format!("rt{fqn}")),
        Access::Subscribe => _ = out.subscribe.insert(format!("rt{fqn}")),
        Access::Request => {
            out.publish.insert(format!("rq{fqn}Request"));
            out.subscribe.insert(format!("rr{fqn}Reply"));
        }
        Access::Reply => {
            out.publish.insert(format!("rr{fqn}Reply"));
            out.subscribe.insert(format!("rq{fqn}Request"));
        }
        Access::Call => {
            out.publish.extend(requests());
            out.subscribe.extend(replies().chain(topics()));
        }
        Access::Execute => {
            out.publish.extend(replies().chain(topics()));
            out.subscribe.extend(requests());
        }
    }
}

/// A policy name made absolute: `/x` stays, `~x` is under the node, `x` under the namespace.
pub fn fully_qualified(name: &str, namespace: &str, node: &str) -> String {
    let ns = if namespace.ends_with('/') { namespace.to_owned() } else { format!("{namespace}/") };
    if name.starts_with('/') {
        name.to_owned()
    } else if let Some(private) = name.strip_prefix('~') {
        format!("{ns}{node}{private}")
    } else {
        format!("{ns}{name}")
    }
}

fn elements<'a, 'i>(node: roxmltree::Node<'a, 'i>) -> impl Iterator<Item = roxmltree::Node<'a, 'i>> {
    node.children().filter(|n| n.is_element())
}

fn expect_tag(node: roxmltree::Node, tag: &str, parent: &str) -> Result<(), PolicyError> {
    if node.tag_name().namespace() == Some("http://www.w3.org/2001/XInclude") {
        return Err(PolicyError(format!(
            "<xi:include> (line {}) is not supported: put the included profile in the file",
            line_of(node)
        )));
    }
    if node.tag_name().name() == tag {
        Ok(())
    } else {
        Err(PolicyError(format!(
            "<{}> (line {}) in {parent}, where only <{tag}> may be",
            node.tag_name().name(),
            line_of(node)
        )))
    }
}

fn line_of(node: roxmltree::Node) -> u32 {
    node.document().text_pos_at(node.range().start).row
}

fn required<'a>(node: roxmltree::Node<'a, '_>, attribute: &str) -> Result<&'a str, PolicyError> {
    node.attribute(attribute).ok_or_else(|| {
        PolicyError(format!("<{}> (line {}) has no {attribute}=\"...\"", node.tag_name().name(), line_of(node)))
    })
}

fn parse_enclave(enclave: roxmltree::Node) -> Result<EnclavePolicy, PolicyError> {
    let path = required(enclave, "path")?.to_owned();
    let mut profiles = Vec::new();
    for list in elements(enclave) {
        expect_tag(list, "profiles", "<enclave>")?;
        for profile in elements(list) {
            expect_tag(profile, "profile", "<profiles>")?;
            let mut rules = Vec::new();
            for rule in elements(profile) {
                rules.push(parse_rule(rule)?);
            }
            profiles.push(Profile {
                namespace: required(profile, "ns")?.to_owned(),
                node: required(profile, "node")?.to_owned(),
                rules,
            });
        }
    }
    Ok(EnclavePolicy { path, profiles })
}

fn parse_rule(rule: roxmltree::Node) -> Result<Rule, PolicyError> {
    let tag = rule.tag_name().name();
    let (kind, item, allowed): (Kind, &str, &[(&str, Access)]) = match tag {
        "topics" => (Kind::Topics, "topic", &[("publish", Access::Publish), ("subscribe", Access::Subscribe)]),
        "services" => (Kind::Services, "service", &[("request", Access::Request), ("reply", Access::Reply)]),
        "actions" => (Kind::Actions, "action", &[("call", Access::Call), ("execute", Access::Execute)]),
        _ => {
            expect_tag(rule, "topics", "<profile>")?;
            unreachable!("expect_tag refuses every other tag")
        }
    };
    let mut accesses = Vec::new();
    for attribute in rule.attributes() {
        let access = allowed.iter().find(|(name, _)| *name == attribute.name()).map(|(_, a)| *a).ok_or_else(|| {
            let names: Vec<&str> = allowed.iter().map(|(n, _)| *n).collect();
            PolicyError(format!(
                "<{tag}> (line {}) has {}=, but takes only {}",
                line_of(rule),
                attribute.name(),
                names.join(" and ")
            ))
        })?;
        let qualifier = match attribute.value() {
            "ALLOW" => Qualifier::Allow,
            "DENY" => Qualifier::Deny,
            other => {
                return Err(PolicyError(format!(
                    "<{tag} {}=\"{other}\"> (line {}): the value must be ALLOW or DENY",
                    attribute.name(),
                    line_of(rule)
                )))
            }
        };
        accesses.push((access, qualifier));
    }
    let mut names = Vec::new();
    for child in elements(rule) {
        expect_tag(child, item, &format!("<{tag}>"))?;
        let name = child.text().map(str::trim).unwrap_or_default();
        if name.is_empty() {
            return Err(PolicyError(format!("<{item}> (line {}) is empty", line_of(child))));
        }
        names.push(name.to_owned());
    }
    Ok(Rule { kind, accesses, names })
}

#[cfg(test)]
mod tests {
    use super::*;

    const POLICY: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<policy version="0.2.0">
  <enclaves>
    <enclave path="/wgail/trainer">
      <profiles>
        <profile ns="/" node="trainer">
          <topics publish="ALLOW"><topic>/wgail/demo_weights</topic><topic>~/status</topic></topics>
          <topics subscribe="ALLOW" publish="DENY"><topic>sim0/observation</topic></topics>
          <services request="ALLOW"><service>/train0/step</service></services>
          <actions call="ALLOW"><action>fly</action></actions>
        </profile>
      </profiles>
    </enclave>
  </enclaves>
</policy>"#;

    #[test]
    fn maps_rules_to_dds_topics_as_sros2_does() {
        let policy = Policy::parse(POLICY).unwrap();
        let trainer = policy.enclave("/wgail/trainer").unwrap();
        let allowed = trainer.dds_topics(Qualifier::Allow);
        let publish: Vec<&str> = allowed.publish.iter().map(String::as_str).collect();
        assert_eq!(
            publish,
            [
                "rq/fly/_action/cancel_goalRequest",
                "rq/fly/_action/get_resultRequest",
                "rq/fly/_action/send_goalRequest",
                "rq/train0/stepRequest",
                "rt/trainer/status",
                "rt/wgail/demo_weights",
            ]
        );
        assert!(allowed.subscribe.contains("rt/sim0/observation"));
        assert!(allowed.subscribe.contains("rr/train0/stepReply"));
        assert!(allowed.subscribe.contains("rt/fly/_action/feedback"));
        let denied = trainer.dds_topics(Qualifier::Deny);
        assert_eq!(denied.publish.iter().collect::<Vec<_>>(), ["rt/sim0/observation"]);
        assert!(denied.subscribe.is_empty());
    }

    #[test]
    fn resolves_names_like_ros() {
        assert_eq!(fully_qualified("/abs", "/ns", "n"), "/abs");
        assert_eq!(fully_qualified("~priv", "/ns", "n"), "/ns/npriv");
        assert_eq!(fully_qualified("~/priv", "/ns/", "n"), "/ns/n/priv");
        assert_eq!(fully_qualified("rel", "/ns", "n"), "/ns/rel");
        assert_eq!(fully_qualified("rel", "/", "n"), "/rel");
    }

    #[test]
    fn bad_policies_are_named() {
        let err = |text: &str| Policy::parse(text).unwrap_err().to_string();
        assert!(err("<policy version=\"0.1\"/>").contains("version Some(\"0.1\") is not supported"));
        assert!(err("<permissions/>").contains("the root element is <permissions>"));
        let bad_value = POLICY.replace("request=\"ALLOW\"", "request=\"yes\"");
        assert!(err(&bad_value).contains("<services request=\"yes\"> (line 9): the value must be ALLOW or DENY"));
        let bad_access = POLICY.replace("services request", "services publish");
        assert!(err(&bad_access).contains("has publish=, but takes only request and reply"));
        let stray = POLICY.replace("<topic>~/status</topic>", "<service>x</service>");
        assert!(err(&stray).contains("<service> (line 7) in <topics>, where only <topic> may be"));
        let include = POLICY.replace(
            "<policy version=\"0.2.0\">",
            "<policy version=\"0.2.0\" xmlns:xi=\"http://www.w3.org/2001/XInclude\">",
        );
        let include = include.replace("<profiles>", "<profiles><xi:include href=\"node.xml\"/>");
        assert!(err(&include).contains("<xi:include> (line 5) is not supported"));
        assert!(err(&POLICY.replace(" node=\"trainer\"", "")).contains("<profile> (line 6) has no node=\"...\""));
    }

    #[test]
    fn allow_all_matches_sros2_default_enclave() {
        let allowed = allow_all("/x").dds_topics(Qualifier::Allow);
        assert!(allowed.publish.contains("rt/*") && allowed.subscribe.contains("rt/*"));
        assert!(allowed.publish.contains("rq/*Request") && allowed.publish.contains("rr/*Reply"));
        assert!(allow_all("/x").dds_topics(Qualifier::Deny).is_empty());
    }
}
