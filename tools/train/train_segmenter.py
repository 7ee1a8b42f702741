#!/usr/bin/python3
"""Trains the inspection segmenter shipped in models/inspection/ and exports it to ONNX.

A small U-Net (about 280 k parameters: 12-24-48-96 channels, three 2x poolings) that maps the
ball's window (onnx_segmenter.h: BallWindow, 3 x P x P RGB in [0, 1]) to two logits per pixel,
groove (the physical groove, also under ink) and ink. Trained on CPU with Debian's python3-torch
on domain-randomised renders (`inkcell render --dataset`, sim/render/segmenter_data.h) with the
true masks' area fractions as soft targets (binary cross-entropy), so that the sigmoid of a logit
is the pixel's fraction, which the inspection counts as area.

    bash tools/deps.sh train   # python3-torch: not installed by the test command
    # data (about 5 min on 2 cores), then training (<= --minutes of CPU, 2 threads)
    build/tools/inkcell/inkcell render --dataset --out /tmp/seg/train --dataset-count 1200 \
        --dataset-first-seed 1
    build/tools/inkcell/inkcell render --dataset --out /tmp/seg/heldout --dataset-count 150 \
        --dataset-first-seed 1000001
    /usr/bin/python3 tools/train/train_segmenter.py --train /tmp/seg/train \
        --heldout /tmp/seg/heldout --out models/inspection/segmenter.onnx --minutes 13

Writes the model and, beside it, MODEL.json (the card: command, seed, data version, parameter
count, steps, held-out per-pixel metrics). Deterministic for a seed and thread count.
"""
import argparse
import json
import math
import os
import sys
import time

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

DATA_VERSION = 2  # sim/render/segmenter_data.h kSegmenterDataVersion


def block(cin, cout):
    return nn.Sequential(
        nn.Conv2d(cin, cout, 3, padding=1, bias=False), nn.BatchNorm2d(cout), nn.ReLU(inplace=True),
        nn.Conv2d(cout, cout, 3, padding=1, bias=False), nn.BatchNorm2d(cout), nn.ReLU(inplace=True))


class UNet(nn.Module):
    def __init__(self, c=(12, 24, 48, 96)):
        super().__init__()
        self.e1, self.e2, self.e3 = block(3, c[0]), block(c[0], c[1]), block(c[1], c[2])
        self.mid = block(c[2], c[3])
        self.u3 = nn.ConvTranspose2d(c[3], c[2], 2, stride=2)
        self.d3 = block(2 * c[2], c[2])
        self.u2 = nn.ConvTranspose2d(c[2], c[1], 2, stride=2)
        self.d2 = block(2 * c[1], c[1])
        self.u1 = nn.ConvTranspose2d(c[1], c[0], 2, stride=2)
        self.d1 = block(2 * c[0], c[0])
        self.head = nn.Conv2d(c[0], 2, 1)

    def forward(self, x):
        e1 = self.e1(x)
        e2 = self.e2(F.max_pool2d(e1, 2))
        e3 = self.e3(F.max_pool2d(e2, 2))
        m = self.mid(F.max_pool2d(e3, 2))
        d3 = self.d3(torch.cat([self.u3(m), e3], 1))
        d2 = self.d2(torch.cat([self.u2(d3), e2], 1))
        d1 = self.d1(torch.cat([self.u1(d2), e1], 1))
        return self.head(d1)


def load(prefix):
    x = np.load(prefix + ".x.npy")
    y = np.load(prefix + ".y.npy")
    if x.ndim != 4 or x.shape[1] != 3 or y.shape != (x.shape[0], 2) + x.shape[2:]:
        raise SystemExit(f"{prefix}: unexpected shapes {x.shape} {y.shape}")
    return torch.from_numpy(x), torch.from_numpy(y)


def batch(x, y, idx, crop, gen):
    """Random crops with flips, 90-degree turns, and a gain/colour jitter on the input."""
    n, _, h, w = x.shape
    xs, ys = [], []
    for i in idx:
        top = int(torch.randint(0, h - crop + 1, (1,), generator=gen))
        left = int(torch.randint(0, w - crop + 1, (1,), generator=gen))
        xi = x[i, :, top:top + crop, left:left + crop].float() / 255
        yi = y[i, :, top:top + crop, left:left + crop].float() / 255
        k = int(torch.randint(0, 4, (1,), generator=gen))
        xi, yi = torch.rot90(xi, k, (1, 2)), torch.rot90(yi, k, (1, 2))
        if torch.rand(1, generator=gen) < 0.5:
            xi, yi = xi.flip(2), yi.flip(2)
        gain = 0.8 + 0.4 * torch.rand(1, generator=gen)
        tint = 0.93 + 0.14 * torch.rand(3, 1, 1, generator=gen)
        xi = (xi * gain * tint).clamp(0, 1)
        xs.append(xi)
        ys.append(yi)
    return torch.stack(xs), torch.stack(ys)


def evaluate(model, x, y, chunk=8):
    """Per-pixel metrics on whole windows: IoU at 0.5 and the error of the summed fractions."""
    model.eval()
    inter = np.zeros(2)
    union = np.zeros(2)
    area_pred = np.zeros(2)
    area_true = np.zeros(2)
    cov_err = []
    with torch.no_grad():
        for s in range(0, x.shape[0], chunk):
            xb = x[s:s + chunk].float() / 255
            yb = y[s:s + chunk].float() / 255
            p = torch.sigmoid(model(xb))
            for c in range(2):
                pb, tb = p[:, c] > 0.5, yb[:, c] > 0.5
                inter[c] += (pb & tb).sum().item()
                union[c] += (pb | tb).sum().item()
                area_pred[c] += p[:, c].sum().item()
                area_true[c] += yb[:, c].sum().item()
            for i in range(xb.shape[0]):
                g_true = yb[i, 0].sum().item()
                if g_true < 50 or yb[i, 1].sum().item() < 50:
                    continue
                true_cov = torch.minimum(yb[i, 0], yb[i, 1]).sum().item() / g_true
                pred_cov = torch.minimum(p[i, 0], p[i, 1]).sum().item() / max(p[i, 0].sum().item(), 1e-6)
                cov_err.append(abs(pred_cov - true_cov))
    model.train()
    cov_err = np.array(cov_err) if cov_err else np.zeros(1)
    return {
        "groove_iou": inter[0] / max(union[0], 1), "ink_iou": inter[1] / max(union[1], 1),
        "groove_area_ratio": area_pred[0] / max(area_true[0], 1),
        "ink_area_ratio": area_pred[1] / max(area_true[1], 1),
        "window_coverage_abs_error_median": float(np.median(cov_err)),
        "window_coverage_abs_error_p95": float(np.percentile(cov_err, 95)),
        "window_coverage_within_1pp": float(np.mean(cov_err <= 0.01)),
        "windows_with_ink": int(cov_err.size),
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--train", required=True, help="prefix of the training .npy pair")
    ap.add_argument("--heldout", required=True, help="prefix of the held-out .npy pair")
    ap.add_argument("--out", required=True, help="ONNX file to write")
    ap.add_argument("--minutes", type=float, default=13.0, help="training time budget")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--seed", type=int, default=16)
    ap.add_argument("--crop", type=int, default=128)
    ap.add_argument("--batch", type=int, default=8)
    ap.add_argument("--lr", type=float, default=3e-3)
    a = ap.parse_args()
    torch.set_num_threads(a.threads)
    torch.manual_seed(a.seed)
    gen = torch.Generator().manual_seed(a.seed)
    x, y = load(a.train)
    hx, hy = load(a.heldout)
    model = UNet()
    params = sum(p.numel() for p in model.parameters())
    print(f"train {tuple(x.shape)}, held-out {tuple(hx.shape)}, {params} parameters", flush=True)
    opt = torch.optim.AdamW(model.parameters(), lr=a.lr, weight_decay=1e-4)
    budget = 60 * a.minutes
    t0 = time.time()
    step = 0
    # Ink pixels are rarer than groove pixels: weigh the ink channel up.
    pos_weight = torch.tensor([1.0, 2.0]).view(1, 2, 1, 1)
    while True:
        elapsed = time.time() - t0
        if elapsed > budget:
            break
        lr = a.lr * 0.5 * (1 + math.cos(math.pi * min(1.0, elapsed / budget)))
        for g in opt.param_groups:
            g["lr"] = lr
        idx = torch.randint(0, x.shape[0], (a.batch,), generator=gen).tolist()
        xb, yb = batch(x, y, idx, a.crop, gen)
        logits = model(xb)
        w = 1 + (pos_weight - 1) * yb
        loss = F.binary_cross_entropy_with_logits(logits, yb, weight=w)
        opt.zero_grad()
        loss.backward()
        opt.step()
        step += 1
        if step % 100 == 0:
            print(f"step {step} {elapsed:.0f} s loss {loss.item():.4f} lr {lr:.5f}", flush=True)
    train_s = time.time() - t0
    metrics = evaluate(model, hx, hy)
    print("held-out:", json.dumps(metrics), flush=True)
    model.eval()
    os.makedirs(os.path.dirname(os.path.abspath(a.out)), exist_ok=True)
    tmp = a.out + ".tmp"
    dummy = torch.zeros(1, 3, x.shape[2], x.shape[3])
    torch.onnx.export(model, dummy, tmp, opset_version=11, input_names=["image"],
                      output_names=["logits"],
                      dynamic_axes={"image": {2: "H", 3: "W"}, "logits": {2: "H", 3: "W"}})
    os.replace(tmp, a.out)
    card = {
        "model": os.path.basename(a.out),
        "contract": "services/inspection/core/onnx_segmenter.h: input 1x3xPxP RGB [0,1] of the "
                    "ball window (BallWindow), output 1x2xPxP logits (groove, ink)",
        "window_pixels": int(x.shape[2]),
        "architecture": "U-Net 12-24-48-96, BatchNorm, ConvTranspose up, 1x1 head",
        "parameters": params,
        "command": " ".join(["/usr/bin/python3", "tools/train/train_segmenter.py"] + sys.argv[1:]),
        "seed": a.seed, "threads": a.threads, "steps": step, "train_seconds": round(train_s),
        "batch": a.batch, "crop": a.crop, "lr": a.lr,
        "data_version": DATA_VERSION,
        "train_samples": int(x.shape[0]), "heldout_samples": int(hx.shape[0]),
        "torch": torch.__version__, "onnx_opset": 11,
        "heldout_metrics": metrics,
    }
    with open(os.path.splitext(a.out)[0] + ".json", "w") as f:
        json.dump(card, f, indent=2)
        f.write("\n")
    print(f"wrote {a.out} ({os.path.getsize(a.out)} bytes) after {step} steps", flush=True)


if __name__ == "__main__":
    main()
