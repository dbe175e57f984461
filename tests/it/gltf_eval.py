# Evaluates a glTF clip's morph animation at every frame with an independent
# reader (pygltflib, numpy) and compares it with the expected face markers.
# argv: the .glb/.gltf file, a JSON file {"markers": [...], "frames": n×V×3 metres}.
# Prints JSON: max error (mm), frames, targets, channels, marker names, extras.
import json, sys
import numpy as np
from pygltflib import GLTF2

g = GLTF2().load(sys.argv[1])
want = json.load(open(sys.argv[2]))
blob = g.binary_blob() if sys.argv[1].endswith(".glb") else g.get_data_from_buffer_uri(g.buffers[0].uri)

def acc(i):
    a = g.accessors[i]
    bv = g.bufferViews[a.bufferView]
    dtype = {5126: np.float32, 5123: np.uint16}[a.componentType]
    k = {"SCALAR": 1, "VEC3": 3, "VEC4": 4}[a.type]
    x = np.frombuffer(blob, dtype=dtype, count=a.count * k, offset=(bv.byteOffset or 0) + (a.byteOffset or 0))
    return x.reshape(a.count, k).astype(np.float64) if k > 1 else x.astype(np.float64)

def quat(q):
    x, y, z, w = q / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])

prim = g.meshes[0].primitives[0]
base = acc(prim.attributes.POSITION)
targets = [acc(t["POSITION"] if isinstance(t, dict) else t.POSITION) for t in (prim.targets or [])]
frames = np.array(want["frames"])
n = frames.shape[0]
W = R = T = None
times = None
paths = []
for anim in g.animations:
    for ch in anim.channels:
        s = anim.samplers[ch.sampler]
        times = acc(s.input)
        out = acc(s.output)
        paths.append(ch.target.path)
        if ch.target.path == "weights":
            W = out.reshape(len(times), len(targets))
        elif ch.target.path == "rotation":
            R = out
        elif ch.target.path == "translation":
            T = out
assert times is None or len(times) == n, (len(times), n)
err = 0.0
for f in range(n):
    p = base.copy()
    if W is not None:
        for k, t in enumerate(targets):
            p += W[f, k] * t
    if R is not None:
        p = p @ quat(R[f]).T + T[f]
    err = max(err, float(np.max(np.linalg.norm(p - frames[f], axis=1))) * 1000)
node = g.nodes[0]
print(json.dumps({"max_error_mm": err, "frames": n, "targets": len(targets), "channels": paths,
                  "markers": g.meshes[0].extras["markers"], "node": node.name, "extras": node.extras,
                  "triangles": g.accessors[prim.indices].count // 3}))
