#!/usr/bin/env python3
"""Dev-only: convert the landmark data of ../shared/data into diversign landmark CSVs under data/landmarks/.

Run once from the repository root: python3 scripts/dev/import_shared_landmarks.py ../shared/data
The outputs are committed; tests and the demo never read ../shared. Label mapping (documented in
data/landmarks/README.md): in-vocabulary shapes get the gesture name, other shapes a lowercase name.
"""
import csv, json, os, shutil, sys

src = sys.argv[1] if len(sys.argv) > 1 else "../shared/data"
dst = "data/landmarks"
COLS = [f"{c}{i}" for i in range(21) for c in "xyz"]
COLS_B = [c + "_b" for c in COLS]
HEADER = ["label", "group", "session", "pose", "source", "file", "width", "height"] + COLS + COLS_B


def fmt(v):
    return repr(float(v)) if v != "" else ""


def write(name, rows, licence_dir):
    os.makedirs(f"{dst}/{name}", exist_ok=True)
    with open(f"{dst}/{name}/landmarks.csv", "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(HEADER)
        for r in rows:
            a = [fmt(v) for v in r["a"]] if r["a"] else [""] * 63
            b = [fmt(v) for v in r["b"]] if r.get("b") else [""] * 63
            w.writerow([r["label"], r["group"], r.get("session", name), r.get("pose", ""), name, r["file"], r["w"], r["h"]] + a + b)
    shutil.copy(f"{licence_dir}/LICENSE", f"{dst}/{name}/LICENSE")
    shutil.copy(f"{licence_dir}/SOURCE.md", f"{dst}/{name}/UPSTREAM_SOURCE.md")
    print(name, len(rows))


def flat(lm):
    return [v for p in lm for v in p]


# session = the recording session / people: one per source (sparrow: 1 person; drone: 2 people,
# not separable; scuba: 1 person; mediapipe_samples: Pixabay clips of other people).
# sparrow: the author's MediaPipe landmarks (landmarks.csv), 480x360 photos, one person.
SPARROW = {"open_palm": "Hold", "peace": "Tracking", "thumbs_up": "Surfacing", "thumbs_down": "Diving", "horns": "horns"}
rows = []
for r in csv.DictReader(open(f"{src}/photos/sparrow/landmarks.csv")):
    rows.append(dict(label=SPARROW[r["label"]], group=f"sparrow/{r['file']}", file=r["file"], w=480, h=360,
                     a=[r[c] for c in COLS]))
write("sparrow", rows, f"{src}/photos/sparrow")

# drone: MediaPipe 0.10.14 reference outputs on the photos; the raised hand is the one with the
# highest wrist (smallest y); the other (idle, at the side) goes in the _b columns.
DRONE = {"left": "Left", "right": "Right", "palm": "Hold", "up": "Surfacing", "down": "Diving", "closer": "Tracking",
         "further": "Tracking", "emergency": "fist", "take_off": "index_up", "no_class": "no_class"}
rows = []
for l in open(f"{src}/photos/drone/mediapipe-0.10.14-reference.jsonl"):
    d = json.loads(l)
    cls = d["file"].split("/")[0]
    hands = sorted(d["hands"], key=lambda h: h["landmarks"][0][1])
    rows.append(dict(label=DRONE[cls], group=f"drone/{d['file']}", file=d["file"], w=d["width"], h=d["height"],
                     a=flat(hands[0]["landmarks"]) if hands else None,
                     b=flat(hands[1]["landmarks"]) if len(hands) > 1 else None))
write("drone", rows, f"{src}/photos/drone")

# scuba: landmark sequences (no images; 640x480 webcam assumed). ascend seq 5-9 are made with both
# hands (two thumbs up) -> SurfacingTop; stop seq 0-14 open hand -> Hold, 15-19 raised fist -> fist.
frames = {}
for r in csv.DictReader(open(f"{src}/sequences/scuba/frames.csv")):
    key = (r["label"], int(r["sequence"]), int(r["frame"]))
    fr = frames.setdefault(key, {})
    if r["hand_slot"] in ("0", "1"):
        fr[int(r["hand_slot"])] = [r[c] for c in COLS]
rows = []
for (lab, seq, frame), hands in sorted(frames.items()):
    if lab == "ascend":
        label = "SurfacingTop" if 5 <= seq <= 9 else "Surfacing"
    elif lab == "descend":
        label = "Diving"
    elif lab == "stop":
        label = "Hold" if seq <= 14 else "fist"
    elif lab == "ok":
        label = "ok"
    else:
        label = "not_ok"
    # Pose groups: the sequences were recorded in three runs whose wrist roll differs by up to 90°
    # (wrist -> middle MCP angle of sequences 0-4, 5-14 and 15-19); the leave-pose-out evaluation
    # holds one run out at a time.
    pose = "p0" if seq <= 4 else ("p1" if seq <= 14 else "p2")
    rows.append(dict(label=label, group=f"scuba/{lab}/{seq}", file=f"{lab}/{seq}/{frame}", w=640, h=480,
                     a=hands.get(0), b=hands.get(1), pose=pose))
write("scuba", rows, f"{src}/sequences/scuba")

# mediapipe_samples: MediaPipe 0.10.14 reference outputs. Thumbs-up stills and gesture_test_video
# (thumbs up once the hand is raised: frames >= 30) -> Surfacing; landmarker_test_video (open hand,
# palm up, reaching toward the camera) -> palm_up; the two-person still (only one hand found) is left out.
rows = []
for l in open(f"{src}/video/mediapipe_samples/mediapipe-0.10.14-reference.jsonl"):
    d = json.loads(l)
    if "file" in d:
        if d["file"] == "landmarker_test_image.jpg":
            continue
        label, group, name = "Surfacing", f"mp/{d['file']}", d["file"]
    elif d["video"] == "gesture_test_video.mp4":
        if d["frame"] < 30:
            continue
        label, group, name = "Surfacing", "mp/gesture_test_video", f"gesture_test_video.mp4#{d['frame']}"
    else:
        label, group, name = "palm_up", "mp/landmarker_test_video", f"landmarker_test_video.mp4#{d['frame']}"
    hands = d["hands"]
    rows.append(dict(label=label, group=group, file=name, w=d["width"], h=d["height"],
                     a=flat(hands[0]["landmarks"]) if hands else None,
                     b=flat(hands[1]["landmarks"]) if len(hands) > 1 else None))
write("mediapipe_samples", rows, f"{src}/video/mediapipe_samples")
