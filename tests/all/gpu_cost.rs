//! dem-gpu's cost model (src/bench/gpu_cost.rs) against the shaders it describes: every storage
//! binding of every modelled kernel is in the model, with the element size naga finds in the WGSL
//! (f32 and f64), and a binding the model writes is `read_write` in the shader and in the
//! kernel's declared layout (src/dem/gpu/kernels.rs). A shader that gains, loses or widens a
//! buffer fails here until the model says what it costs.

use granhcs_gpu::bench::gpu_cost::{Element, KERNELS};
use granhcs_gpu::dem::gpu::kernels::{Binding, DemKernel, DEM_PIPELINES};
use granhcs_gpu::gpu::shaders;
use granhcs_gpu::precision::Precision;
use wgpu::naga;

/// naga's view of one storage binding: its element stride in bytes and whether it is writable.
fn storage_bindings(kernel: &DemKernel, precision: Precision) -> Vec<(u32, String, u32, bool)> {
    let file = kernel.kernel.file;
    let source = kernel.compose(kernel.kernel.source, precision);
    let module = shaders::parse(file, &source, precision).unwrap();
    let mut out = Vec::new();
    for (_, var) in module.global_variables.iter() {
        let naga::AddressSpace::Storage { access } = var.space else {
            continue;
        };
        let binding = var
            .binding
            .as_ref()
            .expect("storage variables are bound")
            .binding;
        let stride = match &module.types[var.ty].inner {
            naga::TypeInner::Array { stride, .. } => *stride,
            other => panic!("{file}: binding {binding} is not an array: {other:?}"),
        };
        let writable = access.contains(naga::StorageAccess::STORE);
        out.push((
            binding,
            var.name.clone().unwrap_or_default(),
            stride,
            writable,
        ));
    }
    out
}

/// The registry's kernel of the pipeline the model calls `name`.
fn registered(name: &str) -> DemKernel {
    DEM_PIPELINES
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, k)| *k)
        .unwrap_or_else(|| panic!("{name}: no such pipeline in DEM_PIPELINES"))
}

#[test]
fn gpu_cost_model_matches_the_shaders() {
    for k in KERNELS {
        let declared = registered(k.name);
        let file = declared.kernel.file;
        for (precision, real_bytes) in [(Precision::F32, 4), (Precision::F64, 8)] {
            let bindings = storage_bindings(&declared, precision);
            // Every storage binding of the shader is modelled...
            for (binding, name, _, _) in &bindings {
                assert!(
                    k.accesses.iter().any(|a| a.name == name),
                    "{} ({}): the shader's binding {binding} `{name}` is not in the cost model",
                    k.name,
                    file
                );
            }
            // ... and every modelled access is a storage binding of that name and element size,
            // at the binding the registry gives that name.
            for a in k.accesses {
                let (registered, kind) = declared.binding(a.name).unwrap_or_else(|| {
                    panic!(
                        "{}: the model's buffer `{}` is not in the registry's {}",
                        k.name, a.name, file
                    )
                });
                let (binding, _, stride, writable) = bindings
                    .iter()
                    .find(|(_, n, _, _)| n == a.name)
                    .unwrap_or_else(|| {
                        panic!(
                            "{}: the model's buffer `{}` is not in the shader",
                            k.name, a.name
                        )
                    });
                assert_eq!(*binding, registered, "{}: `{}`", k.name, a.name);
                assert_eq!(
                    u64::from(*stride),
                    a.element.bytes(real_bytes),
                    "{} {precision:?}: `{}` is {stride} bytes per element in the shader, {:?} in the model",
                    k.name,
                    a.name,
                    a.element
                );
                if a.writes > 0.0 {
                    assert!(
                        *writable,
                        "{}: the model writes `{}`, which the shader only reads",
                        k.name, a.name
                    );
                    assert_eq!(
                        kind,
                        Binding::ReadWrite,
                        "{}: `{}` written but not declared ReadWrite in kernels.rs",
                        k.name,
                        a.name
                    );
                }
            }
        }
    }
    // The real type follows the precision; u32 data does not (a sanity check of Element itself).
    assert_eq!(Element::Vec4Real.bytes(8), 32);
    assert_eq!(Element::U32.bytes(8), 4);
}

#[test]
fn every_kernel_of_the_fused_step_is_modelled() {
    // The kernels `DemGpu::submit_block` records on the default (fused) path; structure_factor
    // (spectra, not a step), contact_forces and kick (the unfused control) are not in it.
    for file in [
        "rebuild_test.wgsl",
        "force_kick_drift.wgsl",
        "kick_drift.wgsl",
        "reduce_particles.wgsl",
        "reduce_final.wgsl",
        "rescale.wgsl",
        "cpp_gate.wgsl",
        "cell_count.wgsl",
        "cell_scan.wgsl",
        "cell_scatter.wgsl",
        "reorder.wgsl",
        "neighbour_build.wgsl",
    ] {
        assert!(
            KERNELS
                .iter()
                .any(|k| registered(k.name).kernel.file == file),
            "{file} is not modelled"
        );
    }
}

#[test]
fn bench_cost_model_prints_the_prediction_and_refuses_flags_it_would_ignore() {
    let out = std::process::Command::new(crate::common::bin_path())
        .args(["bench", "--cost-model", "--n", "1000000", "--phi", "0.15"])
        .output()
        .unwrap();
    crate::common::assert_ok(&out, "bench --cost-model");
    let text = String::from_utf8(out.stdout).unwrap();
    for want in [
        "force_kick_drift",
        "neighbour_build",
        "1000000   1",
        "goal 2e9",
    ] {
        assert!(text.contains(want), "no '{want}' in:\n{text}");
    }
    for flag in [
        &["--trade"][..],
        &["--e", "0.4"],
        &["--format", "json"],
        &["--out", "x"],
    ] {
        let out = std::process::Command::new(crate::common::bin_path())
            .args(["bench", "--cost-model"])
            .args(flag)
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "{flag:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            err.starts_with("error: ") && err.contains(flag[0]),
            "{flag:?}: {err}"
        );
        assert_eq!(err.lines().count(), 1, "{err}");
    }
}
