//! Helpers for the parity tests against `shared/fixtures/parity` (its README: formula weights,
//! tensor names, tolerances). Shared by the EVLoc and LEAR parity tests.
#![allow(dead_code)] // each test binary uses a different subset

use std::collections::HashMap;
use std::path::PathBuf;

use burn::module::Module;
use burn::store::{BurnToPyTorchAdapter, ModuleSnapshot};
use burn::tensor::{Device, Tensor, TensorData};

/// The device the parity tests run on: Flex by default; LibTorch on the CPU when the crate is
/// built with `tch` and `LEAR_TEST_DEVICE=tch` (or when Flex is not built at all).
pub fn device() -> Device {
    #[cfg(feature = "tch")]
    if std::env::var("LEAR_TEST_DEVICE").as_deref() == Ok("tch") || cfg!(not(feature = "flex")) {
        #[allow(deprecated)] // burn-tch is deprecated in 0.22 but is our GPU path
        return Device::libtorch();
    }
    #[cfg(feature = "flex")]
    return Device::flex();
    #[cfg(not(feature = "flex"))]
    unreachable!("lear-net needs the `flex` or the `tch` feature")
}

/// The fixture folder: `$LEAR_PARITY_FIXTURE`, else `shared/fixtures/parity` beside the repository.
pub fn fixture_dir() -> PathBuf {
    std::env::var_os("LEAR_PARITY_FIXTURE")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/fixtures/parity")))
}

/// A file of the fixture folder; panics with a hint when it is missing (never skips).
pub fn fixture_path(name: &str) -> PathBuf {
    let path = fixture_dir().join(name);
    assert!(
        path.is_file(),
        "missing parity fixture {} (set LEAR_PARITY_FIXTURE to the folder holding evloc.safetensors, lear.safetensors, …)",
        path.display()
    );
    path
}

/// The named float32 tensors and the metadata of a fixture `.safetensors` file.
pub struct Fixture {
    /// File name, for messages.
    pub name: String,
    tensors: HashMap<String, (Vec<usize>, Vec<f32>)>,
    metadata: HashMap<String, String>,
}

impl Fixture {
    /// Reads `name` from the fixture folder.
    pub fn load(name: &str) -> Self {
        let path = fixture_path(name);
        let bytes = std::fs::read(&path).unwrap_or_else(|e| panic!("reading {}: {e}", path.display()));
        let st = safetensors::SafeTensors::deserialize(&bytes).unwrap_or_else(|e| panic!("parsing {}: {e}", path.display()));
        let (_, meta) = safetensors::SafeTensors::read_metadata(&bytes).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let metadata = meta.metadata().clone().unwrap_or_default();
        let mut tensors = HashMap::new();
        for (tname, view) in st.tensors() {
            assert_eq!(view.dtype(), safetensors::Dtype::F32, "{name}: tensor {tname} is not float32");
            let values = view.data().chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect();
            tensors.insert(tname, (view.shape().to_vec(), values));
        }
        Self { name: name.to_string(), tensors, metadata }
    }

    /// A metadata value parsed as an integer (e.g. `H`, `W`, `iters`).
    pub fn meta_usize(&self, key: &str) -> usize {
        let v = self.metadata.get(key).unwrap_or_else(|| panic!("{}: metadata `{key}` missing", self.name));
        v.parse().unwrap_or_else(|e| panic!("{}: metadata `{key}` = {v:?}: {e}", self.name))
    }

    /// Whether the fixture holds `tensor`.
    pub fn has(&self, tensor: &str) -> bool {
        self.tensors.contains_key(tensor)
    }

    /// The raw values and shape of `tensor`.
    pub fn raw(&self, tensor: &str) -> (&[usize], &[f32]) {
        let (shape, values) = self.tensors.get(tensor).unwrap_or_else(|| panic!("{}: tensor `{tensor}` missing", self.name));
        (shape, values)
    }

    /// `tensor` as a burn tensor on `device`.
    pub fn tensor<const D: usize>(&self, tensor: &str, device: &Device) -> Tensor<D> {
        let (shape, values) = self.raw(tensor);
        assert_eq!(shape.len(), D, "{}: tensor `{tensor}` has rank {}", self.name, shape.len());
        Tensor::from_data(TensorData::new(values.to_vec(), shape.to_vec()), device)
    }

    /// Checks `actual` against the fixture tensor `tensor`: same shape, max |a − b| ≤ atol.
    /// Returns the max difference (also printed, so `--nocapture` shows the margins).
    #[track_caller]
    pub fn check<const D: usize>(&self, tensor: &str, actual: Tensor<D>, atol: f32) -> f32 {
        let (shape, expected) = self.raw(tensor);
        assert_eq!(actual.dims().as_slice(), shape, "{}: `{tensor}` shape", self.name);
        let actual: Vec<f32> = actual.into_data().try_into_vec_as().expect("float tensor");
        let mut worst = (0usize, 0f32);
        for (i, (a, b)) in actual.iter().zip(expected).enumerate() {
            let d = (a - b).abs();
            if d > worst.1 || d.is_nan() {
                worst = (i, d);
            }
        }
        let (i, d) = worst;
        println!("{:<24} max |diff| {:.3e} (atol {:.1e})", tensor, d, atol);
        assert!(d <= atol, "{}: `{tensor}` element {i}: ours {} vs fixture {} (|diff| {d:e} > atol {atol:e})", self.name, actual[i], expected[i]);
        d
    }

    /// max |x| of a fixture tensor (for blanket relative tolerances).
    pub fn max_abs(&self, tensor: &str) -> f32 {
        self.raw(tensor).1.iter().fold(0.0, |m, v| m.max(v.abs()))
    }
}

/// One line of `state_dict_keys_*.txt`.
#[derive(Debug, Clone)]
pub struct KeyLine {
    /// Official key (no `module.`).
    pub key: String,
    /// PyTorch shape.
    pub shape: Vec<usize>,
    /// Entry kind (`conv_weight`, `bias`, `bn_weight`, …).
    pub kind: String,
    /// float64 sum of the float32 formula values.
    pub sum: f64,
    /// The key this one aliases, if any.
    pub alias_of: Option<String>,
}

/// Reads a `state_dict_keys_*.txt` file of the fixture folder.
pub fn read_key_list(name: &str) -> Vec<KeyLine> {
    let path = fixture_path(name);
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("reading {}: {e}", path.display()));
    text.lines()
        .enumerate()
        .filter(|(_, l)| !l.starts_with('#') && !l.trim().is_empty())
        .map(|(n, line)| {
            let cols: Vec<&str> = line.split('\t').collect();
            assert!(cols.len() >= 6, "{}:{}: expected ≥ 6 tab-separated columns", path.display(), n + 1);
            let shape = cols[1].trim_matches(|c| c == '[' || c == ']').split(',').filter(|s| !s.trim().is_empty())
                .map(|s| s.trim().parse().unwrap_or_else(|e| panic!("{}:{}: shape: {e}", path.display(), n + 1)))
                .collect();
            let sum = cols[5].parse().unwrap_or_else(|e| panic!("{}:{}: sum: {e}", path.display(), n + 1));
            let alias_of = cols.get(6).and_then(|c| c.strip_prefix("alias_of=")).map(str::to_string);
            KeyLine { key: cols[0].to_string(), shape, kind: cols[3].to_string(), sum, alias_of }
        })
        .collect()
}

/// Every float tensor of `model` by official key (`official_key` maps our PyTorch-named path),
/// as (shape, values).
pub fn tensors_by_official_key<M: Module>(model: &M, official_key: &dyn Fn(&str) -> String) -> HashMap<String, (Vec<usize>, Vec<f32>)> {
    model
        .collect(None, Some(Box::new(BurnToPyTorchAdapter)), true)
        .into_iter()
        .map(|snap| {
            let key = official_key(&snap.name);
            let shape = snap.shape.to_vec();
            let data = burn::store::bridge::into_data(snap).expect("tensor data");
            (key, (shape, data.try_into_vec_as::<f32>().expect("float tensor")))
        })
        .collect()
}

/// Checks the formula weights of `model` against a key list: every non-alias key except
/// `num_batches_tracked` is in the model with its shape, nothing else is, and each float64 sum
/// agrees to a relative 1e-9 (README: summation order differs).
pub fn check_formula_sums<M: Module>(model: &M, official_key: &dyn Fn(&str) -> String, key_list: &str) {
    let ours = tensors_by_official_key(model, official_key);
    let lines = read_key_list(key_list);
    let mut expected_keys = 0;
    for line in &lines {
        if line.alias_of.is_some() || line.kind == "num_batches_tracked" {
            continue;
        }
        expected_keys += 1;
        let (shape, values) = ours.get(&line.key).unwrap_or_else(|| panic!("{key_list}: key `{}` has no model tensor", line.key));
        assert_eq!(shape, &line.shape, "{key_list}: `{}` shape", line.key);
        let sum: f64 = values.iter().map(|&v| f64::from(v)).sum();
        assert!((sum - line.sum).abs() <= 1e-9 * line.sum.abs() + 1e-12, "{key_list}: `{}` sum {sum:.12e} vs {:.12e}", line.key, line.sum);
    }
    assert_eq!(ours.len(), expected_keys, "{key_list}: the model has tensors the key list does not: {:?}",
        ours.keys().filter(|k| !lines.iter().any(|l| &l.key == *k)).collect::<Vec<_>>());
}
