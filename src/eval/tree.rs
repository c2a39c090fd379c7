//! The oracle: a plain recursive walk over each equation's [`FlatExpr`], allocating small
//! vectors as it goes. It is slow and obviously right; the closure compiler is tested
//! against it bit for bit. It shares only [`super::kernels`] with the compiler, never its
//! lowering, so that a lowering mistake shows up as a difference.
//!
//! Semantics it fixes (the compiler must match): `if` evaluates only the branch taken;
//! `and`/`or` short-circuit; an inconsistent expression (wrong shapes, slots out of range)
//! is a fault with an `internal:` message rather than a panic.

use super::kernels::{self, FaultCode};
use super::{
    Evaluator, Fault, check_derivatives, derivative_cone, derivative_owners, wrong_length,
};
use crate::check::types::Shape;
use crate::elab::flat::{FlatEquation, FlatExpr, FlatModel};
use crate::resolve::Builtin;
use crate::syntax::ast::{BinOp, UnaryOp};

/// The tree-walking evaluator (see the module docs).
#[derive(Clone, Debug)]
pub struct TreeModel {
    model: FlatModel,
    slots: Vec<f64>,
    cone: Vec<bool>,
    owners: Vec<Option<usize>>,
}

/// A value: its elements and shape.
#[derive(Clone, Debug)]
struct Value {
    v: Vec<f64>,
    shape: Shape,
}

impl Value {
    fn scalar(x: f64) -> Value {
        Value {
            v: vec![x],
            shape: Shape::Scalar,
        }
    }

    fn boolean(b: bool) -> Value {
        Value {
            v: vec![kernels::truth(b)],
            shape: Shape::Bool,
        }
    }

    fn first(&self) -> f64 {
        self.v.first().copied().unwrap_or(f64::NAN)
    }
}

/// Why an evaluation stopped.
enum Stop {
    Domain(FaultCode),
    Internal(String),
}

impl From<FaultCode> for Stop {
    fn from(code: FaultCode) -> Stop {
        Stop::Domain(code)
    }
}

type Eval<T> = Result<T, Stop>;

fn internal<T>(message: impl Into<String>) -> Eval<T> {
    Err(Stop::Internal(message.into()))
}

impl TreeModel {
    /// An evaluator for `model` (all slots start at zero).
    pub fn new(model: &FlatModel) -> TreeModel {
        TreeModel {
            model: model.clone(),
            slots: vec![0.0; model.slot_count],
            cone: derivative_cone(model),
            owners: derivative_owners(model),
        }
    }

    fn run(
        &mut self,
        equation_index: Option<usize>,
        initial_index: Option<usize>,
        t: f64,
    ) -> Result<(), Fault> {
        let equation: &FlatEquation = match (equation_index, initial_index) {
            (Some(i), _) => match self.model.equations.get(i) {
                Some(e) => e,
                None => return Err(fault(t, format!("internal: no equation {i}"), None)),
            },
            (_, Some(i)) => match self.model.initial.get(i) {
                Some(e) => e,
                None => return Err(fault(t, format!("internal: no initial equation {i}"), None)),
            },
            _ => return Ok(()),
        };
        let result = eval(&equation.expr, &self.slots, t);
        let value = match result {
            Ok(value) => value,
            Err(Stop::Domain(code)) => {
                return Err(fault(t, code.message(), Some(equation)));
            }
            Err(Stop::Internal(message)) => {
                return Err(fault(t, format!("internal: {message}"), Some(equation)));
            }
        };
        let target = equation.target.range();
        if value.v.len() != target.len() {
            return Err(fault(
                t,
                format!(
                    "internal: the value has {} elements, its target {}",
                    value.v.len(),
                    target.len()
                ),
                Some(equation),
            ));
        }
        match self.slots.get_mut(target) {
            Some(cells) => cells.copy_from_slice(&value.v),
            None => {
                return Err(fault(
                    t,
                    "internal: target slots out of range",
                    Some(equation),
                ));
            }
        }
        Ok(())
    }

    fn load(&mut self, t: f64, x: &[f64]) -> Result<(), Fault> {
        let n = self.model.state_count;
        if x.len() != n {
            return Err(wrong_length(t, "the state vector", x.len(), n));
        }
        match self.slots.get_mut(..n) {
            Some(cells) => cells.copy_from_slice(x),
            None => return Err(wrong_length(t, "the slot vector", self.slots.len(), n)),
        }
        Ok(())
    }

    fn derivative_slots(&self) -> &[f64] {
        let n = self.model.state_count;
        self.slots.get(n..2 * n).unwrap_or(&[])
    }
}

fn fault(time: f64, message: impl Into<String>, equation: Option<&FlatEquation>) -> Fault {
    Fault {
        time,
        message: message.into(),
        origin: equation.map(|e| e.origin.clone()),
    }
}

impl Evaluator for TreeModel {
    fn initialize(&mut self, t0: f64) -> Result<(), Fault> {
        let order = self.model.initial_order.clone();
        for item in order {
            match item {
                Ok(i) => self.run(Some(i), None, t0)?,
                Err(i) => self.run(None, Some(i), t0)?,
            }
        }
        Ok(())
    }

    fn derivatives(&mut self, t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), Fault> {
        self.load(t, x)?;
        for i in 0..self.model.equations.len() {
            if self.cone[i] {
                self.run(Some(i), None, t)?;
            }
        }
        let n = self.model.state_count;
        if dx.len() != n {
            return Err(wrong_length(t, "the derivative vector", dx.len(), n));
        }
        dx.copy_from_slice(self.derivative_slots());
        check_derivatives(&self.model, &self.owners, t, dx)
    }

    fn evaluate_all(&mut self, t: f64, x: &[f64]) -> Result<(), Fault> {
        self.load(t, x)?;
        for i in 0..self.model.equations.len() {
            self.run(Some(i), None, t)?;
        }
        check_derivatives(&self.model, &self.owners, t, self.derivative_slots())
    }

    fn slots(&self) -> &[f64] {
        &self.slots
    }

    fn hold(&mut self, slot: usize, value: f64) {
        if slot < self.model.slot_count
            && let Some(cell) = self.slots.get_mut(slot)
        {
            *cell = value;
        }
    }

    fn state_count(&self) -> usize {
        self.model.state_count
    }
}

fn eval(expr: &FlatExpr, slots: &[f64], t: f64) -> Eval<Value> {
    match expr {
        FlatExpr::Const(values, shape) => {
            if values.len() != shape.slot_count() {
                return internal(format!("a {shape} constant with {} elements", values.len()));
            }
            Ok(Value {
                v: values.clone(),
                shape: *shape,
            })
        }
        FlatExpr::Slots(range) => match slots.get(range.range()) {
            Some(values) => Ok(Value {
                v: values.to_vec(),
                shape: range.shape,
            }),
            None => internal(format!("slots {:?} out of range", range.range())),
        },
        FlatExpr::Time => Ok(Value::scalar(t)),
        FlatExpr::Unary(op, a) => {
            let a = eval(a, slots, t)?;
            match op {
                UnaryOp::Plus => Ok(a),
                UnaryOp::Neg => Ok(map(&a, a.shape, |x| -x)),
                UnaryOp::Not => {
                    one(&a, "not")?;
                    Ok(Value::boolean(a.first() == 0.0))
                }
            }
        }
        FlatExpr::Binary(op, a, b) => binary(*op, a, b, slots, t),
        FlatExpr::Compare(op, a, b) => {
            let a = eval(a, slots, t)?;
            let b = eval(b, slots, t)?;
            compare(*op, &a, &b)
        }
        FlatExpr::If(c, a, b) => {
            let c = eval(c, slots, t)?;
            one(&c, "an if condition")?;
            if c.first() != 0.0 {
                eval(a, slots, t)
            } else {
                eval(b, slots, t)
            }
        }
        FlatExpr::Call(builtin, args) => {
            let mut values = Vec::with_capacity(args.len());
            for arg in args {
                values.push(eval(arg, slots, t)?);
            }
            call(*builtin, &values, t)
        }
        FlatExpr::Element(a, k) => {
            let a = eval(a, slots, t)?;
            match a.v.get(*k as usize) {
                Some(x) => Ok(Value::scalar(*x)),
                None => internal(format!("element {k} of a {}", a.shape)),
            }
        }
        FlatExpr::Row(a, r, c) => {
            let a = eval(a, slots, t)?;
            let (r, c) = (*r as usize, *c as usize);
            match a.shape {
                Shape::Matrix(rows, cols) if cols as usize == c && r < rows as usize => Ok(Value {
                    v: a.v[r * c..(r + 1) * c].to_vec(),
                    shape: Shape::Vector(c as u32),
                }),
                _ => internal(format!("row {r} of a {} as {c} columns", a.shape)),
            }
        }
        FlatExpr::Concat(parts, shape) => {
            let mut v = Vec::with_capacity(shape.slot_count());
            for part in parts {
                v.extend(eval(part, slots, t)?.v);
            }
            if v.len() != shape.slot_count() {
                return internal(format!("a {shape} made of {} elements", v.len()));
            }
            Ok(Value { v, shape: *shape })
        }
        FlatExpr::Native(f, args) => {
            let lens = super::native::arg_lens(*f);
            let mut values = Vec::with_capacity(args.len());
            for (arg, len) in args.iter().zip(&lens) {
                let value = eval(arg, slots, t)?;
                if value.v.len() != *len {
                    return internal(format!("a native argument of {} elements", value.v.len()));
                }
                values.push(value.v);
            }
            if values.len() != lens.len() {
                return internal(format!("{f:?} with {} arguments", values.len()));
            }
            let views: Vec<&[f64]> = values.iter().map(Vec::as_slice).collect();
            let n = super::native::out_len(*f);
            let mut v = vec![0.0; n];
            let mut scratch = vec![0.0; super::native::scratch_len(*f)];
            let tables = super::native::tables(*f);
            super::native::eval(*f, &views, &mut v, &mut scratch, &tables);
            Ok(Value {
                v,
                shape: Shape::Vector(n as u32),
            })
        }
    }
}

fn one(a: &Value, what: &str) -> Eval<()> {
    if a.v.len() == 1 {
        Ok(())
    } else {
        internal(format!("{what} is a {}", a.shape))
    }
}

fn map(a: &Value, shape: Shape, f: impl Fn(f64) -> f64) -> Value {
    Value {
        v: a.v.iter().map(|x| f(*x)).collect(),
        shape,
    }
}

fn try_map(a: &Value, f: impl Fn(f64) -> Result<f64, FaultCode>) -> Eval<Value> {
    let mut v = Vec::with_capacity(a.v.len());
    for x in &a.v {
        v.push(f(*x)?);
    }
    Ok(Value { v, shape: a.shape })
}

fn is_compare(op: BinOp) -> bool {
    matches!(
        op,
        BinOp::Eq | BinOp::Ne | BinOp::Lt | BinOp::Le | BinOp::Gt | BinOp::Ge
    )
}

fn compare(op: BinOp, a: &Value, b: &Value) -> Eval<Value> {
    one(a, "a compared value")?;
    one(b, "a compared value")?;
    let (x, y) = (a.first(), b.first());
    let result = match op {
        BinOp::Eq => x == y,
        BinOp::Ne => x != y,
        BinOp::Lt => x < y,
        BinOp::Le => x <= y,
        BinOp::Gt => x > y,
        BinOp::Ge => x >= y,
        _ => return internal(format!("`{op:?}` is not a comparison")),
    };
    Ok(Value::boolean(result))
}

fn binary(op: BinOp, a: &FlatExpr, b: &FlatExpr, slots: &[f64], t: f64) -> Eval<Value> {
    if matches!(op, BinOp::And | BinOp::Or) {
        let a = eval(a, slots, t)?;
        one(&a, "a boolean operand")?;
        let a_true = a.first() != 0.0;
        if op == BinOp::And && !a_true {
            return Ok(Value::boolean(false));
        }
        if op == BinOp::Or && a_true {
            return Ok(Value::boolean(true));
        }
        let b = eval(b, slots, t)?;
        one(&b, "a boolean operand")?;
        return Ok(Value::boolean(b.first() != 0.0));
    }
    let a = eval(a, slots, t)?;
    let b = eval(b, slots, t)?;
    if is_compare(op) {
        return compare(op, &a, &b);
    }
    match op {
        BinOp::Add | BinOp::Sub => {
            if a.shape != b.shape || a.v.len() != b.v.len() {
                return internal(format!("{} {op:?} {}", a.shape, b.shape));
            }
            let v =
                a.v.iter()
                    .zip(&b.v)
                    .map(|(x, y)| if op == BinOp::Add { x + y } else { x - y })
                    .collect();
            Ok(Value { v, shape: a.shape })
        }
        BinOp::Mul => match (a.shape, b.shape) {
            (Shape::Scalar, _) => {
                let k = a.first();
                Ok(map(&b, b.shape, |x| k * x))
            }
            (_, Shape::Scalar) => {
                let k = b.first();
                Ok(map(&a, a.shape, |x| x * k))
            }
            (Shape::Matrix(r, k), Shape::Vector(n)) if k == n => {
                let mut out = vec![0.0; r as usize];
                kernels::mat_vec(&a.v, &b.v, &mut out);
                Ok(Value {
                    v: out,
                    shape: Shape::Vector(r),
                })
            }
            (Shape::Matrix(r, k), Shape::Matrix(n, c)) if k == n => {
                let (r, k, c) = (r as usize, k as usize, c as usize);
                let mut out = vec![0.0; r * c];
                kernels::mat_mat(&a.v, &b.v, r, k, c, &mut out);
                Ok(Value {
                    v: out,
                    shape: Shape::Matrix(r as u32, c as u32),
                })
            }
            (x, y) => internal(format!("{x} * {y}")),
        },
        BinOp::Div => {
            if b.shape != Shape::Scalar {
                return internal(format!("{} / {}", a.shape, b.shape));
            }
            let k = b.first();
            try_map(&a, |x| kernels::div(x, k))
        }
        BinOp::Pow => {
            one(&a, "a base")?;
            one(&b, "an exponent")?;
            Ok(Value::scalar(kernels::pow(a.first(), b.first())?))
        }
        _ => internal(format!("`{op:?}` in a binary expression")),
    }
}

fn need(args: &[Value], count: usize, builtin: Builtin) -> Eval<()> {
    if args.len() == count {
        Ok(())
    } else {
        internal(format!(
            "`{}` with {} arguments",
            builtin.name(),
            args.len()
        ))
    }
}

fn arr<const N: usize>(value: &Value) -> Eval<[f64; N]> {
    match <[f64; N]>::try_from(value.v.as_slice()) {
        Ok(a) => Ok(a),
        Err(_) => internal(format!("a {} where {N} elements are needed", value.shape)),
    }
}

fn square(value: &Value) -> Eval<usize> {
    match value.shape {
        Shape::Matrix(r, c) if r == c => Ok(r as usize),
        shape => internal(format!("a {shape} where a square matrix is needed")),
    }
}

fn call(builtin: Builtin, args: &[Value], t: f64) -> Eval<Value> {
    use Builtin::*;
    let element_wise: Option<fn(f64) -> f64> = match builtin {
        Cbrt => Some(f64::cbrt),
        Exp => Some(f64::exp),
        Sin => Some(f64::sin),
        Cos => Some(f64::cos),
        Tan => Some(f64::tan),
        Atan => Some(f64::atan),
        Sinh => Some(f64::sinh),
        Cosh => Some(f64::cosh),
        Tanh => Some(f64::tanh),
        Abs => Some(f64::abs),
        Floor => Some(f64::floor),
        Ceil => Some(f64::ceil),
        Round => Some(f64::round),
        Sign => Some(kernels::sign),
        _ => None,
    };
    if let Some(f) = element_wise {
        need(args, 1, builtin)?;
        return Ok(map(&args[0], args[0].shape, f));
    }
    let checked: Option<fn(f64) -> Result<f64, FaultCode>> = match builtin {
        Sqrt => Some(kernels::sqrt),
        Log => Some(kernels::log),
        Log10 => Some(kernels::log10),
        Asin => Some(kernels::asin),
        Acos => Some(kernels::acos),
        _ => None,
    };
    if let Some(f) = checked {
        need(args, 1, builtin)?;
        return try_map(&args[0], f);
    }
    let scalars = |count: usize| -> Eval<Vec<f64>> {
        if args.len() != count && count != 0 {
            return internal(format!(
                "`{}` with {} arguments",
                builtin.name(),
                args.len()
            ));
        }
        args.iter()
            .map(|a| {
                if a.v.len() == 1 {
                    Ok(a.first())
                } else {
                    internal(format!("`{}` of a {}", builtin.name(), a.shape))
                }
            })
            .collect()
    };
    match builtin {
        Pi => Ok(Value::scalar(std::f64::consts::PI)),
        Time => Ok(Value::scalar(t)),
        Atan2 => {
            let s = scalars(2)?;
            Ok(Value::scalar(s[0].atan2(s[1])))
        }
        Hypot => {
            let s = scalars(2)?;
            Ok(Value::scalar(s[0].hypot(s[1])))
        }
        Rem => {
            let s = scalars(2)?;
            Ok(Value::scalar(kernels::rem(s[0], s[1])?))
        }
        Modulo => {
            let s = scalars(2)?;
            Ok(Value::scalar(kernels::modulo(s[0], s[1])?))
        }
        Min | Max => {
            let s = scalars(0)?;
            let Some((first, rest)) = s.split_first() else {
                return internal("`min`/`max` of nothing");
            };
            let f = if builtin == Min {
                kernels::min
            } else {
                kernels::max
            };
            Ok(Value::scalar(rest.iter().fold(*first, |acc, x| f(acc, *x))))
        }
        Clamp => {
            let s = scalars(3)?;
            Ok(Value::scalar(kernels::clamp(s[0], s[1], s[2])))
        }
        Norm => {
            need(args, 1, builtin)?;
            Ok(Value::scalar(kernels::norm(&args[0].v)))
        }
        Dot => {
            need(args, 2, builtin)?;
            if args[0].v.len() != args[1].v.len() {
                return internal("`dot` of vectors of different lengths");
            }
            Ok(Value::scalar(kernels::dot(&args[0].v, &args[1].v)))
        }
        Cross => {
            need(args, 2, builtin)?;
            Ok(Value {
                v: kernels::cross3(&arr(&args[0])?, &arr(&args[1])?).to_vec(),
                shape: Shape::Vector(3),
            })
        }
        Normalize => {
            need(args, 1, builtin)?;
            let mut out = vec![0.0; args[0].v.len()];
            kernels::normalize(&args[0].v, &mut out);
            Ok(Value {
                v: out,
                shape: args[0].shape,
            })
        }
        Transpose => {
            need(args, 1, builtin)?;
            let Shape::Matrix(r, c) = args[0].shape else {
                return internal(format!("`transpose` of a {}", args[0].shape));
            };
            let mut out = vec![0.0; args[0].v.len()];
            kernels::transpose(&args[0].v, r as usize, c as usize, &mut out);
            Ok(Value {
                v: out,
                shape: Shape::Matrix(c, r),
            })
        }
        Inv => {
            need(args, 1, builtin)?;
            let n = square(&args[0])?;
            let mut out = vec![0.0; n * n];
            let mut scratch = vec![0.0; n * n];
            kernels::inv(&args[0].v, n, &mut out, &mut scratch)?;
            Ok(Value {
                v: out,
                shape: args[0].shape,
            })
        }
        Det => {
            need(args, 1, builtin)?;
            let n = square(&args[0])?;
            let mut scratch = vec![0.0; n * n];
            Ok(Value::scalar(kernels::det(&args[0].v, n, &mut scratch)))
        }
        Trace => {
            need(args, 1, builtin)?;
            let n = square(&args[0])?;
            Ok(Value::scalar(kernels::trace(&args[0].v, n)))
        }
        Diag => {
            need(args, 1, builtin)?;
            let n = args[0].v.len();
            let mut out = vec![0.0; n * n];
            kernels::diag(&args[0].v, &mut out);
            Ok(Value {
                v: out,
                shape: Shape::Matrix(n as u32, n as u32),
            })
        }
        Eye => {
            let s = scalars(1)?;
            let n = s[0];
            if !(n.fract() == 0.0 && (1.0..=256.0).contains(&n)) {
                return internal(format!("`eye({n})`"));
            }
            let n = n as usize;
            let mut out = vec![0.0; n * n];
            kernels::diag_identity(&mut out, n);
            Ok(Value {
                v: out,
                shape: Shape::Matrix(n as u32, n as u32),
            })
        }
        Outer => {
            need(args, 2, builtin)?;
            let (r, c) = (args[0].v.len(), args[1].v.len());
            let mut out = vec![0.0; r * c];
            kernels::outer(&args[0].v, &args[1].v, &mut out);
            Ok(Value {
                v: out,
                shape: Shape::Matrix(r as u32, c as u32),
            })
        }
        Skew => {
            need(args, 1, builtin)?;
            Ok(Value {
                v: kernels::skew3(&arr(&args[0])?).to_vec(),
                shape: Shape::Matrix(3, 3),
            })
        }
        Qmul => {
            need(args, 2, builtin)?;
            Ok(quat(kernels::qmul(&arr(&args[0])?, &arr(&args[1])?)))
        }
        Qconj => {
            need(args, 1, builtin)?;
            Ok(quat(kernels::qconj(&arr(&args[0])?)))
        }
        Qrot => {
            need(args, 2, builtin)?;
            Ok(Value {
                v: kernels::qrot(&arr(&args[0])?, &arr(&args[1])?).to_vec(),
                shape: Shape::Vector(3),
            })
        }
        Dcm => {
            need(args, 1, builtin)?;
            Ok(Value {
                v: kernels::dcm(&arr(&args[0])?).to_vec(),
                shape: Shape::Matrix(3, 3),
            })
        }
        QuatOf => {
            need(args, 1, builtin)?;
            Ok(quat(kernels::quat_of_dcm(&arr(&args[0])?)))
        }
        QuatLit => {
            let s = scalars(4)?;
            Ok(quat([s[0], s[1], s[2], s[3]]))
        }
        Interp => {
            need(args, 3, builtin)?;
            let (xs, ys, x) = (&args[0], &args[1], &args[2]);
            if xs.v.len() != ys.v.len() || x.v.len() != 1 {
                return internal("`interp` with tables of different lengths");
            }
            let mut hint = 0;
            Ok(Value::scalar(kernels::interp(
                &xs.v,
                &ys.v,
                x.first(),
                &mut hint,
            )))
        }
        _ => internal(format!("`{}` is not handled", builtin.name())),
    }
}

fn quat(q: [f64; 4]) -> Value {
    Value {
        v: q.to_vec(),
        shape: Shape::Quat,
    }
}
