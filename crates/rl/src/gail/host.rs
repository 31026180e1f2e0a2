//! D's steps and its reward on the CPU without libtorch: the Eq. 3 loss, the gradient penalty
//! and Adam of [`super::Discriminator::step`], on the kernels of [`crate::host_mlp`]. It rounds
//! differently from libtorch; the tests check it against libtorch's autograd.

use crate::host_mlp::{adam_step, backward, forward, gemm, weight, AdamSettings, OptimizerState, Strided};
use crate::nets::LayerSlot;

/// What one step reports: [`super::StepFigures`] as numbers.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StepValues {
    pub loss: f64,
    pub gradient_penalty: f64,
    pub agent_accuracy: f64,
    pub demo_accuracy: f64,
}

/// One discriminator step's inputs, as rows of D's scaled input.
pub struct StepRows<'a> {
    pub agent: &'a [f32],
    pub demo: &'a [f32],
    /// One weight per demonstration row.
    pub demo_weights: &'a [f32],
    /// The gradient penalty's points x̂, when it is on.
    pub between: Option<&'a [f32]>,
}

/// The gradient penalty's points `x̂ = m·demo + (1 − m)·agent`, row by row, for rows of `width`
/// and one mixing fraction `m` per row (as many rows as fractions are used).
pub fn between_rows(agent: &[f32], demo: &[f32], mix: &[f32], width: usize) -> Vec<f32> {
    let rows = agent.chunks_exact(width).zip(demo.chunks_exact(width)).zip(mix);
    rows.flat_map(|((a, d), &m)| a.iter().zip(d).map(move |(a, d)| m * d + (1.0 - m) * a)).collect()
}

/// `log σ(x)`, without overflow at any `x`.
fn log_sigmoid(x: f32) -> f32 {
    x.min(0.0) - (-x.abs()).exp().ln_1p()
}

fn sigmoid(x: f32) -> f32 {
    if x >= 0.0 {
        1.0 / (1.0 + (-x).exp())
    } else {
        x.exp() / (1.0 + x.exp())
    }
}

/// `log(1 + eˣ)`, without overflow at any `x`: GAIL's reward is `softplus(−logit)`.
pub fn softplus(x: f32) -> f32 {
    x.max(0.0) + (-x.abs()).exp().ln_1p()
}

/// The logits of `rows` of D's scaled input.
pub fn logits(slots: &[LayerSlot], params: &[f32], rows: &[f32]) -> Vec<f32> {
    let n = rows.len() / slots[0].inputs as usize;
    if n == 0 {
        return vec![];
    }
    forward(slots, params, rows, n).outputs.pop().expect("an MLP has at least one layer")
}

/// The negated Eq. 3 objective `−mean_agent log σ(l) − mean_demo w·log σ(−l)`, with its
/// gradient in each logit written into `d_logits` (agent rows first).
fn eq3_loss(agent: &[f32], demo: &[f32], weights: &[f32], d_logits: &mut [f32]) -> f64 {
    let (na, nd) = (agent.len() as f32, demo.len() as f32);
    let (d_agent, d_demo) = d_logits.split_at_mut(agent.len());
    let mut agent_term = 0.0f64;
    for (&l, d) in agent.iter().zip(d_agent) {
        agent_term += f64::from(log_sigmoid(l));
        *d = -sigmoid(-l) / na;
    }
    let mut demo_term = 0.0f64;
    for ((&l, &w), d) in demo.iter().zip(weights).zip(d_demo) {
        demo_term += f64::from(w * log_sigmoid(-l));
        *d = w * sigmoid(l) / nd;
    }
    -(agent_term / f64::from(na) + demo_term / f64::from(nd))
}

/// `λ·mean((‖∇ₓ logit(x̂)‖ − 1)²)` over the rows `between`, with its gradient in the parameters
/// added into `grad`. With `δᵢ` = ∂logit/∂(layer i's pre-activation) and `uᵢ = δᵢ₊₁·Wᵢ₊₁` =
/// ∂logit/∂aᵢ, the input gradient is `g = δ₀·W₀`, where `δᵢ = uᵢ ⊙ (1 − aᵢ²)`. Its adjoint runs
/// back up that chain, giving each `Wᵢ₊₁` a term and each hidden output `aᵢ` an adjoint, which
/// the forward pass's own backward then carries down to every weight and bias.
fn gradient_penalty(slots: &[LayerSlot], params: &[f32], between: &[f32], lambda: f32, grad: &mut [f32]) -> f64 {
    assert_eq!(slots[0].offset, 0, "D's parameters are its layers alone");
    let last = slots.len() - 1;
    assert_eq!(slots[last].outputs, 1, "D has one logit");
    let d0 = slots[0].inputs as usize;
    let n = between.len() / d0;
    let trace = forward(slots, params, between, n);
    let width = |i: usize| slots[i].outputs as usize;

    let mut deltas: Vec<Vec<f32>> = vec![vec![]; slots.len()];
    let mut us: Vec<Vec<f32>> = vec![vec![]; last];
    deltas[last] = vec![1.0; n];
    for i in (0..last).rev() {
        let mut u = vec![0.0f32; n * width(i)];
        let w = Strided(weight(&slots[i + 1], params), width(i), 1);
        gemm(n, width(i + 1), width(i), Strided(&deltas[i + 1], width(i + 1), 1), w, (&mut u, width(i)), 0.0);
        deltas[i] = u.iter().zip(&trace.outputs[i]).map(|(u, a)| u * (1.0 - a * a)).collect();
        us[i] = u;
    }
    let mut g = vec![0.0f32; n * d0];
    let w0 = Strided(weight(&slots[0], params), d0, 1);
    gemm(n, width(0), d0, Strided(&deltas[0], width(0), 1), w0, (&mut g, d0), 0.0);

    let mut penalty = 0.0f64;
    let mut g_bar = vec![0.0f32; n * d0];
    for (row, bar) in g.chunks_exact(d0).zip(g_bar.chunks_exact_mut(d0)) {
        let norm = (row.iter().map(|v| v * v).sum::<f32>() + 1e-12).sqrt();
        penalty += f64::from(norm - 1.0).powi(2);
        let coefficient = lambda * 2.0 * (norm - 1.0) / norm / n as f32;
        bar.iter_mut().zip(row).for_each(|(b, v)| *b = coefficient * v);
    }

    // Back through g = δ₀·W₀.
    let w0_grad = &mut grad[slots[0].offset as usize..][..width(0) * d0];
    gemm(width(0), n, d0, Strided(&deltas[0], 1, width(0)), Strided(&g_bar, d0, 1), (w0_grad, d0), 1.0);
    let mut delta_bar = vec![0.0f32; n * width(0)];
    let w0_t = Strided(weight(&slots[0], params), 1, d0);
    gemm(n, d0, width(0), Strided(&g_bar, d0, 1), w0_t, (&mut delta_bar, width(0)), 0.0);
    // Up through δᵢ = uᵢ ⊙ (1 − aᵢ²) and uᵢ = δᵢ₊₁·Wᵢ₊₁.
    let mut injected = Vec::with_capacity(last);
    for i in 0..last {
        let a = &trace.outputs[i];
        let u_bar: Vec<f32> = delta_bar.iter().zip(a).map(|(d, a)| d * (1.0 - a * a)).collect();
        let a_bar: Vec<f32> = delta_bar.iter().zip(&us[i]).zip(a).map(|((d, u), a)| -2.0 * d * u * a).collect();
        let slot = &slots[i + 1];
        let w_grad = &mut grad[slot.offset as usize..][..width(i + 1) * width(i)];
        let deltas_t = Strided(&deltas[i + 1], 1, width(i + 1));
        gemm(width(i + 1), n, width(i), deltas_t, Strided(&u_bar, width(i), 1), (w_grad, width(i)), 1.0);
        if i + 1 < last {
            let mut next = vec![0.0f32; n * width(i + 1)];
            let w_t = Strided(weight(slot, params), 1, width(i));
            gemm(n, width(i), width(i + 1), Strided(&u_bar, width(i), 1), w_t, (&mut next, width(i + 1)), 0.0);
            delta_bar = next;
        }
        injected.push(a_bar);
    }
    if last > 0 {
        backward(slots, params, grad, &trace, vec![0.0; n], &injected, true);
    }
    f64::from(lambda) * penalty / n as f64
}

/// Eq. 3's loss on `rows`, plus the gradient penalty (λ = `lambda`) when `rows.between` is
/// given, with the gradient of their sum written into `grad`.
pub fn loss_and_gradient(
    slots: &[LayerSlot],
    params: &[f32],
    grad: &mut [f32],
    rows: &StepRows<'_>,
    lambda: f32,
) -> StepValues {
    let d0 = slots[0].inputs as usize;
    let (na, nd) = (rows.agent.len() / d0, rows.demo.len() / d0);
    let input = [rows.agent, rows.demo].concat();
    let trace = forward(slots, params, &input, na + nd);
    let (agent_logits, demo_logits) = trace.output().split_at(na);
    let mut d_logits = vec![0.0f32; na + nd];
    let loss = eq3_loss(agent_logits, demo_logits, rows.demo_weights, &mut d_logits);
    let share = |logits: &[f32], hit: fn(f32) -> bool| {
        logits.iter().filter(|&&l| hit(l)).count() as f64 / logits.len().max(1) as f64
    };
    let (agent_accuracy, demo_accuracy) = (share(agent_logits, |l| l > 0.0), share(demo_logits, |l| l < 0.0));
    backward(slots, params, grad, &trace, d_logits, &[], false);
    let gradient_penalty = rows.between.map_or(0.0, |between| gradient_penalty(slots, params, between, lambda, grad));
    StepValues { loss, gradient_penalty, agent_accuracy, demo_accuracy }
}

/// [`loss_and_gradient`], then one Adam step on `state`; `grad` is scratch of the parameters'
/// length.
pub fn step(
    slots: &[LayerSlot],
    state: &mut OptimizerState<'_>,
    grad: &mut [f32],
    rows: &StepRows<'_>,
    lambda: f32,
    adam: &AdamSettings,
) -> StepValues {
    let figures = loss_and_gradient(slots, state.params, grad, rows, lambda);
    adam_step(state, grad, 1.0, adam);
    figures
}
