// hmpc replay page: draws a run (data embedded by hmpc.io.view) on two canvases.
// Units as in hmpc: metres, seconds, radians; x east, y north, heading from +x
// counter-clockwise.  No network, no framework.
(function () {
  "use strict";

  var data = JSON.parse(document.getElementById("hmpc-data").textContent);
  var T = data.t;
  var N = T.length;
  var CHI2_95_2DOF = 5.991;
  var UAV_COLORS = ["#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#e377c2",
                    "#17becf", "#bcbd22", "#7f7f7f"];
  var EMITTER_COLORS = ["#6a3d9a", "#b15928", "#1b9e77", "#e7298a", "#666666", "#a6761d"];
  var ZONE_FILL = "rgba(214, 39, 40, 0.22)";
  var ZONE_EDGE = "#d62728";
  // a mixed team (data.platforms, data.looks, data.mixed; absent in a run without one)
  var PLATFORMS = data.platforms || [];
  var LOOKS = data.looks || { t: [], platform: [], kind: [], x: [], y: [], bearing: [], range: [], total: 0 };
  var MIXED = data.mixed || null;
  var KIND_NAMES = (MIXED && MIXED.kinds) || ["optical UAV", "jammer UAV", "manned aircraft"];
  var KIND_SYMBOLS = ["diamond", "star", "aircraft"];   // by platforms.parquet's kind code
  var KIND_COLORS = ["#00a3a3", "#c000c0", "#0b3d91"];
  var PHASES = ["hold", "ingress", "egress"];
  var JAM_HALO = "rgba(192, 0, 192, 0.22)";
  var LETHAL_COLOR = "#ff0000";
  var LETHAL_LABEL = "#b00000";  // darker: the circle alone has LETHAL_COLOR on the map
  var OPTICAL_RAY_M = 20000;  // an optical bearing's length when the threat is not known

  var mapCanvas = document.getElementById("map");
  var errCanvas = document.getElementById("errors");
  var slider = document.getElementById("slider");
  var playButton = document.getElementById("play");
  var speedSelect = document.getElementById("speed");
  var clock = document.getElementById("clock");

  var t0 = N ? T[0] : 0;
  var t1 = N ? T[N - 1] : 0;
  var current = t0;
  var playing = false;
  var lastFrame = null;

  function uavColor(k) { return UAV_COLORS[k % UAV_COLORS.length]; }
  function emitterColor(k) { return EMITTER_COLORS[k % EMITTER_COLORS.length]; }
  var emitterIndex = {};
  data.emitters.forEach(function (e, k) { emitterIndex[e.id] = k; });
  var uavIndex = {};
  data.uavs.forEach(function (u, k) { uavIndex[u.id] = k; });
  var DET = data.detections || { t: [], uav: [], emitter: [], x: [], y: [], bearing: [], total: 0 };
  var PLANS = data.plans || [];
  var RAY_WINDOW_S = 10;     // a bearing ray fades out over this long after its detection
  var MIN_ELLIPSE_PX = 6;    // smallest on-screen semi-major axis of an error ellipse
  var layerBox = {
    rays: document.getElementById("layer-rays"),
    plan: document.getElementById("layer-plan"),
    range: document.getElementById("layer-range"),
    follow: document.getElementById("follow")
  };
  var selected = null;  // {kind: "uav" | "emitter" | "zone" | "platform", k: index}
  // what the last drawMap drew, for the page's API (tests, scripts)
  var drawn = { rays: [], plan: [], ranges: 0, ellipses: [], graticule: { lat: [], lon: [] }, scale: null,
                platforms: [], lethal: null, looks: [] };

  // -- geodesy (a geodetic run): WGS84 east-north of the tangent plane, as hmpc.core.geodesy

  var ORIGIN = data.meta.origin || null;
  var WGS_A = 6378137.0, WGS_F = 1 / 298.257223563, WGS_E2 = WGS_F * (2 - WGS_F);
  var DEG = Math.PI / 180;
  function ecef(latDeg, lonDeg, h) {
    var phi = latDeg * DEG, lam = lonDeg * DEG, s = Math.sin(phi), c = Math.cos(phi);
    var n = WGS_A / Math.sqrt(1 - WGS_E2 * s * s);
    return [(n + h) * c * Math.cos(lam), (n + h) * c * Math.sin(lam), (n * (1 - WGS_E2) + h) * s];
  }
  var ORIGIN_ECEF = ORIGIN ? ecef(ORIGIN.lat_deg, ORIGIN.lon_deg, ORIGIN.alt_m || 0) : null;
  // local (x east, y north), m, of a point at height 0
  function toLocal(latDeg, lonDeg) {
    var p = ecef(latDeg, lonDeg, 0), o = ORIGIN_ECEF;
    var dx = p[0] - o[0], dy = p[1] - o[1], dz = p[2] - o[2];
    var phi = ORIGIN.lat_deg * DEG, lam = ORIGIN.lon_deg * DEG;
    var e = -Math.sin(lam) * dx + Math.cos(lam) * dy;
    var n = -Math.sin(phi) * Math.cos(lam) * dx - Math.sin(phi) * Math.sin(lam) * dy + Math.cos(phi) * dz;
    return [e, n];
  }
  // approximate inverse (meridian and prime-vertical radii at the origin): view bounds only
  function toGeoApprox(x, y) {
    var phi = ORIGIN.lat_deg * DEG, s = Math.sin(phi), w = Math.sqrt(1 - WGS_E2 * s * s);
    var m = WGS_A * (1 - WGS_E2) / (w * w * w), n = WGS_A / w;
    return [ORIGIN.lat_deg + y / m / DEG, ORIGIN.lon_deg + x / (n * Math.cos(phi)) / DEG];
  }
  function fmtDeg(v, step, pos, neg) {
    var d = Math.max(0, Math.ceil(-Math.log10(step) - 1e-9));
    if (Math.abs(step * Math.pow(10, d) - Math.round(step * Math.pow(10, d))) > 1e-6) { d += 1; }
    return Math.abs(v).toFixed(d) + "\u00b0" + (v >= 0 ? pos : neg);
  }

  // -- time ------------------------------------------------------------------------------

  // Largest i with T[i] <= t (0 if t is before the first time).
  function floorIndex(t) {
    var lo = 0, hi = N - 1;
    if (N === 0 || t <= T[0]) { return 0; }
    if (t >= T[hi]) { return hi; }
    while (hi - lo > 1) {
      var mid = (lo + hi) >> 1;
      if (T[mid] <= t) { lo = mid; } else { hi = mid; }
    }
    return lo;
  }

  // Value of series a at time t, linear between grid times; null where unknown.
  function lerp(a, i, f) {
    var v0 = a[i];
    var v1 = i + 1 < N ? a[i + 1] : null;
    if (v0 === null) { return f >= 0.5 ? v1 : null; }
    if (v1 === null || f <= 0) { return v0; }
    return v0 + (v1 - v0) * f;
  }

  function lerpAngle(a, i, f) {
    var v0 = a[i];
    var v1 = i + 1 < N ? a[i + 1] : null;
    if (v0 === null) { return v1; }
    if (v1 === null || f <= 0) { return v0; }
    var d = Math.atan2(Math.sin(v1 - v0), Math.cos(v1 - v0));
    return v0 + d * f;
  }

  function where(t) {
    var i = floorIndex(t);
    var f = (i + 1 < N && T[i + 1] > T[i]) ? (t - T[i]) / (T[i + 1] - T[i]) : 0;
    return { i: i, f: Math.min(Math.max(f, 0), 1) };
  }

  function uavState(u, t) {
    var w = where(t);
    var x = lerp(u.x, w.i, w.f), y = lerp(u.y, w.i, w.f);
    if (x === null || y === null) { return null; }
    return { x: x, y: y, heading: lerpAngle(u.heading, w.i, w.f), assigned: u.assigned[w.i] };
  }

  // index of the last tick at or before t (-1: none yet) of c, whose ticks c.t are increasing
  // (a UAV's commands, a platform's rows)
  function tickAt(c, t) {
    var lo = -1, hi = c.t.length;
    while (hi - lo > 1) { var mid = (lo + hi) >> 1; if (c.t[mid] <= t + 1e-9) { lo = mid; } else { hi = mid; } }
    return lo;
  }

  // a platform at time t: its latest row at or before t (no interpolation), null before its first
  function platformState(p, t) {
    var j = tickAt(p, t);
    if (j < 0 || p.x[j] === null || p.y[j] === null) { return null; }
    return { j: j, t: p.t[j], x: p.x[j], y: p.y[j], heading: p.heading[j], speed: p.speed[j],
             jamming: p.jamming ? p.jamming[j] : false };
  }

  // the true threat emitter (data.mixed.threat_emitter) at time t: {x, y} (m), null if not known
  function threatAt(t) {
    if (!MIXED || MIXED.threat_emitter === null || !(MIXED.threat_emitter in emitterIndex)) { return null; }
    var e = data.emitters[emitterIndex[MIXED.threat_emitter]], w = where(t);
    var x = lerp(e.x, w.i, w.f), y = lerp(e.y, w.i, w.f);
    return x === null || y === null ? null : { x: x, y: y };
  }

  // 95 % error ellipse of [[pxx, pxy], [pxy, pyy]] (m^2): semi-axes a >= b (m), major-axis angle
  function ellipseAxes(pxx, pxy, pyy) {
    var mean = 0.5 * (pxx + pyy);
    var d = Math.sqrt(0.25 * (pxx - pyy) * (pxx - pyy) + pxy * pxy);
    return { a: Math.sqrt(CHI2_95_2DOF * Math.max(mean + d, 0)),
             b: Math.sqrt(CHI2_95_2DOF * Math.max(mean - d, 0)),
             angle: 0.5 * Math.atan2(2 * pxy, pxx - pyy) };
  }

  // -- the map's view: world metres -> canvas pixels ---------------------------------------

  var bounds = (function () {
    var xs = [], ys = [];
    function add(ax, ay) {
      for (var k = 0; k < ax.length; k++) {
        if (ax[k] !== null && ay[k] !== null) { xs.push(ax[k]); ys.push(ay[k]); }
      }
    }
    data.uavs.forEach(function (u) { add(u.x, u.y); });
    data.emitters.forEach(function (e) {
      add(e.x, e.y);
      // the last estimate's whole 95 % ellipse (the initial view must not clip it)
      var s = e.est;
      for (var k = s.x.length - 1; k >= 0; k--) {
        if (s.x[k] === null || s.pxx[k] === null) { continue; }
        var a = ellipseAxes(s.pxx[k], s.pxy[k], s.pyy[k]).a;
        if (a < 50000) { xs.push(s.x[k] - a, s.x[k] + a); ys.push(s.y[k] - a, s.y[k] + a); }
        break;
      }
    });
    data.zones.forEach(function (z) {
      z.circles.forEach(function (c) {
        xs.push(c[0] - c[2], c[0] + c[2]); ys.push(c[1] - c[2], c[1] + c[2]);
      });
      z.polygons.forEach(function (p) { p.forEach(function (v) { xs.push(v[0]); ys.push(v[1]); }); });
    });
    PLATFORMS.forEach(function (p) { add(p.x, p.y); });
    if (MIXED && MIXED.lethal_range_m && MIXED.threat_emitter in emitterIndex) {  // the lethal circle whole
      var te = data.emitters[emitterIndex[MIXED.threat_emitter]], r = MIXED.lethal_range_m;
      for (var k = 0; k < te.x.length; k++) {
        if (te.x[k] !== null && te.y[k] !== null) { xs.push(te.x[k] - r, te.x[k] + r); ys.push(te.y[k] - r, te.y[k] + r); }
      }
    }
    if (!xs.length) { return { x0: -1000, x1: 1000, y0: -1000, y1: 1000 }; }
    var x0 = Math.min.apply(null, xs), x1 = Math.max.apply(null, xs);
    var y0 = Math.min.apply(null, ys), y1 = Math.max.apply(null, ys);
    var pad = 0.08 * Math.max(x1 - x0, y1 - y0, 2000);
    return { x0: x0 - pad, x1: x1 + pad, y0: y0 - pad, y1: y1 + pad };
  })();

  var view = { cx: 0, cy: 0, scale: 1 };  // world centre (m) and pixels per metre
  var mapSize = { w: 1, h: 1 };

  function resetView() {
    view.cx = 0.5 * (bounds.x0 + bounds.x1);
    view.cy = 0.5 * (bounds.y0 + bounds.y1);
    view.scale = Math.min(mapSize.w / (bounds.x1 - bounds.x0), mapSize.h / (bounds.y1 - bounds.y0));
  }
  function sx(x) { return mapSize.w / 2 + (x - view.cx) * view.scale; }
  function sy(y) { return mapSize.h / 2 - (y - view.cy) * view.scale; }
  function wx(px) { return view.cx + (px - mapSize.w / 2) / view.scale; }
  function wy(py) { return view.cy - (py - mapSize.h / 2) / view.scale; }

  function fitCanvas(canvas) {
    var r = canvas.getBoundingClientRect();
    var dpr = window.devicePixelRatio || 1;
    canvas.width = Math.max(1, Math.round(r.width * dpr));
    canvas.height = Math.max(1, Math.round(r.height * dpr));
    var ctx = canvas.getContext("2d");
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    return { ctx: ctx, w: r.width, h: r.height };
  }

  // A "nice" step (1, 2 or 5 times a power of ten) near span / n.
  function niceStep(span, n) {
    var raw = span / n, p = Math.pow(10, Math.floor(Math.log10(raw)));
    var m = raw / p;
    return (m < 1.5 ? 1 : m < 3.5 ? 2 : m < 7.5 ? 5 : 10) * p;
  }

  function km(v) {
    var s = (v / 1000).toFixed(Math.abs(v) % 1000 === 0 ? 0 : 1);
    return s === "-0" ? "0" : s;
  }

  // -- drawing the map ---------------------------------------------------------------------

  function drawGrid(ctx) {
    var step = niceStep(mapSize.w / view.scale, 8);
    var xa = wx(0), xb = wx(mapSize.w), ya = wy(mapSize.h), yb = wy(0);
    ctx.strokeStyle = "#eee";
    ctx.lineWidth = 1;
    ctx.fillStyle = "#999";
    ctx.font = "10px sans-serif";
    ctx.beginPath();
    var x, y;
    for (x = Math.ceil(xa / step) * step; x <= xb; x += step) {
      ctx.moveTo(sx(x), 0); ctx.lineTo(sx(x), mapSize.h);
    }
    for (y = Math.ceil(ya / step) * step; y <= yb; y += step) {
      ctx.moveTo(0, sy(y)); ctx.lineTo(mapSize.w, sy(y));
    }
    ctx.stroke();
    ctx.textAlign = "center"; ctx.textBaseline = "bottom";
    for (x = Math.ceil(xa / step) * step; x <= xb; x += step) {
      if (sx(x) > 14 && sx(x) < mapSize.w - 14) { ctx.fillText(km(x), sx(x), mapSize.h - 2); }
    }
    ctx.textAlign = "left"; ctx.textBaseline = "middle";
    for (y = Math.ceil(ya / step) * step; y <= yb; y += step) {
      if (sy(y) > 8 && sy(y) < mapSize.h - 8) { ctx.fillText(km(y), 3, sy(y)); }
    }
    ctx.textAlign = "right"; ctx.textBaseline = "bottom";
    ctx.fillText("x east, y north (km)", mapSize.w - 4, mapSize.h - 14);
  }

  // lat/lon graticule of a geodetic run (lines of constant latitude and longitude on the
  // local plane, labelled on the left and bottom edges)
  var DEG_STEPS = [0.0005, 0.001, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1, 2, 5, 10];
  function drawGraticule(ctx) {
    drawn.graticule = { lat: [], lon: [] };
    var corners = [[wx(0), wy(0)], [wx(mapSize.w), wy(0)], [wx(0), wy(mapSize.h)], [wx(mapSize.w), wy(mapSize.h)]]
      .map(function (c) { return toGeoApprox(c[0], c[1]); });
    var la = corners.map(function (c) { return c[0]; }), lo = corners.map(function (c) { return c[1]; });
    var lat0 = Math.min.apply(null, la), lat1 = Math.max.apply(null, la);
    var lon0 = Math.min.apply(null, lo), lon1 = Math.max.apply(null, lo);
    var span = Math.max(lat1 - lat0, lon1 - lon0), step = DEG_STEPS[DEG_STEPS.length - 1];
    for (var k = 0; k < DEG_STEPS.length; k++) { if (span / DEG_STEPS[k] <= 8) { step = DEG_STEPS[k]; break; } }
    lat0 -= 2 * step; lat1 += 2 * step; lon0 -= 2 * step; lon1 += 2 * step;
    ctx.strokeStyle = "#e3e3e3"; ctx.lineWidth = 1; ctx.fillStyle = "#888"; ctx.font = "10px sans-serif";
    var n = 40, v, j, p, pts;
    for (v = Math.ceil(lat0 / step) * step; v <= lat1; v += step) {  // parallels
      pts = [];
      for (j = 0; j <= n; j++) { p = toLocal(v, lon0 + (lon1 - lon0) * j / n); pts.push([sx(p[0]), sy(p[1])]); }
      strokePolyline(ctx, pts);
      for (j = 0; j < n; j++) {
        if (pts[j][0] <= 0 && pts[j + 1][0] > 0) {
          var yl = pts[j][1] + (pts[j + 1][1] - pts[j][1]) * (0 - pts[j][0]) / (pts[j + 1][0] - pts[j][0]);
          if (yl > 10 && yl < mapSize.h - 24) {
            ctx.textAlign = "left"; ctx.textBaseline = "bottom";
            ctx.fillText(fmtDeg(v, step, "N", "S"), 3, yl - 1);
            drawn.graticule.lat.push(Number(v.toFixed(6)));
          }
        }
      }
    }
    for (v = Math.ceil(lon0 / step) * step; v <= lon1; v += step) {  // meridians
      pts = [];
      for (j = 0; j <= n; j++) { p = toLocal(lat0 + (lat1 - lat0) * j / n, v); pts.push([sx(p[0]), sy(p[1])]); }
      strokePolyline(ctx, pts);
      for (j = 0; j < n; j++) {  // from the south: where it crosses the bottom edge
        if (pts[j][1] >= mapSize.h && pts[j + 1][1] < mapSize.h) {
          var xl = pts[j][0] + (pts[j + 1][0] - pts[j][0]) * (mapSize.h - pts[j][1]) / (pts[j + 1][1] - pts[j][1]);
          if (xl > 30 && xl < mapSize.w - 30) {
            ctx.textAlign = "center"; ctx.textBaseline = "bottom";
            ctx.fillText(fmtDeg(v, step, "E", "W"), xl, mapSize.h - 2);
            drawn.graticule.lon.push(Number(v.toFixed(6)));
          }
        }
      }
    }
    ctx.textAlign = "right"; ctx.textBaseline = "bottom";
    ctx.fillText("WGS84 latitude, longitude", mapSize.w - 4, mapSize.h - 14);
  }

  function strokePolyline(ctx, pts) {
    ctx.beginPath();
    pts.forEach(function (q, j) { if (j === 0) { ctx.moveTo(q[0], q[1]); } else { ctx.lineTo(q[0], q[1]); } });
    ctx.stroke();
  }

  // a scale bar (1, 2 or 5 times a power of ten metres, at most 150 px) at the bottom left
  function drawScaleBar(ctx) {
    var metres = niceStep(100 / view.scale, 1);
    if (metres * view.scale > 150) { metres = niceStep(50 / view.scale, 1); }
    var px = metres * view.scale, x0 = 40, y0 = mapSize.h - 30;
    ctx.fillStyle = "rgba(255, 255, 255, 0.8)"; ctx.fillRect(x0 - 4, y0 - 14, px + 8, 20);
    ctx.strokeStyle = "#222"; ctx.lineWidth = 2;
    ctx.beginPath(); ctx.moveTo(x0, y0 - 4); ctx.lineTo(x0, y0); ctx.lineTo(x0 + px, y0); ctx.lineTo(x0 + px, y0 - 4);
    ctx.stroke();
    ctx.fillStyle = "#222"; ctx.font = "10px sans-serif"; ctx.textAlign = "center"; ctx.textBaseline = "bottom";
    ctx.fillText(metres >= 1000 ? (metres / 1000) + " km" : metres + " m", x0 + px / 2, y0 - 3);
    drawn.scale = { metres: metres, pixels: px };
  }

  function drawRanges(ctx, states) {
    drawn.ranges = 0;
    var r = data.meta.sensor_range_m;
    if (!layerBox.range.checked || !r) { return; }
    ctx.setLineDash([8, 6]); ctx.lineWidth = 1;
    states.forEach(function (s, k) {
      if (!s) { return; }
      ctx.strokeStyle = uavColor(k); ctx.globalAlpha = 0.55;
      ctx.beginPath(); ctx.arc(sx(s.x), sy(s.y), r * view.scale, 0, 2 * Math.PI); ctx.stroke();
      drawn.ranges += 1;
    });
    ctx.globalAlpha = 1; ctx.setLineDash([]);
  }

  // index of the last of the sorted times at or before t (-1: none): detections, looks
  function lastAt(times, t) {
    var lo = -1, hi = times.length;
    while (hi - lo > 1) { var mid = (lo + hi) >> 1; if (times[mid] <= t) { lo = mid; } else { hi = mid; } }
    return lo;
  }

  // bearing rays of the detections of the last RAY_WINDOW_S, fading with age
  function drawRays(ctx) {
    drawn.rays = [];
    if (!layerBox.rays.checked || !DET.t.length) { return; }
    var length = data.meta.sensor_range_m || 2 * Math.max(bounds.x1 - bounds.x0, bounds.y1 - bounds.y0);
    ctx.lineWidth = 1.2;
    for (var j = lastAt(DET.t, current); j >= 0 && DET.t[j] > current - RAY_WINDOW_S; j--) {
      var age = current - DET.t[j], b = DET.bearing[j];
      ctx.globalAlpha = 0.15 + 0.7 * (1 - age / RAY_WINDOW_S);
      ctx.strokeStyle = DET.emitter[j] < 0 ? "#999" : uavColor(uavIndex[DET.uav[j]] || 0);
      ctx.beginPath();
      ctx.moveTo(sx(DET.x[j]), sy(DET.y[j]));
      ctx.lineTo(sx(DET.x[j] + length * Math.cos(b)), sy(DET.y[j] + length * Math.sin(b)));
      ctx.stroke();
      drawn.rays.push([DET.uav[j], DET.emitter[j], DET.t[j], b]);
    }
    ctx.globalAlpha = 1;
  }

  // the plan in effect: the last planner step at or before t
  function planAt(t) {
    var found = null;
    for (var k = 0; k < PLANS.length && PLANS[k].t <= t; k++) { found = PLANS[k]; }
    return found;
  }

  function drawPlan(ctx) {
    drawn.plan = [];
    var plan = planAt(current);
    if (!layerBox.plan.checked || !plan) { return; }
    ctx.setLineDash([2, 4]); ctx.lineWidth = 1.6;
    data.uavs.forEach(function (u, k) {
      var p = plan.uavs[String(u.id)];
      if (!p || !p.path || p.path.length < 2) { return; }
      ctx.strokeStyle = uavColor(k); ctx.globalAlpha = 0.75;
      strokePolyline(ctx, p.path.map(function (q) { return [sx(q[0]), sy(q[1])]; }));
      var end = p.path[p.path.length - 1];
      ctx.beginPath(); ctx.arc(sx(end[0]), sy(end[1]), 3, 0, 2 * Math.PI); ctx.stroke();
      drawn.plan.push([u.id, p.path.length, p.target]);
    });
    ctx.globalAlpha = 1; ctx.setLineDash([]);
  }

  function drawZones(ctx) {
    data.zones.forEach(function (z) {
      ctx.fillStyle = ZONE_FILL;
      ctx.strokeStyle = ZONE_EDGE;
      ctx.lineWidth = 1;
      var lx = 0, ly = -Infinity;  // label at the zone's northernmost point
      z.circles.forEach(function (c) {
        ctx.beginPath();
        ctx.arc(sx(c[0]), sy(c[1]), c[2] * view.scale, 0, 2 * Math.PI);
        ctx.fill(); ctx.stroke();
        if (c[1] + c[2] > ly) { lx = c[0]; ly = c[1] + c[2]; }
      });
      z.polygons.forEach(function (p) {
        if (!p.length) { return; }
        ctx.beginPath();
        p.forEach(function (v, k) {
          if (k === 0) { ctx.moveTo(sx(v[0]), sy(v[1])); } else { ctx.lineTo(sx(v[0]), sy(v[1])); }
          if (v[1] > ly) { lx = v[0]; ly = v[1]; }
        });
        ctx.closePath();
        ctx.fill(); ctx.stroke();
      });
      if (ly > -Infinity) {
        ctx.fillStyle = "#a01010";
        ctx.font = "bold 11px sans-serif";
        ctx.textAlign = "center"; ctx.textBaseline = "bottom";
        ctx.fillText(z.name, sx(lx), sy(ly) - 3);
      }
    });
  }

  // the threat's lethal range: a dashed red circle about the true threat emitter
  function drawLethal(ctx) {
    drawn.lethal = null;
    var r = MIXED && MIXED.lethal_range_m, c = threatAt(current);
    if (!r || !c) { return; }
    var rpx = r * view.scale;
    ctx.strokeStyle = LETHAL_COLOR; ctx.lineWidth = 1.5; ctx.setLineDash([10, 6]);
    ctx.beginPath(); ctx.arc(sx(c.x), sy(c.y), rpx, 0, 2 * Math.PI); ctx.stroke();
    ctx.setLineDash([]);
    ctx.fillStyle = LETHAL_LABEL; ctx.font = "10px sans-serif"; ctx.textAlign = "center"; ctx.textBaseline = "bottom";
    ctx.fillText("lethal range " + fmtMetres(r), sx(c.x), sy(c.y) - rpx - 2);
    drawn.lethal = { x: c.x, y: c.y, r_m: r, r_px: rpx, cx_px: sx(c.x), cy_px: sy(c.y) };
  }

  // the optical bearings (thin, 1.2 times the sensor's distance to the threat, else
  // OPTICAL_RAY_M) and radar fixes (a line to the fix) of the last RAY_WINDOW_S, fading with age
  function drawLooks(ctx) {
    drawn.looks = [];
    if (!layerBox.rays.checked || !LOOKS.t.length) { return; }
    var threat = threatAt(current);
    for (var j = lastAt(LOOKS.t, current); j >= 0 && LOOKS.t[j] > current - RAY_WINDOW_S; j--) {
      var age = current - LOOKS.t[j], b = LOOKS.bearing[j], x = LOOKS.x[j], y = LOOKS.y[j];
      var fix = LOOKS.kind[j] === 2 && LOOKS.range[j] !== null;
      var length = fix ? LOOKS.range[j] : threat ? 1.2 * Math.hypot(threat.x - x, threat.y - y) : OPTICAL_RAY_M;
      var ex = x + length * Math.cos(b), ey = y + length * Math.sin(b);
      ctx.globalAlpha = 0.15 + 0.7 * (1 - age / RAY_WINDOW_S);
      ctx.strokeStyle = KIND_COLORS[LOOKS.kind[j]] || "#888"; ctx.lineWidth = fix ? 1.2 : 0.7;
      ctx.beginPath(); ctx.moveTo(sx(x), sy(y)); ctx.lineTo(sx(ex), sy(ey));
      if (fix) {  // a small cross at the fix
        ctx.moveTo(sx(ex) - 4, sy(ey) - 4); ctx.lineTo(sx(ex) + 4, sy(ey) + 4);
        ctx.moveTo(sx(ex) - 4, sy(ey) + 4); ctx.lineTo(sx(ex) + 4, sy(ey) - 4);
      }
      ctx.stroke();
      drawn.looks.push([LOOKS.platform[j], LOOKS.kind[j], LOOKS.t[j], b]);
    }
    ctx.globalAlpha = 1;
  }

  // a platform's symbol path about the origin (canvas units, y down): the aircraft's points along +x
  function platformPath(ctx, symbol) {
    ctx.beginPath();
    if (symbol === "diamond") {
      ctx.moveTo(0, -8); ctx.lineTo(7, 0); ctx.lineTo(0, 8); ctx.lineTo(-7, 0);
    } else if (symbol === "star") {  // five points
      for (var k = 0; k < 10; k++) {
        var r = k % 2 ? 3.8 : 9, a = -Math.PI / 2 + k * Math.PI / 5;
        if (k === 0) { ctx.moveTo(r * Math.cos(a), r * Math.sin(a)); } else { ctx.lineTo(r * Math.cos(a), r * Math.sin(a)); }
      }
    } else {
      ctx.moveTo(15, 0); ctx.lineTo(-9, 8.5); ctx.lineTo(-9, -8.5);
    }
    ctx.closePath();
  }

  // the platforms at their rows shown (states, null: none yet): the radiating jammers' halos,
  // then the symbols (the aircraft's along its heading), then the labels
  function drawPlatforms(ctx, states) {
    drawn.platforms = [];
    PLATFORMS.forEach(function (p, k) {
      var s = states[k];
      if (!s || !s.jamming) { return; }
      ctx.beginPath(); ctx.arc(sx(s.x), sy(s.y), 17, 0, 2 * Math.PI);
      ctx.fillStyle = JAM_HALO; ctx.fill();
      ctx.strokeStyle = KIND_COLORS[p.kind] || "#555"; ctx.lineWidth = 1; ctx.setLineDash([3, 3]); ctx.stroke();
      ctx.setLineDash([]);
    });
    PLATFORMS.forEach(function (p, k) {
      var s = states[k];
      if (!s) { return; }
      var px = sx(s.x), py = sy(s.y);
      ctx.save();
      ctx.translate(px, py);
      if (p.kind === 2) { ctx.rotate(-(s.heading === null ? 0 : s.heading)); }  // screen y points down
      platformPath(ctx, KIND_SYMBOLS[p.kind] || "diamond");
      ctx.fillStyle = KIND_COLORS[p.kind] || "#555"; ctx.fill();
      ctx.strokeStyle = "#111"; ctx.lineWidth = 0.8; ctx.stroke();
      ctx.restore();
      drawn.platforms.push({ id: p.id, kind: p.kind, t: s.t, x: s.x, y: s.y, px: px, py: py, jamming: !!s.jamming });
    });
    ctx.font = "bold 11px sans-serif"; ctx.textAlign = "left"; ctx.textBaseline = "top";
    PLATFORMS.forEach(function (p, k) {
      var s = states[k];
      if (!s) { return; }
      ctx.fillStyle = KIND_COLORS[p.kind] || "#555";
      ctx.fillText(String(p.id), sx(s.x) + 12, sy(s.y) + 10);
    });
  }

  function drawTrail(ctx, ax, ay, i, last, color, width) {
    ctx.strokeStyle = color;
    ctx.lineWidth = width;
    ctx.beginPath();
    var pen = false;
    for (var k = 0; k <= i; k++) {
      if (ax[k] === null || ay[k] === null) { pen = false; continue; }
      if (pen) { ctx.lineTo(sx(ax[k]), sy(ay[k])); } else { ctx.moveTo(sx(ax[k]), sy(ay[k])); }
      pen = true;
    }
    if (pen && last) { ctx.lineTo(sx(last.x), sy(last.y)); }
    ctx.stroke();
  }

  // 95 % error ellipse of covariance [[pxx, pxy], [pxy, pyy]] (m^2) centred at (x, y), drawn
  // at least MIN_ELLIPSE_PX on screen (then dashed and labelled with its true size)
  function drawEllipse(ctx, x, y, pxx, pxy, pyy, color, id) {
    var e = ellipseAxes(pxx, pxy, pyy);
    var apx = e.a * view.scale, bpx = e.b * view.scale, enlarged = apx < MIN_ELLIPSE_PX;
    if (enlarged) {
      var k = apx > 0 ? MIN_ELLIPSE_PX / apx : 0;
      bpx = apx > 0 ? Math.max(bpx * k, 1.5) : MIN_ELLIPSE_PX;
      apx = MIN_ELLIPSE_PX;
    }
    ctx.beginPath();
    ctx.ellipse(sx(x), sy(y), Math.max(apx, 0.5), Math.max(bpx, 0.5), -e.angle, 0, 2 * Math.PI);
    ctx.globalAlpha = 0.12; ctx.fillStyle = color; ctx.fill();
    ctx.globalAlpha = 1; ctx.strokeStyle = color; ctx.lineWidth = 1.5;
    if (enlarged) { ctx.setLineDash([3, 2]); }
    ctx.stroke();
    ctx.setLineDash([]);
    if (enlarged) {
      ctx.fillStyle = color; ctx.font = "10px sans-serif";
      ctx.textAlign = "left"; ctx.textBaseline = "top";
      ctx.fillText("95 %: " + fmtMetres(2 * e.a) + " \u00d7 " + fmtMetres(2 * e.b) + " (enlarged)",
                   sx(x) + MIN_ELLIPSE_PX + 3, sy(y) + 3);
    }
    drawn.ellipses.push({ id: id, a_m: e.a, b_m: e.b, a_px: apx, b_px: bpx, enlarged: enlarged });
  }

  function drawUav(ctx, s, color, label) {
    var px = sx(s.x), py = sy(s.y), h = s.heading === null ? 0 : s.heading;
    ctx.save();
    ctx.translate(px, py);
    ctx.rotate(-h);  // screen y points down: a heading CCW from +x turns clockwise on screen
    ctx.beginPath();
    ctx.moveTo(11, 0); ctx.lineTo(-7, 6.5); ctx.lineTo(-3, 0); ctx.lineTo(-7, -6.5);
    ctx.closePath();
    ctx.fillStyle = color; ctx.fill();
    ctx.strokeStyle = "#111"; ctx.lineWidth = 0.8; ctx.stroke();
    ctx.restore();
    ctx.fillStyle = color;
    ctx.font = "bold 11px sans-serif";
    ctx.textAlign = "left"; ctx.textBaseline = "top";
    ctx.fillText(label, px + 8, py + 6);
  }

  function drawMap() {
    var c = fitCanvas(mapCanvas), ctx = c.ctx;
    mapSize.w = c.w; mapSize.h = c.h;
    if (!view.fitted) { resetView(); view.fitted = true; }
    var w = where(current), i = w.i;
    var states = data.uavs.map(function (u) { return uavState(u, current); });
    var pstates = PLATFORMS.map(function (p) { return platformState(p, current); });
    if (layerBox.follow.checked && selected && selected.kind === "uav" && states[selected.k]) {
      view.cx = states[selected.k].x; view.cy = states[selected.k].y;
    }
    if (layerBox.follow.checked && selected && selected.kind === "platform" && pstates[selected.k]) {
      view.cx = pstates[selected.k].x; view.cy = pstates[selected.k].y;
    }
    drawn.ellipses = [];
    ctx.fillStyle = "#fff";
    ctx.fillRect(0, 0, c.w, c.h);
    if (ORIGIN) { drawGraticule(ctx); } else { drawGrid(ctx); }
    drawZones(ctx);
    drawRanges(ctx, states);
    drawPlan(ctx);
    drawRays(ctx);
    if (MIXED) { drawLethal(ctx); }
    if (LOOKS.t.length) { drawLooks(ctx); }

    // emitter truth: trail and triangle
    data.emitters.forEach(function (e) {
      var x = lerp(e.x, i, w.f), y = lerp(e.y, i, w.f);
      drawTrail(ctx, e.x, e.y, i, x === null ? null : { x: x, y: y }, "#222", 1.5);
      if (x === null) { return; }
      ctx.beginPath();
      ctx.moveTo(sx(x), sy(y) - 7); ctx.lineTo(sx(x) + 6, sy(y) + 5); ctx.lineTo(sx(x) - 6, sy(y) + 5);
      ctx.closePath();
      ctx.fillStyle = "#111"; ctx.fill();
      ctx.font = "bold 11px sans-serif"; ctx.textAlign = "left"; ctx.textBaseline = "bottom";
      ctx.fillText("E" + e.id, sx(x) + 7, sy(y) - 4);
    });

    // estimates: 95 % ellipse and cross, at the latest grid time (a step function)
    data.emitters.forEach(function (e, k) {
      var s = e.est;
      if (s.x[i] === null || s.y[i] === null) { return; }
      var color = emitterColor(k), px = sx(s.x[i]), py = sy(s.y[i]);
      if (s.pxx[i] !== null) { drawEllipse(ctx, s.x[i], s.y[i], s.pxx[i], s.pxy[i], s.pyy[i], color, e.id); }
      ctx.strokeStyle = color; ctx.lineWidth = 2;
      ctx.beginPath();
      ctx.moveTo(px - 5, py - 5); ctx.lineTo(px + 5, py + 5);
      ctx.moveTo(px - 5, py + 5); ctx.lineTo(px + 5, py - 5);
      ctx.stroke();
    });

    // UAVs: trails, assignment lines, markers
    data.uavs.forEach(function (u, k) {
      drawTrail(ctx, u.x, u.y, i, states[k], uavColor(k), 1.4);
    });
    ctx.globalAlpha = 0.6;
    PLATFORMS.forEach(function (p, k) {  // a platform's trail: its rows up to the one shown
      if (pstates[k]) { drawTrail(ctx, p.x, p.y, pstates[k].j, null, KIND_COLORS[p.kind] || "#555", 1.2); }
    });
    ctx.globalAlpha = 1;
    ctx.setLineDash([6, 4]);
    data.uavs.forEach(function (u, k) {
      var s = states[k];
      if (!s || s.assigned === null || !(s.assigned in emitterIndex)) { return; }
      var est = data.emitters[emitterIndex[s.assigned]].est;
      if (est.x[i] === null) { return; }
      ctx.strokeStyle = uavColor(k); ctx.lineWidth = 1.2; ctx.globalAlpha = 0.8;
      ctx.beginPath(); ctx.moveTo(sx(s.x), sy(s.y)); ctx.lineTo(sx(est.x[i]), sy(est.y[i]));
      ctx.stroke();
      ctx.globalAlpha = 1;
    });
    ctx.setLineDash([]);
    data.uavs.forEach(function (u, k) {
      if (states[k]) { drawUav(ctx, states[k], uavColor(k), String(u.id)); }
    });
    drawPlatforms(ctx, pstates);
    if (selected && selected.kind === "uav" && states[selected.k]) {  // the selected UAV: a ring
      ctx.strokeStyle = "#111"; ctx.lineWidth = 1.5;
      ctx.beginPath(); ctx.arc(sx(states[selected.k].x), sy(states[selected.k].y), 14, 0, 2 * Math.PI); ctx.stroke();
    }
    if (selected && selected.kind === "platform" && pstates[selected.k]) {  // the selected platform: a ring
      ctx.strokeStyle = "#111"; ctx.lineWidth = 1.5;
      ctx.beginPath(); ctx.arc(sx(pstates[selected.k].x), sy(pstates[selected.k].y), 19, 0, 2 * Math.PI); ctx.stroke();
    }
    drawScaleBar(ctx);
    if (!N) {
      ctx.fillStyle = "#555"; ctx.font = "14px sans-serif"; ctx.textAlign = "center";
      ctx.fillText("no samples recorded", c.w / 2, c.h / 2);
    }
  }

  // -- drawing the error curves ------------------------------------------------------------

  var errLayout = null;

  function drawErrors() {
    var c = fitCanvas(errCanvas), ctx = c.ctx;
    var m = { l: 58, r: 12, t: 8, b: 30 };
    var pw = c.w - m.l - m.r, ph = c.h - m.t - m.b;
    ctx.fillStyle = "#fff"; ctx.fillRect(0, 0, c.w, c.h);
    var lo = Infinity, hi = -Infinity;
    var detected = data.emitters.some(function (e) { return e.error.length > 0; });
    data.emitters.forEach(function (e) {
      [e.error, e.pcrlb || []].forEach(function (a) {
        a.forEach(function (v) { if (v !== null && v > 0) { lo = Math.min(lo, v); hi = Math.max(hi, v); } });
      });
    });
    var thr = data.meta.threshold_m;
    if (thr) { lo = Math.min(lo, thr); hi = Math.max(hi, thr); }
    var any = hi > 0 && isFinite(lo);
    var d0 = any ? Math.floor(Math.log10(Math.max(lo, 0.1))) : 0;
    var d1 = any ? Math.ceil(Math.log10(hi)) : 4;
    if (d1 <= d0) { d1 = d0 + 1; }
    var span = t1 > t0 ? t1 - t0 : 1;
    function px(t) { return m.l + (t - t0) / span * pw; }
    function py(v) { return m.t + ph - (Math.log10(Math.max(v, 0.1)) - d0) / (d1 - d0) * ph; }
    errLayout = { m: m, pw: pw };

    ctx.strokeStyle = "#e6e6e6"; ctx.lineWidth = 1; ctx.fillStyle = "#666";
    ctx.font = "10px sans-serif";
    ctx.beginPath();
    for (var d = d0; d <= d1; d++) { ctx.moveTo(m.l, py(Math.pow(10, d))); ctx.lineTo(m.l + pw, py(Math.pow(10, d))); }
    var ts = niceStep(span, 10);
    for (var t = Math.ceil(t0 / ts) * ts; t <= t1; t += ts) { ctx.moveTo(px(t), m.t); ctx.lineTo(px(t), m.t + ph); }
    ctx.stroke();
    ctx.textAlign = "right"; ctx.textBaseline = "middle";
    for (d = d0; d <= d1; d++) {
      var v = Math.pow(10, d);
      ctx.fillText(v >= 1000 ? (v / 1000) + " km" : v + " m", m.l - 4, py(v));
    }
    ctx.textAlign = "center"; ctx.textBaseline = "top";
    for (t = Math.ceil(t0 / ts) * ts; t <= t1; t += ts) { ctx.fillText(String(Math.round(t)), px(t), m.t + ph + 3); }
    ctx.fillText("time (s)", m.l + pw / 2, m.t + ph + 15);
    ctx.save();
    ctx.translate(11, m.t + ph / 2); ctx.rotate(-Math.PI / 2);
    ctx.textBaseline = "middle"; ctx.fillText("position error", 0, 0);
    ctx.restore();
    ctx.strokeStyle = "#bbb"; ctx.strokeRect(m.l, m.t, pw, ph);

    ctx.save();
    ctx.beginPath(); ctx.rect(m.l, m.t, pw, ph); ctx.clip();
    if (thr) {
      ctx.setLineDash([5, 4]); ctx.strokeStyle = "#888"; ctx.lineWidth = 1;
      ctx.beginPath(); ctx.moveTo(m.l, py(thr)); ctx.lineTo(m.l + pw, py(thr)); ctx.stroke();
      ctx.setLineDash([]);
    }
    data.emitters.forEach(function (e, k) {
      var color = emitterColor(k);
      var et = e.error_t, n = et.length;
      // a gap much longer than the sampling step (a dropped track) lifts the pen
      var gap = 3 * Math.max(data.meta.record_interval_s || 1, n > 1 ? (et[n - 1] - et[0]) / (n - 1) : 0);
      [[e.error, [], 1.4], [e.pcrlb, [2, 3], 1.2]].forEach(function (spec) {
        var a = spec[0];
        if (!a) { return; }
        ctx.setLineDash(spec[1]); ctx.strokeStyle = color; ctx.lineWidth = spec[2];
        ctx.beginPath();
        var last = -Infinity;
        for (var j = 0; j < n; j++) {
          if (a[j] === null) { continue; }
          if (et[j] - last <= gap) { ctx.lineTo(px(et[j]), py(a[j])); } else { ctx.moveTo(px(et[j]), py(a[j])); }
          last = et[j];
        }
        ctx.stroke();
      });
      ctx.setLineDash([]);
      var ttl = e.time_to_localize_s;
      if (ttl !== null && ttl !== undefined && thr) {
        ctx.fillStyle = color;
        ctx.beginPath(); ctx.arc(px(ttl), py(thr), 4, 0, 2 * Math.PI); ctx.fill();
      }
    });
    ctx.strokeStyle = "#d62728"; ctx.lineWidth = 1.5;
    ctx.beginPath(); ctx.moveTo(px(current), m.t); ctx.lineTo(px(current), m.t + ph); ctx.stroke();
    ctx.restore();
    if (!detected) {
      ctx.fillStyle = "#555"; ctx.font = "13px sans-serif"; ctx.textAlign = "center";
      ctx.fillText("no emitter detected: no position error to show", m.l + pw / 2, m.t + ph / 2);
    }
  }

  // -- legend, header, controls ------------------------------------------------------------

  function swatch(kind, color) {
    var s = document.createElement("canvas");
    s.className = "sw"; s.width = 26; s.height = 14;
    var ctx = s.getContext("2d");
    ctx.strokeStyle = color; ctx.fillStyle = color; ctx.lineWidth = 2;
    if (kind === "line" || kind === "dash" || kind === "dot") {
      ctx.setLineDash(kind === "dash" ? [5, 3] : kind === "dot" ? [2, 3] : []);
      ctx.beginPath(); ctx.moveTo(1, 7); ctx.lineTo(25, 7); ctx.stroke();
    } else if (kind === "uav") {
      ctx.beginPath(); ctx.moveTo(22, 7); ctx.lineTo(6, 1); ctx.lineTo(10, 7); ctx.lineTo(6, 13);
      ctx.closePath(); ctx.fill();
    } else if (kind === "triangle") {
      ctx.beginPath(); ctx.moveTo(13, 1); ctx.lineTo(19, 13); ctx.lineTo(7, 13); ctx.closePath(); ctx.fill();
    } else if (kind === "ellipse") {
      ctx.lineWidth = 1.5;
      ctx.beginPath(); ctx.ellipse(13, 7, 11, 5, -0.3, 0, 2 * Math.PI); ctx.stroke();
      ctx.beginPath(); ctx.moveTo(10, 4); ctx.lineTo(16, 10); ctx.moveTo(10, 10); ctx.lineTo(16, 4); ctx.stroke();
    } else if (kind === "zone") {
      ctx.fillStyle = ZONE_FILL; ctx.fillRect(1, 1, 24, 12);
      ctx.lineWidth = 1; ctx.strokeStyle = ZONE_EDGE; ctx.strokeRect(1.5, 1.5, 23, 11);
    } else if (kind === "dotmark") {
      ctx.beginPath(); ctx.arc(13, 7, 4, 0, 2 * Math.PI); ctx.fill();
    } else if (kind === "diamond" || kind === "star" || kind === "aircraft") {
      ctx.translate(13, 7); ctx.scale(0.7, 0.7);
      platformPath(ctx, kind); ctx.fill();
    } else if (kind === "halo") {
      ctx.fillStyle = JAM_HALO; ctx.beginPath(); ctx.arc(13, 7, 6.5, 0, 2 * Math.PI); ctx.fill();
      ctx.lineWidth = 1; ctx.setLineDash([2, 2]); ctx.stroke();
    }
    return s;
  }

  function legendRow(parent, kind, color, text) {
    var row = document.createElement("div");
    row.className = "row";
    row.appendChild(swatch(kind, color));
    var span = document.createElement("span");
    span.textContent = text;
    row.appendChild(span);
    parent.appendChild(row);
    return span;
  }

  // legend rows whose text follows the current time: [span, base text, function(w) -> suffix]
  var liveRows = [];
  function live(span, text, suffix) { liveRows.push([span, text, suffix]); }

  function errorAt(e, t) {
    var et = e.error_t, lo = 0, hi = et.length - 1;
    if (hi < 0 || t < et[0]) { return null; }
    while (hi - lo > 1) { var mid = (lo + hi) >> 1; if (et[mid] <= t) { lo = mid; } else { hi = mid; } }
    var j = et[hi] <= t ? hi : lo;
    return e.error[j];
  }

  function fmtMetres(v) { return v >= 1000 ? (v / 1000).toFixed(2) + " km" : Math.round(v) + " m"; }

  function heading(parent, text) {
    var h = document.createElement("h2");
    h.textContent = text;
    parent.appendChild(h);
  }

  // the mixed team's legend rows: one per platform kind present, the jammers' halo, the lethal
  // range and the looks
  function buildMixedLegend(lg) {
    heading(lg, "mixed team: trail, symbol");
    [0, 1, 2].forEach(function (kind) {
      var mine = PLATFORMS.filter(function (p) { return p.kind === kind; });
      if (!mine.length) { return; }
      var text = KIND_NAMES[kind] + " " + mine.map(function (p) { return p.id; }).join(", ");
      var span = legendRow(lg, KIND_SYMBOLS[kind], KIND_COLORS[kind], text);
      if (kind === 1) {
        live(span, text, function () {
          return mine.some(function (p) { var s = platformState(p, current); return s && s.jamming; }) ? ": radiating" : "";
        });
      } else if (kind === 2) {
        live(span, text, function () {
          var s = platformState(mine[0], current);
          return s && mine[0].phase ? ": " + (PHASES[mine[0].phase[s.j]] || "?") : "";
        });
      }
    });
    if (PLATFORMS.some(function (p) { return p.kind === 1; })) { legendRow(lg, "halo", KIND_COLORS[1], "halo: the jammers radiate"); }
    if (MIXED && MIXED.lethal_range_m) { legendRow(lg, "dash", LETHAL_COLOR, "threat lethal range " + fmtMetres(MIXED.lethal_range_m)); }
    if (LOOKS.t.length) {
      if (LOOKS.kind.indexOf(0) >= 0) { legendRow(lg, "line", KIND_COLORS[0], "optical bearing, fading over " + RAY_WINDOW_S + " s"); }
      if (LOOKS.kind.indexOf(2) >= 0) { legendRow(lg, "line", KIND_COLORS[2], "aircraft radar fix, fading over " + RAY_WINDOW_S + " s"); }
    }
  }

  function buildLegend() {
    var lg = document.getElementById("legend");
    heading(lg, "UAVs: trail, heading, assigned emitter");
    data.uavs.forEach(function (u, k) {
      var text = "UAV " + u.id;
      live(legendRow(lg, "uav", uavColor(k), text), text, function (w) {
        var a = u.assigned[w.i];
        return a === null ? "" : " \u2192 E" + a;
      });
    });
    if (PLATFORMS.length || MIXED) { buildMixedLegend(lg); }
    heading(lg, "emitters and zones");
    legendRow(lg, "triangle", "#111", "emitter truth (trail)");
    data.emitters.forEach(function (e, k) { legendRow(lg, "ellipse", emitterColor(k), "E" + e.id + " estimate, 95 % ellipse"); });
    legendRow(lg, "dash", "#555", "UAV to its assigned estimate");
    legendRow(lg, "dot", "#555", "planned path (last planner step)");
    legendRow(lg, "line", "#888", "bearing ray, fading over " + RAY_WINDOW_S + " s");
    if (data.meta.sensor_range_m) { legendRow(lg, "dash", "#888", "sensor range " + fmtMetres(data.meta.sensor_range_m)); }
    legendRow(lg, "ellipse", "#555", "dashed ellipse: enlarged to " + MIN_ELLIPSE_PX + " px, true size beside it");
    data.zones.forEach(function (z) { legendRow(lg, "zone", ZONE_EDGE, "no-fly zone " + z.name); });
    heading(lg, "error curves: |estimate - truth|");
    data.emitters.forEach(function (e, k) {
      var text = "E" + e.id + " error";
      live(legendRow(lg, "line", emitterColor(k), text), text, function () {
        var v = errorAt(e, current);
        return v === null ? "" : ": " + fmtMetres(v);
      });
    });
    if (data.emitters.some(function (e) { return e.pcrlb; })) { legendRow(lg, "dot", "#555", "PCRLB (sqrt trace)"); }
    if (data.meta.threshold_m) {
      legendRow(lg, "dash", "#888", "localize threshold " + data.meta.threshold_m + " m");
      legendRow(lg, "dotmark", "#555", "time to localize");
    }
    legendRow(lg, "line", "#d62728", "current time");
  }

  // -- click-to-inspect and telemetry -----------------------------------------------------

  function insidePolygon(x, y, p) {
    var inside = false;
    for (var a = 0, b = p.length - 1; a < p.length; b = a++) {
      if ((p[a][1] > y) !== (p[b][1] > y) &&
          x < (p[b][0] - p[a][0]) * (y - p[a][1]) / (p[b][1] - p[a][1]) + p[a][0]) { inside = !inside; }
    }
    return inside;
  }

  // what lies under canvas pixel (px, py): a UAV, an emitter (truth or estimate), a zone
  function hitTest(px, py) {
    var w = where(current), best = null, bestD = 12;
    data.uavs.forEach(function (u, k) {
      var s = uavState(u, current);
      if (!s) { return; }
      var d = Math.hypot(sx(s.x) - px, sy(s.y) - py);
      if (d < bestD) { bestD = d; best = { kind: "uav", k: k }; }
    });
    PLATFORMS.forEach(function (p, k) {
      var s = platformState(p, current);
      if (!s) { return; }
      var d = Math.hypot(sx(s.x) - px, sy(s.y) - py);
      if (d < bestD) { bestD = d; best = { kind: "platform", k: k }; }
    });
    data.emitters.forEach(function (e, k) {
      var x = lerp(e.x, w.i, w.f), y = lerp(e.y, w.i, w.f), d;
      if (x !== null && (d = Math.hypot(sx(x) - px, sy(y) - py)) < bestD) { bestD = d; best = { kind: "emitter", k: k }; }
      var ex = e.est.x[w.i], ey = e.est.y[w.i];
      if (ex !== null && (d = Math.hypot(sx(ex) - px, sy(ey) - py)) < bestD) { bestD = d; best = { kind: "emitter", k: k }; }
    });
    if (best) { return best; }
    var x0 = wx(px), y0 = wy(py);
    for (var k = 0; k < data.zones.length; k++) {
      var z = data.zones[k];
      var inZone = z.circles.some(function (c) { return Math.hypot(x0 - c[0], y0 - c[1]) <= c[2]; }) ||
        z.polygons.some(function (p) { return insidePolygon(x0, y0, p); });
      if (inZone) { return { kind: "zone", k: k }; }
    }
    return null;
  }

  function fmtPos(x, y) {
    var text = "x " + (x / 1000).toFixed(3) + " km, y " + (y / 1000).toFixed(3) + " km";
    if (ORIGIN) {
      var g = toGeoApprox(x, y);
      text += "\n\u2248 " + fmtDeg(g[0], 0.0001, "N", "S") + ", " + fmtDeg(g[1], 0.0001, "E", "W");
    }
    return text;
  }

  function inspectText() {
    if (!selected) { return PLATFORMS.length ? "click a UAV, a platform, an emitter or a zone" : "click a UAV, an emitter or a zone"; }
    if (selected.kind === "platform") { return PLATFORMS[selected.k] ? platformText(PLATFORMS[selected.k]) : "no such platform"; }
    var w = where(current), i = w.i, lines = [];
    if (selected.kind === "uav") {
      var u = data.uavs[selected.k], s = uavState(u, current);
      lines.push("UAV " + u.id);
      if (!s) { lines.push("no sample at this time"); return lines.join("\n"); }
      lines.push(fmtPos(s.x, s.y));
      lines.push("heading " + (s.heading / DEG).toFixed(1) + "\u00b0 (from east, anticlockwise)");
      lines.push("assigned: " + (s.assigned === null ? "none" : "E" + s.assigned));
      var j = u.command ? commandAt(u.command, current) : -1;
      if (j >= 0) { lines.push("status: " + data.meta.statuses[u.command.status[j]]); }
    } else if (selected.kind === "emitter") {
      var e = data.emitters[selected.k], x = lerp(e.x, i, w.f), y = lerp(e.y, i, w.f);
      lines.push("emitter E" + e.id);
      if (x !== null) { lines.push("truth: " + fmtPos(x, y)); }
      if (e.est.x[i] !== null) {
        lines.push("estimate: " + fmtPos(e.est.x[i], e.est.y[i]));
        if (x !== null) { lines.push("error " + fmtMetres(Math.hypot(e.est.x[i] - x, e.est.y[i] - y))); }
        if (e.est.pxx[i] !== null) {
          var ax = ellipseAxes(e.est.pxx[i], e.est.pxy[i], e.est.pyy[i]);
          lines.push("95 % ellipse " + fmtMetres(2 * ax.a) + " \u00d7 " + fmtMetres(2 * ax.b) + " (true size)");
        }
      } else { lines.push("no track at this time"); }
      var ttl = e.time_to_localize_s;
      lines.push("time to localize: " + (ttl === null || ttl === undefined ? "not localized" : ttl.toFixed(1) + " s"));
    } else {
      var z = data.zones[selected.k];
      lines.push("no-fly zone " + z.name);
      z.circles.forEach(function (c) { lines.push("circle r " + fmtMetres(c[2]) + " at " + fmtPos(c[0], c[1])); });
      z.polygons.forEach(function (p) { lines.push("polygon of " + p.length + " vertices"); });
    }
    return lines.join("\n");
  }

  // index of a UAV's last command at or before t (-1: none yet); its ticks are increasing
  function commandAt(c, t) { return tickAt(c, t); }

  // the inspector's text of a platform: its row shown (the latest at or before the time)
  function platformText(p) {
    var s = platformState(p, current), lines = [KIND_NAMES[p.kind] + " " + p.id];
    if (!s) { lines.push("no row at this time"); return lines.join("\n"); }
    lines.push("row of t = " + s.t.toFixed(1) + " s");
    lines.push(fmtPos(s.x, s.y));
    lines.push("heading " + (s.heading === null ? "\u2013" : (Math.atan2(Math.sin(s.heading), Math.cos(s.heading)) / DEG).toFixed(1) + "\u00b0") +
               " (from east, anticlockwise), speed " + fmtNum(s.speed, " m/s"));
    if (p.jamming) { lines.push("jamming: " + (s.jamming ? "radiating" : "silent")); }
    if (p.kind === 2) {
      var j = s.j;
      lines.push("phase: " + (PHASES[p.phase[j]] || String(p.phase[j])));
      lines.push("exposure " + fmtNum(p.exposure[j]) + ", hazard " + fmtNum(p.hazard[j], " /s"));
      lines.push("J/S " + (p.js_db[j] === null ? "-\u221e dB (no jamming)" : fmtNum(p.js_db[j], " dB")));
      lines.push(p.threat_range[j] === null ? "no threat track" : "threat estimate at " + fmtMetres(p.threat_range[j]));
    }
    if (p.in_zone && p.in_zone[s.j]) { lines.push("inside a no-fly zone"); }
    return lines.join("\n");
  }

  function fmtNum(v, unit) { return v === null || v === undefined ? "\u2013" : String(v) + (unit || ""); }

  function telemetryText() {
    if (!selected || selected.kind !== "uav") { return "click a UAV to follow its commands"; }
    var u = data.uavs[selected.k];
    if (!data.meta.commands || !u.command) { return "UAV " + u.id + ": this run recorded no commands.parquet"; }
    var c = u.command, i = commandAt(c, current);
    if (i < 0) { return "UAV " + u.id + ": no command yet"; }
    var lines = ["UAV " + u.id + ", command of the tick at t = " + c.t[i].toFixed(1) + " s"];
    lines.push("heading " + (c.heading[i] / DEG).toFixed(1) + "\u00b0, speed " + fmtNum(c.speed[i], " m/s"));
    lines.push("accel " + fmtNum(c.accel[i], " m/s\u00b2") + ", option " + fmtNum(c.choice[i]) + ", " + data.meta.statuses[c.status[i]]);
    if (c.idle[i]) {
      lines.push("idle: no leg, nothing in range (kept its heading)");
    } else {
      lines.push("cost " + fmtNum(c.cost[i]) + " = C_E " + fmtNum(c.C_E[i]) + " + C_d " + fmtNum(c.C_d[i]) +
                 " + C_v " + fmtNum(c.C_v[i]) + " + C_R " + fmtNum(c.C_R[i]));
    }
    return lines.join("\n");
  }

  function select(sel) {
    selected = sel;
    redraw();
  }

  function buildHeader() {
    var m = data.meta;
    document.getElementById("title").textContent = "hmpc replay: " + (m.scenario || "run");
    var parts = [];
    if (m.controller) { parts.push(m.controller + " controller"); }
    if (m.planner) { parts.push(m.planner + " planner"); }
    if (m.dynamics) { parts.push(m.dynamics + " UAVs"); }
    if (m.seed !== null && m.seed !== undefined) { parts.push("seed " + m.seed); }
    if (m.nfz_intrusions !== null && m.nfz_intrusions !== undefined) { parts.push(m.nfz_intrusions + " zone intrusions"); }
    if (m.interrupted) { parts.push("interrupted"); }
    if (N < m.steps_recorded) { parts.push(N + " of " + m.steps_recorded + " samples shown"); }
    document.getElementById("subtitle").textContent = (m.description ? m.description + " | " : "") + parts.join(", ");
  }

  function mmss(t) {
    var s = Math.max(0, Math.round(t));
    return Math.floor(s / 60) + ":" + String(s % 60).padStart(2, "0");
  }

  var inspectBody = document.getElementById("inspect-body");
  var telemetryBody = document.getElementById("telemetry-body");

  function redraw() {
    drawMap();
    drawErrors();
    inspectBody.textContent = inspectText();
    telemetryBody.textContent = telemetryText();
    var w = where(current);
    liveRows.forEach(function (r) { r[0].textContent = r[1] + r[2](w); });
    clock.textContent = "t = " + current.toFixed(1) + " s (" + mmss(current) + " of " + mmss(t1) + ")";
  }

  function setTime(t) {
    t = Number(t);
    if (!isFinite(t)) { return current; }
    current = Math.min(Math.max(t, t0), t1);
    if (Number(slider.value) !== current) { slider.value = String(current); }
    redraw();
    return current;
  }

  function setPlaying(on) {
    playing = on && N > 1;
    playButton.innerHTML = playing ? "&#10074;&#10074; pause" : "&#9654; play";
    lastFrame = null;
    if (playing) {
      if (current >= t1) { setTime(t0); }
      window.requestAnimationFrame(frame);
    }
  }

  function frame(now) {
    if (!playing) { return; }
    if (lastFrame !== null) {
      var next = current + (now - lastFrame) / 1000 * Number(speedSelect.value);
      setTime(next);
      if (next >= t1) { setPlaying(false); return; }
    }
    lastFrame = now;
    window.requestAnimationFrame(frame);
  }

  slider.min = String(t0);
  slider.max = String(t1 > t0 ? t1 : t0 + 1);
  slider.value = String(t0);
  slider.addEventListener("input", function () { setTime(Number(slider.value)); });
  playButton.addEventListener("click", function () { setPlaying(!playing); });
  document.addEventListener("keydown", function (ev) {
    if (ev.key === " " && ev.target.tagName !== "BUTTON" && ev.target.tagName !== "SELECT") {
      ev.preventDefault(); setPlaying(!playing);
    }
  });
  errCanvas.addEventListener("click", function (ev) {
    if (!errLayout) { return; }
    var r = errCanvas.getBoundingClientRect();
    var f = (ev.clientX - r.left - errLayout.m.l) / errLayout.pw;
    setTime(t0 + Math.min(Math.max(f, 0), 1) * (t1 - t0));
  });

  // zoom (wheel, about the cursor), pan (drag), whole run (double-click)
  var drag = null;
  mapCanvas.addEventListener("wheel", function (ev) {
    ev.preventDefault();
    var r = mapCanvas.getBoundingClientRect();
    var mx = ev.clientX - r.left, my = ev.clientY - r.top;
    var x = wx(mx), y = wy(my);
    view.scale *= Math.exp(-ev.deltaY * 0.0015);
    view.cx = x - (mx - mapSize.w / 2) / view.scale;
    view.cy = y + (my - mapSize.h / 2) / view.scale;
    drawMap();
  }, { passive: false });
  mapCanvas.addEventListener("mousedown", function (ev) {
    drag = { x: ev.clientX, y: ev.clientY, x0: ev.clientX, y0: ev.clientY, moved: false };
  });
  window.addEventListener("mouseup", function (ev) {
    if (drag && !drag.moved && ev.target === mapCanvas) {  // a click, not a drag: inspect
      var r = mapCanvas.getBoundingClientRect();
      select(hitTest(ev.clientX - r.left, ev.clientY - r.top));
    }
    drag = null;
  });
  window.addEventListener("mousemove", function (ev) {
    if (!drag) { return; }
    if (Math.hypot(ev.clientX - drag.x0, ev.clientY - drag.y0) > 3) { drag.moved = true; }
    if (!drag.moved) { return; }
    view.cx -= (ev.clientX - drag.x) / view.scale;
    view.cy += (ev.clientY - drag.y) / view.scale;
    drag.x = ev.clientX; drag.y = ev.clientY;
    drawMap();
  });
  Object.keys(layerBox).forEach(function (key) { layerBox[key].addEventListener("change", redraw); });
  mapCanvas.addEventListener("dblclick", function () { resetView(); drawMap(); });
  window.addEventListener("resize", function () { view.fitted = false; redraw(); });

  buildHeader();
  buildLegend();
  redraw();

  // A small API for scripts and tests: times in s, positions in m.
  window.hmpcReplay = {
    ready: true,
    t0: t0,
    t1: t1,
    steps: N,
    setTime: setTime,
    time: function () { return current; },
    play: function () { setPlaying(true); },
    pause: function () { setPlaying(false); },
    playing: function () { return playing; },
    // each platform of a mixed team at the current time: [id, kind, x, y] (m; null: no row yet)
    platformPositions: function () {
      return PLATFORMS.map(function (p) {
        var s = platformState(p, current);
        return s ? [p.id, p.kind, s.x, s.y] : [p.id, p.kind, null, null];
      });
    },
    uavPositions: function () {
      return data.uavs.map(function (u) {
        var s = uavState(u, current);
        return s ? [u.id, s.x, s.y] : [u.id, null, null];
      });
    },
    // page (CSS pixel) coordinates of a world point on the map
    toPage: function (x, y) {
      var r = mapCanvas.getBoundingClientRect();
      return [r.left + sx(x), r.top + sy(y)];
    },
    // what the last frame drew: rays [[uav, emitter, t, bearing]], plan [[uav, vertices,
    // target]], ranges (circles), ellipses [{id, a_m, b_m, a_px, b_px, enlarged}],
    // graticule {lat: [deg], lon: [deg]}, scale {metres, pixels}; a mixed team's platforms
    // [{id, kind, t (its row's), x, y (m), px, py (map canvas px), jamming}], lethal {x, y,
    // r_m, r_px, cx_px, cy_px} (null: none) and looks [[platform, kind, t, bearing]]
    drawn: function () { return JSON.parse(JSON.stringify(drawn)); },
    view: function () { return { cx: view.cx, cy: view.cy, scale: view.scale }; },
    zoom: function (factor) { view.scale *= factor; redraw(); },
    setLayer: function (name, on) { layerBox[name].checked = !!on; redraw(); },
    selected: function () { return selected ? { kind: selected.kind, k: selected.k } : null; },
    select: function (kind, k) { select(kind === null ? null : { kind: kind, k: k }); },
    inspectText: function () { return inspectBody.textContent; },
    telemetryText: function () { return telemetryBody.textContent; },
    toLocal: function (lat, lon) { return ORIGIN ? toLocal(lat, lon) : null; }
  };
})();
