//! Unit expressions with unit variables, and unification over them.
//!
//! A [`UnitTerm`] is a dimension times a product of unit variables raised to
//! rational powers: an element of the free abelian group (a vector space over
//! the rationals) spanned by the seven base dimensions and the variables.
//! Equating two terms is one linear equation on exponent vectors;
//! [`UnitSolver`] keeps the system in reduced form by incremental Gaussian
//! elimination with exact rationals. Scales are not part of terms: values
//! are stored in SI, so only dimensions are unified.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt;

use super::dimension::{Dimension, write_factors};
use super::rational::Rational;

/// A unit variable, e.g. the `U` of `block Lag<U>` or an unknown introduced
/// for one instance. Created by [`UnitSolver::fresh`] or [`UnitSolver::rigid`].
#[derive(Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Debug)]
pub struct UnitVar(pub u32);

/// `dim * product of var^exponent`.
///
/// Invariant (kept by every constructor and method here): `vars` is sorted by
/// variable, each variable appears once, and no exponent is zero. With the
/// invariant, the derived `Eq`/`Hash` are equality of units. The fields are
/// public for pattern matching; a term built by hand that breaks the
/// invariant still works with every method (they re-normalize), but compares
/// unequal to its normalized form; use [`UnitTerm::new`] to build one safely.
#[derive(Clone, PartialEq, Eq, Hash, Debug, Default)]
pub struct UnitTerm {
    /// The known part.
    pub dim: Dimension,
    /// The variable part: `(variable, exponent)`, sorted, no zero exponents.
    pub vars: Vec<(UnitVar, Rational)>,
}

/// Adds `exponent * scale` to each variable's entry in `acc`; `None` on overflow.
fn accumulate(
    acc: &mut BTreeMap<UnitVar, Rational>,
    vars: &[(UnitVar, Rational)],
    scale: Rational,
) -> Option<()> {
    for &(v, e) in vars {
        let add = e.checked_mul(&scale)?;
        let slot = acc.entry(v).or_insert(Rational::ZERO);
        *slot = slot.checked_add(&add)?;
    }
    Some(())
}

fn collect(acc: BTreeMap<UnitVar, Rational>) -> Vec<(UnitVar, Rational)> {
    acc.into_iter().filter(|(_, e)| !e.is_zero()).collect()
}

impl UnitTerm {
    /// The identity `1` (dimensionless, no variables).
    pub const ONE: Self = Self {
        dim: Dimension::NONE,
        vars: Vec::new(),
    };

    /// A term from parts in any order: duplicates are merged and zero
    /// exponents dropped. `None` if merging overflows.
    pub fn new(dim: Dimension, vars: Vec<(UnitVar, Rational)>) -> Option<Self> {
        let mut acc = BTreeMap::new();
        accumulate(&mut acc, &vars, Rational::ONE)?;
        Some(Self {
            dim,
            vars: collect(acc),
        })
    }

    /// A term with no variables.
    pub fn known(dim: Dimension) -> Self {
        Self {
            dim,
            vars: Vec::new(),
        }
    }

    /// The variable `v` to the power 1.
    pub fn var(v: UnitVar) -> Self {
        Self {
            dim: Dimension::NONE,
            vars: vec![(v, Rational::ONE)],
        }
    }

    /// `Some(dim)` if the term has no variables.
    pub fn is_known(&self) -> Option<Dimension> {
        self.vars.is_empty().then_some(self.dim)
    }

    /// The exponent of `v` in this term (zero if absent).
    pub fn exponent_of(&self, v: UnitVar) -> Rational {
        self.vars
            .iter()
            .filter(|(w, _)| *w == v)
            .fold(Rational::ZERO, |acc, (_, e)| {
                acc.checked_add(e).unwrap_or(acc)
            })
    }

    /// True if `v` appears with a nonzero exponent.
    pub fn mentions(&self, v: UnitVar) -> bool {
        !self.exponent_of(v).is_zero()
    }

    /// The product `self * other`; `None` on exponent overflow.
    pub fn checked_mul(&self, other: &Self) -> Option<Self> {
        let dim = self.dim.checked_mul(&other.dim)?;
        let mut acc = BTreeMap::new();
        accumulate(&mut acc, &self.vars, Rational::ONE)?;
        accumulate(&mut acc, &other.vars, Rational::ONE)?;
        Some(Self {
            dim,
            vars: collect(acc),
        })
    }

    /// The quotient `self / other`; `None` on exponent overflow.
    pub fn checked_div(&self, other: &Self) -> Option<Self> {
        let dim = self.dim.checked_div(&other.dim)?;
        let mut acc = BTreeMap::new();
        accumulate(&mut acc, &self.vars, Rational::ONE)?;
        accumulate(&mut acc, &other.vars, Rational::MINUS_ONE)?;
        Some(Self {
            dim,
            vars: collect(acc),
        })
    }

    /// The power `self ^ exponent` (`^0` is [`UnitTerm::ONE`]); `None` on
    /// exponent overflow.
    pub fn checked_pow(&self, exponent: Rational) -> Option<Self> {
        let dim = self.dim.checked_pow(exponent)?;
        let mut acc = BTreeMap::new();
        accumulate(&mut acc, &self.vars, exponent)?;
        Some(Self {
            dim,
            vars: collect(acc),
        })
    }

    /// A displayable form that names variables with `var_name`, in the same
    /// style as [`Dimension`]'s `Display`: variables first (in variable
    /// order), then base units; e.g. `U`, `U/s`, `U^2*m`, `m/s^2`, `1`.
    pub fn display<'a>(
        &'a self,
        var_name: &'a dyn Fn(UnitVar) -> String,
    ) -> impl fmt::Display + 'a {
        TermDisplay {
            term: self,
            var_name,
        }
    }
}

impl From<Dimension> for UnitTerm {
    fn from(dim: Dimension) -> Self {
        Self::known(dim)
    }
}

struct TermDisplay<'a> {
    term: &'a UnitTerm,
    var_name: &'a dyn Fn(UnitVar) -> String,
}

impl fmt::Display for TermDisplay<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let names: Vec<(String, Rational)> = self
            .term
            .vars
            .iter()
            .map(|&(v, e)| ((self.var_name)(v), e))
            .collect();
        let mut factors: Vec<(&str, Rational)> =
            names.iter().map(|(n, e)| (n.as_str(), *e)).collect();
        for (name, e) in self.term.dim.display_factors() {
            factors.push((name, e));
        }
        write_factors(f, &factors)
    }
}

impl fmt::Display for UnitTerm {
    /// Debug-style rendering with variables shown as `?0`, `?1`, ...; user
    /// messages should use [`UnitTerm::display`] with real names.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let name = |v: UnitVar| format!("?{}", v.0);
        write!(f, "{}", self.display(&name))
    }
}

/// Why [`UnitSolver::unify`] refused an equation.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum UnifyError {
    /// The two sides cannot be equal given what is already known. Both sides
    /// are given after substituting every solved variable (so they mention
    /// only unsolved ones), ready for a message such as "expected `m`, found
    /// `s`".
    Mismatch {
        /// The first argument of `unify`, resolved (boxed to keep
        /// `Result<(), UnifyError>` small).
        left: Box<UnitTerm>,
        /// The second argument of `unify`, resolved.
        right: Box<UnitTerm>,
    },
    /// An exponent did not fit in an `i64` rational.
    Overflow,
}

impl fmt::Display for UnifyError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Mismatch { left, right } => write!(f, "unit mismatch: `{left}` vs `{right}`"),
            Self::Overflow => f.write_str("unit exponent overflow"),
        }
    }
}

impl std::error::Error for UnifyError {}

/// Solves equations between [`UnitTerm`]s for the flexible variables.
///
/// State: the variables handed out, which of them are rigid, and a
/// substitution `v := term` for each solved variable, where every term
/// mentions only unsolved variables (the system is kept fully reduced).
///
/// Flexible variables ([`UnitSolver::fresh`]) are unknowns to be inferred.
/// Rigid variables ([`UnitSolver::rigid`]) are never solved: they stand for a
/// generic block's own parameter while its body is checked, so inside
/// `block Lag<U>`, `U` stays `U` and `U = m` is a mismatch.
///
/// Variables not created by this solver are treated as flexible.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct UnitSolver {
    next: u32,
    rigid: BTreeSet<UnitVar>,
    solved: BTreeMap<UnitVar, UnitTerm>,
}

impl UnitSolver {
    /// An empty solver.
    pub fn new() -> Self {
        Self::default()
    }

    /// A new flexible variable (an unknown to infer). Variables are numbered
    /// from 0 in creation order; after `u32::MAX` of them the last one is
    /// handed out again (no panic).
    pub fn fresh(&mut self) -> UnitVar {
        let v = UnitVar(self.next);
        self.next = self.next.saturating_add(1);
        v
    }

    /// A new rigid variable: it is never solved for, and an equation that
    /// would constrain it is a mismatch.
    pub fn rigid(&mut self) -> UnitVar {
        let v = self.fresh();
        self.rigid.insert(v);
        v
    }

    /// True if `v` was created by [`UnitSolver::rigid`].
    pub fn is_rigid(&self, v: UnitVar) -> bool {
        self.rigid.contains(&v)
    }

    /// The solution of `v` (a term over unsolved variables), if solved.
    pub fn solution(&self, v: UnitVar) -> Option<&UnitTerm> {
        self.solved.get(&v)
    }

    /// How many variables have been handed out.
    pub fn var_count(&self) -> u32 {
        self.next
    }

    /// Records `a == b`.
    ///
    /// `Ok(())` if that is consistent with everything recorded so far (it
    /// may solve one flexible variable).
    ///
    /// # Errors
    ///
    /// On error the solver is left exactly as it was, so the caller can
    /// report and go on. [`UnifyError::Mismatch`] if, after substituting the
    /// solved variables, `a / b` has no flexible variable left and is not `1`
    /// (it is a known dimension, or involves rigid variables only);
    /// [`UnifyError::Overflow`] if an exponent overflows.
    pub fn unify(&mut self, a: &UnitTerm, b: &UnitTerm) -> Result<(), UnifyError> {
        let quotient = a.checked_div(b).ok_or(UnifyError::Overflow)?;
        let residual = self.try_resolve(&quotient)?;
        let Some((v, e)) = self.pivot(&residual) else {
            if residual.vars.is_empty() && residual.dim.is_none() {
                return Ok(());
            }
            return Err(UnifyError::Mismatch {
                left: Box::new(self.resolve(a)),
                right: Box::new(self.resolve(b)),
            });
        };
        // v^e * rest = 1  =>  v = rest^(-1/e)
        let rest = UnitTerm {
            dim: residual.dim,
            vars: residual.vars.into_iter().filter(|&(w, _)| w != v).collect(),
        };
        let power = Rational::MINUS_ONE
            .checked_div(&e)
            .ok_or(UnifyError::Overflow)?;
        let value = rest.checked_pow(power).ok_or(UnifyError::Overflow)?;
        // Keep every stored solution free of `v`: compute the rewritten
        // solutions first, so that an overflow leaves the state untouched.
        let mut updates = Vec::new();
        for (&w, term) in &self.solved {
            if term.mentions(v) {
                updates.push((w, substitute(term, v, &value).ok_or(UnifyError::Overflow)?));
            }
        }
        self.solved.extend(updates);
        self.solved.insert(v, value);
        Ok(())
    }

    /// The variable to eliminate from `residual`: a flexible one, preferring
    /// an exponent of ±1 (so solutions keep integer exponents when they can),
    /// then the newest (so older, user-visible variables stay as the
    /// representatives).
    fn pivot(&self, residual: &UnitTerm) -> Option<(UnitVar, Rational)> {
        let flexible = || {
            residual
                .vars
                .iter()
                .rev()
                .filter(|(w, e)| !self.is_rigid(*w) && !e.is_zero())
        };
        let unit = |e: &Rational| *e == Rational::ONE || *e == Rational::MINUS_ONE;
        flexible()
            .find(|(_, e)| unit(e))
            .or_else(|| flexible().next())
            .copied()
    }

    /// `t` with every solved variable substituted.
    ///
    /// # Errors
    ///
    /// [`UnifyError::Overflow`] if an exponent overflows.
    pub fn try_resolve(&self, t: &UnitTerm) -> Result<UnitTerm, UnifyError> {
        let mut out = UnitTerm::known(t.dim);
        for &(v, e) in &t.vars {
            let factor = match self.solved.get(&v) {
                Some(value) => value.checked_pow(e),
                None => UnitTerm::var(v).checked_pow(e),
            };
            out = factor
                .and_then(|f| out.checked_mul(&f))
                .ok_or(UnifyError::Overflow)?;
        }
        Ok(out)
    }

    /// `t` with every solved variable substituted: the result mentions only
    /// unsolved variables. If that overflows (only possible with absurd
    /// exponents), `t` is returned unchanged; use
    /// [`UnitSolver::try_resolve`] to tell.
    pub fn resolve(&self, t: &UnitTerm) -> UnitTerm {
        self.try_resolve(t).unwrap_or_else(|_| t.clone())
    }
}

/// `term` with `v := value`; `None` on overflow.
fn substitute(term: &UnitTerm, v: UnitVar, value: &UnitTerm) -> Option<UnitTerm> {
    let k = term.exponent_of(v);
    if k.is_zero() {
        return Some(term.clone());
    }
    let without = UnitTerm {
        dim: term.dim,
        vars: term.vars.iter().copied().filter(|&(w, _)| w != v).collect(),
    };
    without.checked_mul(&value.checked_pow(k)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn r(n: i64, d: i64) -> Rational {
        Rational::new(n, d).expect("valid rational")
    }

    fn dim(e: [i64; 7]) -> UnitTerm {
        UnitTerm::known(Dimension::from_ints(e))
    }

    fn m() -> UnitTerm {
        UnitTerm::known(Dimension::LENGTH)
    }

    fn s() -> UnitTerm {
        UnitTerm::known(Dimension::TIME)
    }

    fn var(v: UnitVar) -> UnitTerm {
        UnitTerm::var(v)
    }

    fn mul(a: &UnitTerm, b: &UnitTerm) -> UnitTerm {
        a.checked_mul(b).expect("no overflow")
    }

    fn div(a: &UnitTerm, b: &UnitTerm) -> UnitTerm {
        a.checked_div(b).expect("no overflow")
    }

    fn pow(a: &UnitTerm, e: Rational) -> UnitTerm {
        a.checked_pow(e).expect("no overflow")
    }

    fn names(v: UnitVar) -> String {
        ["U", "V", "W"]
            .get(v.0 as usize)
            .map_or_else(|| format!("T{}", v.0), |n| n.to_string())
    }

    fn show(t: &UnitTerm) -> String {
        t.display(&names).to_string()
    }

    #[test]
    fn term_algebra() {
        let u = UnitVar(0);
        let v = UnitVar(1);
        let t = mul(&var(v), &var(u));
        assert_eq!(
            t.vars,
            vec![(u, Rational::ONE), (v, Rational::ONE)],
            "sorted"
        );
        assert_eq!(div(&t, &var(u)), var(v));
        assert_eq!(div(&t, &t), UnitTerm::ONE);
        assert_eq!(pow(&t, Rational::ZERO), UnitTerm::ONE);
        assert_eq!(
            pow(&mul(&t, &m()), Rational::integer(2)).exponent_of(u),
            Rational::integer(2)
        );
        assert_eq!(m().is_known(), Some(Dimension::LENGTH));
        assert_eq!(t.is_known(), None);
        assert!(t.mentions(u));
        assert!(!m().mentions(u));
        let built = UnitTerm::new(
            Dimension::NONE,
            vec![
                (v, Rational::ONE),
                (u, Rational::ONE),
                (v, Rational::MINUS_ONE),
            ],
        );
        assert_eq!(built, Some(var(u)));
        assert_eq!(UnitTerm::from(Dimension::TIME), s());
        // Hand-built, unnormalized terms still behave.
        let messy = UnitTerm {
            dim: Dimension::NONE,
            vars: vec![(v, Rational::ONE), (u, Rational::ZERO), (v, Rational::ONE)],
        };
        assert_eq!(
            mul(&messy, &UnitTerm::ONE),
            pow(&var(v), Rational::integer(2))
        );
        assert_eq!(messy.exponent_of(v), Rational::integer(2));
    }

    #[test]
    fn term_overflow() {
        let u = UnitVar(0);
        let big = pow(&var(u), Rational::integer(i64::MAX));
        assert_eq!(big.checked_mul(&var(u)), None);
        assert_eq!(big.checked_pow(Rational::integer(2)), None);
        let min = pow(&var(u), Rational::integer(i64::MIN));
        assert_eq!(UnitTerm::ONE.checked_div(&min), None);
        assert_eq!(
            UnitTerm::new(
                Dimension::NONE,
                vec![(u, Rational::integer(i64::MAX)), (u, Rational::ONE)]
            ),
            None
        );
    }

    #[test]
    fn term_display() {
        let u = UnitVar(0);
        let v = UnitVar(1);
        assert_eq!(show(&var(u)), "U");
        assert_eq!(show(&div(&var(u), &s())), "U/s");
        assert_eq!(
            show(&mul(&pow(&var(u), Rational::integer(2)), &m())),
            "U^2*m"
        );
        assert_eq!(show(&dim([1, 0, -2, 0, 0, 0, 0])), "m/s^2");
        assert_eq!(show(&UnitTerm::ONE), "1");
        assert_eq!(show(&div(&UnitTerm::ONE, &var(u))), "1/U");
        assert_eq!(show(&div(&var(u), &mul(&var(v), &s()))), "U/(V*s)");
        assert_eq!(show(&pow(&var(u), r(1, 2))), "U^(1/2)");
        assert_eq!(
            show(&mul(&var(u), &dim([1, 1, -2, 0, 0, 0, 0]))),
            "U*kg*m/s^2"
        );
        assert_eq!(mul(&var(u), &s()).to_string(), "?0*s");
    }

    #[test]
    fn solve_simple() {
        let mut solver = UnitSolver::new();
        let u = solver.fresh();
        assert_eq!(solver.resolve(&var(u)), var(u));
        assert_eq!(solver.unify(&var(u), &m()), Ok(()));
        assert_eq!(solver.resolve(&var(u)), m());
        assert_eq!(solver.solution(u), Some(&m()));
        // Consistent re-statement is fine.
        assert_eq!(solver.unify(&m(), &var(u)), Ok(()));
        assert_eq!(
            solver.unify(&div(&var(u), &s()), &dim([1, 0, -1, 0, 0, 0, 0])),
            Ok(())
        );
    }

    #[test]
    fn solve_square() {
        let mut solver = UnitSolver::new();
        let u = solver.fresh();
        let m2 = pow(&m(), Rational::integer(2));
        assert_eq!(
            solver.unify(&pow(&var(u), Rational::integer(2)), &m2),
            Ok(())
        );
        assert_eq!(solver.resolve(&var(u)), m());
    }

    #[test]
    fn solve_two_vars() {
        let mut solver = UnitSolver::new();
        let u = solver.fresh();
        let v = solver.fresh();
        assert_eq!(solver.unify(&mul(&var(u), &var(v)), &m()), Ok(()));
        // Not yet determined: one variable in terms of the other.
        let partial = solver.resolve(&var(u));
        let partial_v = solver.resolve(&var(v));
        assert!(partial.is_known().is_none() || partial_v.is_known().is_none());
        assert_eq!(solver.unify(&var(v), &s()), Ok(()));
        assert_eq!(solver.resolve(&var(u)), dim([1, 0, -1, 0, 0, 0, 0]));
        assert_eq!(solver.resolve(&var(v)), s());
        assert_eq!(show(&solver.resolve(&var(u))), "m/s");
        // Every stored solution is fully substituted.
        for w in [u, v] {
            let sol = solver.solution(w).expect("solved");
            assert!(sol.vars.is_empty(), "{sol:?}");
        }
    }

    #[test]
    fn mismatch_leaves_state_unchanged() {
        let mut solver = UnitSolver::new();
        let u = solver.fresh();
        let v = solver.fresh();
        assert_eq!(solver.unify(&var(u), &m()), Ok(()));
        assert_eq!(solver.unify(&var(v), &var(u)), Ok(()));
        let before = solver.clone();
        let err = solver.unify(&var(v), &s());
        assert_eq!(
            err,
            Err(UnifyError::Mismatch {
                left: Box::new(m()),
                right: Box::new(s())
            })
        );
        assert_eq!(solver, before);
        assert!(
            err.map_err(|e| e.to_string())
                .err()
                .is_some_and(|m| m.contains("mismatch"))
        );
        // The solver goes on working.
        let w = solver.fresh();
        assert_eq!(solver.unify(&var(w), &mul(&var(v), &s())), Ok(()));
        assert_eq!(show(&solver.resolve(&var(w))), "m*s");
        // Plain known mismatch.
        assert!(matches!(
            solver.unify(&m(), &s()),
            Err(UnifyError::Mismatch { .. })
        ));
        assert_eq!(solver.unify(&m(), &m()), Ok(()));
    }

    #[test]
    fn rigid_variables() {
        let mut solver = UnitSolver::new();
        let u = solver.rigid();
        assert!(solver.is_rigid(u));
        // Inside `block Lag<U>`: U must stay U.
        let before = solver.clone();
        assert!(matches!(
            solver.unify(&var(u), &m()),
            Err(UnifyError::Mismatch { .. })
        ));
        assert_eq!(solver, before);
        assert_eq!(solver.unify(&var(u), &var(u)), Ok(()));
        // der x = (u - x) / tau: x : U, der x : U/s.
        let x = solver.fresh();
        let der = solver.fresh();
        assert_eq!(solver.unify(&var(x), &var(u)), Ok(()));
        assert_eq!(solver.unify(&var(der), &div(&var(x), &s())), Ok(()));
        assert_eq!(show(&solver.resolve(&var(der))), "U/s");
        assert_eq!(solver.unify(&var(der), &div(&var(u), &s())), Ok(()));
        let err = solver.unify(&var(der), &var(u));
        assert_eq!(
            err,
            Err(UnifyError::Mismatch {
                left: Box::new(div(&var(u), &s())),
                right: Box::new(var(u))
            })
        );
        // Two rigid variables are distinct.
        let v = solver.rigid();
        assert!(solver.unify(&var(u), &var(v)).is_err());
        // A flexible variable can be solved in terms of rigid ones.
        let f = solver.fresh();
        assert_eq!(solver.unify(&mul(&var(f), &var(v)), &var(u)), Ok(()));
        assert_eq!(show(&solver.resolve(&var(f))), "U/T3");
        assert!(!solver.is_rigid(f));
    }

    #[test]
    fn fractional_exponents() {
        let mut solver = UnitSolver::new();
        let u = solver.fresh();
        // sqrt: U^2 = m  =>  U = m^(1/2)
        assert_eq!(
            solver.unify(&pow(&var(u), Rational::integer(2)), &m()),
            Ok(())
        );
        assert_eq!(show(&solver.resolve(&var(u))), "m^(1/2)");
        let v = solver.fresh();
        // V^(2/3) = U  =>  V = m^(3/4)
        assert_eq!(solver.unify(&pow(&var(v), r(2, 3)), &var(u)), Ok(()));
        assert_eq!(show(&solver.resolve(&var(v))), "m^(3/4)");
        assert!(solver.unify(&var(v), &m()).is_err());
        // Three variables, eliminated one at a time.
        let mut solver = UnitSolver::new();
        let a = solver.fresh();
        let b = solver.fresh();
        let c = solver.fresh();
        let a2b = mul(&pow(&var(a), Rational::integer(2)), &var(b));
        assert_eq!(
            solver.unify(&a2b, &pow(&var(c), Rational::integer(3))),
            Ok(())
        );
        assert_eq!(solver.unify(&var(c), &m()), Ok(()));
        assert_eq!(solver.unify(&var(b), &s()), Ok(()));
        assert_eq!(show(&solver.resolve(&var(a))), "m^(3/2)/s^(1/2)");
    }

    #[test]
    fn foreign_and_exhausted_vars_do_not_panic() {
        let mut solver = UnitSolver::new();
        let foreign = UnitVar(1000);
        assert_eq!(solver.unify(&var(foreign), &m()), Ok(()));
        assert_eq!(solver.resolve(&var(foreign)), m());
        let mut solver = UnitSolver {
            next: u32::MAX - 1,
            ..UnitSolver::default()
        };
        assert_eq!(solver.fresh(), UnitVar(u32::MAX - 1));
        assert_eq!(solver.fresh(), UnitVar(u32::MAX));
        assert_eq!(solver.fresh(), UnitVar(u32::MAX));
        assert_eq!(solver.var_count(), u32::MAX);
    }

    #[test]
    fn overflow_is_an_error_not_a_panic() {
        let mut solver = UnitSolver::new();
        let u = solver.fresh();
        let v = solver.fresh();
        let huge = Rational::integer(i64::MAX);
        assert_eq!(
            solver.unify(&pow(&var(u), huge), &pow(&var(v), huge)),
            Ok(())
        );
        let before = solver.clone();
        // Substituting V := U into V^MAX * U^MAX overflows.
        let both = mul(&pow(&var(u), huge), &pow(&var(v), huge));
        assert_eq!(solver.try_resolve(&both), Err(UnifyError::Overflow));
        assert_eq!(
            solver.resolve(&both),
            both,
            "resolve falls back to the input"
        );
        assert_eq!(solver.unify(&both, &m()), Err(UnifyError::Overflow));
        assert_eq!(solver, before);
        // 1/MAX - 1/(MAX-1) needs a denominator of about 2^126.
        let tiny = pow(&var(u), Rational::new(1, i64::MAX).expect("valid"));
        let tiny2 = pow(&var(u), Rational::new(1, i64::MAX - 1).expect("valid"));
        assert_eq!(solver.unify(&tiny, &tiny2), Err(UnifyError::Overflow));
        assert_eq!(solver, before);
        // Huge but representable exponents are solved exactly.
        assert_eq!(solver.unify(&tiny, &pow(&m(), r(1, 2))), Ok(()));
        let expected = pow(&m(), Rational::new(i64::MAX, 2).expect("valid"));
        assert_eq!(solver.resolve(&var(u)), expected);
    }

    /// Tiny xorshift64* generator so the property tests need no dependency.
    struct XorShift(u64);
    impl XorShift {
        fn next(&mut self) -> u64 {
            let mut x = self.0;
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            self.0 = x;
            x.wrapping_mul(0x2545_f491_4f6c_dd1d)
        }
        fn below(&mut self, n: u64) -> u64 {
            self.next() % n.max(1)
        }
        fn small(&mut self, bound: i64) -> i64 {
            self.below(2 * bound as u64 + 1) as i64 - bound
        }
        fn rational(&mut self) -> Rational {
            const POOL: [i64; 9] = [
                i64::MAX,
                i64::MIN,
                i64::MAX / 2,
                1 << 40,
                3_037_000_499, // about sqrt(i64::MAX)
                1,
                -1,
                2,
                0,
            ];
            let pick = |g: &mut Self| POOL[g.below(POOL.len() as u64) as usize];
            let (n, d) = match self.below(4) {
                0 => (pick(self), pick(self)),
                1 => (self.next() as i64, self.next() as i64),
                _ => (self.small(4), self.small(3)),
            };
            Rational::new(n, d).unwrap_or(Rational::ONE)
        }
        fn term(&mut self, vars: &[UnitVar]) -> UnitTerm {
            let mut exps = [Rational::ZERO; 7];
            for e in exps.iter_mut().take(3) {
                if self.below(2) == 0 {
                    *e = self.rational();
                }
            }
            let mut vs = Vec::new();
            for _ in 0..self.below(4) {
                vs.push((
                    vars[self.below(vars.len() as u64) as usize],
                    self.rational(),
                ));
            }
            UnitTerm::new(Dimension::new(exps), vs).unwrap_or_default()
        }
    }

    /// Random equations with huge and tiny exponents: never a panic; an error
    /// leaves the solver unchanged; success makes both sides resolve equal;
    /// solutions stay fully substituted.
    #[test]
    fn property_never_panics_and_errors_are_atomic() {
        let mut rng = XorShift(0xdead_beef_cafe_f00d);
        for _ in 0..300 {
            let mut solver = UnitSolver::new();
            let vars: Vec<UnitVar> = (0..6)
                .map(|i| {
                    if i % 3 == 0 {
                        solver.rigid()
                    } else {
                        solver.fresh()
                    }
                })
                .collect();
            for _ in 0..12 {
                let a = rng.term(&vars);
                let b = rng.term(&vars);
                let before = solver.clone();
                match solver.unify(&a, &b) {
                    Ok(()) => {
                        if let (Ok(ra), Ok(rb)) = (solver.try_resolve(&a), solver.try_resolve(&b)) {
                            assert_eq!(ra, rb, "{a:?} = {b:?}");
                        }
                    }
                    Err(_) => assert_eq!(solver, before),
                }
                for (w, sol) in &solver.solved {
                    assert!(!solver.is_rigid(*w));
                    for (x, _) in &sol.vars {
                        assert!(
                            !solver.solved.contains_key(x),
                            "solution mentions solved var"
                        );
                    }
                }
                let _ = solver.resolve(&a).display(&names).to_string();
            }
        }
    }

    /// Builds `t` under an assignment of every variable to a term over base
    /// dimensions and rigid variables.
    fn eval(t: &UnitTerm, hidden: &BTreeMap<UnitVar, UnitTerm>) -> UnitTerm {
        let mut out = UnitTerm::known(t.dim);
        for &(v, e) in &t.vars {
            let value = hidden.get(&v).cloned().unwrap_or_else(|| var(v));
            out = mul(&out, &pow(&value, e));
        }
        out
    }

    /// Random consistent systems (built from a hidden assignment) always
    /// unify, and the solutions agree with the hidden assignment; once every
    /// variable is pinned, any false equation is a mismatch.
    #[test]
    fn property_consistent_systems_solve() {
        let mut rng = XorShift(0x0123_4567_89ab_cdef);
        for _ in 0..300 {
            let mut solver = UnitSolver::new();
            let rigid: Vec<UnitVar> = (0..2).map(|_| solver.rigid()).collect();
            let flex: Vec<UnitVar> = (0..5).map(|_| solver.fresh()).collect();
            let mut hidden = BTreeMap::new();
            for &r in &rigid {
                hidden.insert(r, var(r));
            }
            for &f in &flex {
                let mut t = dim([rng.small(2), rng.small(2), rng.small(3), 0, 0, 0, 0]);
                for &r in &rigid {
                    t = mul(&t, &pow(&var(r), Rational::integer(rng.small(1))));
                }
                hidden.insert(f, t);
            }
            let all: Vec<UnitVar> = rigid.iter().chain(&flex).copied().collect();
            for _ in 0..6 {
                // lhs: a random product of variables and dimensions; rhs: its
                // value under the hidden assignment, with a random part kept
                // symbolic on both sides.
                let mut lhs = dim([rng.small(2), 0, rng.small(2), 0, 0, 0, 0]);
                for _ in 0..3 {
                    let v = all[rng.below(all.len() as u64) as usize];
                    let e = Rational::new(rng.small(3), 1 + rng.below(2) as i64).expect("valid");
                    lhs = mul(&lhs, &pow(&var(v), e));
                }
                let shared = pow(
                    &var(flex[rng.below(5) as usize]),
                    Rational::integer(rng.small(2)),
                );
                let rhs = mul(&eval(&lhs, &hidden), &shared);
                let lhs = mul(&lhs, &shared);
                assert_eq!(solver.unify(&lhs, &rhs), Ok(()), "{lhs:?} = {rhs:?}");
            }
            for &f in &flex {
                let resolved = solver.resolve(&var(f));
                assert_eq!(eval(&resolved, &hidden), hidden[&f], "var {f:?}");
            }
            // Pin everything, then false equations must fail atomically.
            for &f in &flex {
                assert_eq!(solver.unify(&var(f), &hidden[&f]), Ok(()));
            }
            for &f in &flex {
                assert_eq!(solver.resolve(&var(f)), hidden[&f]);
            }
            for _ in 0..4 {
                let v = all[rng.below(all.len() as u64) as usize];
                let wrong = mul(&hidden[&v], &dim([0, 0, 0, 0, 1 + rng.small(0), 0, 0]));
                let before = solver.clone();
                assert!(matches!(
                    solver.unify(&var(v), &wrong),
                    Err(UnifyError::Mismatch { .. })
                ));
                assert_eq!(solver, before);
            }
        }
    }
}
