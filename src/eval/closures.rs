//! One boxed closure per lowered op. The operator and the shapes are matched here, once,
//! when the closure is made; inside, a closure only reads and writes slots at the indices
//! it captured (checked against the slot vector by the compiler before any closure is
//! made). 3-vectors, quaternions and 3×3 matrices have unrolled closures that load their
//! operands into fixed-size arrays (one bounds check per operand); other sizes go through
//! the general kernels on sub-slices.

use super::kernels::{self, FaultCode, FaultKind};
use super::ops::{BinFn, Closure, Kind, MapFn, Stop, Wiring};
use super::tape::slots::{In, get, input, put, split_out, view};
use crate::elab::flat::NativeFn;

/// Record a fault's value in the last slot and make the stop.
#[cold]
#[inline(never)]
fn raise(s: &mut [f64], code: FaultCode) -> Stop {
    if let Some(last) = s.last_mut() {
        *last = code.value;
    }
    Stop::Fault(code.kind)
}

fn map_op<F>(f: F, n: usize, a: usize, o: usize) -> Closure
where
    F: Fn(f64) -> f64 + Copy + Send + Sync + 'static,
{
    match n {
        1 => Box::new(move |s| {
            s[o] = f(s[a]);
            Ok(())
        }),
        3 => Box::new(move |s| {
            let x = get::<3>(s, a);
            put(s, o, [f(x[0]), f(x[1]), f(x[2])]);
            Ok(())
        }),
        _ => Box::new(move |s| {
            for i in 0..n {
                s[o + i] = f(s[a + i]);
            }
            Ok(())
        }),
    }
}

fn try_map_op<F>(f: F, n: usize, a: usize, o: usize) -> Closure
where
    F: Fn(f64) -> Result<f64, FaultCode> + Copy + Send + Sync + 'static,
{
    match n {
        1 => Box::new(move |s| match f(s[a]) {
            Ok(y) => {
                s[o] = y;
                Ok(())
            }
            Err(code) => Err(raise(s, code)),
        }),
        _ => Box::new(move |s| {
            for i in 0..n {
                match f(s[a + i]) {
                    Ok(y) => s[o + i] = y,
                    Err(code) => return Err(raise(s, code)),
                }
            }
            Ok(())
        }),
    }
}

fn bin_op<F>(f: F, a: usize, b: usize, o: usize) -> Closure
where
    F: Fn(f64, f64) -> f64 + Copy + Send + Sync + 'static,
{
    Box::new(move |s| {
        s[o] = f(s[a], s[b]);
        Ok(())
    })
}

fn try_bin_op<F>(f: F, a: usize, b: usize, o: usize) -> Closure
where
    F: Fn(f64, f64) -> Result<f64, FaultCode> + Copy + Send + Sync + 'static,
{
    Box::new(move |s| match f(s[a], s[b]) {
        Ok(y) => {
            s[o] = y;
            Ok(())
        }
        Err(code) => Err(raise(s, code)),
    })
}

fn map_closure(f: MapFn, n: usize, a: usize, o: usize) -> Closure {
    use MapFn::*;
    match f {
        Neg => map_op(|x: f64| -x, n, a, o),
        Not => map_op(|x: f64| kernels::truth(x == 0.0), n, a, o),
        Abs => map_op(f64::abs, n, a, o),
        Sign => map_op(kernels::sign, n, a, o),
        Floor => map_op(f64::floor, n, a, o),
        Ceil => map_op(f64::ceil, n, a, o),
        Round => map_op(f64::round, n, a, o),
        Cbrt => map_op(f64::cbrt, n, a, o),
        Exp => map_op(f64::exp, n, a, o),
        Sin => map_op(f64::sin, n, a, o),
        Cos => map_op(f64::cos, n, a, o),
        Tan => map_op(f64::tan, n, a, o),
        Atan => map_op(f64::atan, n, a, o),
        Sinh => map_op(f64::sinh, n, a, o),
        Cosh => map_op(f64::cosh, n, a, o),
        Tanh => map_op(f64::tanh, n, a, o),
        Sqrt => try_map_op(kernels::sqrt, n, a, o),
        Log => try_map_op(kernels::log, n, a, o),
        Log10 => try_map_op(kernels::log10, n, a, o),
        Asin => try_map_op(kernels::asin, n, a, o),
        Acos => try_map_op(kernels::acos, n, a, o),
    }
}

fn bin_closure(f: BinFn, a: usize, b: usize, o: usize) -> Closure {
    use BinFn::*;
    match f {
        Add => bin_op(|x, y| x + y, a, b, o),
        Sub => bin_op(|x, y| x - y, a, b, o),
        Mul => bin_op(|x, y| x * y, a, b, o),
        Div => try_bin_op(kernels::div, a, b, o),
        Pow => try_bin_op(kernels::pow, a, b, o),
        Atan2 => bin_op(f64::atan2, a, b, o),
        Hypot => bin_op(f64::hypot, a, b, o),
        Rem => try_bin_op(kernels::rem, a, b, o),
        Mod => try_bin_op(kernels::modulo, a, b, o),
        Min => bin_op(kernels::min, a, b, o),
        Max => bin_op(kernels::max, a, b, o),
        And => bin_op(|x, y| kernels::truth(x != 0.0 && y != 0.0), a, b, o),
        Or => bin_op(|x, y| kernels::truth(x != 0.0 || y != 0.0), a, b, o),
        Eq => bin_op(|x, y| kernels::truth(x == y), a, b, o),
        Ne => bin_op(|x, y| kernels::truth(x != y), a, b, o),
        Lt => bin_op(|x, y| kernels::truth(x < y), a, b, o),
        Le => bin_op(|x, y| kernels::truth(x <= y), a, b, o),
        Gt => bin_op(|x, y| kernels::truth(x > y), a, b, o),
        Ge => bin_op(|x, y| kernels::truth(x >= y), a, b, o),
    }
}

fn arith2_closure(f: BinFn, g: BinFn, left: bool, args: [usize; 3], o: usize) -> Closure {
    fn make<F, G>(f: F, g: G, left: bool, [a, b, c]: [usize; 3], o: usize) -> Closure
    where
        F: Fn(f64, f64) -> Result<f64, FaultCode> + Copy + Send + Sync + 'static,
        G: Fn(f64, f64) -> Result<f64, FaultCode> + Copy + Send + Sync + 'static,
    {
        if left {
            Box::new(move |s| {
                let t = match f(s[a], s[b]) {
                    Ok(t) => t,
                    Err(code) => return Err(raise(s, code)),
                };
                match g(t, s[c]) {
                    Ok(y) => {
                        s[o] = y;
                        Ok(())
                    }
                    Err(code) => Err(raise(s, code)),
                }
            })
        } else {
            Box::new(move |s| {
                let t = match f(s[a], s[b]) {
                    Ok(t) => t,
                    Err(code) => return Err(raise(s, code)),
                };
                match g(s[c], t) {
                    Ok(y) => {
                        s[o] = y;
                        Ok(())
                    }
                    Err(code) => Err(raise(s, code)),
                }
            })
        }
    }
    fn plus(x: f64, y: f64) -> Result<f64, FaultCode> {
        Ok(x + y)
    }
    fn minus(x: f64, y: f64) -> Result<f64, FaultCode> {
        Ok(x - y)
    }
    fn times(x: f64, y: f64) -> Result<f64, FaultCode> {
        Ok(x * y)
    }
    macro_rules! outer {
        ($f:expr) => {
            match g {
                BinFn::Add => make($f, plus, left, args, o),
                BinFn::Sub => make($f, minus, left, args, o),
                BinFn::Mul => make($f, times, left, args, o),
                _ => make($f, kernels::div, left, args, o),
            }
        };
    }
    match f {
        BinFn::Add => outer!(plus),
        BinFn::Sub => outer!(minus),
        BinFn::Mul => outer!(times),
        _ => outer!(kernels::div),
    }
}

fn copy_closure(n: usize, a: usize, o: usize) -> Closure {
    match n {
        1 => Box::new(move |s| {
            s[o] = s[a];
            Ok(())
        }),
        3 => Box::new(move |s| {
            let x = get::<3>(s, a);
            put(s, o, x);
            Ok(())
        }),
        _ => Box::new(move |s| {
            s.copy_within(a..a + n, o);
            Ok(())
        }),
    }
}

fn concat_closure(copies: &[(usize, usize, usize)]) -> Closure {
    if copies.iter().all(|c| c.2 == 1) {
        match *copies {
            [(a, x, _), (b, y, _)] => {
                return Box::new(move |s| {
                    let (va, vb) = (s[a], s[b]);
                    s[x] = va;
                    s[y] = vb;
                    Ok(())
                });
            }
            [(a, x, _), (b, y, _), (c, z, _)] => {
                return Box::new(move |s| {
                    let (va, vb, vc) = (s[a], s[b], s[c]);
                    s[x] = va;
                    s[y] = vb;
                    s[z] = vc;
                    Ok(())
                });
            }
            [(a, x, _), (b, y, _), (c, z, _), (d, w, _)] => {
                return Box::new(move |s| {
                    let (va, vb, vc, vd) = (s[a], s[b], s[c], s[d]);
                    s[x] = va;
                    s[y] = vb;
                    s[z] = vc;
                    s[w] = vd;
                    Ok(())
                });
            }
            _ => {}
        }
    }
    let copies: Box<[(usize, usize, usize)]> = copies.into();
    Box::new(move |s| {
        for &(from, to, len) in copies.iter() {
            if len == 1 {
                s[to] = s[from];
            } else {
                s.copy_within(from..from + len, to);
            }
        }
        Ok(())
    })
}

/// The closure of one op. The compiler has checked that every index the closure will touch
/// lies in the slot vector and that the output does not overlap an input.
pub(super) fn build(kind: Kind, w: &Wiring) -> Closure {
    let arg = |i: usize| w.args.get(i).copied().unwrap_or(0);
    let (a, b, c) = (arg(0), arg(1), arg(2));
    let o = w.out;
    match kind {
        Kind::Map(f, n) => map_closure(f, n as usize, a, o),
        Kind::Bin(f) => bin_closure(f, a, b, o),
        Kind::Arith2(f, g, left) => arith2_closure(f, g, left, [a, b, c], o),
        Kind::Axpy3 { sub, div, left } => Box::new(move |s| {
            let f = s[a];
            let v = get::<3>(s, b);
            let y = get::<3>(s, c);
            let t = if div {
                if f == 0.0 {
                    return Err(raise(s, FaultCode::new(FaultKind::DivisionByZero, v[0])));
                }
                [v[0] / f, v[1] / f, v[2] / f]
            } else {
                [f * v[0], f * v[1], f * v[2]]
            };
            let out = match (sub, left) {
                (false, _) => [t[0] + y[0], t[1] + y[1], t[2] + y[2]],
                (true, true) => [t[0] - y[0], t[1] - y[1], t[2] - y[2]],
                (true, false) => [y[0] - t[0], y[1] - t[1], y[2] - t[2]],
            };
            put(s, o, out);
            Ok(())
        }),
        Kind::PowInt(n) => pow_int_closure(n, a, o),
        Kind::PowHalf => try_map_op(kernels::pow_half, 1, a, o),
        Kind::AddN(n) => elementwise(n as usize, a, b, o, |x: f64, y: f64| x + y),
        Kind::SubN(n) => elementwise(n as usize, a, b, o, |x: f64, y: f64| x - y),
        Kind::Scale(n) => scale_closure(n as usize, a, b, o),
        Kind::DivN(n) => div_closure(n as usize, a, b, o),
        Kind::MinMax(is_max, _) => {
            let args: Box<[usize]> = w.args.into();
            let f = if is_max { kernels::max } else { kernels::min };
            Box::new(move |s| {
                let mut acc = s[args[0]];
                for &i in args.iter().skip(1) {
                    acc = f(acc, s[i]);
                }
                s[o] = acc;
                Ok(())
            })
        }
        Kind::Clamp => Box::new(move |s| {
            s[o] = kernels::clamp(s[a], s[b], s[c]);
            Ok(())
        }),
        Kind::Select(n) => select_closure(n as usize, a, b, c, o),
        Kind::Concat(_) => concat_closure(w.copies),
        Kind::Copy(n) => copy_closure(n as usize, a, o),
        Kind::MatVec(r, k) => mat_vec_closure(r as usize, k as usize, a, b, o),
        Kind::MatTVec(r, k) => mat_t_vec_closure(r as usize, k as usize, a, b, o),
        Kind::MatMat(r, k, cols) => mat_mat_closure(r as usize, k as usize, cols as usize, a, b, o),
        Kind::Norm(n) => match n {
            3 => Box::new(move |s| {
                s[o] = kernels::norm3(&get::<3>(s, a));
                Ok(())
            }),
            _ => {
                let n = n as usize;
                Box::new(move |s| {
                    s[o] = kernels::norm(&s[a..a + n]);
                    Ok(())
                })
            }
        },
        Kind::Dot(n) => match n {
            3 => Box::new(move |s| {
                s[o] = kernels::dot3(&get::<3>(s, a), &get::<3>(s, b));
                Ok(())
            }),
            _ => {
                let n = n as usize;
                Box::new(move |s| {
                    s[o] = kernels::dot(&s[a..a + n], &s[b..b + n]);
                    Ok(())
                })
            }
        },
        Kind::Cross => Box::new(move |s| {
            let v = kernels::cross3(&get::<3>(s, a), &get::<3>(s, b));
            put(s, o, v);
            Ok(())
        }),
        Kind::Normalize(n) => match n {
            3 => Box::new(move |s| {
                let v = kernels::normalize3(&get::<3>(s, a));
                put(s, o, v);
                Ok(())
            }),
            _ => {
                let n = n as usize;
                let ia = input(a, n, o, n);
                Box::new(move |s| {
                    let (before, out, after) = split_out(s, o, n);
                    kernels::normalize(view(before, after, ia), out);
                    Ok(())
                })
            }
        },
        Kind::Transpose(r, cols) => {
            let (r, cols) = (r as usize, cols as usize);
            if r == 3 && cols == 3 {
                Box::new(move |s| {
                    let m = get::<9>(s, a);
                    put(s, o, [m[0], m[3], m[6], m[1], m[4], m[7], m[2], m[5], m[8]]);
                    Ok(())
                })
            } else {
                let len = r * cols;
                let ia = input(a, len, o, len);
                Box::new(move |s| {
                    let (before, out, after) = split_out(s, o, len);
                    kernels::transpose(view(before, after, ia), r, cols, out);
                    Ok(())
                })
            }
        }
        Kind::Inv(n) => inv_closure(n as usize, a, o),
        Kind::Native(f) => native_closure(f, w.args, o),
        Kind::Det(n) => det_closure(n as usize, a, o),
        Kind::Trace(n) => {
            let n = n as usize;
            Box::new(move |s| {
                s[o] = kernels::trace(&s[a..a + n * n], n);
                Ok(())
            })
        }
        Kind::Diag(n) => {
            let n = n as usize;
            let len = n * n;
            let ia = input(a, n, o, len);
            Box::new(move |s| {
                let (before, out, after) = split_out(s, o, len);
                kernels::diag(view(before, after, ia), out);
                Ok(())
            })
        }
        Kind::Outer(r, cols) => {
            let (r, cols) = (r as usize, cols as usize);
            let len = r * cols;
            let (ia, ib) = (input(a, r, o, len), input(b, cols, o, len));
            Box::new(move |s| {
                let (before, out, after) = split_out(s, o, len);
                kernels::outer(view(before, after, ia), view(before, after, ib), out);
                Ok(())
            })
        }
        Kind::Skew => Box::new(move |s| {
            let m = kernels::skew3(&get::<3>(s, a));
            put(s, o, m);
            Ok(())
        }),
        Kind::Qmul => Box::new(move |s| {
            let q = kernels::qmul(&get::<4>(s, a), &get::<4>(s, b));
            put(s, o, q);
            Ok(())
        }),
        Kind::Qconj => Box::new(move |s| {
            let q = kernels::qconj(&get::<4>(s, a));
            put(s, o, q);
            Ok(())
        }),
        Kind::Qrot => Box::new(move |s| {
            let v = kernels::qrot(&get::<4>(s, a), &get::<3>(s, b));
            put(s, o, v);
            Ok(())
        }),
        Kind::Dcm => Box::new(move |s| {
            let m = kernels::dcm(&get::<4>(s, a));
            put(s, o, m);
            Ok(())
        }),
        Kind::QuatOf => Box::new(move |s| {
            let q = kernels::quat_of_dcm(&get::<9>(s, a));
            put(s, o, q);
            Ok(())
        }),
        Kind::Interp(n) => {
            let n = n as usize;
            let hint = w.aux;
            Box::new(move |s| {
                let mut last = s[hint] as usize;
                let y = kernels::interp(&s[a..a + n], &s[b..b + n], s[c], &mut last);
                s[hint] = last as f64;
                s[o] = y;
                Ok(())
            })
        }
    }
}

/// The compiled guard: go on when `(s[cond] != 0) == when`, else skip `len` steps.
pub(super) fn guard(cond: usize, when: bool, len: u32) -> Closure {
    Box::new(move |s| {
        if (s[cond] != 0.0) == when {
            Ok(())
        } else {
            Err(Stop::Skip(len))
        }
    })
}

fn pow_int_closure(n: i32, a: usize, o: usize) -> Closure {
    // powi's repeated squaring (`r = 1; a = x; while n { if n odd: r *= a; a *= a }`)
    // gives x·x for 2, x·(x·x) for 3, (x·x)·(x·x) for 4 and x·((x·x)·(x·x)) for 5: the
    // same bits as `kernels::pow_int`, without the call.
    match n {
        2 => Box::new(move |s| {
            let x = s[a];
            s[o] = x * x;
            Ok(())
        }),
        3 => Box::new(move |s| {
            let x = s[a];
            s[o] = x * (x * x);
            Ok(())
        }),
        4 => Box::new(move |s| {
            let x = s[a];
            s[o] = (x * x) * (x * x);
            Ok(())
        }),
        5 => Box::new(move |s| {
            let x = s[a];
            s[o] = x * ((x * x) * (x * x));
            Ok(())
        }),
        _ if n >= 0 => Box::new(move |s| {
            s[o] = s[a].powi(n);
            Ok(())
        }),
        _ => Box::new(move |s| match kernels::pow_int(s[a], n) {
            Ok(y) => {
                s[o] = y;
                Ok(())
            }
            Err(code) => Err(raise(s, code)),
        }),
    }
}

fn elementwise<F>(n: usize, a: usize, b: usize, o: usize, f: F) -> Closure
where
    F: Fn(f64, f64) -> f64 + Copy + Send + Sync + 'static,
{
    match n {
        1 => bin_op(f, a, b, o),
        3 => Box::new(move |s| {
            let x = get::<3>(s, a);
            let y = get::<3>(s, b);
            put(s, o, [f(x[0], y[0]), f(x[1], y[1]), f(x[2], y[2])]);
            Ok(())
        }),
        4 => Box::new(move |s| {
            let x = get::<4>(s, a);
            let y = get::<4>(s, b);
            put(
                s,
                o,
                [f(x[0], y[0]), f(x[1], y[1]), f(x[2], y[2]), f(x[3], y[3])],
            );
            Ok(())
        }),
        _ => Box::new(move |s| {
            for i in 0..n {
                s[o + i] = f(s[a + i], s[b + i]);
            }
            Ok(())
        }),
    }
}

fn scale_closure(n: usize, k: usize, x: usize, o: usize) -> Closure {
    match n {
        1 => bin_op(|k, x| k * x, k, x, o),
        3 => Box::new(move |s| {
            let f = s[k];
            let v = get::<3>(s, x);
            put(s, o, [f * v[0], f * v[1], f * v[2]]);
            Ok(())
        }),
        4 => Box::new(move |s| {
            let f = s[k];
            let v = get::<4>(s, x);
            put(s, o, [f * v[0], f * v[1], f * v[2], f * v[3]]);
            Ok(())
        }),
        _ => Box::new(move |s| {
            let f = s[k];
            for i in 0..n {
                s[o + i] = f * s[x + i];
            }
            Ok(())
        }),
    }
}

fn div_closure(n: usize, x: usize, k: usize, o: usize) -> Closure {
    match n {
        3 => Box::new(move |s| {
            let d = s[k];
            let v = get::<3>(s, x);
            if d == 0.0 {
                return Err(raise(s, FaultCode::new(FaultKind::DivisionByZero, v[0])));
            }
            put(s, o, [v[0] / d, v[1] / d, v[2] / d]);
            Ok(())
        }),
        _ => Box::new(move |s| {
            let d = s[k];
            if d == 0.0 {
                let first = s[x];
                return Err(raise(s, FaultCode::new(FaultKind::DivisionByZero, first)));
            }
            for i in 0..n {
                s[o + i] = s[x + i] / d;
            }
            Ok(())
        }),
    }
}

fn select_closure(n: usize, c: usize, a: usize, b: usize, o: usize) -> Closure {
    match n {
        1 => Box::new(move |s| {
            s[o] = if s[c] != 0.0 { s[a] } else { s[b] };
            Ok(())
        }),
        3 => Box::new(move |s| {
            let from = if s[c] != 0.0 { a } else { b };
            let v = get::<3>(s, from);
            put(s, o, v);
            Ok(())
        }),
        _ => Box::new(move |s| {
            let from = if s[c] != 0.0 { a } else { b };
            s.copy_within(from..from + n, o);
            Ok(())
        }),
    }
}

fn mat_vec_closure(r: usize, k: usize, m: usize, v: usize, o: usize) -> Closure {
    if r == 3 && k == 3 {
        return Box::new(move |s| {
            let y = kernels::mat3_vec3(&get::<9>(s, m), &get::<3>(s, v));
            put(s, o, y);
            Ok(())
        });
    }
    let (im, iv) = (input(m, r * k, o, r), input(v, k, o, r));
    Box::new(move |s| {
        let (before, out, after) = split_out(s, o, r);
        kernels::mat_vec(view(before, after, im), view(before, after, iv), out);
        Ok(())
    })
}

fn mat_t_vec_closure(r: usize, k: usize, m: usize, v: usize, o: usize) -> Closure {
    if r == 3 && k == 3 {
        return Box::new(move |s| {
            let y = kernels::mat3t_vec3(&get::<9>(s, m), &get::<3>(s, v));
            put(s, o, y);
            Ok(())
        });
    }
    // General sizes: transpose on the fly, in the order of `mat_vec` of the transpose.
    Box::new(move |s| {
        for j in 0..k {
            let mut sum = s[m + j] * s[v];
            for i in 1..r {
                sum += s[m + i * k + j] * s[v + i];
            }
            s[o + j] = sum;
        }
        Ok(())
    })
}

fn mat_mat_closure(r: usize, k: usize, c: usize, a: usize, b: usize, o: usize) -> Closure {
    if r == 3 && k == 3 && c == 3 {
        return Box::new(move |s| {
            let m = kernels::mat3_mat3(&get::<9>(s, a), &get::<9>(s, b));
            put(s, o, m);
            Ok(())
        });
    }
    let len = r * c;
    let (ia, ib) = (input(a, r * k, o, len), input(b, k * c, o, len));
    Box::new(move |s| {
        let (before, out, after) = split_out(s, o, len);
        kernels::mat_mat(
            view(before, after, ia),
            view(before, after, ib),
            r,
            k,
            c,
            out,
        );
        Ok(())
    })
}

/// A native primitive: its output and scratch in one split, its arguments around it.
fn native_closure(f: NativeFn, args: &[usize], o: usize) -> Closure {
    let n = super::native::out_len(f);
    let total = n + super::native::scratch_len(f);
    let inputs: Vec<In> = super::native::arg_lens(f)
        .iter()
        .zip(args)
        .map(|(len, arg)| input(*arg, *len, o, total))
        .collect();
    let tables = super::native::tables(f);
    Box::new(move |s| {
        let (before, out, after) = split_out(s, o, total);
        let (out, scratch) = out.split_at_mut(n);
        // At most five arguments (the primitives' documented lists): no allocation.
        let mut views: [&[f64]; 5] = [&[]; 5];
        for (view_slot, i) in views.iter_mut().zip(&inputs) {
            *view_slot = view(before, after, *i);
        }
        super::native::eval(f, &views[..inputs.len()], out, scratch, &tables);
        Ok(())
    })
}

fn inv_closure(n: usize, a: usize, o: usize) -> Closure {
    if n == 3 {
        return Box::new(move |s| match kernels::inv3(&get::<9>(s, a)) {
            Ok(m) => {
                put(s, o, m);
                Ok(())
            }
            Err(code) => Err(raise(s, code)),
        });
    }
    let len = n * n;
    let scratch = if n > 3 { len } else { 0 };
    let ia = input(a, len, o, len + scratch);
    Box::new(move |s| {
        let (before, out, after) = split_out(s, o, len + scratch);
        let (out, work) = out.split_at_mut(len);
        match kernels::inv(view(before, after, ia), n, out, work) {
            Ok(()) => Ok(()),
            Err(code) => Err(raise(s, code)),
        }
    })
}

fn det_closure(n: usize, a: usize, o: usize) -> Closure {
    match n {
        3 => Box::new(move |s| {
            s[o] = kernels::det3(&get::<9>(s, a));
            Ok(())
        }),
        0..=2 => Box::new(move |s| {
            s[o] = kernels::det(&s[a..a + n * n], n, &mut []);
            Ok(())
        }),
        _ => {
            let len = n * n;
            let ia = input(a, len, o, 1 + len);
            Box::new(move |s| {
                let (before, out, after) = split_out(s, o, 1 + len);
                let (value, work) = out.split_at_mut(1);
                value[0] = kernels::det(view(before, after, ia), n, work);
                Ok(())
            })
        }
    }
}
