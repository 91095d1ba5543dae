//! `expr` terms: any formula in `x` and `y`, parsed once by `evalexpr`.

use evalexpr::{
    Context, DefaultNumericTypes, EvalexprError, Node, Operator, Value, build_operator_tree, error::EvalexprResultValue,
};

/// The step of the central differences that give an `expr` term's gradient, metres.
///
/// `1e-6` balances truncation (`O(h^2)`) against cancellation (`O(eps / h)`) for
/// fields whose features are metres to hundreds of metres across.
pub const EXPR_GRADIENT_STEP_M: f64 = 1e-6;

/// The functions a formula may call (besides the operators `+ - * / ^`).
pub const EXPR_FUNCTIONS: [&str; 11] =
    ["sqrt", "abs", "exp", "ln", "log10", "sin", "cos", "tan", "atan2", "min", "max"];

/// A parsed formula in `x`, `y` and the time `t`.
#[derive(Debug, Clone)]
pub struct Expr {
    text: String,
    tree: Node<DefaultNumericTypes>,
    /// The time `t` is bound to (0 at rest), the origin the formula's `x` and `y` are
    /// taken from (a moving term's), and the factor its value is multiplied by (a
    /// strength that changes): see [`Expr::at`].
    time: Time,
}

/// What [`Expr::at`] binds.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Time {
    t: f64,
    origin: [f64; 2],
    factor: f64,
}

impl Time {
    const REST: Time = Time { t: 0.0, origin: [0.0, 0.0], factor: 1.0 };
}

/// The variables and functions a formula sees.
struct Vars {
    x: Value<DefaultNumericTypes>,
    y: Value<DefaultNumericTypes>,
    t: Value<DefaultNumericTypes>,
    pi: Value<DefaultNumericTypes>,
    e: Value<DefaultNumericTypes>,
}

fn float_arg(v: &Value<DefaultNumericTypes>) -> Result<f64, EvalexprError<DefaultNumericTypes>> {
    match v {
        Value::Float(x) => Ok(*x),
        Value::Int(i) => Ok(*i as f64),
        other => Err(EvalexprError::expected_float(other.clone())),
    }
}

fn pair_arg(v: &Value<DefaultNumericTypes>) -> Result<(f64, f64), EvalexprError<DefaultNumericTypes>> {
    match v {
        Value::Tuple(items) if items.len() == 2 => Ok((float_arg(&items[0])?, float_arg(&items[1])?)),
        other => Err(EvalexprError::expected_tuple(other.clone())),
    }
}

impl Context for Vars {
    type NumericTypes = DefaultNumericTypes;

    fn get_value(&self, identifier: &str) -> Option<&Value<DefaultNumericTypes>> {
        match identifier {
            "x" => Some(&self.x),
            "y" => Some(&self.y),
            "t" => Some(&self.t),
            "pi" => Some(&self.pi),
            "e" => Some(&self.e),
            _ => None,
        }
    }

    fn call_function(
        &self,
        identifier: &str,
        argument: &Value<DefaultNumericTypes>,
    ) -> EvalexprResultValue<DefaultNumericTypes> {
        let unary = |f: fn(f64) -> f64| float_arg(argument).map(|a| Value::Float(f(a)));
        match identifier {
            "sqrt" => unary(f64::sqrt),
            "abs" => unary(f64::abs),
            // Transcendentals from the pure-Rust `libm`, as everywhere in SANS: the same
            // bits on every machine (model.md, "Rounding freedom").
            "exp" => unary(libm::exp),
            "ln" => unary(libm::log),
            "log10" => unary(libm::log10),
            "sin" => unary(libm::sin),
            "cos" => unary(libm::cos),
            "tan" => unary(libm::tan),
            "atan2" => pair_arg(argument).map(|(y, x)| Value::Float(libm::atan2(y, x))),
            "min" => pair_arg(argument).map(|(a, b)| Value::Float(a.min(b))),
            "max" => pair_arg(argument).map(|(a, b)| Value::Float(a.max(b))),
            _ => Err(EvalexprError::FunctionIdentifierNotFound(identifier.to_string())),
        }
    }

    fn are_builtin_functions_disabled(&self) -> bool {
        true
    }

    fn set_builtin_functions_disabled(&mut self, _disabled: bool) -> Result<(), EvalexprError<DefaultNumericTypes>> {
        Ok(())
    }
}

/// Integer literals become floats, so `1/2` is one half, as a researcher means it.
fn floats_only(node: &mut Node<DefaultNumericTypes>) {
    if let Operator::Const { value: Value::Int(i) } = node.operator() {
        let x = *i as f64;
        *node.operator_mut() = Operator::Const { value: Value::Float(x) };
    }
    for child in node.children_mut() {
        floats_only(child);
    }
}

/// `^` chains to the right, as in mathematics: `2^3^2` is `2^(3^2)`, 512 (`evalexpr`
/// parses it as `(2^3)^2`, whose brackets it keeps as a node of their own, so a power
/// written with brackets is left as it is).
fn powers_to_the_right(node: &mut Node<DefaultNumericTypes>) {
    for child in node.children_mut() {
        powers_to_the_right(child);
    }
    // `(a ^ b) ^ c`, with no brackets around `a ^ b`, becomes `a ^ (b ^ c)`; `b ^ c`
    // may chain in turn.
    while node.operator() == &Operator::Exp
        && node.children().len() == 2
        && node.children()[0].operator() == &Operator::Exp
        && node.children()[0].children().len() == 2
    {
        let children = node.children_mut();
        let (Some(c), Some(mut inner)) = (children.pop(), children.pop()) else { return };
        let (Some(b), Some(a)) = (inner.children_mut().pop(), inner.children_mut().pop()) else { return };
        children.extend([a, power_under_signs(b, c, inner)]);
    }
}

/// `b ^ c` in the (emptied) power node `power`, with the signs that begin `b` kept
/// outside it: `-x ^ c` is `-(x ^ c)`, so `2^-3^2` is `2^-(3^2)`, 2^-9.
fn power_under_signs(
    mut b: Node<DefaultNumericTypes>,
    c: Node<DefaultNumericTypes>,
    mut power: Node<DefaultNumericTypes>,
) -> Node<DefaultNumericTypes> {
    if b.operator() == &Operator::Neg && b.children().len() == 1 {
        let Some(x) = b.children_mut().pop() else { return b };
        let inside = power_under_signs(x, c, power);
        b.children_mut().push(inside);
        return b;
    }
    power.children_mut().extend([b, c]);
    powers_to_the_right(&mut power);
    power
}

impl Expr {
    /// Parses a formula and checks it evaluates to a number; the error says why not.
    pub fn parse(text: &str) -> Result<Self, String> {
        let mut tree =
            build_operator_tree::<DefaultNumericTypes>(text).map_err(|e| format!("cannot parse formula: {e}"))?;
        floats_only(&mut tree);
        powers_to_the_right(&mut tree);
        for name in tree.iter_variable_identifiers() {
            if !matches!(name, "x" | "y" | "t" | "pi" | "e") {
                return Err(format!("unknown variable `{name}` in formula (known: x, y, t, pi, e)"));
            }
        }
        for name in tree.iter_function_identifiers() {
            if !EXPR_FUNCTIONS.contains(&name) {
                let hint = sans_config::suggest(name, EXPR_FUNCTIONS)
                    .map(|s| format!("; did you mean `{s}`?"))
                    .unwrap_or_default();
                return Err(format!("unknown function `{name}` (known: {}){hint}", EXPR_FUNCTIONS.join(", ")));
            }
        }
        let expr = Self { text: text.to_string(), tree, time: Time::REST };
        expr.try_value([0.0, 0.0]).map_err(|e| format!("formula does not evaluate to a number: {e}"))?;
        Ok(expr)
    }

    /// The formula as written.
    #[must_use]
    pub fn text(&self) -> &str {
        &self.text
    }

    /// Whether the formula uses the time `t`.
    #[must_use]
    pub fn uses_time(&self) -> bool {
        self.tree.iter_variable_identifiers().any(|v| v == "t")
    }

    /// The formula at time `t`: `t` bound to it, `x` and `y` taken from `origin` (where
    /// a moving term's origin is then), the value times `factor`.
    #[must_use]
    pub fn at(&self, t: f64, origin: [f64; 2], factor: f64) -> Expr {
        Expr { time: Time { t, origin, factor }, ..self.clone() }
    }

    /// The value at `p`, or why it could not be computed.
    pub fn try_value(&self, p: [f64; 2]) -> Result<f64, String> {
        let time = self.time;
        let rest = time == Time::REST;
        let (x, y) = if rest { (p[0], p[1]) } else { (p[0] - time.origin[0], p[1] - time.origin[1]) };
        let vars = Vars {
            x: Value::Float(x),
            y: Value::Float(y),
            t: Value::Float(time.t),
            pi: Value::Float(std::f64::consts::PI),
            e: Value::Float(std::f64::consts::E),
        };
        let v = match self.tree.eval_with_context(&vars) {
            Ok(Value::Float(v)) => v,
            Ok(Value::Int(i)) => i as f64,
            Ok(other) => return Err(format!("expected a number, got {other}")),
            Err(e) => return Err(e.to_string()),
        };
        Ok(if rest { v } else { time.factor * v })
    }

    /// The value at `p`; NaN where the formula cannot be evaluated (the engine reports
    /// non-finite readings as a failed run, naming the step and robot).
    #[must_use]
    pub fn value(&self, p: [f64; 2]) -> f64 {
        self.try_value(p).unwrap_or(f64::NAN)
    }

    /// The gradient by central differences with step [`EXPR_GRADIENT_STEP_M`].
    #[must_use]
    pub fn gradient(&self, p: [f64; 2]) -> [f64; 2] {
        let h = EXPR_GRADIENT_STEP_M;
        [
            (self.value([p[0] + h, p[1]]) - self.value([p[0] - h, p[1]])) / (2.0 * h),
            (self.value([p[0], p[1] + h]) - self.value([p[0], p[1] - h])) / (2.0 * h),
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn precedence_and_constants() {
        let e = Expr::parse("-x^2").unwrap();
        assert_eq!(e.value([3.0, 0.0]), -9.0);
        let e = Expr::parse("1/2 * x + pi - e").unwrap();
        assert!((e.value([3.0, 0.0]) - (1.5 + std::f64::consts::PI - std::f64::consts::E)).abs() < 1e-15);
        let e = Expr::parse("atan2(y, x) + min(x, y) + max(x, y) + log10(100) + ln(e) + sqrt(abs(-4))").unwrap();
        let want = 2.0f64.atan2(3.0) + 2.0 + 3.0 + 2.0 + 1.0 + 2.0;
        assert!((e.value([3.0, 2.0]) - want).abs() < 1e-12);
        let e = Expr::parse("20 * sin(x / 50) * cos(y / 80)").unwrap();
        let g = e.gradient([10.0, 20.0]);
        let want = [20.0 / 50.0 * (0.2f64).cos() * (0.25f64).cos(), -20.0 / 80.0 * (0.2f64).sin() * (0.25f64).sin()];
        assert!((g[0] - want[0]).abs() < 1e-6 && (g[1] - want[1]).abs() < 1e-6, "{g:?} {want:?}");
    }

    #[test]
    fn powers_chain_to_the_right_and_bind_tighter_than_a_sign() {
        let value = |text: &str| Expr::parse(text).unwrap().value([2.0, 3.0]);
        assert_eq!(value("2^3^2"), 512.0);
        assert_eq!(value("x^y^2"), 512.0);
        assert_eq!(value("(2^3)^2"), 64.0);
        assert_eq!(value("2^(3^2)"), 512.0);
        assert_eq!(value("2^3^2^0"), 8.0);
        assert_eq!(value("2^2^3^0 * 3"), 12.0);
        assert_eq!(value("-2^2"), -4.0);
        assert_eq!(value("2^-1"), 0.5);
        // A sign in an exponent takes the power after it, as in mathematics.
        assert_eq!(value("2^-3^2"), 2f64.powi(-9));
        assert_eq!(value("2^--1^2"), 2.0);
        assert_eq!(value("2^-(3)^2"), 2f64.powi(-9));
        assert_eq!(value("(2^-3)^2"), 1.0 / 64.0);
        assert_eq!(value("-2^-2"), -0.25);
        assert_eq!(value("1 + x^2^2 / 4"), 5.0);
        assert_eq!(value("(x^2)^(y - 1)"), 16.0);
    }

    #[test]
    fn unknown_names_are_refused() {
        assert!(Expr::parse("z + 1").unwrap_err().contains("unknown variable `z`"));
        assert!(Expr::parse("sine(x)").unwrap_err().contains("did you mean `sin`"));
        assert!(Expr::parse("x +* 2").is_err());
    }
}
