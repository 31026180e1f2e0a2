//! Policy inference without libtorch: rollouts run a small MLP one observation at a time, where
//! libtorch's per-call dispatch costs more than the arithmetic. The weights are copied from the
//! tch network after each update.

use nalgebra::{DMatrix, DVector};
use tch::{Device, Kind, Tensor};

/// A frozen copy of a tanh MLP: `tanh` after every layer but the last, which is linear.
#[derive(Debug, Clone, PartialEq)]
pub struct MlpSnapshot {
    layers: Vec<(DMatrix<f32>, DVector<f32>)>,
}

/// A tensor's values as `f32`, flattened, on the host.
pub fn to_vec_f32(tensor: &Tensor) -> Vec<f32> {
    let flat = tensor.detach().to_device(Device::Cpu).to_kind(Kind::Float).flatten(0, -1);
    Vec::<f32>::try_from(flat).expect("a float tensor converts to Vec<f32>")
}

impl MlpSnapshot {
    /// Copies `(weight [out, in], bias [out])` pairs, input layer first.
    pub fn from_weights(layers: &[(Tensor, Tensor)]) -> Self {
        let layers = layers
            .iter()
            .map(|(weight, bias)| {
                let (outputs, inputs) = weight.size2().expect("a layer's weight is 2-D");
                // tch stores [out, in] row-major; nalgebra is column-major.
                let weight = DMatrix::from_row_slice(outputs as usize, inputs as usize, &to_vec_f32(weight));
                (weight, DVector::from_vec(to_vec_f32(bias)))
            })
            .collect();
        MlpSnapshot { layers }
    }

    pub fn input_dim(&self) -> usize {
        self.layers.first().map_or(0, |(w, _)| w.ncols())
    }

    pub fn output_dim(&self) -> usize {
        self.layers.last().map_or(0, |(w, _)| w.nrows())
    }

    /// The network's output for one input.
    pub fn forward(&self, input: &[f32]) -> DVector<f32> {
        assert_eq!(input.len(), self.input_dim(), "MLP input has the wrong dimension");
        let mut x = DVector::from_column_slice(input);
        let last = self.layers.len() - 1;
        for (i, (weight, bias)) in self.layers.iter().enumerate() {
            x = weight * x + bias;
            if i < last {
                x.apply(|v| *v = v.tanh());
            }
        }
        x
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::nn::{self, Module};

    #[test]
    fn matches_the_tch_network_it_was_copied_from() {
        tch::manual_seed(7);
        let vs = nn::VarStore::new(Device::Cpu);
        let root = vs.root();
        let l1 = nn::linear(&root / "l1", 17, 64, Default::default());
        let l2 = nn::linear(&root / "l2", 64, 64, Default::default());
        let l3 = nn::linear(&root / "l3", 64, 6, Default::default());
        let weights = |l: &nn::Linear| (l.ws.shallow_clone(), l.bs.as_ref().unwrap().shallow_clone());
        let snapshot = MlpSnapshot::from_weights(&[weights(&l1), weights(&l2), weights(&l3)]);
        assert_eq!((snapshot.input_dim(), snapshot.output_dim()), (17, 6));

        let input = Tensor::randn([17], (Kind::Float, Device::Cpu));
        let expected = tch::no_grad(|| l3.forward(&l2.forward(&l1.forward(&input).tanh()).tanh()));
        let actual = snapshot.forward(&to_vec_f32(&input));
        for (a, e) in actual.iter().zip(to_vec_f32(&expected)) {
            assert!((a - e).abs() < 1e-5, "{a} vs {e}");
        }
    }
}
