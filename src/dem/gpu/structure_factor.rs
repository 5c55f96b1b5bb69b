//! The mode amplitudes ρ̂(k), p̂(k) on the device (`structure_factor.wgsl` +
//! `structure_factor_sum.wgsl`): the buffers of one shell count, allocated once per engine and
//! reused for every sample, and the readback of 8 numbers per mode (positions never leave the
//! device). The CPU counterpart and control is [`crate::spectra::direct`].

use rustfft::num_complex::Complex64;

use crate::dem::params::GridParams;
use crate::gpu::kernels::dispatch_grid;
use crate::gpu::new_buffer;
use crate::spectra::{modes, ModeAmplitudes};

use super::buffers::{map_read, DemGpuBuffers};
use super::kernels::DemKernels;
use super::params::PassParams;

/// (m/2π) with m = 1, the prefactor of the amplitudes (as in `spectra::direct`).
const PREFACTOR: f64 = 1.0 / (2.0 * std::f64::consts::PI);

/// Device buffers and bind groups of the mode sums for shells 1..=`shells`.
#[derive(Debug)]
pub struct ModeSums {
    /// Shells summed.
    pub shells: usize,
    /// The half-space modes, in the order of [`modes::half_modes`].
    pub modes: Vec<modes::Mode>,
    partials: wgpu::Buffer,
    sums: wgpu::Buffer,
    staging: wgpu::Buffer,
    accumulate: wgpu::BindGroup,
    sum: wgpu::BindGroup,
    grid: (u32, u32),
    sum_grid: (u32, u32),
    replicas: usize,
    // Kept alive for the bind groups.
    _mode_buffer: wgpu::Buffer,
    _params: wgpu::Buffer,
}

impl ModeSums {
    /// Buffers for the modes of shells 1..=`shells` over the particles of `b` (`grid.n` per
    /// replica, `grid.replicas` replicas).
    pub fn new(
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        kernels: &DemKernels,
        b: &DemGpuBuffers,
        grid: &GridParams,
        real_bytes: u64,
        shells: usize,
    ) -> Self {
        let (n, replicas) = (grid.n, grid.replicas);
        let modes = modes::half_modes(shells);
        let s = shells as i32;
        let codes: Vec<[u32; 4]> = modes
            .iter()
            .map(|m| {
                [
                    (m[0] + s) as u32,
                    (m[1] + s) as u32,
                    (m[2] + s) as u32,
                    s as u32,
                ]
            })
            .collect();
        let h = modes.len() as u64;
        let wg = u64::from(kernels.structure_factor.workgroup_size());
        let groups = u64::from(n).div_ceil(wg);
        let batch = u64::from(replicas);
        let max_dim = device.limits().max_compute_workgroups_per_dimension;
        let usage = wgpu::BufferUsages::STORAGE
            | wgpu::BufferUsages::COPY_DST
            | wgpu::BufferUsages::COPY_SRC;
        let buffer = |label: &str, size: u64, usage: wgpu::BufferUsages| {
            new_buffer(device, label, size.max(16), usage)
        };
        let vec4 = 4 * real_bytes;
        let mode_buffer = buffer("modes", h * 16, usage);
        queue.write_buffer(&mode_buffer, 0, bytemuck::cast_slice(&codes));
        let partials = buffer("mode partials", batch * groups * h * 2 * vec4, usage);
        let sums = buffer("mode sums", batch * h * 2 * vec4, usage);
        let staging = buffer(
            "mode sums staging",
            batch * h * 2 * vec4,
            wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        );
        let params = new_buffer(
            device,
            "mode sum params",
            std::mem::size_of::<PassParams>() as u64,
            wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        );
        queue.write_buffer(
            &params,
            0,
            bytemuck::bytes_of(&PassParams::for_replicas(groups as u32, false, replicas)),
        );
        let accumulate = kernels.structure_factor.bind(
            device,
            &[
                &b.grid,
                &b.sim,
                &mode_buffer,
                &b.positions,
                &b.velocities,
                &partials,
            ],
        );
        let sum = kernels
            .structure_factor_sum
            .bind(device, &[&params, &partials, &sums]);
        let sum_wg = u64::from(kernels.structure_factor_sum.workgroup_size());
        Self {
            shells,
            modes,
            partials,
            sums,
            staging,
            accumulate,
            sum,
            grid: dispatch_grid((batch * groups) as u32, max_dim),
            sum_grid: dispatch_grid((batch * 2 * h).div_ceil(sum_wg) as u32, max_dim),
            replicas: replicas as usize,
            _mode_buffer: mode_buffer,
            _params: params,
        }
    }

    /// Run both passes on the current positions and velocities and read every replica's
    /// amplitudes back.
    pub fn amplitudes<R: bytemuck::Pod + crate::dem::real::Real>(
        &self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        kernels: &DemKernels,
        box_length: f64,
    ) -> Result<Vec<ModeAmplitudes>, crate::gpu::GpuError> {
        let mut encoder = device.create_command_encoder(&Default::default());
        {
            let mut pass = encoder.begin_compute_pass(&Default::default());
            pass.set_pipeline(&kernels.structure_factor.compiled.pipeline);
            pass.set_bind_group(0, &self.accumulate, &[]);
            pass.dispatch_workgroups(self.grid.0, self.grid.1, 1);
            pass.set_pipeline(&kernels.structure_factor_sum.compiled.pipeline);
            pass.set_bind_group(0, &self.sum, &[]);
            pass.dispatch_workgroups(self.sum_grid.0, self.sum_grid.1, 1);
        }
        let h = self.modes.len();
        let bytes = (self.replicas * h * 8 * std::mem::size_of::<R>()) as u64;
        encoder.copy_buffer_to_buffer(&self.sums, 0, &self.staging, 0, bytes);
        queue.submit([encoder.finish()]);
        let raw = map_read(device, &self.staging, bytes)?;
        let v: Vec<R> = bytemuck::pod_collect_to_vec(&raw);
        let c = |k: usize| Complex64::new(v[k].to_f64(), v[k + 1].to_f64()) * PREFACTOR;
        Ok((0..self.replicas)
            .map(|r| {
                let base = 8 * h * r;
                ModeAmplitudes {
                    box_length,
                    shells: self.shells,
                    modes: self.modes.clone(),
                    rho: (0..h).map(|m| c(base + 8 * m)).collect(),
                    p: (0..h)
                        .map(|m| {
                            let k = base + 8 * m;
                            [c(k + 2), c(k + 4), c(k + 6)]
                        })
                        .collect(),
                }
            })
            .collect())
    }

    /// The partial-sum buffer (tests poison it).
    pub fn partials(&self) -> &wgpu::Buffer {
        &self.partials
    }

    /// The sums buffer (tests poison it).
    pub fn sums(&self) -> &wgpu::Buffer {
        &self.sums
    }
}
