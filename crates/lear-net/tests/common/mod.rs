//! Helpers for the parity tests against `fixtures/parity` (its README: formula weights,
//! tensor names; its `tolerances.csv`: the tolerances). Shared by the EVLoc and LEAR parity
//! tests.
#![allow(dead_code)] // each test binary uses a different subset

use std::cell::RefCell;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

use burn::module::Module;
use burn::store::{BurnToPyTorchAdapter, ModuleSnapshot};
use burn::tensor::{Device, Tensor, TensorData};
use lear_net::IterState;

/// The backend the tests run on, fixed by the crate features (there is no backend type in
/// burn 0.22's dispatch API; this is the test-side choice): LibTorch on the CPU when lear-net is
/// built with `tch` (`scripts/build-tch.sh`, `cargo test -p lear-net --no-default-features
/// --features tch`), Flex otherwise. CPU, so that the parity tolerances, measured against
/// PyTorch's float32 CPU run, apply unchanged.
#[cfg(feature = "tch")]
pub fn device() -> Device {
    #[allow(deprecated)] // burn-tch is deprecated in 0.22 but is our LibTorch / CUDA path
    Device::libtorch()
}

/// The backend the tests run on: Flex (the default build; see the `tch` variant above).
#[cfg(not(feature = "tch"))]
pub fn device() -> Device {
    Device::flex()
}

/// The name of [`device`]'s backend, for messages.
pub const BACKEND: &str = if cfg!(feature = "tch") {
    "tch (LibTorch CPU)"
} else {
    "flex"
};

/// The fixture folder: `$LEAR_PARITY_FIXTURE`, else the repository's `fixtures/parity`.
pub fn fixture_dir() -> PathBuf {
    std::env::var_os("LEAR_PARITY_FIXTURE")
        .map(PathBuf::from)
        .unwrap_or_else(shipped_fixture_dir)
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

/// The named float32 tensors and the metadata of a fixture `.safetensors` file, and the
/// comparisons made against them.
///
/// [`Fixture::check`] records a failed comparison and goes on, so that one run prints the
/// max |diff| of every tensor (the margins are the point of a parity run); the test then fails
/// in [`Fixture::assert_all_within_tolerance`], listing every failure (or, should a test forget
/// to call it, when the fixture is dropped).
pub struct Fixture {
    /// File name, for messages.
    pub name: String,
    tensors: HashMap<String, (Vec<usize>, Vec<f32>)>,
    metadata: HashMap<String, String>,
    /// What the following checks compare ("free", "forced", …), for the printed lines.
    stage: RefCell<&'static str>,
    /// Failed checks not yet reported.
    failures: RefCell<Vec<String>>,
}

impl Fixture {
    /// Reads `name` from the fixture folder.
    pub fn load(name: &str) -> Self {
        let path = fixture_path(name);
        let bytes =
            std::fs::read(&path).unwrap_or_else(|e| panic!("reading {}: {e}", path.display()));
        let st = safetensors::SafeTensors::deserialize(&bytes)
            .unwrap_or_else(|e| panic!("parsing {}: {e}", path.display()));
        let (_, meta) = safetensors::SafeTensors::read_metadata(&bytes)
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let metadata = meta.metadata().clone().unwrap_or_default();
        let mut tensors = HashMap::new();
        for (tname, view) in st.tensors() {
            assert_eq!(
                view.dtype(),
                safetensors::Dtype::F32,
                "{name}: tensor {tname} is not float32"
            );
            let values = view
                .data()
                .chunks_exact(4)
                .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                .collect();
            tensors.insert(tname, (view.shape().to_vec(), values));
        }
        Self {
            name: name.to_string(),
            tensors,
            metadata,
            stage: RefCell::new(""),
            failures: RefCell::new(Vec::new()),
        }
    }

    /// A metadata value parsed as an integer (e.g. `H`, `W`, `iters`).
    pub fn meta_usize(&self, key: &str) -> usize {
        let v = self
            .metadata
            .get(key)
            .unwrap_or_else(|| panic!("{}: metadata `{key}` missing", self.name));
        v.parse()
            .unwrap_or_else(|e| panic!("{}: metadata `{key}` = {v:?}: {e}", self.name))
    }

    /// Whether the fixture holds `tensor`.
    pub fn has(&self, tensor: &str) -> bool {
        self.tensors.contains_key(tensor)
    }

    /// The raw values and shape of `tensor`.
    pub fn raw(&self, tensor: &str) -> (&[usize], &[f32]) {
        let (shape, values) = self
            .tensors
            .get(tensor)
            .unwrap_or_else(|| panic!("{}: tensor `{tensor}` missing", self.name));
        (shape, values)
    }

    /// `tensor` as a burn tensor on `device`.
    pub fn tensor<const D: usize>(&self, tensor: &str, device: &Device) -> Tensor<D> {
        let (shape, values) = self.raw(tensor);
        assert_eq!(
            shape.len(),
            D,
            "{}: tensor `{tensor}` has rank {}",
            self.name,
            shape.len()
        );
        Tensor::from_data(TensorData::new(values.to_vec(), shape.to_vec()), device)
    }

    /// Names what the following checks compare (e.g. "free", "forced"), for the printed lines.
    pub fn set_stage(&self, stage: &'static str) {
        *self.stage.borrow_mut() = stage;
    }

    /// Checks `actual` against the fixture tensor `tensor`: same shape (else a panic), and
    /// max |a − b| ≤ atol (else a recorded failure, see [`Fixture`]). Returns the max difference
    /// (also printed, so `--nocapture` shows the margins).
    #[track_caller]
    pub fn check<const D: usize>(&self, tensor: &str, actual: Tensor<D>, atol: f32) -> f32 {
        let (shape, expected) = self.raw(tensor);
        assert_eq!(
            actual.dims().as_slice(),
            shape,
            "{}: `{tensor}` shape",
            self.name
        );
        let actual: Vec<f32> = actual.into_data().try_into_vec_as().expect("float tensor");
        let mut worst = (0usize, 0f32);
        for (i, (a, b)) in actual.iter().zip(expected).enumerate() {
            let d = (a - b).abs();
            if d > worst.1 || d.is_nan() {
                worst = (i, d);
            }
        }
        let (i, d) = worst;
        let stage = *self.stage.borrow();
        let ok = d <= atol;
        println!(
            "[{BACKEND}] {stage:<7} {tensor:<24} max |diff| {d:.3e} (atol {atol:.1e}){}",
            if ok { "" } else { "  FAILED" }
        );
        if !ok {
            self.failures.borrow_mut().push(format!(
                "{stage} `{tensor}` element {i}: ours {} vs fixture {} (|diff| {d:e} > atol {atol:e}) at {}",
                actual[i],
                expected[i],
                std::panic::Location::caller()
            ));
        }
        d
    }

    /// Fails the test if any [`Fixture::check`] so far was out of tolerance, listing them all.
    #[track_caller]
    pub fn assert_all_within_tolerance(&self) {
        let failures = std::mem::take(&mut *self.failures.borrow_mut());
        assert!(
            failures.is_empty(),
            "{} on {BACKEND}: {} tensor(s) out of tolerance:\n  {}",
            self.name,
            failures.len(),
            failures.join("\n  ")
        );
    }

    /// [`Fixture::check`] against a tolerance of the fixture's `tolerances.csv`: compares when
    /// it is a number; for `chaotic` and `none` prints that the comparison is not made and
    /// returns `None`.
    #[track_caller]
    pub fn check_tol<const D: usize>(
        &self,
        tensor: &str,
        actual: Tensor<D>,
        tol: Tol,
    ) -> Option<f32> {
        match tol {
            Tol::Atol(atol) => Some(self.check(tensor, actual, atol)),
            Tol::Chaotic => {
                self.skip(tensor, "chaotic in tolerances.csv");
                None
            }
            Tol::None => {
                self.skip(tensor, "`none` in tolerances.csv");
                None
            }
        }
    }

    /// Prints that `tensor` is not compared at this stage, and why.
    pub fn skip(&self, tensor: &str, why: &str) {
        let stage = *self.stage.borrow();
        println!("[{BACKEND}] {stage:<7} {tensor:<24} not checked ({why})");
    }

    /// max |x| of a fixture tensor (for blanket relative tolerances).
    pub fn max_abs(&self, tensor: &str) -> f32 {
        self.raw(tensor).1.iter().fold(0.0, |m, v| m.max(v.abs()))
    }
}

impl Drop for Fixture {
    /// A test that forgot [`Fixture::assert_all_within_tolerance`] still fails on a recorded
    /// failure (not while already unwinding: that would abort).
    fn drop(&mut self) {
        if !std::thread::panicking() {
            self.assert_all_within_tolerance();
        }
    }
}

/// The fixture's flow state after iteration `k`: `coords1_iter{k}` and `hidden_iter{k}`, the
/// teacher-forcing input of iteration k + 1 (README "Tolerances").
pub fn fixture_iter_state(fx: &Fixture, k: usize, device: &Device) -> IterState {
    IterState {
        coords1: fx.tensor(&format!("coords1_iter{k}"), device),
        net: fx.tensor(&format!("hidden_iter{k}"), device),
    }
}

/// The README's teacher-forced check: for every iteration K = 2..=`iters`, run iteration K with
/// `step` from the fixture's state after K − 1 (`state_after(K − 1)`), and check every tensor
/// `outputs(K, &output)` names against `atol(name)` ([`Fixture::check_tol`]: not compared where
/// that is `chaotic` or `none`). (K = 1 is the same forced and free.)
pub fn check_teacher_forced<S, O>(
    fx: &Fixture,
    iters: usize,
    state_after: impl Fn(usize) -> S,
    step: impl Fn(S) -> O,
    outputs: impl Fn(usize, &O) -> Vec<(String, Tensor<4>)>,
    atol: impl Fn(&str) -> Tol,
) {
    fx.set_stage("forced");
    for k in 2..=iters {
        let out = step(state_after(k - 1));
        for (name, t) in outputs(k, &out) {
            let tol = atol(&name);
            fx.check_tol(&name, t, tol);
        }
    }
}

/// One tolerance of `tolerances.csv`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Tol {
    /// Largest allowed max |ours − fixture|.
    Atol(f32),
    /// `chaotic`: the free-running comparison cannot tell a right implementation from a wrong
    /// one; it is not made (the tensor is compared teacher-forced only).
    Chaotic,
    /// `none`: there is no such comparison for this tensor (e.g. teacher-forced encoders).
    None,
}

impl Tol {
    /// The number, if this is one.
    pub fn atol(self) -> Option<f32> {
        match self {
            Tol::Atol(a) => Some(a),
            Tol::Chaotic | Tol::None => None,
        }
    }
}

/// A fixture folder's `tolerances.csv`: per (arch, tensor), the free-running and the
/// teacher-forced tolerance.
///
/// The format: `#` comment lines and blank lines are skipped (CRLF is accepted); the first other
/// line is the header `arch,tensor,atol_free,atol_forced`; then one row per tensor, `arch` being
/// `evloc` or `lear`, each tolerance a non-negative finite float, `chaotic` or `none`. Anything
/// else panics naming the file, the line and the field.
#[derive(Debug)]
pub struct Tolerances {
    /// The file, for messages.
    pub path: PathBuf,
    /// (arch, tensor) → (free, forced, line number).
    rows: HashMap<(String, String), (Tol, Tol, usize)>,
}

/// The header line of `tolerances.csv`.
pub const TOLERANCES_HEADER: &str = "arch,tensor,atol_free,atol_forced";

impl Tolerances {
    /// Reads `fixture_dir/tolerances.csv`; panics when it is missing or malformed.
    pub fn read(fixture_dir: impl AsRef<Path>) -> Self {
        let path = fixture_dir.as_ref().join("tolerances.csv");
        let text = std::fs::read_to_string(&path).unwrap_or_else(|e| {
            panic!(
                "cannot read {}: {e}; every parity fixture folder needs a tolerances.csv \
                 ({TOLERANCES_HEADER}; see fixtures/parity/README.md)",
                path.display()
            )
        });
        Self::parse(&text, &path)
    }

    /// Parses the text of a `tolerances.csv`; `path` names it in messages.
    pub fn parse(text: &str, path: &Path) -> Self {
        let file = path.display();
        let mut rows: HashMap<(String, String), (Tol, Tol, usize)> = HashMap::new();
        let mut header_seen = false;
        // A byte-order mark (spreadsheet exports) is not part of the header.
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        for (i, line) in text.lines().enumerate() {
            let n = i + 1;
            let line = line.trim_end_matches('\r');
            if line.trim().is_empty() || line.trim_start().starts_with('#') {
                continue;
            }
            let fields: Vec<&str> = line.split(',').map(str::trim).collect();
            if !header_seen {
                assert!(
                    fields.join(",") == TOLERANCES_HEADER,
                    "{file}:{n}: expected the header `{TOLERANCES_HEADER}`, found `{line}`"
                );
                header_seen = true;
                continue;
            }
            assert!(
                fields.len() == 4,
                "{file}:{n}: expected 4 comma-separated fields ({TOLERANCES_HEADER}), found {}: `{line}`",
                fields.len()
            );
            let (arch, tensor) = (fields[0], fields[1]);
            assert!(
                arch == "evloc" || arch == "lear",
                "{file}:{n}: field arch: `{arch}` is neither `evloc` nor `lear`"
            );
            assert!(!tensor.is_empty(), "{file}:{n}: field tensor is empty");
            let free = parse_tol(fields[2], &file, n, "atol_free");
            let forced = parse_tol(fields[3], &file, n, "atol_forced");
            if let Some(&(_, _, first)) = rows.get(&(arch.to_string(), tensor.to_string())) {
                panic!(
                    "{file}:{n}: a second row for {arch} `{tensor}` (the first is line {first})"
                );
            }
            rows.insert((arch.to_string(), tensor.to_string()), (free, forced, n));
        }
        assert!(header_seen, "{file}: no header line `{TOLERANCES_HEADER}`");
        Self {
            path: path.to_path_buf(),
            rows,
        }
    }

    /// (free, forced) for `tensor` of `arch`, or `None` when the file has no row for it.
    pub fn get(&self, arch: &str, tensor: &str) -> Option<(Tol, Tol)> {
        self.rows
            .get(&(arch.to_string(), tensor.to_string()))
            .map(|&(free, forced, _)| (free, forced))
    }

    /// The tensors of `arch` the file has rows for, sorted.
    pub fn tensors(&self, arch: &str) -> Vec<&str> {
        let mut names: Vec<&str> = self
            .rows
            .keys()
            .filter(|(a, _)| a == arch)
            .map(|(_, t)| t.as_str())
            .collect();
        names.sort_unstable();
        names
    }
}

/// One tolerance field: `chaotic`, `none`, or a non-negative finite float.
fn parse_tol(field: &str, file: &impl std::fmt::Display, line: usize, name: &str) -> Tol {
    match field {
        "chaotic" => Tol::Chaotic,
        "none" => Tol::None,
        _ => {
            let v: f32 = field.parse().unwrap_or_else(|e| {
                panic!("{file}:{line}: field {name}: `{field}` is not a float, `chaotic` or `none` ({e})")
            });
            assert!(
                v.is_finite() && v >= 0.0,
                "{file}:{line}: field {name}: `{field}` is not a non-negative finite tolerance"
            );
            Tol::Atol(v)
        }
    }
}

/// The repository's own fixture folder (`fixtures/parity`), whatever `LEAR_PARITY_FIXTURE` says:
/// for the tests of the shipped `tolerances.csv`.
pub fn shipped_fixture_dir() -> PathBuf {
    PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../fixtures/parity"
    ))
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
    let text = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("reading {}: {e}", path.display()));
    text.lines()
        .enumerate()
        .filter(|(_, l)| !l.starts_with('#') && !l.trim().is_empty())
        .map(|(n, line)| {
            let cols: Vec<&str> = line.split('\t').collect();
            assert!(
                cols.len() >= 6,
                "{}:{}: expected ≥ 6 tab-separated columns",
                path.display(),
                n + 1
            );
            let shape = cols[1]
                .trim_matches(|c| c == '[' || c == ']')
                .split(',')
                .filter(|s| !s.trim().is_empty())
                .map(|s| {
                    s.trim()
                        .parse()
                        .unwrap_or_else(|e| panic!("{}:{}: shape: {e}", path.display(), n + 1))
                })
                .collect();
            let sum = cols[5]
                .parse()
                .unwrap_or_else(|e| panic!("{}:{}: sum: {e}", path.display(), n + 1));
            let alias_of = cols
                .get(6)
                .and_then(|c| c.strip_prefix("alias_of="))
                .map(str::to_string);
            KeyLine {
                key: cols[0].to_string(),
                shape,
                kind: cols[3].to_string(),
                sum,
                alias_of,
            }
        })
        .collect()
}

/// Every float tensor of `model` by official key (`official_key` maps our PyTorch-named path),
/// as (shape, values).
pub fn tensors_by_official_key<M: Module>(
    model: &M,
    official_key: &dyn Fn(&str) -> String,
) -> HashMap<String, (Vec<usize>, Vec<f32>)> {
    model
        .collect(None, Some(Box::new(BurnToPyTorchAdapter)), true)
        .into_iter()
        .map(|snap| {
            let key = official_key(&snap.name);
            let shape = snap.shape.to_vec();
            let data = burn::store::bridge::into_data(snap).expect("tensor data");
            (
                key,
                (shape, data.try_into_vec_as::<f32>().expect("float tensor")),
            )
        })
        .collect()
}

/// Checks the formula weights of `model` against a key list: every non-alias key except
/// `num_batches_tracked` is in the model with its shape, nothing else is, and each float64 sum
/// agrees to a relative 1e-9 (README: summation order differs).
pub fn check_formula_sums<M: Module>(
    model: &M,
    official_key: &dyn Fn(&str) -> String,
    key_list: &str,
) {
    let ours = tensors_by_official_key(model, official_key);
    let lines = read_key_list(key_list);
    let mut expected_keys = 0;
    for line in &lines {
        if line.alias_of.is_some() || line.kind == "num_batches_tracked" {
            continue;
        }
        expected_keys += 1;
        let (shape, values) = ours
            .get(&line.key)
            .unwrap_or_else(|| panic!("{key_list}: key `{}` has no model tensor", line.key));
        assert_eq!(shape, &line.shape, "{key_list}: `{}` shape", line.key);
        let sum: f64 = values.iter().map(|&v| f64::from(v)).sum();
        assert!(
            (sum - line.sum).abs() <= 1e-9 * line.sum.abs() + 1e-12,
            "{key_list}: `{}` sum {sum:.12e} vs {:.12e}",
            line.key,
            line.sum
        );
    }
    assert_eq!(
        ours.len(),
        expected_keys,
        "{key_list}: the model has tensors the key list does not: {:?}",
        ours.keys()
            .filter(|k| !lines.iter().any(|l| &l.key == *k))
            .collect::<Vec<_>>()
    );
}
