//! Round trips through the real ASE (issue 19, item 8): ASE reads our extended XYZ with the
//! velocities (`get_velocities()`, through the momenta and masses columns), and we read the files
//! ASE writes, an ordinary `Atoms('Ar…')` with momenta and no masses column included.
//!
//! Needs a Python with the `ase` package (`pip install ase`, or Debian's `python3-ase`; see
//! [`python_with_ase`]). Without it the tests say "skipped"; with `GRANHCS_REQUIRE_ASE=1` (set by
//! CI) a missing ASE is a failure instead.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;

use glam::DVec3;
use granhcs_gpu::dump::{self, extxyz};
use granhcs_gpu::state::initial_state;
use serde_json::Value;

fn require_ase() -> bool {
    std::env::var("GRANHCS_REQUIRE_ASE").is_ok_and(|v| v == "1")
}

/// The first Python that imports ASE: `$GRANHCS_PYTHON` when set, else `python3` on the PATH,
/// else the system's `/usr/bin/python3` (where Debian's python3-ase installs).
fn python_with_ase() -> Option<String> {
    let candidates: Vec<String> = match std::env::var("GRANHCS_PYTHON") {
        Ok(p) => vec![p],
        Err(_) => vec!["python3".into(), "/usr/bin/python3".into()],
    };
    candidates.into_iter().find(|py| {
        Command::new(py)
            .args(["-c", "import ase"])
            .output()
            .is_ok_and(|o| o.status.success())
    })
}

/// Run `script` with a Python that has ASE; the JSON document it prints (every script here prints
/// one), or `None` (after saying "skipped") when there is none. With GRANHCS_REQUIRE_ASE=1 a
/// missing ASE panics instead.
fn python(test: &str, script: &str) -> Option<Value> {
    let Some(py) = python_with_ase() else {
        assert!(
            !require_ase(),
            "{test}: no python3 with ASE (pip install ase, or apt-get install python3-ase), and GRANHCS_REQUIRE_ASE=1 makes a skip a failure"
        );
        let _ = writeln!(std::io::stderr(), "{test}: skipped: no python3 with ASE");
        return None;
    };
    let o = Command::new(&py).args(["-c", script]).output().unwrap();
    crate::common::assert_ok(&o, &format!("{test}: {py}"));
    let out = String::from_utf8_lossy(&o.stdout);
    Some(serde_json::from_str(&out).unwrap_or_else(|e| panic!("{test}: {e}: {out}")))
}

/// A fresh, created scratch folder of this module ([`crate::common::scratch`]).
fn tmp(name: &str) -> PathBuf {
    let dir = crate::common::scratch(&format!("ase-{name}"));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Assert that every vector of `got` is within `tol` of `want`'s, component by component (the
/// largest component of the difference); `name` and the index in the failure message.
fn assert_each_within(name: &str, got: &[DVec3], want: &[DVec3], tol: f64) {
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        assert!(
            (*g - *w).abs().max_element() <= tol,
            "{name} #{i}: {g} vs {w}"
        );
    }
}

fn vectors(v: &Value) -> Vec<DVec3> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|r| {
            DVec3::new(
                r[0].as_f64().unwrap(),
                r[1].as_f64().unwrap(),
                r[2].as_f64().unwrap(),
            )
        })
        .collect()
}

fn py_path(p: &Path) -> String {
    format!("{:?}", p.to_str().unwrap())
}

#[test]
fn ase_reads_our_velocities_box_and_positions() {
    let dir = tmp("ours");
    let state = initial_state(50, 0.1, 1.0, 3).unwrap();
    let file = dir.join("ours.extxyz");
    extxyz::write_file(&file, &state, Some(2.5), Some(10.0)).unwrap();
    let script = format!(
        "import json, ase.io\n\
         a = ase.io.read({})\n\
         print(json.dumps({{'v': a.get_velocities().tolist(), 'x': a.get_positions().tolist(),\n\
           'cell': a.get_cell().tolist(), 'm': a.get_masses().tolist(), 'pbc': a.get_pbc().tolist()}}))",
        py_path(&file)
    );
    let Some(v) = python("ase_reads_our_velocities_box_and_positions", &script) else {
        return;
    };
    // Written in shortest round-trip form and read by numpy as doubles: exact; the velocities
    // are momenta / mass 1, also exact.
    assert_eq!(vectors(&v["x"]), state.positions);
    assert_eq!(
        vectors(&v["v"]),
        state.velocities,
        "get_velocities() of our file"
    );
    assert!(v["m"]
        .as_array()
        .unwrap()
        .iter()
        .all(|m| m.as_f64() == Some(1.0)));
    let l = state.box_length;
    assert_eq!(
        vectors(&v["cell"]),
        vec![
            DVec3::new(l, 0.0, 0.0),
            DVec3::new(0.0, l, 0.0),
            DVec3::new(0.0, 0.0, l)
        ]
    );
    assert_eq!(v["pbc"], serde_json::json!([true, true, true]));
    // And we read our own file back exactly (velo first; OVITO's column is kept).
    let d = dump::read_dump(&file, None).unwrap();
    assert_eq!(d.state, state);
    let text = std::fs::read_to_string(&file).unwrap();
    assert!(
        text.contains(":velo:R:3:") && text.contains(":radius:R:1"),
        "OVITO's columns"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn we_read_what_ase_writes_with_masses_from_the_species() {
    let dir = tmp("theirs");
    let ar = dir.join("argon.extxyz");
    let x = dir.join("dummy.extxyz");
    let heavy = dir.join("masses.extxyz");
    // An ordinary ASE file: Atoms('Ar500') with momenta, no masses column; a dummy-atom one; and
    // one with explicit masses (ASE writes the masses column when they are set).
    let script = format!(
        "import json, numpy as np, ase.io\n\
         from ase import Atoms\n\
         rng = np.random.default_rng(5)\n\
         out = {{}}\n\
         for name, sym, path, masses in [('ar', 'Ar500', {ar}, None), ('x', 'X500', {x}, None), ('m', 'X500', {heavy}, 2.5)]:\n\
         \x20   a = Atoms(sym, positions=rng.uniform(0, 12, (500, 3)), cell=[12, 12, 12], pbc=True)\n\
         \x20   if masses is not None: a.set_masses([masses] * 500)\n\
         \x20   a.set_momenta(rng.normal(size=(500, 3)))\n\
         \x20   ase.io.write(path, a, format='extxyz')\n\
         \x20   out[name] = {{'v': a.get_velocities().tolist(), 'x': a.get_positions().tolist(), 'm': float(a.get_masses()[0])}}\n\
         print(json.dumps(out))",
        ar = py_path(&ar),
        x = py_path(&x),
        heavy = py_path(&heavy),
    );
    let Some(want) = python(
        "we_read_what_ase_writes_with_masses_from_the_species",
        &script,
    ) else {
        return;
    };
    for (name, path, note) in [
        (
            "ar",
            &ar,
            Some("species Ar's standard atomic weight 39.948"),
        ),
        ("x", &x, Some("species 'X' is no element")),
        ("m", &heavy, None),
    ] {
        let d = dump::read_dump(path, None).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!(d.has_velocities, "{name}");
        assert_eq!(
            d.mass,
            want[name]["m"].as_f64(),
            "{name}: the mass ASE uses"
        );
        // ASE writes 8 decimals (%16.8f): positions within 5e-9 (wrapped into the box), the
        // velocities within 5e-9 / m of ASE's own get_velocities().
        let m = d.mass.unwrap();
        let v = vectors(&want[name]["v"]);
        assert_each_within(name, &d.state.velocities, &v, 5.1e-9 / m);
        assert_each_within(name, &d.state.positions, &vectors(&want[name]["x"]), 5.1e-9);
        match note {
            Some(n) => assert!(
                d.notes.len() == 1 && d.notes[0].contains(n),
                "{name}: {:?}",
                d.notes
            ),
            None => assert!(d.notes.is_empty(), "{name}: {:?}", d.notes),
        }
    }
    // The command says what it assumed.
    let o = Command::new(crate::common::bin_path())
        .arg("spectra")
        .arg(&ar)
        .output()
        .unwrap();
    assert!(o.status.success());
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("note: "),
        "the assumption is said"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn ase_keeps_the_run_keys_of_our_dump_in_info_and_writes_them_back() {
    // The keys `run --from` continues a run with (docs/output-contract.md "Dumps") are plain
    // comment-line pairs: ASE puts them into atoms.info (and still reads the particles), and a
    // file ASE writes from those atoms carries them back to us unchanged.
    let dir = tmp("run-keys");
    let state = initial_state(50, 0.1, 1.0, 3).unwrap();
    let keys = dump::RunKeys {
        e: Some(0.25),
        phi: Some(0.1),
        engine: Some("edmd".into()),
        seed: Some(7),
        velocity_scale: Some(1.2345678901234567e5),
        rescale_every: Some(1.0),
        melt_cpp: Some(10.0),
        tc: Some(None),
        queue: Some("calendar".into()),
        ..Default::default()
    };
    let file = dir.join("ours.extxyz");
    let again = dir.join("again.extxyz");
    extxyz::write_file_with_run(&file, &state, Some(2.5), Some(100.0), &keys).unwrap();
    let script = format!(
        "import json, ase.io\n\
         a = ase.io.read({})\n\
         ase.io.write({}, a, format='extxyz')\n\
         print(json.dumps({{k: (v.item() if hasattr(v, 'item') else v) for k, v in a.info.items()}}))",
        py_path(&file),
        py_path(&again)
    );
    let Some(info) = python(
        "ase_keeps_the_run_keys_of_our_dump_in_info_and_writes_them_back",
        &script,
    ) else {
        return;
    };
    assert_eq!(info["e"], 0.25, "{info}");
    assert_eq!(info["engine"], "edmd");
    assert_eq!(info["seed"], 7);
    assert_eq!(info["velocity_scale"], 1.2345678901234567e5);
    assert_eq!(info["tc"], "off", "not a boolean");
    assert_eq!(info["cpp"], 100.0);
    let back = dump::read_dump(&again, None).unwrap();
    assert_eq!(back.run, keys, "ASE's rewrite carries the same run");
    assert_eq!((back.time, back.cpp), (Some(2.5), Some(100.0)));
    let _ = std::fs::remove_dir_all(&dir);
}
