//! The syntax tree of an expression.

use std::fmt;

/// A variable reference: `name`, or `scope.name` for another agent's variable.
#[derive(Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct VarRef {
    /// The agent id before the dot, if any.
    pub scope: Option<String>,
    /// The variable name.
    pub name: String,
}

impl VarRef {
    /// A plain (unscoped) variable reference.
    pub fn local(name: impl Into<String>) -> VarRef {
        VarRef {
            scope: None,
            name: name.into(),
        }
    }

    /// A reference `scope.name` to another agent's variable.
    pub fn scoped(scope: impl Into<String>, name: impl Into<String>) -> VarRef {
        VarRef {
            scope: Some(scope.into()),
            name: name.into(),
        }
    }
}

impl fmt::Display for VarRef {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.scope {
            Some(s) => write!(f, "{s}.{}", self.name),
            None => f.write_str(&self.name),
        }
    }
}

/// Built-in functions.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Func {
    Sin,
    Cos,
    Tan,
    Atan,
    Atan2,
    Exp,
    Ln,
    Sqrt,
    Abs,
    Min,
    Max,
}

impl Func {
    /// Look a function up by name.
    pub(crate) fn by_name(name: &str) -> Option<Func> {
        Some(match name {
            "sin" => Func::Sin,
            "cos" => Func::Cos,
            "tan" => Func::Tan,
            "atan" => Func::Atan,
            "atan2" => Func::Atan2,
            "exp" => Func::Exp,
            "ln" => Func::Ln,
            "sqrt" => Func::Sqrt,
            "abs" => Func::Abs,
            "min" => Func::Min,
            "max" => Func::Max,
            _ => return None,
        })
    }

    /// Number of arguments the function takes.
    pub(crate) fn arity(self) -> usize {
        match self {
            Func::Atan2 | Func::Min | Func::Max => 2,
            _ => 1,
        }
    }
}

/// Binary operators.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum BinOp {
    Add,
    Sub,
    Mul,
    Div,
    Pow,
    Lt,
    Le,
    Gt,
    Ge,
    Eq,
    Ne,
    And,
    Or,
}

impl BinOp {
    /// Whether this is one of the (non-associative) comparisons.
    pub(crate) fn is_comparison(self) -> bool {
        matches!(
            self,
            BinOp::Lt | BinOp::Le | BinOp::Gt | BinOp::Ge | BinOp::Eq | BinOp::Ne
        )
    }

    /// The operator as written.
    pub(crate) fn symbol(self) -> &'static str {
        match self {
            BinOp::Add => "+",
            BinOp::Sub => "-",
            BinOp::Mul => "*",
            BinOp::Div => "/",
            BinOp::Pow => "^",
            BinOp::Lt => "<",
            BinOp::Le => "<=",
            BinOp::Gt => ">",
            BinOp::Ge => ">=",
            BinOp::Eq => "==",
            BinOp::Ne => "!=",
            BinOp::And => "&&",
            BinOp::Or => "||",
        }
    }
}

/// The shape of a syntax-tree node.
#[derive(Clone, Debug, PartialEq)]
pub(crate) enum NodeKind {
    Num(f64),
    Var(VarRef),
    Neg(Box<Node>),
    Not(Box<Node>),
    Binary {
        op: BinOp,
        op_col: usize,
        lhs: Box<Node>,
        rhs: Box<Node>,
    },
    Call(Func, Vec<Node>),
}

/// A syntax-tree node; `col` is the 1-based column where it starts.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Node {
    pub col: usize,
    /// Height of the subtree (a leaf is 1), used to bound recursion.
    pub depth: usize,
    pub kind: NodeKind,
}

impl Node {
    /// Visit every variable reference, left to right, with its column.
    pub(crate) fn for_each_var(&self, f: &mut dyn FnMut(&VarRef, usize)) {
        match &self.kind {
            NodeKind::Num(_) => {}
            NodeKind::Var(v) => f(v, self.col),
            NodeKind::Neg(a) | NodeKind::Not(a) => a.for_each_var(f),
            NodeKind::Binary { lhs, rhs, .. } => {
                lhs.for_each_var(f);
                rhs.for_each_var(f);
            }
            NodeKind::Call(_, args) => args.iter().for_each(|a| a.for_each_var(f)),
        }
    }
}
