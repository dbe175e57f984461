#!/usr/bin/env python3
"""Writes models/layouts/mediapipe-169.json: 169 MediaPipe Face Mesh
landmarks (MPnnn = Face Mesh index nnn), the selection of the grid-s1
landmark corpus, in the paper's six regions.

Regions: lips and chin -> mouth; eyes -> eye; brows, forehead and the top of
the face oval -> forehead; nose; the cheek points and the oval's sides by
side (indices below 250 are the speaker's right in Face Mesh). Head
reference: landmarks that expression hardly moves (forehead, nose bridge,
eye corners, the oval beside the ears). Holes: the inner-lip and eye loops
in order. Lips: the inner upper/lower pairs, central pair first, and the
mouth corners. No rest positions: the takes carry them."""
import json
import pathlib


def g(s):
    return [int(x) for x in s.split()]


outer = g("000 017 037 039 040 061 084 091 146 181 185 267 269 270 291 314 321 375 405 409")
inner = g("013 014 078 080 081 082 087 088 095 178 191 308 310 311 312 317 318 324 402 415")
reye = g("007 033 133 144 145 153 154 155 157 158 159 160 161 163 173 246")
leye = g("249 263 362 373 374 380 381 382 384 385 386 387 388 390 398 466")
rbrow = g("046 052 053 055 063 065 066 070 105 107")
lbrow = g("276 282 283 285 293 295 296 300 334 336")
oval = g("010 021 054 058 067 093 103 109 127 132 136 148 149 150 152 162 172 176 234 251 "
         "284 288 297 323 332 338 356 361 365 377 378 379 389 397 400 454")
nose = g("001 002 004 005 006 019 049 094 097 098 129 168 195 197 279 326 327 358")
fore = g("008 009 108 151 337")
cheeks = g("036 050 101 118 123 187 192 205 207 266 280 330 347 352 411 416 425 427")
oval_fore = g("010 109 067 103 054 021 162 338 297 332 284 251 389")
chin = g("152 148 176 149 377 400 378")
oval_r = g("127 234 093 132 058 172 136 150")
oval_l = g("356 454 323 361 288 397 365 379")
assert sorted(oval_fore + chin + oval_r + oval_l) == sorted(oval)

region = {}
for i in outer + inner + chin:
    region[i] = "mouth"
for i in reye + leye:
    region[i] = "eye"
for i in rbrow + lbrow + fore + oval_fore:
    region[i] = "forehead"
for i in nose:
    region[i] = "nose"
for i in oval_r + [c for c in cheeks if c < 250]:
    region[i] = "right_cheek"
for i in oval_l + [c for c in cheeks if c > 250]:
    region[i] = "left_cheek"
assert len(region) == 169


def n(i):
    return "MP%03d" % i


layout = {
    "format": "facepem-layout",
    "version": 1,
    "name": "mediapipe-169",
    "description": "169 MediaPipe Face Mesh landmarks, MPnnn = Face Mesh index nnn: the selection of the grid-s1 corpus (outer and inner lips, eyes, brows, face oval, nose, forehead, cheeks). Head motion is removed on the forehead, nose bridge, eye corners and the oval beside the ears.",
    "units": "mm",
    "head_reference": [n(i) for i in [10, 151, 9, 8, 168, 6, 197, 195, 33, 263, 133, 362, 234, 454]],
    "holes": [
        [n(i) for i in g("078 191 080 081 082 013 312 311 310 415 308 324 318 402 317 014 087 178 088 095")],
        [n(i) for i in g("033 246 161 160 159 158 157 173 133 155 154 153 145 144 163 007")],
        [n(i) for i in g("263 466 388 387 386 385 384 398 362 382 381 380 374 373 390 249")],
    ],
    "lips": {
        "pairs": [[n(a), n(b)] for a, b in [(13, 14), (82, 87), (81, 178), (80, 88), (312, 317), (311, 402), (310, 318)]],
        "corners": [n(61), n(291)],
    },
    "markers": [{"name": n(i), "role": "face", "region": region[i]} for i in sorted(region)],
}
out = pathlib.Path(__file__).resolve().parent.parent / "models/layouts/mediapipe-169.json"
out.write_text(json.dumps(layout, indent=2) + "\n")
