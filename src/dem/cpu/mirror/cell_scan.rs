//! Cell binning, pass 2 of the counting sort: exclusive prefix sum of the cell counts, giving each
//! cell's first slot in the sorted index (mirror of `shaders/cell_scan.wgsl`).
//!
//! A blocked scan, the shape a multi-level workgroup scan has: each workgroup scans its block of
//! [`WORKGROUP_SIZE`] counts and writes its block total; the block totals are scanned the same way
//! (recursively, so any number of cells works); each element then adds its block's offset.
//! [`exclusive_scan_serial`] is the slow control it is tested against.

use rayon::prelude::*;

use crate::dem::params::WORKGROUP_SIZE;

/// Workgroup blocks per rayon task: a block of 256 counts is ~0.1 µs of work, less than a task's
/// overhead, and without grouping the scan of 17 576 cells (N = 2096 at φ = 0.05) took 23 µs.
const BLOCKS_PER_TASK: usize = 32;

/// Scratch for [`cell_scan`]: the block totals of each level, allocated once for a cell count.
#[derive(Debug, Clone, Default)]
pub struct ScanScratch {
    /// levels[0] holds the block totals of the input, levels[1] those of levels[0], …
    levels: Vec<Vec<u32>>,
}

impl ScanScratch {
    /// Scratch for scanning `len` values.
    pub fn new(len: usize) -> Self {
        let mut levels = Vec::new();
        let mut len = len;
        while len > WORKGROUP_SIZE {
            len = len.div_ceil(WORKGROUP_SIZE);
            levels.push(vec![0; len]);
        }
        Self { levels }
    }

    /// Total capacity held (for the no-allocation check).
    pub fn capacity(&self) -> usize {
        self.levels.iter().map(Vec::capacity).sum()
    }
}

/// Exclusive scan of `counts` into `starts[..counts.len()]`, and the total into
/// `starts[counts.len()]` (so cell c holds sorted slots `starts[c] .. starts[c + 1]`).
///
/// Bindings in order: counts (read), starts (write, one longer than counts), scratch.
pub fn cell_scan(counts: &[u32], starts: &mut [u32], scratch: &mut ScanScratch) {
    let total = scan_level(counts, &mut starts[..counts.len()], &mut scratch.levels);
    starts[counts.len()] = total;
}

/// One level: scan blocks, scan the block totals (next level), add the offsets. Returns the total.
fn scan_level(input: &[u32], output: &mut [u32], levels: &mut [Vec<u32>]) -> u32 {
    if input.len() <= WORKGROUP_SIZE {
        // One workgroup holds the whole level.
        return scan_block(input, output);
    }
    let (totals, deeper) = levels
        .split_first_mut()
        .expect("ScanScratch sized for this length");
    // Pass a: each workgroup scans its block and writes the block total.
    output
        .par_chunks_mut(WORKGROUP_SIZE)
        .zip(input.par_chunks(WORKGROUP_SIZE))
        .zip(totals.par_iter_mut())
        .with_min_len(BLOCKS_PER_TASK)
        .for_each(|((out, inp), total)| *total = scan_block(inp, out));
    add_block_offsets(output, totals, deeper)
}

/// In-place variant for the block totals: scan blocks in place, recurse on their totals.
fn scan_level_in_place(values: &mut [u32], levels: &mut [Vec<u32>]) -> u32 {
    let (totals, deeper) = levels
        .split_first_mut()
        .expect("ScanScratch sized for this length");
    values
        .par_chunks_mut(WORKGROUP_SIZE)
        .zip(totals.par_iter_mut())
        .with_min_len(BLOCKS_PER_TASK)
        .for_each(|(block, total)| *total = scan_in_place(block));
    add_block_offsets(values, totals, deeper)
}

/// Passes b and c of a level whose blocks are scanned (`values`, their totals in `totals`): scan
/// the block totals in place (the next level up, with the scratch of the levels above in
/// `deeper`), then add each block's offset to its values. Returns the level's total.
fn add_block_offsets(values: &mut [u32], totals: &mut [u32], deeper: &mut [Vec<u32>]) -> u32 {
    // Pass b: scan the block totals in place.
    let total = if totals.len() <= WORKGROUP_SIZE {
        scan_in_place(totals)
    } else {
        scan_level_in_place(totals, deeper)
    };
    // Pass c: add each block's offset.
    values
        .par_chunks_mut(WORKGROUP_SIZE)
        .zip(totals.par_iter())
        .with_min_len(BLOCKS_PER_TASK)
        .for_each(|(block, &offset)| {
            for x in block {
                *x += offset;
            }
        });
    total
}

/// One workgroup's exclusive scan of its block (on the GPU a Blelloch scan in workgroup memory).
fn scan_block(input: &[u32], output: &mut [u32]) -> u32 {
    let mut sum = 0u32;
    for (o, &x) in output.iter_mut().zip(input) {
        *o = sum;
        sum += x;
    }
    sum
}

/// Exclusive scan in place; returns the total.
fn scan_in_place(values: &mut [u32]) -> u32 {
    let mut sum = 0u32;
    for x in values {
        let v = *x;
        *x = sum;
        sum += v;
    }
    sum
}

/// The slow control: a plain serial exclusive scan with the total appended.
pub fn exclusive_scan_serial(counts: &[u32]) -> Vec<u32> {
    let mut starts = Vec::with_capacity(counts.len() + 1);
    let mut sum = 0u32;
    for &c in counts {
        starts.push(sum);
        sum += c;
    }
    starts.push(sum);
    starts
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_blocked_scan_equals_the_serial_scan_for_any_length() {
        // Lengths around each level boundary (1, 256, 256², and beyond), with counts that vary.
        for len in [1, 2, 255, 256, 257, 1000, 65_535, 65_536, 65_537, 300_000] {
            let counts: Vec<u32> = (0..len as u32).map(|i| (i * 2_654_435_761) % 7).collect();
            let mut starts = vec![u32::MAX; len + 1];
            let mut scratch = ScanScratch::new(len);
            cell_scan(&counts, &mut starts, &mut scratch);
            assert_eq!(starts, exclusive_scan_serial(&counts), "len {len}");
            // A second scan with the same scratch gives the same (the scratch is reusable).
            cell_scan(&counts, &mut starts, &mut scratch);
            assert_eq!(starts, exclusive_scan_serial(&counts), "len {len} again");
        }
    }
}
