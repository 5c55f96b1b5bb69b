//! dem-gpu's kernel registry, written once: the `dem_kernels!` table below gives every kernel's
//! WGSL file (included into the program), its bindings ([`DemKernel::bindings`], in `@binding`
//! order, with the shader's name and WGSL type of each: the kernel file's `#bindings` line
//! becomes their declarations, [`DemKernel::declarations`], so a shader never restates them),
//! the test that compares it with its CPU counterpart
//! ([`DemKernel::compared_by`]), its pipeline variants (override constants), and from those the
//! list [`DEM_KERNELS`] and the pipelines [`DemKernels`], built once per device and precision.
//!
//! Every kernel shares its name with its file in `shaders/` and, where it has one, with its CPU
//! mirror in `src/dem/cpu/mirror/` (STYLE principle 1). Tests in tests/all/gpu.rs check, with
//! naga, that each kernel uses every binding declared here (and writes each `ReadWrite` one),
//! that no kernel file declares a binding of its own, that `shaders/` holds exactly these
//! kernels, and that each named comparison test exists.

use crate::gpu::kernels::{compile_source, compile_with, CompiledKernel};
use crate::gpu::shaders;
use crate::gpu::shaders::Kernel;
use crate::gpu::{GpuContext, GpuError};
use crate::precision::Precision;

use super::variants::{GpuVariants, WIDE_REDUCE_INVOCATIONS, WIDE_REDUCE_PER_INVOCATION};

/// How a kernel binds one buffer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Binding {
    /// `var<uniform>`.
    Uniform,
    /// `var<storage, read>`.
    Read,
    /// `var<storage, read_write>`.
    ReadWrite,
}

use Binding::{Read, ReadWrite, Uniform};

/// One kernel of the engine: its WGSL file, its bindings in `@binding` order (0, 1, …) with the
/// shader's names for them, the test that compares it with its CPU counterpart, and whether
/// that counterpart is a mirror file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DemKernel {
    /// The file in `shaders/` (entry point `main`).
    pub kernel: Kernel,
    /// The bindings of group 0, in order.
    pub bindings: &'static [Binding],
    /// The shader's name of each binding, in the same order (what dem-gpu's cost model,
    /// `crate::bench::gpu_cost`, names its accesses by).
    pub names: &'static [&'static str],
    /// The WGSL type of each binding, in the same order (`GridParams`, `array<vec4<real>>`, …).
    pub types: &'static [&'static str],
    /// The test function (in tests/all/) that checks this kernel against its CPU mirror or the
    /// host logic it replaces.
    pub compared_by: &'static str,
    /// Whether it has a CPU mirror, `src/dem/cpu/mirror/<name>.rs` (the mirror rule); without
    /// one, `compared_by` holds it to the unfused path or host decision it replaces.
    pub mirrored: bool,
}

impl DemKernel {
    /// The binding named `name` in the shader: its number and kind.
    pub fn binding(&self, name: &str) -> Option<(u32, Binding)> {
        let i = self.names.iter().position(|n| *n == name)?;
        Some((i as u32, self.bindings[i]))
    }

    /// The WGSL declarations of the bindings, one line each in `@binding` order (`@group(0)
    /// @binding(i) var<…> name: type;`): what the kernel file's `#bindings` line stands for.
    pub fn declarations(&self) -> String {
        let mut out = String::new();
        for (i, ((binding, name), ty)) in self
            .bindings
            .iter()
            .zip(self.names)
            .zip(self.types)
            .enumerate()
        {
            let space = match binding {
                Uniform => "uniform",
                Read => "storage, read",
                ReadWrite => "storage, read_write",
            };
            out.push_str(&format!(
                "@group(0) @binding({i}) var<{space}> {name}: {ty};\n"
            ));
        }
        out
    }

    /// The complete source of `kernel_source` (this kernel's file, or a variant of its text) at
    /// `precision`, its `#bindings` line replaced by [`Self::declarations`]
    /// ([`shaders::compose`]).
    pub fn compose(&self, kernel_source: &str, precision: Precision) -> String {
        shaders::compose(kernel_source, &self.declarations(), precision)
    }
}

/// The registry: for each kernel, its doc line, `name: CONST [binding: Kind "wgsl type", …]
/// compared_by "test" mirror true|false` (the bindings named as in the shader, which reads them
/// by these names), then its pipeline variants `variant(OVERRIDE = value)` sharing its layout.
/// The file is `shaders/<name>.wgsl`; the pipeline field of [`DemKernels`] is `<name>`.
macro_rules! dem_kernels {
    ($(
        $(#[$attr:meta])*
        $name:ident: $konst:ident [$($bname:ident: $binding:ident $ty:literal),* $(,)?]
        compared_by $test:literal mirror $mirror:literal
        $(, $(#[$vattr:meta])* $variant:ident($key:literal = $value:literal))*;
    )*) => {
        $(
            $(#[$attr])*
            pub const $konst: DemKernel = DemKernel {
                kernel: Kernel {
                    file: concat!(stringify!($name), ".wgsl"),
                    source: include_str!(concat!(
                        env!("CARGO_MANIFEST_DIR"), "/shaders/", stringify!($name), ".wgsl"
                    )),
                },
                bindings: &[$($binding),*],
                names: &[$(stringify!($bname)),*],
                types: &[$($ty),*],
                compared_by: $test,
                mirrored: $mirror,
            };
        )*

        /// Every kernel of the engine, in registry order.
        pub const DEM_KERNELS: &[DemKernel] = &[$($konst),*];

        /// Every pipeline of the engine by its [`DemKernels`] field name (a kernel, or a variant
        /// of one, which has its kernel's bindings), in registry order.
        pub const DEM_PIPELINES: &[(&str, DemKernel)] = &[
            $(
                (stringify!($name), $konst),
                $((stringify!($variant), $konst),)*
            )*
        ];

        /// Every pipeline of the engine at one precision, built once per device: one field per
        /// kernel of the registry, with its name, and one per variant.
        #[derive(Debug)]
        pub struct DemKernels {
            precision: Precision,
            variants: GpuVariants,
            /// Particles each `reduce_particles` invocation sums (its `PER_INVOCATION`).
            reduce_per_invocation: u32,
            $(
                #[doc = concat!("`", stringify!($name), ".wgsl` ([`", stringify!($konst), "`]).")]
                pub $name: DemPipeline,
                $(
                    $(#[$vattr])*
                    pub $variant: DemPipeline,
                )*
            )*
        }

        impl DemKernels {
            /// Build every pipeline of the registry at `precision` (see [`DemKernels::new`]).
            fn build_all(
                ctx: &GpuContext,
                precision: Precision,
                variants: GpuVariants,
            ) -> Result<Self, GpuError> {
                $(
                    let declarations = $konst.declarations();
                    let $name = {
                        let layout = layout(&ctx.device, &$konst);
                        let constants = variant_constants(stringify!($name), variants);
                        let compiled = compile_with(
                            ctx,
                            $konst.kernel,
                            &declarations,
                            precision,
                            &layout,
                            &constants,
                        )?;
                        DemPipeline { kernel: $konst, layout, compiled }
                    };
                    $(
                        // The kernel's own layout, so that its bind groups serve both pipelines.
                        let $variant = DemPipeline {
                            kernel: $konst,
                            layout: $name.layout.clone(),
                            compiled: compile_with(
                                ctx,
                                $konst.kernel,
                                &declarations,
                                precision,
                                &$name.layout,
                                &[
                                    variant_constants(stringify!($name), variants),
                                    vec![($key, $value)],
                                ]
                                .concat(),
                            )?,
                        };
                    )*
                )*
                Ok(Self {
                    precision,
                    variants,
                    reduce_per_invocation: 0,
                    $($name, $($variant,)*)*
                })
            }
        }
    };
}

dem_kernels! {
    /// `cell_count`: each particle's cell and a slot in it (cell counts atomic).
    cell_count: CELL_COUNT [
        grid: Uniform "GridParams", sim: Uniform "SimParams", positions: Read "array<vec4<real>>",
        cell_of: ReadWrite "array<u32>", cell_slot: ReadWrite "array<u32>",
        cell_counts: ReadWrite "array<atomic<u32>>",
    ]
        compared_by "every_dem_gpu_kernel_matches_dem_cpu_in_f32" mirror true;
    /// `cell_rank`: the deterministic slot, the rank of index within the cell.
    cell_rank: CELL_RANK [
        grid: Uniform "GridParams", cell_of: Read "array<u32>", cell_start: Read "array<u32>",
        sorted_index: Read "array<u32>", cell_slot: ReadWrite "array<u32>",
    ]
        compared_by "every_dem_gpu_kernel_matches_dem_cpu_in_f32" mirror true;
    /// `cell_scan`: one level of the exclusive scan (its input zeroed as read).
    cell_scan: CELL_SCAN [
        params: Uniform "PassParams", input: ReadWrite "array<u32>", output: ReadWrite "array<u32>",
        block_sums: ReadWrite "array<u32>",
    ]
        compared_by "the_multi_level_scan_is_exact_for_one_two_and_three_levels" mirror true;
    /// `cell_scatter`: the sorted index from each particle's cell start and slot.
    cell_scatter: CELL_SCATTER [
        grid: Uniform "GridParams", cell_of: Read "array<u32>", cell_slot: Read "array<u32>",
        cell_start: Read "array<u32>", sorted_index: ReadWrite "array<u32>",
    ]
        compared_by "every_dem_gpu_kernel_matches_dem_cpu_in_f32" mirror true;
    /// `reorder`: six per-particle buffers gathered in sorted order, sources then destinations.
    reorder: REORDER [
        grid: Uniform "GridParams", index: Read "array<u32>",
        src_positions: Read "array<vec4<real>>", src_velocities: Read "array<vec4<real>>",
        src_forces: Read "array<vec4<real>>", src_collisions: Read "array<u32>",
        src_max_overlap: Read "array<real>", src_particle_id: Read "array<u32>",
        dst_positions: ReadWrite "array<vec4<real>>", dst_velocities: ReadWrite "array<vec4<real>>",
        dst_forces: ReadWrite "array<vec4<real>>", dst_collisions: ReadWrite "array<u32>",
        dst_max_overlap: ReadWrite "array<real>", dst_particle_id: ReadWrite "array<u32>",
    ]
        compared_by "every_dem_gpu_kernel_matches_dem_cpu_in_f32" mirror true;
    /// `neighbour_build`: the lists within d + skin (stats atomic; word 0: largest count).
    neighbour_build: NEIGHBOUR_BUILD [
        grid: Uniform "GridParams", sim: Uniform "SimParams", positions: Read "array<vec4<real>>",
        cell_start: Read "array<u32>", neighbour_count: ReadWrite "array<u32>",
        neighbours: ReadWrite "array<u32>", position_at_build: ReadWrite "array<vec4<real>>",
        displacement: ReadWrite "array<vec4<real>>", stats: ReadWrite "array<atomic<u32>>",
    ]
        compared_by "every_dem_gpu_kernel_matches_dem_cpu_in_f32" mirror true;
    /// `contact_forces`: spring-dashpot forces over the lists, contacts, collisions, overlap.
    contact_forces: CONTACT_FORCES [
        grid: Uniform "GridParams", sim: Uniform "SimParams", positions: Read "array<vec4<real>>",
        velocities: Read "array<vec4<real>>", neighbour_count: Read "array<u32>",
        neighbours: Read "array<u32>", forces: ReadWrite "array<vec4<real>>",
        contacts: ReadWrite "array<u32>", collisions: ReadWrite "array<u32>",
        max_overlap: ReadWrite "array<real>",
    ]
        compared_by "every_dem_gpu_kernel_matches_dem_cpu_in_f32" mirror true;
    /// `kick_drift`: half kick and drift, with the displacements of the rebuild decision (stats
    /// atomic; word 3: the rebuild flag).
    kick_drift: KICK_DRIFT [
        grid: Uniform "GridParams", sim: Uniform "SimParams", forces: Read "array<vec4<real>>",
        velocities: ReadWrite "array<vec4<real>>", positions: ReadWrite "array<vec4<real>>",
        displacement: ReadWrite "array<vec4<real>>", displacement_sq: ReadWrite "array<real>",
        stats: ReadWrite "array<atomic<u32>>", position_at_build: Read "array<vec4<real>>",
    ]
        compared_by "every_dem_gpu_kernel_matches_dem_cpu_in_f32" mirror true,
        /// [`KICK_DRIFT`] with `KICK_FIRST = true`: the previous step's kick, then kick_drift
        /// (the same bind groups as `kick_drift`).
        kick_kick_drift("KICK_FIRST" = 1.0);
    /// `kick`: the second half kick.
    kick: KICK [
        grid: Uniform "GridParams", sim: Uniform "SimParams", forces: Read "array<vec4<real>>",
        velocities: ReadWrite "array<vec4<real>>",
    ]
        compared_by "every_dem_gpu_kernel_matches_dem_cpu_in_f32" mirror true;
    /// `force_kick_drift`: force, both half kicks and the next drift in one pass (positions at
    /// build carry the list lengths; stats atomic; word 3: the rebuild flag).
    force_kick_drift: FORCE_KICK_DRIFT [
        grid: Uniform "GridParams", sim: Uniform "SimParams", positions: Read "array<vec4<real>>",
        velocities: Read "array<vec4<real>>", position_at_build: Read "array<vec4<real>>",
        neighbours: Read "array<u32>", forces: ReadWrite "array<vec4<real>>",
        contacts: ReadWrite "array<u32>", collisions: ReadWrite "array<u32>",
        max_overlap: ReadWrite "array<real>", positions_out: ReadWrite "array<vec4<real>>",
        velocities_out: ReadWrite "array<vec4<real>>", stats: ReadWrite "array<atomic<u32>>",
    ]
        compared_by "fused_steps_equal_unfused_steps" mirror false,
        /// [`FORCE_KICK_DRIFT`] with `DRIFT = false`: force and the first kick only (the step
        /// before a check; the same bind groups as `force_kick_drift`).
        force_kick("DRIFT" = 0.0);
    /// `rescale`: velocities to T0 from the final reduction, recorded in the history.
    rescale: RESCALE [
        grid: Uniform "GridParams", sim: Uniform "SimParams", reduction: Read "array<vec4<real>>",
        stats: Read "array<u32>", velocities: ReadWrite "array<vec4<real>>",
        history_real: ReadWrite "array<vec4<real>>",
    ]
        compared_by "a_run_of_1000_steps_matches_dem_cpu_within_1e_9_in_f64" mirror true;
    /// `reduce_particles`: per-workgroup partial sums (max overlap reset; the last totals are
    /// the reference of the a2 moments; positions for the NaN check).
    reduce_particles: REDUCE_PARTICLES [
        grid: Uniform "GridParams", velocities: Read "array<vec4<real>>",
        contacts: Read "array<u32>", collisions: Read "array<u32>",
        max_overlap: ReadWrite "array<real>", partials_real: ReadWrite "array<vec4<real>>",
        partials_u32: ReadWrite "array<vec4<u32>>", last_totals: Read "array<vec4<real>>",
        positions: Read "array<vec4<real>>",
    ]
        compared_by "every_dem_gpu_kernel_matches_dem_cpu_in_f32" mirror true;
    /// `reduce_final`: one level of the partial sums, the last into the history (stats atomic;
    /// word 2: reductions recorded).
    reduce_final: REDUCE_FINAL [
        params: Uniform "PassParams", in_real: Read "array<vec4<real>>",
        in_u32: Read "array<vec4<u32>>", out_real: ReadWrite "array<vec4<real>>",
        out_u32: ReadWrite "array<vec4<u32>>", history_real: ReadWrite "array<vec4<real>>",
        history_u32: ReadWrite "array<vec4<u32>>", stats: ReadWrite "array<atomic<u32>>",
    ]
        compared_by "every_dem_gpu_kernel_matches_dem_cpu_in_f32" mirror true,
        /// [`REDUCE_FINAL`] with `COUNT_ONLY = true`: counts a check in stats word 2 and
        /// nothing else; recorded after the last pass with the `per_replica_reduce` variant
        /// (the same bind group as that pass).
        reduce_count("COUNT_ONLY" = 1.0);
    /// `rebuild_test`: the rebuild's indirect dispatch arguments from the flag (stats atomic;
    /// word 1: rebuilds, word 3: the rebuild flag, consumed).
    rebuild_test: REBUILD_TEST [
        full_args: Read "array<u32>", dispatch_args: ReadWrite "array<u32>",
        stats: ReadWrite "array<atomic<u32>>",
    ]
        compared_by "every_dem_gpu_kernel_matches_dem_cpu_in_f32" mirror false;
    /// `cpp_gate`: the gated dispatches' arguments from the collisions against the goal
    /// (collisions low, high; replicas).
    cpp_gate: CPP_GATE [
        reduction_u32: Read "array<vec4<u32>>", goal: Read "array<u32>",
        gate_args: ReadWrite "array<u32>",
    ]
        compared_by "advance_to_cpp_stops_at_the_same_check_in_one_submit" mirror false;
    /// `structure_factor`: per-workgroup partial mode sums of ρ̂ and p̂.
    structure_factor: STRUCTURE_FACTOR [
        grid: Uniform "GridParams", sim: Uniform "SimParams", modes: Read "array<vec4<u32>>",
        positions: Read "array<vec4<real>>", velocities: Read "array<vec4<real>>",
        partials: ReadWrite "array<vec4<real>>",
    ]
        compared_by "gpu_mode_sums_equal_the_cpu_direct_sum_within_f32_tolerance" mirror false;
    /// `structure_factor_sum`: the partial sums added (n = workgroups).
    structure_factor_sum: STRUCTURE_FACTOR_SUM [
        params: Uniform "PassParams", partials: Read "array<vec4<real>>",
        sums: ReadWrite "array<vec4<real>>",
    ]
        compared_by "gpu_mode_sums_equal_the_cpu_direct_sum_within_f32_tolerance" mirror false;
}

/// A compiled kernel of the engine with its bind-group layout.
#[derive(Debug)]
pub struct DemPipeline {
    /// What it is.
    pub kernel: DemKernel,
    /// Its layout, from [`DemKernel::bindings`].
    pub layout: wgpu::BindGroupLayout,
    /// The pipeline and workgroup size.
    pub compiled: CompiledKernel,
}

impl DemPipeline {
    /// A bind group of `buffers`, one per binding in order (the one place a kernel's buffers are
    /// bound). Panics if the count differs: that is a bug in the caller, not an input error.
    pub fn bind(&self, device: &wgpu::Device, buffers: &[&wgpu::Buffer]) -> wgpu::BindGroup {
        assert_eq!(
            buffers.len(),
            self.kernel.bindings.len(),
            "{}: wrong number of buffers",
            self.kernel.kernel.file
        );
        let entries: Vec<wgpu::BindGroupEntry> = buffers
            .iter()
            .enumerate()
            .map(|(i, b)| wgpu::BindGroupEntry {
                binding: i as u32,
                resource: b.as_entire_binding(),
            })
            .collect();
        device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some(self.kernel.kernel.file),
            layout: &self.layout,
            entries: &entries,
        })
    }

    /// The workgroup size (x) read from the WGSL.
    pub fn workgroup_size(&self) -> u32 {
        self.compiled.workgroup_size
    }
}

/// The bind-group layout of `kernel`.
pub fn layout(device: &wgpu::Device, kernel: &DemKernel) -> wgpu::BindGroupLayout {
    let entries: Vec<wgpu::BindGroupLayoutEntry> = kernel
        .bindings
        .iter()
        .enumerate()
        .map(|(i, b)| wgpu::BindGroupLayoutEntry {
            binding: i as u32,
            visibility: wgpu::ShaderStages::COMPUTE,
            ty: wgpu::BindingType::Buffer {
                ty: match b {
                    Uniform => wgpu::BufferBindingType::Uniform,
                    Read => wgpu::BufferBindingType::Storage { read_only: true },
                    ReadWrite => wgpu::BufferBindingType::Storage { read_only: false },
                },
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        })
        .collect();
    device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some(kernel.kernel.file),
        entries: &entries,
    })
}

impl DemKernels {
    /// Compile every kernel at `precision`. f64 needs `SHADER_F64` (else
    /// [`GpuError::F64Unsupported`]); a device that binds fewer storage buffers per kernel than
    /// `reorder` needs is [`GpuError::InvalidInput`].
    /// The variants are [`GpuVariants::from_env`]'s (an unknown name is an error).
    pub fn new(ctx: &GpuContext, precision: Precision) -> Result<Self, GpuError> {
        Self::with_variants(ctx, precision, GpuVariants::from_env()?)
    }

    /// As [`Self::new`], with the variants given.
    pub fn with_variants(
        ctx: &GpuContext,
        precision: Precision,
        variants: GpuVariants,
    ) -> Result<Self, GpuError> {
        if !ctx.supports(precision) {
            return Err(GpuError::F64Unsupported {
                adapter: ctx.adapter.name.clone(),
            });
        }
        let limit = ctx.limits().max_storage_buffers_per_shader_stage;
        for k in DEM_KERNELS {
            let storage = k.bindings.iter().filter(|b| **b != Uniform).count() as u32;
            if storage > limit {
                return Err(GpuError::InvalidInput(format!(
                    "{} binds {storage} storage buffers; the adapter '{}' allows {limit}",
                    k.kernel.file, ctx.adapter.name
                )));
            }
        }
        let mut kernels = Self::build_all(ctx, precision, variants)?;
        let source = reduce_particles_source(variants)?;
        let file = REDUCE_PARTICLES.kernel.file;
        let module = shaders::parse(
            file,
            &REDUCE_PARTICLES.compose(&source, precision),
            precision,
        )?;
        kernels.reduce_per_invocation = shaders::u32_constant(&module, "PER_INVOCATION")
            .ok_or_else(|| GpuError::ShaderCompile {
                shader: file.to_string(),
                precision: precision.wgsl_type(),
                message: "no `const PER_INVOCATION: u32` literal".to_string(),
            })?;
        if variants.wide_reduce {
            let layout = &kernels.reduce_particles.layout;
            let declarations = REDUCE_PARTICLES.declarations();
            kernels.reduce_particles.compiled =
                compile_source(ctx, file, &source, &declarations, precision, layout, &[])?;
        }
        Ok(kernels)
    }

    /// The A/B switches these kernels were built with (the engines record with them too).
    pub fn variants(&self) -> GpuVariants {
        self.variants
    }

    /// Particles per `reduce_particles` invocation: a workgroup sums its workgroup size times
    /// this many (the host sizes the partials by it).
    pub fn reduce_per_invocation(&self) -> u32 {
        self.reduce_per_invocation
    }

    /// The precision the kernels were built for.
    pub fn precision(&self) -> Precision {
        self.precision
    }
}

/// The text of `reduce_particles.wgsl` for `variants`: the file as it is, or with `wide_reduce`
/// its two size constants rewritten to [`WIDE_REDUCE_INVOCATIONS`] invocations of
/// [`WIDE_REDUCE_PER_INVOCATION`] particles (an error if the file no longer has those lines).
pub fn reduce_particles_source(variants: GpuVariants) -> Result<String, GpuError> {
    let source = REDUCE_PARTICLES.kernel.source;
    if !variants.wide_reduce {
        return Ok(source.to_string());
    }
    let lines = [
        (
            "const WG_SIZE: u32 = 64u;".to_string(),
            format!("const WG_SIZE: u32 = {WIDE_REDUCE_INVOCATIONS}u;"),
        ),
        (
            "const PER_INVOCATION: u32 = 64u;".to_string(),
            format!("const PER_INVOCATION: u32 = {WIDE_REDUCE_PER_INVOCATION}u;"),
        ),
    ];
    let mut out = source.to_string();
    for (old, new) in &lines {
        if out.matches(old.as_str()).count() != 1 {
            return Err(GpuError::InvalidInput(format!(
                "wide_reduce: reduce_particles.wgsl must have the line `{old}` once"
            )));
        }
        out = out.replace(old.as_str(), new);
    }
    Ok(out)
}

/// The override constants that `variants` sets in the kernel `name`: `SLOT_MAJOR` in the three
/// kernels that touch the neighbour lists, `PER_REPLICA` in the two that finish a batch's
/// check (only those declare them).
fn variant_constants(name: &str, variants: GpuVariants) -> Vec<(&'static str, f64)> {
    let lists = ["neighbour_build", "contact_forces", "force_kick_drift"];
    let finish = ["reduce_final", "cpp_gate"];
    let mut constants = Vec::new();
    if variants.slot_major && lists.contains(&name) {
        constants.push(("SLOT_MAJOR", 1.0));
    }
    if variants.per_replica_reduce && finish.contains(&name) {
        constants.push(("PER_REPLICA", 1.0));
    }
    constants
}
