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
    tables(shells).map_or_else(|| build_all(shells), |t| t.all.clone())
}

/// The half-space representatives (see [`is_half_space`]) of shells 1..=`shells`.
pub fn half_modes(shells: usize) -> Vec<Mode> {
    tables(shells).map_or_else(|| half_of(&build_all(shells)), |t| t.half.clone())
}

/// Number of modes (both members of each pair) in each shell 1..=`shells`.
pub fn modes_per_shell(shells: usize) -> Vec<usize> {
    tables(shells).map_or_else(
        || per_shell(shells, &build_all(shells)),
        |t| t.per_shell.clone(),
    )
}

/// Shells whose mode lists are built once and kept ([`tables`]): every S the program accepts.
const KEPT_SHELLS: usize = super::MAX_SHELLS;

/// The three lists of one S, built once: the observers ask for the same S at every sample, and
/// building them (a sort of the (2S + 1)³ cube by shell) cost more than a first-shell sum over
/// two thousand particles (issue 25 item 2).
#[derive(Debug)]
struct Tables {
    all: Vec<Mode>,
    half: Vec<Mode>,
    per_shell: Vec<usize>,
}

/// The kept lists of S (`None` for S = 0 or above [`KEPT_SHELLS`]: built on each call).
fn tables(shells: usize) -> Option<&'static Tables> {
    static KEPT: [std::sync::OnceLock<Tables>; KEPT_SHELLS] =
        [const { std::sync::OnceLock::new() }; KEPT_SHELLS];
    let slot = KEPT.get(shells.checked_sub(1)?)?;
    Some(slot.get_or_init(|| {
        let all = build_all(shells);
        Tables {
            half: half_of(&all),
            per_shell: per_shell(shells, &all),
            all,
        }
    }))
}

/// [`all_modes`], built.
fn build_all(shells: usize) -> Vec<Mode> {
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

/// The half-space members of `all`, in its order.
fn half_of(all: &[Mode]) -> Vec<Mode> {
    all.iter().copied().filter(|&m| is_half_space(m)).collect()
}

/// The shell counts of `all`.
fn per_shell(shells: usize, all: &[Mode]) -> Vec<usize> {
    let mut counts = vec![0; shells];
    for &m in all {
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
    fn the_kept_lists_are_the_built_ones() {
        for shells in [1, 2, 4, 7, KEPT_SHELLS, KEPT_SHELLS + 1] {
            let all = build_all(shells);
            assert_eq!(all_modes(shells), all);
            assert_eq!(half_modes(shells), half_of(&all));
            assert_eq!(modes_per_shell(shells), per_shell(shells, &all));
        }
        assert!(all_modes(0).is_empty() && modes_per_shell(0).is_empty());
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
