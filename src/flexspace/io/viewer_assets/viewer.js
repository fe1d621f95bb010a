// flexspace viewer page (src/flexspace/io/viewer.py writes the data; docs/viewer.md).
// Every pose comes from Python; this script only draws undeformed + scale x (deformed - undeformed).
(function () {
  "use strict";
  const t_start = performance.now();
  const D = JSON.parse(document.getElementById("flexspace-data").textContent);
  function f32(s) {  // base64 little-endian float32 (Python's viewer._b64)
    let u;
    if (Uint8Array.fromBase64) u = Uint8Array.fromBase64(s);
    else {
      const b = atob(s);
      u = new Uint8Array(b.length);
      for (let i = 0; i < b.length; i++) u[i] = b.charCodeAt(i);
    }
    return new Float32Array(u.buffer, u.byteOffset, u.byteLength / 4);
  }
  const T = f32(D.time), P = f32(D.pos), Q = f32(D.quat), P0 = f32(D.pos0), Q0 = f32(D.quat0);
  const PTS = f32(D.points), LOC = f32(D.local), ANG = f32(D.curves.angle);
  const DES = D.curves.desired ? f32(D.curves.desired) : null;
  const F = D.nFrames, NB = D.nBodies, NP = D.nPoints, NJ = D.curves.names.length;
  const $ = (id) => document.getElementById(id);
  const scale0 = parseFloat($("scale").value);

  // The state the page exposes (tests read it): the frame shown, and where things are drawn (m).
  const S = window.flexspaceViewer = {
    ready: false, webgl: false, error: null, frame: 0, time: T[0], scale: isFinite(scale0) ? scale0 : 1,
    speed: 1, playing: false, renders: 0, tip: null, bodies: {}, nFrames: F, status: D.status,
    setFrame: null, setScale: null, play: null, pause: null,
  };

  // ------------------------------------------------------------------ notes (failed run, dropped samples)
  for (const n of D.notes) {
    const li = document.createElement("li");
    li.textContent = n;
    if (D.status !== "ok") li.className = "failed";
    $("notes").appendChild(li);
  }

  // ------------------------------------------------------------------ renderer
  const view = $("view");
  let renderer;
  try {
    renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
    S.webgl = !!renderer.getContext();
  } catch (e) {
    S.error = "WebGL is not available in this browser: " + e.message;
    $("glerror").hidden = false;
    $("glerror").textContent = S.error + " (the joint-angle curves still work).";
  }
  const size = D.size, lo = D.bbox[0], hi = D.bbox[1];
  const center = new THREE.Vector3((lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, (lo[2] + hi[2]) / 2);
  const scene = new THREE.Scene();
  scene.background = new THREE.Color(0xf4f4f2);
  const camera = new THREE.PerspectiveCamera(40, 1, size / 1000, size * 100);
  camera.up.set(0, 0, 1);
  const fit = (0.55 * size) / Math.sin((20 * Math.PI) / 180);  // the scene's sphere inside the 40 deg view
  camera.position.copy(center).add(new THREE.Vector3(0.9, -1.5, 0.8).normalize().multiplyScalar(fit));
  let controls = null;
  if (renderer) {
    renderer.setPixelRatio(window.devicePixelRatio || 1);
    view.appendChild(renderer.domElement);
    controls = new THREE.OrbitControls(camera, renderer.domElement);
    controls.target.copy(center);
    controls.update();
    controls.addEventListener("change", () => render());
  }
  scene.add(new THREE.HemisphereLight(0xffffff, 0x8090a0, 1.6));
  const sun = new THREE.DirectionalLight(0xffffff, 1.8);
  sun.position.set(1, -2, 3);
  scene.add(sun);
  const grid = new THREE.GridHelper(2 * size, 20, 0xb0b0b0, 0xd8d8d8);
  grid.rotation.x = Math.PI / 2;  // the x-y plane, below everything
  grid.position.set(center.x, center.y, D.floor - 0.02 * size);
  scene.add(grid);
  scene.add(new THREE.AxesHelper(0.15 * size));  // the absolute frame at the origin (x red, y green, z blue)

  // ------------------------------------------------------------------ bodies
  const palette = { rigid: 0x5b7fa6, rotor: 0xc08a3e, beam: 0x9aa7b4, modal: 0x8c6bb1 };
  const groups = [], tubes = [], nodeSets = [];
  for (let i = 0; i < NB; i++) {
    const b = D.bodies[i], g = new THREE.Group();
    g.name = b.name;
    scene.add(g);
    groups.push(g);
    const sh = b.shape;
    if (!sh) continue;
    const mat = new THREE.MeshLambertMaterial({ color: i === 0 ? 0x7a8a6a : palette[b.kind] || 0x888888 });
    if (sh.type === "box") {
      const m = new THREE.Mesh(new THREE.BoxGeometry(...sh.size.map((x) => Math.max(x, 1e-3 * size))), mat);
      m.position.set(...sh.center);
      m.quaternion.set(...sh.quat);
      g.add(m);
    } else if (sh.type === "cylinder") {
      const m = new THREE.Mesh(new THREE.CylinderGeometry(sh.radius, sh.radius, sh.length, 24), mat);
      m.quaternion.setFromUnitVectors(new THREE.Vector3(0, 1, 0), new THREE.Vector3(...sh.axis).normalize());
      g.add(m);
    } else if (sh.type === "tube") {
      tubes.push(makeTube(i, sh, mat));
    } else if (sh.type === "nodes") {
      const geo = new THREE.SphereGeometry(0.01 * size, 8, 6), ms = [];
      for (let k = 0; k < sh.count; k++) { const m = new THREE.Mesh(geo, mat); scene.add(m); ms.push(m); }
      nodeSets.push({ body: i, first: sh.first, count: sh.count, meshes: ms });
    }
  }
  for (const j of D.joints) {  // joint frames: small axes at the link-side body's frame
    const ax = new THREE.AxesHelper(0.06 * size);
    ax.name = "joint:" + j.name;
    groups[j.body].add(ax);
  }

  function makeTube(i, sh, mat) {
    const K = sh.count, M = 14, pos = new Float32Array(K * M * 3), idx = [];
    for (let k = 0; k < K - 1; k++) for (let m = 0; m < M; m++) {
      const a = k * M + m, b = k * M + (m + 1) % M, c = a + M, d = b + M;
      idx.push(a, c, b, b, c, d);
    }
    const geo = new THREE.BufferGeometry();
    geo.setAttribute("position", new THREE.BufferAttribute(pos, 3));
    geo.setIndex(idx);
    const mesh = new THREE.Mesh(geo, mat);
    mesh.frustumCulled = false;
    scene.add(mesh);
    return { body: i, first: sh.first, count: K, M: M, radius: sh.radius, mesh: mesh, pos: pos };
  }

  // ------------------------------------------------------------------ one frame at a deformation scale
  const qa = new THREE.Quaternion(), qb = new THREE.Quaternion(), qr = new THREE.Quaternion();
  const bodyQ = [], bodyP = [];
  for (let i = 0; i < NB; i++) { bodyQ.push(new THREE.Quaternion()); bodyP.push(new THREE.Vector3()); }
  const world = new Float32Array(NP * 3);  // the points drawn (m)
  const v = new THREE.Vector3();

  function pose(f, s) {
    for (let i = 0; i < NB; i++) {
      const o = (f * NB + i) * 3, oq = (f * NB + i) * 4;
      bodyP[i].set(P0[o] + s * (P[o] - P0[o]), P0[o + 1] + s * (P[o + 1] - P0[o + 1]), P0[o + 2] + s * (P[o + 2] - P0[o + 2]));
      qa.set(Q0[oq], Q0[oq + 1], Q0[oq + 2], Q0[oq + 3]);
      qb.set(Q[oq], Q[oq + 1], Q[oq + 2], Q[oq + 3]);
      qr.copy(qa).invert().multiply(qb);  // the elastic part of the attitude, raised to the power s
      if (qr.w < 0) qr.set(-qr.x, -qr.y, -qr.z, -qr.w);
      const half = Math.acos(Math.min(1, qr.w)), sh = Math.sin(half);
      if (sh > 1e-12) {
        const k = Math.sin(s * half) / sh;
        qr.set(qr.x * k, qr.y * k, qr.z * k, Math.cos(s * half));
      } else {
        qr.set(qr.x * s, qr.y * s, qr.z * s, 1).normalize();
      }
      bodyQ[i].copy(qa).multiply(qr);
      groups[i].position.copy(bodyP[i]);
      groups[i].quaternion.copy(bodyQ[i]);
    }
    const pointsOf = (set) => {
      for (let k = set.first; k < set.first + set.count; k++) {  // undeformed point: the undeformed pose
        const f0 = (f * NB + set.body) * 3, fq = (f * NB + set.body) * 4;
        qa.set(Q0[fq], Q0[fq + 1], Q0[fq + 2], Q0[fq + 3]);
        v.set(LOC[3 * k], LOC[3 * k + 1], LOC[3 * k + 2]).applyQuaternion(qa);
        v.x += P0[f0]; v.y += P0[f0 + 1]; v.z += P0[f0 + 2];
        const o = (f * NP + k) * 3;
        world[3 * k] = v.x + s * (PTS[o] - v.x);
        world[3 * k + 1] = v.y + s * (PTS[o + 1] - v.y);
        world[3 * k + 2] = v.z + s * (PTS[o + 2] - v.z);
      }
    };
    for (const t of tubes) { pointsOf(t); updateTube(t); }
    for (const n of nodeSets) {
      pointsOf(n);
      for (let k = 0; k < n.count; k++) n.meshes[k].position.fromArray(world, 3 * (n.first + k));
    }
  }

  const tg = new THREE.Vector3(), nr = new THREE.Vector3(), bn = new THREE.Vector3(), yb = new THREE.Vector3();
  function updateTube(t) {
    const K = t.count, M = t.M, w = world, o = 3 * t.first;
    for (let k = 0; k < K; k++) {
      const a = Math.max(0, k - 1), b = Math.min(K - 1, k + 1);
      tg.set(w[o + 3 * b] - w[o + 3 * a], w[o + 3 * b + 1] - w[o + 3 * a + 1], w[o + 3 * b + 2] - w[o + 3 * a + 2]).normalize();
      yb.set(0, 1, 0).applyQuaternion(bodyQ[t.body]);  // the section's y axis, square to the tangent
      nr.copy(yb).addScaledVector(tg, -yb.dot(tg)).normalize();
      bn.crossVectors(tg, nr);
      for (let m = 0; m < M; m++) {
        const ph = (2 * Math.PI * m) / M, c = Math.cos(ph) * t.radius, sn = Math.sin(ph) * t.radius, p = 3 * (k * M + m);
        t.pos[p] = w[o + 3 * k] + c * nr.x + sn * bn.x;
        t.pos[p + 1] = w[o + 3 * k + 1] + c * nr.y + sn * bn.y;
        t.pos[p + 2] = w[o + 3 * k + 2] + c * nr.z + sn * bn.z;
      }
    }
    t.mesh.geometry.attributes.position.needsUpdate = true;
    t.mesh.geometry.computeVertexNormals();
    t.mesh.geometry.computeBoundingSphere();
  }

  // ------------------------------------------------------------------ drawing and state
  function render() {
    if (!renderer) return;
    renderer.render(scene, camera);
    S.renders++;
  }

  function show(f) {
    f = Math.max(0, Math.min(F - 1, f | 0));
    S.frame = f;
    S.time = T[f];
    pose(f, S.scale);
    scene.updateMatrixWorld(true);
    const wp = new THREE.Vector3();
    for (let i = 0; i < NB; i++) S.bodies[D.bodies[i].name] = groups[i].getWorldPosition(wp).toArray();
    if (D.tipBody !== null) {
      const t = tubes.find((x) => x.body === D.tipBody) || nodeSets.find((x) => x.body === D.tipBody);
      const k = t.first + t.count - 1;
      S.tip = [world[3 * k], world[3 * k + 1], world[3 * k + 2]];
    }
    $("slider").value = f;
    $("clock").textContent = `t = ${T[f].toFixed(3)} s / ${T[F - 1].toFixed(3)} s  (frame ${f + 1}/${F})`;
    drawCursor();
    render();
  }

  // ------------------------------------------------------------------ joint-angle curves (2-D canvas)
  const plot = $("plot"), colors = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b",
    "#e377c2", "#7f7f7f", "#bcbd22", "#17becf"];
  let back = null, box = null;
  function drawCurves() {
    const dpr = window.devicePixelRatio || 1, W = plot.clientWidth, H = plot.clientHeight;
    plot.width = Math.max(1, W * dpr);
    plot.height = Math.max(1, H * dpr);
    back = document.createElement("canvas");
    back.width = plot.width; back.height = plot.height;
    const c = back.getContext("2d");
    c.scale(dpr, dpr);
    let ymin = Infinity, ymax = -Infinity;
    for (const a of [ANG, DES]) if (a) for (const x of a) { ymin = Math.min(ymin, x); ymax = Math.max(ymax, x); }
    if (!(ymax > ymin)) { ymin -= 1; ymax += 1; }
    const pad = 0.05 * (ymax - ymin);
    ymin -= pad; ymax += pad;
    const t0 = T[0], t1 = F > 1 ? T[F - 1] : T[0] + 1;
    box = { x0: 48, x1: W - 8, y0: 8, y1: H - 28, t0, t1, ymin, ymax };
    const X = (t) => box.x0 + ((t - t0) / (t1 - t0)) * (box.x1 - box.x0);
    const Y = (y) => box.y1 - ((y - ymin) / (ymax - ymin)) * (box.y1 - box.y0);
    c.fillStyle = "#fff"; c.fillRect(0, 0, W, H);
    c.strokeStyle = "#ddd"; c.fillStyle = "#555"; c.font = "11px system-ui, sans-serif"; c.lineWidth = 1;
    for (const y of ticks(ymin, ymax, 6)) {
      c.beginPath(); c.moveTo(box.x0, Y(y)); c.lineTo(box.x1, Y(y)); c.stroke();
      c.textAlign = "right"; c.fillText(+y.toPrecision(4) + "", box.x0 - 4, Y(y) + 4);
    }
    for (const t of ticks(t0, t1, 6)) {
      c.beginPath(); c.moveTo(X(t), box.y0); c.lineTo(X(t), box.y1); c.stroke();
      c.textAlign = "center"; c.fillText(+t.toPrecision(4) + "", X(t), box.y1 + 14);
    }
    c.fillText("time (s)", (box.x0 + box.x1) / 2, H - 2);
    c.save(); c.translate(11, (box.y0 + box.y1) / 2); c.rotate(-Math.PI / 2); c.fillText("joint angle (deg)", 0, 0); c.restore();
    for (const [arr, dash] of [[DES, [5, 4]], [ANG, []]]) {
      if (!arr) continue;
      for (let j = 0; j < NJ; j++) {
        c.strokeStyle = colors[j % colors.length]; c.setLineDash(dash); c.lineWidth = dash.length ? 1 : 1.5;
        c.beginPath();
        for (let f = 0; f < F; f++) { const x = X(T[f]), y = Y(arr[f * NJ + j]); f ? c.lineTo(x, y) : c.moveTo(x, y); }
        c.stroke();
      }
    }
    c.setLineDash([]);
  }
  function ticks(a, b, n) {
    const step0 = (b - a) / n, mag = Math.pow(10, Math.floor(Math.log10(step0)));
    const step = [1, 2, 5, 10].map((k) => k * mag).find((s) => s >= step0) || step0, out = [];
    for (let x = Math.ceil(a / step) * step; x <= b + 1e-9 * step; x += step) out.push(x);
    return out;
  }
  function drawCursor() {
    if (!back) return;
    const c = plot.getContext("2d");
    c.setTransform(1, 0, 0, 1, 0, 0);
    c.drawImage(back, 0, 0);
    const dpr = window.devicePixelRatio || 1;
    c.scale(dpr, dpr);
    const x = box.x0 + ((S.time - box.t0) / (box.t1 - box.t0)) * (box.x1 - box.x0);
    c.strokeStyle = "#000"; c.lineWidth = 1.5;
    c.beginPath(); c.moveTo(x, box.y0); c.lineTo(x, box.y1); c.stroke();
    S.cursorX = x;
  }
  const legend = $("legend");
  D.curves.names.forEach((n, j) => {
    const s = document.createElement("span");
    s.textContent = n;
    s.style.setProperty("--c", colors[j % colors.length]);
    legend.appendChild(s);
  });
  plot.addEventListener("click", (e) => {
    const r = plot.getBoundingClientRect();
    const t = box.t0 + ((e.clientX - r.left - box.x0) / (box.x1 - box.x0)) * (box.t1 - box.t0);
    seek(t);
  });

  // ------------------------------------------------------------------ playback and controls
  function frameAt(t) {  // the last frame at or before t
    let a = 0, b = F - 1;
    if (t <= T[0]) return 0;
    if (t >= T[b]) return b;
    while (b - a > 1) { const m = (a + b) >> 1; if (T[m] <= t) a = m; else b = m; }
    return a;
  }
  let simT = T[0], last = null;
  function seek(t) { simT = Math.max(T[0], Math.min(T[F - 1], t)); show(frameAt(simT)); }
  function loop(now) {
    if (S.playing) {
      if (last !== null) {
        simT += ((now - last) / 1000) * S.speed;
        if (simT > T[F - 1]) simT = T[0];  // loop
        const f = frameAt(simT);
        if (f !== S.frame) show(f);
      }
      last = now;
      requestAnimationFrame(loop);
    } else last = null;
  }
  S.play = () => { if (!S.playing && F > 1) { S.playing = true; $("play").textContent = "Pause"; requestAnimationFrame(loop); } };
  S.pause = () => { S.playing = false; $("play").textContent = "Play"; };
  S.setFrame = (f) => { show(f); simT = T[S.frame]; return S.frame; };
  S.setScale = (s) => {
    s = parseFloat(s);
    if (!(isFinite(s) && s >= 0)) return S.scale;
    S.scale = s;
    $("scale").value = s;
    $("scaleRange").value = Math.min(100, s);
    show(S.frame);
    return s;
  };
  $("play").addEventListener("click", () => (S.playing ? S.pause() : S.play()));
  $("slider").max = F - 1;
  $("slider").addEventListener("input", (e) => S.setFrame(parseInt(e.target.value, 10)));
  $("speed").addEventListener("change", (e) => { S.speed = parseFloat(e.target.value); });
  $("scale").addEventListener("change", (e) => S.setScale(e.target.value));
  $("scaleRange").addEventListener("input", (e) => S.setScale(e.target.value));
  document.addEventListener("keydown", (e) => {
    if (e.target.tagName === "INPUT" && e.target.type === "number") return;
    if (e.key === " ") { e.preventDefault(); S.playing ? S.pause() : S.play(); }
    else if (e.key === "ArrowRight") S.setFrame(S.frame + 1);
    else if (e.key === "ArrowLeft") S.setFrame(S.frame - 1);
  });
  function resize() {
    const w = Math.max(1, view.clientWidth), h = Math.max(1, view.clientHeight);
    if (renderer) renderer.setSize(w, h);
    camera.aspect = w / h;
    camera.updateProjectionMatrix();
    drawCurves();
    show(S.frame);
  }
  window.addEventListener("resize", resize);
  S.project = (p) => {  // a point (m, absolute frame) -> CSS pixels from the 3-D view's top left
    const w = new THREE.Vector3(p[0], p[1], p[2]).project(camera);
    return [(w.x + 1) / 2 * view.clientWidth, (1 - w.y) / 2 * view.clientHeight];
  };
  const t_built = performance.now();
  resize();
  if (renderer) renderer.getContext().finish();  // the first picture drawn, not only queued
  S.ready = true;
  S.readyMs = performance.now();  // ms from the start of the navigation to the first picture drawn
  S.timing = { script: t_start, built: t_built, drawn: S.readyMs };
})();
