//! The Burn device a command runs on. The default is `flex`, Burn's pure
//! Rust CPU backend (with its SIMD kernels and rayon threads): on a 2-core
//! machine it is the fastest CPU backend that builds offline from a clean
//! checkout (`tch` needs libtorch installed by hand, CubeCL's `cpu`
//! backend downloads LLVM at build time; `tests/bench/results/train.md`
//! has the figures). GPU backends are cargo features: `wgpu`, `cuda`.

use burn::backend::DispatchDevice;
use burn::tensor::Device;
use serde::Serialize;

/// A backend choice on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Backend {
    /// Burn's pure-Rust CPU backend.
    #[default]
    Flex,
    /// Any GPU through wgpu (Vulkan, Metal, DX12); needs the `wgpu` feature.
    #[cfg(feature = "wgpu")]
    Wgpu,
    /// NVIDIA GPU 0; needs the `cuda` feature.
    #[cfg(feature = "cuda")]
    Cuda,
}

impl Backend {
    /// The (non-autodiff) device.
    pub fn device(self) -> Device {
        match self {
            Backend::Flex => Device::flex(),
            #[cfg(feature = "wgpu")]
            Backend::Wgpu => Device::wgpu(Default::default()),
            #[cfg(feature = "cuda")]
            Backend::Cuda => Device::cuda(0),
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Backend::Flex => "flex",
            #[cfg(feature = "wgpu")]
            Backend::Wgpu => "wgpu",
            #[cfg(feature = "cuda")]
            Backend::Cuda => "cuda",
        }
    }
}

/// Whether `device` (with or without autodiff) is flex's.
pub fn is_flex(device: &Device) -> bool {
    matches!(device.clone().inner().as_dispatch(), DispatchDevice::Flex(_))
}
