"""Dev-only: MediaPipe Hands results as the repository's reference lines hold them, shared by
make_hands_fixtures.py and make_lite_reference.py (both run from this folder's scripts)."""


def hands_json(res):
    """The hands of one `mp.solutions.hands.Hands.process` result: handedness, its score, the 21
    image-normalised landmarks and the 21 world landmarks of each."""
    out = []
    if res.multi_hand_landmarks:
        for lm, wl, hd in zip(res.multi_hand_landmarks, res.multi_hand_world_landmarks, res.multi_handedness):
            c = hd.classification[0]
            out.append({"handedness": c.label, "handedness_score": round(c.score, 7),
                        "landmarks": [[p.x, p.y, p.z] for p in lm.landmark],
                        "world_landmarks": [[p.x, p.y, p.z] for p in wl.landmark]})
    return out
