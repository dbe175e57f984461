"""Writes a corpus of recorded-style files with independent tools, as a lab
would bring it: takes with the PyPI `c3d` package, MFA-style TextGrids (a
`words` and a `phones` tier) with `praatio`, in a marker layout of the lab's
own (other names, another number of markers and regions, three head markers,
markers stored in another order than the layout's), a label file and ratings.

The motion comes from a facepem-generated corpus (SRC), read with `c3d` and
`praatio`: what matters here is that every file facepem imports was written
by someone else's code.

With --2d the takes are a video tracker's: x and y only (z = 0) and no head
markers, so head motion stays in.

Usage: make_corpus.py SRC OUT LAYOUT103 [--2d]   (prints a JSON summary)
"""
import csv, json, os, sys, warnings

warnings.simplefilter("ignore")
import c3d
import numpy as np
from praatio import textgrid

src, out = sys.argv[1], sys.argv[2]
os.makedirs(os.path.join(out, "mocap"), exist_ok=True)
os.makedirs(os.path.join(out, "aligned"), exist_ok=True)
manifest = json.load(open(os.path.join(src, "corpus.json")))
layout103 = json.load(open(sys.argv[3]))
flat = "--2d" in sys.argv[4:]

# The lab's layout: every other face marker of facepem-103 (the lip markers
# always), three of the four head markers, no neck markers; four regions.
REGION = {"forehead": "upper_face", "eye": "upper_face", "left_cheek": "cheeks",
          "right_cheek": "cheeks", "mouth": "lips", "nose": "nose"}
LIPS = {"ULIP_IN2", "LLIP_IN2", "MOUTH_CORNER_L", "MOUTH_CORNER_R"}
HEAD = {} if flat else {"HEAD_FRONT": "HB_FRONT", "HEAD_L": "HB_LEFT", "HEAD_R": "HB_RIGHT"}
face = [m for m in layout103["markers"] if m["role"] == "face"]
picked = [m for i, m in enumerate(face) if i % 2 == 0 or m["name"] in LIPS]
rename = dict(HEAD)
for k, m in enumerate(picked):
    rename[m["name"]] = "P%02d" % (k + 1)
markers = [{"name": HEAD[h], "role": "head"} for h in HEAD]
markers += [{"name": rename[m["name"]], "role": "face", "region": REGION[m["region"]]} for m in picked]
layout = {"format": "facepem-layout", "version": 1, "name": "lab-%d" % len(markers),
          "description": "a lab's own marker set", "units": "mm",
          "head_reference": list(HEAD.values()), "markers": markers,
          "lips": {"pairs": [[rename["ULIP_IN2"], rename["LLIP_IN2"]]],
                   "corners": [rename["MOUTH_CORNER_L"], rename["MOUTH_CORNER_R"]]}}
json.dump(layout, open(os.path.join(out, "lab-layout.json"), "w"), indent=1)
# Stored in another order than the layout's: reversed.
stored = [m["name"] for m in markers][::-1]
inverse = {v: k for k, v in rename.items()}


def convert(entry_id, file, alignment, new_id):
    r = c3d.Reader(open(os.path.join(src, file), "rb"))
    labels = [l.strip() for l in r.point_labels]
    cols = [labels.index(inverse[n]) for n in stored]
    w = c3d.Writer(point_rate=float(r.point_rate), point_scale=-1.0)
    w.set_point_labels(stored)
    frames = []
    for _, pts, _ in r.read_frames():
        p = np.zeros((len(stored), 5), dtype=np.float32)
        p[:, :4] = pts[cols, :4]
        if flat:
            p[:, 2] = 0.0
        p[pts[cols, 3] < 0, 3] = -1.0
        frames.append((p, np.zeros((0, 0))))
    w.add_frames(frames)
    with open(os.path.join(out, "mocap", new_id + ".c3d"), "wb") as h:
        w.write(h)
    tg = textgrid.openTextgrid(os.path.join(src, alignment), includeEmptyIntervals=True)
    phones = tg.getTier(tg.tierNames[0])
    new = textgrid.Textgrid()
    words = textgrid.IntervalTier("words", [(phones.minTimestamp, phones.maxTimestamp, "speech")],
                                  phones.minTimestamp, phones.maxTimestamp)
    new.addTier(words)
    new.addTier(textgrid.IntervalTier("phones", phones.entries, phones.minTimestamp, phones.maxTimestamp))
    new.save(os.path.join(out, "aligned", new_id + ".TextGrid"), format="long_textgrid",
             includeBlankSpaces=True)
    return len(frames)


ids, labels = {}, []
for t in manifest["takes"]:
    new_id = "%s_%s_%s" % (t["actor"].replace("actor", "spk"), t["sentence"], t["emotion"])
    ids[t["id"]] = new_id
    convert(t["id"], t["file"], t["alignment"], new_id)
    labels.append([new_id + ".c3d", t["actor"].replace("actor", "spk"), t["emotion"], t["sentence"], t["text"]])
for n in manifest.get("neutral", []):
    new_id = n["actor"].replace("actor", "spk") + "_neutral"
    convert(n["id"], n["file"], n["alignment"], new_id)
    labels.append([new_id, n["actor"].replace("actor", "spk"), "neutral", "", ""])
with open(os.path.join(out, "labels.csv"), "w", newline="") as h:
    wr = csv.writer(h)
    wr.writerow(["take", "actor", "emotion", "sentence", "text"])
    wr.writerows(labels)
with open(os.path.join(src, manifest["ratings"])) as h, open(os.path.join(out, "ratings.csv"), "w", newline="") as o:
    rd, wr = csv.DictReader(h), None
    for row in rd:
        if wr is None:
            wr = csv.DictWriter(o, fieldnames=rd.fieldnames)
            wr.writeheader()
        row["clip"] = ids[row["clip"]]
        wr.writerow(row)
print(json.dumps({"markers": len(markers), "face": len(picked), "takes": len(labels), "stored": stored,
                  "rename": rename}))
