//! The run directory's integrity and the input limits: each test here
//! covers one item of the "nothing can corrupt a results directory" list
//! (docs/guide.md "Stops, resumes and failures").

mod common;

use std::path::Path;
use std::process::{Child, Stdio};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use common::*;
use qsweep::app::run::{RunOptions, RunRequest, run_pipeline};
use qsweep::batch::progress::{NoProgress, Phase, Progress};
use qsweep::records::manifest::RunManifest;

fn manifest(dir: &Path) -> RunManifest {
    RunManifest::read(&dir.join("run.json")).expect("run.json")
}

/// Waits (at most 60 s) until `cond` holds.
fn wait_for(what: &str, cond: impl Fn() -> bool) {
    let t = Instant::now();
    while !cond() {
        assert!(t.elapsed() < Duration::from_secs(60), "timed out: {what}");
        std::thread::sleep(Duration::from_millis(2));
    }
}

fn spawn_run(sweep: &Path, out: &Path, args: &[&str]) -> Child {
    run_command(args, sweep, out)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

fn signal(child: &Child, sig: &str) {
    let s = std::process::Command::new("kill")
        .arg(format!("-{sig}"))
        .arg(child.id().to_string())
        .status()
        .unwrap();
    assert!(s.success());
}

/// The mass-spring grid with two Q orders: a few seconds on one thread.
fn long_sweep(dir: &Path) -> std::path::PathBuf {
    derived_sweep(
        dir,
        "long",
        "mass_spring",
        &[(
            "q_order        = [4, 6, 8, 10, 12, 15, 19]",
            "q_order = [8, 19]",
        )],
    )
}

// 1. one process per run directory
#[test]
fn a_second_run_on_a_directory_in_use_is_refused_naming_the_holder() {
    let tmp = tempfile::tempdir().unwrap();
    let s = long_sweep(tmp.path());
    let out = tmp.path().join("out");
    let mut first = spawn_run(&s, &out, &["--threads", "1", "--quiet"]);
    // the lock file holds the holder's pid once it is taken
    wait_for("the first run's lock", || {
        std::fs::read_to_string(out.join(".qsweep.lock")).is_ok_and(|t| t.ends_with('\n'))
    });
    for args in [&["--resume"][..], &["--force"], &[]] {
        let mut a = vec!["--quiet"];
        a.extend_from_slice(args);
        let o = run(&a, &s, &out);
        let err = input_error(&o);
        assert!(err.contains("in use"), "{args:?}: {err}");
        assert!(err.contains(&first.id().to_string()), "{args:?}: {err}");
        assert!(err.contains(&out.display().to_string()), "{args:?}: {err}");
    }
    // kill -9 releases the lock: the directory can be resumed
    signal(&first, "KILL");
    first.wait().unwrap();
    let o = run(&["--resume", "--quiet", "--threads", "2"], &s, &out);
    ok(&o);
    let m = manifest(&out);
    assert!(m.complete);
    let csv = String::from_utf8(read(&out.join("designs.csv"))).unwrap();
    let ids: Vec<&str> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap())
        .collect();
    let unique: std::collections::HashSet<&&str> = ids.iter().collect();
    assert_eq!(ids.len(), unique.len(), "duplicated design ids");
    assert_eq!(ids.len() as u64, m.grid.unwrap().grid_designs);
    assert!(
        !out.join(".qsweep.lock").exists(),
        "the lock file is removed"
    );
}

// 2. the solver and version of a run; merge checks solvers and content
#[test]
fn resume_refuses_another_solver_or_tool_version() {
    let tmp = tempfile::tempdir().unwrap();
    let s = small_frontier_sweep(tmp.path());
    let out = tmp.path().join("out");
    ok(&run(&["--quiet"], &s, &out));
    let m = manifest(&out);
    assert_eq!(m.solver.as_deref(), Some("fast"));
    assert_eq!(m.tool, format!("qsweep {}", env!("CARGO_PKG_VERSION")));
    let before = read(&out.join("designs.csv"));
    let err = input_error(&run(&["--resume", "--solver", "clarabel"], &s, &out));
    assert!(err.contains("resume with --solver fast,"), "{err}");
    assert_eq!(read(&out.join("designs.csv")), before, "nothing touched");
    // another version of qsweep
    let text = String::from_utf8(read(&out.join("run.json"))).unwrap();
    std::fs::write(out.join("run.json"), text.replace(&m.tool, "qsweep 0.0.1")).unwrap();
    let err = input_error(&run(&["--resume"], &s, &out));
    assert!(err.contains("qsweep 0.0.1"), "{err}");
    // --force starts over
    ok(&run(
        &["--force", "--quiet", "--solver", "clarabel"],
        &s,
        &out,
    ));
    assert_eq!(manifest(&out).solver.as_deref(), Some("clarabel"));
}

#[test]
fn merge_refuses_parts_of_other_solvers_and_part_files_its_manifest_does_not_describe() {
    let tmp = tempfile::tempdir().unwrap();
    let s = small_frontier_sweep(tmp.path());
    let parts = tmp.path().join("parts");
    ok(&run(&["--quiet", "--shard", "1/2"], &s, &parts));
    ok(&run(
        &["--quiet", "--shard", "2/2", "--solver", "clarabel"],
        &s,
        &parts,
    ));
    let merged = tmp.path().join("merged");
    let o = merge(&parts, &merged);
    let err = input_error(&o);
    assert!(err.contains("solver"), "{err}");
    assert!(!merged.exists(), "a refused merge leaves no --out folder");
    // same solver, but the part file of shard 2 replaced by another sweep's
    ok(&run(&["--quiet", "--shard", "2/2", "--force"], &s, &parts));
    let other = tmp.path().join("other.toml");
    let other_parts = tmp.path().join("other_parts");
    let small_other = std::fs::read_to_string(&s)
        .unwrap()
        .replace("steady_error = [0.01, 0.02]", "steady_error = [0.01, 0.03]");
    std::fs::write(&other, small_other).unwrap();
    ok(&run(&["--quiet", "--shard", "2/2"], &other, &other_parts));
    std::fs::copy(
        other_parts.join("designs.part-2-of-2.csv"),
        parts.join("designs.part-2-of-2.csv"),
    )
    .unwrap();
    let o = merge(&parts, &merged);
    let err = input_error(&o);
    assert!(err.contains("content hash"), "{err}");
    assert!(!merged.exists());
}

// 3. --force removes qsweep's stale outputs, and nothing else
#[test]
fn force_removes_the_outputs_the_new_run_does_not_rewrite_and_only_those() {
    let tmp = tempfile::tempdir().unwrap();
    let s = small_frontier_sweep(tmp.path());
    let out = tmp.path().join("out");
    ok(&run(&["--quiet"], &s, &out));
    for f in [
        "designs.csv",
        "frontier.csv",
        "frontier.svg",
        "gamma.svg",
        "run.json",
    ] {
        assert!(out.join(f).exists(), "{f}");
    }
    std::fs::write(out.join("notes.txt"), "mine").unwrap();
    // the same sweep without its [frontier]
    let text = std::fs::read_to_string(&s).unwrap();
    let no_frontier = tmp.path().join("no_frontier.toml");
    std::fs::write(
        &no_frontier,
        text.replace("[frontier]\nminimize = \"settle_time\"\n", ""),
    )
    .unwrap();
    ok(&run(&["--quiet", "--force"], &no_frontier, &out));
    assert!(!out.join("frontier.csv").exists());
    assert!(!out.join("frontier.svg").exists());
    assert!(out.join("designs.csv").exists() && out.join("gamma.svg").exists());
    assert_eq!(
        std::fs::read_to_string(out.join("notes.txt")).unwrap(),
        "mine"
    );
    assert!(manifest(&out).frontier.is_none());
    // --frontier-only with an edited sweep: the old grid goes
    let edited = tmp.path().join("edited.toml");
    std::fs::write(
        &edited,
        text.replace("q_order = [5, 10]", "q_order = [5, 12]"),
    )
    .unwrap();
    ok(&run(
        &["--quiet", "--force", "--frontier-only"],
        &edited,
        &out,
    ));
    assert!(!out.join("designs.csv").exists());
    assert!(!out.join("gamma.svg").exists());
    assert!(out.join("frontier.csv").exists());
    let m = manifest(&out);
    assert!(m.grid.is_none() && m.complete && m.frontier.is_some());
    assert_eq!(
        m.sweep_hash,
        qsweep::batch::content_hash(&read(&edited)),
        "run.json describes what is on disk"
    );
    assert_eq!(
        std::fs::read_to_string(out.join("notes.txt")).unwrap(),
        "mine"
    );
}

#[test]
fn a_qsweep_file_in_a_directory_without_run_json_is_not_overwritten_without_force() {
    let tmp = tempfile::tempdir().unwrap();
    let s = small_frontier_sweep(tmp.path());
    let out = tmp.path().join("out");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("gamma.svg"), "someone's picture").unwrap();
    let err = input_error(&run(&["--quiet"], &s, &out));
    assert!(
        err.contains("gamma.svg") && err.contains("--force"),
        "{err}"
    );
    assert_eq!(
        std::fs::read_to_string(out.join("gamma.svg")).unwrap(),
        "someone's picture"
    );
    assert!(!out.join("designs.csv").exists() && !out.join("run.json").exists());
}

/// A progress sink that raises the cancel flag when the frontier starts.
struct StopAtFrontier<'a>(&'a AtomicBool);

impl Progress for StopAtFrontier<'_> {
    fn phase(&self, phase: Phase) {
        if phase == Phase::Frontier {
            self.0.store(true, Ordering::SeqCst);
        }
    }
}

// 4 and 5, through the library: cancelled in the frontier phase, run.json
// is not complete and --resume finishes the frontier
#[test]
fn a_run_stopped_in_the_frontier_is_not_complete_and_resume_finishes_it() {
    let tmp = tempfile::tempdir().unwrap();
    let s = small_frontier_sweep(tmp.path());
    let reference = tmp.path().join("reference");
    ok(&run(&["--quiet"], &s, &reference));
    let out = tmp.path().join("out");
    let options = RunOptions {
        out: Some(out.clone()),
        threads: 1,
        ..RunOptions::default()
    };
    let req = RunRequest::load(&s, options.clone()).unwrap();
    let stop = AtomicBool::new(false);
    let outcome = run_pipeline(&req, &StopAtFrontier(&stop), &stop).unwrap();
    assert!(outcome.interrupted && outcome.frontier.is_none());
    assert!(!out.join("frontier.csv").exists());
    let m = manifest(&out);
    assert!(!m.complete, "complete with the frontier missing");
    let g = m.grid.unwrap();
    assert_eq!(g.finished, g.designs, "the grid itself finished");
    assert_eq!(
        read(&out.join("designs.csv")),
        read(&reference.join("designs.csv"))
    );
    // --resume computes what is missing
    let resume = RunRequest::load(
        &s,
        RunOptions {
            resume: true,
            ..options
        },
    )
    .unwrap();
    let never = AtomicBool::new(false);
    let outcome = run_pipeline(&resume, &NoProgress, &never).unwrap();
    assert!(!outcome.interrupted && outcome.frontier.is_some());
    assert!(manifest(&out).complete);
    assert_eq!(
        read(&out.join("frontier.csv")),
        read(&reference.join("frontier.csv"))
    );
}

// 4 and 5 through the binary: kill -9 and SIGTERM in the frontier phase
#[test]
fn kill_9_and_sigterm_in_the_frontier_leave_an_incomplete_run_that_resumes() {
    let tmp = tempfile::tempdir().unwrap();
    let s = sweep("mass_spring");
    for sig in ["KILL", "TERM"] {
        let out = tmp.path().join(format!("out_{sig}"));
        let mut child = spawn_run(&s, &out, &["--frontier-only", "--threads", "1", "--quiet"]);
        // run.json is written as the frontier starts
        wait_for("run.json", || out.join("run.json").exists());
        signal(&child, sig);
        let status = child.wait().unwrap();
        if sig == "TERM" {
            // stopped at the next bisection step, not after the frontier
            assert_eq!(
                status.code(),
                Some(130),
                "SIGTERM in the frontier: exit 130"
            );
        }
        assert!(!out.join("frontier.csv").exists());
        assert!(
            !manifest(&out).complete,
            "{sig}: complete without frontier.csv"
        );
        ok(&run(&["--frontier-only", "--resume", "--quiet"], &s, &out));
        assert!(manifest(&out).complete);
        assert!(out.join("frontier.csv").exists() && out.join("frontier.svg").exists());
    }
}

// 6. input limits, refused before any large allocation
#[test]
fn oversized_and_repeated_axes_and_too_many_threads_are_input_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let axis = |name: &str, line: &str| {
        derived_sweep(
            tmp.path(),
            name,
            "mass_spring",
            &[("steady_error   = [0.005, 0.01, 0.02, 0.05]", line)],
        )
    };
    let cases = [
        (
            "huge_step",
            "steady_error = { start = 0, stop = 1e12, step = 1 }",
            "more than the cap",
        ),
        (
            "huge_count",
            "steady_error = { start = 0, stop = 1, count = 1000000000000 }",
            "more than the cap",
        ),
        (
            "repeated",
            "steady_error = [0.01, 0.02, 0.01]",
            "appears more than once",
        ),
    ];
    for (name, line, says) in cases {
        let out = tmp.path().join(name);
        let err = input_error(&run(&["--quiet"], &axis(name, line), &out));
        assert!(
            err.contains("sweep.steady_error") && err.contains(says),
            "{name}: {err}"
        );
        assert!(!out.exists(), "{name}: nothing written");
    }
    // a grid count beyond u64
    let overflow = derived_sweep(
        tmp.path(),
        "overflow",
        "mass_spring",
        &[
            (
                "settle_time    = { start = 0.30, stop = 0.95, step = 0.05 }",
                "settle_time = { start = 0.3, stop = 0.95, count = 9000000 }",
            ),
            (
                "steady_error   = [0.005, 0.01, 0.02, 0.05]",
                "steady_error = { start = 0.001, stop = 0.1, count = 9000000 }",
            ),
            (
                "actuator_limit = [1, 1.5, 2, 3, 4, 6, 8]",
                "actuator_limit = { start = 1, stop = 8, count = 9000000 }",
            ),
        ],
    );
    let err = input_error(&run(
        &["--quiet", "--max-designs", "18446744073709551615"],
        &overflow,
        &tmp.path().join("o"),
    ));
    assert!(err.contains("more than 10^19"), "{err}");
    assert!(!err.contains("18446744073709551615 designs"), "{err}");
    // threads
    let out = tmp.path().join("threads");
    let err = input_error(&run(&["--threads", "100000"], &sweep("mass_spring"), &out));
    assert!(err.contains("--threads") && err.contains("1024"), "{err}");
    assert!(!out.exists());
}

// 7. a base design invalid in a field no axis sets
#[test]
fn a_base_design_invalid_in_an_unswept_field_is_refused_with_the_design_message() {
    let tmp = tempfile::tempdir().unwrap();
    // d->u's desired value 1.0 above its upper bound 0.5
    let edit = (
        "\"d->u\" = { action = { desired = 1.0, upper = 2.0 } }",
        "\"d->u\" = { action = { desired = 1.0, upper = 0.5 } }",
    );
    let unswept = derived_sweep(
        tmp.path(),
        "unswept",
        "double_tank",
        &[
            edit,
            (
                "actuator_limit = { values = [1.2, 1.5, 2, 3, 4], sets = [\"d->u.upper\", \"n->u.upper\"] }",
                "",
            ),
        ],
    );
    let design = qsweep()
        .args(["design"])
        .arg(&unswept)
        .arg("--out")
        .arg(tmp.path().join("d"))
        .output()
        .unwrap();
    let design_err = input_error(&design);
    let out = tmp.path().join("out");
    let err = input_error(&run(&["--quiet"], &unswept, &out));
    assert_eq!(err, design_err, "the message `design` gives");
    assert!(!out.exists());
    // swept: the rows at 0.5 are a status, the others solve
    let swept = derived_sweep(
        tmp.path(),
        "swept",
        "double_tank",
        &[
            edit,
            (
                "actuator_limit = { values = [1.2, 1.5, 2, 3, 4]",
                "actuator_limit = { values = [0.5, 2]",
            ),
            ("q_order        = [5, 10, 15, 20, 30, 49]", "q_order = [5]"),
            (
                "steady_error   = [0.005, 0.01, 0.02, 0.05]",
                "steady_error = [0.02]",
            ),
        ],
    );
    ok(&run(&["--quiet"], &swept, &out));
    let g = manifest(&out).grid.unwrap();
    assert!(g.status_counts["invalid_spec"] > 0 && g.status_counts["solved"] > 0);
}

// 8. scheduler environments that do not say which shard
#[test]
fn malformed_scheduler_environments_are_input_errors() {
    let s = sweep("mass_spring");
    let cases: [&[(&str, &str)]; 4] = [
        &[
            ("SLURM_ARRAY_TASK_ID", "abc"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
        ],
        &[("SLURM_ARRAY_TASK_ID", "2")],
        &[
            ("SLURM_ARRAY_TASK_ID", "1"),
            ("SLURM_ARRAY_TASK_COUNT", "four"),
        ],
        &[("JOB_COMPLETION_INDEX", "0")],
    ];
    for env in cases {
        let mut c = qsweep();
        c.args(["run", "--dry-run"]).arg(&s);
        for k in [
            "SLURM_ARRAY_TASK_ID",
            "SLURM_ARRAY_TASK_COUNT",
            "SLURM_ARRAY_TASK_MIN",
            "JOB_COMPLETION_INDEX",
            "QSWEEP_SHARD_COUNT",
        ] {
            c.env_remove(k);
        }
        for (k, v) in env {
            c.env(k, v);
        }
        let err = input_error(&c.output().unwrap());
        assert!(
            err.contains(env[0].0) || err.contains(env[env.len() - 1].0),
            "{env:?}: {err}"
        );
    }
}

// 9. compare's tolerances and cells
#[test]
fn compare_refuses_bad_tolerances_and_non_numeric_gamma_with_exit_2() {
    let tmp = tempfile::tempdir().unwrap();
    let golden = root().join("results/golden/double_tank/designs.csv");
    for (flag, v) in [("--rtol", "-1"), ("--atol", "nan"), ("--rtol", "inf")] {
        let o = qsweep()
            .arg("compare")
            .arg(&golden)
            .arg(&golden)
            .arg(format!("{flag}={v}"))
            .output()
            .unwrap();
        let err = input_error(&o);
        assert!(err.contains(flag), "{err}");
    }
    let text = String::from_utf8(read(&golden)).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let gamma = lines[0].split(',').position(|h| h == "gamma").unwrap();
    let mut cells: Vec<String> = lines[1].split(',').map(String::from).collect();
    cells[gamma] = "abc".into();
    lines[1] = cells.join(",");
    let bad = tmp.path().join("bad.csv");
    std::fs::write(&bad, lines.join("\n") + "\n").unwrap();
    let o = qsweep()
        .arg("compare")
        .arg(&golden)
        .arg(&bad)
        .output()
        .unwrap();
    let err = input_error(&o);
    assert!(err.contains("gamma") && err.contains("abc"), "{err}");
}

// 10. messages
#[test]
fn messages_say_what_is_wrong_once_and_leave_nothing_behind() {
    let tmp = tempfile::tempdir().unwrap();
    let s = sweep("mass_spring");
    let design = |set: &str| {
        qsweep()
            .arg("design")
            .arg(&s)
            .args(["--set", set, "--out"])
            .arg(tmp.path().join("d"))
            .output()
            .unwrap()
    };
    let err = input_error(&design("horizon=-1"));
    assert!(
        err.contains("-1") && !err.contains("got an integer"),
        "{err}"
    );
    let err = input_error(&design("q_order=99999999999999999999"));
    assert!(
        err.contains("too large") && !err.contains("got a string"),
        "{err}"
    );
    // a 300-character name: exit 2, no results/ folder
    let long = derived_sweep(
        tmp.path(),
        "long_name",
        "mass_spring",
        &[(
            "name = \"mass_spring\"",
            &format!("name = \"{}\"", "a".repeat(300)),
        )],
    );
    let o = qsweep()
        .current_dir(tmp.path())
        .args(["run", "--quiet"])
        .arg(&long)
        .output()
        .unwrap();
    let err = input_error(&o);
    assert!(err.contains("name"), "{err}");
    assert!(!tmp.path().join("results").exists());
    // an I/O error is said once
    std::fs::write(tmp.path().join("file"), "").unwrap();
    let o = run(&["--quiet"], &s, &tmp.path().join("file").join("out"));
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(err.matches("os error").count(), 1, "{err}");
    // `num = []` is not a plant
    let no_num = derived_sweep(
        tmp.path(),
        "no_num",
        "double_tank",
        &[("num = [0.030, 0.026]", "num = []")],
    );
    let o = qsweep()
        .arg("design")
        .arg(&no_num)
        .arg("--out")
        .arg(tmp.path().join("n"))
        .output()
        .unwrap();
    let err = input_error(&o);
    assert!(err.contains("plant.num"), "{err}");
    assert!(!tmp.path().join("n").exists());
}

// 11. --dry-run --shard says what a shard runs: whole warm-start trees
#[test]
fn dry_run_counts_each_shard_as_the_run_does() {
    let help = qsweep().args(["run", "--help"]).output().unwrap();
    let help = String::from_utf8_lossy(&help.stdout).into_owned();
    assert!(
        help.contains("warm-start trees") && !help.contains("design_id % N"),
        "{help}"
    );
    let tmp = tempfile::tempdir().unwrap();
    let s = small_frontier_sweep(tmp.path());
    for k in 1..=3 {
        let shard = format!("{k}/3");
        let o = qsweep()
            .args(["run", "--dry-run", "--shard", &shard])
            .arg(&s)
            .output()
            .unwrap();
        ok(&o);
        let plan = String::from_utf8_lossy(&o.stdout).into_owned();
        let first = plan.lines().next().unwrap();
        assert!(first.contains("warm-start trees"), "{first}");
        let out = tmp.path().join(format!("part{k}"));
        ok(&run(&["--quiet", "--shard", &shard], &s, &out));
        let csv = String::from_utf8(read(&out.join(format!("designs.part-{k}-of-3.csv")))).unwrap();
        let rows = csv.lines().count() - 1;
        assert!(
            first.contains(&format!("shard {shard}: {rows} designs")),
            "{first} vs {rows} rows"
        );
    }
}

// 3 (continued): --frontier-only adds its frontier to its own run, and
// does not mix with another solver's grid
#[test]
fn frontier_only_adds_to_its_own_run_and_refuses_another_solvers() {
    let tmp = tempfile::tempdir().unwrap();
    let s = small_frontier_sweep(tmp.path());
    let out = tmp.path().join("out");
    ok(&run(&["--quiet"], &s, &out));
    let grid = manifest(&out).grid.unwrap();
    let frontier = read(&out.join("frontier.csv"));
    for f in ["frontier.csv", "frontier.svg"] {
        std::fs::remove_file(out.join(f)).unwrap();
    }
    ok(&run(&["--quiet", "--frontier-only"], &s, &out));
    let m = manifest(&out);
    assert!(m.complete);
    assert_eq!(m.grid.unwrap(), grid, "the grid's figures are kept");
    assert_eq!(read(&out.join("frontier.csv")), frontier);
    for f in ["frontier.csv", "frontier.svg"] {
        std::fs::remove_file(out.join(f)).unwrap();
    }
    let designs = read(&out.join("designs.csv"));
    let err = input_error(&run(
        &["--quiet", "--frontier-only", "--solver", "clarabel"],
        &s,
        &out,
    ));
    assert!(err.contains("solver") && err.contains("--force"), "{err}");
    let err = input_error(&run(
        &[
            "--quiet",
            "--frontier-only",
            "--resume",
            "--solver",
            "clarabel",
        ],
        &s,
        &out,
    ));
    assert!(err.contains("solver") && err.contains("--force"), "{err}");
    assert_eq!(read(&out.join("designs.csv")), designs);
    assert!(!out.join("frontier.csv").exists());
}

/// The files of `dir` whose name starts with a dot (temporary files).
fn temporaries(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .filter(|n| n.starts_with('.') && n != ".qsweep.lock")
        .collect()
}

/// `qsweep ARGS` with writes capped at `kib` KiB per file (as on a full
/// disk: a write past the cap fails with EFBIG, SIGXFSZ ignored).
fn capped(kib: u32, args: &[&std::ffi::OsStr]) -> std::process::Output {
    let mut c = std::process::Command::new("bash");
    c.arg("-c")
        .arg(format!("trap '' XFSZ; ulimit -f {kib}; exec \"$0\" \"$@\""))
        .arg(env!("CARGO_BIN_EXE_qsweep"))
        .args(args);
    c.output().unwrap()
}

/// A picture that cannot be written (writes capped between the tables'
/// sizes and the pictures') is an I/O error, not a warning: exit 1, no
/// temporary file left, run.json not complete; `--resume` draws the
/// pictures, and the run is then the uninterrupted run's, byte for byte.
#[test]
fn a_failed_picture_write_is_an_io_error_and_resume_draws_it() {
    let dir = tempfile::tempdir().unwrap();
    let s = small_frontier_sweep(dir.path());
    let whole = dir.path().join("whole");
    let o = run(&["--quiet"], &s, &whole);
    assert!(o.status.success());
    let size = |n: &str| std::fs::metadata(whole.join(n)).unwrap().len();
    let tables = size("designs.csv")
        .max(size("frontier.csv"))
        .max(size("run.json"));
    let pictures = size("frontier.svg").min(size("gamma.svg"));
    let kib = (tables / 1024 + 1) as u32;
    assert!(u64::from(kib) * 1024 < pictures, "a cap between the sizes");
    let out = dir.path().join("capped");
    let o = capped(
        kib,
        &[
            "run".as_ref(),
            s.as_os_str(),
            "--out".as_ref(),
            out.as_os_str(),
            "--quiet".as_ref(),
        ],
    );
    assert_eq!(
        o.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(String::from_utf8_lossy(&o.stderr).contains("File too large"));
    assert_eq!(temporaries(&out), Vec::<String>::new());
    assert!(!manifest(&out).complete);
    assert!(out.join("designs.csv").exists() && out.join("frontier.csv").exists());
    let o = run(&["--quiet", "--resume"], &s, &out);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(manifest(&out).complete);
    for f in ["designs.csv", "frontier.csv", "frontier.svg", "gamma.svg"] {
        assert_eq!(read_text(&whole.join(f)), read_text(&out.join(f)), "{f}");
    }
}

/// `qsweep run`, `design` and `plot` whose writes fail: exit 1, and
/// neither a temporary file, nor a table without rows, nor a folder they
/// created stays behind.
#[test]
fn failed_run_design_and_plot_writes_leave_nothing_behind() {
    let dir = tempfile::tempdir().unwrap();
    let small = small_sweep(dir.path());
    let run_out = dir.path().join("runs/small");
    let o = capped(
        1,
        &[
            "run".as_ref(),
            small.as_os_str(),
            "--out".as_ref(),
            run_out.as_os_str(),
            "--quiet".as_ref(),
        ],
    );
    assert_eq!(
        o.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(
        !dir.path().join("runs").exists(),
        "nothing of the run is left"
    );
    let s = Path::new(env!("CARGO_MANIFEST_DIR")).join("sweeps/mass_spring.toml");
    let out = dir.path().join("new/design");
    let o = capped(
        1,
        &[
            "design".as_ref(),
            s.as_os_str(),
            "--out".as_ref(),
            out.as_os_str(),
        ],
    );
    assert_eq!(
        o.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(
        !dir.path().join("new").exists(),
        "the folders it created are gone"
    );
    let pictures = dir.path().join("pictures/here");
    let results = Path::new(env!("CARGO_MANIFEST_DIR")).join("results/mass_spring");
    let o = capped(
        1,
        &[
            "plot".as_ref(),
            results.as_os_str(),
            "--out".as_ref(),
            pictures.as_os_str(),
        ],
    );
    assert_eq!(
        o.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(!dir.path().join("pictures").exists());
}

/// `--frontier-only --force` on a complete run keeps its grid: run.json
/// still describes designs.csv (its hash and counts), and the frontier is
/// solved from the grid's rows, as the run's own frontier was: the same
/// frontier.csv, byte for byte.
#[test]
fn frontier_only_force_on_a_complete_run_keeps_its_grid_and_its_frontier() {
    let dir = tempfile::tempdir().unwrap();
    let s = small_frontier_sweep(dir.path());
    let out = dir.path().join("r");
    assert!(run(&["--quiet"], &s, &out).status.success());
    let before = manifest(&out);
    let frontier = read_text(&out.join("frontier.csv"));
    let o = run(&["--quiet", "--frontier-only", "--force"], &s, &out);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let after = manifest(&out);
    let (g0, g1) = (before.grid.unwrap(), after.grid.as_ref().unwrap().clone());
    assert_eq!(g1.designs_hash, g0.designs_hash);
    assert!(g1.designs_hash.is_some());
    assert_eq!(g1.status_counts, g0.status_counts);
    assert!(after.complete);
    assert_eq!(read_text(&out.join("frontier.csv")), frontier);
    let f = after.frontier.unwrap();
    assert_eq!(f.read_from_grid, before.frontier.unwrap().read_from_grid);
    assert!(f.read_from_grid > Some(0));
}

/// A progress sink that counts the grid's finished designs and raises the
/// stop flag once `after` of them finished.
struct StopAfter<'a> {
    stop: &'a AtomicBool,
    after: u64,
    seen: AtomicU64,
}

impl Progress for StopAfter<'_> {
    fn advance(&self, n: u64) {
        if self.seen.fetch_add(n, Ordering::SeqCst) + n >= self.after {
            self.stop.store(true, Ordering::SeqCst);
        }
    }
}

/// Data lines of a file (0 when it is missing).
fn lines_of(p: &Path) -> u64 {
    std::fs::read_to_string(p).map_or(0, |t| t.lines().count() as u64)
}

/// A stop in the grid keeps every design finished by then, in designs.csv
/// or, when it finished after a design the stop skipped, in the pending
/// rows (with its gamma_limit, or marked to have it solved); `--resume`
/// solves only the designs not finished and writes designs.csv as the
/// uninterrupted run does, byte for byte, at one thread and at two.
#[test]
fn a_stop_in_the_grid_keeps_every_finished_design_and_resume_solves_only_the_rest() {
    let tmp = tempfile::tempdir().unwrap();
    let s = small_sweep(tmp.path());
    let reference = tmp.path().join("reference");
    ok(&run(&["--quiet"], &s, &reference));
    let total = lines_of(&reference.join("designs.csv")) - 1;
    for threads in [1, 2] {
        let out = tmp.path().join(format!("out{threads}"));
        let options = RunOptions {
            out: Some(out.clone()),
            threads,
            ..RunOptions::default()
        };
        let req = RunRequest::load(&s, options.clone()).unwrap();
        let stop = AtomicBool::new(false);
        let first = StopAfter {
            stop: &stop,
            after: 5,
            seen: AtomicU64::new(0),
        };
        let outcome = run_pipeline(&req, &first, &stop).unwrap();
        assert!(outcome.interrupted, "{threads} threads");
        let finished = first.seen.load(Ordering::SeqCst);
        let kept = lines_of(&out.join("designs.csv")) - 1;
        let pending = lines_of(&out.join(".designs.csv.pending"));
        assert_eq!(
            kept + pending,
            finished,
            "{threads} threads: every finished design kept"
        );
        assert!(finished < total);
        let stop = AtomicBool::new(false);
        let second = StopAfter {
            stop: &stop,
            after: u64::MAX,
            seen: AtomicU64::new(0),
        };
        let req = RunRequest::load(
            &s,
            RunOptions {
                resume: true,
                ..options
            },
        )
        .unwrap();
        let outcome = run_pipeline(&req, &second, &stop).unwrap();
        assert!(!outcome.interrupted);
        assert_eq!(
            second.seen.load(Ordering::SeqCst),
            total - finished,
            "{threads} threads: only the rest solved"
        );
        assert_eq!(
            read_text(&out.join("designs.csv")),
            read_text(&reference.join("designs.csv")),
            "{threads} threads"
        );
        assert!(!out.join(".designs.csv.pending").exists());
        assert!(manifest(&out).complete);
    }
}
