//! The files of a design: controller.json, controller_reduced.json,
//! responses.csv, frequency.csv, the baselines' responses, responses.svg,
//! and the write of them all.

use super::*;
use crate::records::controller::{
    Channels, ControllerRecord, PlantRecord, ReducedFrom, Rows, StabilizerRecord, Taps, rows,
};
use crate::records::files::{create_dir_clean, remove_created};
use crate::records::format::json_bytes;
use crate::records::run_dir::design::*;

impl DesignOutcome {
    /// controller_reduced.json: the reduced controller in controller.json's
    /// format (no FIR taps: it is not of the form 2-14 any more).
    pub fn reduced_controller_record(&self) -> Option<ControllerRecord> {
        let d = self.reduction.as_ref()?.as_ref().ok()?;
        let full = self.controller_record()?;
        let sys = &d.reduction.controller;
        Some(ControllerRecord {
            order: sys.order(),
            a: rows(&sys.a),
            b: rows(&sys.b),
            c: rows(&sys.c),
            d: rows(&sys.d),
            q: None,
            stabilizer: None,
            reduced: Some(ReducedFrom {
                reduced_from: d.reduction.full_order,
                gamma_equivalent: d.reduction.reduced_gamma,
            }),
            ..full
        })
    }

    /// reduced/responses.csv: the reduced loop's simulated responses
    /// against the bounds, tightened with its gamma-equivalent.
    pub fn reduced_responses_csv(&self) -> Option<Vec<u8>> {
        let d = self.reduction.as_ref()?.as_ref().ok()?;
        self.responses_table(&d.simulated.responses, d.reduction.reduced_gamma)
    }

    /// controller.json, or None when the LP gave no Q.
    pub fn controller_record(&self) -> Option<ControllerRecord> {
        let v = self.verification.as_ref()?;
        let c = &v.controller;
        let plant = &self.spec.plant;
        let names = self.names();
        let (nu, ny) = (plant.actuators(), plant.measured.len());
        let (input, output, q) = if nu == 1 && ny == 1 {
            let meas = &plant.output_names[plant.measured[0]];
            (
                Channels::One(format!(
                    "{meas} + n (the measured output, including sensor noise)"
                )),
                Channels::One("u (the plant input is d - u: u is the compensating action)".into()),
                Taps::Scalar(c.q.clone()),
            )
        } else {
            // several channels: one entry per controller input and output,
            // and Q's taps as nu x ny matrices (docs/conventions.md §11)
            let inputs: Vec<String> = plant
                .measured
                .iter()
                .zip(&names.inputs[nu..])
                .map(|(&m, n)| format!("{} + {n}", plant.output_names[m]))
                .collect();
            let outputs: Vec<String> = names.outputs[..nu]
                .iter()
                .zip(&names.inputs[..nu])
                .map(|(u, d)| format!("{u} (actuator input {d} - {u})"))
                .collect();
            let taps: Vec<Rows> =
                c.q.chunks(nu * ny)
                    .map(|t| t.chunks(ny).map(|r| r.to_vec()).collect())
                    .collect();
            (
                Channels::Many(inputs),
                Channels::Many(outputs),
                Taps::Matrices(taps),
            )
        };
        Some(ControllerRecord {
            sample_time: c.sample_time,
            order: c.order(),
            input,
            output,
            a: rows(&c.sys.a),
            b: rows(&c.sys.b),
            c: rows(&c.sys.c),
            d: rows(&c.sys.d),
            q: Some(q),
            stabilizer: Some(StabilizerRecord {
                kind: self.spec.stabilizer.name().to_string(),
                l: rows(&self.prep.stabilizer.l),
                k: rows(&self.prep.stabilizer.k),
            }),
            reduced: None,
        })
    }

    /// plant.json: the discrete plant the design used (after ZOH), with
    /// its channel names.
    pub fn plant_record(&self) -> PlantRecord {
        let plant = &self.spec.plant;
        let names = self.names();
        let sys = &plant.sys;
        PlantRecord {
            sample_time: plant.sample_time,
            order: sys.order(),
            inputs: names.outputs[..plant.actuators()].to_vec(),
            outputs: plant.output_names.clone(),
            measured: plant
                .measured
                .iter()
                .map(|&m| plant.output_names[m].clone())
                .collect(),
            a: rows(&sys.a),
            b: rows(&sys.b),
            c: rows(&sys.c),
            d: rows(&sys.d),
        }
    }

    /// responses.csv: one row per simulated sample; per pair the simulated
    /// response, the constrained lower/upper bounds and desired value at
    /// that sample, and the tightened bounds d + gamma (b - d).
    pub fn responses_csv(&self) -> Option<Vec<u8>> {
        let v = self.verification.as_ref()?;
        self.responses_table(&v.responses, self.result.gamma)
    }

    /// A responses table for `responses` (`[pair][k]`), with the bounds
    /// tightened by `gamma` (empty tight columns without one).
    pub(super) fn responses_table(
        &self,
        responses: &[Vec<f64>],
        gamma: Option<f64>,
    ) -> Option<Vec<u8>> {
        let samples = responses.first()?.len();
        let cons = constrained_bounds(&self.result, &self.point, samples);
        let mut w = csv::Writer::from_writer(Vec::new());
        let mut header = vec!["sample".to_string(), "time".to_string()];
        for l in self.labels() {
            for suffix in [
                "",
                ".lower",
                ".upper",
                ".desired",
                ".lower_tight",
                ".upper_tight",
            ] {
                header.push(format!("{l}{suffix}"));
            }
        }
        w.write_record(&header).ok()?;
        let h = self.prep.plant.sample_time;
        let opt = |x: Option<f64>| x.map(fmt_num).unwrap_or_default();
        // k h to the sample time's decimals: 0.7, not 0.7000000000000001
        let digits = crate::spec::sweep::decimals(h);
        for k in 0..samples {
            let t = crate::spec::sweep::round_to(k as f64 * h, digits);
            let mut rec = vec![k.to_string(), fmt_num(t)];
            for (pi, resp) in responses.iter().enumerate() {
                let cb = cons[pi][k];
                let (lo, up, d) = (cb.lower, cb.upper, cb.desired);
                let tight = |b: Option<f64>| b.zip(d).zip(gamma).map(|((b, d), g)| d + g * (b - d));
                rec.push(fmt_num(resp[k]));
                rec.push(opt(lo));
                rec.push(opt(up));
                rec.push(opt(d));
                rec.push(opt(tight(lo)));
                rec.push(opt(tight(up)));
            }
            w.write_record(&rec).ok()?;
        }
        w.into_inner().ok()
    }

    /// frequency.csv: |S| and |T| = |1 - S| of the design's loop at 500
    /// log-spaced frequencies from 1e-3 pi/h to pi/h (rad/s), from the
    /// shared data, then per peak bound |H| of its pair (column `PAIR`)
    /// and its bound M within its band (column `peak:PAIR`, `nan`
    /// outside); None without a controller.
    pub fn frequency_csv(&self) -> Option<Vec<u8>> {
        self.verification.as_ref()?;
        let h = self.prep.plant.sample_time;
        let nyq = std::f64::consts::PI / h;
        let omega: Vec<f64> = (0..500)
            .map(|k| nyq * 10f64.powf(-3.0 + 3.0 * k as f64 / 499.0))
            .collect();
        let names = self.names();
        let mut header = vec!["omega".to_string(), "S".into(), "T".into()];
        let mut peaks = Vec::new();
        for (pair, bound) in &self.point.peaks {
            let label = pair.label(&names);
            header.push(label.clone());
            header.push(format!("peak:{label}"));
            let data = PairFrequency::new(&self.prep.qparam, *pair, omega.clone(), h);
            peaks.push((data, *bound));
        }
        // one loop: L = P C as (re, im), for the Nyquist panel
        if self.prep.plant.is_siso() {
            header.extend(["L.re".to_string(), "L.im".to_string()]);
        }
        let mut w = csv::Writer::from_writer(Vec::new());
        w.write_record(&header).ok()?;
        for (k, &om) in omega.iter().enumerate() {
            let (s, t) = self.prep.frequency.norms_at(&self.result.q, om);
            let mut rec = vec![fmt_num(om), fmt_num(s), fmt_num(t)];
            for (data, bound) in &peaks {
                rec.push(fmt_num(data.h_at(&self.result.q, k).norm()));
                let (lo, hi) = bound.band_or_default(h);
                let inside = om >= lo * (1.0 - 1e-12) && om <= hi * (1.0 + 1e-12);
                rec.push(if inside {
                    fmt_num(bound.peak)
                } else {
                    "nan".into()
                });
            }
            if let Some(l) = self.prep.frequency.loop_gain_at(&self.result.q, om) {
                rec.extend([fmt_num(l.re), fmt_num(l.im)]);
            }
            w.write_record(&rec).ok()?;
        }
        w.into_inner().ok()
    }

    /// The baselines' directory names under `baselines/`: their names as
    /// slugs, made unique by their position.
    pub fn baseline_dirs(&self) -> Vec<String> {
        let mut dirs: Vec<String> = Vec::new();
        for (i, (name, _)) in self.baselines.iter().enumerate() {
            let mut d = slug(name);
            if dirs.contains(&d) {
                d = format!("{d}-{}", i + 1);
            }
            dirs.push(d);
        }
        dirs
    }

    /// Per baseline: its directory name under `baselines/`, responses.csv
    /// (tightened with its gamma-equivalent) and responses.svg.
    pub fn baseline_files(&self) -> Vec<(String, Vec<u8>, String)> {
        let mut out = Vec::new();
        let dirs = self.baseline_dirs();
        for (i, (name, b)) in self.baselines.iter().enumerate() {
            let Some(csv) = self.responses_table(&b.responses, b.gamma_equivalent) else {
                continue;
            };
            let verdict = match (b.stable, b.gamma_equivalent) {
                (false, _) => format!("UNSTABLE closed loop, |z|max = {:.4}", b.pole_max),
                (true, Some(g)) => format!("gamma-equivalent = {g:.6}"),
                (true, None) => "violates a hard bound".into(),
            };
            let title = format!(
                "{}: baseline {name}: {verdict} (optimized gamma {})",
                self.spec.name,
                self.result
                    .gamma
                    .map(|g| format!("{g:.6}"))
                    .unwrap_or("-".into())
            );
            let svg = ResponsesFigure::from_csv(
                &csv,
                RESPONSES_CSV,
                title,
                self.point.horizon,
                &[],
                "gamma-equivalent",
            )
            .map(|f| f.render())
            .unwrap_or_default();
            out.push((dirs[i].clone(), csv, svg));
        }
        out
    }

    /// responses.svg, drawn from the responses.csv just written (the same
    /// path as `qsweep plot`).
    pub fn responses_svg(
        &self,
        csv: &[u8],
        reduced: Option<&[u8]>,
        frequency: Option<&[u8]>,
    ) -> Option<String> {
        let names = self.names();
        let binding: Vec<String> = self
            .result
            .binding()
            .iter()
            .map(|p| p.label(&names))
            .collect();
        let title = format!(
            "{}: gamma = {} ({}, m = {}, N = {}, {})",
            self.spec.name,
            self.result
                .gamma
                .map(|g| format!("{g:.6}"))
                .unwrap_or_default(),
            if self.result.feasible {
                "bounds met"
            } else {
                "bounds NOT met"
            },
            self.point.q_order,
            self.point.horizon,
            self.point.steady_state.name()
        );
        let fig = ResponsesFigure::from_csv(
            csv,
            RESPONSES_CSV,
            title,
            self.point.horizon,
            &binding,
            "gamma",
        )
        .ok()?;
        let fig = match (reduced, self.reduced_label()) {
            (Some(r), Some(label)) => fig
                .clone()
                .with_overlay(r, REDUCED_RESPONSES_CSV, &label)
                .unwrap_or(fig),
            _ => fig,
        };
        let fig = match frequency {
            Some(f) => {
                let several = !self.prep.plant.is_siso();
                fig.clone()
                    .with_magnitudes(f, FREQUENCY_CSV, several)
                    .unwrap_or(fig)
            }
            None => fig,
        };
        Some(fig.render())
    }

    /// The legend entry of the reduced controller's responses.
    pub(super) fn reduced_label(&self) -> Option<String> {
        let d = self.reduction.as_ref()?.as_ref().ok()?;
        Some(format!(
            "reduced controller, order {}",
            d.reduction.reduced_order
        ))
    }

    /// Writes the files into `dir` (created if needed): each to a
    /// temporary name first, then all renamed, so a failure leaves no
    /// partial file under the final names.
    pub fn write(&self, dir: &Path) -> Result<Vec<PathBuf>, DesignError> {
        let mut written = Written::default();
        let result = self.write_files(dir, &mut written);
        if result.is_err() {
            written.undo();
        }
        result
    }

    /// [`DesignOutcome::write`]'s work: every file to its temporary name
    /// first (what was made is kept in `written`, to be undone on
    /// failure), then the stale outputs removed and the files renamed.
    fn write_files(&self, dir: &Path, written: &mut Written) -> Result<Vec<PathBuf>, DesignError> {
        let io = |p: &Path| {
            let path = p.display().to_string();
            move |source| DesignError::Io { path, source }
        };
        written.folders(dir)?;
        let mut files: Vec<(&str, Vec<u8>)> = Vec::new();
        files.push((SUMMARY_JSON, json_bytes(&self.summary())));
        if let Some(c) = self.controller_record() {
            files.push((CONTROLLER_JSON, json_bytes(&c)));
            files.push((PLANT_JSON, json_bytes(&self.plant_record())));
        }
        if let Some(c) = self.reduced_controller_record() {
            files.push((CONTROLLER_REDUCED_JSON, json_bytes(&c)));
        }
        let reduced = self.reduced_responses_csv();
        let frequency = self.frequency_csv();
        if let Some(csv) = self.responses_csv() {
            let svg = self.responses_svg(&csv, reduced.as_deref(), frequency.as_deref());
            files.push((RESPONSES_CSV, csv));
            files.extend(svg.map(|s| (RESPONSES_SVG, s.into_bytes())));
        }
        if let Some(f) = frequency {
            files.push((FREQUENCY_CSV, f));
        }
        if let Some(csv) = reduced {
            written.folders(dir.join(REDUCED_RESPONSES_CSV).parent().unwrap_or(dir))?;
            files.push((REDUCED_RESPONSES_CSV, csv));
        }
        for (name, bytes) in &files {
            written.temp(&dir.join(name), bytes)?;
        }
        // baselines/<name>/: built beside as .baselines.tmp, then swapped in
        let bdir = dir.join(BASELINES);
        let btmp = dir.join(".baselines.tmp");
        let baselines = self.baseline_files();
        let slugs: Vec<String> = baselines.iter().map(|b| b.0.clone()).collect();
        if !baselines.is_empty() {
            // what a write killed midway left
            let _ = std::fs::remove_dir_all(&btmp);
            written.staging = Some(btmp.clone());
            for (slug, csv, svg) in baselines {
                let d = btmp.join(slug);
                std::fs::create_dir_all(&d).map_err(io(&d))?;
                for (name, bytes) in [(RESPONSES_CSV, csv), (RESPONSES_SVG, svg.into_bytes())] {
                    let dest = d.join(name);
                    std::fs::write(&dest, &bytes).map_err(io(&dest))?;
                }
            }
        }
        // stale outputs of an earlier design with a Q must not survive
        for stale in CONTROLLER_OUTPUTS {
            if !files.iter().any(|(n, _)| *n == stale) {
                let p = dir.join(stale);
                if p.exists() {
                    std::fs::remove_file(&p).map_err(io(&p))?;
                }
            }
        }
        if bdir.exists() {
            std::fs::remove_dir_all(&bdir).map_err(io(&bdir))?;
        }
        let mut out = Vec::new();
        for (tmp, dest) in std::mem::take(&mut written.temps) {
            if let Err(e) = std::fs::rename(&tmp, &dest) {
                let _ = std::fs::remove_file(&tmp);
                return Err(io(&dest)(e));
            }
            out.push(dest);
        }
        if written.staging.is_some() {
            std::fs::rename(&btmp, &bdir).map_err(io(&bdir))?;
            written.staging = None;
            for slug in &slugs {
                out.extend([RESPONSES_CSV, RESPONSES_SVG].map(|n| bdir.join(slug).join(n)));
            }
        }
        written.created.clear(); // kept: they now hold the design
        Ok(out)
    }
}

/// What a design's write has made so far, to undo on failure: the folders
/// it created, its temporary files, the baselines' staging folder.
#[derive(Default)]
struct Written {
    created: Vec<Vec<PathBuf>>,
    temps: Vec<(PathBuf, PathBuf)>,
    staging: Option<PathBuf>,
}

impl Written {
    /// Creates `dir` and its missing parents, remembering them.
    fn folders(&mut self, dir: &Path) -> Result<(), DesignError> {
        let made = create_dir_clean(dir)?;
        self.created.push(made);
        Ok(())
    }

    /// `bytes` to `dest`'s temporary file, remembered for the rename.
    fn temp(&mut self, dest: &Path, bytes: &[u8]) -> Result<(), DesignError> {
        let tmp = write_temp(dest, bytes).map_err(|(p, source)| DesignError::Io {
            path: p.display().to_string(),
            source,
        })?;
        self.temps.push((tmp, dest.to_path_buf()));
        Ok(())
    }

    /// Removes every temporary file, the staging folder and the (empty)
    /// folders created, innermost first.
    fn undo(&mut self) {
        for (tmp, _) in self.temps.drain(..) {
            let _ = std::fs::remove_file(tmp);
        }
        if let Some(s) = self.staging.take() {
            let _ = std::fs::remove_dir_all(s);
        }
        for made in self.created.drain(..).rev() {
            remove_created(&made);
        }
    }
}
