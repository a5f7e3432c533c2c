//! The analyses' front door (`versa::run`): one entry for every analysis,
//! a driver that stops them (time limit, cancellation) without ever
//! turning what it did not analyse into `safe`, DaRePC's data cache, and
//! the one place where a file's settings meet overrides.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use versa::analysis::Verdict;
use versa::run::{darepc_samples, run, Analysis, Driver, Progress, Termination};
use versa::scenario::{self, Loaded, Registry, Request};

fn load(path: &str) -> Loaded {
    scenario::load(std::path::Path::new(path), &Registry::with_builtins()).unwrap()
}

#[test]
fn a_stopped_verify_leaves_its_partitions_unknown_and_says_why() {
    let loaded = load("scenarios/vanderpol.json");
    let a = loaded.analysis(&Request::verify()).unwrap();
    let full = run(&loaded.scenario, &a, &Driver::quiet()).unwrap();
    assert_eq!(full.verdict, Verdict::Safe);
    assert_eq!(full.termination, Termination::Completed);
    let flag = AtomicBool::new(true);
    let d = Driver::quiet().cancel_flag(&flag);
    let r = run(&loaded.scenario, &a, &d).unwrap();
    assert_eq!(r.verdict, Verdict::Unknown);
    assert_eq!(r.termination, Termination::Cancelled);
    assert!(r.partitions.iter().all(|p| p.verdict == Verdict::Unknown));
    assert!(
        r.guarantee.to_string().contains("stopped early"),
        "{}",
        r.guarantee
    );
    // The same run written and read back keeps its termination.
    let text = serde_json::to_string(&r).unwrap();
    let back = versa::report::Report::from_json(&text).unwrap();
    assert_eq!(back.termination, Termination::Cancelled);
}

/// Cancels once `n` notes have been made (DaRePC notes each partition).
struct CancelAfter<'a> {
    flag: &'a AtomicBool,
    n: std::sync::atomic::AtomicUsize,
    after: usize,
}

impl Progress for CancelAfter<'_> {
    fn note(&self, line: &str) {
        if line.starts_with("partition") && self.n.fetch_add(1, Ordering::SeqCst) + 1 >= self.after
        {
            self.flag.store(true, Ordering::SeqCst);
        }
    }
}

#[test]
fn darepc_through_the_front_door_caches_its_data_and_a_cancelled_one_is_never_safe() {
    let path = "scenarios/autoland-synthetic-darepc.json";
    let loaded = load(path);
    let dir = std::env::temp_dir().join(format!("versa-front-door-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let req = Request::Darepc {
        samples: Some(4000),
        runs_inside: Some(2),
        runs_outside: Some(1),
        data: None,
        cache: Some(dir.clone()),
        resample: false,
    };
    let text = std::fs::read(path).unwrap();
    let driver = || Driver::quiet().source(path, text.clone());
    let first = loaded.run(&req, &driver()).unwrap();
    let d1 = first.darepc.as_ref().unwrap();
    assert_eq!(d1.timing.data, "sampled");
    assert_eq!(d1.timing.samples, 4000);
    assert!(dir.join("data.csv").exists() && dir.join("data.json").exists());
    assert_eq!(first.scenario.file.as_deref(), Some(path));
    let second = loaded.run(&req, &driver()).unwrap();
    let d2 = second.darepc.as_ref().unwrap();
    assert_eq!(d2.timing.data, "cache");
    assert_eq!(second.verdict, first.verdict);
    assert_eq!(
        serde_json::to_value(&d1.contract).unwrap(),
        serde_json::to_value(&d2.contract).unwrap()
    );
    // Without a source file the cache has no key: the samples are drawn.
    let Analysis::Darepc(spec) = loaded.analysis(&req).unwrap() else {
        panic!("a DaRePC analysis")
    };
    let (data, source) = darepc_samples(&loaded.scenario, &spec, &Driver::quiet()).unwrap();
    assert_eq!((data.len(), source), (4000, "sampled"));
    // Cancelled after the first partition's outcome: unknown, with the
    // partitions left unanalysed, and no validation runs.
    assert!(
        d1.steps.len() > 1,
        "the refinement takes more than one step"
    );
    let flag = AtomicBool::new(false);
    let p = CancelAfter {
        flag: &flag,
        n: Default::default(),
        after: 1,
    };
    let d = Driver::new(&p)
        .cancel_flag(&flag)
        .source(path, text.clone());
    let r = loaded.run(&req, &d).unwrap();
    assert_eq!(r.verdict, Verdict::Unknown);
    assert_eq!(r.termination, Termination::Cancelled);
    let dr = r.darepc.as_ref().unwrap();
    assert!(dr.runs.is_none(), "no validation runs after a stop");
    assert!(dr.steps.len() < d1.steps.len());
    assert!(r.partitions.iter().any(|p| p.reason.contains("cancelled")));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_time_limit_stops_falsify_between_generations() {
    let loaded = load("scenarios/vanderpol.json");
    let a = loaded
        .analysis(&Request::Falsify {
            budget: Some(400),
            seed: Some(1),
        })
        .unwrap();
    let r = run(&loaded.scenario, &a, &Driver::quiet()).unwrap();
    assert_eq!(r.termination, Termination::Completed);
    let late = Driver::quiet().time_limit(Duration::ZERO);
    let stopped = run(&loaded.scenario, &a, &late).unwrap();
    assert_eq!(stopped.termination, Termination::TimeLimit);
    let (n_full, n_stopped) = (
        r.falsify.as_ref().unwrap().simulations,
        stopped.falsify.as_ref().unwrap().simulations,
    );
    assert!(n_stopped < n_full, "{n_stopped} of {n_full}");
    assert_ne!(stopped.verdict, Verdict::Safe);
}

#[test]
fn overrides_meet_the_file_in_one_place_with_errors_naming_them() {
    let loaded = load("scenarios/vanderpol.json");
    let err = |r: Request| loaded.analysis(&r).unwrap_err().to_string();
    assert!(err(Request::Simulate {
        runs: Some(0),
        seed: None
    })
    .starts_with("--runs: must be at least 1"));
    let e = err(Request::Verify {
        method: Some("exact".into()),
        samples: None,
        max_refinements: None,
    });
    assert!(e.starts_with("--method:") && e.contains("dryvr"), "{e}");
    let e = err(Request::Verify {
        method: None,
        samples: None,
        max_refinements: Some(1_000_000),
    });
    assert!(e.starts_with("--max-refinements: 1e6 is too many"), "{e}");
    let e = err(Request::Falsify {
        budget: Some(0),
        seed: None,
    });
    assert!(e.contains("falsify.budget: must be at least 1"), "{e}");
    assert!(err(Request::darepc()).contains("DaRePC needs an agent with an 'observer'"));
    // Overrides win over the file.
    let Analysis::Verify(v) = loaded
        .analysis(&Request::Verify {
            method: Some("dryvr-pw".into()),
            samples: Some(7),
            max_refinements: Some(2),
        })
        .unwrap()
    else {
        panic!("a verify analysis")
    };
    assert_eq!(
        (
            v.options.method.as_str(),
            v.options.dryvr.random_samples,
            v.options.max_refinements
        ),
        ("dryvr-pw", 7, 2)
    );
    let Analysis::Simulate(s) = loaded.analysis(&Request::simulate()).unwrap() else {
        panic!("a simulate analysis")
    };
    assert_eq!(s, loaded.simulate);
}
