#!/usr/bin/env python3
"""Trains a wmscene model on a folder of labelled frames and prints the decisions on another.

    PYTHONPATH=build/python examples/recognise.py --train build/demo/exp2 --test build/demo/drive \
        --target target [--labels CSV] [--model models/example.h5] [--device auto] [--learn]

--labels defaults to the training folder's labels.csv (header `file,<column>,...`, 0/1
columns); the test folder's labels.csv, when there is one, is used to score the decisions (and,
with --learn, as the reward the working memory keeps learning from)."""
import argparse
import os
import sys

import wmscene

IMAGE_EXTENSIONS = (".png", ".jpg", ".jpeg", ".bmp", ".ppm", ".pgm", ".tif", ".tiff")


def read_labels(csv_path, column):
    """file -> True / False from a label CSV (files relative to its folder)."""
    labels = {}
    with open(csv_path) as f:
        header = f.readline().strip().split(",")
        if column not in header:
            raise ValueError("%s: no column '%s' (columns: %s)" % (csv_path, column, ", ".join(header[1:])))
        col = header.index(column)
        for line in f:
            cells = line.strip().split(",")
            if len(cells) > col:
                labels[os.path.normpath(os.path.join(os.path.dirname(csv_path), cells[0]))] = cells[col] == "1"
    return labels


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--train", required=True, help="folder of training frames")
    ap.add_argument("--labels", help="label CSV of the training frames (default: TRAIN/labels.csv)")
    ap.add_argument("--target", required=True, help="the label column of the target place")
    ap.add_argument("--test", required=True, help="folder of frames to recognise")
    ap.add_argument("--model", default="models/example.h5", help="where the model is written")
    ap.add_argument("--device", default="auto", help="auto|opencl|opencl:N|scalar")
    ap.add_argument("--learn", action="store_true", help="keep learning from the test folder's labels")
    args = ap.parse_args()

    labels = args.labels or os.path.join(args.train, "labels.csv")
    os.makedirs(os.path.dirname(os.path.abspath(args.model)), exist_ok=True)
    print("training on %s (labels %s, column %s) ..." % (args.train, labels, args.target), flush=True)
    model = wmscene.build_model(args.train, args.model, labels=labels, target=args.target, device=args.device,
                                units="windows", bins="10x5x5", achromatic=True, min_cluster_size=0.005, wm_size=3, epsilon=0.05)
    print("%r written to %s" % (model, args.model))

    truth_csv = os.path.join(args.test, "labels.csv")
    truth = read_labels(truth_csv, args.target) if os.path.exists(truth_csv) else {}
    if args.learn and not truth:
        raise ValueError("--learn: %s has no labels.csv (the reward)" % args.test)
    rt = wmscene.Runtime(model, device=args.device, learn=args.learn)
    frames = sorted(os.path.join(args.test, n) for n in os.listdir(args.test) if n.lower().endswith(IMAGE_EXTENSIONS))
    if not frames:
        raise ValueError("--test: no image in '%s'" % args.test)
    correct = 0
    for path in frames:
        label = truth.get(os.path.normpath(path))
        r = rt.process(wmscene.load_image(path), source=path, label=label)
        correct += bool(r.get("correct"))
        # The chunks the working memory holds (those that voted), by percept.
        held = [r["chunks"][w["blob"]]["percept"] for w in r["wm"] if 0 <= w["blob"] < len(r["chunks"])]
        print("%-32s %-10s votes %d/%d  %6.1f ms  %s%d chunks, WM: %s" % (
            os.path.basename(path), r["decision"], r["votes"]["target"], r["votes"]["non_target"], r["ms"]["total"],
            "" if label is None else ("correct " if r["correct"] else "WRONG   "), len(r["chunks"]),
            ", ".join(held) or "-"))
    if truth:
        print("%d of %d frames correct" % (correct, len(frames)))
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except ValueError as e:  # bad input: the library's one-line message
        print("recognise.py: %s" % e, file=sys.stderr)
        sys.exit(2)
