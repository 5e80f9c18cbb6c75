#!/usr/bin/env python3
"""Convert MediaPipe's BlazePose TFLite models to ONNX (opset 13).

Reads each upstream .tflite flatbuffer with the PyPI `tflite` package and writes the graph
op by op with `onnx` + numpy. Downloads nothing: give it the three upstream files (or a folder
holding them); each one's sha256 is checked against the pinned value before anything is read.

    python convert.py UPSTREAM_DIR_OR_FILES... -o OUT_DIR

Layout: the graph's edges stay as TFLite has them (input NHWC, outputs in TFLite's layout and
names); inside, 4-D activations go NCHW at the first op that needs it (a `_nchw` Transpose) and
come back (a `_same` Transpose) where an op or an output needs TFLite's layout. fp16 weights
(DEQUANTIZE inputs) stay fp16 behind a Cast when they have more than 64 elements and become
float32 constants otherwise; DENSIFY'd sparse weights are expanded to dense constants.
Deterministic: the same inputs give the same bytes.
"""
import argparse
import hashlib
import os
import sys

import numpy as np
import onnx
import tflite
from onnx import TensorProto, helper, numpy_helper

# upstream file -> (sha256, output file)
MODELS = {
    "pose_detection.tflite": (
        "9ba9dd3d42efaaba86b4ff0122b06f29c4122e756b329d89dca1e297fd8f866c",
        "pose_detection.f16.onnx"),
    "pose_landmark_full.tflite": (
        "e9a5c5cb17f736fafd4c2ec1da3b3d331d6edbe8a0d32395855aeb2cdfd64b9f",
        "pose_landmark_full.f16.onnx"),
    "pose_landmark_lite.tflite": (
        "f17bfbecadb61c3be1baa8b8d851cc6619c870a87167b32848ad20db306b9d61",
        "pose_landmark_lite.f16.onnx"),
}

OPS = {v: k for k, v in vars(tflite.BuiltinOperator).items() if not k.startswith("_")}
NP_TYPES = {tflite.TensorType.FLOAT32: np.float32, tflite.TensorType.FLOAT16: np.float16,
            tflite.TensorType.INT32: np.int32, tflite.TensorType.INT64: np.int64,
            tflite.TensorType.UINT8: np.uint8, tflite.TensorType.INT8: np.int8}
TO_NCHW, TO_NHWC = [0, 3, 1, 2], [0, 2, 3, 1]
F16_MIN_ELEMENTS = 65  # smaller fp16 weights are stored as float32


def options(op, cls):
    o = cls()
    t = op.BuiltinOptions()
    o.Init(t.Bytes, t.Pos)
    return o


class Converter:
    def __init__(self, buf):
        self.model = tflite.Model.GetRootAsModel(buf, 0)
        if self.model.SubgraphsLength() != 1:
            raise SystemExit("expected one subgraph")
        self.g = self.model.Subgraphs(0)
        self.n = 0
        self.nodes, self.inits = [], []
        self.vals = {}    # tensor index -> {layout: onnx name}, layout "same" (TFLite's) or "nchw"
        self.consts = {}  # tensor index -> numpy array (constant after DEQUANTIZE/DENSIFY folding)

    # --- names, tensors, constants ---
    def name(self, base):
        self.n += 1
        return f"{base}__{self.n}"

    def tname(self, i):
        return self.g.Tensors(i).Name().decode()

    def shape(self, i):
        t = self.g.Tensors(i)
        return [int(d) for d in t.ShapeAsNumpy()] if t.ShapeLength() else []

    def buffer(self, i):
        t = self.g.Tensors(i)
        b = self.model.Buffers(t.Buffer())
        if b is None or b.DataLength() == 0:
            return None
        return np.frombuffer(b.DataAsNumpy().tobytes(), NP_TYPES[t.Type()]).reshape(self.shape(i))

    def const(self, i):
        if i in self.consts:
            return self.consts[i]
        a = self.buffer(i)
        if a is None:
            raise SystemExit(f"tensor {self.tname(i)} is not a constant")
        return a

    def init(self, name, array):
        self.inits.append(numpy_helper.from_array(np.ascontiguousarray(array), name))
        return name

    def node(self, op, inputs, output, **attrs):
        self.nodes.append(helper.make_node(op, inputs, [output], **attrs))
        return output

    def weight(self, i, perm=None):
        a = self.const(i)
        if perm is not None:
            a = a.transpose(perm)
        name = self.name(self.tname(i))
        if a.dtype == np.float16 and a.size >= F16_MIN_ELEMENTS:
            self.init(name + "_f16", a)
            return self.node("Cast", [name + "_f16"], name, to=TensorProto.FLOAT)
        return self.init(name, a.astype(np.float32))

    def value(self, i, layout):
        v = self.vals[i]
        if layout not in v:
            src = next(iter(v.values()))
            suffix, perm = ("_nchw", TO_NCHW) if layout == "nchw" else ("_same", TO_NHWC)
            v[layout] = self.node("Transpose", [src], self.name(self.tname(i) + suffix), perm=perm)
        return v[layout]

    def layout(self, i):
        return "nchw" if "nchw" in self.vals[i] else "same"

    def act(self, x, fused, base):
        if fused == tflite.ActivationFunctionType.NONE:
            return x
        if fused != tflite.ActivationFunctionType.RELU6:
            raise SystemExit(f"fused activation {fused} not supported")
        out = self.name(base + "_act")
        zero = self.init(self.name("zero"), np.array([0.0], np.float32))
        six = self.init(self.name("six"), np.array([6.0], np.float32))
        return self.node("Clip", [x, zero, six], out)

    # --- ops ---
    def conv(self, op, ins, o, depthwise):
        opt = options(op, tflite.DepthwiseConv2DOptions if depthwise else tflite.Conv2DOptions)
        x = self.value(ins[0], "nchw")
        kshape = self.shape(ins[1])  # conv: O,H,W,I; depthwise: 1,H,W,O
        w = self.weight(ins[1], [3, 0, 1, 2] if depthwise else [0, 3, 1, 2])
        inputs = [x, w] + ([self.weight(ins[2])] if len(ins) > 2 and ins[2] >= 0 else [])
        kh, kw = kshape[1], kshape[2]
        sh, sw = opt.StrideH(), opt.StrideW()
        dh, dw = opt.DilationHFactor(), opt.DilationWFactor()
        pads = self.pads(ins[0], (kh, kw), (sh, sw), (dh, dw), opt.Padding())
        group = self.shape(ins[0])[3] if depthwise else 1
        base = self.tname(o)
        y = self.node("Conv", inputs, self.name(base + "_conv"), dilations=[dh, dw], group=group,
                      kernel_shape=[kh, kw], pads=pads, strides=[sh, sw])
        return self.act(y, opt.FusedActivationFunction(), base), "nchw"

    def pads(self, i, k, s, d, padding):
        if padding == tflite.Padding.VALID:
            return [0, 0, 0, 0]
        h, w = self.shape(i)[1:3]
        begin, end = [], []
        for size, kk, ss, dd in zip((h, w), k, s, d):
            total = max((-(-size // ss) - 1) * ss + (kk - 1) * dd + 1 - size, 0)
            begin.append(total // 2)
            end.append(total - total // 2)
        return begin + end

    def convert_op(self, op):
        code = self.model.OperatorCodes(op.OpcodeIndex())
        kind = OPS[max(code.BuiltinCode(), code.DeprecatedBuiltinCode())]
        ins = [op.Inputs(j) for j in range(op.InputsLength())]
        o = op.Outputs(0)
        out = self.name(self.tname(o))
        base = self.tname(o)
        if kind == "DEQUANTIZE":
            self.consts[o] = self.const(ins[0])
            return
        if kind == "DENSIFY":
            self.consts[o] = self.densify(ins[0])
            return
        if kind in ("CONV_2D", "DEPTHWISE_CONV_2D"):
            y, lay = self.conv(op, ins, o, kind == "DEPTHWISE_CONV_2D")
        elif kind == "ADD":
            opt = options(op, tflite.AddOptions)
            lay = "nchw" if any(self.layout(i) == "nchw" for i in ins) else "same"
            xs = [self.value(i, lay) for i in ins]
            y = self.node("Add", xs, self.name(base + "_add"))
            y = self.act(y, opt.FusedActivationFunction(), base)
        elif kind == "CONCATENATION":
            opt = options(op, tflite.ConcatenationOptions)
            rank = len(self.shape(o))
            lay = "nchw" if any(self.layout(i) == "nchw" for i in ins) else "same"
            axis = opt.Axis() % rank
            if lay == "nchw":
                axis = TO_NCHW.index(axis)
            xs = [self.value(i, lay) for i in ins]
            y = self.node("Concat", xs, self.name(base + "_cat"), axis=axis)
            y = self.act(y, opt.FusedActivationFunction(), base)
        elif kind == "MAX_POOL_2D":
            opt = options(op, tflite.Pool2DOptions)
            x = self.value(ins[0], "nchw")
            k, s = (opt.FilterHeight(), opt.FilterWidth()), (opt.StrideH(), opt.StrideW())
            y = self.node("MaxPool", [x], self.name(base + "_pool"), kernel_shape=list(k),
                          pads=self.pads(ins[0], k, s, (1, 1), opt.Padding()), strides=list(s))
            y, lay = self.act(y, opt.FusedActivationFunction(), base), "nchw"
        elif kind == "PAD":
            lay = self.layout(ins[0])
            p = self.const(ins[1]).astype(np.int64)
            if lay == "nchw":
                p = p[TO_NCHW]
            pads = self.init(self.name("pads"), np.concatenate([p[:, 0], p[:, 1]]))
            y = self.node("Pad", [self.value(ins[0], lay), pads], out, mode="constant")
        elif kind == "RESHAPE":
            shape = self.init(self.name("shape"), np.array(self.shape(o), np.int64))
            y, lay = self.node("Reshape", [self.value(ins[0], "same"), shape], out), "same"
        elif kind == "RESIZE_BILINEAR":
            opt = options(op, tflite.ResizeBilinearOptions)
            if opt.AlignCorners() or not opt.HalfPixelCenters():
                raise SystemExit("RESIZE_BILINEAR: only half_pixel_centers is supported")
            n, h, w, c = self.shape(o)
            sizes = self.init(self.name("sizes"), np.array([n, c, h, w], np.int64))
            y = self.node("Resize", [self.value(ins[0], "nchw"), "", "", sizes], out,
                          coordinate_transformation_mode="half_pixel", mode="linear")
            lay = "nchw"
        elif kind == "DEPTH_TO_SPACE":
            opt = options(op, tflite.DepthToSpaceOptions)
            y = self.node("DepthToSpace", [self.value(ins[0], "nchw")], out,
                          blocksize=opt.BlockSize(), mode="DCR")
            lay = "nchw"
        elif kind == "LOGISTIC":
            lay = self.layout(ins[0])
            y = self.node("Sigmoid", [self.value(ins[0], lay)], out)
        else:
            raise SystemExit(f"TFLite op {kind} is not supported by this converter")
        self.vals[o] = {lay: y}

    def densify(self, i):
        """Expand a sparse constant: dense dimensions then CSR ones, identity traversal order."""
        t = self.g.Tensors(i)
        sp = t.Sparsity()
        shape = self.shape(i)
        order = sp.TraversalOrderAsNumpy().tolist() if sp.TraversalOrderLength() else []
        if order != list(range(len(shape))) or sp.BlockMapLength():
            raise SystemExit(f"{self.tname(i)}: only unblocked, row-major sparsity is supported")
        b = self.model.Buffers(t.Buffer())
        vals = np.frombuffer(b.DataAsNumpy().tobytes(), NP_TYPES[t.Type()])
        # walk the dimensions: `cells` holds, per position reached so far, its flat dense index
        cells = np.zeros(1, np.int64)
        for d in range(sp.DimMetadataLength()):
            dm = sp.DimMetadata(d)
            if dm.Format() == tflite.DimensionType.DENSE:
                size = dm.DenseSize()
                cells = (cells[:, None] * size + np.arange(size)).reshape(-1)
            else:
                seg, idx = self.index_vector(dm, "ArraySegments"), self.index_vector(dm, "ArrayIndices")
                counts = np.diff(seg)
                cells = np.repeat(cells, counts) * shape[d] + idx
        if cells.size != vals.size:
            raise SystemExit(f"{self.tname(i)}: sparse metadata does not match its values")
        dense = np.zeros(int(np.prod(shape)), vals.dtype)
        dense[cells] = vals
        return dense.reshape(shape)

    @staticmethod
    def index_vector(dm, what):
        kind = getattr(dm, what + "Type")()
        cls = {tflite.SparseIndexVector.Int32Vector: tflite.Int32Vector,
               tflite.SparseIndexVector.Uint16Vector: tflite.Uint16Vector,
               tflite.SparseIndexVector.Uint8Vector: tflite.Uint8Vector}[kind]
        v = cls()
        t = getattr(dm, what)()
        v.Init(t.Bytes, t.Pos)
        return v.ValuesAsNumpy().astype(np.int64) if v.ValuesLength() else np.zeros(0, np.int64)

    def convert(self):
        g = self.g
        inputs = []
        for k in range(g.InputsLength()):
            i = g.Inputs(k)
            self.vals[i] = {"same": self.tname(i)}
            inputs.append(helper.make_tensor_value_info(self.tname(i), TensorProto.FLOAT, self.shape(i)))
        for k in range(g.OperatorsLength()):
            self.convert_op(g.Operators(k))
        outputs = []
        for k in range(g.OutputsLength()):
            i = g.Outputs(k)
            self.node("Identity", [self.value(i, "same")], self.tname(i))
            outputs.append(helper.make_tensor_value_info(self.tname(i), TensorProto.FLOAT, self.shape(i)))
        graph = helper.make_graph(self.nodes, "blazepose", inputs, outputs, initializer=self.inits)
        model = helper.make_model(graph, producer_name="tflite_to_onnx.py",
                                  opset_imports=[helper.make_opsetid("", 13)])
        model.ir_version = 8
        onnx.checker.check_model(model)
        return model


def sha256(path):
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def find_sources(args):
    found = {}
    for a in args:
        if os.path.isdir(a):
            found.update((n, os.path.join(a, n)) for n in MODELS if os.path.isfile(os.path.join(a, n)))
        elif os.path.basename(a) in MODELS and os.path.isfile(a):
            found[os.path.basename(a)] = a
        else:
            raise SystemExit(f"{a}: not one of " + ", ".join(MODELS) + " nor a folder")
    missing = [n for n in MODELS if n not in found]
    if missing:
        raise SystemExit("missing upstream file(s): " + ", ".join(missing)
                         + " (fetch them with tools/pose-models/fetch.sh)")
    return found


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sources", nargs="+", help="the upstream .tflite files, or folders holding them")
    ap.add_argument("-o", "--out", required=True, help="output folder")
    args = ap.parse_args()
    sources = find_sources(args.sources)
    for name, path in sources.items():
        want, _ = MODELS[name]
        got = sha256(path)
        if got != want:
            raise SystemExit(f"refusing {path}: sha256 {got}, expected {want} for upstream {name}")
    os.makedirs(args.out, exist_ok=True)
    for name, path in sources.items():
        with open(path, "rb") as f:
            model = Converter(f.read()).convert()
        dest = os.path.join(args.out, MODELS[name][1])
        with open(dest, "wb") as f:
            f.write(model.SerializeToString())
        print(f"{sha256(dest)}  {os.path.getsize(dest):>9} B  {dest}")


if __name__ == "__main__":
    sys.exit(main())
