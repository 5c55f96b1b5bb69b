//! Tests of the kinetic theory (src/theory): independent reference values, every check of
//! docs/theory.md, the paper's statements, closed-form against numerical critical lengths, and the
//! 3×3 eigenvalue solver.

use std::f64::consts::PI;

use granhcs_gpu::theory::eigen::{cubic_roots, eigenvalues_3x3, Complex};
use granhcs_gpu::theory::{chi, critical, evaluate, haff, transport, Coefficients, Sonine};

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(f64::MIN_POSITIVE)
}

fn assert_rel(a: f64, b: f64, tol: f64, what: &str) {
    assert!(
        rel(a, b) <= tol,
        "{what}: {a} vs {b} (relative {:e} > {tol:e})",
        rel(a, b)
    );
}

/// (e, φ) grid over which the structural checks run: the paper's range and well beyond it (not
/// below e = 0.2, where the standard variant's heat mode is ill-posed; see
/// `standard_heat_mode_is_ill_posed_at_tiny_restitution`).
fn grid() -> Vec<(f64, f64)> {
    let mut v = Vec::new();
    for e in [0.2, 0.25, 0.3, 0.4, 0.6, 0.8, 0.95, 0.999] {
        for phi in [1e-3, 0.01, 0.05, 0.1, 0.15, 0.2, 0.3, 0.45] {
            v.push((e, phi));
        }
    }
    v
}

// ---------------------------------------------------------------------------------------------
// Independent values.

/// Reference values from tests/data/theory_reference.py: an independent transcription of
/// docs/theory.md in Python/mpmath at 40 digits (not generated from the Rust code), which computes the
/// critical lengths through the dimensional route (k⊥² = ρζ/(2η), k∥² = (3/4)nζ(2g−C_p)/(C_pκ−nμ),
/// L = 2π/k) rather than through the closed forms of the paper's Eqs. 7–8, so agreement also checks
/// those prefactors. Columns: χ, a₂, ζ₀*, η*, κ*, μ*, C_p, g, L_vortex/d, L_cluster/d, haff_rate.
/// Tolerance 1e-12 relative: f64 evaluation of these rational expressions loses at most a few
/// hundred ulps (the worst is μ* at e = 0.8, where the terms of the numerator partly cancel).
#[expect(
    clippy::excessive_precision,
    reason = "the digits are mpmath's, pasted as printed (17 significant)"
)]
const REFERENCE: [(f64, f64, Sonine, [f64; 11]); 8] = [
    (
        0.25,
        0.05,
        Sonine::Standard,
        [
            1.137192010497157,
            0.13434626149540184,
            0.45540538705060329,
            1.4248642277444212,
            3.0471113846379712,
            3.1799421238456116,
            1.1409174583126184,
            1.1322537112010796,
            29.019253033537929,
            19.747957504990907,
            0.32308467741935484,
        ],
    ),
    (
        0.25,
        0.05,
        Sonine::Modified,
        [
            1.137192010497157,
            0.13434626149540184,
            0.45540538705060329,
            1.3175164057443557,
            1.8390890840390927,
            1.4513707461464134,
            1.1409174583126184,
            1.1322537112010796,
            27.90470936356676,
            29.165994500297992,
            0.32308467741935484,
        ],
    ),
    (
        0.25,
        0.15,
        Sonine::Standard,
        [
            1.5062080195399959,
            0.13434626149540184,
            0.60318331450240991,
            1.411925348749894,
            2.8540110316443747,
            3.6520280851030355,
            1.5227780498255494,
            1.4483306836248013,
            8.3667833356858204,
            7.9127348800644,
            0.32308467741935484,
        ],
    ),
    (
        0.25,
        0.15,
        Sonine::Modified,
        [
            1.5062080195399959,
            0.13434626149540184,
            0.60318331450240991,
            1.3199128077265794,
            1.7761635519697307,
            1.6729877430622285,
            1.5227780498255494,
            1.4483306836248013,
            8.0895670055037195,
            9.6477853718852898,
            0.32308467741935484,
        ],
    ),
    (
        0.4,
        0.1,
        Sonine::Standard,
        [
            1.3031550068587106,
            0.084691229891022314,
            0.46334700804323515,
            1.31123772405621,
            2.2188663530270305,
            2.0135226346566693,
            1.3423785594639866,
            1.2807017543859649,
            13.799269928168632,
            16.953167513537557,
            0.28595993322203673,
        ],
    ),
    (
        0.4,
        0.1,
        Sonine::Modified,
        [
            1.3031550068587106,
            0.084691229891022314,
            0.46334700804323515,
            1.2535770923729036,
            1.6883296972210071,
            1.2711675341332072,
            1.3423785594639866,
            1.2807017543859649,
            13.492453064697586,
            17.216167392881511,
            0.28595993322203673,
        ],
    ),
    (
        0.8,
        0.3,
        Sonine::Standard,
        [
            2.478134110787172,
            -0.01257720381807973,
            0.37084351667995344,
            3.560826549050302,
            3.6159900340882309,
            0.61791998952345055,
            2.5355160303613912,
            2.1092436974789916,
            8.4728083567662373,
            16.002170022275581,
            0.1196229802513465,
        ],
    ),
    (
        0.8,
        0.3,
        Sonine::Modified,
        [
            2.478134110787172,
            -0.01257720381807973,
            0.37084351667995344,
            3.5710690624498716,
            3.6767520600247592,
            0.66365185813678256,
            2.5355160303613912,
            2.1092436974789916,
            8.4849853801412322,
            16.103221554063301,
            0.1196229802513465,
        ],
    ),
];

#[test]
fn values_agree_with_the_independent_mpmath_transcription() {
    for (e, phi, s, want) in REFERENCE {
        let c = evaluate(e, phi, s);
        // Each value beside its name, in the order of REFERENCE's columns.
        let got = [
            ("chi", c.chi),
            ("a2", c.a2),
            ("zeta0", c.zeta0),
            ("eta", c.transport.eta),
            ("kappa", c.transport.kappa),
            ("mu", c.transport.mu),
            ("cp", c.cp),
            ("g", c.g),
            ("l_vortex", c.l_vortex.unwrap()),
            ("l_cluster", c.l_cluster.unwrap()),
            ("haff", c.haff_rate()),
        ];
        for ((name, got), want) in got.into_iter().zip(want) {
            assert_rel(got, want, 1e-12, &format!("{name} at e={e} phi={phi} {s}"));
        }
    }
}

#[test]
fn a_hand_computed_point() {
    // By hand at φ = 0.1: χ = 0.95/0.729 = 1.303155…, and at α = 0.25
    // a₂ = 16·0.75·0.875/(81 − 4.25 + 1.40625) = 10.5/78.15625 = 0.1343462614954…
    // (exact rationals; 1e-15 is a few ulps).
    assert_rel(chi::chi(0.1), 0.95 / 0.729, 1e-15, "chi");
    assert_rel(chi::a2(0.25), 10.5 / 78.15625, 1e-15, "a2");
    // ∂φ ln χ at φ = 0.1: 2.4/(0.9·0.95) = 2.807017…
    assert_rel(chi::dlnchi_dphi(0.1), 2.4 / (0.9 * 0.95), 1e-15, "dlnchi");
}

// ---------------------------------------------------------------------------------------------
// docs/theory.md §8 checks.

#[test]
fn dilute_limit_gives_the_bdks98_forms() {
    // BDKS98 (χ = 1, φ = 0): η* = 1/(ν_η* − ζ*/2), κ* = (2/3)(1+2a₂)/(ν_κ* − 2ζ*),
    // μ* = 2[ζ*κ* + (2/3)a₂]/(2ν_κ* − 3ζ*), ν and ζ at χ = 1. At φ = 1e-10 the Enskog corrections
    // are O(φ) with O(10) coefficients, so 1e-8 relative is a bound with margin; the dilute μ*
    // vanishes where a₂ does, so it is compared with an absolute floor of 1e-12.
    let phi = 1e-10;
    for e in [0.05, 0.25, 0.4, 0.6, 0.8, 0.95] {
        for s in Sonine::ALL {
            let c = evaluate(e, phi, s);
            let a = chi::a2(e);
            let zeta = 5.0 / 12.0 * (1.0 - e * e) * (1.0 + 3.0 * a / 16.0);
            // ν at χ = 1: the variant's ν divided by χ(φ).
            let nu_eta = s.nu_eta(e, phi) / chi::chi(phi);
            let nu_kappa = s.nu_kappa(e, phi) / chi::chi(phi);
            let eta = 1.0 / (nu_eta - zeta / 2.0);
            let kappa = 2.0 / 3.0 * (1.0 + 2.0 * a) / (nu_kappa - 2.0 * zeta);
            let mu = 2.0 * (zeta * kappa + 2.0 / 3.0 * a) / (2.0 * nu_kappa - 3.0 * zeta);
            assert_rel(c.transport.eta, eta, 1e-8, &format!("eta e={e} {s}"));
            assert_rel(c.transport.kappa, kappa, 1e-8, &format!("kappa e={e} {s}"));
            assert!(
                (c.transport.mu - mu).abs() <= 1e-8 * mu.abs() + 1e-12,
                "mu e={e} {s}"
            );
            assert_rel(c.zeta0, zeta, 1e-8, "zeta0");
            // g and C_p → 1.
            assert!((c.g - 1.0).abs() < 1e-8 && (c.cp - 1.0).abs() < 1e-8);
        }
    }
}

#[test]
fn dilute_standard_values_match_the_published_bdks98_numbers() {
    // Independent of docs/theory.md's algebra: BDKS98 give at α = 1 the elastic Boltzmann values
    // η* = κ* = 1 and μ* = 0 in these units (first Sonine, by construction of η₀ and κ₀).
    for s in Sonine::ALL {
        let c = evaluate(1.0, 1e-12, s);
        assert_rel(c.transport.eta, 1.0, 1e-10, "eta");
        assert_rel(c.transport.kappa, 1.0, 1e-10, "kappa");
        assert_eq!(c.transport.mu, 0.0);
    }
}

#[test]
fn elastic_limit() {
    // α = 1: a₂ = ζ* = μ* = 0 exactly; η* = (1/χ)(1 + 8φχ/5)² + 768φ²χ/(25π),
    // κ* = (1/χ)(1 + 12φχ/5)² + 512φ²χ/(25π) (docs/theory.md). Same algebra rearranged: 1e-13.
    for phi in [0.01, 0.05, 0.15, 0.3, 0.45] {
        for s in Sonine::ALL {
            let c = evaluate(1.0, phi, s);
            let x = chi::chi(phi);
            assert_eq!(c.a2, 0.0);
            assert_eq!(c.zeta0, 0.0);
            assert_eq!(c.transport.mu, 0.0);
            let eta = (1.0 + 1.6 * phi * x).powi(2) / x + 768.0 / (25.0 * PI) * phi * phi * x;
            let kappa = (1.0 + 2.4 * phi * x).powi(2) / x + 512.0 / (25.0 * PI) * phi * phi * x;
            assert_rel(c.transport.eta, eta, 1e-13, "eta");
            assert_rel(c.transport.kappa, kappa, 1e-13, "kappa");
            // No instability at any L.
            assert_eq!(c.l_vortex, None);
            assert_eq!(c.l_cluster, None);
            assert_eq!(c.haff_rate(), 0.0);
            let h = c.hydro();
            assert_eq!(h.k_vortex_numeric(), None);
            assert_eq!(h.k_cluster_numeric(), None);
        }
    }
}

#[test]
fn l_vortex_grows_as_one_over_sqrt_one_minus_alpha() {
    // As α → 1, ζ₀* = (5/12)χ(1−α²)(1+3a₂/16) → (5/6)χ(1−α) and η* → its elastic value, so
    // L_vortex·√(1−α) → (5π/4)√π λ_B √(η*_el/((5/6)χ)). Corrections are O(1−α) with O(1)
    // coefficients: 1e-3 at 1−α = 1e-4 has margin, and the corrections must shrink tenfold per
    // decade (first order).
    for phi in [0.05, 0.15, 0.3] {
        for s in Sonine::ALL {
            let el = evaluate(1.0, phi, s);
            let limit = 1.25
                * PI
                * PI.sqrt()
                * critical::lambda_b(phi)
                * (el.transport.eta / (5.0 / 6.0 * el.chi)).sqrt();
            let dev = |d: f64| {
                let c = evaluate(1.0 - d, phi, s);
                c.l_vortex.unwrap() * d.sqrt() / limit - 1.0
            };
            assert!(dev(1e-4).abs() < 1e-3, "phi={phi} {s}: {}", dev(1e-4));
            let ratio = dev(1e-3) / dev(1e-4);
            assert!((ratio - 10.0).abs() < 0.5, "first-order approach: {ratio}");
            // L_cluster diverges too.
            assert!(evaluate(1.0 - 1e-6, phi, s).l_cluster.unwrap() > 1e3);
        }
    }
}

#[test]
#[expect(
    clippy::excessive_precision,
    reason = "the digits are mpmath's, pasted as printed"
)]
fn haff_rate_at_alpha_quarter() {
    // docs/theory.md: d ln T/d(cpp) = −(1/3)(1−α²)(1+3a₂/16)/(1−a₂/16) ≈ −0.3231 at α = 0.25; the
    // exact value −0.32308467741935484 is from tests/data/theory_reference.py (mpmath).
    let r = haff::dlnt_dcpp(0.25);
    assert!((r + 0.3231).abs() < 5e-5, "{r}");
    assert_rel(r, -0.32308467741935484, 1e-14, "dlnT/dcpp");
    assert_eq!(haff::haff_rate(0.25), -r);
    // Independent of φ, and equal to −ζ/ω built from the dimensional ζ = ζ₀*ν₀ and
    // ω = ω_E(1 − a₂/16) (different algebra: 1e-13).
    for phi in [0.01, 0.1, 0.3] {
        for e in [0.25, 0.6, 0.9] {
            let c = evaluate(e, phi, Sonine::Standard);
            let h = c.hydro();
            assert_rel(-h.zeta / h.omega, c.dlnt_dcpp, 1e-13, "zeta/omega");
            assert_rel(h.omega, haff::collision_frequency(e, phi), 1e-14, "omega");
        }
    }
}

#[test]
fn transport_is_what_evaluate_reports() {
    let c = evaluate(0.3, 0.12, Sonine::Modified);
    let t = transport::transport(0.3, 0.12, Sonine::Modified);
    assert_eq!(
        (
            c.transport.eta,
            c.transport.kappa,
            c.transport.mu,
            c.transport.gamma
        ),
        (t.eta, t.kappa, t.mu, t.gamma)
    );
    // μ* = μ_k*(1 + (6/5)φχ(1+α)) and κ*, η* assemble from their kinetic parts.
    assert_rel(
        c.transport.mu,
        c.transport.mu_k * (1.0 + 1.2 * c.phi * c.chi * 1.3),
        1e-15,
        "mu",
    );
}

#[test]
fn variants_differ_only_in_the_collision_frequencies() {
    // At α = 1/√2 a₂ = 0, so the two variants must coincide to round-off.
    let e = std::f64::consts::FRAC_1_SQRT_2;
    for phi in [0.05, 0.2] {
        let a = evaluate(e, phi, Sonine::Standard);
        let b = evaluate(e, phi, Sonine::Modified);
        assert_rel(a.transport.eta, b.transport.eta, 1e-13, "eta");
        assert_rel(a.transport.kappa, b.transport.kappa, 1e-13, "kappa");
        assert_rel(
            a.l_cluster.unwrap(),
            b.l_cluster.unwrap(),
            1e-12,
            "l_cluster",
        );
    }
    // Elsewhere ζ₀*, χ, g, C_p are shared; the heat-flux coefficients are not.
    let a = evaluate(0.25, 0.1, Sonine::Standard);
    let b = evaluate(0.25, 0.1, Sonine::Modified);
    assert_eq!((a.zeta0, a.chi, a.g, a.cp), (b.zeta0, b.chi, b.g, b.cp));
    assert!(a.transport.kappa > 1.5 * b.transport.kappa);
}

// ---------------------------------------------------------------------------------------------
// The paper's statements (the paper, Figs. 3–4).

#[test]
fn paper_alpha_quarter_orders_the_instabilities_oppositely() {
    // At e = 0.25, φ = 0.05–0.15: standard L_cluster < L_vortex, modified L_vortex < L_cluster.
    for i in 0..=10 {
        let phi = 0.05 + 0.01 * i as f64;
        let st = evaluate(0.25, phi, Sonine::Standard);
        let md = evaluate(0.25, phi, Sonine::Modified);
        assert!(
            st.l_cluster.unwrap() < st.l_vortex.unwrap(),
            "standard phi={phi}"
        );
        assert!(
            md.l_vortex.unwrap() < md.l_cluster.unwrap(),
            "modified phi={phi}"
        );
        assert_eq!(st.first_instability(), Some("cluster"));
        assert_eq!(md.first_instability(), Some("vortex"));
    }
}

#[test]
fn paper_alpha_point_four_gives_nearly_equal_l_cluster() {
    // "A negligible difference between the standard and modified theories for e = 0.4": within a
    // few percent (the largest gap, 3.2 %, is at φ = 0.05), while at e = 0.25 they differ by 20–50 %.
    for i in 0..=10 {
        let phi = 0.05 + 0.01 * i as f64;
        let st = evaluate(0.4, phi, Sonine::Standard).l_cluster.unwrap();
        let md = evaluate(0.4, phi, Sonine::Modified).l_cluster.unwrap();
        assert!(rel(md, st) < 0.04, "phi={phi}: {md} vs {st}");
        let st = evaluate(0.25, phi, Sonine::Standard).l_cluster.unwrap();
        let md = evaluate(0.25, phi, Sonine::Modified).l_cluster.unwrap();
        assert!(rel(md, st) > 0.15, "e=0.25 phi={phi}");
    }
}

// ---------------------------------------------------------------------------------------------
// Growth rates and their zero crossings.

fn point(e: f64, phi: f64, s: Sonine) -> Coefficients {
    evaluate(e, phi, s)
}

#[test]
fn numerical_zero_crossings_equal_the_closed_forms() {
    // Bisection on s⊥(k) and on the largest real part of the eigenvalues of M(k), to round-off;
    // required agreement 1e-8 relative (issue 2). Observed: a few ulps.
    for (e, phi) in grid() {
        for s in Sonine::ALL {
            let c = point(e, phi, s);
            let h = c.hydro();
            let lv = 2.0 * PI / h.k_vortex_numeric().unwrap();
            let lc = 2.0 * PI / h.k_cluster_numeric().unwrap();
            assert_rel(
                lv,
                c.l_vortex.unwrap(),
                1e-8,
                &format!("L_vortex e={e} phi={phi} {s}"),
            );
            assert_rel(
                lc,
                c.l_cluster.unwrap(),
                1e-8,
                &format!("L_cluster e={e} phi={phi} {s}"),
            );
            // The dimensional closed forms of docs/theory.md's derivation agree with Eqs. 7–8.
            assert_rel(
                2.0 * PI / h.k_vortex().unwrap(),
                c.l_vortex.unwrap(),
                1e-12,
                "kv",
            );
            assert_rel(
                2.0 * PI / h.k_cluster().unwrap(),
                c.l_cluster.unwrap(),
                1e-12,
                "kc",
            );
        }
    }
}

#[test]
fn growth_rates_change_sign_at_the_critical_wavenumbers() {
    for (e, phi) in grid() {
        for s in Sonine::ALL {
            let h = point(e, phi, s).hydro();
            let kv = h.k_vortex().unwrap();
            let kc = h.k_cluster().unwrap();
            assert!(h.s_transverse(0.9 * kv) > 0.0 && h.s_transverse(1.1 * kv) < 0.0);
            // Below k∥ the leading longitudinal mode is real and growing; above, all decay.
            let below = h.s_longitudinal(0.9 * kc);
            assert!(
                below[0].re > 0.0 && below[0].im == 0.0,
                "e={e} phi={phi} {s}"
            );
            assert!(below[1].re < 0.0);
            assert!(h.s_longitudinal(1.1 * kc).iter().all(|z| z.re < 0.0));
        }
    }
}

#[test]
fn growth_rates_at_long_wavelength_are_the_cooling_rates() {
    // At k → 0 the equations decouple: s⊥ = ζ/2, and M = [[0,0,0],[−ζg,−ζ/2,0],[0,0,ζ/2]] has
    // eigenvalues ζ/2, 0, −ζ/2. Per collision per particle ζ/(2ω) = haff_rate/2.
    let c = point(0.25, 0.1, Sonine::Modified);
    let h = c.hydro();
    assert_rel(
        h.s_transverse_per_cpp(0.0),
        0.5 * c.haff_rate(),
        1e-14,
        "s_perp(0)",
    );
    let s = h.s_longitudinal_per_cpp(0.0);
    assert_rel(s[0].re, 0.5 * c.haff_rate(), 1e-13, "s_long(0)[0]");
    assert!(s[1].re.abs() < 1e-15 && s[1].im == 0.0);
    assert_rel(s[2].re, -0.5 * c.haff_rate(), 1e-13, "s_long(0)[2]");
}

#[test]
fn longitudinal_eigenvalues_satisfy_their_matrix() {
    // Trace and determinant are the sum and product of the eigenvalues (to round-off relative to
    // the matrix scale).
    for (e, phi) in grid() {
        let h = point(e, phi, Sonine::Standard).hydro();
        for k in [0.01, 0.1, 0.5, 2.0] {
            let m = h.longitudinal_matrix(k);
            let z = h.s_longitudinal(k);
            let scale = m.iter().flatten().fold(0.0f64, |a, x| a.max(x.abs()));
            let tr = m[0][0] + m[1][1] + m[2][2];
            let sum = z[0] + z[1] + z[2];
            assert!((sum.re - tr).abs() < 1e-12 * scale && sum.im.abs() < 1e-12 * scale);
        }
    }
}

#[test]
fn standard_heat_mode_is_ill_posed_at_tiny_restitution() {
    // Found while testing: below e ≈ 0.188 (dilute; 0.168 at φ = 0.1, 0.104 at φ = 0.2, by
    // bisection on tests/data/theory_reference.py, so it is the formulas, not the code) the
    // standard variant's μ* exceeds κ*C_p: the effective heat
    // diffusivity D_κC_p − D_μ is negative, det M(k) never vanishes, and the leading longitudinal
    // rate stays positive at every k. No critical length exists; the modified variant is fine.
    for (e, phi) in [(0.05, 0.01), (0.05, 0.1), (0.15, 0.05), (0.18, 1e-3)] {
        let st = point(e, phi, Sonine::Standard);
        assert!(st.heat_mode_ill_posed());
        assert_eq!(st.l_cluster, None);
        assert_eq!(st.first_instability(), None);
        let h = st.hydro();
        assert_eq!(h.k_cluster_numeric(), None);
        assert!(h.s_longitudinal(100.0 * h.k_vortex().unwrap())[0].re > 0.0);
        let md = point(e, phi, Sonine::Modified);
        assert!(!md.heat_mode_ill_posed() && md.l_cluster.is_some());
    }
    // In the paper's range both variants are well posed.
    for e in [0.25, 0.3, 0.4] {
        for s in Sonine::ALL {
            assert!(!point(e, 0.05, s).heat_mode_ill_posed());
        }
    }
}

// ---------------------------------------------------------------------------------------------
// The eigenvalue solver.

type M3 = [[f64; 3]; 3];

fn mul(a: &M3, b: &M3) -> M3 {
    let mut c = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            for k in 0..3 {
                c[i][j] += a[i][k] * b[k][j];
            }
        }
    }
    c
}

fn inverse(a: &M3) -> M3 {
    let det = a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1])
        - a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0])
        + a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0]);
    std::array::from_fn(|i| {
        std::array::from_fn(|j| {
            // Cofactor of a[j][i] (the adjugate is the transposed cofactor matrix).
            let r: Vec<usize> = (0..3).filter(|&x| x != j).collect();
            let c: Vec<usize> = (0..3).filter(|&x| x != i).collect();
            let minor = a[r[0]][c[0]] * a[r[1]][c[1]] - a[r[0]][c[1]] * a[r[1]][c[0]];
            let sign = if (i + j) % 2 == 0 { 1.0 } else { -1.0 };
            sign * minor / det
        })
    })
}

/// P B P⁻¹ with a fixed, well-conditioned P: same eigenvalues as B, no visible structure.
fn similar(b: &M3) -> M3 {
    let p = [[2.0, -1.0, 0.5], [0.3, 1.5, -0.7], [-0.4, 0.8, 1.9]];
    mul(&mul(&p, b), &inverse(&p))
}

fn assert_eigs(got: [Complex; 3], want: [Complex; 3], tol: f64) {
    for (g, w) in got.iter().zip(want.iter()) {
        assert!(
            (*g - *w).abs() <= tol * w.abs().max(1.0),
            "got {got:?}, want {want:?}"
        );
    }
}

const fn c(re: f64, im: f64) -> Complex {
    Complex::new(re, im)
}

#[test]
fn eigen_three_distinct_real() {
    // Simple eigenvalues of a well-conditioned matrix: a few ulps of the matrix norm, 1e-12.
    let b = [[3.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 0.5]];
    let want = [c(3.0, 0.0), c(0.5, 0.0), c(-1.0, 0.0)];
    assert_eigs(eigenvalues_3x3(&b), want, 1e-14);
    assert_eigs(eigenvalues_3x3(&similar(&b)), want, 1e-12);
    // Triangular: eigenvalues on the diagonal.
    let t = [[1.0, 5.0, -3.0], [0.0, 2.0, 7.0], [0.0, 0.0, -4.0]];
    assert_eigs(
        eigenvalues_3x3(&t),
        [c(2.0, 0.0), c(1.0, 0.0), c(-4.0, 0.0)],
        1e-12,
    );
}

#[test]
fn eigen_complex_pair() {
    // Block [[a, −b], [b, a]] ⊕ [r] has a ± ib and r.
    let b = [[-0.3, -2.0, 0.0], [2.0, -0.3, 0.0], [0.0, 0.0, 1.2]];
    let want = [c(1.2, 0.0), c(-0.3, 2.0), c(-0.3, -2.0)];
    let got = eigenvalues_3x3(&similar(&b));
    assert_eigs(got, want, 1e-12);
    assert_eq!(got[1], got[2].conj());
    // A rotation: e^{±iθ} and 1.
    let th: f64 = 0.7;
    let r = [
        [th.cos(), -th.sin(), 0.0],
        [th.sin(), th.cos(), 0.0],
        [0.0, 0.0, 1.0],
    ];
    assert_eigs(
        eigenvalues_3x3(&r),
        [c(1.0, 0.0), c(th.cos(), th.sin()), c(th.cos(), -th.sin())],
        1e-14,
    );
    // Real root below the pair's real part.
    let b = [[5.0, -1.0, 0.0], [1.0, 5.0, 0.0], [0.0, 0.0, -7.0]];
    assert_eigs(
        eigenvalues_3x3(&similar(&b)),
        [c(5.0, 1.0), c(5.0, -1.0), c(-7.0, 0.0)],
        1e-12,
    );
}

#[test]
fn eigen_zero_and_tiny_eigenvalues_keep_relative_accuracy() {
    // The critical wavenumber is where an eigenvalue passes through 0: a small eigenvalue must be
    // accurate relative to itself, not only to the matrix norm (Newton on the cubic gives that).
    for small in [0.0, 1e-9, -1e-13] {
        let b = [[small, 0.0, 0.0], [0.0, -2.0, 0.0], [0.0, 0.0, 3.0]];
        let got = eigenvalues_3x3(&b);
        assert!(
            (got[1].re - small).abs() <= 1e-15 * small.abs() + 1e-300,
            "{got:?}"
        );
    }
}

#[test]
fn eigen_repeated_roots() {
    // A double root is ill-conditioned: perturbations of ε move it by √ε ~ 1e-8; 1e-6 tolerance.
    let b = [[2.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, 5.0]];
    let got = eigenvalues_3x3(&similar(&b));
    assert_eigs(got, [c(5.0, 0.0), c(2.0, 0.0), c(2.0, 0.0)], 1e-6);
    // A triple root (Jordan block): ε^(1/3) ~ 6e-6; 1e-4 tolerance.
    let j = [[1.0, 1.0, 0.0], [0.0, 1.0, 1.0], [0.0, 0.0, 1.0]];
    let got = eigenvalues_3x3(&j);
    assert_eigs(got, [c(1.0, 0.0); 3], 1e-4);
    // Identity and zero matrix: exact.
    let i = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    assert_eigs(eigenvalues_3x3(&i), [c(1.0, 0.0); 3], 1e-12);
    assert_eq!(eigenvalues_3x3(&[[0.0; 3]; 3]), [c(0.0, 0.0); 3]);
}

#[test]
fn eigen_is_scale_invariant() {
    // Scaling by 1e±150 must neither overflow nor underflow the cubic's coefficients.
    let b = similar(&[[-0.3, -2.0, 0.0], [2.0, -0.3, 0.0], [0.0, 0.0, 1.2]]);
    for s in [1e-150, 1e150] {
        let m = b.map(|r| r.map(|x| x * s));
        let want = [c(1.2 * s, 0.0), c(-0.3 * s, 2.0 * s), c(-0.3 * s, -2.0 * s)];
        let got = eigenvalues_3x3(&m);
        for (g, w) in got.iter().zip(want.iter()) {
            assert!((*g - *w).abs() <= 1e-12 * s * 2.0, "{got:?}");
        }
    }
}

#[test]
fn eigen_companion_matrices_of_known_cubics() {
    // Companion matrix of (λ − 1)(λ − 10)(λ − 100) = λ³ − 111λ² + 1110λ − 1000: widely spread roots.
    let m = [[111.0, -1110.0, 1000.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
    assert_eigs(
        eigenvalues_3x3(&m),
        [c(100.0, 0.0), c(10.0, 0.0), c(1.0, 0.0)],
        1e-12,
    );
    // The cubic solver directly: λ³ + 1 = 0 has −1 and e^{±iπ/3}.
    let r = cubic_roots(0.0, 0.0, 1.0);
    let h = 3f64.sqrt() / 2.0;
    assert_eigs(r, [c(0.5, h), c(0.5, -h), c(-1.0, 0.0)], 1e-14);
    // λ³ − λ = 0 (q = 0 and three real roots).
    assert_eigs(
        cubic_roots(0.0, -1.0, 0.0),
        [c(1.0, 0.0), c(0.0, 0.0), c(-1.0, 0.0)],
        1e-14,
    );
}

#[test]
fn eigen_random_matrices_satisfy_trace_and_determinant() {
    // A tiny LCG (no test dependency on rand's stream): 500 matrices with entries in (−1, 1).
    let mut state: u64 = 0x2545_F491_4F6C_DD1D;
    let mut next = || {
        state = state
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (state >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    for _ in 0..500 {
        let m: M3 = [
            [next(), next(), next()],
            [next(), next(), next()],
            [next(), next(), next()],
        ];
        let z = eigenvalues_3x3(&m);
        let tr = m[0][0] + m[1][1] + m[2][2];
        let det = m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
        let sum = z[0] + z[1] + z[2];
        let prod = z[0] * z[1] * z[2];
        // Near-double roots lose up to √ε in each root but not in their sum and product.
        assert!(
            (sum.re - tr).abs() < 1e-9 && sum.im.abs() < 1e-9,
            "{m:?} {z:?}"
        );
        assert!(
            (prod.re - det).abs() < 1e-9 && prod.im.abs() < 1e-9,
            "{m:?} {z:?}"
        );
        // Sorted by real part, conjugate pairs exact.
        assert!(z[0].re >= z[1].re && z[1].re >= z[2].re);
        let complex: Vec<&Complex> = z.iter().filter(|w| w.im != 0.0).collect();
        assert!(complex.is_empty() || (complex.len() == 2 && *complex[0] == complex[1].conj()));
    }
}

// --- The theory with a measured cooling rate (src/theory/measured.rs) ---

#[test]
fn measured_rate_equal_to_haff_is_the_plain_theory() {
    use granhcs_gpu::theory::measured::{evaluate_measured, ZetaScope};
    for (e, phi) in grid() {
        for s in Sonine::ALL {
            let plain = evaluate(e, phi, s);
            for scope in [ZetaScope::Everywhere, ZetaScope::Stability] {
                let m = evaluate_measured(e, phi, s, haff::haff_rate(e), scope);
                // R/haff_rate = 1 up to one rounding: 1e-12 leaves ample room.
                for (a, b, what) in [
                    (m.zeta0, plain.zeta0, "zeta0"),
                    (m.transport.eta, plain.transport.eta, "eta"),
                    (m.transport.kappa, plain.transport.kappa, "kappa"),
                    (m.transport.mu, plain.transport.mu, "mu"),
                    (m.haff_rate(), plain.haff_rate(), "haff"),
                ] {
                    assert!(
                        (a - b).abs() <= 1e-12 * b.abs().max(1e-300),
                        "{what} at e {e} phi {phi}: {a} vs {b}"
                    );
                }
                for (a, b) in [(m.l_vortex, plain.l_vortex), (m.l_cluster, plain.l_cluster)] {
                    match (a, b) {
                        (Some(a), Some(b)) => assert_rel(a, b, 1e-12, "L"),
                        (a, b) => assert_eq!(a.is_some(), b.is_some()),
                    }
                }
            }
        }
    }
}

#[test]
fn measured_rate_scales_the_lengths_as_derived_by_hand() {
    use granhcs_gpu::theory::measured::{evaluate_measured, ZetaScope};
    let (e, s) = (0.25, Sonine::Modified);
    let haff = haff::haff_rate(e);
    let r = 0.8 * haff;
    // Stability only: η*, κ*, μ* unchanged, L_vortex ∝ (ζ₀*)^(−1/2) and L_cluster ∝ (ζ₀*)^(−1/2)
    // (G05's closed forms), so both grow by 1/√0.8 exactly (round-off: 1e-12).
    for phi in [0.05, 0.1, 0.15] {
        let p = evaluate(e, phi, s);
        let m = evaluate_measured(e, phi, s, r, ZetaScope::Stability);
        assert_rel(
            m.l_vortex.unwrap(),
            p.l_vortex.unwrap() / 0.8f64.sqrt(),
            1e-12,
            "L_vortex",
        );
        assert_rel(
            m.l_cluster.unwrap(),
            p.l_cluster.unwrap() / 0.8f64.sqrt(),
            1e-12,
            "L_cluster",
        );
        assert_rel(m.transport.eta, p.transport.eta, 1e-15, "eta unchanged");
    }
    // Everywhere, dilute limit (BDKS98): η* = 1/(ν_η* − ζ*/2) with ζ* → 0.8ζ*, so
    // L_vortex(R)/L_vortex = √[(ν_η* − ζ*/2)/(0.8(ν_η* − 0.8ζ*/2))]. At φ = 1e-7 the collisional
    // corrections are O(φ) ≈ 1e-7 relative; tolerance 1e-6.
    let phi = 1e-7;
    let nu = s.nu_eta(e, phi);
    let z = chi::zeta0_star(e, phi);
    let want = ((nu - 0.5 * z) / (0.8 * (nu - 0.4 * z))).sqrt();
    let p = evaluate(e, phi, s);
    let m = evaluate_measured(e, phi, s, r, ZetaScope::Everywhere);
    assert_rel(
        m.l_vortex.unwrap() / p.l_vortex.unwrap(),
        want,
        1e-6,
        "dilute vortex ratio",
    );
    assert_rel(m.transport.eta, 1.0 / (nu - 0.4 * z), 1e-6, "dilute eta");
    assert_rel(m.haff_rate(), r, 1e-15, "the theory cools at R");
}
