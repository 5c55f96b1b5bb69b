//! The float precision of a soft-sphere run, declared once for every layer: the dem engines'
//! `Real` type, the GPU's buffers and shaders, `--precision` on the command line and the
//! `precision` key of the outputs.

/// Floating-point precision of the particle data (`--precision`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, clap::ValueEnum)]
pub enum Precision {
    /// 32-bit floats (dem-gpu's default; every adapter).
    F32,
    /// 64-bit floats (dem-cpu's default; on dem-gpu only where the adapter has SHADER_F64, which
    /// many GPUs run at a small fraction of the f32 rate).
    F64,
}

impl Precision {
    /// "f32" or "f64": the name in result.json and the WGSL scalar type name.
    pub fn name(self) -> &'static str {
        match self {
            Precision::F32 => "f32",
            Precision::F64 => "f64",
        }
    }

    /// The WGSL scalar type name, `f32` or `f64`.
    pub fn wgsl_type(self) -> &'static str {
        self.name()
    }

    /// Bytes per scalar.
    pub fn bytes(self) -> u64 {
        match self {
            Precision::F32 => 4,
            Precision::F64 => 8,
        }
    }
}

impl serde::Serialize for Precision {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}
