//! Tanh MLPs on plain `f32` rows, without libtorch: the forward pass, the parameter gradient,
//! and Adam, over the [`LayerSlot`]s of a flat parameter vector, with matrixmultiply's GEMM.
//!
//! For networks this small, libtorch's dispatch of many small ops costs more than the
//! arithmetic. [`crate::fused`] (PPO) and [`crate::gail::host`] (the discriminator) build on
//! these; their tests check them against libtorch. All buffers are row-major, one row per sample.

use crate::nets::LayerSlot;

/// An MLP's forward pass over `rows` inputs: each layer's output, tanh applied but to the last.
pub(crate) struct MlpTrace<'a> {
    pub input: &'a [f32],
    pub outputs: Vec<Vec<f32>>,
}

impl MlpTrace<'_> {
    pub fn output(&self) -> &[f32] {
        self.outputs.last().expect("an MLP has at least one layer")
    }

    pub fn input_of(&self, layer: usize) -> &[f32] {
        if layer == 0 {
            self.input
        } else {
            &self.outputs[layer - 1]
        }
    }

    pub fn rows(&self, slots: &[LayerSlot]) -> usize {
        self.input.len() / slots[0].inputs as usize
    }
}

pub(crate) fn weight<'p>(slot: &LayerSlot, params: &'p [f32]) -> &'p [f32] {
    &params[slot.offset as usize..][..(slot.inputs * slot.outputs) as usize]
}

fn bias<'p>(slot: &LayerSlot, params: &'p [f32]) -> &'p [f32] {
    &params[(slot.offset + slot.inputs * slot.outputs) as usize..][..slot.outputs as usize]
}

pub(crate) fn forward<'a>(slots: &[LayerSlot], params: &[f32], input: &'a [f32], rows: usize) -> MlpTrace<'a> {
    let mut trace = MlpTrace { input, outputs: Vec::with_capacity(slots.len()) };
    for (i, slot) in slots.iter().enumerate() {
        let (inputs, outputs) = (slot.inputs as usize, slot.outputs as usize);
        // y = b + x·Wᵀ, with W [out, in] row-major, so Wᵀ has strides (1, in).
        let mut y: Vec<f32> = bias(slot, params).repeat(rows);
        let x = trace.input_of(i);
        gemm(
            rows,
            inputs,
            outputs,
            Strided(x, inputs, 1),
            Strided(weight(slot, params), 1, inputs),
            (&mut y, outputs),
            1.0,
        );
        if i + 1 < slots.len() {
            y.iter_mut().for_each(|v| *v = tanh(*v));
        }
        trace.outputs.push(y);
    }
    trace
}

/// The parameter gradient of `Σ d_output · output + Σᵢ injected[i] · hidden outputᵢ` into the
/// slots' places in `grad`, which starts at the first slot's offset; added to what is there when
/// `accumulate`, else written over it: `dW = dᵀ·x`, `db = Σ d`, then
/// `d ← (d·W + injected)·tanh'` for the layer below. `injected` is empty or holds one buffer per
/// hidden layer.
pub(crate) fn backward(
    slots: &[LayerSlot],
    params: &[f32],
    grad: &mut [f32],
    trace: &MlpTrace<'_>,
    d_output: Vec<f32>,
    injected: &[Vec<f32>],
    accumulate: bool,
) {
    assert!(injected.is_empty() || injected.len() + 1 == slots.len(), "one injection per hidden layer");
    let mut d = d_output;
    let rows = trace.rows(slots);
    let beta = if accumulate { 1.0 } else { 0.0 };
    let base = slots[0].offset as usize;
    for i in (0..slots.len()).rev() {
        let slot = &slots[i];
        let (inputs, outputs) = (slot.inputs as usize, slot.outputs as usize);
        let below = trace.input_of(i);
        let offset = slot.offset as usize - base;
        let weight_grad = &mut grad[offset..][..inputs * outputs];
        gemm(outputs, rows, inputs, Strided(&d, 1, outputs), Strided(below, inputs, 1), (weight_grad, inputs), beta);
        let bias_grad = &mut grad[(offset + inputs * outputs)..][..outputs];
        if !accumulate {
            bias_grad.fill(0.0);
        }
        for row in d.chunks_exact(outputs) {
            bias_grad.iter_mut().zip(row).for_each(|(b, g)| *b += g);
        }
        if i > 0 {
            let mut below_d = match injected.get(i - 1) {
                Some(extra) => extra.clone(),
                None => vec![0.0f32; rows * inputs],
            };
            let w = Strided(weight(slot, params), inputs, 1);
            gemm(rows, outputs, inputs, Strided(&d, outputs, 1), w, (&mut below_d, inputs), 1.0);
            below_d.iter_mut().zip(below).for_each(|(g, &h)| *g *= 1.0 - h * h);
            d = below_d;
        }
    }
}

/// Adam's constants and the step's learning rate.
#[derive(Debug, Clone, Copy)]
pub struct AdamSettings {
    pub learning_rate: f64,
    pub beta1: f64,
    pub beta2: f64,
    pub epsilon: f64,
}

/// The parameters and Adam's state, in the flat tensor's order.
pub struct OptimizerState<'a> {
    pub params: &'a mut [f32],
    pub first_moment: &'a mut [f32],
    pub second_moment: &'a mut [f32],
    pub steps: &'a mut u64,
}

/// One step of [`crate::adam::Adam`]'s arithmetic on `state`, from `grad` scaled by `scale`.
pub(crate) fn adam_step(state: &mut OptimizerState<'_>, grad: &[f32], scale: f32, s: &AdamSettings) {
    *state.steps += 1;
    let bias_correction1 = 1.0 - s.beta1.powi(*state.steps as i32);
    let bias_correction2_sqrt = (1.0 - s.beta2.powi(*state.steps as i32)).sqrt();
    let (b1, b2, eps) = ((1.0 - s.beta1) as f32, (1.0 - s.beta2) as f32, s.epsilon as f32);
    let (step_size, bc2) = ((s.learning_rate / bias_correction1) as f32, bias_correction2_sqrt as f32);
    for (((p, g), m), v) in
        state.params.iter_mut().zip(grad).zip(state.first_moment.iter_mut()).zip(state.second_moment.iter_mut())
    {
        let g = g * scale;
        *m += b1 * (g - *m);
        *v += b2 * (g * g - *v);
        *p -= *m / ((*v).sqrt() / bc2 + eps) * step_size;
    }
}

/// A matrix in a slice: (data, row stride, column stride).
pub(crate) struct Strided<'a>(pub &'a [f32], pub usize, pub usize);

/// `c ← a·b + beta·c` for `a` `[m, k]`, `b` `[k, n]` and a row-major `c` `[m, n]` (given with
/// its row stride).
pub(crate) fn gemm(m: usize, k: usize, n: usize, a: Strided<'_>, b: Strided<'_>, c: (&mut [f32], usize), beta: f32) {
    let last = |rows: usize, cols: usize, rs: usize, cs: usize| (rows - 1) * rs + (cols - 1) * cs;
    assert!(m > 0 && k > 0 && n > 0, "empty matrix product");
    assert!(last(m, k, a.1, a.2) < a.0.len() && last(k, n, b.1, b.2) < b.0.len(), "a factor is out of its slice");
    assert!(last(m, n, c.1, 1) < c.0.len(), "the product is out of its slice");
    // SAFETY: the asserts above keep every strided index of the three matrices in bounds, and
    // `c` is borrowed mutably, so it aliases neither factor.
    unsafe {
        matrixmultiply::sgemm(
            m,
            k,
            n,
            1.0,
            a.0.as_ptr(),
            a.1 as isize,
            a.2 as isize,
            b.0.as_ptr(),
            b.1 as isize,
            b.2 as isize,
            beta,
            c.0.as_mut_ptr(),
            c.1 as isize,
            1,
        );
    }
}

/// `tanh` as a rational function (Eigen's `ptanh` for floats), branch-free so it vectorizes;
/// within 5e-7 of `tanh` everywhere (the test below).
#[inline]
pub(crate) fn tanh(x: f32) -> f32 {
    const CLAMP: f32 = 7.905_311;
    let x = x.clamp(-CLAMP, CLAMP);
    let x2 = x * x;
    let p = x2
        * (x2
            * (x2 * (x2 * (x2 * (x2 * -2.760_768_5e-16 + 2.000_188e-13) + -8.604_672e-11) + 5.122_297e-8)
                + 1.485_722_4e-5)
            + 6.372_619_3e-4)
        + 4.893_524_6e-3;
    let q = x2 * (x2 * (x2 * 1.198_258_4e-6 + 1.185_347_1e-4) + 2.268_434_6e-3) + 4.893_525e-3;
    x * p / q
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_rational_tanh_is_within_a_few_ulp() {
        let worst = (-200_000..=200_000)
            .map(|i| i as f32 * 1e-4)
            .map(|x| (f64::from(tanh(x)) - f64::from(x).tanh()).abs())
            .fold(0.0, f64::max);
        assert!(worst < 5e-7, "max error {worst}");
        assert_eq!((tanh(100.0), tanh(-100.0)), (1.0, -1.0));
    }

    #[test]
    fn gemm_follows_the_strides() {
        // a = [[1, 2], [3, 4]] row-major; b = aᵀ through the strides.
        let a = [1.0f32, 2.0, 3.0, 4.0];
        let mut c = [1.0f32; 4];
        gemm(2, 2, 2, Strided(&a, 2, 1), Strided(&a, 1, 2), (&mut c, 2), 1.0);
        assert_eq!(c, [6.0, 12.0, 12.0, 26.0]);
    }
}
