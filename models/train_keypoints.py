#!/usr/bin/env python3
"""Train the AutoLand keypoint networks on views rendered by Versa and export
them to ONNX.

    cargo run --release -- keypoint-data --out data/keypoints --n 6000 --seed 1
    python3 models/train_keypoints.py data/keypoints --out models --epochs 14 --locator-epochs 12

Two small fully convolutional networks (see models/README.md):

* the locator sees the whole image shrunk 4x (3 x 120 x 160) and gives one
  heatmap (30 x 40) of the runway's centre, where the detector's crop goes;
* the detector, a small U-Net, sees a 96 x 96 full-resolution crop and gives
  14 keypoint heatmaps (48 x 48).

Heatmaps are logits of a spatial softmax trained by cross-entropy against a
Gaussian around the true position (masked for keypoints outside the crop).
Needs jax, numpy and onnx (pip install jax onnx); onnxruntime, if installed,
checks the exported graphs against the JAX forward pass.
"""

import argparse
import json
import math
import os
import time

import jax
import jax.numpy as jnp
import numpy as np

KEYPOINTS = 14
CROP = 96
DET_STRIDE = 2
LOC_H, LOC_W = 120, 160
LOC_STRIDE = 4
LOC_SCALE = 4

# Layers: (name, in, out, kernel, stride). Each is conv + ReLU unless it is a head.
LOCATOR = [
    ("l1", 3, 8, 3, 2),
    ("l2", 8, 16, 3, 2),
    ("l3", 16, 16, 3, 1),
    ("l4", 16, 16, 3, 1),
    ("head", 16, 1, 1, 1),
]
DETECTOR = [
    ("e1", 3, 24, 3, 2),  # 48
    ("e2", 24, 32, 3, 2),  # 24
    ("e3", 32, 32, 3, 1),
    ("e4", 32, 48, 3, 2),  # 12
    ("e5", 48, 48, 3, 1),
    ("e6", 48, 48, 3, 1),
    ("f1", 48 + 32, 32, 1, 1),  # 24, after upsampling e6 and joining e3
    ("d1", 32, 32, 3, 1),
    ("f2", 32 + 24, 16, 1, 1),  # 48, after upsampling d1 and joining e1
    ("d2", 16, 16, 3, 1),
    ("head", 16, KEYPOINTS, 1, 1),
]


def init(layers, key):
    params = {}
    for name, cin, cout, k, _ in layers:
        key, sub = jax.random.split(key)
        std = math.sqrt(2.0 / (cin * k * k))
        params[name] = {
            "w": std * jax.random.normal(sub, (cout, cin, k, k), jnp.float32),
            "b": jnp.zeros((cout,), jnp.float32),
        }
    return params


def conv(p, x, k, stride):
    pad = k // 2
    y = jax.lax.conv_general_dilated(
        x, p["w"], (stride, stride), ((pad, pad), (pad, pad)),
        dimension_numbers=("NCHW", "OIHW", "NCHW"))
    return y + p["b"][None, :, None, None]


def up2(x):
    return jnp.repeat(jnp.repeat(x, 2, axis=2), 2, axis=3)


def locator(params, x):
    spec = {n: (k, s) for n, _, _, k, s in LOCATOR}
    for name in ["l1", "l2", "l3", "l4"]:
        x = jax.nn.relu(conv(params[name], x, *spec[name]))
    return conv(params["head"], x, 1, 1)


def detector(params, x):
    spec = {n: (k, s) for n, _, _, k, s in DETECTOR}
    c = lambda name, v: jax.nn.relu(conv(params[name], v, *spec[name]))
    e1 = c("e1", x)
    e3 = c("e3", c("e2", e1))
    e6 = c("e6", c("e5", c("e4", e3)))
    d1 = c("d1", c("f1", jnp.concatenate([up2(e6), e3], axis=1)))
    d2 = c("d2", c("f2", jnp.concatenate([up2(d1), e1], axis=1)))
    return conv(params["head"], d2, 1, 1)


def gaussian_targets(u, v, h, w, stride, sigma):
    """Target distributions (N, K, h, w) for positions (N, K) in input px."""
    gx = (np.arange(w) + 0.5) * stride
    gy = (np.arange(h) + 0.5) * stride
    dx = (gx[None, None, None, :] - u[..., None, None]) / (sigma * stride)
    dy = (gy[None, None, :, None] - v[..., None, None]) / (sigma * stride)
    t = np.exp(-0.5 * (dx ** 2 + dy ** 2)).astype(np.float32)
    s = t.reshape(*t.shape[:2], -1).sum(-1)[..., None, None]
    return t / np.maximum(s, 1e-12)


def spatial_ce(logits, target, mask):
    n, k, h, w = logits.shape
    lp = jax.nn.log_softmax(logits.reshape(n, k, h * w), axis=-1)
    ce = -(target.reshape(n, k, h * w) * lp).sum(-1)
    return (ce * mask).sum() / jnp.maximum(mask.sum(), 1.0)


def adam(loss_fn, params, batches, epochs, lr, log, tag):
    flat, tree = jax.tree_util.tree_flatten(params)
    m = [jnp.zeros_like(p) for p in flat]
    v = [jnp.zeros_like(p) for p in flat]
    grad = jax.jit(jax.value_and_grad(loss_fn))

    @jax.jit
    def step(flat, m, v, g, t, lr_t):
        b1, b2 = 0.9, 0.999
        m = [b1 * mi + (1 - b1) * gi for mi, gi in zip(m, g)]
        v = [b2 * vi + (1 - b2) * gi * gi for vi, gi in zip(v, g)]
        mh = [mi / (1 - b1 ** t) for mi in m]
        vh = [vi / (1 - b2 ** t) for vi in v]
        flat = [p - lr_t * a / (jnp.sqrt(b) + 1e-8) for p, a, b in zip(flat, mh, vh)]
        return flat, m, v

    t = 0
    total = epochs * len(batches(0))
    for epoch in range(epochs):
        start, losses = time.time(), []
        for batch in batches(epoch):
            t += 1
            lr_t = lr * 0.5 * (1 + math.cos(math.pi * t / total))
            loss, g = grad(jax.tree_util.tree_unflatten(tree, flat), *batch)
            flat, m, v = step(flat, m, v, jax.tree_util.tree_leaves(g), t, lr_t)
            losses.append(float(loss))
        log(f"{tag} epoch {epoch + 1}/{epochs}: loss {np.mean(losses):.4f} ({time.time() - start:.0f} s)")
    return jax.tree_util.tree_unflatten(tree, flat)


def decode(logits, stride):
    """Arg-max refined by the soft-arg-max over a 5 x 5 window, as Versa decodes
    (src/perception/camera/keypoint.rs). Returns (N, K, 2) positions in input px
    and (N, K) confidences."""
    n, k, h, w = logits.shape
    flat = logits.reshape(n, k, -1)
    best = flat.argmax(-1)
    top = np.take_along_axis(flat, best[..., None], -1)
    p = np.exp(flat - top).reshape(n, k, h, w)
    total = p.reshape(n, k, -1).sum(-1)
    bi, bj = best // w, best % w
    out = np.zeros((n, k, 2))
    conf = np.zeros((n, k))
    for a in range(n):
        for b in range(k):
            i0, i1 = max(bi[a, b] - 2, 0), min(bi[a, b] + 2, h - 1)
            j0, j1 = max(bj[a, b] - 2, 0), min(bj[a, b] + 2, w - 1)
            win = p[a, b, i0:i1 + 1, j0:j1 + 1]
            jj, ii = np.meshgrid(np.arange(j0, j1 + 1) + 0.5, np.arange(i0, i1 + 1) + 0.5)
            mass = win.sum()
            out[a, b] = [(win * jj).sum() / mass * stride, (win * ii).sum() / mass * stride]
            conf[a, b] = mass / total[a, b]
    return out, conf


def export(params, layers, graph, name, in_shape, out_shape, path):
    """Write the network as an ONNX graph (opset 13) of Conv, Relu, Resize and Concat."""
    import onnx
    from onnx import TensorProto, helper, numpy_helper

    spec = {n: (k, s) for n, _, _, k, s in layers}
    inits, nodes = [], []
    for lname, p in params.items():
        inits.append(numpy_helper.from_array(np.asarray(p["w"]), f"{lname}.w"))
        inits.append(numpy_helper.from_array(np.asarray(p["b"]), f"{lname}.b"))

    def conv_node(lname, x, relu=True):
        k, s = spec[lname]
        pad = k // 2
        out = f"{lname}.conv"
        nodes.append(helper.make_node(
            "Conv", [x, f"{lname}.w", f"{lname}.b"], [out], kernel_shape=[k, k],
            strides=[s, s], pads=[pad, pad, pad, pad]))
        if relu:
            nodes.append(helper.make_node("Relu", [out], [lname]))
            return lname
        return out

    def up(x):
        if not any(i.name == "scales2" for i in inits):
            inits.append(numpy_helper.from_array(np.array([1, 1, 2, 2], np.float32), "scales2"))
        out = f"{x}.up"
        nodes.append(helper.make_node(
            "Resize", [x, "", "scales2"], [out], mode="nearest",
            coordinate_transformation_mode="asymmetric", nearest_mode="floor"))
        return out

    def cat(a, b, out):
        nodes.append(helper.make_node("Concat", [a, b], [out], axis=1))
        return out

    out = graph(conv_node, up, cat)
    nodes.append(helper.make_node("Identity", [out], ["heatmaps"]))
    g = helper.make_graph(
        nodes, name,
        [helper.make_tensor_value_info("image", TensorProto.FLOAT, ["N", *in_shape])],
        [helper.make_tensor_value_info("heatmaps", TensorProto.FLOAT, ["N", *out_shape])],
        inits)
    model = helper.make_model(g, opset_imports=[helper.make_opsetid("", 13)],
                              producer_name="versa models/train_keypoints.py")
    model.ir_version = 8
    onnx.checker.check_model(model)
    onnx.save(model, path)


def locator_graph(conv_node, up, cat):
    x = "image"
    for n in ["l1", "l2", "l3", "l4"]:
        x = conv_node(n, x)
    return conv_node("head", x, relu=False)


def detector_graph(conv_node, up, cat):
    e1 = conv_node("e1", "image")
    e3 = conv_node("e3", conv_node("e2", e1))
    e6 = conv_node("e6", conv_node("e5", conv_node("e4", e3)))
    d1 = conv_node("d1", conv_node("f1", cat(up(e6), e3, "j1")))
    d2 = conv_node("d2", conv_node("f2", cat(up(d1), e1, "j2")))
    return conv_node("head", d2, relu=False)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("data", help="directory written by `versa keypoint-data`")
    ap.add_argument("--out", default="models")
    ap.add_argument("--epochs", type=int, default=30)
    ap.add_argument("--locator-epochs", type=int, default=20)
    ap.add_argument("--batch", type=int, default=32)
    ap.add_argument("--lr", type=float, default=2e-3)
    ap.add_argument("--holdout", type=float, default=0.1, help="share of views kept for testing")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()

    meta = json.load(open(os.path.join(args.data, "meta.json")))
    n = meta["n"]
    crops = np.fromfile(os.path.join(args.data, "crops.u8"), np.uint8).reshape(n, 3, CROP, CROP)
    loc = np.fromfile(os.path.join(args.data, "locator.u8"), np.uint8).reshape(n, 3, LOC_H, LOC_W)
    labels = np.fromfile(os.path.join(args.data, "labels.f32"), np.float32).reshape(n, 2 + 3 * KEYPOINTS)
    centre = labels[:, :2]
    kp = labels[:, 2:].reshape(n, KEYPOINTS, 3)
    test = int(round(args.holdout * n))
    train = n - test
    log_lines = []

    def log(s):
        print(s, flush=True)
        log_lines.append(s)

    log(f"{n} views ({train} training, {test} held out), seed {meta['seed']}")
    det_t = gaussian_targets(kp[..., 0], kp[..., 1], CROP // DET_STRIDE, CROP // DET_STRIDE, DET_STRIDE, 1.0)
    mask = kp[..., 2].astype(np.float32)
    s = LOC_SCALE * LOC_STRIDE
    loc_t = gaussian_targets(centre[:, None, 0], centre[:, None, 1], LOC_H // LOC_STRIDE, LOC_W // LOC_STRIDE, s, 0.75)

    rng = np.random.default_rng(args.seed)
    key = jax.random.PRNGKey(args.seed)

    def batches_of(x, t, m):
        def make(epoch):
            order = rng.permutation(train)
            out = []
            for i in range(0, train - args.batch + 1, args.batch):
                idx = order[i:i + args.batch]
                out.append((jnp.asarray(x[idx], jnp.float32) / 255.0, jnp.asarray(t[idx]), jnp.asarray(m[idx])))
            return out
        return make

    start = time.time()
    lp = adam(lambda p, x, t, m: spatial_ce(locator(p, x), t, m), init(LOCATOR, key),
              batches_of(loc, loc_t, np.ones((n, 1), np.float32)), args.locator_epochs, args.lr, log, "locator")
    dp = adam(lambda p, x, t, m: spatial_ce(detector(p, x), t, m), init(DETECTOR, jax.random.split(key)[1]),
              batches_of(crops, det_t, mask), args.epochs, args.lr, log, "detector")
    minutes = (time.time() - start) / 60

    # Held-out accuracy, decoded as Versa decodes.
    ft = lambda f, p, x: np.concatenate([np.asarray(jax.jit(f)(p, jnp.asarray(x[i:i + 64], jnp.float32) / 255.0))
                                         for i in range(0, len(x), 64)])
    lo = ft(locator, lp, loc[train:])
    lpos, _ = decode(lo, s)
    lerr = np.linalg.norm(lpos[:, 0] - centre[train:], axis=-1)
    do = ft(detector, dp, crops[train:])
    dpos, conf = decode(do, DET_STRIDE)
    vis = kp[train:, :, 2] > 0
    derr = np.linalg.norm(dpos - kp[train:, :, :2], axis=-1)[vis]
    dconf = conf[vis]
    stats = {
        "views": n, "training": train, "held_out": test,
        "locator_epochs": args.locator_epochs, "detector_epochs": args.epochs,
        "batch": args.batch, "learning_rate": args.lr, "training_minutes": round(minutes, 1),
        "locator_error_px": {"median": float(np.median(lerr)), "p90": float(np.percentile(lerr, 90)),
                             "max": float(lerr.max())},
        "keypoint_error_px": {"median": float(np.median(derr)), "p90": float(np.percentile(derr, 90)),
                              "within_2px": float((derr < 2).mean())},
        "keypoint_confidence_median": float(np.median(dconf)),
        "data": meta,
    }
    log(json.dumps({k: v for k, v in stats.items() if k != "data"}, indent=1))

    os.makedirs(args.out, exist_ok=True)
    export(lp, LOCATOR, locator_graph, "versa-runway-locator", [3, LOC_H, LOC_W], [1, LOC_H // LOC_STRIDE, LOC_W // LOC_STRIDE],
           os.path.join(args.out, "runway-locator.onnx"))
    export(dp, DETECTOR, detector_graph, "versa-runway-keypoints", [3, CROP, CROP], [KEYPOINTS, CROP // DET_STRIDE, CROP // DET_STRIDE],
           os.path.join(args.out, "runway-keypoints.onnx"))
    try:
        import onnxruntime as ort
        for fname, f, p, x in [("runway-locator.onnx", locator, lp, loc[train:train + 8]),
                               ("runway-keypoints.onnx", detector, dp, crops[train:train + 8])]:
            xs = x.astype(np.float32) / 255.0
            sess = ort.InferenceSession(os.path.join(args.out, fname), providers=["CPUExecutionProvider"])
            got = sess.run(None, {"image": xs})[0]
            want = np.asarray(f(p, jnp.asarray(xs)))
            diff = float(np.abs(got - want).max())
            log(f"{fname}: onnxruntime vs JAX max |diff| {diff:.2e}")
            assert diff < 1e-3, "exported graph disagrees with the trained network"
    except ImportError:
        log("onnxruntime not installed: exported graphs not cross-checked")
    json.dump(stats, open(os.path.join(args.out, "runway-keypoints.metrics.json"), "w"), indent=1)
    open(os.path.join(args.out, "runway-keypoints.train.log"), "w").write("\n".join(log_lines) + "\n")


if __name__ == "__main__":
    main()
