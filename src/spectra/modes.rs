//! Wave vectors of the periodic box grouped into spherical shells (docs/model.md §2, paper Eqs. 4–6).
//!
//! A mode is an integer triple n = (a, b, c) with k = 2πn/L. Shell s (s = 1, 2, …) holds the modes
//! with s − 1 < |n| ≤ s, i.e. (s − 1)² < |n|² ≤ s² in integers, so no square root decides a
//! boundary. k = 0 is never included. Shells 1, 2, 3 hold 6, 26, 90 modes.

/// An integer wave vector n = (a, b, c); the physical wave vector is k = 2πn/L.
pub type Mode = [i32; 3];

/// The shell of a nonzero mode: the smallest s with |n|² ≤ s².
pub fn shell_of(mode: Mode) -> usize {
    let n2 = norm2(mode);
    debug_assert!(n2 > 0, "k = 0 belongs to no shell");
    // Integer square root rounded up, without floating point at the boundaries.
    let mut s = (n2 as f64).sqrt() as i64;
    while s * s < n2 {
        s += 1;
    }
    while s > 1 && (s - 1) * (s - 1) >= n2 {
        s -= 1;
    }
    s as usize
}

/// |n|² of a mode.
pub fn norm2(mode: Mode) -> i64 {
    mode.iter().map(|&c| (c as i64) * (c as i64)).sum()
}

/// Whether a mode is in the half space that represents each ±n pair once: a > 0, or a = 0 and
/// b > 0, or a = b = 0 and c > 0. Because ρ̂(−k) = conj ρ̂(k) (and likewise p̂ for real
/// velocities), |ρ̂|² and |p̂|² are equal on both members of a pair, so the fast methods compute
/// only this half and count it twice.
pub fn is_half_space(mode: Mode) -> bool {
    let [a, b, c] = mode;
    a > 0 || (a == 0 && (b > 0 || (b == 0 && c > 0)))
}

/// All modes of shells 1..=`shells` (both members of each ±n pair), ordered by shell, then
/// lexicographically.
pub fn all_modes(shells: usize) -> Vec<Mode> {
    let s = shells as i32;
    let mut modes = Vec::new();
    for a in -s..=s {
        for b in -s..=s {
            for c in -s..=s {
                let m = [a, b, c];
                let n2 = norm2(m);
                if n2 > 0 && n2 <= (s as i64) * (s as i64) {
                    modes.push(m);
                }
            }
        }
    }
    modes.sort_by_key(|&m| (shell_of(m), m));
    modes
}

/// The half-space representatives (see [`is_half_space`]) of shells 1..=`shells`.
pub fn half_modes(shells: usize) -> Vec<Mode> {
    all_modes(shells)
        .into_iter()
        .filter(|&m| is_half_space(m))
        .collect()
}

/// Number of modes (both members of each pair) in each shell 1..=`shells`.
pub fn modes_per_shell(shells: usize) -> Vec<usize> {
    let mut counts = vec![0; shells];
    for m in all_modes(shells) {
        counts[shell_of(m) - 1] += 1;
    }
    counts
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shells_one_to_three_hold_6_26_90_modes() {
        assert_eq!(&modes_per_shell(3), &[6, 26, 90]);
    }

    #[test]
    fn the_half_space_holds_exactly_one_of_each_pair() {
        let all = all_modes(4);
        let half = half_modes(4);
        assert_eq!(2 * half.len(), all.len());
        for m in &all {
            let neg = [-m[0], -m[1], -m[2]];
            assert!(is_half_space(*m) != is_half_space(neg), "{m:?}");
        }
    }

    #[test]
    fn shell_boundaries_are_inclusive_at_the_outer_radius() {
        assert_eq!(shell_of([1, 0, 0]), 1);
        assert_eq!(shell_of([1, 1, 0]), 2);
        assert_eq!(shell_of([2, 0, 0]), 2);
        assert_eq!(shell_of([2, 1, 0]), 3);
        assert_eq!(shell_of([3, 0, 0]), 3);
        assert_eq!(shell_of([2, 2, 2]), 4); // |n|² = 12 ≤ 16
        assert_eq!(shell_of([4, 0, 0]), 4);
        assert_eq!(shell_of([4, 1, 0]), 5);
    }
}
