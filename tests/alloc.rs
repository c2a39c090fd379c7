//! The evaluator's invariant "no allocation per step" (ARCHITECTURE.md, `src/eval`), as a
//! test: a counting global allocator around the compiled model's `derivatives`,
//! `evaluate_all` and `watch`, and around a step of the sim's own fixed-step integrator, on
//! the benchmark models and the ballistic example. After a warm-up (the first calls may
//! size what they keep), every further call must allocate nothing: asserted exactly.
//!
//! Its own test binary without the libtest harness (`harness = false` in Cargo.toml), so
//! that the process has one thread and every allocation counted is the measured code's:
//! the count is deterministic. The allocator is `stats_alloc`'s (the crate's lints forbid
//! `unsafe`, which a `GlobalAlloc` of our own would need).

use std::alloc::System;
use std::path::Path;
use std::process::ExitCode;

use blk::elab::elaborate;
use blk::eval::Evaluator;
use blk::front::{self, DiskLoader};
use blk::resolve::RootSource;
use blk::resolve::hir::StudyId;
use blk::solve::{Integrator, OdeSystem};
use blk::syntax::ast::StudyKind;
use stats_alloc::{INSTRUMENTED_SYSTEM, Region, StatsAlloc};

#[global_allocator]
static GLOBAL: &StatsAlloc<System> = &INSTRUMENTED_SYSTEM;

/// The models measured: the benchmarks (benches/WORKLOAD.md) and the ballistic example.
const MODELS: &[&str] = &[
    "examples/bench/ballistic6dof.blk",
    "examples/bench/ballistic6dof_scalar.blk",
    "examples/bench/constellation.blk",
    "examples/bench/montecarlo.blk",
    "examples/ballistic.blk",
];

/// Calls of each kind before counting, and counted after.
const WARM_UP: usize = 3;
const COUNTED: usize = 200;

/// The compiled model as the integrator sees it.
struct Stepped<'e> {
    evaluator: &'e mut dyn Evaluator,
}

impl OdeSystem for Stepped<'_> {
    fn dimension(&self) -> usize {
        self.evaluator.state_count()
    }

    fn derivatives(&mut self, t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), blk::solve::Fault> {
        self.evaluator
            .derivatives(t, x, dx)
            .map_err(|fault| blk::solve::Fault::new(fault.message))
    }
}

/// The allocations made by `f`, counted.
fn allocations(f: &mut dyn FnMut() -> Result<(), String>) -> Result<usize, String> {
    let region = Region::new(GLOBAL);
    f()?;
    let change = region.change();
    Ok(change.allocations + change.reallocations)
}

/// Measure one model's first sim: the allocations of each kind of call after warm-up.
fn measure(model: &str) -> Result<Vec<(&'static str, usize)>, String> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(model);
    let analysis = front::analyze(&DiskLoader, &[RootSource::Path(path)]);
    if analysis.has_errors() {
        return Err("does not check".to_string());
    }
    let root = analysis.loaded.roots[0];
    let id = analysis
        .program
        .studies
        .iter()
        .position(|study| study.kind == StudyKind::Sim && study.file == root)
        .ok_or("has no sim")?;
    let elaborated = elaborate(&analysis.program, &analysis.checked, StudyId(id as u32))
        .map_err(|_| "does not elaborate".to_string())?;
    let plan = &elaborated.plan;
    let mut model = blk::eval::compile(&elaborated.model).map_err(|error| error.to_string())?;
    let method = blk::solve::run::method(plan)?;
    if method.is_adaptive() {
        return Err(format!("solves with {}, not a fixed step", method.name()));
    }
    let n = model.state_count();
    model
        .initialize(plan.start)
        .map_err(|fault| fault.to_string())?;
    let mut x = model.slots()[..n].to_vec();
    let mut dx = vec![0.0; n];
    let mut t = plan.start;
    let mut integrator = Integrator::new(method, n);

    let mut derivatives = || -> Result<(), String> {
        model
            .derivatives(t, &x, &mut dx)
            .map_err(|fault| fault.to_string())
    };
    let mut calls: Vec<(&'static str, usize)> = Vec::new();
    for _ in 0..WARM_UP {
        derivatives()?;
    }
    let counted = allocations(&mut || (0..COUNTED).try_for_each(|_| derivatives()))?;
    calls.push(("derivatives", counted));

    let mut evaluate_all = || model.evaluate_all(t, &x).map_err(|fault| fault.to_string());
    for _ in 0..WARM_UP {
        evaluate_all()?;
    }
    let counted = allocations(&mut || (0..COUNTED).try_for_each(|_| evaluate_all()))?;
    calls.push(("evaluate_all", counted));

    let mut watch = || model.watch(t, &x).map_err(|fault| fault.to_string());
    for _ in 0..WARM_UP {
        watch()?;
    }
    let counted = allocations(&mut || (0..COUNTED).try_for_each(|_| watch()))?;
    calls.push(("watch", counted));

    let mut step = || -> Result<(), String> {
        let mut system = Stepped {
            evaluator: &mut model,
        };
        integrator
            .step(&mut system, &mut t, &mut x, plan.stop)
            .map(|_| ())
            .map_err(|fault| fault.message)
    };
    for _ in 0..WARM_UP {
        step()?;
    }
    let counted = allocations(&mut || (0..COUNTED).try_for_each(|_| step()))?;
    calls.push((method.name(), counted));
    Ok(calls)
}

/// The counter counts: the oracle, which allocates as it walks, is seen allocating (so that
/// a zero above cannot come from a counter that is not installed).
fn the_counter_counts() -> Result<(), String> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(MODELS[0]);
    let analysis = front::analyze(&DiskLoader, &[RootSource::Path(path)]);
    let id = analysis
        .program
        .studies
        .iter()
        .position(|study| study.kind == StudyKind::Sim)
        .ok_or("no sim")?;
    let elaborated = elaborate(&analysis.program, &analysis.checked, StudyId(id as u32))
        .map_err(|_| "does not elaborate".to_string())?;
    let mut oracle = blk::eval::tree(&elaborated.model);
    oracle
        .initialize(elaborated.plan.start)
        .map_err(|fault| fault.to_string())?;
    let x = oracle.slots()[..oracle.state_count()].to_vec();
    let counted = allocations(&mut || {
        oracle
            .evaluate_all(elaborated.plan.start, &x)
            .map_err(|fault| fault.to_string())
    })?;
    println!("the oracle's evaluate_all, for comparison: {counted} allocations");
    if counted == 0 {
        return Err("the counting allocator saw nothing: is it installed?".to_string());
    }
    Ok(())
}

fn main() -> ExitCode {
    let mut failures = Vec::new();
    if let Err(error) = the_counter_counts() {
        failures.push(error);
    }
    for model in MODELS {
        match measure(model) {
            Ok(calls) => {
                for (call, count) in calls {
                    println!("{model}: {COUNTED} × {call} after warm-up: {count} allocations");
                    if count != 0 {
                        failures.push(format!("{model}: {call} allocated {count} times"));
                    }
                }
            }
            Err(error) => failures.push(format!("{model}: {error}")),
        }
    }
    if failures.is_empty() {
        println!("alloc: {} models, no allocation per step", MODELS.len());
        ExitCode::SUCCESS
    } else {
        eprintln!("alloc: {}", failures.join("\n       "));
        ExitCode::FAILURE
    }
}
