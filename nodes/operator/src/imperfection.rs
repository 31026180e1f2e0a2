//! How a scripted operator errs, without ROS: Gaussian noise on every action, and now and then a
//! mistake that lasts several steps. See the crate docs for the model.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

/// What a mistake does while it lasts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
pub enum MistakeKind {
    /// One action drawn uniformly within the bounds, held for the mistake's steps (a wrong push).
    Random,
    /// The action before the mistake, held (a frozen hand); zero when nothing was sent yet.
    Hold,
    /// Random or hold, by a fair coin per mistake.
    Either,
}

/// The imperfection of an operator: the knobs of the model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Imperfection {
    /// Standard deviation of the Gaussian noise added to every intended action, in action units.
    pub noise_std: f64,
    /// Probability, at each step outside a mistake, that a mistake starts there.
    pub mistake_prob: f64,
    /// How many steps a mistake lasts, the step it starts included.
    pub mistake_steps: u32,
    pub mistake_kind: MistakeKind,
}

impl Imperfection {
    /// A perfect operator: it sends the intended action, clipped to the bounds.
    pub const NONE: Imperfection =
        Imperfection { noise_std: 0.0, mistake_prob: 0.0, mistake_steps: 1, mistake_kind: MistakeKind::Random };

    pub fn validate(&self) -> Result<(), ImperfectionError> {
        if !(self.noise_std.is_finite() && self.noise_std >= 0.0) {
            return Err(ImperfectionError::NoiseStd(self.noise_std));
        }
        if !(0.0..=1.0).contains(&self.mistake_prob) {
            return Err(ImperfectionError::MistakeProb(self.mistake_prob));
        }
        if self.mistake_prob > 0.0 && self.mistake_steps == 0 {
            return Err(ImperfectionError::MistakeSteps);
        }
        Ok(())
    }
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ImperfectionError {
    #[error("noise std {0} must be a finite number, zero or more (action units)")]
    NoiseStd(f64),
    #[error("mistake probability {0} must be within [0, 1]")]
    MistakeProb(f64),
    #[error("mistakes must last at least one step when they can happen")]
    MistakeSteps,
    #[error("action bounds: {0}")]
    Bounds(String),
}

/// The ChaCha stream the model draws from. The sim seeds its reset noise with the same seed on
/// stream 0, so the model keeps to its own stream, independent of the initial state.
const MODEL_STREAM: u64 = 0x6f70_6572_6174_6f72; // "operator"

/// A mistake in progress.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Mistake {
    kind: MistakeKind,
    action: Vec<f64>,
    steps_left: u32,
}

/// One step's action, and whether it was a mistake (and of which kind).
#[derive(Debug, Clone, PartialEq)]
pub struct OperatorAction {
    pub values: Vec<f64>,
    /// `Random` or `Hold` during a mistake; `None` for the (noisy) intended action.
    pub mistake: Option<MistakeKind>,
}

/// The model applied step by step, with its own seeded RNG; serializable, so a demonstration
/// can be replayed from its seed or continued from a saved state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ImperfectOperator {
    model: Imperfection,
    low: Vec<f64>,
    high: Vec<f64>,
    rng: ChaCha8Rng,
    mistake: Option<Mistake>,
    last_action: Option<Vec<f64>>,
    /// The skill's own standard deviation per dimension when the operator samples its Gaussian
    /// (empty: it sends the mean).
    skill_std: Vec<f64>,
}

impl ImperfectOperator {
    pub fn new(model: Imperfection, low: &[f64], high: &[f64], seed: u64) -> Result<Self, ImperfectionError> {
        model.validate()?;
        if low.len() != high.len() || low.is_empty() {
            return Err(ImperfectionError::Bounds(format!("{} lower and {} upper bounds", low.len(), high.len())));
        }
        if let Some(i) = (0..low.len()).find(|&i| !(low[i].is_finite() && high[i].is_finite() && low[i] <= high[i])) {
            return Err(ImperfectionError::Bounds(format!("dimension {i} has [{}, {}]", low[i], high[i])));
        }
        Ok(ImperfectOperator {
            model,
            low: low.to_vec(),
            high: high.to_vec(),
            rng: {
                let mut rng = ChaCha8Rng::seed_from_u64(seed);
                rng.set_stream(MODEL_STREAM);
                rng
            },
            mistake: None,
            last_action: None,
            skill_std: vec![],
        })
    }

    /// Acts by sampling the skill's Gaussian, `mean + std·ε`, before the model's own noise: a
    /// teleoperator's hand is never exactly repeatable, and demonstrations without that spread
    /// let a discriminator tell the agent apart by its action noise alone.
    pub fn sampling_skill(mut self, std: &[f64]) -> Self {
        assert_eq!(std.len(), self.low.len(), "the skill's std has the wrong dimension");
        self.skill_std = std.to_vec();
        self
    }

    pub fn model(&self) -> &Imperfection {
        &self.model
    }

    /// The action sent for one step, given the action the skill intends. Call it once per step,
    /// in step order, so the draws (and so the demonstration) depend only on the seed.
    pub fn act(&mut self, intended: &[f64]) -> OperatorAction {
        assert_eq!(intended.len(), self.low.len(), "the intended action has the wrong dimension");
        if self.mistake.is_none() && self.model.mistake_prob > 0.0 && self.rng.random_bool(self.model.mistake_prob) {
            self.mistake = Some(self.start_mistake());
        }
        let action = match &mut self.mistake {
            Some(mistake) => {
                let action = OperatorAction { values: mistake.action.clone(), mistake: Some(mistake.kind) };
                mistake.steps_left -= 1;
                if mistake.steps_left == 0 {
                    self.mistake = None;
                }
                action
            }
            None => {
                let std = self.model.noise_std;
                let values = intended
                    .iter()
                    .enumerate()
                    .map(|(i, &a)| {
                        let skill: f64 = match self.skill_std.get(i) {
                            Some(&s) => s * self.rng.sample::<f64, _>(StandardNormal),
                            None => 0.0,
                        };
                        let noise: f64 = if std > 0.0 { std * self.rng.sample::<f64, _>(StandardNormal) } else { 0.0 };
                        (a + skill + noise).clamp(self.low[i], self.high[i])
                    })
                    .collect();
                OperatorAction { values, mistake: None }
            }
        };
        self.last_action = Some(action.values.clone());
        action
    }

    fn start_mistake(&mut self) -> Mistake {
        let kind = match self.model.mistake_kind {
            MistakeKind::Either if self.rng.random_bool(0.5) => MistakeKind::Random,
            MistakeKind::Either => MistakeKind::Hold,
            kind => kind,
        };
        let action = match kind {
            MistakeKind::Random => {
                (0..self.low.len()).map(|i| self.rng.random_range(self.low[i]..=self.high[i])).collect()
            }
            _ => match &self.last_action {
                Some(last) => last.clone(),
                None => self.low.iter().zip(&self.high).map(|(lo, hi)| 0f64.clamp(*lo, *hi)).collect(),
            },
        };
        Mistake { kind, action, steps_left: self.model.mistake_steps }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const LOW: [f64; 3] = [-1.0, -1.0, -0.5];
    const HIGH: [f64; 3] = [1.0, 1.0, 0.5];

    fn operator(model: Imperfection, seed: u64) -> ImperfectOperator {
        ImperfectOperator::new(model, &LOW, &HIGH, seed).unwrap()
    }

    fn noisy(std: f64) -> Imperfection {
        Imperfection { noise_std: std, ..Imperfection::NONE }
    }

    fn mistaken(prob: f64, steps: u32, kind: MistakeKind) -> Imperfection {
        Imperfection { noise_std: 0.0, mistake_prob: prob, mistake_steps: steps, mistake_kind: kind }
    }

    /// An intended action that varies with the step, inside the bounds.
    fn intended(step: usize) -> Vec<f64> {
        (0..3).map(|i| ((step * 7 + i * 3) % 11) as f64 / 30.0 - 0.15).collect()
    }

    #[test]
    fn a_perfect_operator_sends_the_intended_action_clipped() {
        let mut op = operator(Imperfection::NONE, 1);
        for step in 0..100 {
            assert_eq!(op.act(&intended(step)).values, intended(step));
        }
        assert_eq!(op.act(&[3.0, -3.0, 0.7]).values, [1.0, -1.0, 0.5]);
    }

    #[test]
    fn noise_has_the_configured_std_and_no_bias() {
        // Wide bounds, so clipping does not shrink the spread.
        let (low, high) = ([-100.0; 2], [100.0; 2]);
        let mut op = ImperfectOperator::new(noisy(0.3), &low, &high, 7).unwrap();
        let n = 20_000;
        let deviations: Vec<f64> = (0..n)
            .flat_map(|_| {
                op.act(&[0.5, -0.25]).values.into_iter().zip([0.5, -0.25]).map(|(a, b)| a - b).collect::<Vec<_>>()
            })
            .collect();
        let mean = deviations.iter().sum::<f64>() / deviations.len() as f64;
        let std = (deviations.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / deviations.len() as f64).sqrt();
        // The standard error of the std estimate over 40,000 draws is 0.3/sqrt(80,000) ≈ 0.001.
        assert!((std - 0.3).abs() < 0.006, "noise std {std}, configured 0.3");
        assert!(mean.abs() < 0.006, "noise mean {mean}");
    }

    #[test]
    fn mistakes_start_at_the_configured_rate_and_last_their_steps() {
        let (p, k) = (0.02, 5u64);
        let mut op = operator(mistaken(p, k as u32, MistakeKind::Random), 3);
        let n = 200_000;
        let (mut eligible, mut starts, mut in_mistake) = (0u64, 0u64, 0u64);
        for step in 0..n {
            let was_eligible = op.mistake.is_none();
            let action = op.act(&intended(step));
            eligible += u64::from(was_eligible);
            starts += u64::from(was_eligible && action.mistake.is_some());
            in_mistake += u64::from(action.mistake.is_some());
        }
        let rate = starts as f64 / eligible as f64;
        // About 3,700 starts: the rate's standard error is about p/sqrt(3700) = 0.0003.
        assert!((rate - p).abs() < 0.0015, "mistakes start at {rate} per eligible step, configured {p}");
        // Every mistake lasts k steps (the last may be cut off by the end of the run).
        assert!(
            (starts * k - (k - 1)..=starts * k).contains(&in_mistake),
            "{starts} mistakes took {in_mistake} steps, not {k} each"
        );
        let expected_fraction = p * k as f64 / (1.0 - p + p * k as f64);
        let fraction = in_mistake as f64 / n as f64;
        assert!(
            (fraction - expected_fraction).abs() < 0.006,
            "{fraction} of steps in mistakes, expected {expected_fraction}"
        );
    }

    #[test]
    fn a_random_mistake_holds_one_uniform_action_and_a_hold_mistake_the_last_action() {
        let mut op = operator(mistaken(1.0, 4, MistakeKind::Random), 11);
        let first = op.act(&intended(0));
        assert_eq!(first.mistake, Some(MistakeKind::Random));
        for step in 1..4 {
            assert_eq!(op.act(&intended(step)).values, first.values, "a random mistake keeps its action");
        }
        // Uniform within the bounds: over many mistakes, each dimension's mean is the midpoint.
        let values: Vec<Vec<f64>> = (0..40_000)
            .step_by(4)
            .map(|_| {
                let a = op.act(&[0.0; 3]).values;
                for _ in 0..3 {
                    op.act(&[0.0; 3]);
                }
                a
            })
            .collect();
        for (i, (lo, hi)) in LOW.iter().zip(&HIGH).enumerate() {
            let mean = values.iter().map(|v| v[i]).sum::<f64>() / values.len() as f64;
            let var = values.iter().map(|v| (v[i] - mean).powi(2)).sum::<f64>() / values.len() as f64;
            assert!((mean - (lo + hi) / 2.0).abs() < 0.03 * (hi - lo), "dimension {i}: mean {mean}");
            assert!(
                (var - (hi - lo).powi(2) / 12.0).abs() < 0.05 * (hi - lo).powi(2) / 12.0,
                "dimension {i}: variance {var}"
            );
        }

        let mut op = operator(mistaken(0.0, 3, MistakeKind::Hold), 5);
        let before = op.act(&intended(0)).values;
        op.model.mistake_prob = 1.0;
        for step in 1..4 {
            let held = op.act(&intended(step));
            assert_eq!((held.values.as_slice(), held.mistake), (before.as_slice(), Some(MistakeKind::Hold)));
        }
        let mut fresh = operator(mistaken(1.0, 2, MistakeKind::Hold), 5);
        assert_eq!(fresh.act(&intended(0)).values, [0.0; 3], "holding before any action holds zero");
    }

    #[test]
    fn either_kind_mixes_random_and_hold_mistakes() {
        let mut op = operator(mistaken(1.0, 1, MistakeKind::Either), 2);
        let kinds: Vec<MistakeKind> = (0..2000).map(|s| op.act(&intended(s)).mistake.unwrap()).collect();
        let random = kinds.iter().filter(|k| **k == MistakeKind::Random).count();
        assert!((900..=1100).contains(&random), "{random} of 2000 mistakes were random");
    }

    #[test]
    fn the_same_seed_gives_the_same_actions_and_a_saved_state_continues_them() {
        let model =
            Imperfection { noise_std: 0.2, mistake_prob: 0.05, mistake_steps: 3, mistake_kind: MistakeKind::Either };
        let run = |seed: u64| -> Vec<Vec<f64>> {
            let mut op = operator(model, seed);
            (0..500).map(|s| op.act(&intended(s)).values).collect()
        };
        assert_eq!(run(42), run(42));
        assert_ne!(run(42), run(43));

        let mut op = operator(model, 42);
        let head: Vec<Vec<f64>> = (0..250).map(|s| op.act(&intended(s)).values).collect();
        let saved = serde_json::to_string(&op).unwrap();
        let mut restored: ImperfectOperator = serde_json::from_str(&saved).unwrap();
        let tail: Vec<Vec<f64>> = (250..500).map(|s| restored.act(&intended(s)).values).collect();
        assert_eq!([head, tail].concat(), run(42));
    }

    #[test]
    fn the_model_draws_from_another_stream_than_the_sims_reset_noise_of_the_same_seed() {
        let (low, high) = ([-100.0], [100.0]);
        let mut op = ImperfectOperator::new(noisy(1.0), &low, &high, 5).unwrap();
        let mut reset_noise = ChaCha8Rng::seed_from_u64(5);
        let same =
            (0..100).filter(|_| op.act(&[0.0]).values[0] == reset_noise.sample::<f64, _>(StandardNormal)).count();
        assert_eq!(same, 0, "the action noise repeats the reset noise");
    }

    #[test]
    fn actions_always_stay_within_the_bounds() {
        let model =
            Imperfection { noise_std: 5.0, mistake_prob: 0.1, mistake_steps: 4, mistake_kind: MistakeKind::Either };
        let mut op = operator(model, 9);
        for step in 0..20_000 {
            let wild: Vec<f64> = intended(step).iter().map(|a| a * 40.0).collect();
            let action = op.act(&wild);
            for (i, a) in action.values.iter().enumerate() {
                assert!((LOW[i]..=HIGH[i]).contains(a), "step {step}: value {a} outside [{}, {}]", LOW[i], HIGH[i]);
            }
        }
    }

    #[test]
    fn bad_settings_are_named() {
        assert_eq!(noisy(-0.1).validate(), Err(ImperfectionError::NoiseStd(-0.1)));
        assert!(noisy(f64::NAN).validate().is_err());
        assert_eq!(mistaken(1.5, 3, MistakeKind::Random).validate(), Err(ImperfectionError::MistakeProb(1.5)));
        assert_eq!(mistaken(0.1, 0, MistakeKind::Random).validate(), Err(ImperfectionError::MistakeSteps));
        assert!(
            mistaken(0.0, 0, MistakeKind::Random).validate().is_ok(),
            "no mistakes, so their length does not matter"
        );
        let err = ImperfectOperator::new(Imperfection::NONE, &[1.0], &[-1.0], 0).unwrap_err();
        assert_eq!(err.to_string(), "action bounds: dimension 0 has [1, -1]");
    }

    #[test]
    fn sampling_the_skill_spreads_actions_by_its_own_std_and_replays_from_the_seed() {
        let low = [-10.0; 2];
        let high = [10.0; 2];
        let std = [0.5, 0.1];
        let mut op = ImperfectOperator::new(Imperfection::NONE, &low, &high, 3).unwrap().sampling_skill(&std);
        let sent: Vec<Vec<f64>> = (0..20_000).map(|_| op.act(&[1.0, -2.0]).values).collect();
        for (d, (&s, center)) in std.iter().zip([1.0, -2.0]).enumerate() {
            let values: Vec<f64> = sent.iter().map(|a| a[d]).collect();
            let mean = values.iter().sum::<f64>() / values.len() as f64;
            let spread = (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / values.len() as f64).sqrt();
            assert!(
                (mean - center).abs() < 0.02 && (spread - s).abs() < 0.02 * s.max(0.1),
                "dim {d}: mean {mean}, std {spread}"
            );
        }
        let mut again = ImperfectOperator::new(Imperfection::NONE, &low, &high, 3).unwrap().sampling_skill(&std);
        assert_eq!(again.act(&[1.0, -2.0]).values, sent[0]);
    }
}
