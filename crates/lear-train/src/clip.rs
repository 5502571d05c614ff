//! Global gradient-norm clipping, `torch.nn.utils.clip_grad_norm_(params, max_norm)`
//! (lear-reference.md §10). burn's `GradientClipping::Norm` clips each parameter on its own,
//! which is not the official behaviour (style.md §3).

use burn::module::{Module, ModuleVisitor, Param};
use burn::optim::GradientsParams;
use burn::tensor::Tensor;

/// Scales every gradient of `model` in `grads` by min(1, max_norm / (‖g‖ + 1e-6)), where ‖g‖
/// is the L2 norm of all gradients together, as PyTorch does. Returns ‖g‖ before clipping
/// (0 when there is no gradient).
pub fn clip_grad_norm<M: Module>(model: &M, grads: &mut GradientsParams, max_norm: f64) -> f64 {
    struct SumSquares<'a>(&'a GradientsParams, Option<Tensor<1>>);
    impl ModuleVisitor for SumSquares<'_> {
        fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
            if let Some(g) = self.0.get::<D>(param.id) {
                let s = g.square().sum();
                self.1 = Some(match self.1.take() {
                    Some(acc) => acc + s,
                    None => s,
                });
            }
        }
    }
    struct Scale<'a>(&'a mut GradientsParams, f32);
    impl ModuleVisitor for Scale<'_> {
        fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
            if let Some(g) = self.0.remove::<D>(param.id) {
                self.0.register::<D>(param.id, g * self.1);
            }
        }
    }
    let mut sum = SumSquares(grads, None);
    model.visit(&mut sum);
    let Some(total) = sum.1 else { return 0.0 };
    let norm = f64::from(total.sqrt().into_scalar::<f32>());
    let factor = max_norm / (norm + 1e-6);
    if factor < 1.0 {
        model.visit(&mut Scale(grads, factor as f32));
    }
    norm
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::nn::{Linear, LinearConfig};
    use burn::tensor::{Device, TensorData};

    fn setup() -> (Linear, GradientsParams, Vec<f32>) {
        let device = Device::flex().autodiff();
        let layer = LinearConfig::new(3, 2).init(&device);
        let x = Tensor::<2>::from_data(TensorData::new(vec![1.0f32, -2.0, 3.0, 0.5, 4.0, -1.0], [2, 3]), &device);
        let loss = (layer.forward(x) * 3.0).sum();
        let grads = GradientsParams::from_grads(loss.backward(), &layer);
        let mut all = Vec::new();
        all.extend(grads.get::<2>(layer.weight.id).unwrap().into_data().try_into_vec_as::<f32>().unwrap());
        all.extend(grads.get::<1>(layer.bias.as_ref().unwrap().id).unwrap().into_data().try_into_vec_as::<f32>().unwrap());
        (layer, grads, all)
    }

    /// The norm is that of all gradients together, and every gradient is scaled by one factor.
    #[test]
    fn clips_by_the_global_norm() {
        let (layer, mut grads, before) = setup();
        let norm = before.iter().map(|g| f64::from(*g).powi(2)).sum::<f64>().sqrt();
        let got = clip_grad_norm(&layer, &mut grads, 1.0);
        assert!((got - norm).abs() < 1e-5 * norm, "{got} vs {norm}");
        let mut after = grads.get::<2>(layer.weight.id).unwrap().into_data().try_into_vec_as::<f32>().unwrap();
        after.extend(grads.get::<1>(layer.bias.as_ref().unwrap().id).unwrap().into_data().try_into_vec_as::<f32>().unwrap());
        let factor = 1.0 / (norm + 1e-6);
        for (a, b) in after.iter().zip(&before) {
            assert!((f64::from(*a) - f64::from(*b) * factor).abs() < 1e-6, "{a} vs {b}·{factor}");
        }
        let new_norm = after.iter().map(|g| f64::from(*g).powi(2)).sum::<f64>().sqrt();
        assert!((new_norm - 1.0).abs() < 1e-5, "{new_norm}");
    }

    #[test]
    fn leaves_small_gradients_alone() {
        let (layer, mut grads, before) = setup();
        clip_grad_norm(&layer, &mut grads, 1e6);
        let after = grads.get::<2>(layer.weight.id).unwrap().into_data().try_into_vec_as::<f32>().unwrap();
        assert_eq!(&after[..], &before[..6]);
    }
}
