//! A decoded model compiled for one input shape: every tensor's shape known,
//! each `Conv` followed by its `Relu` fused, the steps in order.

use std::collections::HashMap;

use super::conv::Conv;
use super::onnx::{Model, Node};
use super::{Chw, NetError};

/// What one step computes.
#[derive(Clone, Debug)]
enum Op {
    /// A convolution, with its `Relu` fused when it has one.
    Conv(Conv),
    /// `max(x, 0)`.
    Relu,
    /// Nearest-neighbour resize: the source row of each output row and the
    /// source column of each output column.
    Resize { rows: Vec<usize>, cols: Vec<usize> },
    /// Concatenation along the channels.
    Concat,
    /// A copy (`Identity`).
    Identity,
}

/// One step: an operation from slots to a slot.
#[derive(Clone, Debug)]
struct Step {
    op: Op,
    inputs: Vec<usize>,
    output: usize,
}

/// Most values one tensor of a plan may hold (2^28 floats, 1 GiB).
const MAX_VALUES: usize = 1 << 28;

/// A model ready to run on inputs of one shape `[1, c, h, w]`.
#[derive(Clone, Debug)]
pub struct Plan {
    steps: Vec<Step>,
    shapes: Vec<Chw>,
    input: usize,
    output: usize,
}

impl Plan {
    /// Compile `model` for inputs of `shape` (`[1, c, h, w]`: one image at a time).
    pub fn compile(model: &Model, shape: [usize; 4]) -> Result<Plan, NetError> {
        if shape[0] != 1 {
            return Err(NetError(format!(
                "the built-in engine runs one image at a time (batch 1), not {}",
                shape[0]
            )));
        }
        let [input] = model.inputs.as_slice() else {
            return Err(NetError(format!(
                "the built-in engine needs a model with one input, not {}",
                model.inputs.len()
            )));
        };
        let [output] = model.outputs.as_slice() else {
            return Err(NetError(format!(
                "the built-in engine needs a model with one output, not {}",
                model.outputs.len()
            )));
        };
        let mut c = Compiler {
            model,
            slots: HashMap::new(),
            shapes: Vec::new(),
            steps: Vec::new(),
        };
        let input = c.define(input, [shape[1], shape[2], shape[3]])?;
        let mut k = 0;
        while k < model.nodes.len() {
            k += c.node(k)?;
        }
        let output = c.slot(output, "the graph's output")?;
        Ok(Plan {
            steps: c.steps,
            shapes: c.shapes,
            input,
            output,
        })
    }

    /// The number of values an input holds.
    pub fn input_len(&self) -> usize {
        self.shapes[self.input].iter().product()
    }

    /// The output's shape `[c, h, w]`.
    pub fn output_shape(&self) -> Chw {
        self.shapes[self.output]
    }

    /// Run on one input (row-major `[1, c, h, w]`); the output row-major too.
    pub fn run(&self, input: &[f32]) -> Result<Vec<f32>, NetError> {
        if input.len() != self.input_len() {
            return Err(NetError(format!(
                "input of {} values, the network takes {:?} = {}",
                input.len(),
                self.shapes[self.input],
                self.input_len()
            )));
        }
        let mut pool = POOL.take();
        // Grown, never shrunk: another network's buffers stay for its next run.
        if pool.len() < self.shapes.len() + 1 {
            pool.resize_with(self.shapes.len() + 1, Vec::new);
        }
        let (scratch, values) = pool.split_at_mut(1);
        for s in &self.steps {
            let shape = self.shapes[s.output];
            let mut buffer = std::mem::take(&mut values[s.output]);
            // Grown, never shrunk (the step writes every value it keeps):
            // no zeroing and no fresh pages from one run to the next, even
            // when two networks take turns on a thread.
            let len = shape.iter().product();
            if buffer.len() < len {
                buffer.resize(len, 0.0);
            }
            let out = &mut buffer[..len];
            let value = |i: usize| {
                if i == self.input {
                    input
                } else {
                    &values[i][..self.shapes[i].iter().product()]
                }
            };
            let first = value(s.inputs[0]);
            let in_shape = self.shapes[s.inputs[0]];
            match &s.op {
                Op::Conv(conv) => conv.run(first, in_shape, out, shape, &mut scratch[0]),
                Op::Relu => out
                    .iter_mut()
                    .zip(first)
                    .for_each(|(o, &v)| *o = v.max(0.0)),
                Op::Identity => out.copy_from_slice(first),
                Op::Concat => {
                    let mut at = 0;
                    for &i in &s.inputs {
                        let v = value(i);
                        out[at..at + v.len()].copy_from_slice(v);
                        at += v.len();
                    }
                }
                Op::Resize { rows, cols } => {
                    let [c, h, w] = in_shape;
                    let (ho, wo) = (rows.len(), cols.len());
                    for ch in 0..c {
                        for (oy, &iy) in rows.iter().enumerate() {
                            let src = &first[(ch * h + iy) * w..][..w];
                            let dst = &mut out[(ch * ho + oy) * wo..][..wo];
                            dst.iter_mut().zip(cols).for_each(|(d, &ix)| *d = src[ix]);
                        }
                    }
                }
            }
            values[s.output] = buffer;
        }
        let result = if self.output == self.input {
            input.to_vec()
        } else {
            values[self.output][..self.shapes[self.output].iter().product()].to_vec()
        };
        POOL.set(pool);
        Ok(result)
    }
}

thread_local! {
    /// Each thread's buffers for the tensors of a run and the convolution's
    /// columns, kept between runs: a network's buffers have the same sizes
    /// every time, so a run neither zeroes them nor touches fresh pages.
    static POOL: std::cell::Cell<Vec<Vec<f32>>> = const { std::cell::Cell::new(Vec::new()) };
}

/// The state of compiling a model: tensor names to slots and their shapes.
struct Compiler<'m> {
    model: &'m Model,
    slots: HashMap<&'m str, usize>,
    shapes: Vec<Chw>,
    steps: Vec<Step>,
}

impl<'m> Compiler<'m> {
    /// A new slot for tensor `name` of `shape`: 1 to [`MAX_VALUES`] values.
    fn define(&mut self, name: &'m str, shape: Chw) -> Result<usize, NetError> {
        let len = shape.iter().try_fold(1usize, |a, &d| a.checked_mul(d));
        if !matches!(len, Some(1..=MAX_VALUES)) {
            return Err(NetError(format!(
                "tensor '{name}' would have shape {shape:?}: need 1 to {MAX_VALUES} values"
            )));
        }
        self.shapes.push(shape);
        let slot = self.shapes.len() - 1;
        self.slots.insert(name, slot);
        Ok(slot)
    }

    fn slot(&self, name: &str, what: &str) -> Result<usize, NetError> {
        self.slots.get(name).copied().ok_or_else(|| {
            NetError(format!("{what} '{name}' is not computed before it is used (or is a weight where a tensor is expected)"))
        })
    }

    fn weight(&self, node: &Node, k: usize) -> Result<&'m super::onnx::Tensor, NetError> {
        let name = node.inputs.get(k).map_or("", |s| s.as_str());
        self.model.weights.get(name).ok_or_else(|| {
            NetError(format!(
                "{}: input {k} ('{name}') must be a constant initializer for the built-in engine",
                node.label()
            ))
        })
    }

    /// Compile node `k` (and a `Relu` fused after it); the number of nodes used.
    fn node(&mut self, k: usize) -> Result<usize, NetError> {
        let model = self.model;
        let node = &model.nodes[k];
        if !node.domain.is_empty() && node.domain != "ai.onnx" {
            return Err(NetError(format!(
                "{}: operator domain '{}' is not supported by the built-in engine",
                node.label(),
                node.domain
            )));
        }
        let [out_name] = node.outputs.as_slice() else {
            return Err(NetError(format!(
                "{}: the built-in engine needs one output per node",
                node.label()
            )));
        };
        let first = self.slot(
            node.inputs.first().map_or("", |s| s.as_str()),
            &format!("{} input", node.label()),
        )?;
        let in_shape = self.shapes[first];
        let (op, inputs, shape, used) = match node.op.as_str() {
            "Conv" => {
                let w = self.weight(node, 1)?;
                let b = match node.inputs.get(2) {
                    Some(n) if !n.is_empty() => Some(self.weight(node, 2)?),
                    _ => None,
                };
                let mut conv = Conv::new(node, w, b, in_shape)?;
                let shape = conv.output_shape(in_shape);
                let (out, used): (&'m str, usize) = match model.nodes.get(k + 1) {
                    Some(next) if next.op == "Relu" && next.domain.is_empty() && next.inputs == node.outputs && next.outputs.len() == 1 && self.used_once(out_name) => {
                        conv.relu = true;
                        (&next.outputs[0], 2)
                    }
                    _ => (out_name, 1),
                };
                if conv.column_values(in_shape, shape).is_none_or(|n| n > MAX_VALUES) {
                    return Err(NetError(format!("{}: its columns would exceed {MAX_VALUES} values", node.label())));
                }
                let slot = self.define(out, shape)?;
                self.steps.push(Step { op: Op::Conv(conv), inputs: vec![first], output: slot });
                return Ok(used);
            }
            "Relu" => (Op::Relu, vec![first], in_shape, 1),
            "Identity" => (Op::Identity, vec![first], in_shape, 1),
            "Concat" => self.concat(node)?,
            "Resize" => {
                let (op, shape) = self.resize(node, in_shape)?;
                (op, vec![first], shape, 1)
            }
            other => {
                return Err(NetError(format!(
                    "{}: operator '{other}' is not supported by the built-in engine (Conv, Relu, Resize, Concat, Identity); run the model with --features onnxruntime and engine \"onnxruntime\"",
                    node.label()
                )))
            }
        };
        let slot = self.define(out_name, shape)?;
        self.steps.push(Step {
            op,
            inputs,
            output: slot,
        });
        Ok(used)
    }

    /// Whether tensor `name` is read by exactly one node and is not a graph output.
    fn used_once(&self, name: &str) -> bool {
        let reads: usize = self
            .model
            .nodes
            .iter()
            .map(|n| n.inputs.iter().filter(|i| *i == name).count())
            .sum();
        reads == 1 && !self.model.outputs.iter().any(|o| o == name)
    }

    fn concat(&self, node: &Node) -> Result<(Op, Vec<usize>, Chw, usize), NetError> {
        let Some(axis) = node.attribute("axis").and_then(|a| a.int) else {
            return Err(NetError(format!("{}: needs an integer axis", node.label())));
        };
        if axis != 1 && axis != -3 {
            return Err(NetError(format!(
                "{}: only concatenation along the channels (axis 1) is supported, not {axis}",
                node.label()
            )));
        }
        let mut inputs = Vec::new();
        let mut shape = [0, 0, 0];
        for name in &node.inputs {
            let s = self.slot(name, &format!("{} input", node.label()))?;
            let sh = self.shapes[s];
            if inputs.is_empty() {
                shape = [0, sh[1], sh[2]];
            } else if sh[1..] != shape[1..] {
                return Err(NetError(format!(
                    "{}: inputs of different sizes {:?} and {:?}",
                    node.label(),
                    &shape[1..],
                    &sh[1..]
                )));
            }
            shape[0] += sh[0];
            inputs.push(s);
        }
        Ok((Op::Concat, inputs, shape, 1))
    }

    fn resize(&self, node: &Node, [c, h, w]: Chw) -> Result<(Op, Chw), NetError> {
        let text = |name: &str| node.attribute(name).and_then(|a| a.string.clone());
        for (name, want, default) in [
            ("mode", "nearest", "nearest"),
            ("coordinate_transformation_mode", "asymmetric", "half_pixel"),
            ("nearest_mode", "floor", "round_prefer_floor"),
        ] {
            let got = text(name).unwrap_or_else(|| default.to_string());
            if got != want {
                return Err(NetError(format!(
                    "{}: {name} '{got}' is not supported by the built-in engine (only {want})",
                    node.label()
                )));
            }
        }
        let scales = match node.inputs.get(2).filter(|n| !n.is_empty()) {
            Some(_) if node.inputs.get(3).is_none_or(|n| n.is_empty()) => self.weight(node, 2)?,
            _ => {
                return Err(NetError(format!(
                    "{}: needs constant scales (sizes are not supported by the built-in engine)",
                    node.label()
                )))
            }
        };
        let (sy, sx) = match scales.data.as_slice() {
            [1.0, 1.0, sy, sx] if *sy > 0.0 && *sx > 0.0 => (f64::from(*sy), f64::from(*sx)),
            other => {
                return Err(NetError(format!(
                    "{}: scales {other:?}: only [1, 1, sy, sx] with positive sy, sx are supported",
                    node.label()
                )))
            }
        };
        let (ho, wo) = ((h as f64 * sy).floor(), (w as f64 * sx).floor());
        if !(ho >= 1.0 && wo >= 1.0 && c as f64 * ho * wo <= MAX_VALUES as f64) {
            return Err(NetError(format!(
                "{}: scales give a {ho}x{wo} output (need 1 to {MAX_VALUES} values)",
                node.label()
            )));
        }
        let (ho, wo) = (ho as usize, wo as usize);
        let index = |n: usize, s: f64, len: usize| {
            (0..n)
                .map(|o| ((o as f64 / s).floor() as usize).min(len - 1))
                .collect()
        };
        Ok((
            Op::Resize {
                rows: index(ho, sy, h),
                cols: index(wo, sx, w),
            },
            [c, ho, wo],
        ))
    }
}
