//! The GPU module: adapter choice (pure, no device), shader validation, struct layouts and the
//! kernel registry (naga, no device), compile errors (device; lavapipe in CI), and the `adapters`
//! command.
//!
//! Tests that need a device take it from `common::gpu_or_skip`, which also serialises them.

use std::process::Command;

use granhcs_gpu::dem::gpu::kernels::{Binding, DemKernel, DEM_KERNELS, KICK};
use granhcs_gpu::dem::gpu::params::{
    sim_params_layout, Member, GRID_PARAMS_LAYOUT, PASS_PARAMS_LAYOUT,
};
use granhcs_gpu::error::InputError;
use granhcs_gpu::gpu::adapters::{select_adapter, AdapterDescription, DeviceKind, SelectError};
use granhcs_gpu::gpu::kernels::{compile_with, dispatch_grid};
use granhcs_gpu::gpu::shaders::{self, Kernel};
use granhcs_gpu::gpu::GpuError;
use granhcs_gpu::precision::Precision;
use wgpu::naga;

use crate::common::gpu_or_skip;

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
fn device_kinds_rank_in_the_documented_order() {
    let order = [
        DeviceKind::DiscreteGpu,
        DeviceKind::IntegratedGpu,
        DeviceKind::VirtualGpu,
        DeviceKind::Cpu,
        DeviceKind::Other,
    ];
    for pair in order.windows(2) {
        assert!(pair[0].rank() < pair[1].rank(), "{pair:?}");
    }
}

#[test]
fn a_single_adapter_is_chosen_and_says_so() {
    let list = [adapter("llvmpipe (LLVM 15.0.6, 256 bits)", DeviceKind::Cpu)];
    let choice = select_adapter(&list, None).unwrap();
    assert_eq!(choice.index, 0);
    assert!(choice.reason.contains("only adapter"), "{}", choice.reason);
}

#[test]
fn an_empty_adapter_list_is_no_adapter() {
    assert_eq!(select_adapter(&[], None), Err(SelectError::NoAdapter));
    assert_eq!(select_adapter(&[], Some("x")), Err(SelectError::NoAdapter));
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

/// Every kernel compiled into the program: the registry's files.
fn kernel_files() -> Vec<Kernel> {
    DEM_KERNELS.iter().map(|k| k.kernel).collect()
}

/// The registry's kernel of the file `file`.
fn registered(file: &str) -> &'static DemKernel {
    DEM_KERNELS
        .iter()
        .find(|k| k.kernel.file == file)
        .unwrap_or_else(|| panic!("{file}: not in the registry"))
}

#[test]
fn every_wgsl_file_in_shaders_validates_with_naga_in_f32_and_f64() {
    let files = wgsl_files();
    assert!(files.iter().any(|(name, _)| name == "common.wgsl"));
    for (name, text) in &files {
        for precision in [Precision::F32, Precision::F64] {
            let source = if name == "common.wgsl" {
                // The shared declarations alone: the f64 substitution applied to an empty kernel.
                shaders::compose("", "", precision)
            } else {
                registered(name).compose(text, precision)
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
    for registered in DEM_KERNELS {
        let kernel = registered.kernel;
        for precision in [Precision::F32, Precision::F64] {
            let source = registered.compose(kernel.source, precision);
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
            let mut listed: Vec<&str> = kernel_files().iter().map(|k| k.file).collect();
            listed.sort();
            listed
        },
        "shaders/ and the registry dem::gpu::kernels::DEM_KERNELS list different kernels"
    );
    for (name, text) in &files {
        assert!(
            text.starts_with("// "),
            "{name}: must open with a comment saying what it does"
        );
        // The bindings are declared once, by the registry: a kernel file names them with its
        // one `#bindings` line and declares none of its own (nor does common.wgsl).
        assert!(!text.contains("@binding"), "{name}: a binding of its own");
        let marks = text
            .lines()
            .filter(|l| l.trim() == shaders::BINDINGS_LINE)
            .count();
        let want = usize::from(name != "common.wgsl");
        assert_eq!(marks, want, "{name}: `{}` lines", shaders::BINDINGS_LINE);
    }
    for (name, text) in kernels {
        let kernel = kernel_files().into_iter().find(|k| k.file == name).unwrap();
        assert_eq!(kernel.source, text.as_str(), "{name}: stale include_str!");
        assert!(text.contains("const WG_SIZE"), "{name}: const WG_SIZE");
        assert!(
            text.contains("arrayLength("),
            "{name}: needs an arrayLength bounds guard"
        );
        let module = shaders::parse(
            name,
            &registered(name).compose(text, Precision::F32),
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
    let module = shaders::parse(
        "common.wgsl",
        &shaders::compose("", "", precision),
        precision,
    )
    .unwrap();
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

/// Where `kernel`'s composed source and its registry entry disagree, one line each: naga's error
/// if the shader does not compile with the declarations generated for it (a name it reads that
/// the registry lacks, a type it uses otherwise, a write to a binding declared `Read`), else a
/// binding that is not the registry's (number, name, kind), one the shader never reads or
/// writes (a query such as `arrayLength` alone is no use), one declared `ReadWrite` that it
/// never writes.
fn binding_disagreements(kernel: &DemKernel) -> Vec<String> {
    let file = kernel.kernel.file;
    let source = kernel.compose(kernel.kernel.source, Precision::F32);
    let module = match shaders::parse(file, &source, Precision::F32) {
        Ok(module) => module,
        Err(err) => return vec![err.to_string()],
    };
    let info = naga::valid::Validator::new(
        naga::valid::ValidationFlags::all(),
        shaders::capabilities(Precision::F32),
    )
    .validate(&module)
    .expect("parse validated it");
    let main = module
        .entry_points
        .iter()
        .position(|ep| ep.name == shaders::ENTRY_POINT)
        .expect("an entry point main");
    let uses = info.get_entry_point(main);
    let mut found: Vec<(u32, String, Binding, naga::valid::GlobalUse)> = module
        .global_variables
        .iter()
        .filter_map(|(handle, var)| {
            let binding = var.binding.as_ref()?;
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
            assert_eq!(binding.group, 0, "{file}: only group 0 is generated");
            let name = var.name.clone().unwrap_or_default();
            Some((binding.binding, name, kind, uses[handle]))
        })
        .collect();
    found.sort_by_key(|(b, ..)| *b);
    let mut out = Vec::new();
    let declared: Vec<(u32, String, Binding)> = kernel
        .bindings
        .iter()
        .zip(kernel.names)
        .enumerate()
        .map(|(i, (&b, &name))| (i as u32, name.to_string(), b))
        .collect();
    let composed: Vec<(u32, String, Binding)> = found
        .iter()
        .map(|(b, name, kind, _)| (*b, name.clone(), *kind))
        .collect();
    if composed != declared {
        out.push(format!(
            "{file}: bindings {composed:?}, registry {declared:?}"
        ));
    }
    use naga::valid::GlobalUse;
    for (_, name, kind, used) in &found {
        if !used.intersects(GlobalUse::READ | GlobalUse::WRITE) {
            out.push(format!("{file}: `{name}` is never read or written"));
        }
        if *kind == Binding::ReadWrite && !used.contains(GlobalUse::WRITE) {
            out.push(format!(
                "{file}: `{name}` is declared ReadWrite and never written"
            ));
        }
    }
    out
}

#[test]
fn every_kernel_uses_its_registered_bindings_as_declared() {
    // The registry's declarations are the only ones (the house-style test above forbids a
    // kernel's own): each kernel compiles with them, and reads or writes every binding it is
    // given, writing each that is ReadWrite.
    for kernel in DEM_KERNELS {
        assert_eq!(binding_disagreements(kernel), Vec::<String>::new());
    }
}

#[test]
fn a_registry_entry_that_disagrees_with_its_shader_is_caught() {
    // The check above against doctored copies of `kick`'s entry (grid, sim, forces: Read,
    // velocities: ReadWrite): each way a registry and a shader can part is reported.
    let doctored = |bindings: &'static [Binding], names: &'static [&'static str]| DemKernel {
        bindings,
        names,
        types: &[
            "GridParams",
            "SimParams",
            "array<vec4<real>>",
            "array<vec4<real>>",
            "array<u32>",
        ],
        ..KICK
    };
    use Binding::{Read, ReadWrite, Uniform};
    static ALL: [Binding; 5] = [Uniform, Uniform, Read, ReadWrite, Read];
    static NAMES: [&str; 5] = ["grid", "sim", "forces", "velocities", "spare"];
    let (all, names) = (&ALL, &NAMES);
    assert_eq!(
        binding_disagreements(&doctored(&all[..4], &names[..4])),
        Vec::<String>::new()
    );
    // A binding the shader never uses.
    let extra = binding_disagreements(&doctored(all, names));
    assert!(
        extra.iter().any(|l| l.contains("`spare` is never read")),
        "{extra:?}"
    );
    // Declared ReadWrite, only read.
    let wide = binding_disagreements(&doctored(
        &[Uniform, Uniform, ReadWrite, ReadWrite],
        &names[..4],
    ));
    assert!(
        wide.iter()
            .any(|l| l.contains("`forces` is declared ReadWrite")),
        "{wide:?}"
    );
    // Declared Read, written: naga refuses the store.
    let narrow = binding_disagreements(&doctored(&[Uniform, Uniform, Read, Read], &names[..4]));
    assert!(narrow.iter().any(|l| l.contains("kick.wgsl")), "{narrow:?}");
    // A name the shader reads that the registry lacks (misspelt): naga refuses it.
    static RENAMED: [&str; 4] = ["grid", "sim", "force", "velocities"];
    let missing = binding_disagreements(&doctored(&all[..4], &RENAMED));
    assert!(missing.iter().any(|l| l.contains("forces")), "{missing:?}");
}

#[test]
fn every_piece_of_shaders_include_is_listed_used_and_expanded() {
    // The files of shaders/include/ are the table `shaders::INCLUDES` (same names, same text),
    // each is named by some kernel of the registry, and no composed kernel keeps an
    // `#include` line (a misspelt name would stay and fail naga at that line).
    let dir = shader_dir().join("include");
    let mut on_disk: Vec<(String, String)> = std::fs::read_dir(&dir)
        .expect("shaders/include/ exists")
        .map(|entry| entry.unwrap().path())
        .map(|path| {
            let name = path.file_name().unwrap().to_string_lossy().into_owned();
            (name, std::fs::read_to_string(&path).unwrap())
        })
        .collect();
    on_disk.sort();
    let mut listed: Vec<(String, String)> = shaders::INCLUDES
        .iter()
        .map(|(name, text)| (name.to_string(), text.to_string()))
        .collect();
    listed.sort();
    assert_eq!(on_disk, listed);
    for (name, _) in &listed {
        let line = format!("#include \"{name}\"");
        assert!(
            kernel_files()
                .iter()
                .any(|k| k.source.lines().any(|l| l.trim() == line)),
            "{name} is included by no kernel"
        );
    }
    for kernel in DEM_KERNELS {
        let source = kernel.compose(kernel.kernel.source, Precision::F32);
        assert!(
            !source.lines().any(|l| l.trim_start().starts_with('#')),
            "{}",
            kernel.kernel.file
        );
    }
}

#[test]
fn an_error_in_an_included_piece_names_the_piece_and_its_line() {
    // list_layout.wgsl reads the `grid` its kernel declares; included by a kernel that declares
    // none, naga fails inside the piece, at a line of the piece that reads `grid`.
    let kernel =
        "// lone\n#include \"list_layout.wgsl\"\n@compute @workgroup_size(64)\nfn main() {}\n";
    let err = shaders::parse(
        "lone.wgsl",
        &shaders::compose(kernel, "", Precision::F32),
        Precision::F32,
    )
    .unwrap_err();
    let message = err.to_string();
    let (_, piece) = shaders::INCLUDES
        .iter()
        .find(|(name, _)| *name == "list_layout.wgsl")
        .unwrap();
    let place = message
        .split("list_layout.wgsl:")
        .nth(1)
        .unwrap_or_else(|| panic!("{message}"));
    let line: usize = place.split(':').next().unwrap().parse().unwrap();
    assert!(
        piece.lines().nth(line - 1).unwrap().contains("grid"),
        "{message}"
    );
    // A line after an include is reported at its own line of the kernel file (line 6).
    let kernel = "// lone\n#include \"list_layout.wgsl\"\n\
                  @group(0) @binding(0) var<uniform> grid: GridParams;\n\
                  @compute @workgroup_size(64)\nfn main() {}\nlet_me_fail\n";
    let err = shaders::parse(
        "lone.wgsl",
        &shaders::compose(kernel, "", Precision::F32),
        Precision::F32,
    )
    .unwrap_err();
    assert!(err.to_string().contains("lone.wgsl:6:1:"), "{err}");
    // An error in the declarations put for `#bindings` (here an unknown type on the second)
    // names the kernel's `#bindings` and the declaration's line; a kernel line after it is
    // reported at its own line (line 4 of the file).
    let kernel = "// lone\n#bindings\n@compute @workgroup_size(64)\nfn main() {}\n";
    let bindings = "@group(0) @binding(0) var<uniform> grid: GridParams;\n\
                    @group(0) @binding(1) var<uniform> sim: NoSuchParams;\n";
    let source = shaders::compose(kernel, bindings, Precision::F32);
    let err = shaders::parse("lone.wgsl", &source, Precision::F32).unwrap_err();
    assert!(err.to_string().contains("lone.wgsl #bindings:2:"), "{err}");
    let kernel = "// lone\n#bindings\n@compute @workgroup_size(64)\nlet_me_fail\n";
    let source = shaders::compose(kernel, "", Precision::F32);
    let err = shaders::parse("lone.wgsl", &source, Precision::F32).unwrap_err();
    assert!(err.to_string().contains("lone.wgsl:4:1:"), "{err}");
}

#[test]
fn a_broken_kernel_is_a_shader_compile_error_naming_its_file_and_line() {
    // naga alone (no device): a type error on the kernel's third line.
    let broken = "// broken\n@compute @workgroup_size(64)\nfn main() { let x: u32 = 1.5; }\n";
    let source = shaders::compose(broken, "", Precision::F32);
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
    // Any layout serves: the kernel fails on its workgroup size before the layout matters.
    let layout = granhcs_gpu::dem::gpu::kernels::layout(&ctx.device, &KICK);
    let err = compile_with(&ctx, odd, "", Precision::F32, &layout, &[]).unwrap_err();
    assert!(
        matches!(&err, GpuError::ShaderCompile { shader, .. } if shader == "odd.wgsl"),
        "{err}"
    );
    // Valid WGSL that wgpu rejects at pipeline creation (a binding the layout lacks: `kick` has
    // bindings 0-3): caught by the error scope, not by wgpu's default handler (which would
    // panic).
    let unbound = shaders::Kernel {
        file: "unbound.wgsl",
        source: "// unbound\n@group(0) @binding(7) var<storage, read_write> x: array<f32>;\n\
                 @compute @workgroup_size(64)\nfn main() { x[0] = 1.0; }\n",
    };
    let err = compile_with(&ctx, unbound, "", Precision::F32, &layout, &[]).unwrap_err();
    assert!(
        matches!(&err, GpuError::ShaderCompile { shader, .. } if shader == "unbound.wgsl"),
        "{err}"
    );
    assert_eq!(err.to_string().lines().count(), 1, "{err}");
    println!("wgpu's message: {err}");
}

#[test]
fn every_registered_kernel_names_a_comparison_test_that_exists() {
    // The registry names, for each kernel, the test that compares it with its CPU counterpart;
    // that test must exist in tests/all/, and a kernel the registry says is mirrored has its
    // mirror file under its own name in src/dem/cpu/mirror/ (and no other has one).
    let root = crate::common::source_dir();
    let tests: String = std::fs::read_dir(root.join("tests/all"))
        .unwrap()
        .map(|e| std::fs::read_to_string(e.unwrap().path()).unwrap())
        .collect();
    for kernel in DEM_KERNELS {
        let test = kernel.compared_by;
        assert!(
            tests.contains(&format!("fn {test}()")),
            "{}: no test `{test}` in tests/all",
            kernel.kernel.file
        );
        let stem = kernel.kernel.file.trim_end_matches(".wgsl");
        let mirror = root.join(format!("src/dem/cpu/mirror/{stem}.rs"));
        assert_eq!(
            mirror.exists(),
            kernel.mirrored,
            "{}: mirror file {}",
            kernel.kernel.file,
            mirror.display()
        );
    }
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
