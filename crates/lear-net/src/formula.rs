//! Deterministic "formula-v1" weights of the parity fixture (fixtures/parity/README.md,
//! "Formula weights"): every state-dict entry is a function of its official key and flat index,
//! so PyTorch and Rust models can be filled identically without shipping weights.
//!
//! [`apply_formula`] fills any burn module BY NAME: it lists the module's tensors with their
//! PyTorch-style paths (BatchNorm `gamma`/`beta` read as `weight`/`bias`), maps each path to the
//! official key with a caller-given function (the inverse of the import remaps, e.g.
//! [`crate::import::evloc_official_key`]), evaluates the formula for that key and shape, and loads
//! the result through burn's store API.

use burn::module::Module;
use burn::store::{BurnToPyTorchAdapter, ModuleSnapshot, PyTorchToBurnAdapter};
use burn::tensor::TensorData;

use crate::error::NetError;

/// FNV-1a, 64 bit, over `bytes`.
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// One full SplitMix64 step (golden-gamma increment, then the finaliser).
pub fn splitmix64(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The kind of a state-dict entry, which decides its formula.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EntryKind {
    /// Conv weight (rank ≥ 2): (2u − 1)·√(6 / fan_in).
    ConvWeight,
    /// Any bias: (2u − 1)·0.1.
    Bias,
    /// BatchNorm weight (rank 1): 1 + 0.1·(2u − 1).
    BnWeight,
    /// BatchNorm running mean: 0.1·(2u − 1).
    RunningMean,
    /// BatchNorm running variance: 0.5 + u.
    RunningVar,
    /// BatchNorm `num_batches_tracked`: 0 (int64 in PyTorch; burn has no such entry).
    NumBatchesTracked,
}

impl EntryKind {
    /// Classifies an official key by its last component and the tensor rank.
    pub fn of(key: &str, rank: usize) -> Result<Self, NetError> {
        let last = key.rsplit('.').next().unwrap_or(key);
        Ok(match last {
            "weight" if rank >= 2 => Self::ConvWeight,
            "weight" => Self::BnWeight,
            "bias" => Self::Bias,
            "running_mean" => Self::RunningMean,
            "running_var" => Self::RunningVar,
            "num_batches_tracked" => Self::NumBatchesTracked,
            other => {
                return Err(NetError::Formula {
                    key: key.into(),
                    reason: format!("unknown entry kind `{other}`"),
                });
            }
        })
    }
}

/// The formula values of the entry `key` (official name; for aliases the first key in state-dict
/// order, e.g. `norm3` not `downsample.1`) with PyTorch `shape`, flat row-major, rounded once to f32.
pub fn formula_values(key: &str, shape: &[usize]) -> Result<Vec<f32>, NetError> {
    let kind = EntryKind::of(key, shape.len())?;
    let n: usize = shape.iter().product();
    let fan_in: usize = shape.iter().skip(1).product();
    let hash = fnv1a64(key.as_bytes());
    let values = (0..n as u64)
        .map(|i| {
            let u = (splitmix64(hash ^ i) >> 40) as f64 / 16_777_216.0;
            let v = match kind {
                EntryKind::ConvWeight => (2.0 * u - 1.0) * (6.0 / fan_in as f64).sqrt(),
                EntryKind::Bias => (2.0 * u - 1.0) * 0.1,
                EntryKind::BnWeight => 1.0 + 0.1 * (2.0 * u - 1.0),
                EntryKind::RunningMean => 0.1 * (2.0 * u - 1.0),
                EntryKind::RunningVar => 0.5 + u,
                EntryKind::NumBatchesTracked => 0.0,
            };
            v as f32
        })
        .collect();
    Ok(values)
}

/// Official state-dict keys with their PyTorch shapes, in a module's order.
pub type OfficialKeys = Vec<(String, Vec<usize>)>;

/// Fills every float tensor of `model` (parameters and BatchNorm running statistics) with the
/// formula weights, looked up BY NAME: `official_key` maps a module path in PyTorch naming
/// (`cnet.norm1.weight`, `update_block.mask.conv1.weight`) to the official state-dict key
/// (`cnet.norm1.weight`, `update_block.mask.0.weight`). Returns the official keys used, in the
/// module's order, with their shapes.
///
/// Errors if a key has an unknown kind or a tensor could not be applied.
pub fn apply_formula<M: Module>(
    model: M,
    official_key: &dyn Fn(&str) -> String,
) -> Result<(M, OfficialKeys), NetError> {
    let mut model = model;
    let snapshots = model.collect(None, Some(Box::new(BurnToPyTorchAdapter)), true);
    let mut tensors = Vec::with_capacity(snapshots.len());
    let mut keys = Vec::with_capacity(snapshots.len());
    for snap in snapshots {
        let shape = snap.shape.to_vec();
        let key = official_key(&snap.name);
        let values = formula_values(&key, &shape)?;
        tensors.push(burn::store::bridge::from_data(
            TensorData::new(values, shape.clone()),
            snap.name.clone(),
            None,
        ));
        keys.push((key, shape));
    }
    let result = model.apply(tensors, None, Some(Box::new(PyTorchToBurnAdapter)), true);
    if !result.errors.is_empty() || !result.missing.is_empty() || !result.unused.is_empty() {
        return Err(NetError::Formula {
            key: "<model>".into(),
            reason: format!("{result}"),
        });
    }
    Ok((model, keys))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn worked_examples_of_the_fixture_readme() {
        assert_eq!(fnv1a64(b"fnet_event.conv1.weight"), 0x757d_1e3d_fa8f_cd7a);
        let w = formula_values("fnet_event.conv1.weight", &[64, 2, 7, 7]).unwrap();
        assert_eq!(w[0].to_bits(), 0xbdd0_78dd);
        assert_eq!(w[1].to_bits(), 0x3c89_d41a);
        assert_eq!(w[2].to_bits(), 0xbe17_c20a);
        assert_eq!(fnv1a64(b"cnet.norm1.weight"), 0x6f7f_236f_d62f_fb18);
        let g = formula_values("cnet.norm1.weight", &[64]).unwrap();
        assert_eq!(
            [g[0].to_bits(), g[1].to_bits(), g[2].to_bits()],
            [0x3f67_79ce, 0x3f8b_e84c, 0x3f68_10ae]
        );
        let v = formula_values("cnet.norm1.running_var", &[64]).unwrap();
        assert_eq!(
            [v[0].to_bits(), v[1].to_bits(), v[2].to_bits()],
            [0x3f4b_74c4, 0x3fb3_4f58, 0x3fba_5e58]
        );
    }

    #[test]
    fn unknown_kinds_are_errors() {
        let err = formula_values("a.gamma", &[3]).unwrap_err().to_string();
        assert!(err.contains("a.gamma"), "{err}");
    }
}
