//! A user agent registered under a `kind` name, so that a JSON scenario can
//! use it, then run through the same code path as the `versa` command line.
//! The agent is a room heated with hysteresis: two modes and two guards whose
//! thresholds come from the scenario's `params`. It is proved to stay
//! between 17 and 23 °C.
//!
//! `cargo run --example register_agent` writes the scenario, `result.json`
//! and the CLI's SVG to `$VERSA_EXAMPLES_OUT/register_agent/` (default
//! `target/examples/register_agent/`). A program of your own gets a `versa`
//! binary that knows your kinds the same way:
//! `fn main() -> ExitCode { versa::cli::main_with(registry()) }`.

use std::error::Error;
use std::ffi::OsStr;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;

use versa::prelude::*;

/// `temp' = −loss (temp − ambient) + power` while heating (mode `heat`), and
/// without `power` in mode `off`. It switches off at `high` and on at `low`
/// (the factory checks that `ambient < low < high`).
struct Thermostat {
    ambient: f64,
    loss: f64,
    power: f64,
    states: Vec<String>,
    modes: Vec<String>,
    transitions: Vec<Transition>,
}

impl Thermostat {
    fn new(ambient: f64, loss: f64, power: f64, low: f64, high: f64) -> Thermostat {
        let states = vec!["temp".to_string()];
        let modes = vec!["heat".to_string(), "off".to_string()];
        // Thresholds and rates enter the expressions as named constants.
        let named = [
            ("low", low),
            ("high", high),
            ("ambient", ambient),
            ("loss", loss),
            ("power", power),
        ];
        let params: Vec<(String, f64)> =
            named.into_iter().map(|(k, v)| (k.to_string(), v)).collect();
        let transition = |from: &str, to: &str, guard: &str, entry: &str| {
            let mut tr = Transition::parse(&modes, &states, from, to, guard, &[])
                .and_then(|tr| tr.with_entry(entry))
                .expect("well-formed expressions");
            tr.params = params.clone();
            tr
        };
        // Entry conditions: at the step it switches, the temperature is at most
        // one step (at the fastest rate there) past the threshold. So each
        // switch starts the next mode from a thin slice and the tree stays small.
        let transitions = vec![
            transition(
                "heat",
                "off",
                "temp >= high",
                "temp <= high + power * dt + 0.001",
            ),
            transition(
                "off",
                "heat",
                "temp <= low",
                "temp >= low - loss * (low - ambient) * dt - 0.001",
            ),
        ];
        Thermostat {
            ambient,
            loss,
            power,
            states,
            modes,
            transitions,
        }
    }
}

impl Agent for Thermostat {
    fn kind(&self) -> &str {
        "thermostat"
    }
    fn state_names(&self) -> &[String] {
        &self.states
    }

    fn dynamics(&self) -> Dynamics<'_> {
        Dynamics::Continuous(self)
    }
    fn state_units(&self) -> Vec<String> {
        vec!["degC".into()]
    }
    fn mode_names(&self) -> &[String] {
        &self.modes
    }
    fn transitions(&self) -> &[Transition] {
        &self.transitions
    }
    fn time_invariant(&self) -> bool {
        true
    }
}

impl Flow for Thermostat {
    fn derivative(&self, mode: usize, _t: f64, x: &[f64], _u: &[f64], dx: &mut [f64]) {
        let heating = if mode == 0 { self.power } else { 0.0 };
        dx[0] = -self.loss * (x[0] - self.ambient) + heating;
    }
}

/// The CLI's built-in kinds plus `thermostat`. Its parameters are checked, and
/// errors name their field (`agents[0].params.low: ...`). A parameter the
/// factory doesn't read is rejected as unknown.
fn registry() -> Registry {
    let mut r = Registry::with_builtins();
    r.register("thermostat", |p| {
        let (low, high) = (p.f64_or("low", 19.0)?, p.f64_or("high", 21.0)?);
        let (ambient, loss) = (p.f64_or("ambient", 10.0)?, p.f64_or("loss", 0.1)?);
        if !(ambient < low && low < high) {
            return Err(p.error(
                "low",
                format!("needs ambient < low < high, got {ambient}, {low}, {high}"),
            ));
        }
        let t = Thermostat::new(ambient, loss, p.f64("power")?, low, high);
        Ok(Arc::new(t) as Arc<dyn Agent>)
    });
    r
}

/// An ordinary scenario file: only `"kind": "thermostat"` is new.
const SCENARIO: &str = r#"{
  "name": "thermostat",
  "description": "A room heated with hysteresis between 19 and 21 degC stays within 17-23 degC.",
  "horizon": 10.0,
  "dt": 0.01,
  "agents": [
    { "id": "room", "kind": "thermostat",
      "params": { "ambient": 10.0, "power": 2.0, "low": 19.0, "high": 21.0 },
      "mode": "heat",
      "init": { "temp": [19.0, 19.2] } }
  ],
  "requirement": { "always": ["room.temp > 17", "room.temp < 23"] }
}"#;

fn main() -> Result<(), Box<dyn Error>> {
    let reg = registry();
    let dir = out_dir()?.join("register_agent");
    std::fs::create_dir_all(&dir)?;
    let file = dir.join("thermostat.json");
    std::fs::write(&file, SCENARIO)?;

    // A misspelt parameter is reported like any scenario error.
    let typo = SCENARIO.replace("\"power\"", "\"powr\"");
    let err = versa::scenario::from_str(&typo, &reg)
        .err()
        .expect("a missing parameter");
    assert!(
        err.to_string().starts_with("agents[0].params.power"),
        "{err}"
    );

    // `versa verify thermostat.json --out DIR --fail-on unknown`, with our registry.
    // The CLI writes result.json and the SVG and prints its summary.
    let verify_dir = dir.join("verify");
    let args = [OsStr::new("versa"), OsStr::new("verify"), file.as_os_str()];
    let flags = [
        OsStr::new("--out"),
        verify_dir.as_os_str(),
        OsStr::new("--fail-on"),
        OsStr::new("unknown"),
    ];
    let code = versa::cli::run_with(args.iter().chain(&flags).copied(), &reg)?;
    assert_eq!(
        code,
        ExitCode::SUCCESS,
        "verify did not prove the scenario safe"
    );

    // Read the result back, as `versa plot` does.
    let text = std::fs::read_to_string(verify_dir.join("result.json"))?;
    let report: Report = serde_json::from_str(&text)?;
    assert_eq!(report.verdict, Verdict::Safe);
    assert!(matches!(report.guarantee, Guarantee::Probabilistic { .. }));
    assert_eq!(report.agents[0].kind, "thermostat");
    assert!(report.summary.transitions > 0, "the tree took no switch");
    assert!(verify_dir.join("t-room_temp.svg").exists());

    // The tubes in the file contain fresh simulations of the same scenario.
    let loaded = versa::scenario::load(&file, &reg)?;
    let sims = simulate(
        &loaded.scenario,
        &SimulateOptions {
            runs: 100,
            seed: Some(11),
        },
    );
    let (inside, total) = report.points_in_tubes(&sims.runs);
    assert_eq!(
        inside,
        total,
        "{} of {total} points outside the tubes",
        total - inside
    );
    assert!(sims.runs.iter().all(|r| r.satisfied && r.transitions >= 3));
    Ok(())
}

/// `$VERSA_EXAMPLES_OUT`, or `target/examples/` in the package.
fn out_dir() -> std::io::Result<PathBuf> {
    let dir = std::env::var_os("VERSA_EXAMPLES_OUT")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("target/examples"));
    std::fs::create_dir_all(&dir)?;
    Ok(dir)
}

#[test]
fn runs() {
    main().unwrap();
}
