#!/usr/bin/env python3
"""Dev-only: time MediaPipe Hands 0.10.14 (legacy solutions API, model_complexity=1) on the given
frames, the same way diversign's `bench hands` times itself: decode first, then time `process()` alone.

Usage: python time_mediapipe.py {video|image} MAX_HANDS FILE...   -> prints one JSON object
Needs a Python with mediapipe==0.10.14 and opencv (pip install mediapipe==0.10.14 in a venv).
"""
import json, sys, time
import cv2
import mediapipe as mp

mode, max_hands, files = sys.argv[1], int(sys.argv[2]), sys.argv[3:]
imgs = [cv2.cvtColor(cv2.imread(f), cv2.COLOR_BGR2RGB) for f in files]
with mp.solutions.hands.Hands(static_image_mode=(mode == "image"), max_num_hands=max_hands, model_complexity=1,
                              min_detection_confidence=0.5, min_tracking_confidence=0.5) as hands:
    hands.process(imgs[0])  # warm-up, not counted
    times, found = [], 0
    with mp.solutions.hands.Hands(static_image_mode=(mode == "image"), max_num_hands=max_hands,
                                  model_complexity=1) as h2:
        for im in imgs:
            t = time.perf_counter()
            r = h2.process(im)
            times.append((time.perf_counter() - t) * 1000)
            found += len(r.multi_hand_landmarks or [])
times_sorted = sorted(times)
print(json.dumps({"frames": len(times), "median_ms": times_sorted[len(times) // 2], "mean_ms": sum(times) / len(times),
                  "p90_ms": times_sorted[int(0.9 * (len(times) - 1))], "hands": found}))
