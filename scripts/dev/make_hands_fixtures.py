#!/usr/bin/env python3
"""Dev-only: assemble the perception conformance fixtures in crates/hands/tests/fixtures/.

Run with a Python that has mediapipe==0.10.14 and opencv (a venv):
    python scripts/dev/make_hands_fixtures.py ../shared/data crates/hands/tests/fixtures
- photos: a fixed subset of the shared photos, bytes unchanged, with the shared MediaPipe reference lines;
- video: frames of the two sample videos decoded with OpenCV and re-encoded as JPEG (a few MB instead of
  lossless), with a MediaPipe 0.10.14 reference computed here on exactly those JPEG files, in video mode,
  with the same settings as the shared reference (max_num_hands=2, model_complexity=1, 0.5/0.5).
"""
import json, os, shutil, sys
import cv2
import mediapipe as mp

from mp_reference import hands_json

src, dst = sys.argv[1], sys.argv[2]


def ref_lines(path):
    return [json.loads(l) for l in open(path)]


def copy_photos(name, files):
    os.makedirs(f"{dst}/{name}", exist_ok=True)
    ref = {r["file"]: r for r in ref_lines(f"{src}/photos/{name}/mediapipe-0.10.14-reference.jsonl")}
    with open(f"{dst}/{name}/reference.jsonl", "w") as out:
        for f in files:
            os.makedirs(os.path.dirname(f"{dst}/{name}/{f}"), exist_ok=True)
            shutil.copy(f"{src}/photos/{name}/{f}", f"{dst}/{name}/{f}")
            out.write(json.dumps(ref[f]) + "\n")
    shutil.copy(f"{src}/photos/{name}/LICENSE", f"{dst}/{name}/LICENSE")


sparrow = [f"{c}/{n}.jpg" for c in ["open_palm", "peace", "horns", "thumbs_up", "thumbs_down"] for n in range(0, 56, 7)]
copy_photos("sparrow", sparrow)
drone = []
for c in sorted(os.listdir(f"{src}/photos/drone")):
    if os.path.isdir(f"{src}/photos/drone/{c}"):
        drone += [f"{c}/{f}" for f in sorted(os.listdir(f"{src}/photos/drone/{c}"))[:4]]
# A shared frame in which MediaPipe finds no hand: it tests the empty result.
drone += ["right/f43ab3a4-c3ff-4178-a349-9b7d7a4d36d6_org.jpg"]
copy_photos("drone", sorted(set(f for f in drone if os.path.exists(f"{src}/photos/drone/{f}"))))

# Stills (static mode) with the shared reference.
os.makedirs(f"{dst}/stills", exist_ok=True)
ms = f"{src}/video/mediapipe_samples"
ref = ref_lines(f"{ms}/mediapipe-0.10.14-reference.jsonl")
with open(f"{dst}/stills/reference.jsonl", "w") as out:
    for r in ref:
        if "file" in r:
            shutil.copy(f"{ms}/{r['file']}", f"{dst}/stills/{r['file']}")
            out.write(json.dumps(r) + "\n")
shutil.copy(f"{ms}/LICENSE", f"{dst}/stills/LICENSE")


for video, first, last, q in [("landmarker_test_video", 0, 60, 95), ("gesture_test_video", 20, 60, 90)]:
    d = f"{dst}/{video}"
    os.makedirs(d, exist_ok=True)
    cap = cv2.VideoCapture(f"{ms}/{video}.mp4")
    i = 0
    names = []
    while True:
        ok, frame = cap.read()
        if not ok or i >= last:
            break
        if i >= first:
            n = f"{i:04d}.jpg"
            cv2.imwrite(f"{d}/{n}", frame, [cv2.IMWRITE_JPEG_QUALITY, q])
            names.append(n)
        i += 1
    with mp.solutions.hands.Hands(static_image_mode=False, max_num_hands=2, model_complexity=1,
                                  min_detection_confidence=0.5, min_tracking_confidence=0.5) as hands, \
            open(f"{d}/reference.jsonl", "w") as out:
        for k, n in enumerate(names):
            img = cv2.imread(f"{d}/{n}")
            res = hands.process(cv2.cvtColor(img, cv2.COLOR_BGR2RGB))
            out.write(json.dumps({"frame": k, "file": n, "width": img.shape[1], "height": img.shape[0],
                                  "hands": hands_json(res)}) + "\n")
    shutil.copy(f"{ms}/LICENSE", f"{d}/LICENSE")
print("done")
