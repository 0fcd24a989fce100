#!/usr/bin/env python3
"""Small TFLite -> ONNX converter for MediaPipe's face models.

Written for this project on top of the `tflite` flatbuffer reader and the `onnx`
helpers; it covers the operators used by MediaPipe's BlazeFace short-range
detector and the face-mesh landmark models (DEQUANTIZE, CONV_2D,
DEPTHWISE_CONV_2D, PRELU, ADD, RELU, MAX_POOL_2D, PAD, RESHAPE, CONCATENATION),
the Face Landmarker's blendshape model, an MLP-Mixer (MEAN, SUM, SUB, MUL, DIV,
SQRT, RSQRT, NEG, SQUARED_DIFFERENCE, TRANSPOSE, STRIDED_SLICE, LOGISTIC), plus
a few trivially related ones (RELU6, TANH, AVERAGE_POOL_2D; not exercised by
these models) and refuses anything else.

Layout: the ONNX graph keeps the TFLite graph's input and output names and their
NHWC shapes. One Transpose after each 4-D input moves to NCHW; convolutions,
pools, pads and element-wise ops then run in NCHW. Each tensor's layout is
tracked and it is transposed back to NHWC only where the NHWC order matters
(RESHAPE, mixed-rank CONCATENATION, 4-D graph outputs).

Weights: fp16 constants behind DEQUANTIZE are folded into fp32 initializers;
conv kernels OHWI -> OIHW, depthwise kernels 1xHxWx(C*m) -> (C*m)x1xHxW with
group=C. TF "SAME" padding becomes explicit (asymmetric: the extra goes at the
end) pads computed from the static shapes. PRELU becomes Relu(x) + alpha*Min(x, 0)
(bitwise the same; onnxruntime's PRelu kernel is slow), or PRelu with --prelu-op.

Usage: tflite_to_onnx.py INPUT.tflite OUTPUT.onnx
"""

import argparse
import hashlib
import os
import sys

import numpy as np
import onnx
import tflite
from onnx import TensorProto, helper, numpy_helper

OPSET = 13
IR_VERSION = 8  # opset 13 era; readable by any ONNX Runtime >= 1.10

NHWC, NCHW = "NHWC", "NCHW"
TO_NCHW = (0, 3, 1, 2)
TO_NHWC = (0, 2, 3, 1)

_OP_NAMES = {v: k for k, v in vars(tflite.BuiltinOperator).items() if not k.startswith("_")}
_TYPE_NAMES = {v: k for k, v in vars(tflite.TensorType).items() if not k.startswith("_")}
_NP_TYPES = {
    tflite.TensorType.FLOAT32: np.float32,
    tflite.TensorType.FLOAT16: np.float16,
    tflite.TensorType.INT32: np.int32,
    tflite.TensorType.INT64: np.int64,
    tflite.TensorType.UINT8: np.uint8,
    tflite.TensorType.INT8: np.int8,
}
_ONNX_TYPES = {tflite.TensorType.FLOAT32: TensorProto.FLOAT}

# tflite.ActivationFunctionType
_ACT_NONE, _ACT_RELU, _ACT_RELU_N1_TO_1, _ACT_RELU6, _ACT_TANH = 0, 1, 2, 3, 4


class ConversionError(Exception):
    pass


def same_pads(in_size, kernel, stride, dilation):
    """TF 'SAME' padding for one spatial dim: (begin, end); the odd pixel goes at the end."""
    out = -(-in_size // stride)
    eff_k = (kernel - 1) * dilation + 1
    total = max((out - 1) * stride + eff_k - in_size, 0)
    return total // 2, total - total // 2


def _options(op, cls):
    tab = op.BuiltinOptions()
    if tab is None:
        return None
    o = cls()
    o.Init(tab.Bytes, tab.Pos)
    return o


class Converter:
    def __init__(self, buf, prelu_op=False):
        self.prelu_op = prelu_op
        self.model = tflite.Model.GetRootAsModel(buf, 0)
        if self.model.SubgraphsLength() != 1:
            raise ConversionError("only single-subgraph models are supported")
        self.g = self.model.Subgraphs(0)
        self.nodes = []
        self.inits = {}
        self.consts = {}  # tensor index -> np.ndarray in TFLite (NHWC) semantics
        self.values = {}  # tensor index -> {layout: onnx name}
        self.layout = {}  # tensor index -> layout of its primary ONNX value
        self._uid = 0
        self.same_dims = []  # (size, kernel, stride, dilation) of every SAME-padded spatial dim
        names = [self.g.Tensors(i).Name().decode() for i in range(self.g.TensorsLength())]
        seen = {}
        self.names = []
        for i, n in enumerate(names):
            self.names.append(n if n not in seen else f"{n}__t{i}")
            seen[n] = i

    # ---------- tensors ----------
    def tensor(self, i):
        return self.g.Tensors(i)

    def shape(self, i):
        t = self.tensor(i)
        return [int(d) for d in t.ShapeAsNumpy()] if t.ShapeLength() else []

    def rank(self, i):
        return len(self.shape(i))

    def buffer_array(self, i):
        t = self.tensor(i)
        b = self.model.Buffers(t.Buffer())
        if b is None or b.DataLength() == 0:
            if b is not None and b.Offset() > 0:
                raise ConversionError("externally stored buffers are not supported")
            return None
        if t.Type() not in _NP_TYPES:
            raise ConversionError(f"tensor {self.names[i]}: type {_TYPE_NAMES.get(t.Type())}")
        q = t.Quantization()
        if q is not None and q.ScaleLength() > 0:
            raise ConversionError(f"tensor {self.names[i]} is quantized; not supported")
        raw = b.DataAsNumpy().tobytes()
        return np.frombuffer(raw, dtype=_NP_TYPES[t.Type()]).reshape(self.shape(i)).copy()

    def const(self, i):
        if i in self.consts:
            return self.consts[i]
        a = self.buffer_array(i)
        if a is not None:
            self.consts[i] = a
        return a

    def fresh(self, base):
        self._uid += 1
        return f"{base}__{self._uid}"

    def add_init(self, name, arr):
        if name in self.inits:
            if not np.array_equal(numpy_helper.to_array(self.inits[name]), arr):
                raise ConversionError(f"initializer name clash: {name}")
            return name
        self.inits[name] = numpy_helper.from_array(np.array(arr, order="C", copy=True), name)
        return name

    def node(self, op_type, inputs, outputs, name=None, **attrs):
        self.nodes.append(helper.make_node(op_type, inputs, outputs, name=name or outputs[0], **attrs))
        return outputs[0]

    # ---------- layout-aware value access ----------
    def value(self, i, want=None):
        """ONNX name of tensor i; want=NHWC/NCHW converts 4-D tensors (None: any)."""
        c = self.const(i)
        if c is not None:
            return self.const_value(i, c, want)
        if i not in self.values:
            raise ConversionError(f"tensor {self.names[i]} used before it is produced")
        vals = self.values[i]
        if self.rank(i) != 4 or want is None:
            return vals[self.layout[i]]
        if want not in vals:
            src = vals[self.layout[i]]
            perm = TO_NCHW if want == NCHW else TO_NHWC
            out = self.names[i] if want == NHWC else self.names[i] + "__nchw"
            self.node("Transpose", [src], [out], name=self.fresh("transpose_" + self.names[i]), perm=list(perm))
            vals[want] = out
        return vals[want]

    def const_value(self, i, c, want):
        c = c.astype(np.float32) if c.dtype == np.float16 else c
        if want == NCHW and c.ndim <= 4 and c.ndim > 0:
            # NHWC broadcasting semantics -> rank 4 -> NCHW
            c4 = c.reshape((1,) * (4 - c.ndim) + c.shape).transpose(TO_NCHW)
            return self.add_init(self.names[i] + "__nchw", c4)
        return self.add_init(self.names[i], c)

    def set_output(self, i, name, layout):
        self.values[i] = {layout: name}
        self.layout[i] = layout

    def out_name(self, i, layout):
        return self.names[i] + ("__nchw" if layout == NCHW and self.rank(i) == 4 else "")

    def emit(self, op_type, inputs, out_idx, layout, act=_ACT_NONE, **attrs):
        """Emit a node producing tensor out_idx, with an optional fused activation."""
        final = self.out_name(out_idx, layout)
        pre = final if act == _ACT_NONE else final + "__preact"
        self.node(op_type, inputs, [pre], **attrs)
        if act == _ACT_RELU:
            self.node("Relu", [pre], [final])
        elif act == _ACT_RELU6:
            self.node("Clip", [pre, self.scalar(0.0), self.scalar(6.0)], [final])
        elif act == _ACT_RELU_N1_TO_1:
            self.node("Clip", [pre, self.scalar(-1.0), self.scalar(1.0)], [final])
        elif act == _ACT_TANH:
            self.node("Tanh", [pre], [final])
        elif act != _ACT_NONE:
            raise ConversionError(f"fused activation {act} not supported")
        self.set_output(out_idx, final, layout)

    def scalar(self, v):
        return self.add_init(f"const_f32_{v:g}", np.array(v, dtype=np.float32))

    # ---------- operators ----------
    def convert(self):
        g = self.g
        for i in g.InputsAsNumpy():
            t = self.tensor(i)
            if t.Type() not in _ONNX_TYPES:
                raise ConversionError(f"input {self.names[i]}: type {_TYPE_NAMES.get(t.Type())}")
            self.set_output(i, self.names[i], NHWC)
        for k in range(g.OperatorsLength()):
            op = g.Operators(k)
            oc = self.model.OperatorCodes(op.OpcodeIndex())
            code = max(oc.BuiltinCode(), oc.DeprecatedBuiltinCode())
            name = _OP_NAMES.get(code, str(code))
            fn = getattr(self, "op_" + name, None)
            if fn is None:
                raise ConversionError(f"operator {name} (#{k}) not supported")
            ins = [int(x) for x in op.InputsAsNumpy()]
            outs = [int(x) for x in op.OutputsAsNumpy()]
            fn(op, ins, outs)

        graph_inputs = [
            helper.make_tensor_value_info(self.names[i], _ONNX_TYPES[self.tensor(i).Type()], self.shape(i))
            for i in g.InputsAsNumpy()
        ]
        graph_outputs = []
        for i in g.OutputsAsNumpy():
            if self.const(i) is not None:
                raise ConversionError("constant graph outputs are not supported")
            v = self.value(i, NHWC) if self.rank(i) == 4 else self.value(i)
            if v != self.names[i]:
                self.node("Identity", [v], [self.names[i]])
            t = self.tensor(i)
            if t.Type() not in _ONNX_TYPES:
                raise ConversionError(f"output {self.names[i]}: type {_TYPE_NAMES.get(t.Type())}")
            graph_outputs.append(helper.make_tensor_value_info(self.names[i], _ONNX_TYPES[t.Type()], self.shape(i)))

        # keep only initializers that nodes use (folded DEQUANTIZE sources are never added)
        used = {n for nd in self.nodes for n in nd.input}
        inits = [t for n, t in self.inits.items() if n in used]
        graph = helper.make_graph(self.nodes, "main", graph_inputs, graph_outputs, initializer=inits)
        model = helper.make_model(
            graph,
            opset_imports=[helper.make_opsetid("", OPSET)],
            producer_name="caricshop-tflite_to_onnx",
            producer_version="1",
        )
        model.ir_version = IR_VERSION
        return model

    def op_DEQUANTIZE(self, op, ins, outs):
        c = self.const(ins[0])
        if c is None or c.dtype != np.float16:
            raise ConversionError("only constant fp16 DEQUANTIZE is supported")
        self.consts[outs[0]] = c.astype(np.float32)

    def _conv_common(self, ins, outs, kh, kw, sh, sw, dh, dw, padding):
        ish, osh = self.shape(ins[0]), self.shape(outs[0])
        if padding == tflite.Padding.SAME:
            self.same_dims += [(ish[1], kh, sh, dh), (ish[2], kw, sw, dw)]
            pt, pb = same_pads(ish[1], kh, sh, dh)
            pl, pr = same_pads(ish[2], kw, sw, dw)
        elif padding == tflite.Padding.VALID:
            pt = pb = pl = pr = 0
        else:
            raise ConversionError(f"padding {padding}")
        # sanity: ONNX output size must match TFLite's static shape
        for d, (n, k, s, dl, p) in enumerate([(ish[1], kh, sh, dh, pt + pb), (ish[2], kw, sw, dw, pl + pr)]):
            o = (n + p - ((k - 1) * dl + 1)) // s + 1
            if o != osh[1 + d]:
                raise ConversionError(f"output size mismatch for {self.names[outs[0]]}: {o} vs {osh[1 + d]}")
        return [pt, pl, pb, pr]

    def _bias(self, ins, cout):
        if len(ins) > 2 and ins[2] >= 0:
            b = self.const(ins[2])
            if b is None:
                raise ConversionError("non-constant bias")
            return [self.add_init(self.names[ins[2]], b.astype(np.float32).reshape(cout))]
        return []

    def op_CONV_2D(self, op, ins, outs):
        o = _options(op, tflite.Conv2DOptions)
        w = self.const(ins[1])
        if w is None:
            raise ConversionError("non-constant conv weights")
        cout, kh, kw, cin = w.shape
        x_c = self.shape(ins[0])[3]
        if cin != x_c:
            raise ConversionError("grouped CONV_2D not supported")
        pads = self._conv_common(ins, outs, kh, kw, o.StrideH(), o.StrideW(),
                                 o.DilationHFactor(), o.DilationWFactor(), o.Padding())
        wn = self.add_init(self.names[ins[1]] + "__oihw", w.astype(np.float32).transpose(0, 3, 1, 2))
        self.emit("Conv", [self.value(ins[0], NCHW), wn] + self._bias(ins, cout), outs[0], NCHW,
                  act=o.FusedActivationFunction(), kernel_shape=[kh, kw], strides=[o.StrideH(), o.StrideW()],
                  dilations=[o.DilationHFactor(), o.DilationWFactor()], pads=pads, group=1)

    def op_DEPTHWISE_CONV_2D(self, op, ins, outs):
        o = _options(op, tflite.DepthwiseConv2DOptions)
        w = self.const(ins[1])
        if w is None:
            raise ConversionError("non-constant depthwise weights")
        _, kh, kw, cm = w.shape
        cin = self.shape(ins[0])[3]
        if cm % cin:
            raise ConversionError("depthwise channel count mismatch")
        pads = self._conv_common(ins, outs, kh, kw, o.StrideH(), o.StrideW(),
                                 o.DilationHFactor(), o.DilationWFactor(), o.Padding())
        wn = self.add_init(self.names[ins[1]] + "__dw_oihw", w.astype(np.float32).transpose(3, 0, 1, 2))
        self.emit("Conv", [self.value(ins[0], NCHW), wn] + self._bias(ins, cm), outs[0], NCHW,
                  act=o.FusedActivationFunction(), kernel_shape=[kh, kw], strides=[o.StrideH(), o.StrideW()],
                  dilations=[o.DilationHFactor(), o.DilationWFactor()], pads=pads, group=cin)

    def _pool(self, onnx_op, op, ins, outs):
        o = _options(op, tflite.Pool2DOptions)
        kh, kw, sh, sw = o.FilterHeight(), o.FilterWidth(), o.StrideH(), o.StrideW()
        pads = self._conv_common(ins, outs, kh, kw, sh, sw, 1, 1, o.Padding())
        attrs = dict(kernel_shape=[kh, kw], strides=[sh, sw], pads=pads)
        if onnx_op == "AveragePool":
            attrs["count_include_pad"] = 0  # TFLite averages over valid pixels only
        self.emit(onnx_op, [self.value(ins[0], NCHW)], outs[0], NCHW, act=o.FusedActivationFunction(), **attrs)

    def op_MAX_POOL_2D(self, op, ins, outs):
        self._pool("MaxPool", op, ins, outs)

    def op_AVERAGE_POOL_2D(self, op, ins, outs):
        self._pool("AveragePool", op, ins, outs)

    def _operands(self, ins, out):
        """The layout an element-wise op of `ins` into `out` runs in, and its inputs."""
        if self.rank(out) == 4:
            # run in NCHW unless every non-constant operand is already NHWC
            act_ins = [i for i in ins if self.const(i) is None]
            layout = NHWC if act_ins and all(self.layout[i] == NHWC for i in act_ins) else NCHW
            return layout, [self.value(i, layout) for i in ins]
        return NHWC, [self.value(i) for i in ins]

    def _elementwise(self, onnx_op, ins, outs, act):
        layout, args = self._operands(ins, outs[0])
        self.emit(onnx_op, args, outs[0], layout, act=act)

    def _arithmetic(self, onnx_op, options, op, ins, outs):
        """A binary TFLite op with an optional fused activation in `options`."""
        o = _options(op, options)
        self._elementwise(onnx_op, ins, outs, o.FusedActivationFunction() if o else _ACT_NONE)

    def op_ADD(self, op, ins, outs):
        self._arithmetic("Add", tflite.AddOptions, op, ins, outs)

    def op_MUL(self, op, ins, outs):
        self._arithmetic("Mul", tflite.MulOptions, op, ins, outs)

    def op_SUB(self, op, ins, outs):
        self._arithmetic("Sub", tflite.SubOptions, op, ins, outs)

    def op_DIV(self, op, ins, outs):
        self._arithmetic("Div", tflite.DivOptions, op, ins, outs)

    def op_PRELU(self, op, ins, outs):
        if self.prelu_op:
            self._elementwise("PRelu", ins, outs, _ACT_NONE)
            return
        # Relu(x) + alpha * Min(x, 0): bitwise identical to PRelu for every x (x + alpha*0 = x,
        # 0 + alpha*x = alpha*x), and about 4x faster than onnxruntime's broadcasting PRelu kernel.
        x, alpha = ins
        if self.rank(outs[0]) == 4:
            layout = NHWC if self.const(x) is None and self.layout[x] == NHWC else NCHW
            xv, av = self.value(x, layout), self.value(alpha, layout)
        else:
            layout = NHWC
            xv, av = self.value(x), self.value(alpha)
        base = self.out_name(outs[0], layout)
        pos = self.node("Relu", [xv], [base + "__pos"])
        neg = self.node("Min", [xv, self.scalar(0.0)], [base + "__neg"])
        scaled = self.node("Mul", [neg, av], [base + "__negscaled"])
        self.node("Add", [pos, scaled], [base])
        self.set_output(outs[0], base, layout)

    def _operand(self, i):
        """The layout a unary op of tensor `i` runs in, and its input."""
        layout = self.layout.get(i, NHWC) if self.rank(i) == 4 else NHWC
        return layout, self.value(i, layout if self.rank(i) == 4 else None)

    def _unary(self, onnx_op, ins, outs, extra_inputs=()):
        layout, x = self._operand(ins[0])
        self.emit(onnx_op, [x] + list(extra_inputs), outs[0], layout)

    def op_RELU(self, op, ins, outs):
        self._unary("Relu", ins, outs)

    def op_RELU6(self, op, ins, outs):
        self._unary("Clip", ins, outs, [self.scalar(0.0), self.scalar(6.0)])

    def op_LOGISTIC(self, op, ins, outs):
        self._unary("Sigmoid", ins, outs)

    def op_TANH(self, op, ins, outs):
        self._unary("Tanh", ins, outs)

    def op_PAD(self, op, ins, outs):
        p = self.const(ins[1])
        if p is None:
            raise ConversionError("non-constant PAD paddings")
        p = p.astype(np.int64).reshape(-1, 2)
        x = ins[0]
        if self.rank(x) == 4:
            layout = self.layout.get(x, NHWC) if self.const(x) is None else NCHW
            if layout == NCHW:
                p = p[list(TO_NCHW)]
            xv = self.value(x, layout)
        else:
            layout = NHWC
            xv = self.value(x)
        pads = self.add_init(self.names[ins[1]] + f"__onnx_{layout}", np.concatenate([p[:, 0], p[:, 1]]))
        args = [xv, pads]
        if len(ins) > 2 and ins[2] >= 0:  # PADV2 style constant value
            args.append(self.value(ins[2]))
        self.emit("Pad", args, outs[0], layout, mode="constant")

    def op_RESHAPE(self, op, ins, outs):
        x = ins[0]
        xv = self.value(x, NHWC if self.rank(x) == 4 else None)
        shape = self.shape(outs[0])  # static output shape, exact (no -1)
        sn = self.add_init(self.names[outs[0]] + "__shape", np.array(shape, dtype=np.int64))
        self.emit("Reshape", [xv, sn], outs[0], NHWC)

    def op_SQUARED_DIFFERENCE(self, op, ins, outs):
        # (a - b)², as TFLite computes it: the difference, then its square.
        layout, args = self._operands(ins, outs[0])
        d = self.node("Sub", args, [self.fresh(self.names[outs[0]] + "__diff")])
        self.emit("Mul", [d, d], outs[0], layout)

    def op_NEG(self, op, ins, outs):
        self._unary("Neg", ins, outs)

    def op_SQRT(self, op, ins, outs):
        self._unary("Sqrt", ins, outs)

    def op_RSQRT(self, op, ins, outs):
        layout, x = self._operand(ins[0])
        root = self.node("Sqrt", [x], [self.fresh(self.names[outs[0]] + "__sqrt")])
        self.emit("Reciprocal", [root], outs[0], layout)

    def _reduce(self, onnx_op, op, ins, outs):
        o = _options(op, tflite.ReducerOptions)
        axes = self.const(ins[1])
        if axes is None:
            raise ConversionError("non-constant reduction axes")
        r = self.rank(ins[0])
        axes = sorted(int(a) % r for a in np.atleast_1d(axes))
        keep = bool(o.KeepDims()) if o else False
        x = ins[0]
        layout = self.layout.get(x, NHWC) if r == 4 and keep else NHWC
        if r == 4 and layout == NCHW:
            axes = sorted(TO_NCHW.index(a) for a in axes)
        xv = self.value(x, layout if r == 4 else None)
        if onnx_op == "ReduceSum":  # opset 13: axes as an input
            an = self.add_init(self.fresh(self.names[outs[0]] + "__axes"), np.array(axes, dtype=np.int64))
            self.emit("ReduceSum", [xv, an], outs[0], layout, keepdims=int(keep))
        else:
            self.emit(onnx_op, [xv], outs[0], layout, axes=axes, keepdims=int(keep))

    def op_MEAN(self, op, ins, outs):
        self._reduce("ReduceMean", op, ins, outs)

    def op_SUM(self, op, ins, outs):
        self._reduce("ReduceSum", op, ins, outs)

    def op_TRANSPOSE(self, op, ins, outs):
        perm = self.const(ins[1])
        if perm is None:
            raise ConversionError("non-constant TRANSPOSE permutation")
        x = ins[0]
        xv = self.value(x, NHWC if self.rank(x) == 4 else None)
        self.emit("Transpose", [xv], outs[0], NHWC, perm=[int(p) for p in perm])

    def op_STRIDED_SLICE(self, op, ins, outs):
        o = _options(op, tflite.StridedSliceOptions)
        if o.EllipsisMask() or o.NewAxisMask():
            raise ConversionError("STRIDED_SLICE with an ellipsis or new axes is not supported")
        begin, end, strides = (self.const(i) for i in ins[1:4])
        if begin is None or end is None or strides is None:
            raise ConversionError("non-constant STRIDED_SLICE bounds")
        shape = self.shape(ins[0])
        starts, ends = [], []
        for a, n in enumerate(shape):
            b = 0 if o.BeginMask() >> a & 1 else int(begin[a])
            e = n if o.EndMask() >> a & 1 else int(end[a])
            if o.ShrinkAxisMask() >> a & 1:
                e = b + 1
            starts.append(b)
            ends.append(e)
        x = ins[0]
        xv = self.value(x, NHWC if len(shape) == 4 else None)
        name = self.names[outs[0]]
        args = [xv] + [
            self.add_init(self.fresh(f"{name}__{what}"), np.array(v, dtype=np.int64))
            for what, v in (("starts", starts), ("ends", ends), ("axes", list(range(len(shape)))),
                            ("steps", [int(v) for v in strides]))
        ]
        shrink = [a for a in range(len(shape)) if o.ShrinkAxisMask() >> a & 1]
        if not shrink:
            self.emit("Slice", args, outs[0], NHWC)
            return
        sliced = self.node("Slice", args, [self.fresh(name + "__unshrunk")])
        axes = self.add_init(self.fresh(name + "__shrink"), np.array(shrink, dtype=np.int64))
        self.emit("Squeeze", [sliced, axes], outs[0], NHWC)

    def op_CONCATENATION(self, op, ins, outs):
        o = _options(op, tflite.ConcatenationOptions)
        r = self.rank(outs[0])
        axis = o.Axis() % r
        if r == 4 and all(self.rank(i) == 4 for i in ins):
            layout = NCHW
            axis = TO_NCHW.index(axis)
        else:
            layout = NHWC
        args = [self.value(i, layout if r == 4 else None) for i in ins]
        self.emit("Concat", args, outs[0], layout, act=o.FusedActivationFunction(), axis=axis)


def free_spatial_dims(model, same_dims, stride):
    """Lets a fully convolutional model take any input height and width that are
    multiples of `stride` (its total stride), keeping every result at the traced
    size bit for bit.

    The explicit pads stay right: TF "SAME" padding totals (k_eff - 1) at stride 1
    and (k_eff - s) at stride s when the size is a multiple of s, whatever the
    size, which is checked for every padded dim. Each RESHAPE of a [1, H, W, C]
    map into [1, H*W*A, C'] rows keeps its last dim and infers the rows (-1), so
    the outputs' middle dim becomes `anchors`.
    """
    for n, k, s, d in same_dims:
        if n % s or (k - 1) * d + 1 < s:
            raise ConversionError(f"SAME padding of a size-{n} dim (kernel {k}, stride {s}) depends on the size")
    (inp,) = model.graph.input
    dims = inp.type.tensor_type.shape.dim
    if len(dims) != 4 or dims[1].dim_value % stride or dims[2].dim_value % stride:
        raise ConversionError(f"input {inp.name} is not NHWC with sides a multiple of {stride}")
    dims[1].dim_param, dims[2].dim_param = "height", "width"
    inits = {t.name: t for t in model.graph.initializer}
    for node in model.graph.node:
        if node.op_type == "Reshape":
            t = inits[node.input[1]]
            shape = numpy_helper.to_array(t)
            if len(shape) != 3 or shape[0] != 1:
                raise ConversionError(f"reshape {node.name} to {shape.tolist()} is not rows of a map")
            t.CopyFrom(numpy_helper.from_array(np.array([1, -1, shape[2]], dtype=np.int64), t.name))
    for out in model.graph.output:
        d = out.type.tensor_type.shape.dim
        if len(d) == 3:
            d[1].dim_param = "anchors"
    del model.graph.value_info[:]
    return onnx.shape_inference.infer_shapes(model, check_type=True, strict_mode=True)


def convert(tflite_path, onnx_path=None, prelu_op=False, free_spatial=None):
    """`free_spatial`: the model's total stride, to let it take any input size
    that is a multiple of it (see `free_spatial_dims`)."""
    buf = open(tflite_path, "rb").read()
    converter = Converter(buf, prelu_op=prelu_op)
    model = converter.convert()
    model.doc_string = (
        f"Converted from {os.path.basename(tflite_path)} "
        f"(sha256 {hashlib.sha256(buf).hexdigest()}) by models/convert/tflite_to_onnx.py; "
        "fp16 weights dequantized to fp32; NHWC I/O, NCHW inside."
    )
    onnx.checker.check_model(model, full_check=True)
    model = onnx.shape_inference.infer_shapes(model, check_type=True, strict_mode=True, data_prop=True)
    # inferred output shapes must equal the declared (TFLite) ones
    declared = {o.name: [d.dim_value for d in o.type.tensor_type.shape.dim] for o in model.graph.output}
    for vi in model.graph.value_info:
        if vi.name in declared:
            got = [d.dim_value for d in vi.type.tensor_type.shape.dim]
            if got != declared[vi.name]:
                raise ConversionError(f"shape inference: {vi.name} {got} != {declared[vi.name]}")
    if free_spatial:
        model = free_spatial_dims(model, converter.same_dims, free_spatial)
    onnx.checker.check_model(model, full_check=True)
    if onnx_path:
        with open(onnx_path, "wb") as f:
            f.write(model.SerializeToString(deterministic=True))
    return model


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("input", help="input .tflite")
    ap.add_argument("output", help="output .onnx")
    ap.add_argument("--prelu-op", action="store_true",
                    help="emit ONNX PRelu nodes instead of the (identical, faster) Relu/Min/Mul/Add form")
    ap.add_argument("--free-spatial", type=int, metavar="STRIDE",
                    help="let the input take any height and width that are multiples of STRIDE")
    a = ap.parse_args(argv)
    m = convert(a.input, a.output, prelu_op=a.prelu_op, free_spatial=a.free_spatial)
    ops = {}
    for n in m.graph.node:
        ops[n.op_type] = ops.get(n.op_type, 0) + 1
    print(f"wrote {a.output}: {len(m.graph.node)} nodes {ops}, {len(m.graph.initializer)} initializers")
    for v in list(m.graph.input) + list(m.graph.output):
        print("  ", v.name, [d.dim_param or d.dim_value for d in v.type.tensor_type.shape.dim])


if __name__ == "__main__":
    sys.exit(main())
