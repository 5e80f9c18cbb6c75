#!/usr/bin/env python3
"""Parity check: run each converted ONNX model with onnxruntime on the reference input and
compare every output that has a reference file (float32 little-endian, no header, TFLite's
layout, made with Google's tflite-runtime on the original .tflite).

    python check.py [--models DIR] [--tol 1e-4] REFERENCE_DIR

Prints, per output, the relative error max|onnx - ref| / max|ref| and the absolute error
max|onnx - ref|. An output passes when either is within --tol (the absolute one matters only
for outputs near zero, such as a pose-presence probability of 6e-15). Outputs without a
reference file are skipped. Exits 1 if any output fails or nothing was compared.
"""
import argparse
import os
import sys

import numpy as np
import onnxruntime as ort

MODELS = ("pose_detection", "pose_landmark_full", "pose_landmark_lite")
HERE = os.path.dirname(os.path.abspath(__file__))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("reference", help="folder with <model>.in.bin and <model>.ref_<output>.bin")
    ap.add_argument("--models", default=os.path.join(HERE, "..", "..", "assets", "pose"),
                    help="folder with the <model>.f16.onnx files (default: the repo's assets/pose)")
    ap.add_argument("--tol", type=float, default=1e-4, help="largest relative error accepted")
    args = ap.parse_args()
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = 1
    opts.inter_op_num_threads = 1
    compared, failed = 0, 0
    for model in MODELS:
        inp = os.path.join(args.reference, f"{model}.in.bin")
        if not os.path.isfile(inp):
            print(f"{model}: no {inp}, skipped")
            continue
        sess = ort.InferenceSession(os.path.join(args.models, f"{model}.f16.onnx"), opts,
                                    providers=["CPUExecutionProvider"])
        (i,) = sess.get_inputs()
        x = np.fromfile(inp, "<f4").reshape(i.shape)
        names = [o.name for o in sess.get_outputs()]
        for name, y in zip(names, sess.run(names, {i.name: x})):
            ref_path = os.path.join(args.reference, f"{model}.ref_{name}.bin")
            if not os.path.isfile(ref_path):
                print(f"{model} {name}: no reference file, skipped")
                continue
            ref = np.fromfile(ref_path, "<f4").reshape(y.shape)
            diff = float(np.abs(y.astype(np.float64) - ref).max())
            rel = diff / max(float(np.abs(ref).max()), np.finfo(np.float32).tiny)
            ok = rel <= args.tol or diff <= args.tol
            compared, failed = compared + 1, failed + (not ok)
            flag = "" if ok else "  FAIL"
            print(f"{model} {name} {list(y.shape)}: max rel {rel:.2e}, max abs {diff:.2e}{flag}")
    if compared == 0:
        print("nothing compared")
        return 1
    print(f"{compared} outputs compared, {failed} failed (tolerance {args.tol:g})")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
