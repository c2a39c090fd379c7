//! Dispersions: a checked `dispersion` in, a [`DispersionPlan`] out — the sim it repeats,
//! how many runs, the seed, each perturbation's distribution in SI, and what to record —
//! and, per run, the realized param values as [`Overrides`].
//!
//! Run `i` draws from one `ChaCha8Rng` seeded with the dispersion's seed on stream `i`
//! (docs/design.md §10), perturbations in declaration order, elements in slot order: the draws of
//! a run depend on the seed and the run index only, never on threads, shards or machines.
//! This module does not run anything.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution as _, StandardNormal};

use super::lower::param_units;
use super::plan::{Overrides, param_key};
use crate::base::{Code, Diagnostic};
use crate::check::Checked;
use crate::check::consteval::{self, ConstEnv, Value};
use crate::resolve::hir;
use crate::syntax::ast;

/// How one param is perturbed, values in SI, one per slot of the param.
#[derive(Clone, Debug, PartialEq)]
pub enum Distribution {
    /// `normal(mean, sd)`, element-wise.
    Normal {
        /// Means.
        mean: Vec<f64>,
        /// Standard deviations (non-negative).
        sd: Vec<f64>,
    },
    /// `uniform(low, high)`, element-wise, on [low, high).
    Uniform {
        /// Lower bounds.
        low: Vec<f64>,
        /// Upper bounds.
        high: Vec<f64>,
    },
    /// `list([v1, v2, …])`: run i takes the i-th value (as the BOOM `.DIS` files list them).
    List {
        /// The values, `width` slots each, run after run.
        values: Vec<f64>,
        /// Slots per value.
        width: usize,
    },
}

/// One `vary` statement.
#[derive(Clone, Debug, PartialEq)]
pub struct Perturbation {
    /// The path as written (`model.level`), the column name.
    pub name: String,
    /// The param's instance path, the [`Overrides`] key.
    pub key: String,
    /// The unit text of the column (SI, as log columns show it).
    pub unit: String,
    /// The distribution.
    pub distribution: Distribution,
}

impl Perturbation {
    /// Slots of the param.
    pub fn width(&self) -> usize {
        match &self.distribution {
            Distribution::Normal { mean, .. } => mean.len(),
            Distribution::Uniform { low, .. } => low.len(),
            Distribution::List { width, .. } => *width,
        }
    }
}

/// A dispersion, ready to run.
#[derive(Clone, Debug)]
pub struct DispersionPlan {
    /// The dispersion's name.
    pub name: String,
    /// The sim it repeats.
    pub sim: hir::StudyId,
    /// Number of runs.
    pub runs: u64,
    /// Seed; run i draws from stream i.
    pub seed: u64,
    /// The perturbations, in declaration order.
    pub perturbations: Vec<Perturbation>,
    /// What to record at the end of each run.
    pub records: Vec<hir::LogEntry>,
}

impl DispersionPlan {
    /// The realized values of run `run`: one vector per perturbation.
    pub fn realize(&self, run: u64) -> Vec<Vec<f64>> {
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        rng.set_stream(run);
        self.perturbations
            .iter()
            .map(|p| match &p.distribution {
                Distribution::Normal { mean, sd } => mean
                    .iter()
                    .zip(sd)
                    .map(|(mean, sd)| {
                        let z: f64 = StandardNormal.sample(&mut rng);
                        mean + sd * z
                    })
                    .collect(),
                Distribution::Uniform { low, high } => low
                    .iter()
                    .zip(high)
                    .map(|(low, high)| {
                        let u: f64 = rng.random();
                        low + (high - low) * u
                    })
                    .collect(),
                Distribution::List { values, width } => {
                    let count = (values.len() / (*width).max(1)) as u64;
                    let index = if count == 0 { 0 } else { run % count } as usize;
                    values
                        .get(index * width..(index + 1) * width)
                        .map(<[f64]>::to_vec)
                        .unwrap_or_default()
                }
            })
            .collect()
    }

    /// The overrides of run `run`, and its realized values flattened in column order.
    pub fn overrides(&self, run: u64) -> (Overrides, Vec<f64>) {
        let mut overrides = Overrides::new();
        let mut flat = Vec::new();
        for (p, values) in self.perturbations.iter().zip(self.realize(run)) {
            flat.extend_from_slice(&values);
            overrides.insert(p.key.clone(), values);
        }
        (overrides, flat)
    }

    /// Column names of the realized values: one per slot (`model.v0.x` for vectors).
    pub fn columns(&self) -> Vec<(String, String)> {
        let mut columns = Vec::new();
        for p in &self.perturbations {
            let width = p.width();
            if width == 1 {
                columns.push((p.name.clone(), p.unit.clone()));
            } else {
                let suffixes = ["x", "y", "z", "w"];
                for k in 0..width {
                    let name = match (width <= 4).then(|| suffixes.get(k)).flatten() {
                        Some(suffix) => format!("{}.{suffix}", p.name),
                        None => format!("{}[{}]", p.name, k + 1),
                    };
                    columns.push((name, p.unit.clone()));
                }
            }
        }
        columns
    }
}

/// The plan of a checked dispersion.
pub fn dispersion(
    program: &hir::Program,
    checked: &Checked,
    id: hir::StudyId,
) -> Result<DispersionPlan, Vec<Diagnostic>> {
    let study = &program.studies[id.index()];
    let env = ConstEnv {
        program,
        block: None,
        locals: None,
    };
    let fail =
        |message: String, span| vec![Diagnostic::new(Code::MissingSetting, message, span, "here")];
    if study.kind != ast::StudyKind::Dispersion {
        return Err(fail(
            format!("`{}` is not a dispersion", study.name.name),
            study.name.span,
        ));
    }
    let mut sim = None;
    let mut runs = None;
    let mut seed = 0;
    let mut varies = Vec::new();
    let mut records = Vec::new();
    for stmt in &study.stmts {
        match stmt {
            hir::StudyStmt::Setting { key, value, .. } => match key.name.as_str() {
                "sim" => {
                    if let hir::ExprKind::Study(sim_id) = value.kind {
                        sim = Some(sim_id);
                    }
                }
                "runs" => {
                    runs = consteval::eval(value, env)
                        .and_then(|v| v.scalar())
                        .map(|v| v as u64)
                }
                "seed" => {
                    seed = consteval::eval(value, env)
                        .and_then(|v| v.scalar())
                        .map(|v| v as u64)
                        .unwrap_or(0)
                }
                _ => {}
            },
            hir::StudyStmt::Directive { key, entries, .. } if key.name == "record" => {
                records.extend(entries.iter().cloned())
            }
            hir::StudyStmt::Vary { target, dist, .. } => varies.push((target, dist)),
            _ => {}
        }
    }
    let Some(sim) = sim else {
        return Err(fail(
            format!("`{}` names no sim", study.name.name),
            study.name.span,
        ));
    };
    let Some(runs) = runs else {
        return Err(fail(
            format!("`{}` has no `runs`", study.name.name),
            study.name.span,
        ));
    };
    let paths: Vec<_> = varies
        .iter()
        .filter_map(|(target, _)| match &target.kind {
            hir::ExprKind::Path(path) => Some(path),
            _ => None,
        })
        .collect();
    let units = param_units(program, checked, sim, &paths);
    let mut perturbations = Vec::new();
    let mut diagnostics = Vec::new();
    for ((target, dist), unit) in varies.iter().zip(units) {
        let hir::ExprKind::Path(path) = &target.kind else {
            continue;
        };
        let Some(key) = param_key(program, path) else {
            diagnostics.push(Diagnostic::new(
                Code::InvalidPath,
                format!("`{}` is not a param of the model", path.text),
                target.span,
                "not a param",
            ));
            continue;
        };
        let hir::ExprKind::Apply { name, args } = &dist.kind else {
            continue;
        };
        let values: Vec<Vec<f64>> = args
            .iter()
            .filter_map(|(_, value)| constant_numbers(value, env))
            .collect();
        let distribution = match (name.name.as_str(), values.as_slice()) {
            ("normal", [mean, sd]) if mean.len() == sd.len() => Distribution::Normal {
                mean: mean.clone(),
                sd: sd.clone(),
            },
            ("uniform", [low, high]) if low.len() == high.len() => Distribution::Uniform {
                low: low.clone(),
                high: high.clone(),
            },
            ("list", [values]) => {
                let declared = path
                    .signal
                    .and_then(|(block, local)| {
                        checked
                            .block_types
                            .get(block.index())?
                            .locals
                            .get(local.index())?
                            .as_ref()
                    })
                    .map_or(1, |ty| ty.shape.slot_count());
                // An unsized param (`vec<1>`, `mat<1>`: no declared count) takes what each
                // run is given: the values shared evenly among the runs.
                let width = match declared {
                    0 if runs > 0 && (values.len() as u64).is_multiple_of(runs) => {
                        (values.len() as u64 / runs) as usize
                    }
                    declared => declared,
                }
                .max(1);
                if ((values.len() / width) as u64) < runs {
                    diagnostics.push(
                        Diagnostic::new(
                            Code::InvalidArgument,
                            format!(
                                "the list has {} values for {runs} runs",
                                values.len() / width
                            ),
                            dist.span,
                            "too few values",
                        )
                        .with_help("give one value per run, or lower `runs`"),
                    );
                    continue;
                }
                Distribution::List {
                    values: values.clone(),
                    width,
                }
            }
            _ => {
                // Not silently dropped: a `--set` or `vary` that does nothing is worse
                // than one that is refused.
                diagnostics.push(
                    Diagnostic::new(
                        Code::InvalidArgument,
                        format!(
                            "the arguments of `{}` for `{}` are not numbers of matching sizes",
                            name.name, path.text
                        ),
                        dist.span,
                        "not usable values",
                    )
                    .with_help(
                        "give constant numbers: normal(mean, sd), uniform(low, high), list(values)",
                    ),
                );
                continue;
            }
        };
        perturbations.push(Perturbation {
            name: path.text.clone(),
            key,
            unit,
            distribution,
        });
    }
    if !diagnostics.is_empty() {
        return Err(diagnostics);
    }
    Ok(DispersionPlan {
        name: study.name.name.clone(),
        sim,
        runs,
        seed,
        perturbations,
        records,
    })
}

/// A distribution argument's numbers: a constant scalar or vector, or a matrix literal of
/// constants, row after row (the constant evaluator keeps matrices to the checker).
fn constant_numbers(value: &hir::Expr, env: ConstEnv) -> Option<Vec<f64>> {
    if let hir::ExprKind::Matrix(rows) = &value.kind {
        let columns = rows.first().map_or(0, Vec::len);
        let mut numbers = Vec::with_capacity(rows.len() * columns);
        for row in rows {
            if row.len() != columns {
                return None;
            }
            for element in row {
                match consteval::eval(element, env)? {
                    Value::Scalar(x) => numbers.push(x),
                    _ => return None,
                }
            }
        }
        return Some(numbers);
    }
    match consteval::eval(value, env)? {
        Value::Scalar(x) => Some(vec![x]),
        Value::Vector(values) => Some(values),
        Value::Bool(_) => None,
    }
}
