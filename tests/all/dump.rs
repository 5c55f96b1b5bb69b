//! Dumps: our extended XYZ round trip, files written by ASE and in LAMMPS format (fixtures in
//! tests/data/, made by tests/data/make_fixtures.py), and malformed files.

use std::f64::consts::PI;
use std::path::PathBuf;

use glam::DVec3;
use granhcs_gpu::dump::{self, extxyz, DumpError, Format};
use granhcs_gpu::spectra::{self, modes, Method, Spectra};
use granhcs_gpu::state::ParticleState;

fn data(name: &str) -> PathBuf {
    crate::common::source_dir().join("tests/data").join(name)
}

/// The state of tests/data/make_fixtures.py, by the same formula.
fn known_state() -> ParticleState {
    let (n, l) = (64, 7.5);
    let (a, b, c) = (0.6180339887498949, 0.7548776662466927, 0.5698402909980532);
    let frac = |x: f64| x.rem_euclid(1.0);
    let mut positions = Vec::new();
    let mut velocities = Vec::new();
    for j in 0..n {
        let jf = j as f64;
        positions.push(DVec3::new(
            l * frac(jf * a + 0.1),
            l * frac(jf * b + 0.2),
            l * frac(jf * c + 0.3),
        ));
        velocities.push(DVec3::new(
            (jf + 1.0).sin(),
            (2.0 * jf + 1.0).cos(),
            (3.0 * jf + 0.5).sin(),
        ));
    }
    ParticleState {
        box_length: l,
        positions,
        velocities,
    }
}

fn max_dev(a: &[DVec3], b: &[DVec3]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (*x - *y).abs().max_element())
        .fold(0.0, f64::max)
}

/// Bound on how much R(s) and P(s) can move when every position moves by at most `dx` per
/// component and every velocity by at most `du`, for N particles with |u| ≤ umax in a box L.
/// |Δ exp(ik·x)| ≤ |k|·√3·dx, so |Δρ̂| ≤ (N/2π)·|k|√3·dx and |ρ̂| ≤ N/2π; |Δ|ρ̂|²| ≤
/// 2|ρ̂||Δρ̂| + |Δρ̂|², summed over the shell's modes; likewise for p̂ with |u| ≤ umax and
/// |Δ(u e^{ik·x})| ≤ √3·du + umax·|k|√3·dx.
fn perturbation_bound(s: usize, n: f64, l: f64, dx: f64, du: f64, umax: f64) -> (f64, f64) {
    let modes_s = modes::modes_per_shell(s)[s - 1] as f64;
    let k = 2.0 * PI * s as f64 / l;
    let d_rho = n / (2.0 * PI) * k * 3f64.sqrt() * dx;
    let rho = n / (2.0 * PI);
    let d_p = n / (2.0 * PI) * 3f64.sqrt() * (3f64.sqrt() * du + umax * k * 3f64.sqrt() * dx);
    let p = n / (2.0 * PI) * umax * 3f64.sqrt();
    (
        modes_s * (2.0 * rho * d_rho + d_rho * d_rho),
        modes_s * (2.0 * p * d_p + d_p * d_p),
    )
}

fn assert_spectra_within(a: &Spectra, b: &Spectra, dx: f64, du: f64, what: &str) {
    for s in 1..=a.r.len() {
        let (br, bp) = perturbation_bound(s, 64.0, 7.5, dx, du, 3f64.sqrt());
        let (dr, dp) = (
            (a.r[s - 1] - b.r[s - 1]).abs(),
            (a.p[s - 1] - b.p[s - 1]).abs(),
        );
        assert!(dr <= br, "{what}: R({s}) differs by {dr:e} > bound {br:e}");
        assert!(dp <= bp, "{what}: P({s}) differs by {dp:e} > bound {bp:e}");
    }
}

#[test]
fn our_extended_xyz_reads_back_exactly() {
    let state = known_state();
    let dir = std::env::temp_dir().join(format!("granhcs-dump-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("ours.extxyz");
    extxyz::write_file(&path, &state, Some(3.25), Some(120.0)).unwrap();
    let back = dump::read_dump(&path, None).unwrap();
    assert_eq!(
        back.state, state,
        "shortest round-trip numbers give the same bits"
    );
    assert!(back.has_velocities);
    // The file states the unit mass (its masses column, for ASE's get_velocities()).
    assert_eq!(
        (back.time, back.cpp, back.mass),
        (Some(3.25), Some(120.0), Some(1.0))
    );
    assert_eq!(back.format, Format::ExtXyz);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn an_ase_file_reads_as_the_known_state_within_its_eight_decimals() {
    let d = dump::read_dump(&data("ase_state.extxyz"), None).unwrap();
    let state = known_state();
    assert_eq!(d.state.box_length, 7.5);
    // ASE writes %16.8f: every number is off by at most 5e-9 (plus the rounding of the sum).
    assert!(max_dev(&d.state.positions, &state.positions) <= 5.1e-9);
    assert!(max_dev(&d.state.velocities, &state.velocities) <= 5.1e-9);
    assert_eq!((d.mass, d.time), (Some(1.0), Some(12.5)));

    let heavy = dump::read_dump(&data("ase_state_mass2.extxyz"), None).unwrap();
    assert_eq!(heavy.mass, Some(2.0));
    // Momenta 2v rounded to 5e-9, divided by 2.
    assert!(max_dev(&heavy.state.velocities, &state.velocities) <= 2.6e-9);
}

#[test]
fn a_lammps_dump_reads_as_the_known_state_sorted_by_id_and_wrapped() {
    let d = dump::read_dump(&data("lammps_state.dump"), None).unwrap();
    let state = known_state();
    assert_eq!(d.format, Format::Lammps);
    assert_eq!(d.state.box_length, 7.5);
    // %.15g keeps 15 significant digits (≤ 4e-15 relative of 7.5), plus the −L/2 shift and back.
    assert!(max_dev(&d.state.positions, &state.positions) < 1e-13);
    assert!(max_dev(&d.state.velocities, &state.velocities) < 1e-14);
}

#[test]
fn spectra_of_foreign_files_equal_those_of_our_dump_of_the_same_state() {
    let shells = 4;
    let ours = spectra::spectra(&known_state(), shells, Method::Direct).unwrap();
    let ase = dump::read_dump(&data("ase_state.extxyz"), None).unwrap();
    let ase_spec = spectra::spectra(&ase.state, shells, Method::Direct).unwrap();
    assert_spectra_within(&ase_spec, &ours, 5.1e-9, 5.1e-9, "ASE vs ours");
    let lmp = dump::read_dump(&data("lammps_state.dump"), None).unwrap();
    let lmp_spec = spectra::spectra(&lmp.state, shells, Method::Direct).unwrap();
    assert_spectra_within(&lmp_spec, &ours, 1e-13, 1e-14, "LAMMPS vs ours");

    // Our dump of the state read from ASE gives back the very same numbers.
    let dir = std::env::temp_dir().join(format!("granhcs-dump-ase-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("ase-again.extxyz");
    extxyz::write_file(&path, &ase.state, None, None).unwrap();
    let again = dump::read_dump(&path, None).unwrap();
    assert_eq!(
        spectra::spectra(&again.state, shells, Method::Direct).unwrap(),
        ase_spec
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn our_spectra_of_the_known_state_match_an_independent_numpy_sum() {
    let text = std::fs::read_to_string(data("expected_spectra.json")).unwrap();
    let want: serde_json::Value = serde_json::from_str(&text).unwrap();
    let got = spectra::spectra(&known_state(), 4, Method::Direct).unwrap();
    for s in 0..4 {
        for (name, ours) in [("R", got.r[s]), ("P", got.p[s])] {
            let theirs = want[name][s].as_f64().unwrap();
            // Two double-precision sums of 64 terms (and libm sin/cos in Python's state):
            // round-off only.
            assert!(
                (ours - theirs).abs() <= 1e-10 * theirs.abs().max(1.0),
                "{name}({}) ours {ours} numpy {theirs}",
                s + 1
            );
        }
    }
}

/// Read `text` as a file called `bad.dump` and return the one-line message.
fn error_of(text: &str) -> String {
    let err = dump::read_dump_str(text, "bad.dump", None).expect_err("should be refused");
    let msg = err.to_string();
    assert!(!msg.contains('\n'), "one line: {msg}");
    assert!(msg.starts_with("bad.dump"), "names the file: {msg}");
    msg
}

#[test]
fn malformed_files_give_one_line_with_file_line_and_what_was_expected() {
    let lattice = "Lattice=\"5 0 0 0 5 0 0 0 5\" Properties=species:S:1:pos:R:3:velo:R:3";
    let cases: Vec<(String, &str)> = vec![
        (String::new(), "bad.dump:1: expected the number of particles"),
        ("abc\n".into(), "bad.dump:1: expected the number of particles"),
        ("2\n".into(), "bad.dump:2: expected a comment line"),
        (format!("2\n{lattice}\nX 1 2 3 0 0 0\n"), "bad.dump:4: expected particle 2 of 2"),
        (format!("1\n{lattice}\nX 1 2 zz 0 0 0\n"), "bad.dump:3: expected a position component"),
        (format!("1\n{lattice}\nX 1 2 3 0 0\n"), "bad.dump:3: expected 7 columns"),
        (
            "1\nLattice=\"5 0 0 0 6 0 0 0 5\"\nX 1 2 3\n".into(),
            "bad.dump:2: expected Lattice=\"L 0 0 0 L 0 0 0 L\"",
        ),
        ("1\nLattice=\"5 0 0\nX 1 2 3\n".into(), "bad.dump:2: expected a closing quote"),
        (
            "1\nLattice=\"5 0 0 0 5 0 0 0 5\" Properties=species:S:1:pos:Q:3\nX 1 2 3\n".into(),
            "bad.dump:2: expected Properties=name:type:count",
        ),
        (
            "2\nLattice=\"5 0 0 0 5 0 0 0 5\" Properties=species:S:1:pos:R:3:momenta:R:3\nH 1 2 3 1 1 1\nHe 1 2 3 1 1 1\n"
                .into(),
            "bad.dump:4: expected the mass 1.008 of species H on line 3",
        ),
        (
            "1\nLattice=\"5 0 0 0 5 0 0 0 5\" Properties=species:S:1:pos:R:3:radius:R:1\nX 1 2 3 0.7\n"
                .into(),
            "bad.dump:3: expected radius 0.5",
        ),
        (
            "ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n1\nITEM: BOX BOUNDS pp pp pp\n0 5\n0 5\n0 5\nITEM: ATOMS id x y z diameter\n1 0 0 0 2\n"
                .into(),
            "bad.dump:10: expected radius 0.5",
        ),
        (
            "ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n1\nITEM: BOX BOUNDS pp pp pp\n0 5\n0 5\n0 5\nITEM: ATOMS id x y z radius\n1 0 0 0 1\n"
                .into(),
            "bad.dump:10: expected radius 0.5",
        ),
        (
            "2\nLattice=\"5 0 0 0 5 0 0 0 5\" Properties=species:S:1:pos:R:3:masses:R:1\nX 1 2 3 1\nX 1 2 3 2\n"
                .into(),
            "bad.dump:4: expected the mass 1 of line 3",
        ),
        ("ITEM: TIMESTEP\n0\n".into(), "bad.dump:3: expected an 'ITEM: ATOMS"),
        (
            "ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n1\nITEM: ATOMS id x y z\n1 0 0 0\n".into(),
            "bad.dump:5: expected 'ITEM: BOX BOUNDS'",
        ),
        (
            "ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n1\nITEM: BOX BOUNDS pp pp pp\n0 5\n0 6\n0 5\nITEM: ATOMS id x y z\n1 0 0 0\n"
                .into(),
            "expected a cubic box",
        ),
        (
            "ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n2\nITEM: BOX BOUNDS pp pp pp\n0 5\n0 5\n0 5\nITEM: ATOMS id x y z\n1 0 0 0\n2 1 1\n"
                .into(),
            "bad.dump:11: expected 4 columns",
        ),
        (
            "ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n2\nITEM: BOX BOUNDS pp pp pp\n0 5\n0 5\n0 5\nITEM: ATOMS id x y z\n1 0 0 0\n1 1 1 1\n"
                .into(),
            "expected distinct atom ids",
        ),
        (
            "ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n1\nITEM: BOX BOUNDS pp pp pp\n0 5\n0 5\n0 5\nITEM: ATOMS id vx\n1 0\n"
                .into(),
            "bad.dump:9: expected position columns",
        ),
    ];
    for (text, want) in cases {
        let msg = error_of(&text);
        assert!(msg.contains(want), "{text:?}\n got: {msg}\nwant: {want}");
    }
}

#[test]
fn a_file_without_a_box_needs_one_from_the_caller() {
    let plain = "2\nplain xyz\nX 1 2 3\nX 4 5 6\n";
    let err = dump::read_dump_str(plain, "plain.xyz", None).unwrap_err();
    assert!(matches!(err, DumpError::NoBox { .. }));
    assert!(err.to_string().contains("--box"));
    let d = dump::read_dump_str(plain, "plain.xyz", Some(5.0)).unwrap();
    assert_eq!(d.state.n(), 2);
    assert!(!d.has_velocities);
    // Wrapped into the box: 6 → 1 in a box of 5.
    assert_eq!(d.state.positions[1], DVec3::new(4.0, 0.0, 1.0));
}

#[test]
fn no_prefix_of_a_valid_file_makes_a_reader_panic() {
    for name in ["ase_state.extxyz", "lammps_state.dump"] {
        let text = std::fs::read_to_string(data(name)).unwrap();
        for cut in (0..text.len()).filter(|&c| text.is_char_boundary(c)) {
            let _ = dump::read_dump_str(&text[..cut], name, None);
        }
    }
}

/// Run the binary; (exit code, stdout, stderr).
fn cli(args: &[&str]) -> (i32, String, String) {
    let out = std::process::Command::new(crate::common::bin_path())
        .args(args)
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn cli_json(file: &std::path::Path) -> serde_json::Value {
    let (code, out, err) = cli(&[
        "spectra",
        file.to_str().unwrap(),
        "--shells",
        "4",
        "--format",
        "json",
    ]);
    assert_eq!(code, 0, "{err}");
    serde_json::from_str(&out).unwrap()
}

fn spectra_of_json(v: &serde_json::Value) -> Spectra {
    let list = |key: &str| -> Vec<f64> {
        v[key]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect()
    };
    Spectra {
        modes_per_shell: v["modes_per_shell"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_u64().unwrap() as usize)
            .collect(),
        r: list("R"),
        p: list("P"),
        p_transverse: list("P_transverse"),
    }
}

#[test]
fn the_spectra_command_gives_the_same_numbers_for_ase_lammps_and_our_dump() {
    let dir = std::env::temp_dir().join(format!("granhcs-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let ours_path = dir.join("ours.extxyz");
    extxyz::write_file(&ours_path, &known_state(), None, None).unwrap();
    let ours = cli_json(&ours_path);
    let ase = cli_json(&data("ase_state.extxyz"));
    let lmp = cli_json(&data("lammps_state.dump"));
    // The docs/output-contract.md contract: these keys, first and in this order.
    let keys: Vec<&String> = ours.as_object().unwrap().keys().take(5).collect();
    assert_eq!(keys, ["n", "box", "R", "P", "modes_per_shell"]);
    assert_eq!(
        (ours["n"].as_u64(), ours["box"].as_f64()),
        (Some(64), Some(7.5))
    );
    assert_eq!(ours["modes_per_shell"], serde_json::json!([6, 26, 90, 134]));
    let o = spectra_of_json(&ours);
    // The CLI prints shortest round-trip numbers, but serde_json's default float parser (without
    // its float_roundtrip feature) may land one ulp off: compare to 4 ulps.
    let direct = spectra::spectra(&known_state(), 4, Method::Direct).unwrap();
    for (a, b) in o.r.iter().chain(&o.p).zip(direct.r.iter().chain(&direct.p)) {
        assert!((a - b).abs() <= 4.0 * f64::EPSILON * b.abs(), "{a} vs {b}");
    }
    assert_spectra_within(&spectra_of_json(&ase), &o, 5.1e-9, 5.1e-9, "ASE via CLI");
    assert_spectra_within(&spectra_of_json(&lmp), &o, 1e-13, 1e-14, "LAMMPS via CLI");
    // Mass 2: ρ̂ and p̂ carry m, so R and P are 4× those at m = 1 (velocities are the same).
    let heavy = spectra_of_json(&cli_json(&data("ase_state_mass2.extxyz")));
    let light = spectra_of_json(&ase);
    for s in 0..4 {
        assert!((heavy.r[s] / light.r[s] - 4.0).abs() < 1e-6);
        assert!((heavy.p[s] / light.p[s] - 4.0).abs() < 1e-6);
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_spectra_command_refuses_bad_input_with_one_line_naming_the_option() {
    let ase = data("ase_state.extxyz");
    let ase = ase.to_str().unwrap();
    let dir = std::env::temp_dir().join(format!("granhcs-cli-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let plain = dir.join("plain.xyz");
    std::fs::write(&plain, "1\nno box here\nX 1 2 3\n").unwrap();
    let broken = dir.join("broken.extxyz");
    std::fs::write(
        &broken,
        "2\nLattice=\"5 0 0 0 5 0 0 0 5\"\nX 1 2 3\nX 1 two 3\n",
    )
    .unwrap();
    let empty = dir.join("empty.extxyz");
    std::fs::write(&empty, "0\nLattice=\"5 0 0 0 5 0 0 0 5\"\n").unwrap();
    let wide = dir.join("wide.extxyz");
    std::fs::write(
        &wide,
        "1\nLattice=\"5 0 0 0 5 0 0 0 5\" Properties=species:S:1:pos:R:3:radius:R:1\nX 1 2 3 1\n",
    )
    .unwrap();
    let cases: Vec<(Vec<&str>, i32, &str)> = vec![
        (vec!["spectra", ase, "--box", "-1"], 2, "error: --box:"),
        (vec!["spectra", ase, "--box", "abc"], 2, "error: --box:"),
        (vec!["spectra", ase, "--shells", "0"], 2, "error: --shells:"),
        (
            vec!["spectra", ase, "--shells", "33"],
            2,
            "error: --shells:",
        ),
        (
            vec!["spectra", ase, "--plot", "/no/such/folder/x.svg"],
            2,
            "error: --plot:",
        ),
        (vec!["spectra", ase, "--plot", "x.txt"], 2, "error: --plot:"),
        (vec!["spectra", "/no/such/file"], 2, "error: FILE:"),
        (vec!["spectra", plain.to_str().unwrap()], 2, "error: --box:"),
        // A file the user must change is bad input: exit 2, like every other.
        (
            vec!["spectra", broken.to_str().unwrap()],
            2,
            "broken.extxyz:4: expected a position component",
        ),
        (
            vec!["spectra", empty.to_str().unwrap()],
            2,
            "holds no particles",
        ),
        (
            vec!["spectra", wide.to_str().unwrap()],
            2,
            "expected radius 0.5",
        ),
    ];
    for (args, code, want) in cases {
        let (got, out, err) = cli(&args);
        assert_eq!(got, code, "{args:?}: {err}");
        assert!(out.is_empty(), "{args:?}: nothing on stdout");
        assert_eq!(err.lines().count(), 1, "{args:?}: one line: {err}");
        assert!(err.contains(want), "{args:?}: {err}");
    }
    // With --box the plain file is fine; without velocities P is null.
    let (code, out, _) = cli(&[
        "spectra",
        plain.to_str().unwrap(),
        "--box",
        "5",
        "--format",
        "json",
    ]);
    assert_eq!(code, 0);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert!(v["P"].is_null() && v["R"].is_array());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_spectra_command_draws_the_pictures_and_the_plot() {
    let dir = std::env::temp_dir().join(format!("granhcs-cli-pics-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let pics = dir.join("pictures");
    let plot = dir.join("spectra.svg");
    let (code, _, err) = cli(&[
        "spectra",
        data("lammps_state.dump").to_str().unwrap(),
        "--pictures",
        pics.to_str().unwrap(),
        "--plot",
        plot.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    for name in ["velocity_field", "particles_slab", "spectra"] {
        let svg = std::fs::read_to_string(pics.join(format!("{name}.svg"))).unwrap();
        assert!(svg.starts_with("<svg"), "{name}.svg");
        let png = std::fs::read(pics.join(format!("{name}.png"))).unwrap();
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n", "{name}.png");
    }
    let svg = std::fs::read_to_string(&plot).unwrap();
    // Labelled axes with units (lengths in d).
    assert!(svg.contains("k · d") && svg.contains("4π/L"), "axis labels");
    let field = std::fs::read_to_string(pics.join("velocity_field.svg")).unwrap();
    assert!(field.contains("x / d") && field.contains("y / d"));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn our_writer_still_writes_the_golden_file_that_ase_was_checked_on() {
    // tests/data/ours_state.extxyz is our writer's output for the known state at Time = 12.5,
    // cpp = 40; `python3 tests/data/make_fixtures.py --check-ours` reads it with ASE and checks
    // the box, positions and velocities (done with ASE 3.30.0 when the file was made). Set
    // GRANHCS_BLESS=1 to rewrite it after an intended format change, and rerun the check.
    let mut text = Vec::new();
    extxyz::write(&mut text, &known_state(), Some(12.5), Some(40.0)).unwrap();
    let golden = data("ours_state.extxyz");
    if std::env::var_os("GRANHCS_BLESS").is_some() {
        std::fs::write(&golden, &text).unwrap();
    }
    let want =
        std::fs::read(&golden).expect("tests/data/ours_state.extxyz (GRANHCS_BLESS=1 makes it)");
    assert!(want == text, "the extended XYZ writer's output changed");
}
