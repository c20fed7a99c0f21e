#!/usr/bin/env python3
"""Dev-only: time MediaPipe Hands 0.10.14 (legacy solutions API, model_complexity=1, or 0 for the
lite models when a request says "model_complexity": 0) on the given
frames, the same way diversign's `bench hands` times itself: decode first, then time `process()` alone.

Usage:
  python time_mediapipe.py {video|image} MAX_HANDS FILE...   -> prints one JSON object
  python time_mediapipe.py serve                             -> one JSON request per stdin line,
      {"mode": "video"|"image", "max_hands": N, "files": [...], "whole": bool, "model_complexity": 0|1},
      one JSON answer per
      stdout line (with "whole", each frame's time includes reading and decoding its file),
      {"frames", "times_ms": [...], "median_ms", "hands"}, after a first line {"ready": true} once
      the imports are done. `diversign bench hands` uses this to
      alternate rounds of MediaPipe and diversign on the same frames in the same run.
Each timing pass builds a fresh graph (like diversign's tracker reset), warms it on the first frame
with a throw-away graph, then times every frame. Needs a Python with mediapipe==0.10.14 and opencv.
"""
import json, sys, time
import cv2
import mediapipe as mp

_cache = {}


def load(f):
    if f not in _cache:
        im = cv2.imread(f)
        if im is None:
            raise SystemExit(f"{f}: cannot read image")
        _cache[f] = cv2.cvtColor(im, cv2.COLOR_BGR2RGB)
    return _cache[f]


def read_rgb(f):
    im = cv2.imread(f)
    if im is None:
        raise SystemExit(f"{f}: cannot read image")
    return cv2.cvtColor(im, cv2.COLOR_BGR2RGB)


def time_pass(mode, max_hands, files, whole=False, complexity=1):
    """`whole`: each frame's time includes reading its file and decoding it (cv2.imread, BGR->RGB),
    as a program processing files sees it; otherwise frames are decoded first."""
    imgs = [load(f) for f in files]
    opts = dict(static_image_mode=(mode == "image"), max_num_hands=max_hands, model_complexity=complexity,
                min_detection_confidence=0.5, min_tracking_confidence=0.5)
    with mp.solutions.hands.Hands(**opts) as warm:
        warm.process(imgs[0])  # warm-up, not counted
    times, found = [], 0
    with mp.solutions.hands.Hands(**opts) as h:
        for f, im in zip(files, imgs):
            t = time.perf_counter()
            if whole:
                im = read_rgb(f)
            r = h.process(im)
            times.append((time.perf_counter() - t) * 1000)
            found += len(r.multi_hand_landmarks or [])
    s = sorted(times)
    return {"frames": len(times), "times_ms": times, "median_ms": s[len(s) // 2],
            "mean_ms": sum(times) / len(times), "p90_ms": s[int(0.9 * (len(s) - 1))], "hands": found}


if sys.argv[1] == "serve":
    # Say when the imports are done, so that the caller's timing never overlaps our start-up.
    print(json.dumps({"ready": True}), flush=True)
    for line in sys.stdin:
        if not line.strip():
            continue
        req = json.loads(line)
        print(json.dumps(time_pass(req["mode"], int(req["max_hands"]), req["files"], bool(req.get("whole")),
                                   int(req.get("model_complexity", 1)))), flush=True)
else:
    print(json.dumps(time_pass(sys.argv[1], int(sys.argv[2]), sys.argv[3:])))
