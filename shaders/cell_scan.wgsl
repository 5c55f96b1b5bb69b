// cell_scan.wgsl: cell binning, pass 2 of the counting sort: exclusive prefix sum of the cell
// counts (mirror of src/dem/cpu/cell_scan.rs), one level of a multi-level workgroup scan.
//
// Scan pass (params.flag = 0): one workgroup scans its WG_SIZE inputs in workgroup memory
// (Hillis–Steele, log2 WG_SIZE steps), writes their exclusive prefix sums to `output` and its
// block total to `block_sums[group]`, and zeroes the inputs it read (so the cell counts are clear
// for the next build without a clearing pass). The host scans the block totals the same way, one
// level up, until one block holds them all: any number of cells works.
// Add pass (params.flag = 1): each invocation adds its block's scanned offset, `block_sums[group]`
// (there bound to the next level's scanned totals), to its output.
// Level 0 scans n_cells + 1 counts (the last is always 0), so output[n_cells] is the total N.
// Needs common.wgsl prepended.

// A power of two (the Hillis–Steele steps double an offset up to it).
const WG_SIZE: u32 = 256u;

@group(0) @binding(0) var<uniform> params: PassParams;
@group(0) @binding(1) var<storage, read_write> input: array<u32>;
@group(0) @binding(2) var<storage, read_write> output: array<u32>;
@group(0) @binding(3) var<storage, read_write> block_sums: array<u32>;

var<workgroup> sh_scan: array<u32, WG_SIZE>;

@compute @workgroup_size(WG_SIZE)
fn main(
    @builtin(local_invocation_index) lid: u32,
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
) {
    let group = workgroup_index(wid, nwg);
    let i = group * WG_SIZE + lid;
    // Bounds guard: never past the buffers, whatever params.n says.
    let n = min(params.n, arrayLength(&output));

    if params.flag == 1u {
        if i < n && group < arrayLength(&block_sums) {
            output[i] = output[i] + block_sums[group];
        }
        return;
    }

    var value = 0u;
    if i < n && i < arrayLength(&input) {
        value = input[i];
        input[i] = 0u;
    }
    sh_scan[lid] = value;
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
    if i < n {
        output[i] = sh_scan[lid] - value;
    }
    if lid == WG_SIZE - 1u && group < arrayLength(&block_sums) {
        block_sums[group] = sh_scan[lid];
    }
}
