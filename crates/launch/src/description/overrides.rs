//! `NODE.KEY=VALUE` overrides from the command line, applied to `ros__parameters` so a run can
//! change one setting without editing the launch file.

use super::{Parameters, Problem, GLOBAL_NODE};
use crate::yaml::{self, Yaml};

/// One parsed override: `trainer.set.schedule.warmup_steps=2048` has node `trainer`, key `set`
/// and entry `schedule.warmup_steps`.
#[derive(Debug)]
pub(crate) struct Override {
    pub(crate) text: String,
    pub(crate) node: String,
    key: String,
    /// The entry of a map parameter this override sets, instead of the whole parameter.
    entry: Option<String>,
    value: Yaml,
}

/// Splits at the first '=', then at the first '.' after the node name (which has none, except
/// `/**`), then at the next '.' for a map entry; the value is YAML, so `[/a, /b]` is a list.
pub(crate) fn parse(text: &str) -> Result<Override, Problem> {
    let bad = |reason: &str| Problem::BadOverride { text: text.into(), reason: reason.into() };
    let shape = "expected NODE.KEY=VALUE";
    let (target, value_text) = text.split_once('=').ok_or_else(|| bad(shape))?;
    let (node, path) = match target.strip_prefix("/**.") {
        Some(path) => (GLOBAL_NODE, path),
        None => target.split_once('.').ok_or_else(|| bad(shape))?,
    };
    let (key, entry) = match path.split_once('.') {
        Some((key, entry)) => (key, Some(entry)),
        None => (path, None),
    };
    if node.is_empty() || key.is_empty() || entry.is_some_and(str::is_empty) {
        return Err(bad(shape));
    }
    let value =
        yaml::parse_inline(value_text).map_err(|error| bad(&format!("the value is not valid YAML: {error}")))?;
    Ok(Override { text: text.into(), node: node.into(), key: key.into(), entry: entry.map(str::to_owned), value })
}

impl Override {
    /// Sets the parameter (or map entry) in place, or appends it when it is new.
    pub(crate) fn apply(&self, parameters: &mut Parameters) -> Result<(), Problem> {
        let Some(entry) = &self.entry else {
            set(parameters, &self.key, self.value.clone());
            return Ok(());
        };
        if !parameters.iter().any(|(key, _)| *key == self.key) {
            parameters.push((self.key.clone(), Yaml::Mapping(Vec::new())));
        }
        match parameters.iter_mut().find(|(key, _)| *key == self.key) {
            Some((_, Yaml::Mapping(entries))) => {
                set(entries, entry, self.value.clone());
                Ok(())
            }
            _ => Err(Problem::BadOverride {
                text: self.text.clone(),
                reason: format!("parameter {} is not a map, so it has no entry {entry:?}", self.key),
            }),
        }
    }
}

fn set(entries: &mut Parameters, key: &str, value: Yaml) {
    match entries.iter_mut().find(|(existing, _)| existing == key) {
        Some((_, existing)) => *existing = value,
        None => entries.push((key.into(), value)),
    }
}
