//! Comparing two training runs: their weights by value and their metrics without the timing
//! columns. Shared by lear-train's resume test and lear-cli's SIGKILL test (`#[path]`-included).

use std::path::Path;

use burn::module::{Module, ModuleVisitor, Param};
use burn::tensor::Tensor;

/// Every float parameter's values, in visiting order.
pub fn weights<M: Module>(model: &M) -> Vec<Vec<f32>> {
    struct Collect(Vec<Vec<f32>>);
    impl ModuleVisitor for Collect {
        fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
            self.0.push(param.val().into_data().try_into_vec_as::<f32>().unwrap());
        }
    }
    let mut c = Collect(Vec::new());
    model.visit(&mut c);
    c.0
}

/// The metrics rows without the timing columns (forward_ms, backward_ms, optim_ms).
pub fn metrics_without_times(path: &Path) -> Vec<String> {
    std::fs::read_to_string(path).unwrap().lines().map(|l| l.split(',').enumerate().filter(|(i, _)| !(8..=10).contains(i)).map(|(_, v)| v).collect::<Vec<_>>().join(",")).collect()
}
