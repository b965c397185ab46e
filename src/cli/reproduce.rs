//! `apf-arm reproduce sphere|beam|all`: the paper's experiments, every planner timed side by
//! side, the paper's tables beside ours; with `--out DIR` a report (report.md, results.json,
//! PNG figures) and with `--mcap` one MCAP log per experiment and planner.

use super::{Exit, planner_flag, print_json, usage};
use apf_arm::error::Result;
use apf_arm::output::{ensure_dir, write_atomic};
use apf_arm::planner::{self, PlanStatus, Planner};
use apf_arm::planning_model::PlanningModel;
use apf_arm::record::run::{RunScene, write_run};
use apf_arm::reproduce::report::{self, Provenance};
use apf_arm::reproduce::{self, Experiment, Reproduction, Settings, plots};
use apf_arm::run::{Judge, Run};
use apf_arm::scenario::Scenario;
use apf_arm::sim::execute::Mode;
use clap::{Args, ValueEnum};
use std::path::{Path, PathBuf};

/// Which experiments.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Which {
    /// The sphere (paper Tables 2-4).
    Sphere,
    /// The beam (paper Tables 5-7).
    Beam,
    /// Both.
    All,
}

/// `reproduce`.
#[derive(Debug, Args)]
pub struct ReproduceArgs {
    /// The experiment: sphere, beam or all.
    #[arg(value_enum)]
    pub which: Which,
    /// Write report.md, results.json and the figures (PNG) into this directory.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Print the results as JSON instead of tables.
    #[arg(long)]
    pub json: bool,
    /// Timed runs per planner (round-robin); the median is reported.
    #[arg(long, default_value_t = 11, value_parser = clap::value_parser!(u32).range(1..=100_000))]
    pub repeat: u32,
    /// Seed of the randomized planners (genetic, rrt-connect).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Planners to run, comma-separated (default: all).
    #[arg(long, value_delimiter = ',')]
    pub planners: Option<Vec<String>>,
    /// Directory holding sphere.toml and beam.toml (default: ./scenarios, else the
    /// scenarios of the source tree this binary was built from).
    #[arg(long, value_name = "DIR")]
    pub scenarios: Option<PathBuf>,
    /// Do not execute the reached plans (no physics, no exact check).
    #[arg(long)]
    pub no_execute: bool,
    /// Execute kinematically (the trajectory itself) instead of in physics.
    #[arg(long, conflicts_with = "no_execute")]
    pub kinematic: bool,
    /// Also write DIR/mcap/<experiment>-<planner>.mcap for Foxglove (needs --out).
    #[arg(long, requires = "out")]
    pub mcap: bool,
    /// No progress lines on stderr.
    #[arg(long)]
    pub quiet: bool,
}

/// The scenario directory: the flag, else ./scenarios, else the source tree's.
fn scenario_dir(flag: Option<&Path>) -> Result<PathBuf> {
    if let Some(d) = flag {
        if !d.is_dir() {
            return Err(usage(format!(
                "--scenarios {}: not a directory",
                d.display()
            )));
        }
        return Ok(d.to_path_buf());
    }
    let here = PathBuf::from("scenarios");
    if here.join("sphere.toml").is_file() {
        return Ok(here);
    }
    let built = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    if built.join("sphere.toml").is_file() {
        return Ok(built);
    }
    Err(usage(
        "no scenarios directory: run from the source tree or give --scenarios DIR (it must \
         hold sphere.toml and beam.toml)",
    ))
}

/// Run `reproduce`.
pub fn run(a: ReproduceArgs) -> Result<Exit> {
    let dir = scenario_dir(a.scenarios.as_deref())?;
    let experiments: Vec<Experiment> = match a.which {
        Which::Sphere => vec![Experiment::Sphere],
        Which::Beam => vec![Experiment::Beam],
        Which::All => Experiment::ALL.to_vec(),
    };
    let names: Vec<String> = a
        .planners
        .clone()
        .unwrap_or_else(|| planner::AVAILABLE.iter().map(|s| s.to_string()).collect());
    // load everything first: a bad file or planner fails before any work is done (and
    // before the output directory is made)
    let mut loaded = Vec::new();
    for e in &experiments {
        let scenario = Scenario::load(&dir.join(e.scenario_file()))?;
        let planners = names
            .iter()
            .map(|n| {
                planner::from_scenario(n, &scenario).map_err(|e| planner_flag("--planners", e))
            })
            .collect::<Result<Vec<Box<dyn Planner>>>>()?;
        loaded.push((*e, scenario, planners));
    }
    if let Some(out) = &a.out {
        ensure_dir(out)?;
        if a.mcap {
            ensure_dir(&out.join("mcap"))?;
        }
    }
    let settings = Settings {
        repeat: a.repeat as usize,
        seed: a.seed,
        execute: !a.no_execute,
    };
    let quiet = a.quiet;
    let mut progress = |msg: &str| {
        if !quiet {
            eprintln!("reproduce: {msg}");
        }
    };
    let mode = a.kinematic.then_some(Mode::Kinematic);
    let mut results = Vec::new();
    for (e, scenario, planners) in &loaded {
        let judge = Judge::new(scenario, mode)?;
        let mcap_dir = a.out.as_ref().filter(|_| a.mcap).map(|o| o.join("mcap"));
        let mut sink = |run: &Run, model: &PlanningModel| -> Result<()> {
            let Some(dir) = &mcap_dir else {
                return Ok(());
            };
            let file = dir.join(format!("{}-{}.mcap", e.as_str(), run.planner));
            let scene = RunScene {
                scenario,
                model,
                trial: None,
            };
            write_run(&file, scene, run)
        };
        results.push(reproduce::run_experiment(
            *e,
            scenario,
            planners,
            &settings,
            &judge,
            &mut progress,
            &mut sink,
        )?);
    }
    let r = Reproduction {
        repeat: settings.repeat,
        seed: settings.seed,
        experiments: results,
    };
    let json = serde_json::to_value(&r)?;
    if let Some(out) = &a.out {
        write_report(out, &r, &json)?;
        if !quiet {
            eprintln!("reproduce: wrote {}", out.join("report.md").display());
        }
    }
    if a.json {
        print_json(&json)?;
    } else {
        print!("{}", report::text(&r));
    }
    let improved_ok = r.experiments.iter().all(|e| {
        e.planner("improved-apf")
            .is_none_or(|p| p.status == PlanStatus::Reached)
    });
    Ok(if improved_ok { Exit::Ok } else { Exit::Failed })
}

/// Write report.md, results.json and the figures into `out` (each file atomically).
fn write_report(out: &Path, r: &Reproduction, json: &serde_json::Value) -> Result<()> {
    let mut figures: Vec<(String, String, String)> = Vec::new();
    let mut put = |name: &str, png: Vec<u8>, exp: &str, caption: String| -> Result<()> {
        write_atomic(&out.join(name), &png)?;
        figures.push((exp.to_string(), name.to_string(), caption));
        Ok(())
    };
    for e in &r.experiments {
        let x = e.experiment.as_str();
        put(
            &format!("paths-{x}.png"),
            plots::paths_png(e)?,
            x,
            format!("{x}: tool paths of every planner, from above and from the side (mm)"),
        )?;
        if let Some(png) = plots::joints_png(e)? {
            put(
                &format!("joints-{x}.png"),
                png,
                x,
                format!(
                    "{x}: joint angles against step, improved APF and genetic algorithm (the \
                     paper's Figs. {})",
                    if x == "sphere" { "11-12" } else { "14-15" }
                ),
            )?;
        }
        if let Some(png) = plots::field_png(e)? {
            put(
                &format!("field-{x}.png"),
                png,
                x,
                format!(
                    "{x}: the improved APF's potentials, forces, nearest distance and step size \
                     per iteration"
                ),
            )?;
        }
    }
    put(
        "times.png",
        plots::times_png(r)?,
        "",
        "Median plan time per planner, ours beside the paper's MATLAB times (log scale, s)".into(),
    )?;
    put(
        "ratios.png",
        plots::ratios_png(r)?,
        "",
        "Each baseline's plan time and field-evaluation count over the improved APF's (log scale)"
            .into(),
    )?;
    put(
        "metrics.png",
        plots::metrics_png(r)?,
        "",
        "Joint angle increment (rad) and tool path length (mm), ours beside the paper's".into(),
    )?;
    let host = apf_arm::study::summary::host();
    let prov = Provenance {
        command: std::env::args()
            .map(|s| if s.contains(' ') { format!("'{s}'") } else { s })
            .collect::<Vec<_>>()
            .join(" "),
        version: env!("CARGO_PKG_VERSION").to_string(),
        host: host.hostname,
        cpu: format!("{}, {} CPUs", host.cpu, host.cpus),
        date: humantime::format_rfc3339_seconds(std::time::SystemTime::now()).to_string(),
    };
    write_atomic(
        &out.join("report.md"),
        report::markdown(r, &prov, &figures).as_bytes(),
    )?;
    let text = serde_json::to_string_pretty(json)?;
    write_atomic(&out.join("results.json"), text.as_bytes())?;
    Ok(())
}
