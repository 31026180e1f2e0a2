//! The launch file: parsed, checked, overridden and translated into command lines, so the
//! supervisor only ever sees programs, arguments and start/stop dependencies.

use std::path::{Path, PathBuf};

use overrides::Override;
use thiserror::Error;

use crate::yaml::{self, Yaml};

mod overrides;

/// The key under which parameters shared by every node live.
pub const GLOBAL_NODE: &str = "/**";

/// All nodes of one launch file, in file order (which is also the reverse shutdown order).
#[derive(Debug, Clone, PartialEq)]
pub struct Description {
    pub nodes: Vec<Node>,
}

/// One node ready to run: substitutions done, parameters turned into options.
#[derive(Debug, Clone, PartialEq)]
pub struct Node {
    pub name: String,
    /// A program name (looked up at launch) or a path (has a '/').
    pub executable: String,
    /// `arguments` followed by the translated `ros__parameters`.
    pub arguments: Vec<String>,
    /// Start once all of these have exited with status 0.
    pub start_after: Vec<String>,
    /// Send SIGINT once all of these have exited.
    pub stop_after: Vec<String>,
    /// Environment variables set for its process (`/**`'s, then its own), such as
    /// `ROS_SECURITY_KEYSTORE`.
    pub env: Vec<(String, String)>,
}

/// What is wrong with a launch file, and which file.
#[derive(Debug, Error)]
#[error("{}: {problem}", file.display())]
pub struct DescriptionError {
    pub file: PathBuf,
    pub problem: Problem,
}

/// One thing wrong with a launch file; each names the node and key involved.
#[derive(Debug, Error)]
pub enum Problem {
    #[error("cannot read the file: {0}")]
    Unreadable(std::io::Error),
    #[error("not valid YAML: {0}")]
    InvalidYaml(String),
    #[error("the top level must be a map from node names to nodes")]
    NotAMap,
    #[error("no nodes are declared")]
    NoNodes,
    #[error("node name {0:?} is invalid: use only letters, digits and '_'")]
    BadNodeName(String),
    #[error(
        "node {0}: must be a map of executable, arguments, ros__parameters, env, start_after, stop_after, ros_node"
    )]
    NodeNotAMap(String),
    #[error("node {node}: unknown key {key:?} (allowed: executable, arguments, ros__parameters, env, start_after, stop_after, ros_node)")]
    UnknownKey { node: String, key: String },
    #[error("/**: only ros__parameters and env are allowed, not {key:?}")]
    GlobalKey { key: String },
    #[error("node {node}: the required key executable is missing")]
    MissingExecutable { node: String },
    #[error("node {node}: {key} must be {expected}")]
    WrongType { node: String, key: String, expected: &'static str },
    #[error("node {node}: {key} names unknown node {name:?}")]
    UnknownNode { node: String, key: String, name: String },
    #[error("node {node}: {key} names the node itself")]
    SelfReference { node: String, key: String },
    #[error("start_after forms a cycle: {}", .0.join(" -> "))]
    Cycle(Vec<String>),
    #[error("node {node}: parameter {key} holds {what}, which has no command-line form")]
    Untranslatable { node: String, key: String, what: &'static str },
    #[error("node {node}: unknown substitution ${{{name}}} (known: ${{run_dir}}, ${{config_dir}})")]
    UnknownSubstitution { node: String, name: String },
    #[error("node {node}: unclosed substitution in {text:?}")]
    UnclosedSubstitution { node: String, text: String },
    #[error("override {text:?}: {reason}")]
    BadOverride { text: String, reason: String },
    #[error("override {text:?}: unknown node {node:?}")]
    OverrideUnknownNode { text: String, node: String },
}

/// Ordered parameters of one node (or of `/**`).
pub(crate) type Parameters = Vec<(String, Yaml)>;

/// A node as written, before overrides, merging and translation.
struct WrittenNode {
    name: String,
    executable: String,
    arguments: Vec<String>,
    parameters: Parameters,
    start_after: Vec<String>,
    stop_after: Vec<String>,
    env: Vec<(String, String)>,
    /// `ros_node: false` marks a plain program (a report, a script): `/**` does not reach it.
    ros_node: bool,
}

/// The values `${run_dir}` and `${config_dir}` stand for.
struct Substitutions {
    run_dir: String,
    config_dir: String,
}

impl Description {
    /// Reads and parses a launch file; see [`Description::parse`].
    pub fn load(file: &Path, run_dir: &Path, overrides: &[String]) -> Result<Self, DescriptionError> {
        let text = std::fs::read_to_string(file)
            .map_err(|error| DescriptionError { file: file.to_owned(), problem: Problem::Unreadable(error) })?;
        Self::parse(&text, file, run_dir, overrides)
    }

    /// Parses launch-file text; `file` names it in errors and gives `${config_dir}` (its
    /// directory, made absolute); `overrides` are `NODE.KEY=VALUE` strings.
    pub fn parse(text: &str, file: &Path, run_dir: &Path, overrides: &[String]) -> Result<Self, DescriptionError> {
        let substitutions = Substitutions {
            run_dir: run_dir.to_string_lossy().into_owned(),
            config_dir: config_dir(file).to_string_lossy().into_owned(),
        };
        parse_text(text, &substitutions, overrides)
            .map_err(|problem| DescriptionError { file: file.to_owned(), problem })
    }
}

/// The directory of the launch file, absolute so it means the same from any working directory.
fn config_dir(file: &Path) -> PathBuf {
    let parent = match file.parent() {
        Some(parent) if !parent.as_os_str().is_empty() => parent,
        _ => Path::new("."),
    };
    std::path::absolute(parent).unwrap_or_else(|_| parent.to_owned())
}

fn parse_text(text: &str, substitutions: &Substitutions, override_texts: &[String]) -> Result<Description, Problem> {
    let entries = match yaml::parse(text).map_err(Problem::InvalidYaml)? {
        Yaml::Mapping(entries) => entries,
        Yaml::Null => return Err(Problem::NoNodes),
        _ => return Err(Problem::NotAMap),
    };
    let mut global = Parameters::new();
    let mut global_env = Vec::new();
    let mut nodes = Vec::new();
    for (name, value) in entries {
        if name == GLOBAL_NODE {
            (global, global_env) = global_entries(value)?;
        } else {
            nodes.push(written_node(name, value)?);
        }
    }
    if nodes.is_empty() {
        return Err(Problem::NoNodes);
    }
    check_references(&nodes)?;
    if let Some(cycle) = start_cycle(&nodes) {
        return Err(Problem::Cycle(cycle));
    }
    let overrides = override_texts.iter().map(|text| overrides::parse(text)).collect::<Result<Vec<_>, _>>()?;
    check_override_nodes(&overrides, &nodes)?;
    for item in overrides.iter().filter(|item| item.node == GLOBAL_NODE) {
        item.apply(&mut global)?;
    }
    let nodes = nodes
        .into_iter()
        .map(|node| {
            let mut parameters =
                if node.ros_node { merged(&global, node.parameters.clone()) } else { node.parameters.clone() };
            let env = if node.ros_node { merged(&global_env, node.env.clone()) } else { node.env.clone() };
            for item in overrides.iter().filter(|item| item.node == node.name) {
                item.apply(&mut parameters)?;
            }
            translate(WrittenNode { env, ..node }, &parameters, substitutions)
        })
        .collect::<Result<_, _>>()?;
    Ok(Description { nodes })
}

/// `/**` may only carry parameters and environment: anything else would be ambiguous for every node.
fn global_entries(value: Yaml) -> Result<(Parameters, Vec<(String, String)>), Problem> {
    let entries = match value {
        Yaml::Mapping(entries) => entries,
        Yaml::Null => return Ok(Default::default()),
        _ => return Err(Problem::NodeNotAMap(GLOBAL_NODE.into())),
    };
    let (mut parameters, mut env) = Default::default();
    for (key, value) in entries {
        match key.as_str() {
            "ros__parameters" => parameters = parameter_map(GLOBAL_NODE, value)?,
            "env" => env = env_map(GLOBAL_NODE, value)?,
            _ => return Err(Problem::GlobalKey { key }),
        }
    }
    Ok((parameters, env))
}

/// `env:` is a map of variable names to scalars.
fn env_map(node: &str, value: Yaml) -> Result<Vec<(String, String)>, Problem> {
    let expected = "a map of variable names to strings";
    let entries = match value {
        Yaml::Mapping(entries) => entries,
        Yaml::Null => return Ok(Vec::new()),
        _ => return Err(wrong_type(node, "env", expected)),
    };
    entries
        .into_iter()
        .map(|(name, value)| match value {
            Yaml::String(text) | Yaml::Number(text) => Ok((name, text)),
            Yaml::Bool(value) => Ok((name, value.to_string())),
            _ => Err(wrong_type(node, "env", expected)),
        })
        .collect()
}

fn written_node(name: String, value: Yaml) -> Result<WrittenNode, Problem> {
    if name.is_empty() || !name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
        return Err(Problem::BadNodeName(name));
    }
    let Yaml::Mapping(entries) = value else {
        return Err(Problem::NodeNotAMap(name));
    };
    let mut executable = None;
    let mut node = WrittenNode {
        name,
        executable: String::new(),
        arguments: Vec::new(),
        parameters: Parameters::new(),
        start_after: Vec::new(),
        stop_after: Vec::new(),
        env: Vec::new(),
        ros_node: true,
    };
    for (key, value) in entries {
        match key.as_str() {
            "executable" => executable = Some(string_value(&node.name, &key, value)?),
            "arguments" => node.arguments = scalar_list(&node.name, &key, value)?,
            "ros__parameters" => node.parameters = parameter_map(&node.name, value)?,
            "env" => node.env = env_map(&node.name, value)?,
            "start_after" => node.start_after = name_list(&node.name, &key, value)?,
            "stop_after" => node.stop_after = name_list(&node.name, &key, value)?,
            "ros_node" => match value {
                Yaml::Bool(ros_node) => node.ros_node = ros_node,
                _ => return Err(wrong_type(&node.name, &key, "true or false")),
            },
            _ => return Err(Problem::UnknownKey { node: node.name, key }),
        }
    }
    node.executable = executable.ok_or_else(|| Problem::MissingExecutable { node: node.name.clone() })?;
    Ok(node)
}

fn wrong_type(node: &str, key: &str, expected: &'static str) -> Problem {
    Problem::WrongType { node: node.into(), key: key.into(), expected }
}

fn string_value(node: &str, key: &str, value: Yaml) -> Result<String, Problem> {
    match value {
        Yaml::String(text) if !text.is_empty() => Ok(text),
        _ => Err(wrong_type(node, key, "a non-empty string")),
    }
}

/// Arguments are text, but a bare `3` in a list is obviously meant as "3".
fn scalar_list(node: &str, key: &str, value: Yaml) -> Result<Vec<String>, Problem> {
    let expected = "a list of strings";
    let items = match value {
        Yaml::Sequence(items) => items,
        Yaml::Null => return Ok(Vec::new()),
        _ => return Err(wrong_type(node, key, expected)),
    };
    items
        .into_iter()
        .map(|item| match item {
            Yaml::String(text) | Yaml::Number(text) => Ok(text),
            Yaml::Bool(value) => Ok(value.to_string()),
            _ => Err(wrong_type(node, key, expected)),
        })
        .collect()
}

fn name_list(node: &str, key: &str, value: Yaml) -> Result<Vec<String>, Problem> {
    let expected = "a list of node names";
    let items = match value {
        Yaml::Sequence(items) => items,
        Yaml::Null => return Ok(Vec::new()),
        _ => return Err(wrong_type(node, key, expected)),
    };
    items
        .into_iter()
        .map(|item| match item {
            Yaml::String(text) => Ok(text),
            _ => Err(wrong_type(node, key, expected)),
        })
        .collect()
}

fn parameter_map(node: &str, value: Yaml) -> Result<Parameters, Problem> {
    match value {
        Yaml::Mapping(entries) => Ok(entries),
        Yaml::Null => Ok(Parameters::new()),
        _ => Err(wrong_type(node, "ros__parameters", "a map")),
    }
}

/// start_after/stop_after may only name other declared nodes.
fn check_references(nodes: &[WrittenNode]) -> Result<(), Problem> {
    for node in nodes {
        for (key, names) in [("start_after", &node.start_after), ("stop_after", &node.stop_after)] {
            for name in names {
                if *name == node.name {
                    return Err(Problem::SelfReference { node: node.name.clone(), key: key.into() });
                }
                if !nodes.iter().any(|other| other.name == *name) {
                    return Err(Problem::UnknownNode { node: node.name.clone(), key: key.into(), name: name.clone() });
                }
            }
        }
    }
    Ok(())
}

/// A start_after cycle would leave its nodes waiting forever; returns it as a name path.
fn start_cycle(nodes: &[WrittenNode]) -> Option<Vec<String>> {
    #[derive(Clone, Copy, PartialEq)]
    enum Mark {
        Unvisited,
        OnPath,
        Done,
    }
    fn visit(index: usize, nodes: &[WrittenNode], marks: &mut [Mark], path: &mut Vec<usize>) -> Option<Vec<String>> {
        marks[index] = Mark::OnPath;
        path.push(index);
        for name in &nodes[index].start_after {
            let next = nodes.iter().position(|node| node.name == *name)?;
            match marks[next] {
                Mark::OnPath => {
                    let start = path.iter().position(|&on_path| on_path == next)?;
                    let mut cycle: Vec<String> = path[start..].iter().map(|&i| nodes[i].name.clone()).collect();
                    cycle.push(nodes[next].name.clone());
                    return Some(cycle);
                }
                Mark::Unvisited => {
                    if let Some(cycle) = visit(next, nodes, marks, path) {
                        return Some(cycle);
                    }
                }
                Mark::Done => {}
            }
        }
        path.pop();
        marks[index] = Mark::Done;
        None
    }
    let mut marks = vec![Mark::Unvisited; nodes.len()];
    (0..nodes.len()).find_map(|index| {
        (marks[index] == Mark::Unvisited).then(|| visit(index, nodes, &mut marks, &mut Vec::new())).flatten()
    })
}

fn check_override_nodes(overrides: &[Override], nodes: &[WrittenNode]) -> Result<(), Problem> {
    for item in overrides {
        if item.node != GLOBAL_NODE && !nodes.iter().any(|node| node.name == item.node) {
            return Err(Problem::OverrideUnknownNode { text: item.text.clone(), node: item.node.clone() });
        }
    }
    Ok(())
}

/// Global entries the node does not set itself, in their order, then the node's own.
fn merged<V: Clone>(global: &[(String, V)], own: Vec<(String, V)>) -> Vec<(String, V)> {
    let mut entries: Vec<(String, V)> =
        global.iter().filter(|(key, _)| !own.iter().any(|(own_key, _)| own_key == key)).cloned().collect();
    entries.extend(own);
    entries
}

fn translate(node: WrittenNode, parameters: &Parameters, substitutions: &Substitutions) -> Result<Node, Problem> {
    let name = node.name;
    let executable = substitutions.apply(&name, &node.executable)?;
    let mut arguments =
        node.arguments.iter().map(|argument| substitutions.apply(&name, argument)).collect::<Result<Vec<_>, _>>()?;
    for (key, value) in parameters {
        arguments.extend(options(&name, key, value, substitutions)?);
    }
    let env = node
        .env
        .iter()
        .map(|(key, value)| Ok((key.clone(), substitutions.apply(&name, value)?)))
        .collect::<Result<Vec<_>, Problem>>()?;
    Ok(Node { name, executable, arguments, start_after: node.start_after, stop_after: node.stop_after, env })
}

/// One parameter as command-line options: `real_time_factor: 20.0` → `--real-time-factor 20.0`.
fn options(node: &str, key: &str, value: &Yaml, substitutions: &Substitutions) -> Result<Vec<String>, Problem> {
    let flag = format!("--{}", key.replace('_', "-"));
    let scalar = |value: &Yaml| scalar_text(node, key, value, substitutions);
    Ok(match value {
        Yaml::Bool(true) => vec![flag],
        Yaml::Bool(false) => Vec::new(),
        Yaml::Sequence(items) => {
            let mut options = Vec::new();
            for item in items {
                options.extend([flag.clone(), scalar(item)?]);
            }
            options
        }
        Yaml::Mapping(entries) => {
            let mut options = Vec::new();
            for (entry, item) in entries {
                options.extend([flag.clone(), format!("{entry}={}", scalar(item)?)]);
            }
            options
        }
        Yaml::Null | Yaml::Number(_) | Yaml::String(_) => vec![flag, scalar(value)?],
    })
}

/// A value inside an option: nested lists and maps have no flat form, null has no form at all.
fn scalar_text(node: &str, key: &str, value: &Yaml, substitutions: &Substitutions) -> Result<String, Problem> {
    let untranslatable = |what| Problem::Untranslatable { node: node.into(), key: key.into(), what };
    match value {
        Yaml::String(text) => substitutions.apply(node, text),
        Yaml::Number(text) => Ok(text.clone()),
        Yaml::Bool(value) => Ok(value.to_string()),
        Yaml::Null => Err(untranslatable("null")),
        Yaml::Sequence(_) => Err(untranslatable("a nested list")),
        Yaml::Mapping(_) => Err(untranslatable("a nested map")),
    }
}

impl Substitutions {
    /// Replaces `${run_dir}` and `${config_dir}`; any other `${...}` is a typo worth an error.
    fn apply(&self, node: &str, text: &str) -> Result<String, Problem> {
        let mut result = String::new();
        let mut rest = text;
        while let Some(start) = rest.find("${") {
            result.push_str(&rest[..start]);
            let after = &rest[start + 2..];
            let end = after
                .find('}')
                .ok_or_else(|| Problem::UnclosedSubstitution { node: node.into(), text: text.into() })?;
            result.push_str(match &after[..end] {
                "run_dir" => &self.run_dir,
                "config_dir" => &self.config_dir,
                name => return Err(Problem::UnknownSubstitution { node: node.into(), name: name.into() }),
            });
            rest = &after[end + 1..];
        }
        result.push_str(rest);
        Ok(result)
    }
}

#[cfg(test)]
mod tests;
