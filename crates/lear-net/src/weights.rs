//! Our own weight format for trained and imported models: one burnpack file holding the
//! tensors (with burn's parameter ids, so optimizer state can be resumed) and, as metadata, the
//! architecture name and the [`NetConfig`] it was built with (style.md §3).

use std::path::Path;

use burn::config::config_to_json;
use burn::module::Module;
use burn::store::burn_pack::Reader;
use burn::store::{BurnpackStore, ModuleSnapshot};
use burn::tensor::Device;

use crate::config::NetConfig;
use crate::error::NetError;
use crate::evloc::BackboneEvent;

/// Metadata key of the architecture name (`evloc`, `lear`).
pub const ARCH_KEY: &str = "lear.arch";
/// Metadata key of the JSON network configuration.
pub const CONFIG_KEY: &str = "lear.config";

/// Writes `model` to `path` in burnpack format, tagged with `arch` and `config` (JSON).
/// The file is written under a part name beside `path` first and renamed (lear-io), so a
/// crash never leaves half a file.
pub fn save_model<M: Module>(
    model: &M,
    arch: &str,
    config_json: &str,
    path: &Path,
) -> Result<(), NetError> {
    let save_err = |message: String| NetError::Save {
        path: path.to_path_buf(),
        message,
    };
    if path.file_name().is_none() {
        return Err(save_err("not a file path".into()));
    }
    lear_io::write_with(path, |part| {
        let mut store = BurnpackStore::from_file(part)
            .auto_extension(false)
            .overwrite(true)
            .metadata(ARCH_KEY, arch)
            .metadata(CONFIG_KEY, config_json);
        model
            .save_into(&mut store)
            .map_err(|e| std::io::Error::other(e.to_string()))
    })
    .map_err(|e| save_err(e.to_string()))
}

/// Reads the architecture name and configuration JSON of a model file written by [`save_model`].
pub fn read_header(path: &Path) -> Result<(String, String), NetError> {
    let load_err = |message: String| NetError::Load {
        path: path.to_path_buf(),
        message,
    };
    let reader = Reader::from_file(path).map_err(|e| load_err(e.to_string()))?;
    let meta = reader.metadata();
    let get = |key: &str| {
        meta.get(key).cloned().ok_or_else(|| {
            load_err(format!(
                "metadata `{key}` is missing (not a lear model file)"
            ))
        })
    };
    Ok((get(ARCH_KEY)?, get(CONFIG_KEY)?))
}

/// A model configuration from the JSON of a model file's header. Files written before
/// [`NetConfig::image_input`] existed hold no such key (burn's `Config` would refuse them); every
/// NetConfig object without it (top level for EVLoc, `net` for LEAR) reads as an event frame.
pub fn config_from_json<C: burn::config::Config>(json: &str) -> Result<C, String> {
    fn default_image_input(value: &mut serde_json::Value) {
        if let serde_json::Value::Object(map) = value {
            if map.contains_key("encoder_widths") && !map.contains_key("image_input") {
                map.insert("image_input".into(), serde_json::Value::String("Events".into()));
            }
            map.values_mut().for_each(default_image_input);
        }
    }
    let mut value: serde_json::Value = serde_json::from_str(json).map_err(|e| e.to_string())?;
    default_image_input(&mut value);
    serde_json::from_value(value).map_err(|e| e.to_string())
}

/// Checks that every float parameter of `model`, loaded from `path`, is finite: a NaN or ∞ in
/// a weight (a corrupt download, a diverged training) is reported with the parameter's path
/// here, not as a NaN flow frames later.
pub fn check_finite<M: Module>(model: &M, path: &Path) -> Result<(), NetError> {
    use burn::module::{ModuleVisitor, Param};
    use burn::tensor::Tensor;
    struct Finite {
        at: Vec<String>,
        first_bad: Option<(String, usize, usize)>,
    }
    impl ModuleVisitor for Finite {
        fn enter_module(&mut self, name: &str, _container_type: &str) {
            self.at.push(name.to_string());
        }
        fn exit_module(&mut self, _name: &str, _container_type: &str) {
            self.at.pop();
        }
        fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
            if self.first_bad.is_some() {
                return;
            }
            let Ok(values) = param.val().into_data().try_into_vec_as::<f32>() else { return };
            let bad = values.iter().filter(|v| !v.is_finite()).count();
            if bad > 0 {
                self.first_bad = Some((self.at.join("."), bad, values.len()));
            }
        }
    }
    let mut check = Finite { at: Vec::new(), first_bad: None };
    model.visit(&mut check);
    match check.first_bad {
        None => Ok(()),
        Some((name, bad, total)) => Err(NetError::Load {
            path: path.to_path_buf(),
            message: format!("tensor `{name}` has {bad} of {total} values that are not finite (NaN or ∞)"),
        }),
    }
}

/// Loads the tensors of `path` into `model`; every model tensor must be in the file and every
/// file tensor in the model, and every value finite.
pub fn load_into<M: Module>(model: M, path: &Path) -> Result<M, NetError> {
    let load_err = |message: String| NetError::Load {
        path: path.to_path_buf(),
        message,
    };
    let mut store = BurnpackStore::from_file(path)
        .auto_extension(false)
        .allow_partial(true);
    let mut model = model;
    let result = model
        .load_from(&mut store)
        .map_err(|e| load_err(e.to_string()))?;
    if !result.errors.is_empty() || !result.missing.is_empty() || !result.unused.is_empty() {
        return Err(load_err(format!("{result}")));
    }
    check_finite(&model, path)?;
    Ok(model)
}

/// Saves an EVLoc model (arch `evloc`).
pub fn save_evloc(model: &BackboneEvent, path: &Path) -> Result<(), NetError> {
    save_model(model, "evloc", &config_to_json(&model.config), path)
}

/// Loads an EVLoc model written by [`save_evloc`] onto `device`.
pub fn load_evloc(path: &Path, device: &Device) -> Result<BackboneEvent, NetError> {
    let load_err = |message: String| NetError::Load {
        path: path.to_path_buf(),
        message,
    };
    let (arch, config_json) = read_header(path)?;
    if arch != "evloc" {
        return Err(load_err(format!(
            "the file holds a `{arch}` model, not `evloc`"
        )));
    }
    let config: NetConfig = config_from_json(&config_json)
        .map_err(|e| load_err(format!("metadata `{CONFIG_KEY}`: {e}")))?;
    let model = BackboneEvent::new(&config, device)?;
    load_into(model, path)
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::{Distribution, Tensor};

    #[test]
    fn save_load_round_trip_keeps_weights_and_config() {
        let device = crate::test_device();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("m.bpk");
        let model = BackboneEvent::new(&NetConfig::tiny(), &device).unwrap();
        save_evloc(&model, &path).unwrap();
        let loaded = load_evloc(&path, &device).unwrap();
        assert_eq!(loaded.config, NetConfig::tiny());
        let d = Tensor::<4>::random([1, 1, 32, 32], Distribution::Uniform(0.0, 1.0), &device);
        let e = Tensor::<4>::random([1, 2, 32, 32], Distribution::Uniform(0.0, 1.0), &device);
        let a = model
            .forward(d.clone(), e.clone(), 2, false)
            .unwrap()
            .flow_up;
        let b = loaded.forward(d, e, 2, false).unwrap().flow_up;
        assert_eq!((a - b).abs().max().into_scalar::<f32>(), 0.0);
    }

    /// A weight that is NaN (a corrupt file, a diverged run) is refused at load, named.
    #[test]
    fn a_model_with_a_nan_weight_is_refused_with_its_name() {
        use burn::module::{Module, ModuleMapper, Param};
        struct PoisonFirst(bool);
        impl ModuleMapper for PoisonFirst {
            fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
                if std::mem::replace(&mut self.0, false) {
                    let (id, tensor, mapper) = param.consume();
                    let poisoned = tensor.clone().mul_scalar(f32::NAN);
                    return Param::from_mapped_value(id, poisoned, mapper);
                }
                param
            }
        }
        let device = crate::test_device();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("nan.bpk");
        let model = BackboneEvent::new(&NetConfig::tiny(), &device).unwrap().map(&mut PoisonFirst(true));
        save_evloc(&model, &path).unwrap();
        let err = load_evloc(&path, &device).unwrap_err().to_string();
        assert!(err.contains("nan.bpk") && err.contains("not finite") && err.contains('`'), "{err}");
    }

    #[test]
    fn wrong_files_are_named_errors() {
        let device = crate::test_device();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("junk.bpk");
        std::fs::write(&path, b"not a burnpack").unwrap();
        let err = load_evloc(&path, &device).unwrap_err().to_string();
        assert!(err.contains("junk.bpk"), "{err}");
    }
}
