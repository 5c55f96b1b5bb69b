// rebuild_test.wgsl: the neighbour-list rebuild decision, taken on the device (DESIGN §4: rebuild
// when the largest displacement since the last build exceeds half the skin; dem-cpu takes the
// same decision on the host in DemCpu::step).
//
// One workgroup (the host dispatches exactly one): each invocation takes the maximum of a strided
// share of reduce_max_displacement's partials, the workgroup combines them by a tree, and
// compares the result with (skin/2)². Then every invocation copies its share of the indirect
// dispatch arguments of the rebuild kernels: the full workgroup counts (`full_args`) when the
// lists must be rebuilt, zeros otherwise, so the rebuild's dispatches do nothing without a
// readback. stats[1] counts the rebuilds. Needs common.wgsl prepended.

// A power of two (the tree halves it).
const WG_SIZE: u32 = 256u;

@group(0) @binding(0) var<uniform> grid: GridParams;
@group(0) @binding(1) var<uniform> sim: SimParams;
@group(0) @binding(2) var<storage, read> partials: array<real>;
@group(0) @binding(3) var<storage, read> full_args: array<u32>;
@group(0) @binding(4) var<storage, read_write> dispatch_args: array<u32>;
@group(0) @binding(5) var<storage, read_write> stats: array<atomic<u32>>;

var<workgroup> sh_max: array<real, WG_SIZE>;

@compute @workgroup_size(WG_SIZE)
fn main(@builtin(local_invocation_index) lid: u32) {
    var m = real(0.0);
    // Bounds guard: the partials of ⌈N / WG⌉ workgroups, never past the buffer.
    let count = min((grid.n + WG_SIZE - 1u) / WG_SIZE, arrayLength(&partials));
    for (var k = lid; k < count; k = k + WG_SIZE) {
        m = max(m, partials[k]);
    }
    sh_max[lid] = m;
    workgroupBarrier();
    for (var stride = WG_SIZE / 2u; stride > 0u; stride = stride / 2u) {
        if lid < stride {
            sh_max[lid] = max(sh_max[lid], sh_max[lid + stride]);
        }
        workgroupBarrier();
    }
    let rebuild = sh_max[0] > sim.rebuild_displacement_sq;
    let len = min(arrayLength(&full_args), arrayLength(&dispatch_args));
    for (var k = lid; k < len; k = k + WG_SIZE) {
        dispatch_args[k] = select(0u, full_args[k], rebuild);
    }
    if lid == 0u && rebuild {
        atomicAdd(&stats[1], 1u);
    }
}
