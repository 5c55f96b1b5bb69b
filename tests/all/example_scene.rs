//! examples/scene.toml, the scene file the README's `run examples/scene.toml` line runs: it parses,
//! and a short run of it (the README's flags, fewer cpp) writes a result whose scene is the
//! file's.

use serde_json::Value;

#[test]
fn the_example_scene_runs_as_the_readme_says() {
    let scene = crate::common::source_dir().join("examples/scene.toml");
    let text = std::fs::read_to_string(&scene).expect("examples/scene.toml exists");
    let parsed = granhcs_gpu::protocol::Scene::from_toml(&text, "examples/scene.toml")
        .expect("the example is a valid scene")
        .resolve()
        .expect("and a consistent one");
    let out = std::env::temp_dir().join(format!("granhcs-example-scene-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    // The README's line with --cpp 20 (and the dumps every 10 cpp that such a run reaches).
    let status = std::process::Command::new(crate::common::bin_path())
        .arg("run")
        .arg(&scene)
        .args(["--seed", "7", "--dump-every", "10", "--cpp", "20", "--out"])
        .arg(&out)
        .output()
        .expect("the program starts");
    crate::common::assert_ok(&status, "run examples/scene.toml");
    let result: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("result.json")).unwrap()).unwrap();
    let s = &result["scene"];
    // The file's values reach the run; the flags override only what they name.
    assert_eq!(s["e"].as_f64(), Some(parsed.e));
    assert_eq!(s["phi"].as_f64(), Some(parsed.phi));
    assert_eq!(s["n"].as_u64(), parsed.n.map(|n| n as u64));
    assert_eq!(s["seed"].as_u64(), Some(7));
    assert_eq!(s["cpp"].as_f64(), Some(20.0));
    assert!(result["cpp_reached"].as_f64().unwrap() >= 20.0);
    let dumps = std::fs::read_dir(&out)
        .unwrap()
        .filter(|f| {
            f.as_ref()
                .unwrap()
                .file_name()
                .to_string_lossy()
                .starts_with("dump-")
        })
        .count();
    assert!(dumps >= 2, "{dumps} dumps for 20 cpp at one per 10");
    let _ = std::fs::remove_dir_all(&out);
}
