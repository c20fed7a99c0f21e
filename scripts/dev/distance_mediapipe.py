#!/usr/bin/env python3
"""MediaPipe 0.10.14 itself on the shrunk land frames `diversign distance --views` wrote (dev only;
needs mediapipe==0.10.14 in a venv). For each hand width: the hands MediaPipe finds at full size
found again in the shrunk frame, by the rule of crates/eval/src/distance.rs (the median landmark
within half the hand's diagonal of where the full-size landmarks say it is). Prints one line per
width, for docs/perception.md.

Usage: distance_mediapipe.py OUT_DIR   (the --out of `diversign distance --views`)
"""
import collections
import json
import os
import sys

import cv2
import mediapipe as mp
import numpy as np

out = sys.argv[1]
views = [json.loads(l) for l in open(os.path.join(out, "views.jsonl"))]
hands = mp.solutions.hands.Hands(static_image_mode=True, max_num_hands=2, model_complexity=1,
                                 min_detection_confidence=0.5, min_tracking_confidence=0.5)


def detect(img_bgr):
    r = hands.process(cv2.cvtColor(img_bgr, cv2.COLOR_BGR2RGB))
    h, w = img_bgr.shape[:2]
    return [np.array([[p.x * w, p.y * h] for p in lm.landmark]) for lm in (r.multi_hand_landmarks or [])]


def width(hs):
    return max(((h.max(0) - h.min(0)).max() for h in hs), default=0.0)


full = {}
stats = collections.defaultdict(lambda: [0, 0])
for v in views:
    photo = v["photo"]
    if photo not in full:
        full[photo] = detect(cv2.imread(photo))
    fh = full[photo]
    if not fh:
        continue
    img = cv2.imread(photo)
    h, w = img.shape[:2]
    k = v["width_px"] / width(fh)
    sw, sh = max(1, round(w * k)), max(1, round(h * k))
    ox, oy = (w - sw) // 2, (h - sh) // 2
    got = detect(cv2.imread(os.path.join(out, v["view"])))
    for hand in fh:
        exp = np.stack([ox + hand[:, 0] * sw / w, oy + hand[:, 1] * sh / h], 1)
        size = np.linalg.norm(exp.max(0) - exp.min(0))
        found = any(np.median(np.linalg.norm(g - exp, axis=1)) < 0.5 * size for g in got)
        s = stats[v["width_px"]]
        s[0] += 1
        s[1] += found
for wpx in sorted(stats, reverse=True):
    n, f = stats[wpx]
    print(f"mediapipe 0.10.14 | land | {wpx:g} px | found {f}/{n} = {f / n:.2f}")
