//! What `wgail bag info` shows: topics, message counts, demonstrations per operator, durations.

use std::collections::BTreeMap;
use std::fmt;
use std::path::PathBuf;

use crate::dataset::Dataset;
use crate::reader::{Bag, ReadMode};
use crate::BagError;

#[derive(Debug, Clone, PartialEq)]
pub struct TopicSummary {
    pub topic: String,
    pub type_name: String,
    pub messages: u64,
}

#[derive(Debug, Clone, Default, PartialEq)]
pub struct OperatorSummary {
    pub demonstrations: usize,
    pub aborted: usize,
    /// Started but never ended: the recording stopped while they were open.
    pub incomplete: usize,
    pub pairs: usize,
    /// Sim seconds of demonstration, summed over the operator's demonstrations.
    pub duration_s: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct BagSummary {
    pub path: PathBuf,
    pub files: usize,
    pub messages: u64,
    /// From the first to the last message's log time.
    pub duration_s: f64,
    pub topics: Vec<TopicSummary>,
    pub operators: BTreeMap<String, OperatorSummary>,
    pub warnings: Vec<String>,
}

impl BagSummary {
    pub fn of(path: impl Into<PathBuf>, mode: ReadMode) -> Result<BagSummary, BagError> {
        let path = path.into();
        let bag = Bag::open(&path)?;
        let mut warnings = Vec::new();
        let messages = bag.read_messages(mode, &mut warnings)?;
        let mut topics: BTreeMap<(String, String), u64> = BTreeMap::new();
        for message in &messages {
            *topics.entry((message.topic.to_string(), message.type_name.to_string())).or_default() += 1;
        }
        let duration_s = match (messages.first(), messages.last()) {
            (Some(first), Some(last)) => (last.log_time - first.log_time) as f64 * 1e-9,
            _ => 0.0,
        };
        let mut operators: BTreeMap<String, OperatorSummary> = BTreeMap::new();
        match Dataset::read(std::slice::from_ref(&path), mode) {
            Ok(dataset) => {
                for demo in &dataset.demonstrations {
                    let entry = operators.entry(demo.operator_name.clone()).or_default();
                    entry.demonstrations += 1;
                    entry.aborted += usize::from(demo.aborted);
                    entry.incomplete += usize::from(demo.incomplete);
                    entry.pairs += demo.len();
                    entry.duration_s += demo.duration_s;
                }
                warnings.extend(dataset.warnings);
            }
            Err(BagError::NoDemonstrations(_)) => {}
            Err(e) => return Err(e),
        }
        Ok(BagSummary {
            path,
            files: bag.files.len(),
            messages: messages.len() as u64,
            duration_s,
            topics: topics
                .into_iter()
                .map(|((topic, type_name), messages)| TopicSummary { topic, type_name, messages })
                .collect(),
            operators,
            warnings,
        })
    }
}

impl fmt::Display for BagSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "bag:       {}", self.path.display())?;
        writeln!(f, "files:     {}", self.files)?;
        writeln!(f, "messages:  {}", self.messages)?;
        writeln!(f, "duration:  {:.3} s", self.duration_s)?;
        writeln!(f, "\n{:<40} {:<34} {:>10}", "topic", "type", "messages")?;
        for t in &self.topics {
            writeln!(f, "{:<40} {:<34} {:>10}", t.topic, t.type_name, t.messages)?;
        }
        if self.operators.is_empty() {
            writeln!(f, "\nno demonstrations")?;
        } else {
            writeln!(
                f,
                "\n{:<24} {:>14} {:>8} {:>10} {:>10} {:>14}",
                "operator", "demonstrations", "aborted", "incomplete", "pairs", "sim seconds"
            )?;
            for (operator, o) in &self.operators {
                let name = if operator.is_empty() { "(unknown)" } else { operator };
                writeln!(
                    f,
                    "{:<24} {:>14} {:>8} {:>10} {:>10} {:>14.2}",
                    name, o.demonstrations, o.aborted, o.incomplete, o.pairs, o.duration_s
                )?;
            }
        }
        for warning in &self.warnings {
            writeln!(f, "warning: {warning}")?;
        }
        Ok(())
    }
}
