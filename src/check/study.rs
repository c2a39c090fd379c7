//! Checking `sim` and `dispersion` items: settings, solver, signal paths, perturbations.

use super::infer::{BlockChecker, BlockTypes, Context, Situation, StudyScope, substitute};
use super::types::{Shape, Ty, read_unit, show_ty};
use crate::base::suggest::closest;
use crate::base::{Code, Diagnostic, Span};
use crate::resolve::hir;
use crate::syntax::ast;
use crate::units::{Dimension, UnitTerm};

const SIM_SETTINGS: &[&str] = &["model", "solver", "start", "stop", "seed"];
const DISPERSION_SETTINGS: &[&str] = &["sim", "runs", "seed"];
const SOLVERS: &[(&str, &[&str])] = &[
    ("euler", &["dt"]),
    ("heun", &["dt"]),
    ("rk4", &["dt"]),
    ("dopri5", &["rtol", "atol", "dt_max", "dt0"]),
    ("radau", &["rtol", "atol", "dt_max", "dt0"]),
];

/// Check one study.
pub fn check_study(
    cx: Context,
    block_types: &[BlockTypes],
    study: &hir::Study,
    diagnostics: &mut Vec<Diagnostic>,
) {
    let program = cx.program;
    let mut checker = BlockChecker::new(cx, None, diagnostics);
    let allowed = match study.kind {
        ast::StudyKind::Sim => SIM_SETTINGS,
        ast::StudyKind::Dispersion => DISPERSION_SETTINGS,
    };
    let mut seen: Vec<(String, Span)> = Vec::new();
    let mut varied: Vec<(String, Span)> = Vec::new();
    let mut columns: Vec<(String, Span)> = Vec::new();
    // The model first: paths are typed against it.
    for stmt in &study.stmts {
        if let hir::StudyStmt::Setting { key, value, .. } = stmt
            && key.name == "model"
            && let hir::ExprKind::Model(instance) = &value.kind
        {
            let root_units = check_model(&mut checker, instance);
            checker.study = Some(StudyScope {
                block_types,
                root_units,
            });
        }
    }
    if study.kind == ast::StudyKind::Dispersion {
        // The sim's model gives the paths their types.
        let sim = study.stmts.iter().find_map(|stmt| match stmt {
            hir::StudyStmt::Setting { key, value, .. } if key.name == "sim" => match value.kind {
                hir::ExprKind::Study(id) => Some(id),
                _ => None,
            },
            _ => None,
        });
        if let Some(sim) = sim.and_then(|id| program.studies.get(id.index())) {
            let mut sink = Vec::new();
            let mut sim_checker = BlockChecker::new(cx, None, &mut sink);
            for stmt in &sim.stmts {
                if let hir::StudyStmt::Setting { key, value, .. } = stmt
                    && let (true, hir::ExprKind::Model(instance)) =
                        (key.name == "model", &value.kind)
                {
                    let root_units = check_model(&mut sim_checker, instance);
                    let root_units = root_units
                        .iter()
                        .map(|unit| sim_checker.solver.resolve(unit))
                        .collect();
                    checker.study = Some(StudyScope {
                        block_types,
                        root_units,
                    });
                }
            }
        }
    }
    for stmt in &study.stmts {
        match stmt {
            hir::StudyStmt::Setting { key, value, .. } => {
                if let Some((_, previous)) = seen.iter().find(|(name, _)| *name == key.name) {
                    let previous = *previous;
                    checker.diagnostics.push(
                        Diagnostic::new(
                            Code::SettingTwice,
                            format!("`{}` is set twice", key.name),
                            key.span,
                            "set again here",
                        )
                        .with_label(previous, "first set here"),
                    );
                    continue;
                }
                seen.push((key.name.clone(), key.span));
                if !allowed.contains(&key.name.as_str()) {
                    unknown_setting(&mut checker, key, allowed, study.kind);
                    continue;
                }
                setting(&mut checker, study.kind, key, value);
            }
            hir::StudyStmt::When { key, cond, .. } => {
                if key.name != "stop" || study.kind != ast::StudyKind::Sim {
                    checker.diagnostics.push(
                        Diagnostic::new(
                            Code::UnknownSetting,
                            format!("unknown statement `{} when`", key.name),
                            key.span,
                            "not known here",
                        )
                        .with_help("a sim may stop on a condition: `stop when model.h < 0 m`"),
                    );
                    continue;
                }
                if let Some(ty) = checker.infer(cond)
                    && ty.shape != Shape::Bool
                {
                    checker.diagnostics.push(
                        Diagnostic::new(
                            Code::NotBool,
                            "`stop when` needs a condition",
                            cond.span,
                            "not a boolean",
                        )
                        .with_help("compare: `model.h < 0 m`"),
                    );
                }
            }
            hir::StudyStmt::Directive {
                key,
                entries,
                every,
                span,
            } => {
                let expected = match study.kind {
                    ast::StudyKind::Sim => "log",
                    ast::StudyKind::Dispersion => "record",
                };
                if key.name != expected {
                    let mut diagnostic = Diagnostic::new(
                        Code::UnknownSetting,
                        format!("unknown statement `{}`", key.name),
                        key.span,
                        "not known here",
                    )
                    .with_help(format!(
                        "a {} lists signals with `{expected} a, b, …`",
                        if study.kind == ast::StudyKind::Sim {
                            "sim"
                        } else {
                            "dispersion"
                        }
                    ));
                    if key.name == "log" || key.name == "record" {
                        diagnostic = diagnostic.with_note(
                            "`log` belongs in a sim, `record` in a dispersion".to_string(),
                        );
                    }
                    checker.diagnostics.push(diagnostic);
                    continue;
                }
                for entry in entries {
                    log_entry(&mut checker, entry);
                    let name = match (&entry.alias, &entry.path.kind) {
                        (Some(alias), _) => Some(alias.name.clone()),
                        (None, hir::ExprKind::Path(path)) => Some(path.text.clone()),
                        _ => None,
                    };
                    if let Some(name) = name {
                        if let Some((_, previous)) =
                            columns.iter().find(|(column, _)| *column == name)
                        {
                            let previous = *previous;
                            checker.diagnostics.push(
                                Diagnostic::new(
                                    Code::SettingTwice,
                                    format!("column `{name}` is logged twice"),
                                    entry.span,
                                    "logged again here",
                                )
                                .with_label(previous, "first logged here")
                                .with_help("give one of them another name with `as`"),
                            );
                        } else {
                            columns.push((name, entry.span));
                        }
                    }
                }
                if let Some(every) = every {
                    if study.kind == ast::StudyKind::Dispersion {
                        checker.diagnostics.push(Diagnostic::new(
                            Code::UnknownSetting,
                            "`record` takes no `every`",
                            every.span,
                            "values are recorded once, at the end of each run",
                        ));
                    } else {
                        time_value(&mut checker, every, "every");
                        if checker
                            .const_value(every)
                            .and_then(|value| value.scalar())
                            .is_some_and(|every| every <= 0.0)
                        {
                            checker.diagnostics.push(Diagnostic::new(
                                Code::InvalidArgument,
                                "`every` must be a positive time",
                                every.span,
                                "not positive",
                            ));
                        }
                    }
                }
                let _ = span;
            }
            hir::StudyStmt::Vary {
                key, target, dist, ..
            } => {
                if key.name != "vary" || study.kind != ast::StudyKind::Dispersion {
                    checker.diagnostics.push(
                        Diagnostic::new(Code::UnknownSetting, format!("unknown statement `{} … ~ …`", key.name), key.span, "not known here")
                            .with_help("a dispersion perturbs params with `vary model.param ~ normal(mean, sd)`"),
                    );
                    continue;
                }
                if let hir::ExprKind::Path(path) = &target.kind {
                    if let Some((_, previous)) = varied.iter().find(|(text, _)| *text == path.text)
                    {
                        let previous = *previous;
                        checker.diagnostics.push(
                            Diagnostic::new(
                                Code::SettingTwice,
                                format!("`{}` is varied twice", path.text),
                                target.span,
                                "varied again here",
                            )
                            .with_label(previous, "first varied here"),
                        );
                        continue;
                    }
                    varied.push((path.text.clone(), target.span));
                }
                vary(&mut checker, target, dist);
            }
        }
    }
    // Times that cannot describe a run.
    let time_of = |checker: &BlockChecker, key: &str| {
        study.stmts.iter().find_map(|stmt| match stmt {
            hir::StudyStmt::Setting {
                key: found, value, ..
            } if found.name == key => checker
                .const_value(value)
                .and_then(|value| value.scalar())
                .map(|time| (time, value.span)),
            _ => None,
        })
    };
    if let (Some((start, _)), Some((stop, stop_span))) =
        (time_of(&checker, "start"), time_of(&checker, "stop"))
        && stop <= start
    {
        checker.diagnostics.push(Diagnostic::new(
            Code::InvalidArgument,
            format!("the sim stops at {stop} s, before it starts at {start} s"),
            stop_span,
            "not after the start",
        ));
    }
    // A sim without `start` starts at 0 s (elaboration's default): a stop at or before
    // that would be a run of no steps.
    if study.kind == ast::StudyKind::Sim
        && seen_start(study).is_none()
        && let Some((stop, stop_span)) = time_of(&checker, "stop")
        && stop <= 0.0
    {
        checker.diagnostics.push(
            Diagnostic::new(
                Code::InvalidArgument,
                format!("the sim stops at {stop} s, not after its start at 0 s"),
                stop_span,
                "not after the start",
            )
            .with_help(
                "a sim without `start` starts at 0 s: give a later `stop`, or a `start` before it",
            ),
        );
    }
    let required: &[&str] = match study.kind {
        ast::StudyKind::Sim => &["model", "solver", "stop"],
        ast::StudyKind::Dispersion => &["sim", "runs"],
    };
    for name in required {
        if !seen.iter().any(|(key, _)| key == name) {
            checker.diagnostics.push(
                Diagnostic::new(
                    Code::MissingSetting,
                    format!("`{}` has no `{name}`", study.name.name),
                    study.name.span,
                    format!("missing `{name} = …`"),
                )
                .with_help(match *name {
                    "model" => "add `model = Block(…)`",
                    "solver" => "add e.g. `solver = rk4(dt = 1 ms)`",
                    "stop" => "add the end time, e.g. `stop = 60 s`",
                    "sim" => "add `sim = name_of_a_sim`",
                    _ => "add `runs = 1000`",
                }),
            );
        }
    }
}

/// The `start` setting of a study, if it has one (folding or not).
fn seen_start(study: &hir::Study) -> Option<&hir::Expr> {
    study.stmts.iter().find_map(|stmt| match stmt {
        hir::StudyStmt::Setting { key, value, .. } if key.name == "start" => Some(value),
        _ => None,
    })
}

/// Check the model instantiation; returns the units of its unit parameters.
fn check_model(checker: &mut BlockChecker, instance: &hir::Instance) -> Vec<UnitTerm> {
    let vars = checker.fresh_instance_vars(instance);
    let Some(block_id) = instance.block else {
        return Vec::new();
    };
    let block = checker.cx.program.block(block_id);
    for arg in &instance.args {
        let Some(target) = arg.target else { continue };
        let Some(declared) = checker.cx.signatures[block_id.index()]
            .declared
            .get(target.index())
            .cloned()
            .flatten()
        else {
            continue;
        };
        let Some(unit) = substitute(&declared.unit, &vars) else {
            continue;
        };
        let expected = declared.with_unit(unit);
        if let Some(found) = checker.infer(&arg.value) {
            checker.expect_ty(
                &found,
                arg.value.span,
                &expected,
                Some(block.local(target).name.span),
                Situation::Argument(&arg.name.name),
            );
        }
        if !super::constant::is_constant(checker.cx.program, block, &arg.value) {
            checker.diagnostics.push(Diagnostic::new(
                Code::NotConstant,
                "a model argument must be constant",
                arg.value.span,
                "not constant",
            ));
        }
        checker.check_finite(&arg.value);
    }
    // The model's own inputs have nothing outside to drive them but arguments and defaults.
    for (id, local) in block.locals_of(hir::LocalKind::Input) {
        let given = instance.args.iter().any(|arg| arg.target == Some(id));
        if !given && local.value.is_none() {
            checker.diagnostics.push(
                Diagnostic::new(
                    Code::UndrivenInput,
                    format!("input `{}` of the model is not driven", local.name.name),
                    instance.span,
                    format!("`{}` needs a value", local.name.name),
                )
                .with_label(local.name.span, "declared here without a default")
                .with_help(format!(
                    "give it in the instantiation: `{}({} = …)`",
                    block.name.name, local.name.name
                )),
            );
        }
    }
    vars.into_iter().map(UnitTerm::var).collect()
}

fn unknown_setting(
    checker: &mut BlockChecker,
    key: &ast::Ident,
    allowed: &[&str],
    kind: ast::StudyKind,
) {
    let mut diagnostic = Diagnostic::new(
        Code::UnknownSetting,
        format!("unknown setting `{}`", key.name),
        key.span,
        "not a setting",
    );
    diagnostic = match closest(&key.name, allowed.iter().copied()) {
        Some(close) => diagnostic.with_help(format!("did you mean `{close}`?")),
        None => diagnostic.with_help(format!(
            "a {} takes: {}",
            if kind == ast::StudyKind::Sim {
                "sim"
            } else {
                "dispersion"
            },
            allowed.join(", ")
        )),
    };
    checker.diagnostics.push(diagnostic);
}

fn setting(checker: &mut BlockChecker, kind: ast::StudyKind, key: &ast::Ident, value: &hir::Expr) {
    match (kind, key.name.as_str()) {
        (_, "model") => {}
        (_, "solver") => solver(checker, value),
        (_, "start" | "stop") => time_value(checker, value, &key.name),
        (_, "seed" | "runs") => {
            let number = checker.const_value(value).and_then(|value| value.scalar());
            match number {
                Some(n)
                    if n.fract() == 0.0
                        && (0.0..=9.007_199_254_740_992e15).contains(&n)
                        && (key.name == "seed" || n >= 1.0) => {}
                _ => checker.diagnostics.push(
                    Diagnostic::new(
                        Code::InvalidArgument,
                        format!("`{}` must be a constant whole number", key.name),
                        value.span,
                        "not a whole number",
                    )
                    .with_help(if key.name == "runs" {
                        "e.g. `runs = 1000`"
                    } else {
                        "e.g. `seed = 42`"
                    }),
                ),
            }
        }
        _ => {}
    }
}

/// A setting that must be a constant time, by name.
fn time_value(checker: &mut BlockChecker, value: &hir::Expr, name: &str) {
    let situation = Situation::Setting(name);
    let Some(ty) = checker.infer(value) else {
        return;
    };
    let seconds = Ty::scalar(UnitTerm::known(Dimension::TIME));
    checker.expect_ty(&ty, value.span, &seconds, None, situation);
    if checker.const_value(value).is_none() {
        checker.diagnostics.push(Diagnostic::new(
            Code::NotConstant,
            format!("{} must be a constant time", situation.subject()),
            value.span,
            "not constant",
        ));
    }
    checker.check_finite(value);
}

fn solver(checker: &mut BlockChecker, value: &hir::Expr) {
    let hir::ExprKind::Apply { name, args } = &value.kind else {
        if !matches!(value.kind, hir::ExprKind::Error) {
            checker.diagnostics.push(Diagnostic::new(
                Code::UnknownSolver,
                "a solver is a call such as `rk4(dt = 1 ms)`",
                value.span,
                "not a solver",
            ));
        }
        return;
    };
    let Some((_, params)) = SOLVERS.iter().find(|(solver, _)| *solver == name.name) else {
        let mut diagnostic = Diagnostic::new(
            Code::UnknownSolver,
            format!("unknown solver `{}`", name.name),
            name.span,
            "not a solver",
        );
        diagnostic = match closest(&name.name, SOLVERS.iter().map(|(solver, _)| *solver)) {
            Some(close) => diagnostic.with_help(format!("did you mean `{close}`?")),
            None => diagnostic.with_help(
                "solvers: euler(dt), heun(dt), rk4(dt), dopri5(rtol, atol), radau(rtol, atol)",
            ),
        };
        checker.diagnostics.push(diagnostic);
        return;
    };
    let fixed_step = params.contains(&"dt");
    if fixed_step
        && !args
            .iter()
            .any(|(arg, _)| arg.as_ref().is_some_and(|arg| arg.name == "dt"))
    {
        checker.diagnostics.push(
            Diagnostic::new(
                Code::MissingSetting,
                format!("`{}` needs a step", name.name),
                value.span,
                "no `dt`",
            )
            .with_help(format!("write `{}(dt = 1 ms)`", name.name)),
        );
    }
    for (arg_name, arg_value) in args {
        let Some(arg_name) = arg_name else {
            checker.diagnostics.push(
                Diagnostic::new(
                    Code::InvalidArgument,
                    "solver arguments must be named",
                    arg_value.span,
                    "unnamed",
                )
                .with_help(format!("`{}` takes: {}", name.name, params.join(", "))),
            );
            continue;
        };
        if !params.contains(&arg_name.name.as_str()) {
            let mut diagnostic = Diagnostic::new(
                Code::InvalidArgument,
                format!("`{}` takes no `{}`", name.name, arg_name.name),
                arg_name.span,
                "unknown argument",
            );
            diagnostic = diagnostic.with_help(format!("it takes: {}", params.join(", ")));
            checker.diagnostics.push(diagnostic);
            continue;
        }
        let is_time = matches!(arg_name.name.as_str(), "dt" | "dt_max" | "dt0");
        let expected = if is_time {
            Ty::scalar(UnitTerm::known(Dimension::TIME))
        } else {
            Ty::number()
        };
        if let Some(found) = checker.infer(arg_value) {
            checker.expect_ty(
                &found,
                arg_value.span,
                &expected,
                None,
                Situation::Setting(&arg_name.name),
            );
        }
        match checker
            .const_value(arg_value)
            .and_then(|value| value.scalar())
        {
            Some(value) if value > 0.0 && value.is_finite() => {}
            Some(_) => checker.diagnostics.push(Diagnostic::new(
                Code::InvalidArgument,
                format!("`{}` must be positive", arg_name.name),
                arg_value.span,
                "not positive",
            )),
            None => checker.diagnostics.push(Diagnostic::new(
                Code::NotConstant,
                format!("`{}` must be constant", arg_name.name),
                arg_value.span,
                "not constant",
            )),
        }
    }
}

fn log_entry(checker: &mut BlockChecker, entry: &hir::LogEntry) {
    if !matches!(
        entry.path.kind,
        hir::ExprKind::Path(_) | hir::ExprKind::Error
    ) {
        checker.diagnostics.push(
            Diagnostic::new(
                Code::InvalidPath,
                "only signals of the model can be logged",
                entry.path.span,
                "not a signal path",
            )
            .with_help("write a path from the model: `model.pos`, `model.body.vel`"),
        );
        return;
    }
    let Some(ty) = checker.infer(&entry.path) else {
        return;
    };
    if let Some(unit) = &entry.unit {
        let mut sink = Vec::new();
        let Some(read) = read_unit(unit, &[], &mut sink) else {
            checker.diagnostics.extend(sink);
            return;
        };
        checker.expect_unit(
            &read.unit,
            unit.span,
            &ty.unit,
            Some(entry.path.span),
            Situation::ColumnUnit,
        );
    }
}

/// Bounds a distribution's constant arguments must respect: `uniform(low, high)` with
/// low ≤ high, `normal(mean, sd)` with sd ≥ 0 (scalars only; vectors are element-wise
/// and not compared here).
fn distribution_bounds(
    checker: &mut BlockChecker,
    name: &str,
    args: &[(Option<crate::syntax::ast::Ident>, hir::Expr)],
    span: Span,
) {
    let scalar = |checker: &BlockChecker, index: usize| {
        args.get(index)
            .and_then(|(_, value)| checker.const_value(value))
            .and_then(|value| value.scalar())
    };
    match name {
        "uniform" => {
            if let (Some(low), Some(high)) = (scalar(checker, 0), scalar(checker, 1))
                && low > high
            {
                checker.diagnostics.push(
                    Diagnostic::new(
                        Code::InvalidArgument,
                        "`uniform(low, high)` has low above high",
                        span,
                        "empty interval",
                    )
                    .with_help("swap the bounds"),
                );
            }
        }
        "normal" => {
            if let Some(sd) = scalar(checker, 1)
                && sd < 0.0
            {
                checker.diagnostics.push(Diagnostic::new(
                    Code::InvalidArgument,
                    "`normal(mean, sd)` has a negative standard deviation",
                    span,
                    "negative sd",
                ));
            }
        }
        _ => {}
    }
}

fn vary(checker: &mut BlockChecker, target: &hir::Expr, dist: &hir::Expr) {
    let hir::ExprKind::Path(path) = &target.kind else {
        if !matches!(target.kind, hir::ExprKind::Error) {
            checker.diagnostics.push(Diagnostic::new(
                Code::InvalidPath,
                "`vary` perturbs a param of the model",
                target.span,
                "not a param path",
            ));
        }
        return;
    };
    let is_param = path.signal.is_some_and(|(block, local)| {
        checker.cx.program.block(block).local(local).kind == hir::LocalKind::Param
    }) && path.components.is_empty();
    if !is_param {
        checker.diagnostics.push(
            Diagnostic::new(
                Code::InvalidPath,
                format!("`{}` is not a param", path.text),
                target.span,
                "not a param",
            )
            .with_help("only params can be perturbed; make the value a `param` of its block"),
        );
        return;
    }
    let Some(ty) = checker.infer(target) else {
        return;
    };
    let hir::ExprKind::Apply { name, args } = &dist.kind else {
        checker.diagnostics.push(Diagnostic::new(
            Code::UnknownDistribution,
            "a perturbation is `normal(…)`, `uniform(…)` or `list(…)`",
            dist.span,
            "not a distribution",
        ));
        return;
    };
    let expected = match name.name.as_str() {
        "normal" | "uniform" => 2,
        "list" => 1,
        other => {
            let mut diagnostic = Diagnostic::new(
                Code::UnknownDistribution,
                format!("unknown distribution `{other}`"),
                name.span,
                "not a distribution",
            );
            diagnostic = match closest(other, ["normal", "uniform", "list"]) {
                Some(close) => diagnostic.with_help(format!("did you mean `{close}`?")),
                None => diagnostic.with_help(
                    "distributions: normal(mean, sd), uniform(low, high), list([v1, v2, …])",
                ),
            };
            checker.diagnostics.push(diagnostic);
            return;
        }
    };
    if args.len() != expected {
        checker.diagnostics.push(
            Diagnostic::new(
                Code::ArgumentCount,
                format!("`{}` takes {expected} argument(s)", name.name),
                dist.span,
                "wrong number of arguments",
            )
            .with_help("normal(mean, sd), uniform(low, high), list([v1, v2, …])"),
        );
        return;
    }
    distribution_bounds(checker, &name.name, args, dist.span);
    for (_, value) in args {
        let Some(found) = checker.infer(value) else {
            continue;
        };
        let want = if name.name == "list" {
            match ty.shape {
                Shape::Scalar => Ty {
                    shape: found.shape,
                    unit: ty.unit.clone(),
                },
                _ => ty.clone(),
            }
        } else {
            ty.clone()
        };
        if name.name == "list" && !matches!(found.shape, Shape::Vector(_)) {
            let names = checker.namer();
            checker.diagnostics.push(Diagnostic::new(
                Code::TypeMismatch,
                format!(
                    "`list` takes a vector of values, found {}",
                    show_ty(&found, &names)
                ),
                value.span,
                "not a vector",
            ));
            continue;
        }
        checker.expect_ty(
            &found,
            value.span,
            &want,
            Some(target.span),
            Situation::Distribution(&name.name),
        );
        if checker.const_value(value).is_none() {
            checker.diagnostics.push(Diagnostic::new(
                Code::NotConstant,
                "distribution arguments must be constant",
                value.span,
                "not constant",
            ));
        }
        checker.check_finite(value);
    }
}
