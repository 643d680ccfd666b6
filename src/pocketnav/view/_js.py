"""The pages' scripts (plain JavaScript over plotly.js; no other library).

``COMMON`` decodes plotly.js typed-array specs and keeps one floor visible; ``VIEW`` drives the
``pocketnav view`` page (trial and floor selectors, the time slider moving a marker along each
track, the legend toggling a method's traces together); ``LIVE`` drives the service's live page
(an ``EventSource`` moving the estimate, its covariance ellipse and a trail).
Both expose their state as ``window.pocketnav`` (the browser tests read it).
"""

COMMON = r"""
function pnArr(v) {
  if (v && typeof v === "object" && v.bdata !== undefined) {
    if (!v._pn) {
      var s = atob(v.bdata), b = new Uint8Array(s.length);
      for (var i = 0; i < s.length; i++) b[i] = s.charCodeAt(i);
      Object.defineProperty(v, "_pn", {value: new Float32Array(b.buffer), enumerable: false});
    }
    return v._pn;
  }
  return v;
}
function pnTimes(tr) {
  // the times of a track trace: column 0 of its (n, 2) customdata, whatever form it has now
  if (tr._pnT) return tr._pnT;
  var cd = tr.customdata, n, t;
  if (cd && cd.bdata !== undefined) {
    var flat = pnArr(cd); n = flat.length / 2; t = new Float64Array(n);
    for (var i = 0; i < n; i++) t[i] = flat[2 * i];
  } else if (cd && cd.length && cd[0] !== null && typeof cd[0] === "object") {
    n = cd.length; t = new Float64Array(n);
    for (var j = 0; j < n; j++) t[j] = cd[j][0];
  } else { t = new Float64Array(0); }
  Object.defineProperty(tr, "_pnT", {value: t, enumerable: false});
  return t;
}
function pnLast(t, T, stride, off) {
  // index of the last row whose time (t[row * stride + off]) is <= T, or -1
  var lo = 0, hi = Math.floor(t.length / stride) - 1, ans = -1;
  while (lo <= hi) {
    var mid = (lo + hi) >> 1;
    if (t[mid * stride + off] <= T) { ans = mid; lo = mid + 1; } else { hi = mid - 1; }
  }
  return ans;
}
function pnFloorOptions(sel, floors, value) {
  sel.innerHTML = "";
  floors.forEach(function (f) {
    var o = document.createElement("option");
    o.value = String(f); o.textContent = "floor " + f; sel.appendChild(o);
  });
  sel.value = String(value);
}
"""

VIEW = r"""
function pocketnavView(gd, scene) {
  var st = {trial: 0, floor: scene.trials[0].floor0, t: scene.trials[0].t0, hidden: {}};
  (scene.hidden || []).forEach(function (m) { st.hidden[m] = true; });
  var trialSel = document.getElementById("pn-trial"), floorSel = document.getElementById("pn-floor");
  var slider = document.getElementById("pn-time"), label = document.getElementById("pn-time-label");
  var byKey = {};
  gd.data.forEach(function (tr, i) {
    var m = tr.meta || {};
    if (m.role === "track") byKey[m.trial + "|" + m.method + "|" + m.floor] = i;
  });
  scene.trials.forEach(function (t, i) {
    var o = document.createElement("option");
    o.value = String(i); o.textContent = t.name; trialSel.appendChild(o);
  });
  function refAt(lm, T) {
    var n = lm.t.length;
    if (n < 2 || T < lm.t[0] || T > lm.t[n - 1]) return null;
    var k = Math.max(0, Math.min(n - 2, pnLast(lm.t, T, 1, 0)));
    var a = (T - lm.t[k]) / (lm.t[k + 1] - lm.t[k]);
    return {x: lm.x[k] + a * (lm.x[k + 1] - lm.x[k]), y: lm.y[k] + a * (lm.y[k + 1] - lm.y[k]),
            f: lm.f[k]};
  }
  function markers() {
    var idx = [], xs = [], ys = [], T = st.t;
    gd.data.forEach(function (tr, i) {
      var m = tr.meta || {};
      if (m.trial !== st.trial) return;
      if (m.role === "marker") {
        var j = byKey[m.trial + "|" + m.method + "|" + st.floor], x = null, y = null;
        if (j !== undefined) {
          var tt = pnTimes(gd.data[j]), tx = pnArr(gd.data[j].x), ty = pnArr(gd.data[j].y);
          var k = pnLast(tt, T, 1, 0);
          if (k >= 0 && isFinite(tx[k]) && isFinite(ty[k])) { x = tx[k]; y = ty[k]; }
        }
        idx.push(i); xs.push([x]); ys.push([y]);
      } else if (m.role === "refmarker") {
        var r = refAt(scene.trials[st.trial].lm, T);
        var on = r !== null && r.f === st.floor;
        idx.push(i); xs.push([on ? r.x : null]); ys.push([on ? r.y : null]);
      }
    });
    label.textContent = "t = " + T.toFixed(1) + " s";
    if (idx.length) return Plotly.restyle(gd, {x: xs, y: ys}, idx);
  }
  function apply() {
    var vis = [], idx = [];
    gd.data.forEach(function (tr, i) {
      var m = tr.meta || {}, v = false, hid = !!st.hidden[tr.legendgroup];
      if (m.role === "plan") v = m.floor === st.floor ? (hid ? "legendonly" : true) : false;
      else if (m.role === "track" || m.role === "ref")
        v = (m.trial === st.trial && m.floor === st.floor) ? (hid ? "legendonly" : true) : false;
      else if (m.role === "lmerr")  // the legend entry when the method has no track on this floor
        v = (m.trial === st.trial && m.floor === st.floor) ?
            (hid ? (tr.showlegend ? "legendonly" : false) : true) : false;
      else if (m.role === "marker" || m.role === "refmarker") v = m.trial === st.trial && !hid;
      vis.push(v); idx.push(i);
    });
    var t = scene.trials[st.trial];
    document.getElementById("pn-notes").textContent = t.notes.join("; ");
    var body = document.getElementById("pn-stats");
    body.textContent = "";
    t.stats.forEach(function (s) {
      var tr = document.createElement("tr");
      [s.method, s.n, s.mean_m, s.p75_m, s.max_m].forEach(function (v) {
        var td = document.createElement("td");
        td.textContent = v === null ? "-" : String(v); tr.appendChild(td);
      });
      body.appendChild(tr);
    });
    return Plotly.restyle(gd, {visible: vis}, idx).then(markers);
  }
  function setTrial(i) {
    var t = scene.trials[i];
    st.trial = i; st.floor = t.floor0; st.t = t.t0;
    trialSel.value = String(i);
    pnFloorOptions(floorSel, t.floors, st.floor);
    slider.min = String(t.t0); slider.max = String(t.t1); slider.step = "0.5";
    slider.value = String(t.t0);
    return apply();
  }
  trialSel.addEventListener("change", function () { setTrial(parseInt(trialSel.value, 10)); });
  floorSel.addEventListener("change", function () {
    st.floor = parseInt(floorSel.value, 10); apply();
  });
  slider.addEventListener("input", function () { st.t = parseFloat(slider.value); markers(); });
  gd.on("plotly_legendclick", function (ev) {
    var g = gd.data[ev.curveNumber].legendgroup;
    st.hidden[g] = !st.hidden[g]; apply();
    return false;
  });
  gd.on("plotly_legenddoubleclick", function () { return false; });
  window.pocketnav = {gd: gd, state: st, setTrial: setTrial, markers: markers,
                      ready: false};
  return setTrial(0).then(function () { window.pocketnav.ready = true; });
}
"""

LIVE = r"""
function pocketnavLive(gd, plan, url) {
  var st = {floor: plan.floors.length ? plan.floors[0].floor : 0, follow: true, n: 0, last: null,
            trail: {x: [], y: [], f: []}, errors: 0};
  var floorSel = document.getElementById("pn-floor"), follow = document.getElementById("pn-follow");
  var status = document.getElementById("pn-status");
  var floors = plan.floors.map(function (f) { return f.floor; });
  var idx = {};
  gd.data.forEach(function (tr, i) { var m = tr.meta || {}; if (m.role !== "plan") idx[m.role] = i; });
  pnFloorOptions(floorSel, floors.length ? floors : [0], st.floor);
  function apply() {
    var vis = [], ii = [];
    gd.data.forEach(function (tr, i) {
      var m = tr.meta || {};
      if (m.role === "plan") { vis.push(m.floor === st.floor); ii.push(i); }
    });
    return Plotly.restyle(gd, {visible: vis}, ii).then(draw);
  }
  function ellipse(d) {
    var c = d.cov, xs = [], ys = [];
    if (!c || c.length !== 2) return [xs, ys];
    var a = c[0][0], b = c[0][1], e = c[1][1], tr = (a + e) / 2;
    var det = Math.sqrt(Math.max(0, (a - e) * (a - e) / 4 + b * b));
    var l1 = Math.max(0, tr + det), l2 = Math.max(0, tr - det);
    var th = 0.5 * Math.atan2(2 * b, a - e), k = 2.4477;  // 95 % of a 2-D Gaussian
    for (var i = 0; i <= 48; i++) {
      var u = 2 * Math.PI * i / 48, p = k * Math.sqrt(l1) * Math.cos(u), q = k * Math.sqrt(l2) * Math.sin(u);
      xs.push(d.x_m + p * Math.cos(th) - q * Math.sin(th));
      ys.push(d.y_m + p * Math.sin(th) + q * Math.cos(th));
    }
    return [xs, ys];
  }
  function draw() {
    var d = st.last;
    if (!d) return;
    var on = d.floor === st.floor, el = on ? ellipse(d) : [[], []];
    var tx = [], ty = [];
    for (var i = 0; i < st.trail.x.length; i++) {
      var same = st.trail.f[i] === st.floor;
      tx.push(same ? st.trail.x[i] : null); ty.push(same ? st.trail.y[i] : null);
    }
    status.textContent = "t " + d.t_s.toFixed(1) + " s, floor " + d.floor + ", (" +
      d.x_m.toFixed(2) + ", " + d.y_m.toFixed(2) + ") m, speed " +
      (d.speed_mps === null || d.speed_mps === undefined ? "-" : d.speed_mps.toFixed(2)) +
      " m/s, last measurement t " + (d.t_last_s === null || d.t_last_s === undefined ? "-" :
      d.t_last_s.toFixed(1)) + " s; " + st.n + " estimates";
    return Plotly.restyle(gd, {x: [[on ? d.x_m : null], el[0], tx], y: [[on ? d.y_m : null], el[1], ty]},
                          [idx.live, idx.cov, idx.trail]);
  }
  function onEstimate(d) {
    if (typeof d.x_m !== "number" || typeof d.y_m !== "number" || typeof d.t_s !== "number") {
      st.errors += 1; status.textContent = "an event without t_s, x_m, y_m was ignored"; return;
    }
    d.floor = typeof d.floor === "number" ? d.floor : 0;
    st.n += 1; st.last = d;
    st.trail.x.push(d.x_m); st.trail.y.push(d.y_m); st.trail.f.push(d.floor);
    if (st.trail.x.length > 1200) { st.trail.x.shift(); st.trail.y.shift(); st.trail.f.shift(); }
    if (floors.indexOf(d.floor) < 0) { floors.push(d.floor); floors.sort(function (p, q) { return p - q; });
      pnFloorOptions(floorSel, floors, st.floor); }
    if (st.follow && d.floor !== st.floor) { st.floor = d.floor; floorSel.value = String(d.floor); return apply(); }
    return draw();
  }
  floorSel.addEventListener("change", function () { st.floor = parseInt(floorSel.value, 10); apply(); });
  follow.addEventListener("change", function () { st.follow = follow.checked; });
  window.pocketnav = {gd: gd, state: st, onEstimate: onEstimate, ready: false};
  return apply().then(function () {
    var es = new EventSource(url);
    es.onmessage = function (ev) {
      var d;
      try { d = JSON.parse(ev.data); } catch (e) { st.errors += 1; return; }
      onEstimate(d);
    };
    es.onerror = function () { status.textContent += " (stream interrupted; reconnecting)"; };
    window.pocketnav.source = es;
    window.pocketnav.ready = true;
  });
}
"""
