// cell_scan.wgsl: cell binning, pass 2 of the counting sort: exclusive prefix sum of the cell
// counts (mirror of src/dem/cpu/mirror/cell_scan.rs), one level of a multi-level workgroup scan.
//
// Scan pass (params.flag = 0): one workgroup scans a block of BLOCK inputs: each invocation
// sums PER_INVOCATION consecutive inputs serially, the workgroup scans those WG_SIZE sums in
// workgroup memory (Hillis–Steele, log2 WG_SIZE steps), and each invocation writes its inputs'
// exclusive prefix sums to `output`; the block total goes to `block_sums[group]`. It zeroes the
// inputs it read (so the cell counts are clear for the next build without a clearing pass). The
// host scans the block totals the same way, one level up, until one block holds them all: any
// number of cells works.
// Add pass (params.flag = 1): each invocation adds its block's scanned offset, `block_sums[group]`
// (there bound to the next level's scanned totals), to its PER_INVOCATION outputs.
// Level 0 scans n_cells + 1 counts (the last is always 0), so output[n_cells] is the total N.
//
// Why PER_INVOCATION = 4: a barrier on lavapipe switches between the coroutines of every 8-lane
// slice of a workgroup, so 256 invocations with one input each cost 16 barriers × 32 slices per
// block of 256 (8.9 ms for the 59 320 cells of N = 20 000 at φ = 0.15); 64 invocations with 4
// inputs each cost 12 × 8. The block stays 256 inputs (the host's levels; the 1-, 2- and
// 3-level exactness test would fail on a mismatch). Needs common.wgsl prepended.

// A power of two (the Hillis–Steele steps double an offset up to it).
const WG_SIZE: u32 = 64u;
// Inputs per invocation; BLOCK = WG_SIZE · PER_INVOCATION is the block the host sizes levels by
// (keep it 256: src/dem/gpu/buffers.rs, SCAN_BLOCK).
const PER_INVOCATION: u32 = 4u;
const BLOCK: u32 = 256u;

#bindings

var<workgroup> sh_scan: array<u32, WG_SIZE>;

@compute @workgroup_size(WG_SIZE)
fn main(inv: Invocation) {
    let lid = inv.lid;
    let group = workgroup_index(inv.wid, inv.nwg);
    let first = group * BLOCK + lid * PER_INVOCATION;
    // Bounds guard: never past the buffers, whatever params.n says.
    let n = min(params.n, arrayLength(&output));

    if params.flag == 1u {
        if group < arrayLength(&block_sums) {
            let offset = block_sums[group];
            for (var k = 0u; k < PER_INVOCATION; k = k + 1u) {
                let i = first + k;
                if i < n {
                    output[i] = output[i] + offset;
                }
            }
        }
        return;
    }

    var values = array<u32, PER_INVOCATION>();
    var total = 0u;
    let len = min(n, arrayLength(&input));
    for (var k = 0u; k < PER_INVOCATION; k = k + 1u) {
        let i = first + k;
        var value = 0u;
        if i < len {
            value = input[i];
            input[i] = 0u;
        }
        values[k] = value;
        total = total + value;
    }
    sh_scan[lid] = total;
    workgroupBarrier();
    for (var offset = 1u; offset < WG_SIZE; offset = offset * 2u) {
        var left = 0u;
        if lid >= offset {
            left = sh_scan[lid - offset];
        }
        workgroupBarrier();
        sh_scan[lid] = sh_scan[lid] + left;
        workgroupBarrier();
    }
    // Exclusive prefix of this invocation's first input, then serially through its inputs.
    var running = sh_scan[lid] - total;
    for (var k = 0u; k < PER_INVOCATION; k = k + 1u) {
        let i = first + k;
        if i < n {
            output[i] = running;
        }
        running = running + values[k];
    }
    if lid == WG_SIZE - 1u && group < arrayLength(&block_sums) {
        block_sums[group] = sh_scan[lid];
    }
}
