// The replay page. Everything it needs is inline; it reports readiness, counts and script
// errors into #status / #errors so that a headless browser's --dump-dom can read them.
#include "page_template.h"

namespace shelly::viewer {
namespace {

const char* const kHead = R"HTML(<!DOCTYPE html>
<html><head><meta charset="utf-8"><title>)HTML";

const char* const kStyle = R"HTML(</title>
<style>
html,body{margin:0;height:100%;overflow:hidden;background:#1e2228;font:13px sans-serif;color:#e0e0e0}
#view{position:absolute;left:0;top:0;right:0;bottom:0}
#legend{position:absolute;top:8px;left:8px;background:rgba(0,0,0,.6);padding:6px 10px;border-radius:4px;max-width:45%;line-height:1.5}
#legend b{font-size:14px}
.sw{display:inline-block;width:11px;height:11px;margin-right:6px;vertical-align:-1px;border:1px solid #aaa}
#bar{position:absolute;left:0;right:0;bottom:0;background:rgba(0,0,0,.65);padding:4px 12px 8px}
#track{position:relative;height:50px;margin:0 7px}
#slider{position:absolute;left:-7px;right:-7px;bottom:0;width:calc(100% + 14px);margin:0}
.ev{position:absolute;top:2px;width:2px;height:34px;background:#ffd54f}
.evl{position:absolute;top:0;font-size:11px;color:#ffd54f;white-space:nowrap;padding-left:4px}
#controls button,#controls select{font-size:12px}
#status,#errors{display:none}
body.clean #legend,body.clean #bar{display:none}
</style></head><body>
<div id="view"></div>
<div id="legend"></div>
<div id="bar"><div id="track"><div id="marks"></div><input id="slider" type="range" min="0" max="0" step="1" value="0"></div>
<div id="controls"><button id="play">play</button> speed <select id="speed"><option>0.25</option><option>0.5</option><option selected>1</option><option>2</option><option>4</option></select>
<span id="time"></span></div></div>
<div id="status" data-ready="0" data-errors="0"></div><pre id="errors"></pre>
<script>
window.shellyReport = function (message) {
  var s = document.getElementById('status'), e = document.getElementById('errors');
  s.dataset.errors = String(Number(s.dataset.errors) + 1);
  e.textContent += message + '\n';
};
window.onerror = function (message, source, line, column) {
  window.shellyReport('script error: ' + message + ' (line ' + line + ':' + column + ')');
};
</script>
<script>)HTML";

const char* const kAfterThree = "</script>\n<script>";
const char* const kAfterOrbit = "</script>\n<script id=\"data\" type=\"application/json\">";

const char* const kMain = R"HTML(</script>
<script>
(function () {
'use strict';
var status = document.getElementById('status');
try {
  var D = JSON.parse(document.getElementById('data').textContent);
  var bytes = function (s) {
    var bin = atob(s), n = bin.length, u = new Uint8Array(n);
    for (var i = 0; i < n; i++) u[i] = bin.charCodeAt(i);
    return u.buffer;
  };
  var hash = {};
  location.hash.replace(/^#/, '').split('&').forEach(function (kv) {
    if (!kv) return;
    var p = kv.split('=');
    hash[decodeURIComponent(p[0])] = p.length > 1 ? decodeURIComponent(p[1]) : '1';
  });
  var clean = hash.clean === '1';
  if (clean) document.body.classList.add('clean');

  var renderer = new THREE.WebGLRenderer({antialias: true, preserveDrawingBuffer: true});
  renderer.setPixelRatio(window.devicePixelRatio || 1);
  renderer.setSize(window.innerWidth, window.innerHeight);
  renderer.setClearColor(0x1e2228, 1);
  document.getElementById('view').appendChild(renderer.domElement);
  var scene = new THREE.Scene();
  var camera = new THREE.PerspectiveCamera(D.view.fov, window.innerWidth / window.innerHeight, 0.01, 200);
  camera.up.set(0, 0, 1);
  camera.position.fromArray(D.view.eye);
  var controls = new THREE.OrbitControls(camera, renderer.domElement);
  controls.target.fromArray(D.view.target);
  controls.update();
  var hemi = new THREE.HemisphereLight(0xffffff, 0x40444c, 0.85);
  hemi.position.set(0, 0, 1);
  scene.add(hemi);
  var sun = new THREE.DirectionalLight(0xffffff, 0.55);
  sun.position.set(1.5, -1.0, 3.0);
  scene.add(sun);
  var grid = new THREE.GridHelper(4, 40, 0x666a70, 0x3a3e44);
  grid.rotation.x = Math.PI / 2;
  grid.visible = !clean;
  scene.add(grid);

  // Meshes: decoded from base64 and checked against their stated counts.
  var loaded = 0;
  var geometries = D.meshes.map(function (m) {
    var v = new Float32Array(bytes(m.v));
    var i = m.i32 ? new Uint32Array(bytes(m.i)) : new Uint16Array(bytes(m.i));
    if (v.length !== 3 * m.nv || i.length !== 3 * m.nt) {
      throw new Error('mesh ' + m.name + ': ' + v.length / 3 + ' vertices and ' + i.length / 3 +
                      ' triangles decoded, ' + m.nv + ' and ' + m.nt + ' expected');
    }
    var g = new THREE.BufferGeometry();
    g.setAttribute('position', new THREE.BufferAttribute(v, 3));
    g.setIndex(new THREE.BufferAttribute(i, 1));
    g = g.toNonIndexed();  // flat faces
    g.computeVertexNormals();
    loaded++;
    return g;
  });

  // Robots: one group per link slot, its matrix set per frame from the sampled poses.
  var nf = D.times.length, ns = D.slots.length;
  var ghostMaterial = new THREE.MeshLambertMaterial({color: 0x4fc3f7, transparent: true, opacity: 0.35, depthWrite: false});
  var robots = D.robots.map(function (r) {
    var poses = new Float32Array(bytes(r.poses));
    if (poses.length !== nf * ns * 7) throw new Error(r.name + ': ' + poses.length + ' pose values, ' + nf * ns * 7 + ' expected');
    var groups = D.slots.map(function () {
      var g = new THREE.Group();
      g.matrixAutoUpdate = false;
      scene.add(g);
      return g;
    });
    var parts = 0;
    (r.parts || D.parts).forEach(function (p) {
      if (r.hide.indexOf(p.slot) >= 0) return;
      parts++;
      var material = r.ghost ? ghostMaterial : new THREE.MeshPhongMaterial({color: new THREE.Color(p.color[0], p.color[1], p.color[2]), shininess: 25});
      var mesh = new THREE.Mesh(geometries[p.mesh], material);
      mesh.matrixAutoUpdate = false;
      mesh.matrix.fromArray(p.X);
      if (r.ghost) mesh.renderOrder = 1;
      groups[p.slot].add(mesh);
    });
    return {name: r.name, ghost: r.ghost, poses: poses, groups: groups, parts: parts};
  });
  D.frames.forEach(function (f) {
    robots.forEach(function (r, k) {
      if (k === 0) r.groups[f.slot].add(new THREE.AxesHelper(0.08));
    });
  });

  // World objects; those with a track move (their poses sampled like the robots').
  var moving = [];
  D.objects.forEach(function (o) {
    var g;
    if (o.shape === 'box') g = new THREE.BoxBufferGeometry(o.size[0], o.size[1], o.size[2]);
    else if (o.shape === 'cylinder') g = new THREE.CylinderBufferGeometry(o.radius, o.radius, o.length, 40).rotateX(Math.PI / 2);
    else if (o.shape === 'sphere') g = new THREE.SphereBufferGeometry(o.radius, 32, 16);
    else g = geometries[o.mesh];
    var m = new THREE.Mesh(g, new THREE.MeshPhongMaterial({color: new THREE.Color(o.rgba[0], o.rgba[1], o.rgba[2]),
      transparent: o.rgba[3] < 1, opacity: o.rgba[3], shininess: 15}));
    m.matrixAutoUpdate = false;
    m.matrix.fromArray(o.X);
    scene.add(m);
    if (o.poses) {
      var P = new Float32Array(bytes(o.poses));
      if (P.length !== nf * 7) throw new Error('object ' + o.name + ': ' + P.length + ' pose values, ' + nf * 7 + ' expected');
      moving.push({mesh: m, poses: P});
    }
  });

  // OctoMap: each occupied leaf a box of its size in its own colour, drawn as one mesh of the
  // faces that can be seen: a face against an occupied leaf of the same size is left out
  // (software GL in a headless browser is bound by the triangle count).
  var cellsDrawn = 0, facesDrawn = 0;
  // The 6 faces: outward axis, sign, and the 4 corners (in units of the half size).
  var faces = [[0, 1], [0, -1], [1, 1], [1, -1], [2, 1], [2, -1]].map(function (f) {
    var a = f[0], u = (a + 1) % 3, v = (a + 2) % 3, corners = [];
    [[-1, -1], [1, -1], [1, 1], [-1, 1]].forEach(function (uv) {
      var p = [0, 0, 0];
      p[a] = f[1]; p[u] = uv[0] * f[1]; p[v] = uv[1];
      corners.push(p);
    });
    var n = [0, 0, 0];
    n[a] = f[1];
    return {axis: a, sign: f[1], corners: corners, normal: n};
  });
  var cellKey = function (x, y, z, size) {
    return size.toFixed(6) + ' ' + Math.floor(x / size) + ' ' + Math.floor(y / size) + ' ' + Math.floor(z / size);
  };
  D.octomaps.forEach(function (M) {
    var cells = new Float32Array(bytes(M.cells)), rgb = new Uint8Array(bytes(M.rgb));
    if (cells.length !== 4 * M.count || rgb.length !== 3 * M.count) throw new Error('octomap ' + M.source + ': cell data does not match its count');
    var occupied = {};
    for (var c = 0; c < M.count; c++) occupied[cellKey(cells[4 * c], cells[4 * c + 1], cells[4 * c + 2], cells[4 * c + 3])] = true;
    var pos = [], nor = [], col = [], index = [];
    for (c = 0; c < M.count; c++) {
      var x = cells[4 * c], y = cells[4 * c + 1], z = cells[4 * c + 2], size = cells[4 * c + 3], h = size / 2;
      var r = rgb[3 * c] / 255, g = rgb[3 * c + 1] / 255, b = rgb[3 * c + 2] / 255;
      faces.forEach(function (f) {
        var q = [x, y, z];
        q[f.axis] += f.sign * size;
        if (occupied[cellKey(q[0], q[1], q[2], size)]) return;
        var base = pos.length / 3;
        f.corners.forEach(function (k) {
          pos.push(x + k[0] * h, y + k[1] * h, z + k[2] * h);
          nor.push(f.normal[0], f.normal[1], f.normal[2]);
          col.push(r, g, b);
        });
        index.push(base, base + 1, base + 2, base, base + 2, base + 3);
        facesDrawn++;
      });
      cellsDrawn++;
    }
    var mapGeometry = new THREE.BufferGeometry();
    mapGeometry.setAttribute('position', new THREE.Float32BufferAttribute(pos, 3));
    mapGeometry.setAttribute('normal', new THREE.Float32BufferAttribute(nor, 3));
    mapGeometry.setAttribute('color', new THREE.Float32BufferAttribute(col, 3));
    mapGeometry.setIndex(pos.length / 3 > 65535 ? new THREE.Uint32BufferAttribute(index, 1) : new THREE.Uint16BufferAttribute(index, 1));
    var mapMesh = new THREE.Mesh(mapGeometry, new THREE.MeshLambertMaterial({vertexColors: THREE.VertexColors}));
    mapMesh.matrixAutoUpdate = false;
    mapMesh.matrix.fromArray(M.X);
    scene.add(mapMesh);
  });

  if (D.camera) {
    var lg = new THREE.BufferGeometry();
    lg.setAttribute('position', new THREE.Float32BufferAttribute(D.camera.lines, 3));
    var frustum = new THREE.LineSegments(lg, new THREE.LineBasicMaterial({color: 0xffd54f}));
    frustum.matrixAutoUpdate = false;
    frustum.matrix.fromArray(D.camera.X);
    if (D.camera.slot >= 0) robots[0].groups[D.camera.slot].add(frustum); else scene.add(frustum);
  }

  // Legend.
  var hex = function (r, g, b) { return 'rgb(' + Math.round(r * 255) + ',' + Math.round(g * 255) + ',' + Math.round(b * 255) + ')'; };
  var esc = function (s) { var d = document.createElement('div'); d.textContent = s; return d.innerHTML; };
  var sw = function (css) { return '<span class="sw" style="background:' + css + '"></span>'; };
  var html = '<b>' + esc(D.title) + '</b><br>';
  robots.forEach(function (r) {
    html += sw(r.ghost ? 'rgba(79,195,247,0.45)' : 'rgb(227,133,46)') + esc(r.name) + (r.ghost ? ' (ghost)' : '') + '<br>';
  });
  D.objects.forEach(function (o) { html += sw(hex(o.rgba[0], o.rgba[1], o.rgba[2])) + esc(o.name) + ' (' + o.shape + (o.poses ? ', moving' : '') + ')<br>'; });
  D.octomaps.forEach(function (M) {
    html += sw('linear-gradient(90deg,#3054cc,#1abfd9,#4dcc4d,#f2d933,#e64033)') + 'OctoMap ' + esc(M.source) + ': ' +
      M.count + ' cells, ' + (M.resolution * 100).toFixed(1) + ' cm' + (M.colored ? ' (its colours)' : ' (by height)') + '<br>';
  });
  if (D.camera) html += sw('#ffd54f') + 'camera ' + esc(D.camera.name) + (D.camera.link ? ' on ' + esc(D.camera.link) : '') + ' (frustum)<br>';
  if (D.frames.length) html += 'frames (x red, y green, z blue): ' + esc(D.frames.map(function (f) { return f.name; }).join(', ')) + '<br>';
  html += '<span style="color:#9aa">drag: orbit · right-drag: pan · wheel: zoom</span>';
  document.getElementById('legend').innerHTML = html;

  // Timeline.
  var slider = document.getElementById('slider'), timeLabel = document.getElementById('time');
  var playButton = document.getElementById('play'), speedSelect = document.getElementById('speed');
  slider.max = String(nf - 1);
  var t0 = D.times[0], t1 = D.times[nf - 1];
  var marks = document.getElementById('marks');
  var rowEnds = [-1e9, -1e9, -1e9];  // labels that would overlap go one row down
  var trackWidth = Math.max(document.getElementById('track').clientWidth, 1);
  D.events.forEach(function (e) {
    var x = t1 > t0 ? (e.t - t0) / (t1 - t0) : 0;
    var px = x * trackWidth, row = 0;
    while (row < rowEnds.length - 1 && px < rowEnds[row] + 4) row++;
    rowEnds[row] = px + 7 * e.name.length + 8;
    var tick = document.createElement('div');
    tick.className = 'ev';
    tick.style.left = (100 * x) + '%';
    tick.title = e.name + ' at ' + e.t.toFixed(2) + ' s';
    var label = document.createElement('div');
    label.className = 'evl';
    label.style.left = (100 * x) + '%';
    label.textContent = e.name;
    label.style.top = (12 * row) + 'px';
    marks.appendChild(tick);
    marks.appendChild(label);
  });
  var frame = 0, q = new THREE.Quaternion(), p = new THREE.Vector3(), one = new THREE.Vector3(1, 1, 1);
  var render = function () { renderer.render(scene, camera); };
  var setFrame = function (f) {
    frame = f;
    robots.forEach(function (r) {
      for (var s = 0; s < ns; s++) {
        var o = (f * ns + s) * 7, P = r.poses;
        p.set(P[o], P[o + 1], P[o + 2]);
        q.set(P[o + 3], P[o + 4], P[o + 5], P[o + 6]);
        r.groups[s].matrix.compose(p, q, one);
        r.groups[s].matrixWorldNeedsUpdate = true;
      }
    });
    moving.forEach(function (o) {
      var P = o.poses, k = 7 * f;
      p.set(P[k], P[k + 1], P[k + 2]);
      q.set(P[k + 3], P[k + 4], P[k + 5], P[k + 6]);
      o.mesh.matrix.compose(p, q, one);
      o.mesh.matrixWorldNeedsUpdate = true;
    });
    slider.value = String(f);
    var here = D.events.filter(function (e) { return Math.abs(e.t - D.times[f]) < 0.5; }).map(function (e) { return e.name; });
    timeLabel.textContent = 't = ' + D.times[f].toFixed(2) + ' s of ' + t0.toFixed(2) + '–' + t1.toFixed(2) + ' s, frame ' + f + ' / ' + (nf - 1) + (here.length ? '  · ' + here.join(', ') : '');
    status.dataset.frame = String(f);
    render();
  };
  var frameAt = function (t) {  // the last frame at or before t
    var lo = 0, hi = nf - 1;
    while (lo < hi) { var mid = (lo + hi + 1) >> 1; if (D.times[mid] <= t + 1e-9) lo = mid; else hi = mid - 1; }
    return lo;
  };
  var playing = false, clock = 0, last = 0, loop = false;
  var fpsRun = null;
  var tick = function (now) {
    if (!playing) return;
    var dt = last ? (now - last) / 1000 : 0;
    last = now;
    clock += dt * Number(speedSelect.value);
    if (clock > t1) {
      if (loop) clock = t0 + (clock - t1) % Math.max(t1 - t0, 1e-6);
      else { clock = t1; playing = false; playButton.textContent = 'play'; }
    }
    setFrame(frameAt(clock));
    if (fpsRun) {
      fpsRun.frames++;
      if (now - fpsRun.start >= fpsRun.ms) {
        status.dataset.fps = (1000 * fpsRun.frames / (now - fpsRun.start)).toFixed(1);
        status.dataset.fpsFrames = String(fpsRun.frames);
        fpsRun = null;
        playing = false;
        return;
      }
    }
    if (playing) requestAnimationFrame(tick);
  };
  var play = function () {
    if (frame >= nf - 1) clock = t0; else clock = D.times[frame];
    playing = true; last = 0; playButton.textContent = 'pause';
    requestAnimationFrame(tick);
  };
  playButton.addEventListener('click', function () {
    if (playing) { playing = false; playButton.textContent = 'play'; } else play();
  });
  slider.addEventListener('input', function () { playing = false; playButton.textContent = 'play'; setFrame(Number(slider.value)); });
  controls.addEventListener('change', render);
  window.addEventListener('resize', function () {
    camera.aspect = window.innerWidth / window.innerHeight;
    camera.updateProjectionMatrix();
    renderer.setSize(window.innerWidth, window.innerHeight);
    render();
  });

  var first = 0;
  if (hash.frame !== undefined) {
    first = hash.frame === 'last' ? nf - 1 : Number(hash.frame);
    if (!(first >= 0 && first <= nf - 1 && Math.floor(first) === first)) {
      window.shellyReport('frame=' + hash.frame + ' is not a frame number in 0..' + (nf - 1) + ' or "last"');
      first = 0;
    }
  } else if (hash.t !== undefined) {
    var ts = Number(hash.t);
    if (!isFinite(ts)) { window.shellyReport('t=' + hash.t + ' is not a number of seconds'); ts = t0; }
    first = frameAt(ts);
  }
  setFrame(first);
  status.dataset.meshesExpected = String(D.meshes.length);
  status.dataset.meshesLoaded = String(loaded);
  status.dataset.robotMeshes = String(D.robot_meshes);
  status.dataset.parts = robots.map(function (r) { return String(r.parts); }).join(',');
  status.dataset.cells = String(cellsDrawn);
  status.dataset.cellFaces = String(facesDrawn);
  status.dataset.frames = String(nf);
  status.dataset.robots = String(robots.length);
  status.dataset.moving = String(moving.length);
  status.dataset.renderer = String(renderer.getContext().getParameter(renderer.getContext().RENDERER));
  status.dataset.ready = '1';
  if (hash.fps !== undefined) {
    var seconds = Number(hash.fps);
    fpsRun = {start: performance.now(), frames: 0, ms: 1000 * (isFinite(seconds) && seconds > 0 ? seconds : 3)};
    loop = true;
    play();
  } else if (hash.play === '1') {
    play();
  }
} catch (e) {
  window.shellyReport('viewer error: ' + (e && e.stack ? e.stack : e));
}
})();
</script>
</body></html>
)HTML";

}  // namespace

std::string AssemblePage(const std::string& title, const std::string& three_js,
                         const std::string& orbit_controls_js, const std::string& data_json) {
  std::string page;
  page.reserve(three_js.size() + orbit_controls_js.size() + data_json.size() + 32768);
  page += kHead;
  page += title;
  page += kStyle;
  page += three_js;
  page += kAfterThree;
  page += orbit_controls_js;
  page += kAfterOrbit;
  page += data_json;
  page += kMain;
  return page;
}

}  // namespace shelly::viewer
