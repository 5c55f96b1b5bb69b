// list_layout.wgsl: where entry k of particle i's neighbour list lies (included by
// neighbour_build.wgsl, contact_forces.wgsl and force_kick_drift.wgsl; reads their `grid`).
//
// dem-gpu's `slot_major` variant (src/dem/gpu/variants.rs): entry k of particle i's list at
// k·N + i (the entries k of neighbouring invocations side by side, coalesced across a warp)
// instead of i·cap + k (each invocation's list contiguous, what lavapipe's lanes want).
override SLOT_MAJOR: bool = false;

// The step between consecutive entries of one list: 1, or every replica's slots with SLOT_MAJOR.
fn list_stride() -> u32 {
    return select(1u, grid.n * grid.replicas, SLOT_MAJOR);
}

// The slot of entry 0 of particle i's list: i·cap, or i with SLOT_MAJOR.
fn list_first(i: u32) -> u32 {
    return select(i * grid.max_neighbours, i, SLOT_MAJOR);
}
