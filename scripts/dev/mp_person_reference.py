"""Dev-only: MediaPipe 0.10.14's own person detector (its PoseDetectionCpu subgraph, the first
stage of mp.solutions.pose) on images, one JSON line per image: score, relative box and the 4
keypoints of each person. Made crates/hands/tests/fixtures/person-reference.jsonl (run from the
repository's root over the fixtures' photos, paths then made relative to the fixtures folder).
Needs mediapipe==0.10.14 and Pillow in a venv."""
import sys, json
import numpy as np
from PIL import Image
from mediapipe.framework import calculator_pb2
from mediapipe.python.solution_base import SolutionBase
from google.protobuf import text_format
cfg = text_format.Parse('''
input_stream: "image"
output_stream: "pose_detections"
node { calculator: "PoseDetectionCpu" input_stream: "IMAGE:image" output_stream: "DETECTIONS:pose_detections" }
''', calculator_pb2.CalculatorGraphConfig())
sol = SolutionBase(graph_config=cfg, outputs=['pose_detections'])
for p in sys.argv[1:]:
    img = np.asarray(Image.open(p).convert('RGB'))
    r = sol.process({'image': img})
    out = []
    for d in (r.pose_detections or []):
        bb = d.location_data.relative_bounding_box
        kps = [[k.x, k.y] for k in d.location_data.relative_keypoints]
        out.append({'score': d.score[0], 'box': [bb.xmin, bb.ymin, bb.width, bb.height], 'keypoints': kps})
    print(json.dumps({'file': p, 'detections': out}))
