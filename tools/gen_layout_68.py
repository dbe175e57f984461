#!/usr/bin/env python3
"""Writes models/layouts/ibug-68.json: the common 68-landmark scheme
(iBUG 300-W / dlib / OpenFace; 1-based: jaw 1-17, brows 18-27, nose 28-36,
eyes 37-48, mouth 49-68) mapped onto the paper's six regions.

The scheme has no forehead points, so the brows stand in for the forehead
region; the lids and eye corners form the eye region. Landmark 1 is on the
subject's right. There are no head markers: head motion is removed with the
landmarks that move least with expression (nose ridge, eye corners).
Run from the repository root: python3 tools/gen_layout_68.py
"""
import json

def region(i):
    if i <= 5: return "right_cheek"
    if i <= 12: return "mouth"      # chin and lower jaw move with the mouth
    if i <= 17: return "left_cheek"
    if i <= 27: return "forehead"   # brows
    if i <= 36: return "nose"
    if i <= 48: return "eye"
    return "mouth"

markers = [{"name": f"LM{i:02}", "role": "face", "region": region(i)} for i in range(1, 69)]
layout = {
    "format": "facepem-layout",
    "version": 1,
    "name": "ibug-68",
    "description": "The common 68-landmark scheme (iBUG 300-W, dlib, OpenFace); "
                   "LMnn is landmark nn (1-based), OpenFace's X_(nn-1).",
    "units": "mm",
    "head_reference": ["LM28", "LM29", "LM30", "LM31", "LM37", "LM40", "LM43", "LM46"],
    # Inner lips (61-68) and the eyes (37-42, 43-48) bound openings of the face.
    "holes": [[f"LM{i}" for i in range(61, 69)], [f"LM{i}" for i in range(37, 43)], [f"LM{i}" for i in range(43, 49)]],
    # Inner-lip pairs (upper, lower) and mouth corners (right, left).
    "lips": {"pairs": [["LM62", "LM68"], ["LM63", "LM67"], ["LM64", "LM66"]], "corners": ["LM49", "LM55"]},
    "markers": markers,
}
with open("models/layouts/ibug-68.json", "w") as f:
    json.dump(layout, f, indent=1)
    f.write("\n")
