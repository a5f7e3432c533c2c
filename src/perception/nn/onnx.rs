//! An ONNX model decoded into its graph: nodes, float weights, the input and
//! the output. Only the fields the built-in engine reads are kept.

use std::collections::HashMap;

use super::proto::{fields, little_endian_f32, malformed, Wire};
use super::NetError;

/// A float tensor: its dimensions and its values (row-major).
#[derive(Clone, Debug, PartialEq)]
pub struct Tensor {
    /// The dimensions.
    pub dims: Vec<usize>,
    /// The values, `dims.iter().product()` of them.
    pub data: Vec<f32>,
}

/// One attribute of a node (only the kinds the engine reads).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Attribute {
    /// The attribute's name.
    pub name: String,
    /// An integer value.
    pub int: Option<i64>,
    /// A string value.
    pub string: Option<String>,
    /// A list of integers.
    pub ints: Vec<i64>,
}

/// One operator application.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Node {
    /// The node's name (may be empty).
    pub name: String,
    /// The operator (`Conv`, `Relu`, …).
    pub op: String,
    /// Its operator set domain (empty: the default ONNX one).
    pub domain: String,
    /// The names of its inputs (an empty name is an omitted optional input).
    pub inputs: Vec<String>,
    /// The names of its outputs.
    pub outputs: Vec<String>,
    /// Its attributes.
    pub attributes: Vec<Attribute>,
}

impl Node {
    /// The attribute `name`, if the node has it.
    pub fn attribute(&self, name: &str) -> Option<&Attribute> {
        self.attributes.iter().find(|a| a.name == name)
    }

    /// How the node is named in errors: its name, or its operator and first output.
    pub fn label(&self) -> String {
        if self.name.is_empty() {
            format!(
                "{} node '{}'",
                self.op,
                self.outputs.first().map_or("", |s| s.as_str())
            )
        } else {
            format!("{} node '{}'", self.op, self.name)
        }
    }
}

/// A decoded ONNX model: the graph in topological order.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Model {
    /// The nodes, in the file's (topological) order.
    pub nodes: Vec<Node>,
    /// The initialisers (weights and constant inputs) by name.
    pub weights: HashMap<String, Tensor>,
    /// The graph's inputs that are not initialisers.
    pub inputs: Vec<String>,
    /// The graph's outputs.
    pub outputs: Vec<String>,
}

impl Model {
    /// Decode the bytes of an `.onnx` file.
    pub fn decode(bytes: &[u8]) -> Result<Model, NetError> {
        let mut graph = None;
        for f in fields(bytes, "model") {
            if let (7, v) = f? {
                graph = Some(v.bytes("model.graph")?);
            }
        }
        let graph =
            graph.ok_or_else(|| NetError("not a valid ONNX model: it has no graph".into()))?;
        let mut m = Model::default();
        let mut declared = Vec::new();
        for f in fields(graph, "graph") {
            match f? {
                (1, v) => m.nodes.push(node(v.bytes("graph.node")?)?),
                (5, v) => {
                    let (name, t) = tensor(v.bytes("graph.initializer")?)?;
                    m.weights.insert(name, t);
                }
                (11, v) => declared.push(value_name(v.bytes("graph.input")?)?),
                (12, v) => m.outputs.push(value_name(v.bytes("graph.output")?)?),
                _ => {}
            }
        }
        m.inputs = declared
            .into_iter()
            .filter(|n| !m.weights.contains_key(n))
            .collect();
        Ok(m)
    }
}

/// The `name` of a `ValueInfoProto`.
fn value_name(b: &[u8]) -> Result<String, NetError> {
    for f in fields(b, "value info") {
        if let (1, v) = f? {
            return v.string("value info name");
        }
    }
    Err(malformed("value info (no name)"))
}

fn node(b: &[u8]) -> Result<Node, NetError> {
    let mut n = Node::default();
    for f in fields(b, "node") {
        match f? {
            (1, v) => n.inputs.push(v.string("node input")?),
            (2, v) => n.outputs.push(v.string("node output")?),
            (3, v) => n.name = v.string("node name")?,
            (4, v) => n.op = v.string("node op_type")?,
            (5, v) => n.attributes.push(attribute(v.bytes("node attribute")?)?),
            (7, v) => n.domain = v.string("node domain")?,
            _ => {}
        }
    }
    Ok(n)
}

fn attribute(b: &[u8]) -> Result<Attribute, NetError> {
    let mut a = Attribute::default();
    for f in fields(b, "attribute") {
        match f? {
            (1, v) => a.name = v.string("attribute name")?,
            (3, v) => a.int = Some(v.int("attribute i")?),
            (4, v) => a.string = Some(v.string("attribute s")?),
            (8, v) => v.ints("attribute ints", &mut a.ints)?,
            _ => {}
        }
    }
    Ok(a)
}

/// ONNX's element type code for 32-bit floats.
const FLOAT: i64 = 1;

fn tensor(b: &[u8]) -> Result<(String, Tensor), NetError> {
    let (mut name, mut dims, mut kind) = (String::new(), Vec::new(), FLOAT);
    let (mut floats, mut raw) = (Vec::new(), None);
    for f in fields(b, "tensor") {
        match f? {
            (1, v) => v.ints("tensor dims", &mut dims)?,
            (2, v) => kind = v.int("tensor data_type")?,
            (4, v) => v.floats("tensor float_data", &mut floats)?,
            (8, v) => name = v.string("tensor name")?,
            (9, Wire::Bytes(r)) => raw = Some(r),
            (9, _) => return Err(malformed("tensor raw_data")),
            _ => {}
        }
    }
    if kind != FLOAT {
        return Err(NetError(format!(
            "initializer '{name}' has element type {kind}; the built-in engine reads float (1) tensors only"
        )));
    }
    let dims: Vec<usize> = dims
        .iter()
        .map(|&d| usize::try_from(d).map_err(|_| malformed("tensor dims")))
        .collect::<Result<_, _>>()?;
    let data = match raw {
        Some(r) => little_endian_f32(r, "tensor raw_data")?,
        None => floats,
    };
    if data.len() != dims.iter().product::<usize>() {
        return Err(NetError(format!(
            "initializer '{name}': {} values for dimensions {dims:?}",
            data.len()
        )));
    }
    Ok((name, Tensor { dims, data }))
}
