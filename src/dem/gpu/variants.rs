//! dem-gpu's A/B switches ([`GpuVariants`]): kernel and recording shapes meant for a hardware GPU,
//! each beside the shape that is fast on lavapipe, so that the first run on hardware times both
//! side by side (scripts/gpu-check.sh) and keeps the winner. The default is every old shape, so
//! a run that sets nothing behaves as before.
//!
//! Selected by the environment variable [`GpuVariants::ENV`] (`GRANHCS_GPU_VARIANTS`), a comma
//! separated list of switch names, e.g. `GRANHCS_GPU_VARIANTS=chunked_submit,slot_major`, or
//! `all`, or `none`; an unknown name is an error that lists the known ones. The kernels read it
//! when they are built ([`super::DemKernels::new`]), and every engine made with those kernels
//! records with the same switches, so one process never mixes them.
//!
//! Every variant gives the same physics: the same arithmetic, except that a different reduction
//! tree sums in another order (round-off), and the whole dem-gpu suite passes with each on
//! lavapipe.

use crate::gpu::GpuError;

/// Checks recorded per command buffer with [`GpuVariants::chunked_submit`]: a submit block (up
/// to a history ring of 32 checks) goes to the queue in pieces of this many checks, so the
/// device runs the first piece while the host records the next.
pub const CHECKS_PER_CHUNK: usize = 4;

/// Invocations per workgroup of `reduce_particles` with [`GpuVariants::wide_reduce`] (the
/// hardware shape: a full warp multiple, each invocation a few particles).
pub const WIDE_REDUCE_INVOCATIONS: u32 = 256;

/// Particles per invocation of `reduce_particles` with [`GpuVariants::wide_reduce`].
pub const WIDE_REDUCE_PER_INVOCATION: u32 = 4;

/// The switches, each `false` by default (the shape measured fastest on lavapipe).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct GpuVariants {
    /// `chunked_submit`: submit the steps of a block in command buffers of
    /// [`CHECKS_PER_CHUNK`] checks as they are recorded, instead of recording the whole block
    /// (320 steps at check_every = 10) and then submitting and waiting; and in `advance`,
    /// record (and submit) block k + 1 before waiting for block k's readback, which is mapped
    /// asynchronously into one of two staging buffers, so the device never waits for the host
    /// to record. (advance_to_cpp waits per block as before: whether the next block runs
    /// depends on the readback.)
    pub chunked_submit: bool,
    /// `wide_reduce`: `reduce_particles` with [`WIDE_REDUCE_INVOCATIONS`] invocations of
    /// [`WIDE_REDUCE_PER_INVOCATION`] particles each (1024 per workgroup, many workgroups in
    /// flight), instead of 64 invocations of 64 (4096 per workgroup, few barriers: what lavapipe
    /// wants, where a barrier switches between every 8-lane slice of the workgroup).
    pub wide_reduce: bool,
    /// `slot_major`: the neighbour lists stored entry-major, entry k of particle i at k·N + i
    /// (N = all replicas' particles), so the k-th entries that a warp's invocations read are
    /// consecutive words, instead of i·cap + k (each list contiguous, what lavapipe's lanes
    /// want). The kernels that touch the lists (`neighbour_build`, `contact_forces`,
    /// `force_kick_drift`) take it as the override constant `SLOT_MAJOR`; the host reads and
    /// writes lists through `DemGpu::read_lists` / `write_lists`, which convert.
    pub slot_major: bool,
    /// `per_replica_reduce`: the last pass of a batch's reduction in one workgroup per replica
    /// (B workgroups side by side, each writing its replica's result and history entry under
    /// the slot it reads from stats word 2), then a one-invocation pass (`reduce_count`, the
    /// next dispatch, so every workgroup has read the slot before it moves) that counts the
    /// check; and `cpp_gate` judging the B replicas in parallel across its invocations, which
    /// the kernel boundary orders after all B results. Instead of one workgroup reducing the
    /// B replicas in turn and one invocation comparing them in turn. The same arithmetic per
    /// replica, so the same bits.
    pub per_replica_reduce: bool,
}

impl GpuVariants {
    /// The environment variable that selects the variants.
    pub const ENV: &'static str = "GRANHCS_GPU_VARIANTS";

    /// Every switch's name, in the order [`Self::names`] lists them.
    pub const NAMES: [&'static str; 4] = [
        "chunked_submit",
        "wide_reduce",
        "slot_major",
        "per_replica_reduce",
    ];

    /// Every variant on.
    pub fn all() -> Self {
        Self {
            chunked_submit: true,
            wide_reduce: true,
            slot_major: true,
            per_replica_reduce: true,
        }
    }

    /// The variants named in `list` (comma separated; `all`, `none` or empty allowed), or the
    /// one-line reason it is invalid, naming [`Self::ENV`] and the known names.
    pub fn parse(list: &str) -> Result<Self, String> {
        let mut v = Self::default();
        for name in list.split(',').map(str::trim).filter(|s| !s.is_empty()) {
            match name {
                "all" => v = Self::all(),
                "none" => v = Self::default(),
                "chunked_submit" => v.chunked_submit = true,
                "wide_reduce" => v.wide_reduce = true,
                "slot_major" => v.slot_major = true,
                "per_replica_reduce" => v.per_replica_reduce = true,
                other => {
                    return Err(format!(
                        "{}: unknown variant '{other}'; the variants are {}, all, none",
                        Self::ENV,
                        Self::NAMES.join(", ")
                    ))
                }
            }
        }
        Ok(v)
    }

    /// The variants of a value of [`Self::ENV`] as `std::env::var` returns it (the defaults
    /// when it is unset), or the one-line reason it is invalid.
    pub fn from_var(var: Result<String, std::env::VarError>) -> Result<Self, String> {
        match var {
            Ok(list) => Self::parse(&list),
            Err(std::env::VarError::NotPresent) => Ok(Self::default()),
            Err(std::env::VarError::NotUnicode(_)) => {
                Err(format!("{}: not valid UTF-8", Self::ENV))
            }
        }
    }

    /// The variants of [`Self::ENV`] (the defaults when it is unset); an invalid value is
    /// [`GpuError::InvalidInput`].
    pub fn from_env() -> Result<Self, GpuError> {
        variants_from_env().map_err(GpuError::InvalidInput)
    }

    /// The switches of this list, in [`Self::NAMES`] order.
    fn switches(&self) -> [bool; 4] {
        [
            self.chunked_submit,
            self.wide_reduce,
            self.slot_major,
            self.per_replica_reduce,
        ]
    }

    /// The names of the switches that are on, comma separated (`none` when none is): what a
    /// benchmark records beside its figures.
    pub fn names(&self) -> String {
        let on: Vec<&str> = Self::NAMES
            .iter()
            .zip(self.switches())
            .filter_map(|(name, on)| on.then_some(*name))
            .collect();
        if on.is_empty() {
            "none".to_string()
        } else {
            on.join(",")
        }
    }
}

/// The variants of [`GpuVariants::ENV`], or the one-line reason it is invalid (starting with
/// `GRANHCS_GPU_VARIANTS: `): what a program checks with its other options, before any heavy
/// work, to print `error: <reason>` and exit 2 (the kernels read the same variable later, with
/// the same result).
pub fn variants_from_env() -> Result<GpuVariants, String> {
    GpuVariants::from_var(std::env::var(GpuVariants::ENV))
}

/// Neighbour lists of `total` particles with `cap` entries each, from the layout i·cap + k to
/// k·total + i (`to_slot_major`) or back: what the host writes and reads with `slot_major`.
pub fn transpose_lists(lists: &[u32], total: usize, cap: usize, to_slot_major: bool) -> Vec<u32> {
    let mut out = vec![0; lists.len()];
    for i in 0..total {
        for k in 0..cap {
            let (row, slot) = (i * cap + k, k * total + i);
            if to_slot_major {
                out[slot] = lists[row];
            } else {
                out[row] = lists[slot];
            }
        }
    }
    out
}
