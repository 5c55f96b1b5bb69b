//! The GPU module: adapter choice (pure, no device), shader validation and struct layouts (naga,
//! no device), the energy and momentum reduction against a CPU sum (device; lavapipe in CI), and
//! the `adapters` command.
//!
//! Tests that need a device take it from `common::gpu_or_skip`, which also serialises them.

use std::process::Command;

use granhcs_gpu::dem::gpu::kernels::{Binding, DEM_KERNELS};
use granhcs_gpu::dem::gpu::params::{sim_params_layout, GRID_PARAMS_LAYOUT, PASS_PARAMS_LAYOUT};
use granhcs_gpu::error::InputError;
use granhcs_gpu::gpu::adapters::{select_adapter, AdapterDescription, DeviceKind, SelectError};
use granhcs_gpu::gpu::kernels::{dispatch_grid, read_back};
use granhcs_gpu::gpu::params::{Member, REDUCE_PARAMS_LAYOUT};
use granhcs_gpu::gpu::shaders::{self, KERNELS};
use granhcs_gpu::gpu::{
    EnergyBuffers, EnergyKernels, EnergyMomentum, GpuContext, GpuError, GpuReal, Precision,
};
use rand::{Rng, SeedableRng};
use wgpu::naga;

use crate::common::{gpu_or_skip, note};

/// Seed of every random velocity set here (STYLE principle 11).
const SEED: u64 = 0x6772_616e_6863_7332;

/// The particle counts of the reduction tests: one particle, one short of a workgroup, exactly
/// one, one over (two workgroups and a second pass), many workgroups, and more than 256² (three
/// passes) that is not a multiple of anything.
const NS: [usize; 6] = [1, 255, 256, 257, 10_000, 1_000_003];

// ---------------------------------------------------------------------------------------------
// Adapter choice: a pure function over descriptions.

fn adapter(name: &str, device_type: DeviceKind) -> AdapterDescription {
    AdapterDescription {
        index: 0,
        name: name.to_string(),
        backend: "vulkan".to_string(),
        device_type,
        driver: String::new(),
        driver_info: String::new(),
        vendor_id: 0,
        device_id: 0,
        shader_f64: true,
        max_storage_buffer_binding_size: 1 << 27,
        max_compute_workgroup_size: [1024, 1024, 64],
        max_compute_invocations_per_workgroup: 1024,
    }
}

fn listed(list: &[(&str, DeviceKind)]) -> Vec<AdapterDescription> {
    list.iter()
        .enumerate()
        .map(|(i, &(name, kind))| AdapterDescription {
            index: i,
            ..adapter(name, kind)
        })
        .collect()
}

#[test]
fn selection_prefers_discrete_then_integrated_then_virtual_then_cpu_then_other() {
    use DeviceKind::*;
    let kinds = [DiscreteGpu, IntegratedGpu, VirtualGpu, Cpu, Other];
    // For every non-empty subset of kinds, in both listing orders, the best kind wins.
    for mask in 1u32..(1 << kinds.len()) {
        let subset: Vec<DeviceKind> = (0..kinds.len())
            .filter(|&k| mask & (1 << k) != 0)
            .map(|k| kinds[k])
            .collect();
        let best = subset[0];
        for order in [subset.clone(), subset.iter().rev().copied().collect()] {
            let names: Vec<String> = order.iter().map(|k| format!("{k:?} adapter")).collect();
            let list = listed(
                &names
                    .iter()
                    .zip(&order)
                    .map(|(n, &k)| (n.as_str(), k))
                    .collect::<Vec<_>>(),
            );
            let choice = select_adapter(&list, None).unwrap();
            assert_eq!(list[choice.index].device_type, best, "{order:?}");
            assert!(!choice.reason.is_empty());
        }
    }
}

#[test]
fn selection_ties_go_to_the_adapter_listed_first() {
    let list = listed(&[
        ("llvmpipe", DeviceKind::Cpu),
        ("GPU A", DeviceKind::IntegratedGpu),
        ("GPU B", DeviceKind::IntegratedGpu),
    ]);
    assert_eq!(select_adapter(&list, None).unwrap().index, 1);
}

#[test]
fn adapter_name_picks_by_case_insensitive_substring() {
    let list = listed(&[
        ("NVIDIA GeForce RTX 4090", DeviceKind::DiscreteGpu),
        ("llvmpipe (LLVM 15.0.6, 256 bits)", DeviceKind::Cpu),
    ]);
    let choice = select_adapter(&list, Some("LLVMpipe")).unwrap();
    assert_eq!(choice.index, 1, "a name beats the device-type order");
    assert!(choice.reason.contains("--adapter"), "{}", choice.reason);
    assert_eq!(select_adapter(&list, Some("rtx")).unwrap().index, 0);
}

#[test]
fn a_name_matching_several_adapters_takes_the_best_type_among_them() {
    let list = listed(&[
        ("Intel(R) UHD Graphics 630", DeviceKind::IntegratedGpu),
        ("Intel(R) Arc A770", DeviceKind::DiscreteGpu),
        ("NVIDIA RTX A6000", DeviceKind::DiscreteGpu),
    ]);
    let choice = select_adapter(&list, Some("intel")).unwrap();
    assert_eq!(choice.index, 1);
    assert!(choice.reason.contains("2 adapters"), "{}", choice.reason);
}

#[test]
fn a_name_matching_nothing_is_an_error_listing_every_name() {
    let list = listed(&[
        ("GPU A", DeviceKind::DiscreteGpu),
        ("llvmpipe", DeviceKind::Cpu),
    ]);
    let err = select_adapter(&list, Some("radeon")).unwrap_err();
    assert_eq!(
        err,
        SelectError::NoMatch {
            name: "radeon".to_string(),
            available: vec!["GPU A".to_string(), "llvmpipe".to_string()],
        }
    );
    // The binary turns it into bad input naming --adapter (exit code 2).
    let cli = GpuError::from(err).into_cli_error();
    let input = cli.downcast_ref::<InputError>().expect("an InputError");
    assert_eq!(input.option, "--adapter");
    assert!(
        input.message.contains("GPU A; llvmpipe"),
        "{}",
        input.message
    );
}

#[test]
fn an_empty_adapter_list_is_no_adapter() {
    assert_eq!(select_adapter(&[], None), Err(SelectError::NoAdapter));
    let err = GpuError::from(SelectError::NoAdapter);
    assert!(matches!(err, GpuError::NoAdapter));
    assert!(err.to_string().contains("mesa-vulkan-drivers"), "{err}");
    assert!(err.into_cli_error().downcast_ref::<InputError>().is_none());
}

#[test]
fn dispatch_grid_covers_every_group_within_the_limit() {
    for (groups, max) in [
        (1, 65535),
        (3907, 65535),
        (65535, 65535),
        (65536, 65535),
        (40, 7),
    ] {
        let (x, y) = dispatch_grid(groups, max);
        assert!(x <= max && x >= 1 && y >= 1, "{groups} {max}: {x} {y}");
        assert!(u64::from(x) * u64::from(y) >= u64::from(groups));
        // No whole idle row.
        assert!(u64::from(x) * u64::from(y - 1) < u64::from(groups));
    }
}

// ---------------------------------------------------------------------------------------------
// Shaders and layouts: naga, no device.

fn shader_dir() -> std::path::PathBuf {
    crate::common::source_dir().join("shaders")
}

/// Every `.wgsl` file in `shaders/`, with its text.
fn wgsl_files() -> Vec<(String, String)> {
    let mut files: Vec<(String, String)> = std::fs::read_dir(shader_dir())
        .expect("shaders/ exists")
        .map(|entry| entry.unwrap().path())
        .filter(|path| path.extension().is_some_and(|e| e == "wgsl"))
        .map(|path| {
            let name = path.file_name().unwrap().to_string_lossy().into_owned();
            (name, std::fs::read_to_string(&path).unwrap())
        })
        .collect();
    files.sort();
    files
}

#[test]
fn every_wgsl_file_in_shaders_validates_with_naga_in_f32_and_f64() {
    let files = wgsl_files();
    assert!(files.iter().any(|(name, _)| name == "common.wgsl"));
    for (name, text) in &files {
        for precision in [Precision::F32, Precision::F64] {
            let source = if name == "common.wgsl" {
                // The shared declarations alone: the f64 substitution applied to an empty kernel.
                shaders::compose("", precision)
            } else {
                shaders::compose(text, precision)
            };
            if let Err(err) = shaders::parse(name, &source, precision) {
                panic!("{err}");
            }
        }
    }
}

#[test]
fn the_f64_variant_of_every_kernel_really_binds_f64_data() {
    // Regression: a first version replaced the first mention of `alias real = f32;` in
    // common.wgsl, which was in its header comment, so the "f64" kernels were f32 kernels that
    // read f64 buffers as pairs of f32 (lavapipe returned garbage and unwritten halves).
    assert_eq!(shaders::real_type(shaders::COMMON), Some(Precision::F32));
    for kernel in KERNELS {
        for precision in [Precision::F32, Precision::F64] {
            let source = shaders::compose(kernel.source, precision);
            assert_eq!(
                shaders::real_type(&source),
                Some(precision),
                "{}",
                kernel.file
            );
            let module = shaders::parse(kernel.file, &source, precision).unwrap();
            let want = precision.bytes() as u8;
            for (_, var) in module.global_variables.iter() {
                if !matches!(var.space, naga::AddressSpace::Storage { .. }) {
                    continue;
                }
                let mut ty = &module.types[var.ty].inner;
                if let naga::TypeInner::Array { base, .. } = ty {
                    ty = &module.types[*base].inner;
                }
                let scalar = match ty {
                    naga::TypeInner::Scalar(s)
                    | naga::TypeInner::Vector { scalar: s, .. }
                    | naga::TypeInner::Atomic(s) => *s,
                    other => panic!("{}: unexpected storage type {other:?}", kernel.file),
                };
                // Integer buffers (cells, lists, counts) are u32 in both variants; every float
                // buffer must be `real`.
                if scalar.kind == naga::ScalarKind::Uint {
                    assert_eq!(scalar.width, 4, "{}: {:?}", kernel.file, var.name);
                    continue;
                }
                assert_eq!(scalar.kind, naga::ScalarKind::Float, "{}", kernel.file);
                assert_eq!(
                    scalar.width, want,
                    "{} {precision:?}: {:?}",
                    kernel.file, var.name
                );
            }
        }
    }
}

#[test]
fn every_kernel_file_is_compiled_into_the_program_and_follows_the_house_style() {
    let files = wgsl_files();
    let kernels: Vec<&(String, String)> =
        files.iter().filter(|(n, _)| n != "common.wgsl").collect();
    assert_eq!(
        kernels.iter().map(|(n, _)| n.as_str()).collect::<Vec<_>>(),
        {
            let mut listed: Vec<&str> = KERNELS.iter().map(|k| k.file).collect();
            listed.sort();
            listed
        },
        "shaders/ and gpu::shaders::KERNELS list different kernels"
    );
    for (name, text) in &files {
        assert!(
            text.starts_with("// "),
            "{name}: must open with a comment saying what it does"
        );
        for (i, line) in text.lines().enumerate() {
            assert!(
                line.matches("@binding").count() <= 1,
                "{name}:{}: one @binding per line",
                i + 1
            );
        }
    }
    for (name, text) in kernels {
        let kernel = KERNELS.iter().find(|k| k.file == name).unwrap();
        assert_eq!(kernel.source, text.as_str(), "{name}: stale include_str!");
        assert!(text.contains("const WG_SIZE"), "{name}: const WG_SIZE");
        assert!(
            text.contains("arrayLength("),
            "{name}: needs an arrayLength bounds guard"
        );
        let module = shaders::parse(
            name,
            &shaders::compose(text, Precision::F32),
            Precision::F32,
        )
        .unwrap();
        let entry_points: Vec<(&str, naga::ShaderStage)> = module
            .entry_points
            .iter()
            .map(|ep| (ep.name.as_str(), ep.stage))
            .collect();
        assert_eq!(
            entry_points,
            [("main", naga::ShaderStage::Compute)],
            "{name}"
        );
        for (_, var) in module.global_variables.iter() {
            if var.space == naga::AddressSpace::WorkGroup {
                let var_name = var.name.as_deref().unwrap_or("");
                assert!(
                    var_name.starts_with("sh_"),
                    "{name}: workgroup variable {var_name}"
                );
            }
        }
    }
}

/// naga's view of WGSL struct `name` in `common.wgsl` at `precision`: members (name, offset,
/// scalar type) and size.
fn wgsl_struct(name: &str, precision: Precision) -> (Vec<(String, usize, String)>, usize) {
    let module =
        shaders::parse("common.wgsl", &shaders::compose("", precision), precision).unwrap();
    let (members, size) = module
        .types
        .iter()
        .find_map(|(_, ty)| match (&ty.name, &ty.inner) {
            (Some(n), naga::TypeInner::Struct { members, span }) if n == name => {
                Some((members.clone(), *span))
            }
            _ => None,
        })
        .unwrap_or_else(|| panic!("struct {name} in common.wgsl"));
    let wgsl = members
        .iter()
        .map(|m| {
            let ty = match module.types[m.ty].inner {
                naga::TypeInner::Scalar(naga::Scalar { kind, width }) => {
                    let k = match kind {
                        naga::ScalarKind::Uint => "u",
                        naga::ScalarKind::Sint => "i",
                        naga::ScalarKind::Float => "f",
                        other => panic!("unexpected scalar kind {other:?}"),
                    };
                    format!("{k}{}", 8 * u32::from(width))
                }
                ref other => panic!("non-scalar member {:?}: {other:?}", m.name),
            };
            (m.name.clone().unwrap_or_default(), m.offset as usize, ty)
        })
        .collect();
    (wgsl, size as usize)
}

/// Compare a Rust layout (members, size) with the WGSL struct `name`.
fn check_layout(name: &str, precision: Precision, rust: (&[Member], usize)) {
    let (wgsl, size) = wgsl_struct(name, precision);
    assert_eq!(size, rust.1, "size of {name} ({precision:?})");
    let rust: Vec<(String, usize, String)> = rust
        .0
        .iter()
        .map(|&(n, o, t)| (n.to_string(), o, t.to_string()))
        .collect();
    assert_eq!(
        wgsl, rust,
        "{name} ({precision:?}): WGSL (left) and Rust (right) differ"
    );
}

#[test]
fn reduce_params_layout_matches_wgsl() {
    check_layout("ReduceParams", Precision::F32, REDUCE_PARAMS_LAYOUT);
}

#[test]
fn dem_params_layouts_match_wgsl() {
    // GridParams and PassParams are u32 in both variants; SimParams is `real`.
    for precision in [Precision::F32, Precision::F64] {
        check_layout("GridParams", precision, GRID_PARAMS_LAYOUT);
        check_layout("PassParams", precision, PASS_PARAMS_LAYOUT);
    }
    let (m32, s32) = sim_params_layout::<f32>("f32");
    check_layout("SimParams", Precision::F32, (&m32, s32));
    let (m64, s64) = sim_params_layout::<f64>("f64");
    check_layout("SimParams", Precision::F64, (&m64, s64));
}

#[test]
fn dem_kernel_bindings_match_wgsl() {
    // The one Rust declaration of each kernel's bindings against the WGSL's @bindings: same
    // count, same order, same kind (uniform, read-only or read-write storage).
    for kernel in DEM_KERNELS {
        let file = kernel.kernel.file;
        let module = shaders::parse(
            file,
            &shaders::compose(kernel.kernel.source, Precision::F32),
            Precision::F32,
        )
        .unwrap();
        let mut found: Vec<(u32, Binding)> = module
            .global_variables
            .iter()
            .filter_map(|(_, var)| {
                let binding = var.binding.as_ref()?;
                assert_eq!(binding.group, 0, "{file}");
                let kind = match var.space {
                    naga::AddressSpace::Uniform => Binding::Uniform,
                    naga::AddressSpace::Storage { access } => {
                        if access.contains(naga::StorageAccess::STORE) {
                            Binding::ReadWrite
                        } else {
                            Binding::Read
                        }
                    }
                    other => panic!("{file}: binding in {other:?}"),
                };
                Some((binding.binding, kind))
            })
            .collect();
        found.sort_by_key(|&(b, _)| b);
        let declared: Vec<(u32, Binding)> = kernel
            .bindings
            .iter()
            .enumerate()
            .map(|(i, &b)| (i as u32, b))
            .collect();
        assert_eq!(found, declared, "{file}: WGSL (left) and Rust (right)");
    }
}

// ---------------------------------------------------------------------------------------------
// The reduction on the device, against the CPU.

/// Seeded velocities: normal with unit variance about a nonzero mean, so the momentum is far
/// from zero and its relative error means something.
fn velocities(n: usize) -> Vec<[f64; 3]> {
    let mut rng = rand::rngs::StdRng::seed_from_u64(SEED ^ n as u64);
    let mean = [0.3, -0.2, 0.1];
    (0..n)
        .map(|_| mean.map(|m| m + rng.sample::<f64, _>(rand_distr::StandardNormal)))
        .collect()
}

/// Neumaier-compensated sum: the CPU reference, accurate to a few f64 ulps of Σ|x|.
fn compensated_sum(values: impl Iterator<Item = f64>) -> f64 {
    let (mut sum, mut c) = (0.0f64, 0.0f64);
    for x in values {
        let t = sum + x;
        c += if sum.abs() >= x.abs() {
            (sum - t) + x
        } else {
            (x - t) + sum
        };
        sum = t;
    }
    sum + c
}

/// The CPU's (energy, px, py, pz) in f64 from the same inputs the device got, and Σ|term| of
/// each component (the scale that summation error is measured against).
fn cpu_sums<T: GpuReal>(v: &[[T; 3]], mass: f32) -> ([f64; 4], [f64; 4]) {
    let m = f64::from(mass);
    let term = |p: &[T; 3], k: usize| -> f64 {
        let [x, y, z] = p.map(GpuReal::to_f64);
        match k {
            0 => 0.5 * m * (x * x + y * y + z * z),
            _ => m * [x, y, z][k - 1],
        }
    };
    let sums = [0, 1, 2, 3].map(|k| compensated_sum(v.iter().map(|p| term(p, k))));
    let scales = [0, 1, 2, 3].map(|k| compensated_sum(v.iter().map(|p| term(p, k).abs())));
    (sums, scales)
}

fn as_array(r: EnergyMomentum) -> [f64; 4] {
    [
        r.kinetic_energy,
        r.momentum[0],
        r.momentum[1],
        r.momentum[2],
    ]
}

/// Build buffers, upload, poison every output, reduce.
fn reduce<T: GpuReal>(
    ctx: &GpuContext,
    kernels: &EnergyKernels,
    v: &[[T; 3]],
    mass: f32,
    max_per_dimension: Option<u32>,
) -> (EnergyMomentum, EnergyBuffers) {
    let buffers = match max_per_dimension {
        Some(max) => EnergyBuffers::with_dispatch_limit(ctx, kernels, v.len(), max),
        None => EnergyBuffers::new(ctx, kernels, v.len()),
    }
    .unwrap();
    buffers.write_velocities(ctx, v).unwrap();
    buffers.poison(ctx);
    let result = kernels.reduce(ctx, &buffers, mass).unwrap();
    (result, buffers)
}

/// Largest |gpu − cpu| / Σ|term| over the four components.
fn worst_relative_error(gpu: [f64; 4], cpu: [f64; 4], scales: [f64; 4]) -> f64 {
    (0..4)
        .map(|k| {
            assert!(
                gpu[k].is_finite(),
                "component {k} is {}: an output was not written",
                gpu[k]
            );
            (gpu[k] - cpu[k]).abs() / scales[k]
        })
        .fold(0.0, f64::max)
}

#[test]
fn reduce_energy_f32_matches_the_cpu_within_the_tree_summation_bound() {
    let Some(ctx) =
        gpu_or_skip("reduce_energy_f32_matches_the_cpu_within_the_tree_summation_bound")
    else {
        return;
    };
    let kernels = EnergyKernels::new(&ctx, Precision::F32).unwrap();
    let mass = 1.0;
    for n in NS {
        let v: Vec<[f32; 3]> = velocities(n).iter().map(|p| p.map(|x| x as f32)).collect();
        let (gpu, buffers) = reduce(&ctx, &kernels, &v, mass, None);
        let (cpu, scales) = cpu_sums(&v, mass);
        // Tolerance. Any order of summing N terms errs by at most (N − 1)·u·Σ|term| (u = ε/2,
        // first order; Higham, Accuracy and Stability, §4.2); a tree's bound has its depth d in
        // place of N − 1, d = Σ log2(WG) over the passes (8 per pass: 24 at N = 10⁶). Each term
        // carries at most 4 roundings of its own (three products and two sums for ½m|v|², one
        // product for m v, less with FMA). So |error| ≤ (d + 4)·u·Σ|term|; we allow (d + 4)·ε,
        // twice that. Loose enough for any reordering inside the tree, tight enough that one
        // particle lost out of 10⁴ fails; the exact-count test catches one lost out of 10⁶.
        let depth = buffers.summation_depth();
        let tolerance = f64::from(depth + 4) * f64::from(f32::EPSILON);
        let error = worst_relative_error(as_array(gpu), cpu, scales);
        println!(
            "f32 N = {n}: passes {}, depth {depth}, worst |Δ|/Σ|term| = {error:.3e}, \
             tolerance {tolerance:.3e}",
            buffers.passes()
        );
        assert!(
            error <= tolerance,
            "N = {n}: error {error:e} > tolerance {tolerance:e}"
        );
    }
}

#[test]
fn reduce_energy_f64_matches_the_cpu_to_1e_12() {
    let Some(ctx) = gpu_or_skip("reduce_energy_f64_matches_the_cpu_to_1e_12") else {
        return;
    };
    if !ctx.has_f64() {
        note("reduce_energy_f64_matches_the_cpu_to_1e_12: skipped: adapter has no SHADER_F64");
        return;
    }
    let kernels = EnergyKernels::new(&ctx, Precision::F64).unwrap();
    let mass = 1.0;
    for n in NS {
        let v = velocities(n);
        let (gpu, buffers) = reduce(&ctx, &kernels, &v, mass, None);
        let (cpu, scales) = cpu_sums(&v, mass);
        // Relative to Σ|term| (for the energy, the energy itself). The bound of the f32 test
        // gives (24 + 4)·2⁻⁵³ ≈ 3e-15 here; 1e-12 is the contract, with room for a device whose
        // f64 is not correctly rounded.
        let error = worst_relative_error(as_array(gpu), cpu, scales);
        println!(
            "f64 N = {n}: passes {}, worst |Δ|/Σ|term| = {error:.3e}",
            buffers.passes()
        );
        assert!(error <= 1e-12, "N = {n}: relative error {error:e} > 1e-12");
    }
}

#[test]
fn reduce_energy_counts_every_particle_exactly_once() {
    let Some(ctx) = gpu_or_skip("reduce_energy_counts_every_particle_exactly_once") else {
        return;
    };
    // v = (1, −1, 2) and m = 2: each particle adds exactly (6, 2, −2, 4). Every partial sum is an
    // integer below 2²⁴, so even f32 sums it exactly: one particle lost or counted twice shows.
    let mass = 2.0;
    let mut precisions = vec![Precision::F32];
    if ctx.has_f64() {
        precisions.push(Precision::F64);
    }
    for precision in precisions {
        let kernels = EnergyKernels::new(&ctx, precision).unwrap();
        for n in NS {
            let result = match precision {
                Precision::F32 => {
                    reduce(&ctx, &kernels, &vec![[1.0f32, -1.0, 2.0]; n], mass, None).0
                }
                Precision::F64 => {
                    reduce(&ctx, &kernels, &vec![[1.0f64, -1.0, 2.0]; n], mass, None).0
                }
            };
            let n = n as f64;
            assert_eq!(
                as_array(result),
                [6.0 * n, 2.0 * n, -2.0 * n, 4.0 * n],
                "{precision:?} N = {n}"
            );
        }
    }
}

#[test]
fn a_2d_workgroup_grid_gives_bit_for_bit_the_result_of_a_1d_grid() {
    let Some(ctx) = gpu_or_skip("a_2d_workgroup_grid_gives_bit_for_bit_the_result_of_a_1d_grid")
    else {
        return;
    };
    // More than 65535 workgroups need a 2D grid (N > 16.7 M); a small limit forces it here.
    // Workgroup g = x + y·X sums the same particles in the same order either way, and the
    // extra workgroups of the last row must write nothing.
    let kernels = EnergyKernels::new(&ctx, Precision::F32).unwrap();
    for (n, limit) in [(10_000, 7), (1_000_003, 100), (257, 1)] {
        let v: Vec<[f32; 3]> = velocities(n).iter().map(|p| p.map(|x| x as f32)).collect();
        let (one_d, _) = reduce(&ctx, &kernels, &v, 1.0, None);
        let (two_d, buffers) = reduce(&ctx, &kernels, &v, 1.0, Some(limit));
        assert!(
            buffers.grids[0].1 > 1,
            "N = {n}: the grid is not 2D: {:?}",
            buffers.grids
        );
        assert_eq!(
            as_array(one_d).map(f64::to_bits),
            as_array(two_d).map(f64::to_bits),
            "N = {n}"
        );
    }
}

#[test]
fn the_reduction_is_deterministic_and_exactly_linear_in_the_mass() {
    let Some(ctx) = gpu_or_skip("the_reduction_is_deterministic_and_exactly_linear_in_the_mass")
    else {
        return;
    };
    let kernels = EnergyKernels::new(&ctx, Precision::F32).unwrap();
    let v: Vec<[f32; 3]> = velocities(10_000)
        .iter()
        .map(|p| p.map(|x| x as f32))
        .collect();
    let (first, _) = reduce(&ctx, &kernels, &v, 1.0, None);
    let (again, _) = reduce(&ctx, &kernels, &v, 1.0, None);
    assert_eq!(
        as_array(first).map(f64::to_bits),
        as_array(again).map(f64::to_bits)
    );
    // Scaling by a power of two is exact in floating point, so m = 4 gives exactly 4×.
    let (heavy, _) = reduce(&ctx, &kernels, &v, 4.0, None);
    assert_eq!(as_array(heavy), as_array(first).map(|x| 4.0 * x));
}

#[test]
fn poisoned_outputs_read_back_as_nan_until_the_kernels_overwrite_them() {
    let Some(ctx) =
        gpu_or_skip("poisoned_outputs_read_back_as_nan_until_the_kernels_overwrite_them")
    else {
        return;
    };
    for precision in [Precision::F32, Precision::F64] {
        if !ctx.supports(precision) {
            continue;
        }
        let kernels = EnergyKernels::new(&ctx, precision).unwrap();
        let buffers = EnergyBuffers::new(&ctx, &kernels, 257).unwrap();
        buffers.poison(&ctx);
        let staged = read_back(&ctx, &buffers.staging, 4 * precision.bytes(), precision).unwrap();
        assert!(
            staged.iter().all(|x| x.is_nan()),
            "{precision:?}: poison did not land: {staged:?}"
        );
        match precision {
            Precision::F32 => buffers.write_velocities(&ctx, &vec![[0.5f32; 3]; 257]),
            Precision::F64 => buffers.write_velocities(&ctx, &vec![[0.5f64; 3]; 257]),
        }
        .unwrap();
        let result = kernels.reduce(&ctx, &buffers, 1.0).unwrap();
        assert_eq!(
            as_array(result),
            [257.0 * 0.375, 128.5, 128.5, 128.5],
            "{precision:?}"
        );
    }
}

#[test]
fn a_broken_kernel_is_a_shader_compile_error_naming_its_file_and_line() {
    // naga alone (no device): a type error on the kernel's third line.
    let broken = "// broken\n@compute @workgroup_size(64)\nfn main() { let x: u32 = 1.5; }\n";
    let source = shaders::compose(broken, Precision::F32);
    let err = shaders::parse("broken.wgsl", &source, Precision::F32).unwrap_err();
    let GpuError::ShaderCompile {
        shader, message, ..
    } = &err
    else {
        panic!("{err:?}");
    };
    assert_eq!(shader, "broken.wgsl");
    assert!(message.starts_with("broken.wgsl:3:"), "{message}");
    assert_eq!(err.to_string().lines().count(), 1, "{err}");
    // Through the device path too, with a kernel that naga accepts but the tree cannot use.
    let Some(ctx) =
        gpu_or_skip("a_broken_kernel_is_a_shader_compile_error_naming_its_file_and_line")
    else {
        return;
    };
    let odd = shaders::Kernel {
        file: "odd.wgsl",
        source: "// odd\n@compute @workgroup_size(3)\nfn main() {}\n",
    };
    let layout = granhcs_gpu::gpu::kernels::reduction_layout(&ctx.device);
    let err = granhcs_gpu::gpu::kernels::compile(&ctx, odd, Precision::F32, &layout).unwrap_err();
    assert!(
        matches!(&err, GpuError::ShaderCompile { shader, .. } if shader == "odd.wgsl"),
        "{err}"
    );
    // Valid WGSL that wgpu rejects at pipeline creation (a binding the layout lacks): caught by
    // the error scope, not by wgpu's default handler (which would panic).
    let unbound = shaders::Kernel {
        file: "unbound.wgsl",
        source: "// unbound\n@group(0) @binding(3) var<storage, read_write> x: array<f32>;\n\
                 @compute @workgroup_size(64)\nfn main() { x[0] = 1.0; }\n",
    };
    let err =
        granhcs_gpu::gpu::kernels::compile(&ctx, unbound, Precision::F32, &layout).unwrap_err();
    assert!(
        matches!(&err, GpuError::ShaderCompile { shader, .. } if shader == "unbound.wgsl"),
        "{err}"
    );
    assert_eq!(err.to_string().lines().count(), 1, "{err}");
    println!("wgpu's message: {err}");
}

#[test]
fn bad_reduction_input_is_an_error_not_a_panic() {
    let Some(ctx) = gpu_or_skip("bad_reduction_input_is_an_error_not_a_panic") else {
        return;
    };
    let kernels = EnergyKernels::new(&ctx, Precision::F32).unwrap();
    assert!(matches!(
        EnergyBuffers::new(&ctx, &kernels, 0),
        Err(GpuError::InvalidInput(_))
    ));
    let buffers = EnergyBuffers::new(&ctx, &kernels, 10).unwrap();
    assert!(matches!(
        buffers.write_velocities(&ctx, &[[1.0f32; 3]; 9]),
        Err(GpuError::InvalidInput(_))
    ));
    assert!(matches!(
        buffers.write_velocities(&ctx, &[[1.0f64; 3]; 10]),
        Err(GpuError::InvalidInput(_))
    ));
    let too_many = (ctx.limits().max_storage_buffer_binding_size / 12 + 1) as usize;
    assert!(matches!(
        EnergyBuffers::new(&ctx, &kernels, too_many),
        Err(GpuError::TooLarge { .. })
    ));
}

// ---------------------------------------------------------------------------------------------
// `granhcs-gpu adapters`.

fn adapters_command(args: &[&str]) -> std::process::Output {
    Command::new(crate::common::bin_path())
        .arg("adapters")
        .args(args)
        .output()
        .expect("the binary runs")
}

#[test]
fn adapters_table_lists_every_adapter_and_marks_the_chosen_one() {
    let Some(ctx) = gpu_or_skip("adapters_table_lists_every_adapter_and_marks_the_chosen_one")
    else {
        return;
    };
    let out = adapters_command(&[]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{out:?}");
    assert!(
        out.stderr.is_empty(),
        "stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let lines: Vec<&str> = stdout.lines().collect();
    for column in [
        "name",
        "backend",
        "type",
        "driver",
        "f64",
        "max storage binding",
        "max workgroup",
    ] {
        assert!(
            lines[0].contains(column),
            "header lacks {column}: {}",
            lines[0]
        );
    }
    assert!(stdout.contains(&ctx.adapter.name), "{stdout}");
    assert_eq!(
        lines.iter().filter(|l| l.starts_with('*')).count(),
        1,
        "{stdout}"
    );
    assert!(lines.last().unwrap().starts_with("chosen: #"), "{stdout}");
    // The dem-gpu speed auto assumes: measured for a software driver, labelled an estimate for
    // hardware.
    let speed = lines[lines.len() - 2];
    assert!(speed.starts_with("speed: "), "{stdout}");
    let software = ctx.adapter.device_type == granhcs_gpu::gpu::DeviceKind::Cpu;
    let word = if software { "measured" } else { "estimate" };
    assert!(speed.contains(word), "{speed}");
}

#[test]
fn adapters_json_has_every_documented_key_in_order() {
    let Some(ctx) = gpu_or_skip("adapters_json_has_every_documented_key_in_order") else {
        return;
    };
    let out = adapters_command(&["--format", "json"]);
    assert!(out.status.success(), "{out:?}");
    let value: serde_json::Value = serde_json::from_slice(&out.stdout).expect("valid JSON");
    let top: Vec<&str> = value
        .as_object()
        .unwrap()
        .keys()
        .map(String::as_str)
        .collect();
    assert_eq!(top, ["adapters", "chosen", "reason"]);
    let adapters = value["adapters"].as_array().unwrap();
    assert!(!adapters.is_empty());
    for (i, a) in adapters.iter().enumerate() {
        let keys: Vec<&str> = a.as_object().unwrap().keys().map(String::as_str).collect();
        assert_eq!(
            keys,
            [
                "index",
                "name",
                "backend",
                "device_type",
                "driver",
                "driver_info",
                "vendor_id",
                "device_id",
                "shader_f64",
                "max_storage_buffer_binding_size",
                "max_compute_workgroup_size",
                "max_compute_invocations_per_workgroup",
            ]
        );
        assert_eq!(a["index"], i);
        assert!(a["shader_f64"].is_boolean());
        assert_eq!(a["max_compute_workgroup_size"].as_array().unwrap().len(), 3);
    }
    let chosen = value["chosen"].as_u64().unwrap() as usize;
    assert_eq!(adapters[chosen]["name"], ctx.adapter.name.as_str());
    assert_eq!(adapters[chosen]["shader_f64"], ctx.has_f64());
    assert!(!value["reason"].as_str().unwrap().is_empty());
}

#[test]
fn adapters_with_an_unknown_name_exits_2_naming_adapter_and_the_choices() {
    let Some(ctx) =
        gpu_or_skip("adapters_with_an_unknown_name_exits_2_naming_adapter_and_the_choices")
    else {
        return;
    };
    let out = adapters_command(&["--adapter", "no such adapter 42"]);
    assert_eq!(out.status.code(), Some(2), "{out:?}");
    assert!(out.stdout.is_empty());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    assert!(
        stderr.starts_with("error: --adapter: 'no such adapter 42'"),
        "{stderr}"
    );
    assert!(stderr.contains(&ctx.adapter.name), "{stderr}");
}

#[test]
fn adapters_with_no_adapter_exits_1_and_says_how_to_get_one() {
    // WGPU_BACKEND=noop selects only wgpu's no-op backend, which this build does not compile:
    // wgpu then sees no adapter on any machine. No device is used, so no lock is needed.
    let out = Command::new(crate::common::bin_path())
        .arg("adapters")
        .env("WGPU_BACKEND", "noop")
        .output()
        .expect("the binary runs");
    assert_eq!(out.status.code(), Some(1), "{out:?}");
    assert!(out.stdout.is_empty());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    assert!(
        stderr.starts_with("error: no GPU adapter found"),
        "{stderr}"
    );
    assert!(
        stderr.contains("apt-get install mesa-vulkan-drivers"),
        "{stderr}"
    );
}
