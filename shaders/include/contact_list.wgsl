// contact_list.wgsl: the contact sums of particle i over the first `count` entries of its list,
// the one loop of both force kernels (included by contact_forces.wgsl and force_kick_drift.wgsl,
// after list_layout.wgsl; reads their `sim`, `positions`, `velocities` and `neighbours`), so that
// the fused and the unfused step run the same loop in the same order and agree bit for bit (the
// test `fused_steps_equal_unfused_steps`). `n` is the kernel's bounds-guarded slot count and
// `xi`, `vi` particle i's position and velocity.
fn list_contact_sums(i: u32, count: u32, n: u32, xi: vec3<real>, vi: vec3<real>) -> ContactSums {
    // Entry k at first + k·stride: i·cap + k, or k·N + i with SLOT_MAJOR.
    let stride = list_stride();
    let first = list_first(i);
    let list_end = min(first + count * stride, arrayLength(&neighbours));
    let d2 = sim.diameter * sim.diameter;
    var sums = ContactSums(vec3<real>(real(0.0)), 0u, 0u, real(0.0));
    // A do-while over the list: on llvmpipe every loop iteration runs for all 8 lanes of a SIMD
    // slice, and the iteration whose test ends the loop runs its body masked; most particles
    // list 0 or 1 partners, so the test after the body saves about one body per slice.
    var s = first;
    loop {
        if s < list_end {
            let j = min(neighbours[s], n - 1u);
            let r = minimum_image(xi - positions[j].xyz, sim.box_length, sim.half_box_length);
            let dist2 = dot(r, r);
            // Not `dist2 < d2`: a NaN separation counts as a contact, as in dem-cpu, so that
            // it reaches the force and the NaN check.
            if !(dist2 >= d2) {
                sums = add_contact(sums, r, dist2, vi - velocities[j].xyz, sim);
            }
        }
        s = s + stride;
        if s >= list_end {
            break;
        }
    }
    return sums;
}
