#!/usr/bin/python3
"""Writes a tiny ONNX segmentation model that follows onnx_segmenter.h's contract.

    /usr/bin/python3 make_test_segmenter.py OUT.onnx

Input "image": float32 1 x 3 x H x W (RGB in [0, 1], H and W free). Output "logits": float32
1 x 2 x H x W. One fixed 3 x 3 convolution (padding 1) computes
    groove logit = 5.0 - 10 * mean3x3(R)   (> 0 where the local mean of red < 0.5)
    ink logit    = 3.0 - 10 * mean3x3(G)   (> 0 where the local mean of green < 0.3)
so a test can predict the masks it gives exactly. Exit 3 when the onnx package is missing.
"""
import sys

try:
    import numpy as np
    import onnx
    from onnx import TensorProto, helper, numpy_helper
except ImportError as e:  # pragma: no cover
    print(f"onnx/numpy not available: {e}", file=sys.stderr)
    sys.exit(3)


def main() -> int:
    if len(sys.argv) != 2:
        print("usage: make_test_segmenter.py OUT.onnx", file=sys.stderr)
        return 2
    w = np.zeros((2, 3, 3, 3), dtype=np.float32)
    w[0, 0, :, :] = -10.0 / 9.0  # groove: from red
    w[1, 1, :, :] = -10.0 / 9.0  # ink: from green
    b = np.array([5.0, 3.0], dtype=np.float32)
    conv = helper.make_node("Conv", ["image", "W", "B"], ["logits"], kernel_shape=[3, 3],
                            pads=[1, 1, 1, 1])
    graph = helper.make_graph(
        [conv], "inkcell_test_segmenter",
        [helper.make_tensor_value_info("image", TensorProto.FLOAT, [1, 3, "H", "W"])],
        [helper.make_tensor_value_info("logits", TensorProto.FLOAT, [1, 2, "H", "W"])],
        initializer=[numpy_helper.from_array(w, "W"), numpy_helper.from_array(b, "B")])
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 11)])
    model.ir_version = 7  # readable by OpenCV DNN 4.6
    onnx.checker.check_model(model)
    onnx.save(model, sys.argv[1])
    return 0


if __name__ == "__main__":
    sys.exit(main())
