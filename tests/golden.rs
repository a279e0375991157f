//! The committed base designs under results/ are golden baselines: a fresh
//! `qsweep design` must reproduce their status, feasibility, binding pairs,
//! controller order and LP size exactly, and gamma to 1e-7 relative.
//! A change here is a change of the numbers the tool reports:
//! regenerate with `qsweep design sweeps/NAME.toml` and say why.

mod common;

use common::{qsweep, read_json, root};

#[test]
fn base_designs_match_their_goldens() {
    let root = root();
    let dir = tempfile::tempdir().unwrap();
    for name in ["mass_spring", "double_tank", "mass_spring_robust"] {
        let out = dir.path().join(name);
        let o = qsweep()
            .arg("design")
            .arg(root.join("sweeps").join(format!("{name}.toml")))
            .arg("--out")
            .arg(&out)
            .arg("--quiet")
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let new = read_json(&out.join("summary.json"));
        let old = read_json(
            &root
                .join("results")
                .join(name)
                .join("design")
                .join("summary.json"),
        );
        for key in [
            "status",
            "feasible",
            "binding",
            "controller_order",
            "steady_state",
            "q_order",
            "horizon",
        ] {
            assert_eq!(new[key], old[key], "{name}: {key}");
        }
        assert_eq!(new["lp"]["rows"], old["lp"]["rows"], "{name}: LP rows");
        assert_eq!(
            new["verification"]["tail_ok"], old["verification"]["tail_ok"],
            "{name}: tail_ok"
        );
        let (g1, g0) = (
            new["gamma"].as_f64().unwrap(),
            old["gamma"].as_f64().unwrap(),
        );
        assert!(
            (g1 - g0).abs() <= 1e-7 * g0.abs(),
            "{name}: gamma {g1} vs golden {g0}"
        );
        // gamma_limit (the m* LP's dual bound) like gamma, and what it is
        let (l1, l0) = (
            new["gamma_limit"].as_f64().unwrap(),
            old["gamma_limit"].as_f64().unwrap(),
        );
        assert!(
            (l1 - l0).abs() <= 1e-7 * l0.abs(),
            "{name}: gamma_limit {l1} vs golden {l0}"
        );
        assert!(l1 <= g1, "{name}: gamma_limit {l1} above gamma {g1}");
        assert_eq!(new["gamma_limit_is"], old["gamma_limit_is"], "{name}");
        let upper = new["gamma_limit_is"]
            .as_str()
            .unwrap()
            .starts_with("upper bound");
        assert_eq!(upper, name == "mass_spring_robust", "{name}");
        // final values and responses are not compared: on a degenerate
        // optimum (the tank's gamma is the same for m = 15..49) q, and with
        // it the response, is not unique; gamma is.
    }
}
