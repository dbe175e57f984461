#!/usr/bin/env python3
"""Writes models/layouts/facepem-103.json: the default 103-marker layout
(95 face + 4 head + 4 neck, like Deng & Ma 2008, Fig. 1).

Axes: x towards the actor's left, y up, z forward (out of the face); mm.
Rest positions lie on a smooth face surface sized from
shared/notes/face-figures.md: cheekbone width ~134 mm, nasion-to-chin
~117 mm, mouth width 50 mm, inner lips 1 mm apart at rest.
Run from the repository root: python3 tools/gen_layout_103.py
"""
import json, math

def depth(x, y):
    """Face surface z(x, y): a horizontally curved shell, the forehead sloping
    back, the chin receding, the nose and lips standing out."""
    z = 92.0 - x * x / 105.0
    if y > 40:
        z -= (y - 40) ** 2 / 140.0
    if y < -55:
        z -= (-55 - y) ** 2 / 90.0
    # nose ridge: rises from the nasion (y=35) to the tip (y=0)
    if -14 < y < 38:
        t = min(1.0, max(0.0, (38 - y) / 38.0))
        z += 17.0 * t * math.exp(-x * x / (2 * 7.0 ** 2))
    # lips protrude a little
    z += 5.0 * math.exp(-(x * x) / (2 * 16.0 ** 2) - (y + 30) ** 2 / (2 * 8.0 ** 2))
    # eye sockets are recessed
    for sx in (-31.0, 31.0):
        z -= 7.0 * math.exp(-((x - sx) ** 2) / (2 * 11.0 ** 2) - (y - 30) ** 2 / (2 * 8.0 ** 2))
    return round(z, 2)

markers = []

def add(name, region, x, y, role="face", z=None):
    markers.append({"name": name, "role": role, "region": region,
                    "rest": [round(x, 2), round(y, 2), depth(x, y) if z is None else z]})

def pair(name, region, x, y):
    """A marker on each side: _R at -x (actor's right), _L at +x."""
    add(name + "_R", region, -x, y)
    add(name + "_L", region, x, y)

# forehead (14)
for i, x in enumerate([-36, -18, 0, 18, 36]):
    add(f"FH_LO{i+1}", "forehead", x, 62)
for i, x in enumerate([-40, -20, 0, 20, 40]):
    add(f"FH_MID{i+1}", "forehead", x, 78)
for i, x in enumerate([-27, -9, 9, 27]):
    add(f"FH_HI{i+1}", "forehead", x, 92)
# eye region: brows, lids, corners, under-eye, crow's feet (21)
for i, (x, y) in enumerate([(16, 47), (28, 50), (40, 50), (50, 46)]):
    pair(f"BROW{i+1}", "eye", x, y)
add("GLABELLA", "eye", 0, 47)
pair("LID_UP", "eye", 31, 36)
pair("LID_LO", "eye", 31, 25)
pair("EYE_IN", "eye", 20, 30)
pair("EYE_OUT", "eye", 44, 31)
pair("UNDER_EYE", "eye", 31, 17)
pair("CROW", "eye", 54, 29)
# nose (9)
add("NASION", "nose", 0, 35)
add("NOSE_BRIDGE", "nose", 0, 22)
add("NOSE_DORSUM", "nose", 0, 10)
add("NOSE_TIP", "nose", 0, 0)
add("SUBNASALE", "nose", 0, -12)
pair("NOSE_SIDE", "nose", 10, 12)
pair("ALA", "nose", 16, -4)
# cheeks (13 each)
for i, (x, y) in enumerate([(42, 15), (55, 15), (67, 15), (36, 0), (50, 0), (64, 0),
                            (38, -15), (52, -15), (66, -15), (40, -32), (54, -32),
                            (42, -50), (56, -50)]):
    add(f"CHEEK{i+1:02}_L", "left_cheek", x, y)
for i, (x, y) in enumerate([(42, 15), (55, 15), (67, 15), (36, 0), (50, 0), (64, 0),
                            (38, -15), (52, -15), (66, -15), (40, -32), (54, -32),
                            (42, -50), (56, -50)]):
    add(f"CHEEK{i+1:02}_R", "right_cheek", -x, y)
# mouth: lips, corners, philtrum, chin, jaw (25)
add("PHILTRUM", "mouth", 0, -16)
for i, x in enumerate([-9, 0, 9]):
    add(f"ULIP_OUT{i+1}", "mouth", x, -22)
for i, x in enumerate([-10, 0, 10]):
    add(f"ULIP_IN{i+1}", "mouth", x, -29.5)
for i, x in enumerate([-10, 0, 10]):
    add(f"LLIP_IN{i+1}", "mouth", x, -30.5)
for i, x in enumerate([-9, 0, 9]):
    add(f"LLIP_OUT{i+1}", "mouth", x, -38)
pair("MOUTH_CORNER", "mouth", 25, -30)
pair("ULIP_SIDE", "mouth", 18, -25)
pair("LLIP_SIDE", "mouth", 18, -35)
add("CHIN_TOP", "mouth", 0, -62)
pair("CHIN_SIDE", "mouth", 15, -60)
add("MENTON", "mouth", 0, -78)
pair("JAW", "mouth", 30, -72)
# head band (4) and neck (4): rigid with the skull / below the jaw
add("HEAD_FRONT", None, 0, 112, role="head", z=72.0)
add("HEAD_TOP", None, 0, 128, role="head", z=-20.0)
add("HEAD_R", None, -76, 88, role="head", z=8.0)
add("HEAD_L", None, 76, 88, role="head", z=8.0)
add("NECK_FRONT", None, 0, -112, role="neck", z=48.0)
add("NECK_LOW", None, 0, -130, role="neck", z=40.0)
add("NECK_R", None, -36, -115, role="neck", z=20.0)
add("NECK_L", None, 36, -115, role="neck", z=20.0)

for m in markers:
    if m["region"] is None:
        del m["region"]
roles = [m["role"] for m in markers]
assert roles.count("face") == 95 and roles.count("head") == 4 and roles.count("neck") == 4, roles
assert len({m["name"] for m in markers}) == 103

layout = {
    "format": "facepem-layout",
    "version": 1,
    "name": "facepem-103",
    "description": "Default facial mocap layout: 95 face, 4 head-band and 4 neck markers "
                   "(after Deng & Ma 2008, Fig. 1). x to the actor's left, y up, z forward, mm.",
    "units": "mm",
    "head_reference": ["HEAD_FRONT", "HEAD_TOP", "HEAD_R", "HEAD_L"],
    # Openings of the face surface, as marker loops: the viewer leaves them unfilled.
    "holes": [
        ["MOUTH_CORNER_R", "ULIP_IN1", "ULIP_IN2", "ULIP_IN3", "MOUTH_CORNER_L", "LLIP_IN3", "LLIP_IN2", "LLIP_IN1"],
        ["EYE_IN_R", "LID_UP_R", "EYE_OUT_R", "LID_LO_R"],
        ["EYE_IN_L", "LID_UP_L", "EYE_OUT_L", "LID_LO_L"],
    ],
    # The lip markers articulation is measured on: inner-lip pairs that meet
    # in a closure (upper, lower), and the mouth corners (right, left).
    "lips": {
        "pairs": [["ULIP_IN1", "LLIP_IN1"], ["ULIP_IN2", "LLIP_IN2"], ["ULIP_IN3", "LLIP_IN3"]],
        "corners": ["MOUTH_CORNER_R", "MOUTH_CORNER_L"],
    },
    "markers": markers,
}
with open("models/layouts/facepem-103.json", "w") as f:
    json.dump(layout, f, indent=1)
    f.write("\n")
print("wrote", len(markers), "markers")
