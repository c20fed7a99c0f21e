#!/usr/bin/env python3
"""Dev-only: MediaPipe 0.10.14's own outputs with the *lite* models (model_complexity=0), on the
repository's perception fixtures, for the lite conformance test (crates/cli/tests/hands_parity.rs).

Run with a Python that has mediapipe==0.10.14 and opencv (a venv):
    python scripts/dev/make_lite_reference.py crates/hands/tests/fixtures
Writes reference-lite.jsonl beside each fixture set's reference.jsonl, for exactly the files that
reference lists: photos in image mode (static_image_mode=True), the two frame folders in video mode,
max_num_hands=2, 0.5/0.5 - the settings of the full-model references, only the models differ.
"""
import json
import sys

import cv2
import mediapipe as mp

from mp_reference import hands_json

dst = sys.argv[1]


def run(folder, static):
    refs = [json.loads(l) for l in open(f"{dst}/{folder}/reference.jsonl")]
    opts = dict(static_image_mode=static, max_num_hands=2, model_complexity=0,
                min_detection_confidence=0.5, min_tracking_confidence=0.5)
    with open(f"{dst}/{folder}/reference-lite.jsonl", "w") as out:
        hands = mp.solutions.hands.Hands(**opts)
        for r in refs:
            if static:  # image mode: each photo on its own, as the full reference
                hands.close()
                hands = mp.solutions.hands.Hands(**opts)
            img = cv2.imread(f"{dst}/{folder}/{r['file']}")
            res = hands.process(cv2.cvtColor(img, cv2.COLOR_BGR2RGB))
            line = {k: r[k] for k in ("frame", "file") if k in r}
            line.update(width=img.shape[1], height=img.shape[0], hands=hands_json(res))
            out.write(json.dumps(line) + "\n")
        hands.close()
    print(f"{folder}: {len(refs)} lines")


for folder in ["sparrow", "drone", "stills"]:
    run(folder, True)
for folder in ["landmarker_test_video", "gesture_test_video"]:
    run(folder, False)
