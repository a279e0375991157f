//! Two routes to a small controller, compared per bound set (docs/guide.md
//! "Reduce the controller's order"): the lowest Q order that meets the bounds
//! (a `minimize = "q_order"` frontier: controller order n + m*), that
//! design reduced (its frontier.csv `reduced_order`), and the smallest
//! `reduced_order` among the grid's feasible designs of the same bound set.
//!
//! `cargo run --release --example reduction_routes -- DESIGNS.csv
//! Q_FRONTIER.csv PLANT_ORDER`

use std::collections::HashMap;

fn table(path: &str) -> (Vec<String>, Vec<Vec<String>>) {
    let mut r = csv::Reader::from_path(path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let h = r.headers().unwrap().iter().map(String::from).collect();
    let rows = r
        .records()
        .map(|x| x.unwrap().iter().map(String::from).collect())
        .collect();
    (h, rows)
}

fn median(mut v: Vec<usize>) -> f64 {
    v.sort_unstable();
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2] as f64
    } else {
        (v[n / 2 - 1] + v[n / 2]) as f64 / 2.0
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let [_, designs, frontier, order] = &args[..] else {
        panic!("usage: reduction_routes DESIGNS.csv Q_FRONTIER.csv PLANT_ORDER");
    };
    let n: usize = order.parse().expect("plant order");
    let (dh, drows) = table(designs);
    let (fh, frows) = table(frontier);
    let col = |h: &[String], c: &str| h.iter().position(|x| x == c).expect(c);
    let status = col(&dh, "status");
    let others: Vec<String> = dh[1..status]
        .iter()
        .filter(|a| *a != "q_order")
        .cloned()
        .collect();
    let key = |h: &[String], r: &[String]| -> Vec<u64> {
        others
            .iter()
            .map(|a| r[col(h, a)].parse::<f64>().unwrap().to_bits())
            .collect()
    };
    let mut best: HashMap<Vec<u64>, usize> = HashMap::new();
    for r in &drows {
        if r[col(&dh, "feasible")] == "true" {
            let o: usize = r[col(&dh, "reduced_order")].parse().expect("reduce = true");
            let e = best.entry(key(&dh, r)).or_insert(usize::MAX);
            *e = (*e).min(o);
        }
    }
    let (mut lowest, mut reduced, mut grid) = (Vec::new(), Vec::new(), Vec::new());
    let mut gain = Vec::new();
    let (mut smaller, mut equal, mut larger) = (0, 0, 0);
    for r in &frows {
        let Ok(m) = r[col(&fh, "q_order")].parse::<usize>() else {
            continue;
        };
        let full = n + m;
        lowest.push(full);
        reduced.push(r[col(&fh, "reduced_order")].parse().expect("reduce = true"));
        if let Some(&g) = best.get(&key(&fh, r)) {
            grid.push(g);
            gain.push(full as i64 - g as i64);
            match g.cmp(&full) {
                std::cmp::Ordering::Less => smaller += 1,
                std::cmp::Ordering::Equal => equal += 1,
                std::cmp::Ordering::Greater => larger += 1,
            }
        }
    }
    let saved: Vec<usize> = lowest.iter().zip(&reduced).map(|(a, b)| a - b).collect();
    println!(
        "bound sets with a lowest feasible Q order: {}",
        lowest.len()
    );
    println!(
        "  lowest Q order, controller order n + m*: median {}, range {}..{}",
        median(lowest.clone()),
        lowest.iter().min().unwrap(),
        lowest.iter().max().unwrap()
    );
    println!(
        "  that design reduced: median {}, min {}; states saved median {}, max {}",
        median(reduced.clone()),
        reduced.iter().min().unwrap(),
        median(saved.clone()),
        saved.iter().max().unwrap()
    );
    println!(
        "  smallest reduced feasible design of the grid: median {}; below n + m* in {smaller}, equal in {equal}, above in {larger}",
        median(grid)
    );
    gain.sort_unstable();
    println!(
        "  n + m* minus that, per bound set: median {}, range {}..{}",
        gain[gain.len() / 2],
        gain[0],
        gain[gain.len() - 1]
    );
}
