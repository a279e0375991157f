//! plant.json and controller.json close the loop on their own: a
//! simulation that reads nothing but the two files (the arithmetic of the
//! guide's python-control snippet, docs/guide.md "Use the controller")
//! reproduces every column of responses.csv, for one actuator and for
//! several.

mod common;

use common::*;
use std::path::Path;

/// Steps the loop of docs/conventions.md §1/§11 from the two files: the
/// plant's input is d - u, the controller reads the measured outputs plus
/// their noises, a pair's output is u_i or y_j (plus n_k where y_j is the
/// k-th measured output). Returns, per pair name `IN->OUT`, its response
/// over `samples` samples to a unit step in IN.
fn closed_loop(
    plant: &serde_json::Value,
    ctrl: &serde_json::Value,
    samples: usize,
) -> Vec<(String, Vec<f64>)> {
    let (a, b, c, d) = (
        matrix(&plant["a"]),
        matrix(&plant["b"]),
        matrix(&plant["c"]),
        matrix(&plant["d"]),
    );
    let (ak, bk, ck, dk) = (
        matrix(&ctrl["a"]),
        matrix(&ctrl["b"]),
        matrix(&ctrl["c"]),
        matrix(&ctrl["d"]),
    );
    let names = |k: &str| -> Vec<String> {
        plant[k]
            .as_array()
            .unwrap()
            .iter()
            .map(|s| s.as_str().unwrap().to_string())
            .collect()
    };
    let (inputs, outputs, measured) = (names("inputs"), names("outputs"), names("measured"));
    let (nu, ny, n, nk) = (inputs.len(), measured.len(), a.len(), ak.len());
    let numbered = |base: &str, count: usize| -> Vec<String> {
        if count == 1 {
            vec![base.to_string()]
        } else {
            (1..=count).map(|i| format!("{base}{i}")).collect()
        }
    };
    let mut w_names = numbered("d", nu);
    w_names.extend(numbered("n", ny));
    let mut out = Vec::new();
    for (wi, w_name) in w_names.iter().enumerate() {
        let mut x = vec![0.0; n];
        let mut xk = vec![0.0; nk];
        let mut z: Vec<Vec<f64>> = vec![Vec::new(); nu + outputs.len()];
        for _ in 0..samples {
            let dist: Vec<f64> = (0..nu).map(|i| f64::from(u8::from(wi == i))).collect();
            let noise: Vec<f64> = (0..ny).map(|k| f64::from(u8::from(wi == nu + k))).collect();
            // the measured outputs have no feedthrough: y_meas = C x + n
            let cx = mat_vec(&c, &x);
            let meas: Vec<f64> = measured
                .iter()
                .zip(&noise)
                .map(|(m, nz)| cx[outputs.iter().position(|o| o == m).unwrap()] + nz)
                .collect();
            let u: Vec<f64> = mat_vec(&ck, &xk)
                .iter()
                .zip(mat_vec(&dk, &meas))
                .map(|(p, q)| p + q)
                .collect();
            let v: Vec<f64> = dist.iter().zip(&u).map(|(d, u)| d - u).collect();
            let y: Vec<f64> = cx.iter().zip(mat_vec(&d, &v)).map(|(p, q)| p + q).collect();
            for i in 0..nu {
                z[i].push(u[i]);
            }
            for (j, o) in outputs.iter().enumerate() {
                let nz = measured
                    .iter()
                    .position(|m| m == o)
                    .map_or(0.0, |k| noise[k]);
                z[nu + j].push(y[j] + nz);
            }
            let (ax, bv) = (mat_vec(&a, &x), mat_vec(&b, &v));
            x = ax.iter().zip(bv).map(|(p, q)| p + q).collect();
            let (akx, bkm) = (mat_vec(&ak, &xk), mat_vec(&bk, &meas));
            xk = akx.iter().zip(bkm).map(|(p, q)| p + q).collect();
        }
        let mut z_names = numbered("u", nu);
        z_names.extend(outputs.iter().cloned());
        for (zn, resp) in z_names.iter().zip(z) {
            out.push((format!("{w_name}->{zn}"), resp));
        }
    }
    out
}

/// Designs `sweep`'s base design into `dir` and checks that the loop of
/// its plant.json and controller.json reproduces responses.csv (1e-8
/// relative); returns the pairs checked.
fn check(sweep_name: &str, dir: &Path) -> usize {
    design(&sweep(sweep_name), dir);
    let plant = read_json(&dir.join("plant.json"));
    let ctrl = read_json(&dir.join("controller.json"));
    let mut rdr = csv::Reader::from_path(dir.join("responses.csv")).unwrap();
    let header: Vec<String> = rdr.headers().unwrap().iter().map(String::from).collect();
    let rows: Vec<Vec<f64>> = rdr
        .records()
        .map(|r| {
            r.unwrap()
                .iter()
                .map(|s| s.parse().unwrap_or(f64::NAN))
                .collect()
        })
        .collect();
    let sim = closed_loop(&plant, &ctrl, rows.len());
    let mut checked = 0;
    for (pair, resp) in sim {
        let Some(col) = header.iter().position(|h| *h == pair) else {
            continue; // an unbounded pair has no column
        };
        for (k, (row, x)) in rows.iter().zip(&resp).enumerate() {
            assert!(
                (row[col] - x).abs() <= 1e-8 * x.abs().max(1.0),
                "{sweep_name} {pair} at sample {k}: responses.csv {}, the files' loop {x}",
                row[col]
            );
        }
        checked += 1;
    }
    checked
}

#[test]
fn plant_and_controller_files_reproduce_the_responses_with_one_actuator() {
    let tmp = tempfile::tempdir().unwrap();
    assert_eq!(check("double_tank", &tmp.path().join("tank")), 4);
    assert_eq!(check("mass_spring", &tmp.path().join("ms")), 6);
}

#[test]
fn plant_and_controller_files_reproduce_the_responses_with_several() {
    let tmp = tempfile::tempdir().unwrap();
    // 2 pumps, 2 measured levels: the 12 bounded pairs of 4 inputs and 4
    // outputs (the n->u pairs are unbounded, so responses.csv has no column)
    assert_eq!(check("quadruple_tank", &tmp.path().join("qt")), 12);
    assert_eq!(check("quadruple_tank_nmp", &tmp.path().join("nmp")), 12);
}

#[test]
fn plant_json_names_its_channels_and_is_the_discretized_model() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("ms");
    design(&sweep("mass_spring"), &dir);
    let p = read_json(&dir.join("plant.json"));
    assert_eq!(p["inputs"], serde_json::json!(["u"]));
    assert_eq!(p["outputs"], serde_json::json!(["y2", "y1"]));
    assert_eq!(p["measured"], serde_json::json!(["y1"]));
    assert_eq!(p["sample_time"], 0.05);
    assert_eq!(p["order"], 4);
    // the zero-order hold of the thesis's model (3-5, 3-6), x = [p1, p1',
    // p2, p2'], computed here on its own: exp([[A, B], [0, 0]] h) by a
    // Taylor series after scaling by 2^-8, then squared 8 times
    let (m1, m2, d1, d2, k, km, ky1, ky2) = (2.29, 2.044, 3.12, 3.73, 400.0, 2.96, 280.0, 280.0);
    let ac = [
        [0.0, 1.0, 0.0, 0.0],
        [-k / m1, -d1 / m1, k / m1, 0.0],
        [0.0, 0.0, 0.0, 1.0],
        [k / m2, 0.0, -k / m2, -d2 / m2],
    ];
    let bc = [0.0, km / m1, 0.0, 0.0];
    let mut e = vec![vec![0.0; 5]; 5];
    for i in 0..4 {
        e[i][..4].copy_from_slice(&ac[i]);
        e[i][4] = bc[i];
    }
    let scale = 0.05 / 256.0;
    let m: Vec<Vec<f64>> = e
        .iter()
        .map(|r| r.iter().map(|x| x * scale).collect())
        .collect();
    let mul = |x: &[Vec<f64>], y: &[Vec<f64>]| -> Vec<Vec<f64>> {
        (0..5)
            .map(|i| {
                (0..5)
                    .map(|j| (0..5).map(|l| x[i][l] * y[l][j]).sum())
                    .collect()
            })
            .collect()
    };
    let mut exp: Vec<Vec<f64>> = (0..5)
        .map(|i| (0..5).map(|j| f64::from(u8::from(i == j))).collect())
        .collect();
    let mut term = exp.clone();
    for n in 1..20 {
        term = mul(&term, &m)
            .into_iter()
            .map(|r| r.into_iter().map(|x| x / n as f64).collect())
            .collect();
        for i in 0..5 {
            for j in 0..5 {
                exp[i][j] += term[i][j];
            }
        }
    }
    for _ in 0..8 {
        exp = mul(&exp, &exp);
    }
    let (a, b, c) = (matrix(&p["a"]), matrix(&p["b"]), matrix(&p["c"]));
    for i in 0..4 {
        for j in 0..4 {
            assert!(
                (a[i][j] - exp[i][j]).abs() < 1e-10,
                "a[{i}][{j}]: {} vs {}",
                a[i][j],
                exp[i][j]
            );
        }
        assert!(
            (b[i][0] - exp[i][4]).abs() < 1e-10,
            "b[{i}]: {} vs {}",
            b[i][0],
            exp[i][4]
        );
    }
    assert_eq!(c, vec![vec![0.0, 0.0, ky2, 0.0], vec![ky1, 0.0, 0.0, 0.0]]);
    assert_eq!(matrix(&p["d"]), vec![vec![0.0], vec![0.0]]);
}
