// debspring viewer: draws the JSON of #viewer-data with three.js (window.THREE).
// Coordinates are the VTK series' (m): x toward the front of the deck, y across the card
// width, z up. URL hash: #frame=K (a saved frame), #t=SECONDS, &play=1, &speed=0.25.
(function () {
  'use strict';
  const origError = console.error.bind(console);
  console.error = function () {   // marked so that a log reader can tell errors apart
    origError.apply(null, ['[viewer console.error]'].concat(Array.from(arguments)));
  };
  window.addEventListener('error', function (e) { console.log('[viewer uncaught] ' + e.message); });

  const T3 = window.THREE;
  const D = JSON.parse(document.getElementById('viewer-data').textContent);
  const $ = function (id) { return document.getElementById(id); };

  function bytes(s) {
    const b = atob(s), u = new Uint8Array(b.length);
    for (let i = 0; i < b.length; i++) u[i] = b.charCodeAt(i);
    return u.buffer;
  }
  const f64 = function (s) { return new Float64Array(bytes(s)); };

  // ---- page furniture -------------------------------------------------------------
  $('title').textContent = D.title;
  document.title = D.title;
  (D.notes || []).forEach(function (n) {
    const p = document.createElement('div'); p.className = 'note'; p.textContent = n;
    $('notes').appendChild(p);
  });

  // ---- three.js scene ---------------------------------------------------------------
  const canvas = $('scene'), wrap = $('scene-wrap');
  const renderer = new T3.WebGLRenderer({ canvas: canvas, antialias: true, preserveDrawingBuffer: true });
  renderer.setPixelRatio(window.devicePixelRatio || 1);
  const scene = new T3.Scene();
  scene.background = new T3.Color(0xcfd8e3);
  scene.add(new T3.AmbientLight(0xffffff, 1.6));
  const sun = new T3.DirectionalLight(0xffffff, 1.6);
  sun.position.set(1.0, -1.5, 2.5);
  scene.add(sun);
  const C = D.camera;
  const camera = new T3.PerspectiveCamera(C.fov, 1.6, 0.005, 50);
  camera.up.set(C.up[0], C.up[1], C.up[2]);
  const target = new T3.Vector3(C.target[0], C.target[1], C.target[2]);
  camera.position.set(C.position[0], C.position[1], C.position[2]);
  camera.lookAt(target);

  function resize() {
    const w = wrap.clientWidth, h = wrap.clientHeight;
    renderer.setSize(w, h, false);
    camera.aspect = w / h;
    camera.updateProjectionMatrix();
  }

  // orbit (left drag), pan (right or shift drag), zoom (wheel) about `target`
  (function controls() {
    let drag = null;
    canvas.addEventListener('contextmenu', function (e) { e.preventDefault(); });
    canvas.addEventListener('pointerdown', function (e) {
      drag = { x: e.clientX, y: e.clientY, pan: e.button === 2 || e.shiftKey };
      canvas.setPointerCapture(e.pointerId);
    });
    canvas.addEventListener('pointerup', function () { drag = null; });
    canvas.addEventListener('pointermove', function (e) {
      if (!drag) return;
      const dx = e.clientX - drag.x, dy = e.clientY - drag.y;
      drag.x = e.clientX; drag.y = e.clientY;
      const off = camera.position.clone().sub(target);
      if (drag.pan) {
        const s = off.length() * 2 * Math.tan(camera.fov * Math.PI / 360) / wrap.clientHeight;
        const right = new T3.Vector3().crossVectors(off, camera.up).normalize();
        const up = new T3.Vector3().crossVectors(right, off).normalize();
        const move = right.multiplyScalar(dx * s).add(up.multiplyScalar(dy * s));
        target.add(move); camera.position.add(move);
      } else {
        const sph = new T3.Spherical().setFromCartesianCoords(off.x, off.z, -off.y);
        sph.theta -= 0.006 * dx;
        sph.phi = Math.min(Math.PI - 0.05, Math.max(0.05, sph.phi - 0.006 * dy));
        const v = new T3.Vector3().setFromSpherical(sph);
        camera.position.set(target.x + v.x, target.y - v.z, target.z + v.y);
      }
      camera.lookAt(target); draw();
    });
    canvas.addEventListener('wheel', function (e) {
      e.preventDefault();
      const off = camera.position.clone().sub(target).multiplyScalar(Math.exp(0.001 * e.deltaY));
      camera.position.copy(target).add(off); camera.lookAt(target); draw();
    }, { passive: false });
  })();

  // ---- card textures, drawn on canvases ------------------------------------------------
  const SUIT = { S: '\u2660', H: '\u2665', D: '\u2666', C: '\u2663' };
  function faceTexture(face) {
    const c = document.createElement('canvas'); c.width = 256; c.height = 360;
    const g = c.getContext('2d'), rank = face.slice(0, -1), suit = face.slice(-1);
    g.fillStyle = '#ffffff'; g.fillRect(0, 0, 256, 360);
    g.strokeStyle = '#8a8f96'; g.lineWidth = 4; g.strokeRect(6, 6, 244, 348);
    g.fillStyle = (suit === 'H' || suit === 'D') ? '#c00018' : '#111111';
    g.textAlign = 'center'; g.textBaseline = 'middle';
    g.font = 'bold 46px "DejaVu Sans", Arial, sans-serif';
    g.fillText(rank, 38, 40); g.fillText(SUIT[suit], 38, 88);
    g.save(); g.translate(218, 320); g.rotate(Math.PI);
    g.fillText(rank, 0, 0); g.fillText(SUIT[suit], 0, 48); g.restore();
    g.font = '130px "DejaVu Sans", Arial, sans-serif'; g.fillText(SUIT[suit], 128, 184);
    return new T3.CanvasTexture(c);
  }
  function backTexture() {
    const c = document.createElement('canvas'); c.width = 256; c.height = 360;
    const g = c.getContext('2d');
    g.fillStyle = '#ffffff'; g.fillRect(0, 0, 256, 360);
    g.fillStyle = '#1d3f8f'; g.fillRect(14, 14, 228, 332);
    g.strokeStyle = '#6f8fd8'; g.lineWidth = 3;
    for (let k = -360; k < 600; k += 24) {
      g.beginPath(); g.moveTo(14 + k, 14); g.lineTo(14 + k + 332, 346); g.stroke();
      g.beginPath(); g.moveTo(14 + k + 332, 14); g.lineTo(14 + k, 346); g.stroke();
    }
    g.fillStyle = '#ffffff'; g.fillRect(0, 0, 256, 14); g.fillRect(0, 346, 256, 14);
    g.fillRect(0, 0, 14, 360); g.fillRect(242, 0, 14, 360);
    return new T3.CanvasTexture(c);
  }
  const backMaterial = new T3.MeshLambertMaterial({ map: backTexture(), side: T3.BackSide });

  // A strip of N nodes (chain (x, z) in the bending plane) and width b, across y;
  // uv = (across, along) so that the texture's top is the card's top node (N-1).
  function stripGeometry(n, width) {
    const g = new T3.BufferGeometry();
    const pos = new Float32Array(6 * n), uv = new Float32Array(4 * n), idx = [];
    for (let i = 0; i < n; i++) {
      pos[6 * i + 1] = -0.5 * width; pos[6 * i + 4] = 0.5 * width;
      uv[4 * i] = 0; uv[4 * i + 2] = 1;
      uv[4 * i + 1] = uv[4 * i + 3] = i / (n - 1);
      if (i < n - 1) idx.push(2 * i, 2 * i + 1, 2 * i + 2, 2 * i + 1, 2 * i + 3, 2 * i + 2);
    }
    g.setAttribute('position', new T3.BufferAttribute(pos, 3));
    g.setAttribute('uv', new T3.BufferAttribute(uv, 2));
    g.setIndex(idx);
    return g;
  }
  function setStrip(g, xz, offset, n) {   // xz: flat [x0, z0, x1, z1, ...]
    const p = g.attributes.position.array;
    for (let i = 0; i < n; i++) {
      p[6 * i] = p[6 * i + 3] = xz[offset + 2 * i];
      p[6 * i + 2] = p[6 * i + 5] = xz[offset + 2 * i + 1];
    }
    g.attributes.position.needsUpdate = true;
    g.computeVertexNormals(); g.computeBoundingSphere();
  }

  function capsule(material) {
    const m = new T3.Mesh(new T3.CapsuleGeometry(1, 1, 6, 16), material);
    m.userData.len = -1; m.userData.r = -1; scene.add(m); return m;
  }
  function placeCapsule(m, a, o) {   // a: flat array, o: offset of p0 (3), p1 (3), r
    const p0 = new T3.Vector3(a[o], a[o + 1], a[o + 2]), p1 = new T3.Vector3(a[o + 3], a[o + 4], a[o + 5]);
    const r = a[o + 6], d = p1.clone().sub(p0), len = d.length();
    if (Math.abs(len - m.userData.len) > 1e-7 || r !== m.userData.r) {
      m.geometry.dispose(); m.geometry = new T3.CapsuleGeometry(r, len, 6, 16);
      m.userData.len = len; m.userData.r = r;
    }
    m.position.copy(p0).add(p1).multiplyScalar(0.5);
    m.quaternion.setFromUnitVectors(new T3.Vector3(0, 1, 0), d.normalize());
  }

  function addFloor(f, halfWidth) {
    const w = f.xmax - f.xmin, floor = new T3.Mesh(new T3.PlaneGeometry(w, 2 * halfWidth),
      new T3.MeshLambertMaterial({ color: 0xb08a5a }));
    floor.position.set(0.5 * (f.xmin + f.xmax), 0, f.z - 1e-4);
    scene.add(floor);
    const lines = [];
    for (let x = Math.ceil(f.xmin / 0.05) * 0.05; x <= f.xmax; x += 0.05)
      lines.push(x, -halfWidth, f.z, x, halfWidth, f.z);
    for (let y = -halfWidth; y <= halfWidth + 1e-9; y += 0.05)
      lines.push(f.xmin, y, f.z, f.xmax, y, f.z);
    const g = new T3.BufferGeometry();
    g.setAttribute('position', new T3.BufferAttribute(new Float32Array(lines), 3));
    scene.add(new T3.LineSegments(g, new T3.LineBasicMaterial({ color: 0x8c6a42 })));
  }

  // ---- the energy chart ------------------------------------------------------------------
  const COLORS = ['#1f77b4', '#d62728', '#2ca02c', '#9467bd', '#8c564b', '#e377c2', '#7f7f7f',
                  '#bcbd22', '#17becf'];
  function chart(ex, series, xlabel, scale) {
    const cv = $('energy'), g = cv.getContext('2d'), W = cv.width, H = cv.height;
    const L = 52, R = 8, T = 8, B = 30;
    let lo = Infinity, hi = -Infinity;
    series.forEach(function (s) { s.values.forEach(function (v) {
      if (v !== null) { lo = Math.min(lo, v * scale); hi = Math.max(hi, v * scale); } }); });
    if (!(hi > lo)) { lo -= 1; hi += 1; }
    const x0 = ex[0], x1 = ex[ex.length - 1] > x0 ? ex[ex.length - 1] : x0 + 1;
    const X = function (x) { return L + (W - L - R) * (x - x0) / (x1 - x0); };
    const Y = function (y) { return T + (H - T - B) * (hi - y) / (hi - lo); };
    function ticks(a, b) {
      const step = Math.pow(10, Math.floor(Math.log10((b - a) / 4)));
      const s = [1, 2, 5, 10].map(function (k) { return k * step; })
        .find(function (k) { return (b - a) / k <= 6; });
      const out = []; for (let v = Math.ceil(a / s) * s; v <= b + 1e-12; v += s) out.push(v);
      return out;
    }
    function background() {
      g.clearRect(0, 0, W, H); g.font = '10px sans-serif'; g.fillStyle = '#333';
      g.strokeStyle = '#e1e5ea'; g.lineWidth = 1;
      ticks(lo, hi).forEach(function (v) {
        g.beginPath(); g.moveTo(L, Y(v)); g.lineTo(W - R, Y(v)); g.stroke();
        g.textAlign = 'right'; g.fillText(+v.toPrecision(3), L - 4, Y(v) + 3);
      });
      ticks(x0, x1).forEach(function (v) {
        g.beginPath(); g.moveTo(X(v), T); g.lineTo(X(v), H - B); g.stroke();
        g.textAlign = 'center'; g.fillText(+v.toPrecision(3), X(v), H - B + 12);
      });
      g.fillText(xlabel, L + (W - L - R) / 2, H - 4);
      series.forEach(function (s, k) {
        g.strokeStyle = COLORS[k % COLORS.length]; g.lineWidth = 1.5; g.beginPath();
        s.values.forEach(function (v, i) {
          if (v === null) return;
          if (i === 0) g.moveTo(X(ex[i]), Y(v * scale)); else g.lineTo(X(ex[i]), Y(v * scale));
        });
        g.stroke();
      });
    }
    background();
    const img = g.getImageData(0, 0, W, H);
    $('legend').innerHTML = '';
    series.forEach(function (s, k) {
      const sp = document.createElement('span'), i = document.createElement('i');
      i.style.background = COLORS[k % COLORS.length]; sp.appendChild(i);
      sp.appendChild(document.createTextNode(s.name)); $('legend').appendChild(sp);
    });
    return function cursor(x) {
      g.putImageData(img, 0, 0);
      g.strokeStyle = '#000'; g.lineWidth = 1; g.beginPath();
      g.moveTo(X(x), T); g.lineTo(X(x), H - B); g.stroke();
    };
  }

  function fmt(v) {
    if (v === null || v === undefined) return '\u2014';
    return typeof v === 'number' ? String(+v.toPrecision(4)) : String(v);
  }
  function table(tb) {
    const t = $('summary');
    let h = '<tr>' + tb.columns.map(function (c) { return '<th>' + c + '</th>'; }).join('') + '</tr>';
    tb.rows.forEach(function (r) {
      h += '<tr>' + r.map(function (v) { return '<td>' + fmt(v) + '</td>'; }).join('') + '</tr>';
    });
    t.innerHTML = h;
  }

  // ---- what is shown at a (fractional) frame position ------------------------------------
  let view_cursor = null;
  const view = D.kind === 'run' ? runView() : seriesView();
  const slider = $('slider');
  slider.max = String(view.count - 1);
  let pos = 0, playing = false, last = 0;

  function draw() { renderer.render(scene, camera); }
  function show(p) {
    pos = Math.min(view.count - 1, Math.max(0, p));
    view.set(pos);
    slider.value = String(Math.round(pos));
    draw();
  }
  slider.addEventListener('input', function () { show(+slider.value); });
  $('play').addEventListener('click', function () {
    playing = !playing;
    if (playing && pos >= view.count - 1) pos = 0;
    $('play').textContent = playing ? 'Pause' : 'Play';
    last = performance.now();
    if (playing) requestAnimationFrame(tick);
  });
  function tick(now) {
    if (!playing) return;
    const dt = Math.min(0.1, (now - last) / 1000); last = now;
    const p = view.advance(pos, dt * +$('speed').value);
    show(p);
    if (p >= view.count - 1) { playing = false; $('play').textContent = 'Play'; return; }
    requestAnimationFrame(tick);
  }

  function runView() {
    const n = D.n_nodes, nc = D.n_cards, nt = D.n_frames, times = D.times;
    const P = f64(D.positions), PH = new Int8Array(bytes(D.phases)), HAND = f64(D.hand);
    const per = nc * n * 2, cards = [], buf = new Float64Array(per);
    D.faces.forEach(function (face, k) {
      const g = stripGeometry(n, D.card.width);
      const front = new T3.Mesh(g, new T3.MeshLambertMaterial({ map: faceTexture(face), side: T3.FrontSide }));
      const back = new T3.Mesh(g, backMaterial);
      scene.add(front); scene.add(back); cards.push(g);
    });
    D.stack.forEach(function (layer) {
      const g = stripGeometry(layer.length, D.card.width);
      setStrip(g, [].concat.apply([], layer), 0, layer.length);
      scene.add(new T3.Mesh(g, new T3.MeshLambertMaterial({ color: 0x9aa7c7, side: T3.DoubleSide })));
    });
    const skin = new T3.MeshLambertMaterial({ color: 0xe2b08e });
    const hands = [0, 1, 2, 3].map(function () { return capsule(skin); });
    addFloor(D.floor, 2 * D.card.width);
    if (D.energy.times.length) {
      view_cursor = chart(D.energy.times, D.energy.series, 'time (s)', 1e3);
    } else { $('chart-title').textContent = 'Energy budget: energy.csv was not written'; }
    table(D.table);
    const NAMES = { 0: 'at rest', 1: 'in the hand', 2: 'release', 3: 'flight' };
    function set(p) {
      const i = Math.min(nt - 2, Math.floor(p)), a = nt > 1 ? p - i : 0, i0 = Math.max(0, i);
      const i1 = Math.min(nt - 1, i0 + 1);
      for (let j = 0; j < per; j++) buf[j] = (1 - a) * P[i0 * per + j] + a * P[i1 * per + j];
      cards.forEach(function (g, k) { setStrip(g, buf, k * n * 2, n); });
      const f = a > 0.5 ? i1 : i0;
      hands.forEach(function (m, k) { placeCapsule(m, HAND, (f * 4 + k) * 7); });
      const t = (1 - a) * times[i0] + a * times[i1];
      $('readout').textContent = 't = ' + t.toFixed(4) + ' s, frame ' + f + ' of ' + nt;
      let h = 't = ' + t.toFixed(4) + ' s';
      D.faces.forEach(function (face, k) {
        h += '<br><span class="phase">' + face + '</span>' + NAMES[PH[f * nc + k]];
      });
      $('hud').innerHTML = h;
      if (view_cursor) view_cursor(t);
    }
    function advance(p, dts) {   // dts: simulated seconds
      const i = Math.min(nt - 2, Math.floor(p));
      if (i < 0) return nt - 1;
      let t = times[i] + (p - i) * (times[i + 1] - times[i]) + dts, k = i;
      while (k < nt - 1 && times[k + 1] <= t) k++;
      if (k >= nt - 1) return nt - 1;
      return k + (t - times[k]) / (times[k + 1] - times[k]);
    }
    function fromHash(h) {
      if (h.frame !== undefined) return +h.frame;
      if (h.t !== undefined) return advance(0, +h.t - times[0]);
      return 0;
    }
    return { count: nt, set: set, advance: advance, fromHash: fromHash };
  }

  function seriesView() {
    $('table-title').textContent = 'Datasets';
    const steps = D.steps, meshes = [];
    D.items.forEach(function (it) {
      const pts = f64(it.points), g = new T3.BufferGeometry();
      g.setAttribute('position', new T3.BufferAttribute(new Float32Array(pts), 3));
      const color = COLORS[it.part % COLORS.length];
      let m;
      if (it.cells) {
        g.setIndex(Array.from(new Int32Array(bytes(it.cells)))); g.computeVertexNormals();
        m = new T3.Mesh(g, new T3.MeshLambertMaterial({ color: color, side: T3.DoubleSide,
          transparent: true, opacity: 0.55 }));
      } else {
        m = new T3.Line(g, new T3.LineBasicMaterial({ color: color, linewidth: 2 }));
      }
      m.userData.step = it.step; scene.add(m); meshes.push(m);
    });
    if (D.chart) {
      $('chart-title').textContent = D.chart.title;
      view_cursor = chart(D.chart.x, D.chart.series, D.chart.xlabel, 1);
    } else ['chart-title', 'energy', 'legend'].forEach(function (id) { $(id).style.display = 'none'; });
    table(D.table);
    function set(p) {
      const s = Math.round(p);
      meshes.forEach(function (m) { m.visible = m.userData.step === s || m.userData.step === -1; });
      $('readout').textContent = steps[s] + ' (' + (s + 1) + ' of ' + steps.length + ')';
      let h = steps[s];
      D.items.forEach(function (it) {
        if (it.step === s || it.step === -1)
          h += '<br><span style="color:' + COLORS[it.part % COLORS.length] + '">\u25a0</span> ' + it.name;
      });
      $('hud').innerHTML = h;
      if (view_cursor && D.chart) view_cursor(D.chart.x[s]);
    }
    function advance(p, dts) { return p + dts * 4; }   // 4 steps a second at 1x
    function fromHash(h) { return h.step !== undefined ? +h.step : (h.frame !== undefined ? +h.frame : 0); }
    return { count: steps.length, set: set, advance: advance, fromHash: fromHash };
  }

  // ---- start ---------------------------------------------------------------------------
  const hash = {};
  location.hash.replace(/^#/, '').split('&').forEach(function (kv) {
    const m = kv.split('='); if (m[0]) hash[m[0]] = m.length > 1 ? decodeURIComponent(m[1]) : '1';
  });
  if (hash.speed) $('speed').value = hash.speed;
  // the page logs where its canvas is, at the start and after each resize (a headless
  // browser resizes to the screenshot's size after the load): a test projects onto it
  function logView(what) {
    const r = canvas.getBoundingClientRect();
    console.log('debspring-viewer ' + what + ' frame=' + Math.round(pos) + ' canvas=' + r.left + ',' +
                r.top + ',' + r.width + ',' + r.height + ' dpr=' + (window.devicePixelRatio || 1));
  }
  resize();
  window.addEventListener('resize', function () { resize(); draw(); logView('resized'); });
  show(view.fromHash(hash));
  logView('ready');
  if (hash.play) $('play').click();
})();
