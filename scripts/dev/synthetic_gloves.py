#!/usr/bin/env python3
"""SYNTHETIC gloves (dev only; needs opencv-python): each land photo's hands, from the landmarks
`diversign hands PHOTOS... --search off --out LAND.jsonl` found, painted as neoprene gloves (black,
blue, yellow): a mask from the landmarks (the palm polygon and the finger bones, as thick as the
hand is large), the pixels inside replaced by the glove's colour keeping the photo's shading.
docs/underwater.md "Gloves" runs diversign and MediaPipe on the results.

Usage: synthetic_gloves.py LAND.jsonl OUT_DIR   (writes OUT_DIR/{black,blue,yellow}/*.jpg)
"""
import cv2, json, numpy as np, os, sys
COLOURS = {'black': (0.012, 0.012, 0.015), 'blue': (0.05, 0.12, 0.45), 'yellow': (0.75, 0.65, 0.08)}  # RGB albedo
BONES = [(0,1),(1,2),(2,3),(3,4),(0,5),(5,6),(6,7),(7,8),(5,9),(9,10),(10,11),(11,12),(9,13),(13,14),(14,15),(15,16),(13,17),(0,17),(17,18),(18,19),(19,20)]
out = sys.argv[2]
for l in open(sys.argv[1]):
    r = json.loads(l)
    if not r['hands']: continue
    img = cv2.imread(r['file']); h, w = img.shape[:2]
    mask = np.zeros((h, w), np.uint8)
    for hd in r['hands']:
        p = np.array([[q[0]*w, q[1]*h] for q in hd['landmarks']])
        palm = np.mean([np.linalg.norm(p[i]-p[0]) for i in (5, 9, 13, 17)])
        t = max(2, int(palm * 0.28))
        cv2.fillPoly(mask, [p[[0,1,5,9,13,17]].astype(np.int32)], 255)
        for a, b in BONES:
            cv2.line(mask, tuple(p[a].astype(int)), tuple(p[b].astype(int)), 255, t)
        for q in p: cv2.circle(mask, tuple(q.astype(int)), t//2, 255, -1)
    m = cv2.GaussianBlur(mask.astype(np.float32)/255, (5, 5), 0)[..., None]
    lin = (img.astype(np.float32)/255)**2.2
    shade = lin.mean(2, keepdims=True) / max(1e-3, float(np.median(lin[mask > 0].mean(1))))
    for name, rgb in COLOURS.items():
        glove = np.clip(shade * np.array(rgb[::-1], np.float32), 0, 1)
        o = (lin*(1-m) + glove*m) ** (1/2.2)
        d = os.path.join(out, name); os.makedirs(d, exist_ok=True)
        cv2.imwrite(os.path.join(d, r['file'].split('fixtures/')[1].replace('/', '_')), (o*255+0.5).astype(np.uint8))
