//! The earliest collision in a sphere's neighbour list ([`super::neighbours`]), four candidates at
//! a time in vector lanes: the list prediction's inner loop, where edmd spends most of an event
//! at φ = 0.45.
//!
//! One kernel ([`earliest_kernel`]) written on `[f64; 4]` lanes, compiled twice: for AVX2 (where
//! the CPU has it, found at run time; the lanes become one 256-bit register) and for the
//! target's baseline. Each lane does the plain rule's arithmetic operation for operation
//! ([`touch`], no fused multiply-add: the compiler contracts nothing without being asked), so
//! both builds, and the one-candidate-at-a-time scan [`earliest_plain`] that the tests hold them
//! against, give the same bits: the same time and the same partner (the first of the list on a
//! tie, as the sequential scan with `t < best` has it).

use glam::DVec3;

use super::neighbours::index_of;
#[cfg(test)]
use super::neighbours::CODE_BITS;

/// What the scan reads of a candidate sphere: its position at its own time stamp, its velocity
/// and that stamp (the engine's particle record, `sim::Particle`).
pub trait Flight {
    /// Position at [`Flight::stamp`].
    fn position(&self) -> DVec3;
    /// Velocity.
    fn velocity(&self) -> DVec3;
    /// The time of [`Flight::position`].
    fn stamp(&self) -> f64;
}

/// Candidates per step of the kernel.
const LANES: usize = 4;

/// The sphere whose list is scanned, at `now`: its position and velocity, and the time below
/// which a collision is kept (its shell event: a later one is found again at the renewal).
#[derive(Debug, Clone, Copy)]
pub struct Probe {
    /// Position at `now`.
    pub x: DVec3,
    /// Velocity.
    pub v: DVec3,
    /// The engine's time.
    pub now: f64,
    /// Only times strictly below this are kept.
    pub limit: f64,
}

/// The pair time of one lane: two unit spheres at separation r = (rx, ry, rz) with relative
/// velocity v touch at `now` + c / (−b + √(b² − v²c)) (b = r·v, c = r² − 1; `now` where they
/// overlap, c ≤ 0: then b² − v²c ≥ b² and the root is finite), the rule of
/// [`crate::edmd::dynamics::pair_collision_time`] in its operations and their order (glam's
/// dot product is (x·x' + y·y') + z·z'); infinite where they separate (b ≥ 0) and NaN where they
/// miss (b² − v²c < 0), neither of which passes a scan's `t < best`. No branch: in the scan the
/// rule's tests were coin tosses, about 0.7 mispredictions per candidate (half of an event's at
/// φ = 0.45; docs/benchmarks-log.md, "edmd lists at φ = 0.45").
#[inline(always)]
fn touch(rx: f64, ry: f64, rz: f64, vx: f64, vy: f64, vz: f64, now: f64) -> f64 {
    let b = rx * vx + ry * vy + rz * vz;
    let c = rx * rx + ry * ry + rz * rz - 1.0;
    let v2 = vx * vx + vy * vy + vz * vz;
    let disc = b * b - v2 * c;
    let gap = if c > 0.0 { c } else { 0.0 };
    let t = now + gap / (-b + disc.sqrt());
    if b < 0.0 {
        t
    } else {
        f64::INFINITY
    }
}

/// [`touch`] of two spheres at separation `r` (x1 − x2, the image that matters) with relative
/// velocity `v`: `now` + the plain rule's time to the bit, or a value no `t < best` passes.
#[inline(always)]
pub fn touch_time(r: DVec3, v: DVec3, now: f64) -> f64 {
    touch(r.x, r.y, r.z, v.x, v.y, v.z, now)
}

/// The candidate `entry` (neighbour index << [`CODE_BITS`] | image code) of a sphere at `xi`
/// moving at `vi`: its touch time, with the neighbour brought to now and seen through its image,
/// as x_i − (x_j + v_j (now − t_j) + shift).
#[inline(always)]
fn candidate<P: Flight>(
    p: &[P],
    shifts: &[DVec3; 32],
    entry: u32,
    xi: DVec3,
    vi: DVec3,
    now: f64,
) -> f64 {
    let q = &p[index_of(entry)];
    let r = xi - (q.position() + q.velocity() * (now - q.stamp()) + shifts[(entry & 31) as usize]);
    touch_time(r, vi - q.velocity(), now)
}

/// The earliest touch time below `limit` among the spheres of `entries` and its position in
/// `entries` (the first on a tie; `None` where none is below `limit`), one candidate at a time:
/// the control of [`earliest`].
pub fn earliest_plain<P: Flight>(
    p: &[P],
    entries: &[u32],
    shifts: &[DVec3; 32],
    probe: &Probe,
) -> (f64, Option<usize>) {
    let Probe {
        x: xi,
        v: vi,
        now,
        limit,
    } = *probe;
    let mut best = (limit, None);
    for (k, &entry) in entries.iter().enumerate() {
        let t = candidate(p, shifts, entry, xi, vi, now);
        if t < best.0 {
            best = (t, Some(k));
        }
    }
    best
}

/// [`earliest_plain`] of `padded[..count]`, four candidates at a time: on AVX2 where the CPU has
/// it. `padded` is the entries and slots after them up to a multiple of 4, each indexing a
/// sphere of `p` ([`super::neighbours::NeighbourLists::padded`]): their lanes are computed and
/// masked, so that no scan ends in a loop of one to three candidates (a branch per list).
#[inline]
pub fn earliest<P: Flight>(
    p: &[P],
    padded: &[u32],
    count: usize,
    shifts: &[DVec3; 32],
    probe: &Probe,
) -> (f64, Option<usize>) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2, checked on the line above.
        return unsafe { earliest_avx2(p, padded, count, shifts, probe) };
    }
    earliest_kernel(p, padded, count, shifts, probe)
}

/// [`earliest_kernel`] compiled for AVX2.
///
/// # Safety
/// The CPU must have AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
pub unsafe fn earliest_avx2<P: Flight>(
    p: &[P],
    padded: &[u32],
    count: usize,
    shifts: &[DVec3; 32],
    probe: &Probe,
) -> (f64, Option<usize>) {
    earliest_kernel(p, padded, count, shifts, probe)
}

/// [`earliest_plain`]'s result over `padded[..count]`, [`LANES`] candidates a step (lanes at or
/// past `count` computed and masked to infinity): lane l keeps the least time of the entries
/// k ≡ l (mod 4), the first of them on a tie (strict `<`), with its k; the lanes are then joined
/// (least time, least k on a tie: the first of the list attaining the least time, what the
/// sequential scan keeps). No branch depends on the data.
#[inline(always)]
pub fn earliest_kernel<P: Flight>(
    p: &[P],
    padded: &[u32],
    count: usize,
    shifts: &[DVec3; 32],
    probe: &Probe,
) -> (f64, Option<usize>) {
    assert!(padded.len() % LANES == 0 && count <= padded.len());
    let Probe {
        x: xi,
        v: vi,
        now,
        limit,
    } = *probe;
    let mut best_t = [limit; LANES];
    let mut best_k = [usize::MAX; LANES];
    for (g, quad) in padded.chunks_exact(LANES).enumerate() {
        let q: [&P; LANES] = std::array::from_fn(|l| &p[index_of(quad[l])]);
        let s: [DVec3; LANES] = std::array::from_fn(|l| shifts[(quad[l] & 31) as usize]);
        let dt: [f64; LANES] = std::array::from_fn(|l| now - q[l].stamp());
        let (x, v) = (q.map(|q| q.position()), q.map(|q| q.velocity()));
        let rx: [f64; LANES] = std::array::from_fn(|l| xi.x - (x[l].x + v[l].x * dt[l] + s[l].x));
        let ry: [f64; LANES] = std::array::from_fn(|l| xi.y - (x[l].y + v[l].y * dt[l] + s[l].y));
        let rz: [f64; LANES] = std::array::from_fn(|l| xi.z - (x[l].z + v[l].z * dt[l] + s[l].z));
        let t: [f64; LANES] = std::array::from_fn(|l| {
            let t = touch(
                rx[l],
                ry[l],
                rz[l],
                vi.x - v[l].x,
                vi.y - v[l].y,
                vi.z - v[l].z,
                now,
            );
            if g * LANES + l < count {
                t
            } else {
                f64::INFINITY
            }
        });
        for l in 0..LANES {
            let less = t[l] < best_t[l];
            best_t[l] = if less { t[l] } else { best_t[l] };
            best_k[l] = if less { g * LANES + l } else { best_k[l] };
        }
    }
    // The least time (a minimum instruction), then the least k among the lanes holding it
    // (conditional moves): a select of two times on a compound condition became a branch.
    let least = best_t.iter().fold(limit, |m, &t| if t < m { t } else { m });
    let first =
        best_t.iter().zip(&best_k).fold(
            usize::MAX,
            |f, (&t, &k)| if (t == least) & (k < f) { k } else { f },
        );
    let best = (least, first);
    (best.0, (best.1 != usize::MAX).then_some(best.1))
}

/// [`crate::edmd::dynamics::shell_exit_time`] to the bit, without its branch on the sign of r·v
/// (a coin toss, 1.8 mispredictions per collision at φ = 0.45): the operands of its two forms
/// are selected and divided once. The time for a sphere at offset `r` from its list centre,
/// moving at `v`, to be `radius` from it; zero if it is there or beyond, infinite if at rest.
#[inline(always)]
pub fn exit_time(r: DVec3, v: DVec3, radius: f64) -> f64 {
    let c = r.length_squared() - radius * radius;
    // Rare, so predicted: already outside (a renewal at once), or at rest. Tested first, as
    // the rule does: a select of the quotient below against these constants was made a branch
    // around the division by the compiler (a division is "expensive" to compute for nothing).
    if c >= 0.0 {
        return 0.0;
    }
    let v2 = v.length_squared();
    if v2 == 0.0 {
        return f64::INFINITY;
    }
    let b = r.dot(v);
    let root = (b * b - v2 * c).sqrt();
    // One division of selected operands: a select between two quotients was likewise turned
    // back into the branch on the sign of b, the coin toss this removes.
    let (num, den) = if b >= 0.0 {
        (-c, b + root)
    } else {
        (root - b, v2)
    };
    num / den
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::edmd::dynamics::pair_collision_time;

    /// [`touch_time`] is `now` + the plain rule's time to the bit where the rule finds one, and
    /// never less than infinity where it finds none (so that a list scan's `t < best` keeps it
    /// out). Pairs as a list holds them (separations up to 1.6 d, some overlapping by
    /// round-off, some grazing), relative velocities of either sign, `now` from 0 (after a
    /// rescale) to late.
    #[test]
    fn the_branch_free_touch_time_is_the_plain_rule_to_the_bit() {
        let mut u = crate::edmd::uniform(2025u64);
        let (mut hits, mut misses) = (0, 0);
        for k in 0..400_000 {
            let dir = DVec3::new(u() - 0.5, u() - 0.5, u() - 0.5).normalize();
            let dist = match k % 4 {
                0 => 1.0 - 1e-12 * u(),
                1 => 1.0 + 1e-9 * u(),
                _ => 1.0 + 0.6 * u(),
            };
            let r = dir * dist;
            let v = DVec3::new(u() - 0.5, u() - 0.5, u() - 0.5) * 3.0;
            // Every 8th a grazing one: v nearly perpendicular to r.
            let v = if k % 8 == 7 {
                v - r * (v.dot(r) / dist / dist * (1.0 - 1e-6))
            } else {
                v
            };
            let now = [0.0, 1e-3, 17.25, 4.0e4][k % 4] * u();
            let fast = touch_time(r, v, now);
            match pair_collision_time(r, v) {
                Some(dt) => {
                    assert_eq!(
                        fast.to_bits(),
                        (now + dt).to_bits(),
                        "r {r} v {v} now {now}"
                    );
                    hits += 1;
                }
                None => {
                    assert!(
                        fast == f64::INFINITY || fast.is_nan(),
                        "r {r} v {v}: {fast}"
                    );
                    misses += 1;
                }
            }
        }
        assert!(
            hits > 100_000 && misses > 100_000,
            "{hits} hits, {misses} misses"
        );
    }

    struct Sphere {
        x: DVec3,
        v: DVec3,
        t: f64,
    }

    impl Flight for Sphere {
        fn position(&self) -> DVec3 {
            self.x
        }
        fn velocity(&self) -> DVec3 {
            self.v
        }
        fn stamp(&self) -> f64 {
            self.t
        }
    }

    /// The four-lane kernel, on AVX2 and on the baseline, finds what the sequential scan finds,
    /// time and position to the bit, on random lists of 0 to 40 entries (every remainder mod 4,
    /// padded with other spheres' entries)
    /// around a sphere in a box of side 4 with its 27 images, limits from 0 to infinite; lists
    /// with repeated entries make exact ties, which must go to the first.
    #[test]
    fn the_four_lane_scan_finds_what_the_sequential_scan_finds() {
        let mut u = crate::edmd::uniform(77u64);
        let l = 4.0;
        let mut shifts = [DVec3::ZERO; 32];
        for (code, s) in shifts.iter_mut().enumerate().take(27) {
            let axis = |k: usize| ((code / k) % 3) as f64 - 1.0;
            *s = DVec3::new(axis(9), axis(3), axis(1)) * l;
        }
        let p: Vec<Sphere> = (0..200)
            .map(|_| Sphere {
                x: DVec3::new(u(), u(), u()) * l,
                v: DVec3::new(u() - 0.5, u() - 0.5, u() - 0.5) * 4.0,
                t: u() * 0.5,
            })
            .collect();
        let (mut found, mut ties, mut avx2) = (0, 0, 0);
        for case in 0..20_000 {
            let len = case % 41;
            let xi = DVec3::new(u(), u(), u()) * l;
            let vi = DVec3::new(u() - 0.5, u() - 0.5, u() - 0.5) * 4.0;
            // Each neighbour seen through its nearest image (as a list has it), one in eight
            // through another.
            let mut entries: Vec<u32> = (0..len)
                .map(|_| {
                    let j = (u() * 200.0) as usize;
                    let near = (0..27u32)
                        .min_by(|&a, &b| {
                            let d = |c: u32| (xi - p[j].x - shifts[c as usize]).length();
                            d(a).total_cmp(&d(b))
                        })
                        .unwrap();
                    let code = if u() < 0.125 {
                        (u() * 27.0) as u32
                    } else {
                        near
                    };
                    (j as u32) << CODE_BITS | code
                })
                .collect();
            if len > 5 && case % 3 == 0 {
                entries[len - 1] = entries[case % (len - 1)];
            }
            let now = 0.5 + u();
            let limit = [f64::INFINITY, now + 0.3 * u(), now][case % 3];
            let probe = Probe {
                x: xi,
                v: vi,
                now,
                limit,
            };
            let plain = earliest_plain(&p, &entries, &shifts, &probe);
            // Padding slots hold other spheres' entries, as a list's do.
            let mut padded = entries.clone();
            while padded.len() % 4 != 0 {
                padded.push(((u() * 200.0) as u32) << CODE_BITS | (u() * 27.0) as u32);
            }
            let kernel = earliest_kernel(&p, &padded, len, &shifts, &probe);
            assert_eq!(
                (plain.0.to_bits(), plain.1),
                (kernel.0.to_bits(), kernel.1),
                "case {case}"
            );
            #[cfg(target_arch = "x86_64")]
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU has AVX2.
                let wide = unsafe { earliest_avx2(&p, &padded, len, &shifts, &probe) };
                assert_eq!((plain.0.to_bits(), plain.1), (wide.0.to_bits(), wide.1));
                avx2 += 1;
            }
            if let Some(k) = plain.1 {
                found += 1;
                ties += usize::from(
                    entries[..k].contains(&entries[k]) || {
                        entries[k + 1..].contains(&entries[k])
                    },
                );
            }
        }
        assert!(found > 5_000 && ties > 100, "{found} found, {ties} ties");
        eprintln!("{found} found, {ties} ties, {avx2} cases on AVX2");
    }
}

#[cfg(test)]
mod exit_tests {
    use super::*;
    use crate::edmd::dynamics::shell_exit_time;

    /// [`exit_time`] is the shell exit time of dynamics.rs to the bit: offsets inside the shell
    /// (both signs of r·v), on it and beyond, at rest.
    #[test]
    fn the_branch_free_exit_time_is_the_shell_exit_time_to_the_bit() {
        let mut u = crate::edmd::uniform(31u64);
        for k in 0..200_000 {
            let r = DVec3::new(u() - 0.5, u() - 0.5, u() - 0.5) * 0.6;
            let v = if k % 1000 == 0 {
                DVec3::ZERO
            } else {
                DVec3::new(u() - 0.5, u() - 0.5, u() - 0.5) * 3.0
            };
            let radius = if k % 7 == 0 { r.length() } else { 0.3 };
            let (a, b) = (exit_time(r, v, radius), shell_exit_time(r, v, radius));
            assert_eq!(a.to_bits(), b.to_bits(), "r {r} v {v} radius {radius}");
        }
    }
}
