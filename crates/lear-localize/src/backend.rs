//! The compute backends of a build by the names users give them: `flex` (burn's pure-Rust CPU
//! backend), and in a LibTorch build (`--features tch`, scripts/build-tch.sh) `tch` (CPU) and
//! `tch-cuda` (CUDA device 0). The one map from such a name to a burn [`Device`], shared by
//! the command line and the Python bindings.

use std::fmt;
use std::str::FromStr;

use burn::tensor::Device;

/// A backend this build has (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Backend {
    /// burn Flex on the CPU (pure Rust, rayon + SIMD).
    #[cfg(feature = "flex")]
    Flex,
    /// burn LibTorch on the CPU.
    #[cfg(feature = "tch")]
    Tch,
    /// burn LibTorch on CUDA device 0.
    #[cfg(feature = "tch")]
    TchCuda,
}

impl Backend {
    /// Every backend of this build, the default first.
    pub fn built() -> Vec<Backend> {
        #[allow(unused_mut)]
        let mut all = Vec::new();
        #[cfg(feature = "flex")]
        all.push(Backend::Flex);
        #[cfg(feature = "tch")]
        all.extend([Backend::Tch, Backend::TchCuda]);
        all
    }

    /// The name users give it: `flex`, `tch`, `tch-cuda`.
    pub fn name(self) -> &'static str {
        match self {
            #[cfg(feature = "flex")]
            Backend::Flex => "flex",
            #[cfg(feature = "tch")]
            Backend::Tch => "tch",
            #[cfg(feature = "tch")]
            Backend::TchCuda => "tch-cuda",
        }
    }

    /// The plain (inference) device; training runs on its autodiff twin.
    pub fn device(self) -> Device {
        match self {
            #[cfg(feature = "flex")]
            Backend::Flex => Device::flex(),
            #[cfg(feature = "tch")]
            #[allow(deprecated)] // burn-tch is deprecated in 0.22 but is our LibTorch path
            Backend::Tch => Device::libtorch(),
            #[cfg(feature = "tch")]
            #[allow(deprecated)]
            Backend::TchCuda => Device::libtorch_cuda(0),
        }
    }
}

impl Default for Backend {
    /// Flex when the build has it, else LibTorch on the CPU.
    fn default() -> Backend {
        Backend::built()[0]
    }
}

impl fmt::Display for Backend {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Backend {
    type Err = String;

    /// A backend by name; the error lists the backends of this build.
    fn from_str(name: &str) -> Result<Backend, String> {
        let built = Backend::built();
        built.iter().copied().find(|b| b.name() == name).ok_or_else(|| {
            let names: Vec<&str> = built.iter().map(|b| b.name()).collect();
            let hint = if cfg!(feature = "tch") { "" } else { " (tch and tch-cuda need a LibTorch build: scripts/build-tch.sh)" };
            format!("backend {name:?}: this build has {}{hint}", names.join(", "))
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_an_unknown_name_lists_the_built_ones() {
        for b in Backend::built() {
            assert_eq!(b.name().parse::<Backend>(), Ok(b));
            assert_eq!(b.to_string(), b.name());
        }
        assert_eq!(Backend::default(), Backend::built()[0]);
        let e = "cuda".parse::<Backend>().unwrap_err();
        assert!(e.contains("\"cuda\"") && e.contains(Backend::default().name()), "{e}");
    }
}
