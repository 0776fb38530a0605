// robocal pick — the page. Plain JS, no build step, no external resources.
// Pixels: u right, v down, (0, 0) the centre of the top-left pixel (OpenCV's convention), so
// screen x = ox + (u + 0.5) * scale, where (ox, oy) is the image's top-left corner on screen.
"use strict";
(() => {
  const $ = (sel) => document.querySelector(sel);
  const COLORS = { ok: "#3ecf6e", uncertain: "#f5b942", lost: "#ff5a5a", manual: "#4da3ff", none: "#3a3f4b" };
  const TOOLS = ["stick", "axes", "points", "marker", "start"];
  const HELP = {
    stick: "Stick: click end A, then end B (a third click moves the nearer end); type the length in mm.",
    axes: "Axes: click the origin O, then a point on the first axis; type O's plane coordinates and the second axis' direction.",
    points: "Reference points: click each mark (≥ 4), then type its plane coordinates in mm.",
    marker: "Marker: click the marker centre on this frame — the view advances; N jumps to the next uncertain/lost frame.",
    start: "Track start: click the marker where tracking should start, then Run autotracker (T).",
  };

  const S = {
    info: null,
    picks: null,
    start: null,
    track: new Map(), // frame -> {u, v, score, status}
    frame: 0,
    shown: -1, // frame whose image is on screen
    img: null,
    tool: "stick",
    view: { scale: 1, ox: 0, oy: 0 },
    cursor: null, // image px
    dirty: false,
    pending: 0,
    busy: 0, // clicks waiting for their snapped point
  };
  const canvas = $("#view");
  const ctx = canvas.getContext("2d");
  const timeline = $("#timeline");
  const tctx = timeline.getContext("2d");
  const imageCache = new Map();

  // ------------------------------------------------------------------ server calls (serialised)
  let queue = Promise.resolve();
  function call(path, body) {
    S.pending += 1;
    const run = async () => {
      const opts = body === undefined
        ? { cache: "no-store" }
        : { method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify(body) };
      const r = await fetch(path, opts);
      const data = await r.json().catch(() => ({ error: r.statusText }));
      if (!r.ok) throw new Error(data.error || `${r.status} ${r.statusText}`);
      return data;
    };
    const p = queue.then(run, run);
    queue = p.catch(() => {}).finally(() => { S.pending -= 1; });
    return p;
  }
  function message(text, kind = "") {
    const el = $("#message");
    el.textContent = text;
    el.className = kind;
  }
  function fail(err) { message(err.message || String(err), "error"); }

  // ------------------------------------------------------------------ view geometry
  function toScreen(u, v) { return [S.view.ox + (u + 0.5) * S.view.scale, S.view.oy + (v + 0.5) * S.view.scale]; }
  function toImage(x, y) { return [(x - S.view.ox) / S.view.scale - 0.5, (y - S.view.oy) / S.view.scale - 0.5]; }
  function fit() {
    if (!S.info) return;
    const w = canvas.clientWidth, h = canvas.clientHeight;
    const s = Math.min(w / S.info.width, h / S.info.height) * 0.98;
    S.view = { scale: s, ox: (w - S.info.width * s) / 2, oy: (h - S.info.height * s) / 2 };
    draw();
  }
  function zoomAt(x, y, factor) {
    const s = Math.min(64, Math.max(0.05, S.view.scale * factor));
    const f = s / S.view.scale;
    S.view = { scale: s, ox: x - (x - S.view.ox) * f, oy: y - (y - S.view.oy) * f };
    draw();
  }
  function resize() {
    const dpr = window.devicePixelRatio || 1;
    for (const c of [canvas, timeline]) {
      c.width = Math.max(1, Math.round(c.clientWidth * dpr));
      c.height = Math.max(1, Math.round(c.clientHeight * dpr));
    }
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    tctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    draw();
    drawTimeline();
  }

  // ------------------------------------------------------------------ drawing
  function crosshair(u, v, color, label, size = 9) {
    const [x, y] = toScreen(u, v);
    ctx.strokeStyle = "rgba(0,0,0,.6)";
    ctx.lineWidth = 3;
    const seg = (x0, y0, x1, y1) => { ctx.beginPath(); ctx.moveTo(x0, y0); ctx.lineTo(x1, y1); ctx.stroke(); };
    const gap = 3;
    for (const [w, c] of [[3, "rgba(0,0,0,.6)"], [1.25, color]]) {
      ctx.lineWidth = w;
      ctx.strokeStyle = c;
      seg(x - size, y, x - gap, y); seg(x + gap, y, x + size, y);
      seg(x, y - size, x, y - gap); seg(x, y + gap, x, y + size);
    }
    if (label) text(label, x + size + 2, y - size - 2, color);
  }
  function text(str, x, y, color) {
    ctx.font = "600 12px system-ui, sans-serif";
    ctx.lineWidth = 3;
    ctx.strokeStyle = "rgba(0,0,0,.75)";
    ctx.strokeText(str, x, y);
    ctx.fillStyle = color;
    ctx.fillText(str, x, y);
  }
  function line(a, b, color, width = 1.5, dash = []) {
    const [x0, y0] = toScreen(a[0], a[1]);
    const [x1, y1] = toScreen(b[0], b[1]);
    ctx.setLineDash(dash);
    ctx.lineWidth = width + 2;
    ctx.strokeStyle = "rgba(0,0,0,.5)";
    ctx.beginPath(); ctx.moveTo(x0, y0); ctx.lineTo(x1, y1); ctx.stroke();
    ctx.lineWidth = width;
    ctx.strokeStyle = color;
    ctx.beginPath(); ctx.moveTo(x0, y0); ctx.lineTo(x1, y1); ctx.stroke();
    ctx.setLineDash([]);
  }
  function arrow(a, b, color, label) {
    line(a, b, color, 2);
    const [x0, y0] = toScreen(a[0], a[1]);
    const [x1, y1] = toScreen(b[0], b[1]);
    const ang = Math.atan2(y1 - y0, x1 - x0);
    ctx.fillStyle = color;
    ctx.beginPath();
    ctx.moveTo(x1, y1);
    ctx.lineTo(x1 - 10 * Math.cos(ang - 0.4), y1 - 10 * Math.sin(ang - 0.4));
    ctx.lineTo(x1 - 10 * Math.cos(ang + 0.4), y1 - 10 * Math.sin(ang + 0.4));
    ctx.closePath();
    ctx.fill();
    text(label, x1 + 6, y1 + 4, color);
  }
  function axisNames() { return S.picks && S.picks.plane === "yz" ? ["y", "z"] : ["x", "z"]; }

  function draw() {
    const w = canvas.clientWidth, h = canvas.clientHeight;
    ctx.clearRect(0, 0, w, h);
    if (!S.info) return;
    const { scale, ox, oy } = S.view;
    if (S.img) {
      ctx.imageSmoothingEnabled = scale < 2;
      ctx.drawImage(S.img, ox, oy, S.info.width * scale, S.info.height * scale);
    }
    const p = S.picks;
    if (!p) return;
    const active = (tool) => S.tool === tool;
    // the set-up that is not saved (the other method's) is drawn faint
    const faint = (on) => { ctx.globalAlpha = on ? 0.35 : 1; };
    faint(p.method !== "stick" && !active("stick") && !active("axes"));
    // stick
    const stickColor = "#ff9f43";
    if (p.stick_a && p.stick_b) line(p.stick_a, p.stick_b, stickColor, active("stick") ? 2 : 1.25);
    if (p.stick_a) crosshair(p.stick_a[0], p.stick_a[1], stickColor, "A");
    if (p.stick_b) crosshair(p.stick_b[0], p.stick_b[1], stickColor, "B");
    // axes
    const axColor = "#ff6bd6";
    const [n1, n2] = axisNames();
    if (p.origin) {
      crosshair(p.origin[0], p.origin[1], axColor, "O");
      if (p.axis_point) {
        const d = [p.axis_point[0] - p.origin[0], p.axis_point[1] - p.origin[1]];
        arrow(p.origin, p.axis_point, axColor, n1);
        // as robocal.measure.plane: the perpendicular of the first axis pointing second_axis
        let perp = [d[1], -d[0]];
        const comp = { up: -perp[1], down: perp[1], left: -perp[0], right: perp[0] }[p.second_axis];
        if (comp < 0) perp = [-perp[0], -perp[1]];
        arrow(p.origin, [p.origin[0] + perp[0], p.origin[1] + perp[1]], axColor, n2);
        crosshair(p.axis_point[0], p.axis_point[1], axColor, "");
      }
    }
    // reference points (check points for the stick method)
    faint(p.method !== "homography" && !active("points"));
    p.points.forEach((pt, i) => {
      const lab = pt.plane ? `${i + 1} (${fmt(pt.plane[0], 1)}, ${fmt(pt.plane[1], 1)})` : `${i + 1} ?`;
      crosshair(pt.uv[0], pt.uv[1], "#22d3ee", lab);
    });
    faint(false);
    // track: path, then this frame's point
    if (S.track.size) {
      ctx.lineWidth = 1;
      ctx.strokeStyle = "rgba(77,163,255,.45)";
      ctx.beginPath();
      let first = true;
      for (const [, r] of [...S.track.entries()].sort((a, b) => a[0] - b[0])) {
        if (r.u === null) { first = true; continue; }
        const [x, y] = toScreen(r.u, r.v);
        if (first) ctx.moveTo(x, y); else ctx.lineTo(x, y);
        first = false;
      }
      ctx.stroke();
      for (const [f, r] of S.track) {
        if (r.u === null || Math.abs(f - S.frame) > 30 || f === S.frame) continue;
        const [x, y] = toScreen(r.u, r.v);
        ctx.fillStyle = COLORS[r.status];
        ctx.globalAlpha = 0.55;
        ctx.beginPath(); ctx.arc(x, y, 2, 0, 2 * Math.PI); ctx.fill();
        ctx.globalAlpha = 1;
      }
      const r = S.track.get(S.frame);
      if (r && r.u !== null) crosshair(r.u, r.v, COLORS[r.status], r.status, 12);
    }
    // autotracker start
    if (S.start) {
      const [x, y] = toScreen(S.start.uv[0], S.start.uv[1]);
      const on = S.start.frame === S.frame;
      ctx.setLineDash(on ? [] : [4, 4]);
      ctx.lineWidth = on ? 2 : 1;
      ctx.strokeStyle = "#a3e635";
      ctx.beginPath(); ctx.arc(x, y, S.start.radius * scale, 0, 2 * Math.PI); ctx.stroke();
      ctx.setLineDash([]);
      if (on) crosshair(S.start.uv[0], S.start.uv[1], "#a3e635", "start");
    }
    if (S.shown !== S.frame) text("loading…", 12, 20, "#e6e8ec");
  }

  function drawTimeline() {
    const w = timeline.clientWidth, h = timeline.clientHeight;
    tctx.clearRect(0, 0, w, h);
    if (!S.info) return;
    const n = S.info.n_frames;
    tctx.fillStyle = COLORS.none;
    tctx.fillRect(0, 0, w, h);
    const rank = { ok: 1, manual: 2, uncertain: 3, lost: 4 };
    const cols = Math.max(1, Math.floor(w));
    const best = new Array(cols).fill(null);
    for (const [f, r] of S.track) {
      const c = Math.min(cols - 1, Math.floor((f / n) * cols));
      if (!best[c] || rank[r.status] > rank[best[c]]) best[c] = r.status;
    }
    const cw = Math.max(1, w / n);
    for (const [f, r] of S.track) {
      const c = Math.min(cols - 1, Math.floor((f / n) * cols));
      if (best[c] !== r.status) continue;
      tctx.fillStyle = COLORS[r.status];
      tctx.fillRect((f / n) * w, 0, cw, h);
    }
    tctx.fillStyle = "#ffffff";
    tctx.fillRect((S.frame / n) * w, 0, Math.max(2, cw), h);
  }

  // ------------------------------------------------------------------ panel and status
  function fmt(x, digits = 1) { return x === null || x === undefined ? "–" : Number(x).toFixed(digits); }
  function dist(a, b) { return Math.hypot(a[0] - b[0], a[1] - b[1]); }

  function updateStatus() {
    if (!S.info) return;
    const t = S.info.times[S.frame];
    $("#st-frame").textContent = `frame ${S.frame} / ${S.info.n_frames - 1}`;
    $("#st-time").textContent = `t ${t.toFixed(3)} s`;
    $("#st-cursor").textContent = S.cursor ? `cursor (${fmt(S.cursor[0])}, ${fmt(S.cursor[1])}) px` : "cursor –";
    $("#st-zoom").textContent = `zoom ${Math.round(S.view.scale * 100)} %`;
    const r = S.track.get(S.frame);
    $("#st-point").textContent = r ? (r.u === null ? "marker: lost" : `marker (${fmt(r.u, 2)}, ${fmt(r.v, 2)}) ${r.status}`) : "";
    $("#st-help").textContent = HELP[S.tool];
  }

  function updatePanel() {
    const p = S.picks;
    if (!p) return;
    const [n1, n2] = axisNames();
    $("#plane").value = p.plane;
    $("#method").value = p.method;
    setIfIdle($("#stick-length"), p.stick_length ?? "");
    setIfIdle($("#origin-c1"), p.origin_plane[0]);
    setIfIdle($("#origin-c2"), p.origin_plane[1]);
    $("#second-axis").value = p.second_axis;
    $("#origin-c1-label").textContent = `Origin ${n1} (mm)`;
    $("#origin-c2-label").textContent = `Origin ${n2} (mm)`;
    $("#second-axis-label").textContent = `${n2} points`;
    $("#pt-c1-head").textContent = `${n1} (mm)`;
    $("#pt-c2-head").textContent = `${n2} (mm)`;
    const ab = p.stick_a && p.stick_b ? dist(p.stick_a, p.stick_b) : null;
    $("#stick-readout").textContent =
      `A ${p.stick_a ? `(${fmt(p.stick_a[0])}, ${fmt(p.stick_a[1])})` : "–"}  B ${p.stick_b ? `(${fmt(p.stick_b[0])}, ${fmt(p.stick_b[1])})` : "–"}` +
      (ab ? `\n|AB| ${ab.toFixed(2)} px` + (p.stick_length ? ` · ${(p.stick_length / ab).toFixed(4)} mm/px` : "") : "");
    $("#axes-readout").textContent =
      `O ${p.origin ? `(${fmt(p.origin[0])}, ${fmt(p.origin[1])})` : "–"}  ${n1}-axis ${p.axis_point ? `(${fmt(p.axis_point[0])}, ${fmt(p.axis_point[1])})` : "–"}`;
    $("#start-readout").textContent = S.start
      ? `frame ${S.start.frame} at (${fmt(S.start.uv[0])}, ${fmt(S.start.uv[1])}) px` : "not set";
    if (S.start && document.activeElement !== $("#start-radius")) $("#start-radius").value = S.start.radius;
    if (S.start) $("#start-mode").value = S.start.mode;
    renderPoints();
    // completeness marks on the tool buttons
    const done = {
      stick: !!(p.stick_a && p.stick_b && p.stick_length),
      axes: !!(p.origin && p.axis_point),
      points: p.points.filter((q) => q.plane).length >= 4,
      marker: [...S.track.values()].some((r) => r.status === "manual"),
      start: !!S.start,
    };
    document.querySelectorAll("button.tool").forEach((b) => {
      b.classList.toggle("active", b.dataset.tool === S.tool);
      b.classList.toggle("done", done[b.dataset.tool]);
    });
    document.querySelectorAll("[data-panel]").forEach((el) => el.classList.toggle("active", el.dataset.panel === S.tool));
    const ready = p.method === "stick" ? done.stick && done.axes : done.points;
    $("#calib-summary").textContent = ready
      ? `${p.method} calibration complete — ready to save`
      : (p.method === "stick" ? "needs: stick ends + length (1), origin + axis point (2)" : "needs ≥ 4 reference points with coordinates (3)");
    const counts = { ok: 0, uncertain: 0, lost: 0, manual: 0 };
    for (const r of S.track.values()) counts[r.status] += 1;
    $("#track-counts").textContent = `track: ${counts.manual} manual · ${counts.ok} ok · ${counts.uncertain} uncertain · ${counts.lost} lost`;
  }
  function setIfIdle(input, value) { if (document.activeElement !== input) input.value = value; }

  let pointsKey = "";
  function renderPoints() {
    // rebuild the rows only when points are added, moved or removed: typed values survive
    const body = $("#points-table tbody");
    const key = JSON.stringify(S.picks.points.map((pt) => pt.uv));
    if (key === pointsKey) {
      S.picks.points.forEach((pt, i) => {
        for (const k of [0, 1]) {
          const inp = $(`#pt-${i}-${k}`);
          if (inp && pt.plane && document.activeElement !== inp) inp.value = pt.plane[k];
        }
      });
      return;
    }
    pointsKey = key;
    body.textContent = "";
    S.picks.points.forEach((pt, i) => {
      const tr = document.createElement("tr");
      const cell = (el) => { const td = document.createElement("td"); if (typeof el === "string") td.textContent = el; else td.append(el); tr.append(td); };
      cell(String(i + 1));
      cell(`${fmt(pt.uv[0])}, ${fmt(pt.uv[1])}`);
      for (const k of [0, 1]) {
        const inp = document.createElement("input");
        inp.type = "number"; inp.step = "any"; inp.id = `pt-${i}-${k}`;
        inp.value = pt.plane ? pt.plane[k] : "";
        inp.addEventListener("change", () => editPointCoords(i));
        cell(inp);
      }
      const del = document.createElement("button");
      del.type = "button"; del.textContent = "×"; del.title = "delete this point";
      del.addEventListener("click", () => { S.picks.points.splice(i, 1); sendPicks(); });
      cell(del);
      body.append(tr);
    });
  }
  function editPointCoords(i) {
    const a = $(`#pt-${i}-0`).value, b = $(`#pt-${i}-1`).value;
    S.picks.points[i].plane = a !== "" && b !== "" ? [Number(a), Number(b)] : null;
    sendPicks();
  }

  function refresh() { draw(); drawTimeline(); updatePanel(); updateStatus(); }

  // ------------------------------------------------------------------ state sync
  function applyState(st) {
    S.picks = st.picks;
    S.start = st.start;
    S.track = new Map(st.track.map(([f, u, v, score, status]) => [f, { u, v, score, status }]));
    refresh();
  }
  async function loadState() { applyState(await call("api/state")); }
  function sendPicks() {
    S.dirty = true;
    refresh();
    return call("api/picks", S.picks).catch(async (e) => { fail(e); await loadState(); });
  }

  // ------------------------------------------------------------------ frames
  function frameImage(n) {
    let img = imageCache.get(n);
    if (!img) {
      img = new Image();
      img.decoding = "async";
      img.src = `frame/${n}.jpg`;
      imageCache.set(n, img);
      if (imageCache.size > 40) imageCache.delete(imageCache.keys().next().value);
    }
    return img;
  }
  function goto(n) {
    if (!S.info) return;
    n = Math.max(0, Math.min(S.info.n_frames - 1, Math.round(n)));
    S.frame = n;
    $("#slider").value = n;
    const img = frameImage(n);
    const show = () => { if (S.frame === n) { S.img = img; S.shown = n; draw(); updateStatus(); } };
    if (img.complete && img.naturalWidth) show();
    else {
      img.addEventListener("load", show, { once: true });
      img.addEventListener("error", () => { if (S.frame === n) message(`could not load frame ${n}`, "error"); }, { once: true });
    }
    for (const k of [1, 2]) if (n + k < S.info.n_frames) frameImage(n + k);
    draw(); drawTimeline(); updateStatus();
  }
  function nextFlagged(dir) {
    const flagged = [...S.track.entries()].filter(([, r]) => r.status === "uncertain" || r.status === "lost").map(([f]) => f).sort((a, b) => a - b);
    const target = dir > 0 ? flagged.find((f) => f > S.frame) : flagged.reverse().find((f) => f < S.frame);
    if (target === undefined) message(dir > 0 ? "no uncertain or lost frame after this one" : "no uncertain or lost frame before this one");
    else goto(target);
  }

  // ------------------------------------------------------------------ picking
  // snapping: the server centres a click on the point-symmetric marker under it, on the frame's
  // decoded grey image; nothing symmetric near keeps the click (and says so)
  const SNAP_TOOLS = new Set(["stick", "axes", "points", "marker", "start"]);
  function snapOn() { return $("#snap").checked; }
  function snapRadius() {
    const r = Number($("#snap-radius").value);
    return $("#snap-radius").value !== "" && r >= 2 && r <= 50 ? r : null;
  }
  async function snapClick(frame, uv) {
    const radius = snapRadius();
    if (radius === null) throw new Error(`expected a snap radius of 2–50 px, got "${$("#snap-radius").value}"`);
    const r = await call("api/snap", { frame, uv, radius });
    if (r.snapped) message(`snapped to the marker centre (${fmt(r.uv[0], 2)}, ${fmt(r.uv[1], 2)}) px — moved ${r.shift.toFixed(2)} px, symmetry ${r.score.toFixed(2)}`, "ok");
    else { message(r.message, "warn"); $("#message").title = r.reason; }
    return r.uv;
  }
  function setSnap(on) {
    $("#snap").checked = on;
    $("#snap-card").classList.toggle("off", !on);
    message(on ? "snapping clicks to the marker centre" : "snapping off: clicks are kept as clicked");
  }

  function nearerOf(p, a, b) { return dist(p, a) <= dist(p, b) ? 0 : 1; }
  async function pick(uv) {
    const inside = uv[0] >= -0.5 && uv[1] >= -0.5 && uv[0] <= S.info.width - 0.5 && uv[1] <= S.info.height - 0.5;
    if (!inside) { message("click inside the image", "error"); return; }
    const r2 = [Math.round(uv[0] * 100) / 100, Math.round(uv[1] * 100) / 100];
    const tool = S.tool, frame = S.frame;
    const snapping = snapOn() && SNAP_TOOLS.has(tool);
    if ((snapping || tool === "marker") && S.shown !== frame) { message("wait for the frame to load", "error"); return; }
    $("#message").title = "";
    S.busy += 1;
    try {
      const where = snapping ? snapClick(frame, r2) : Promise.resolve(r2);
      if (tool === "marker") advanceFrom(frame); // step on at once; the point lands when snapped
      let at;
      try { at = await where; } catch (e) { fail(e); return; } // the click is not used
      applyPick(tool, frame, at);
    } finally { S.busy -= 1; }
  }
  function advanceFrom(frame) {
    const advance = $("#advance").value;
    if (advance === "next" && frame < S.info.n_frames - 1) goto(frame + Math.max(1, Number($("#advance-step").value) || 1));
    else if (advance === "flagged") nextFlagged(1);
  }
  function applyPick(tool, frame, at) {
    const p = S.picks;
    switch (tool) {
      case "stick":
        if (!p.stick_a) p.stick_a = at;
        else if (!p.stick_b) p.stick_b = at;
        else if (nearerOf(at, p.stick_a, p.stick_b) === 0) p.stick_a = at; else p.stick_b = at;
        sendPicks();
        if (p.stick_a && p.stick_b && !p.stick_length) $("#stick-length").focus();
        break;
      case "axes":
        if (!p.origin) p.origin = at;
        else if (!p.axis_point) p.axis_point = at;
        else if (nearerOf(at, p.origin, p.axis_point) === 0) p.origin = at; else p.axis_point = at;
        sendPicks();
        break;
      case "points":
        p.points.push({ uv: at, plane: null, name: null });
        sendPicks();
        $(`#pt-${p.points.length - 1}-0`).focus(); // type its plane coordinates next
        break;
      case "marker":
        S.track.set(frame, { u: at[0], v: at[1], score: null, status: "manual" });
        S.dirty = true;
        call("api/marker", { frame, uv: at }).catch(async (e) => { fail(e); await loadState(); });
        refresh();
        break;
      case "start": {
        const start = { frame, uv: at, radius: Number($("#start-radius").value) || 10, mode: $("#start-mode").value };
        S.start = start;
        S.dirty = true;
        call("api/start", start).catch(async (e) => { fail(e); await loadState(); });
        refresh();
        break;
      }
    }
  }
  function deleteMarker() {
    if (!S.track.has(S.frame)) return;
    S.track.delete(S.frame);
    S.dirty = true;
    call("api/marker", { frame: S.frame, uv: null }).catch(async (e) => { fail(e); await loadState(); });
    refresh();
  }
  function setTool(tool) { S.tool = tool; refresh(); }

  // ------------------------------------------------------------------ autotracker, save, load
  async function runTracker() {
    if (!S.start) { message("set the start point first (tool 5)", "error"); setTool("start"); return; }
    // with snapping on, the track's constant offset from the marker centre is removed afterwards
    const radius = snapRadius();
    if (snapOn() && radius === null) { message(`expected a snap radius of 2–50 px, got "${$("#snap-radius").value}"`, "error"); return; }
    const run = snapOn() ? { snap_radius: radius } : {};
    const bar = $("#track-progress"), label = $("#track-progress-text");
    try {
      await call("api/track", run);
      bar.hidden = false;
      $("#run-track").disabled = true;
      message("autotracker running…");
      for (;;) {
        const st = await call("api/progress");
        bar.max = Math.max(1, st.total);
        bar.value = st.done;
        label.textContent = `${st.done} / ${st.total}`;
        if (st.running && st.message) message(st.message);
        if (!st.running) {
          S.dirty = true;
          await loadState();
          if (st.error) message(st.error, "error"); else message(st.message, "ok");
          break;
        }
        await new Promise((r) => setTimeout(r, 200));
      }
    } catch (e) { fail(e); } finally {
      $("#run-track").disabled = false;
      bar.hidden = true;
      label.textContent = "";
    }
  }
  async function save() {
    try {
      const r = await call("api/save", {});
      S.dirty = false;
      message(r.messages.join(" · "), "ok");
    } catch (e) { fail(e); }
  }
  async function reload() {
    try {
      const r = await call("api/load", {});
      await loadState();
      S.dirty = false;
      message(r.messages.length ? r.messages.join(" · ") : "no saved files yet", "ok");
    } catch (e) { fail(e); }
  }

  // ------------------------------------------------------------------ events
  let drag = null;
  canvas.addEventListener("pointerdown", (e) => {
    canvas.setPointerCapture(e.pointerId);
    const rect = canvas.getBoundingClientRect();
    drag = { x: e.clientX - rect.left, y: e.clientY - rect.top, ox: S.view.ox, oy: S.view.oy, button: e.button, moved: false };
  });
  canvas.addEventListener("pointermove", (e) => {
    const rect = canvas.getBoundingClientRect();
    const x = e.clientX - rect.left, y = e.clientY - rect.top;
    S.cursor = toImage(x, y);
    if (drag) {
      const dx = x - drag.x, dy = y - drag.y;
      if (drag.moved || Math.hypot(dx, dy) > 4) {
        drag.moved = true;
        canvas.classList.add("panning");
        S.view.ox = drag.ox + dx;
        S.view.oy = drag.oy + dy;
        draw();
      }
    }
    updateStatus();
  });
  canvas.addEventListener("pointerup", () => {
    if (drag && !drag.moved && drag.button === 0) pick(toImage(drag.x, drag.y));
    drag = null;
    canvas.classList.remove("panning");
  });
  canvas.addEventListener("pointerleave", () => { S.cursor = null; updateStatus(); });
  canvas.addEventListener("contextmenu", (e) => e.preventDefault());
  canvas.addEventListener("wheel", (e) => {
    e.preventDefault();
    const rect = canvas.getBoundingClientRect();
    zoomAt(e.clientX - rect.left, e.clientY - rect.top, Math.pow(1.0015, -e.deltaY));
    updateStatus();
  }, { passive: false });

  timeline.addEventListener("click", (e) => {
    const rect = timeline.getBoundingClientRect();
    goto(((e.clientX - rect.left) / rect.width) * S.info.n_frames);
  });
  $("#slider").addEventListener("input", (e) => goto(Number(e.target.value)));
  document.querySelectorAll("button.tool").forEach((b) => b.addEventListener("click", () => setTool(b.dataset.tool)));
  $("#run-track").addEventListener("click", runTracker);
  $("#save").addEventListener("click", save);
  $("#reload").addEventListener("click", reload);
  $("#delete-marker").addEventListener("click", deleteMarker);
  $("#snap").addEventListener("change", (e) => setSnap(e.target.checked));
  const numOrNull = (s) => (s === "" ? null : Number(s));
  $("#stick-length").addEventListener("change", (e) => { S.picks.stick_length = numOrNull(e.target.value); sendPicks(); });
  $("#origin-c1").addEventListener("change", (e) => { S.picks.origin_plane = [Number(e.target.value) || 0, S.picks.origin_plane[1]]; sendPicks(); });
  $("#origin-c2").addEventListener("change", (e) => { S.picks.origin_plane = [S.picks.origin_plane[0], Number(e.target.value) || 0]; sendPicks(); });
  $("#second-axis").addEventListener("change", (e) => { S.picks.second_axis = e.target.value; sendPicks(); });
  $("#plane").addEventListener("change", (e) => { S.picks.plane = e.target.value; sendPicks(); });
  $("#method").addEventListener("change", (e) => { S.picks.method = e.target.value; sendPicks(); });
  $("#start-radius").addEventListener("change", (e) => {
    if (!S.start) return;
    S.start = { ...S.start, radius: Number(e.target.value) || 10 };
    call("api/start", S.start).catch(async (err) => { fail(err); await loadState(); });
    draw();
  });
  $("#start-mode").addEventListener("change", (e) => {
    if (!S.start) return;
    S.start = { ...S.start, mode: e.target.value };
    call("api/start", S.start).catch(async (err) => { fail(err); await loadState(); });
  });

  document.addEventListener("keydown", (e) => {
    const inField = (e.target instanceof HTMLInputElement && e.target.type !== "checkbox") || e.target instanceof HTMLSelectElement;
    if ((e.ctrlKey || e.metaKey) && e.key.toLowerCase() === "s") { e.preventDefault(); if (inField) e.target.blur(); save(); return; }
    if (inField) {
      if (e.key === "Escape" || e.key === "Enter") e.target.blur();
      return;
    }
    if (e.ctrlKey || e.metaKey || e.altKey) return;
    const step = { ArrowLeft: -1, ArrowRight: 1, PageUp: -10, PageDown: 10 }[e.key];
    const cx = canvas.clientWidth / 2, cy = canvas.clientHeight / 2;
    let handled = true;
    if (step !== undefined) goto(S.frame + step * (e.shiftKey && Math.abs(step) === 1 ? 10 : 1));
    else if (e.key === "Home") goto(0);
    else if (e.key === "End") goto(S.info.n_frames - 1);
    else if (e.key >= "1" && e.key <= "5") setTool(TOOLS[Number(e.key) - 1]);
    else if (e.key === "+" || e.key === "=") zoomAt(...(S.cursor ? toScreen(...S.cursor) : [cx, cy]), 1.5);
    else if (e.key === "-" || e.key === "_") zoomAt(...(S.cursor ? toScreen(...S.cursor) : [cx, cy]), 1 / 1.5);
    else if (e.key === "0") fit();
    else if (e.key === "n") nextFlagged(1);
    else if (e.key === "N") nextFlagged(-1);
    else if (e.key === "Delete" || e.key === "Backspace") deleteMarker();
    else if (e.key === "t" || e.key === "T") runTracker();
    else if (e.key === "s" || e.key === "S") setSnap(!snapOn());
    else handled = false;
    if (handled) { e.preventDefault(); updateStatus(); }
  });
  // keep the canvas' backing store at its layout size; keep the image centre where it was
  let lastSize = null;
  new ResizeObserver(() => {
    const w = canvas.clientWidth, h = canvas.clientHeight;
    if (lastSize && S.info) {
      S.view.ox += (w - lastSize[0]) / 2;
      S.view.oy += (h - lastSize[1]) / 2;
    }
    lastSize = [w, h];
    resize();
  }).observe($("#viewport"));
  new ResizeObserver(() => drawTimeline()).observe(timeline);
  window.addEventListener("beforeunload", (e) => { if (S.dirty) { e.preventDefault(); e.returnValue = ""; } });
  window.addEventListener("pagehide", () => {
    navigator.sendBeacon("api/close", new Blob(["{}"], { type: "text/plain" }));
  });

  // ------------------------------------------------------------------ start-up
  async function init() {
    S.info = await call("api/info");
    document.title = `robocal pick — ${S.info.video}`;
    $("#video-name").textContent = `${S.info.video} · ${S.info.width}×${S.info.height} · ${S.info.n_frames} frames`;
    $("#slider").max = S.info.n_frames - 1;
    $("#snap-radius").value = S.info.snap_radius;
    await loadState();
    resize();
    fit();
    goto(0);
    if (S.info.messages && S.info.messages.length) message(S.info.messages.join(" · "), "ok");
  }
  const ready = init().catch(fail);

  // a small hook for scripted use and tests: geometry, readiness, the shown frame
  window.robocalPick = {
    ready,
    idle: () => queue.then(() => S.pending === 0 && S.busy === 0),
    pending: () => S.pending,
    shownFrame: () => S.shown,
    frame: () => S.frame,
    imageToClient: (u, v) => {
      const rect = canvas.getBoundingClientRect();
      const [x, y] = toScreen(u, v);
      return [rect.left + x, rect.top + y];
    },
    view: () => ({ ...S.view }),
    state: () => ({ picks: S.picks, start: S.start, track: [...S.track.entries()] }),
  };
})();
