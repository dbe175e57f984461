// The face surface of a take, drawn on a 2D canvas: shared by the viewer
// (`facepem view`) and the editor (`facepem edit --serve`).
function decode(b64) {
  const s = atob(b64), out = new Uint8Array(s.length);
  for (let i = 0; i < s.length; i++) out[i] = s.charCodeAt(i);
  return out;
}

// D: the page data (markers, frames, triangles, rotation, translation,
// positions and valid in base64). Drag on the canvas to turn the face.
function Face(canvas, D) {
  const ctx = canvas.getContext("2d");
  const M = D.markers.length, N = D.frames, R = D.rotation, T = D.translation;
  const face = {
    pos: new Float32Array(decode(D.positions).buffer),
    valid: decode(D.valid),
    dots: false, yaw: 0, pitch: 0, frame: 0,
  };
  // Frontal view of the take, then the user's turn (yaw about y, pitch about x).
  function view(f, j, out) {
    const pos = face.pos, k = 3 * (f * M + j), x = pos[k], y = pos[k + 1], z = pos[k + 2];
    let a = R[0] * x + R[1] * y + R[2] * z + T[0];
    let b = R[3] * x + R[4] * y + R[5] * z + T[1];
    let c = R[6] * x + R[7] * y + R[8] * z + T[2];
    const cy = Math.cos(face.yaw), sy = Math.sin(face.yaw), cp = Math.cos(face.pitch), sp = Math.sin(face.pitch);
    const a2 = cy * a + sy * c, c2 = -sy * a + cy * c;
    out[0] = a2; out[1] = cp * b - sp * c2; out[2] = sp * b + cp * c2;
  }
  // Scale and centre from the first frame's extent.
  const P = new Float32Array(3 * M);
  let scale = 1, cx = 0, cy = 0;
  {
    let lo = [1e9, 1e9], hi = [-1e9, -1e9], p = [0, 0, 0];
    for (let j = 0; j < M; j++) {
      for (let f = 0; f < N; f++) if (face.valid[f * M + j]) { view(f, j, p); break; }
      lo = [Math.min(lo[0], p[0]), Math.min(lo[1], p[1])];
      hi = [Math.max(hi[0], p[0]), Math.max(hi[1], p[1])];
    }
    scale = 0.8 * Math.min(canvas.width / (hi[0] - lo[0] || 1), canvas.height / (hi[1] - lo[1] || 1));
    cx = (lo[0] + hi[0]) / 2; cy = (lo[1] + hi[1]) / 2;
  }
  const light = (() => { const l = [0.35, 0.55, 1.0], n = Math.hypot(...l); return l.map(v => v / n); })();

  // Draws frame f; returns the number of triangles drawn.
  face.draw = function (f) {
    face.frame = f;
    const valid = face.valid, p = [0, 0, 0];
    for (let j = 0; j < M; j++) { view(f, j, p); P[3 * j] = p[0]; P[3 * j + 1] = p[1]; P[3 * j + 2] = p[2]; }
    ctx.fillStyle = "#2a2e36";
    ctx.fillRect(0, 0, canvas.width, canvas.height);
    const faces = [];
    for (const t of D.triangles) {
      if (!valid[f * M + t[0]] || !valid[f * M + t[1]] || !valid[f * M + t[2]]) continue;
      const [a, b, c] = t.map(i => [P[3 * i], P[3 * i + 1], P[3 * i + 2]]);
      const u = [b[0] - a[0], b[1] - a[1], b[2] - a[2]], v = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
      const n = [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]];
      const len = Math.hypot(...n) || 1;
      const lambert = Math.abs(n[0] * light[0] + n[1] * light[1] + n[2] * light[2]) / len;
      faces.push({ a, b, c, z: (a[2] + b[2] + c[2]) / 3, s: 0.25 + 0.75 * lambert });
    }
    faces.sort((x, y) => x.z - y.z);
    const sx = x => canvas.width / 2 + scale * (x - cx), sy = y => canvas.height / 2 - scale * (y - cy);
    for (const q of faces) {
      ctx.fillStyle = `rgb(${Math.round(232 * q.s)},${Math.round(184 * q.s)},${Math.round(160 * q.s)})`;
      ctx.beginPath();
      ctx.moveTo(sx(q.a[0]), sy(q.a[1])); ctx.lineTo(sx(q.b[0]), sy(q.b[1])); ctx.lineTo(sx(q.c[0]), sy(q.c[1]));
      ctx.closePath(); ctx.fill(); ctx.strokeStyle = ctx.fillStyle; ctx.stroke();
    }
    if (face.dots) {
      ctx.fillStyle = "#5fd3ff";
      for (let j = 0; j < M; j++) if (valid[f * M + j]) ctx.fillRect(sx(P[3 * j]) - 1.5, sy(P[3 * j + 1]) - 1.5, 3, 3);
    }
    return faces.length;
  };

  // Share of the canvas the face covers (for automated checks).
  face.coverage = function () {
    const img = ctx.getImageData(0, 0, canvas.width, canvas.height).data;
    let lit = 0, seen = 0;
    for (let i = 0; i < img.length; i += 16) { seen++; if (Math.abs(img[i] - 0x2a) + Math.abs(img[i + 1] - 0x2e) + Math.abs(img[i + 2] - 0x36) > 30) lit++; }
    return lit / seen;
  };

  let drag = null;
  canvas.onpointerdown = e => { drag = [e.clientX, e.clientY, face.yaw, face.pitch]; canvas.setPointerCapture(e.pointerId); };
  canvas.onpointermove = e => { if (!drag) return; face.yaw = drag[2] + (e.clientX - drag[0]) / 150; face.pitch = drag[3] + (e.clientY - drag[1]) / 150; face.draw(face.frame); };
  canvas.onpointerup = () => { drag = null; };
  return face;
}
