//! Training data by bag replay: demonstration bags, as the recorder wrote them, into the pairs
//! the discriminator and BC train on.

use std::path::PathBuf;

use anyhow::{bail, Context as _, Result};
use wgail_bag::weights::{bag_sha256, BagRef};
use wgail_bag::{Dataset, ReadMode};
use wgail_rl::gail::{DemoInfo, Demonstrations};

/// The demonstrations of some bags, with where each pair came from.
pub struct BagDemonstrations {
    pub demos: Demonstrations,
    /// For each pair: its bag and its step within the demonstration.
    pub origin: Vec<(String, u64)>,
    /// The bags with their content hashes, for provenance.
    pub bags: Vec<BagRef>,
    pub warnings: Vec<String>,
}

/// Reads every bag strictly (a damaged bag is an error, not a silent partial dataset).
/// Aborted demonstrations are left out, and said so in the warnings.
pub fn load(bags: &[PathBuf]) -> Result<BagDemonstrations> {
    if bags.is_empty() {
        bail!("no demonstration bags given");
    }
    let dataset = Dataset::read(bags, ReadMode::Strict).context("reading the demonstration bags")?;
    let mut warnings = dataset.warnings.clone();
    let mut demos = Demonstrations {
        observation_dim: dataset.observation_dim,
        action_dim: dataset.action_dim,
        observations: vec![],
        actions: vec![],
        demo_of_pair: vec![],
        demos: vec![],
    };
    let mut origin = vec![];
    for demo in &dataset.demonstrations {
        if demo.aborted {
            warnings.push(format!("{}: demonstration {} was aborted; left out", demo.source_bag.display(), demo.demo_id));
            continue;
        }
        let index = demos.demos.len() as u32;
        demos.demos.push(DemoInfo { demo_id: demo.demo_id.clone(), operator_name: demo.operator_name.clone(), confidence: demo.confidence });
        demos.observations.extend(demo.observations.iter().map(|&x| x as f32));
        demos.actions.extend(demo.actions.iter().map(|&a| a as f32));
        demos.demo_of_pair.extend(std::iter::repeat_n(index, demo.len()));
        let bag = demo.source_bag.display().to_string();
        origin.extend(demo.steps.iter().map(|&step| (bag.clone(), step)));
    }
    if demos.is_empty() {
        bail!("the bags {} hold no complete demonstration", bags.iter().map(|b| b.display().to_string()).collect::<Vec<_>>().join(", "));
    }
    let bags = bags
        .iter()
        .map(|path| Ok(BagRef { path: path.display().to_string(), sha256: bag_sha256(path)? }))
        .collect::<Result<Vec<_>>>()?;
    Ok(BagDemonstrations { demos, origin, bags, warnings })
}
