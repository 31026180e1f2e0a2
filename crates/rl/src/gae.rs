//! Generalized advantage estimation (Schulman et al. 2016) over a rollout of `steps × envs`,
//! stored time-major: index `t * envs + i` is copy `i` at step `t`.

/// What follows each stored transition.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Next {
    /// The episode goes on; bootstrap from the value of the next stored state.
    Continues,
    /// The episode terminated (fell, died): the future is worth nothing.
    Terminated,
    /// The episode was cut by the time limit, or the rollout ended: bootstrap from this value
    /// of the state it was cut in, which the next stored state (a new episode) is not.
    Bootstrap(f32),
}

/// Returns `(advantages, returns)`, where `returns = advantages + values` is the value target.
pub fn advantages(
    rewards: &[f32],
    values: &[f32],
    next: &[Next],
    envs: usize,
    gamma: f32,
    lambda: f32,
) -> (Vec<f32>, Vec<f32>) {
    let len = rewards.len();
    assert!(values.len() == len && next.len() == len && len.is_multiple_of(envs), "rollout arrays disagree in length");
    let mut advantages = vec![0.0f32; len];
    let mut running = vec![0.0f32; envs];
    for index in (0..len).rev() {
        let copy = index % envs;
        let (next_value, continues) = match next[index] {
            Next::Continues => (values[index + envs], 1.0),
            Next::Terminated => (0.0, 0.0),
            Next::Bootstrap(value) => (value, 0.0),
        };
        let delta = rewards[index] + gamma * next_value - values[index];
        running[copy] = delta + gamma * lambda * continues * running[copy];
        advantages[index] = running[copy];
    }
    let returns = advantages.iter().zip(values).map(|(a, v)| a + v).collect();
    (advantages, returns)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_a_hand_computed_rollout_with_a_termination_and_a_truncation() {
        // Two copies, three steps, γ = 0.5, λ = 0.5 (so γλ = 0.25).
        // Copy 0: continues, terminates, then is cut by the rollout's end (bootstrap 4).
        // Copy 1: truncated by the time limit at t=0 (bootstrap 10), continues, rollout end (bootstrap 0).
        let rewards = [1.0, 2.0, /* t1 */ 3.0, 4.0, /* t2 */ 5.0, 6.0];
        let values = [0.5, 1.0, /* t1 */ 1.5, 2.0, /* t2 */ 2.5, 3.0];
        let next = [
            Next::Continues,
            Next::Bootstrap(10.0),
            Next::Terminated,
            Next::Continues,
            Next::Bootstrap(4.0),
            Next::Bootstrap(0.0),
        ];
        let (adv, ret) = advantages(&rewards, &values, &next, 2, 0.5, 0.5);
        // Copy 0, backwards: δ2 = 5 + 0.5·4 − 2.5 = 4.5, A2 = 4.5.
        //   δ1 = 3 + 0 − 1.5 = 1.5, A1 = 1.5 (terminated: nothing flows back).
        //   δ0 = 1 + 0.5·1.5 − 0.5 = 1.25, A0 = 1.25 + 0.25·1.5 = 1.625.
        // Copy 1: δ2 = 6 + 0 − 3 = 3, A2 = 3. δ1 = 4 + 0.5·3 − 2 = 3.5, A1 = 3.5 + 0.25·3 = 4.25.
        //   δ0 = 2 + 0.5·10 − 1 = 6, A0 = 6 (truncated: the next episode does not flow back).
        assert_eq!(adv, vec![1.625, 6.0, 1.5, 4.25, 4.5, 3.0]);
        assert_eq!(ret, vec![2.125, 7.0, 3.0, 6.25, 7.0, 6.0]);
    }
}
