//! Import of the authors' PyTorch checkpoints (`.pth`) through burn's `PytorchStore`, with the
//! state-dict key mapping of lear-reference.md §2.11.
//!
//! Our field names equal the official ones except for three things, which a [`KeyMapping`]
//! remaps in both directions (official → ours for the import, ours → official for the formula
//! weights, [`crate::formula::apply_formula`]):
//! - the DataParallel prefix `module.` (dropped);
//! - the 1×1 shortcut `downsample = Sequential(conv, norm)`: `downsample.0` is our `downsample`
//!   conv, and `downsample.1` is an alias of `norm3` (the same BatchNorm registered twice;
//!   InstanceNorm has no state), so its entries are expected to be unused;
//! - Sequential heads with a ReLU in between (`update_block.mask.{0,2}` → `mask.conv{1,2}`).
//!
//! BatchNorm `weight`/`bias` become burn's `gamma`/`beta` and `running_mean`/`running_var` load
//! into the running statistics (burn's PyTorch adapter); `num_batches_tracked` has no burn
//! counterpart and is expected to be unused. Any other unused or missing key is an error.

use std::path::Path;

use burn::module::Module;
use burn::store::{ModuleSnapshot, PytorchStore};
use burn::tensor::Device;
use regex::Regex;

use crate::config::NetConfig;
use crate::error::NetError;
use crate::evloc::BackboneEvent;

/// A two-way mapping between official state-dict keys and our module paths.
#[derive(Debug, Clone, Copy)]
pub struct KeyMapping {
    /// Regex replacements turning an official key into our path, applied in order.
    pub to_ours: &'static [(&'static str, &'static str)],
    /// Regex replacements turning our path (PyTorch parameter names) into the official key.
    pub to_official: &'static [(&'static str, &'static str)],
    /// Regexes of official keys (after `to_ours`) that may stay unused: aliases and counters.
    pub allowed_unused: &'static [&'static str],
}

/// The remaps shared by EVLoc and LEAR: the `module.` prefix, the `downsample` Sequential, the
/// BatchNorm aliases and counters, and the update block's mask head.
pub const EVLOC_KEYS: KeyMapping = KeyMapping {
    to_ours: &[
        (r"^module\.", ""),
        (r"\.downsample\.0\.", ".downsample."),
        (r"^update_block\.mask\.0\.", "update_block.mask.conv1."),
        (r"^update_block\.mask\.2\.", "update_block.mask.conv2."),
    ],
    to_official: &[
        (r"\.downsample\.(weight|bias)$", ".downsample.0.$1"),
        (r"^update_block\.mask\.conv1\.", "update_block.mask.0."),
        (r"^update_block\.mask\.conv2\.", "update_block.mask.2."),
    ],
    allowed_unused: &[
        r"\.downsample\.1\.(weight|bias|running_mean|running_var|num_batches_tracked)$",
        r"\.num_batches_tracked$",
    ],
};

fn apply_all(patterns: &[(&str, &str)], key: &str) -> String {
    patterns.iter().fold(key.to_string(), |k, (from, to)| {
        // The patterns are compile-time constants, tested below; an invalid one is a bug.
        let re = Regex::new(from).expect("KeyMapping patterns are valid regexes");
        re.replace_all(&k, *to).into_owned()
    })
}

impl KeyMapping {
    /// Our module path (PyTorch parameter names) → the official state-dict key (no `module.`).
    pub fn official_key(&self, path: &str) -> String {
        apply_all(self.to_official, path)
    }

    /// An official key (with or without `module.`) → our module path.
    pub fn our_path(&self, key: &str) -> String {
        apply_all(self.to_ours, key)
    }

    fn is_allowed_unused(&self, key: &str) -> bool {
        self.allowed_unused.iter().any(|p| {
            Regex::new(p)
                .expect("KeyMapping patterns are valid regexes")
                .is_match(key)
        })
    }
}

/// EVLoc's path → official key function, for [`crate::formula::apply_formula`].
pub fn evloc_official_key(path: &str) -> String {
    EVLOC_KEYS.official_key(path)
}

/// What an import loaded and what it left out.
#[derive(Debug, Clone)]
pub struct ImportReport {
    /// Number of tensors loaded into the model.
    pub applied: usize,
    /// Official keys present in the file but expected to be unused (aliases, counters).
    pub ignored: Vec<String>,
}

/// Loads the official checkpoint `path` (a plain or DataParallel state dict, as main.py saves
/// it; tensors on any device) into `model` through `mapping`.
///
/// Errors name the file: unreadable file, shape mismatch, a model tensor missing from the file,
/// or a file key that is neither used nor on the mapping's allow-list.
pub fn import_pytorch<M: Module>(
    model: M,
    path: &Path,
    mapping: &KeyMapping,
) -> Result<(M, ImportReport), NetError> {
    let load_err = |message: String| NetError::Load {
        path: path.to_path_buf(),
        message,
    };
    let mut store = PytorchStore::from_file(path)
        .map_indices_contiguous(false) // our remaps keep the official indices; do not renumber
        .allow_partial(true) // report missing keys ourselves, naming them
        .skip_enum_variants(true);
    for (from, to) in mapping.to_ours {
        store = store.with_key_remapping(*from, *to);
    }
    let mut model = model;
    let result = model
        .load_from(&mut store)
        .map_err(|e| load_err(e.to_string()))?;
    if !result.errors.is_empty() {
        let msgs: Vec<String> = result.errors.iter().map(|e| e.to_string()).collect();
        return Err(load_err(msgs.join("; ")));
    }
    if !result.missing.is_empty() {
        let missing: Vec<&str> = result.missing.iter().map(|(p, _)| p.as_str()).collect();
        return Err(load_err(format!(
            "{} model tensors are not in the file: {}",
            missing.len(),
            missing.join(", ")
        )));
    }
    let (ignored, unexpected): (Vec<String>, Vec<String>) = result
        .unused
        .iter()
        .cloned()
        .partition(|k| mapping.is_allowed_unused(k));
    if !unexpected.is_empty() {
        return Err(load_err(format!(
            "{} keys of the file match no model tensor: {}",
            unexpected.len(),
            unexpected.join(", ")
        )));
    }
    crate::weights::check_finite(&model, path)?;
    Ok((
        model,
        ImportReport {
            applied: result.applied.len(),
            ignored,
        },
    ))
}

/// Imports an official EVLoc checkpoint (`Backbone_Event`, saved by main.py through
/// DataParallel) into a default-config [`BackboneEvent`] on `device`.
pub fn import_evloc(
    path: &Path,
    device: &Device,
) -> Result<(BackboneEvent, ImportReport), NetError> {
    let model = BackboneEvent::new(&NetConfig::default(), device)?;
    import_pytorch(model, path, &EVLOC_KEYS)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mappings_are_inverse_on_the_renamed_keys() {
        let pairs = [
            (
                "module.cnet.layer2.0.downsample.0.weight",
                "cnet.layer2.0.downsample.weight",
            ),
            (
                "module.fnet_event.layer3.0.downsample.0.bias",
                "fnet_event.layer3.0.downsample.bias",
            ),
            (
                "module.update_block.mask.0.weight",
                "update_block.mask.conv1.weight",
            ),
            (
                "module.update_block.mask.2.bias",
                "update_block.mask.conv2.bias",
            ),
            (
                "module.cnet.layer2.0.norm3.running_var",
                "cnet.layer2.0.norm3.running_var",
            ),
            (
                "module.update_block.gru.convq2.weight",
                "update_block.gru.convq2.weight",
            ),
        ];
        for (official, ours) in pairs {
            assert_eq!(EVLOC_KEYS.our_path(official), ours);
            assert_eq!(
                format!("module.{}", EVLOC_KEYS.official_key(ours)),
                official
            );
        }
        assert!(EVLOC_KEYS.is_allowed_unused("cnet.layer2.0.downsample.1.running_mean"));
        assert!(EVLOC_KEYS.is_allowed_unused("cnet.norm1.num_batches_tracked"));
        assert!(!EVLOC_KEYS.is_allowed_unused("cnet.norm1.running_mean"));
    }
}
