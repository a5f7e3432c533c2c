//! The built-in engine against a direct (f64, loop-by-loop) reading of the
//! same ONNX operators, on the committed networks and on hand-made graphs
//! whose padding, strides and scales are uneven.

use std::collections::HashMap;

use super::onnx::{Attribute, Model, Node, Tensor};
use super::{BuiltinNet, Net, Plan};

const LOCATOR: &[u8] = include_bytes!("../../../models/runway-locator.onnx");
const DETECTOR: &[u8] = include_bytes!("../../../models/runway-keypoints.onnx");

/// A deterministic input with structure at every scale (values in [0, 1]).
fn input(len: usize, seed: u64) -> Vec<f32> {
    let mut s = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    (0..len)
        .map(|i| {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            let smooth = 0.5 + 0.4 * ((i as f64) * 0.013).sin();
            (0.7 * smooth + 0.3 * (s >> 11) as f64 / (1u64 << 53) as f64) as f32
        })
        .collect()
}

/// A tensor with its shape `[c, h, w]`, in f64.
type Value = (Vec<f64>, [usize; 3]);

fn ints(n: &Node, name: &str, default: &[i64]) -> Vec<usize> {
    n.attribute(name)
        .map_or(default.to_vec(), |a| a.ints.clone())
        .iter()
        .map(|&v| v as usize)
        .collect()
}

/// The model evaluated operator by operator, as the ONNX specification reads.
fn reference(m: &Model, x: &[f32], shape: [usize; 3]) -> Vec<f64> {
    let mut env: HashMap<String, Value> = HashMap::new();
    env.insert(
        m.inputs[0].clone(),
        (x.iter().map(|&v| f64::from(v)).collect(), shape),
    );
    for n in &m.nodes {
        let (a, [c, h, w]) = env[&n.inputs[0]].clone();
        let out = match n.op.as_str() {
            "Conv" => {
                let wt = &m.weights[&n.inputs[1]];
                let b = &m.weights[&n.inputs[2]];
                let [co, ci, kh, kw] = [wt.dims[0], wt.dims[1], wt.dims[2], wt.dims[3]];
                let (s, p) = (ints(n, "strides", &[1, 1]), ints(n, "pads", &[0, 0, 0, 0]));
                let ho = (h + p[0] + p[2] - kh) / s[0] + 1;
                let wo = (w + p[1] + p[3] - kw) / s[1] + 1;
                let mut o = vec![0.0; co * ho * wo];
                for oc in 0..co {
                    for y in 0..ho {
                        for xx in 0..wo {
                            let mut acc = f64::from(b.data[oc]);
                            for ic in 0..ci {
                                for ky in 0..kh {
                                    for kx in 0..kw {
                                        let iy = (y * s[0] + ky) as isize - p[0] as isize;
                                        let ix = (xx * s[1] + kx) as isize - p[1] as isize;
                                        if iy >= 0
                                            && ix >= 0
                                            && (iy as usize) < h
                                            && (ix as usize) < w
                                        {
                                            let wv = wt.data[((oc * ci + ic) * kh + ky) * kw + kx];
                                            acc += f64::from(wv)
                                                * a[(ic * h + iy as usize) * w + ix as usize];
                                        }
                                    }
                                }
                            }
                            o[(oc * ho + y) * wo + xx] = acc;
                        }
                    }
                }
                (o, [co, ho, wo])
            }
            "Relu" => (a.iter().map(|v| v.max(0.0)).collect(), [c, h, w]),
            "Identity" => (a, [c, h, w]),
            "Concat" => {
                let mut o = Vec::new();
                let mut ct = 0;
                for i in &n.inputs {
                    o.extend_from_slice(&env[i].0);
                    ct += env[i].1[0];
                }
                (o, [ct, h, w])
            }
            "Resize" => {
                let sc = &m.weights[&n.inputs[2]].data;
                let (ho, wo) = (
                    (h as f64 * f64::from(sc[2])).floor() as usize,
                    (w as f64 * f64::from(sc[3])).floor() as usize,
                );
                let mut o = Vec::new();
                for ch in 0..c {
                    for y in 0..ho {
                        for xx in 0..wo {
                            let iy = ((y as f64 / f64::from(sc[2])).floor() as usize).min(h - 1);
                            let ix = ((xx as f64 / f64::from(sc[3])).floor() as usize).min(w - 1);
                            o.push(a[(ch * h + iy) * w + ix]);
                        }
                    }
                }
                (o, [c, ho, wo])
            }
            op => panic!("the reference has no {op}"),
        };
        env.insert(n.outputs[0].clone(), out);
    }
    env.remove(&m.outputs[0]).unwrap().0
}

/// The largest difference between engine and reference, relative to the largest |reference value|.
fn worst(engine: &[f32], reference: &[f64]) -> f64 {
    assert_eq!(engine.len(), reference.len());
    let scale = reference.iter().fold(1f64, |m, v| m.max(v.abs()));
    engine
        .iter()
        .zip(reference)
        .map(|(&e, &r)| (f64::from(e) - r).abs() / scale)
        .fold(0.0, f64::max)
}

#[test]
fn the_committed_networks_match_the_operator_by_operator_reading() {
    for (bytes, shape) in [(LOCATOR, [1, 3, 120, 160]), (DETECTOR, [1, 3, 96, 96])] {
        let model = Model::decode(bytes).unwrap();
        let net = BuiltinNet::load(bytes, shape).unwrap();
        for seed in 1..=3 {
            let x = input(shape.iter().product(), seed);
            let got = net.run(&x).unwrap();
            let want = reference(&model, &x, [shape[1], shape[2], shape[3]]);
            let err = worst(&got, &want);
            assert!(err < 1e-5, "{shape:?} seed {seed}: relative error {err:e}");
            // The outputs are not trivial: they vary across the map.
            let (lo, hi) = want
                .iter()
                .fold((f64::MAX, f64::MIN), |(l, h), &v| (l.min(v), h.max(v)));
            assert!(hi - lo > 0.1, "{shape:?}: flat output");
        }
    }
}

fn attr_ints(name: &str, v: &[i64]) -> Attribute {
    Attribute {
        name: name.into(),
        ints: v.to_vec(),
        ..Default::default()
    }
}

fn attr_str(name: &str, v: &str) -> Attribute {
    Attribute {
        name: name.into(),
        string: Some(v.into()),
        ..Default::default()
    }
}

fn node(op: &str, inputs: &[&str], output: &str, attributes: Vec<Attribute>) -> Node {
    Node {
        op: op.into(),
        inputs: inputs.iter().map(|s| s.to_string()).collect(),
        outputs: vec![output.into()],
        attributes,
        ..Default::default()
    }
}

fn weights(dims: &[usize], seed: u64) -> Tensor {
    let n = dims.iter().product();
    Tensor {
        dims: dims.to_vec(),
        data: input(n, seed).iter().map(|v| v - 0.5).collect(),
    }
}

/// Uneven padding and strides, a 3x2 kernel, a pointwise convolution, a
/// non-integer nearest resize and a concatenation, on a 7x9 input.
fn uneven() -> Model {
    let mut m = Model {
        inputs: vec!["x".into()],
        outputs: vec!["y".into()],
        ..Default::default()
    };
    for (name, t) in [
        ("a.w", weights(&[5, 2, 3, 2], 7)),
        ("a.b", weights(&[5], 8)),
        ("p.w", weights(&[4, 5, 1, 1], 9)),
        ("p.b", weights(&[4], 10)),
        (
            "s",
            Tensor {
                dims: vec![4],
                data: vec![1.0, 1.0, 1.5, 2.0],
            },
        ),
    ] {
        m.weights.insert(name.into(), t);
    }
    let resize = vec![
        attr_str("mode", "nearest"),
        attr_str("coordinate_transformation_mode", "asymmetric"),
        attr_str("nearest_mode", "floor"),
    ];
    m.nodes = vec![
        node(
            "Conv",
            &["x", "a.w", "a.b"],
            "a",
            vec![
                attr_ints("kernel_shape", &[3, 2]),
                attr_ints("pads", &[0, 1, 2, 2]),
                attr_ints("strides", &[2, 3]),
            ],
        ),
        node("Relu", &["a"], "ar", vec![]),
        node("Conv", &["ar", "p.w", "p.b"], "p", vec![]),
        node(
            "Concat",
            &["p", "ar"],
            "j",
            vec![Attribute {
                name: "axis".into(),
                int: Some(1),
                ..Default::default()
            }],
        ),
        node("Resize", &["j", "", "s"], "r", resize),
        node("Identity", &["r"], "y", vec![]),
    ];
    m
}

#[test]
fn uneven_padding_strides_and_scales_match_the_reading() {
    let m = uneven();
    let plan = Plan::compile(&m, [1, 2, 7, 9]).unwrap();
    // Conv: (7 + 2 − 3)/2 + 1 = 4 rows, (9 + 3 − 2)/3 + 1 = 4 columns; resize: 6 x 8; 9 channels.
    assert_eq!(plan.output_shape(), [9, 6, 8]);
    let x = input(2 * 7 * 9, 11);
    let err = worst(&plan.run(&x).unwrap(), &reference(&m, &x, [2, 7, 9]));
    assert!(err < 1e-6, "relative error {err:e}");
}

#[test]
fn what_the_engine_cannot_run_is_a_clear_error_naming_the_node() {
    let mut m = uneven();
    m.nodes[1].op = "Sigmoid".into();
    let e = Plan::compile(&m, [1, 2, 7, 9]).unwrap_err().0;
    assert!(
        e.contains("Sigmoid") && e.contains("'ar'") && e.contains("onnxruntime"),
        "{e}"
    );

    let mut m = uneven();
    m.nodes[0].attributes.push(Attribute {
        name: "group".into(),
        int: Some(2),
        ..Default::default()
    });
    let e = Plan::compile(&m, [1, 2, 7, 9]).unwrap_err().0;
    assert!(e.contains("group 2"), "{e}");

    let mut m = uneven();
    m.nodes[4].attributes[1] = attr_str("coordinate_transformation_mode", "half_pixel");
    let e = Plan::compile(&m, [1, 2, 7, 9]).unwrap_err().0;
    assert!(e.contains("half_pixel"), "{e}");

    let e = Plan::compile(&uneven(), [1, 3, 7, 9]).unwrap_err().0;
    assert!(e.contains("2 input channels, the input has 3"), "{e}");

    let plan = Plan::compile(&uneven(), [1, 2, 7, 9]).unwrap();
    let e = plan.run(&[0.0; 5]).unwrap_err().0;
    assert!(e.contains("input of 5 values"), "{e}");
}

#[test]
fn a_truncated_or_foreign_file_is_an_error_not_a_panic() {
    for cut in [1, 10, 100, 1000, DETECTOR.len() / 2, DETECTOR.len() - 1] {
        assert!(
            BuiltinNet::load(&DETECTOR[..cut], [1, 3, 96, 96]).is_err(),
            "cut at {cut}"
        );
    }
    let e = BuiltinNet::load(b"{\"not\": \"onnx\"}", [1, 3, 96, 96])
        .unwrap_err()
        .0;
    assert!(e.contains("ONNX"), "{e}");
}

#[test]
fn two_networks_taking_turns_on_a_thread_give_the_same_bits() {
    // The buffers kept between runs are shared by every network on a thread
    // and only grow: a run must not read what another left behind.
    let loc = BuiltinNet::load(LOCATOR, [1, 3, 120, 160]).unwrap();
    let det = BuiltinNet::load(DETECTOR, [1, 3, 96, 96]).unwrap();
    let (l1, l2) = (input(3 * 120 * 160, 21), input(3 * 120 * 160, 22));
    let (d1, d2) = (input(3 * 96 * 96, 23), input(3 * 96 * 96, 24));
    let first = (det.run(&d1).unwrap(), loc.run(&l1).unwrap());
    for _ in 0..3 {
        loc.run(&l2).unwrap();
        det.run(&d2).unwrap();
        let again = (det.run(&d1).unwrap(), loc.run(&l1).unwrap());
        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&again.0), bits(&first.0));
        assert_eq!(bits(&again.1), bits(&first.1));
    }
}

/// One convolution of `weights` dims `[o, i, kh, kw]` with `pads` and `strides`.
fn one_conv(dims: [usize; 4], pads: [i64; 4], strides: [i64; 2]) -> Model {
    let mut m = Model {
        inputs: vec!["x".into()],
        outputs: vec!["y".into()],
        ..Default::default()
    };
    m.weights.insert("w".into(), weights(&dims, 31));
    m.weights.insert("b".into(), weights(&dims[..1], 32));
    m.nodes = vec![node(
        "Conv",
        &["x", "w", "b"],
        "y",
        vec![
            attr_ints("kernel_shape", &[dims[2] as i64, dims[3] as i64]),
            attr_ints("pads", &pads),
            attr_ints("strides", &strides),
        ],
    )];
    m
}

#[test]
fn kernels_wider_than_the_input_and_long_strides_read_only_the_padding() {
    // A 1-wide input: every kernel column but one falls in the padding.
    for (dims, pads, strides, shape) in [
        ([2, 1, 1, 5], [0, 2, 0, 2], [1, 1], [1, 3, 1]),
        ([2, 1, 3, 3], [1, 1, 1, 1], [3, 3], [1, 4, 1]),
        ([3, 2, 2, 4], [0, 3, 1, 0], [1, 2], [2, 3, 2]),
    ] {
        let m = one_conv(dims, pads, strides);
        let plan = Plan::compile(&m, [1, shape[0], shape[1], shape[2]]).unwrap();
        let x = input(shape.iter().product(), 33);
        let err = worst(&plan.run(&x).unwrap(), &reference(&m, &x, shape));
        assert!(
            err < 1e-6,
            "{dims:?} {pads:?} {strides:?}: relative error {err:e}"
        );
    }
}

#[test]
fn outputs_that_would_be_empty_or_huge_are_errors_at_load_time() {
    let e = Plan::compile(&one_conv([1, 1, 5, 5], [1, 1, 1, 1], [1, 1]), [1, 1, 2, 2])
        .unwrap_err()
        .0;
    assert!(e.contains("does not fit"), "{e}");
    let e = Plan::compile(
        &one_conv([1, 1, 1, 1], [0, 0, i64::MAX, 0], [1, 1]),
        [1, 1, 2, 2],
    )
    .unwrap_err()
    .0;
    assert!(e.contains("does not fit") || e.contains("values"), "{e}");
    for scale in [0.1, f32::INFINITY, 1e30] {
        let mut m = uneven();
        m.weights.get_mut("s").unwrap().data = vec![1.0, 1.0, scale, 2.0];
        let e = Plan::compile(&m, [1, 2, 7, 9]).unwrap_err().0;
        assert!(e.contains("scales give"), "{scale}: {e}");
    }
    let e = Plan::compile(&uneven(), [1, 2, 0, 9]).unwrap_err().0;
    assert!(e.contains("need 1 to"), "{e}");
}
