// seaguide dashboard: Server-Sent Events from guidance-dashboard -> a canvas map and one panel per vessel.
// No libraries, no external resources. The state the page shows is exposed as window.seaguide
// (vessel poses, encounter labels drawn, event counters) for tests and for the console.
"use strict";

(() => {
  const PALETTE = ["#4dabf7", "#da77f2", "#38d9a9", "#ffa94d", "#f783ac", "#ced4da"];
  const GREY = "#7c8794";
  const VECTOR_S = 10; // velocity vectors: metres covered in this many seconds
  const HISTORY_MAX = 3000;

  const canvas = document.getElementById("map");
  const ctx = canvas.getContext("2d");
  const el = (id) => document.getElementById(id);

  // ---------------------------------------------------------------- state
  const S = {
    view: null, // latest view model (vessels, tracks, ...)
    hist: new Map(), // vessel id -> {epoch, end, points: [[n, e], ...]}
    connected: false,
    events: 0,
    eventTimes: [],
    cam: { n: 0, e: 0, scale: 20, auto: true, target: null }, // scale: px per metre
    dirty: false,
    labels: [],
    frames: 0,
  };
  const api = {
    get connected() { return S.connected; },
    get events() { return S.events; },
    get frames() { return S.frames; },
    get view() { return S.view; },
    get labels() { return S.labels.slice(); },
    get vessels() {
      const out = {};
      for (const v of (S.view ? S.view.vessels : [])) {
        out[v.id] = v.pose
          ? { north_m: v.pose.north_m, east_m: v.pose.east_m, heading_deg: v.pose.heading_deg, status: v.status, age_s: v.age_s }
          : { north_m: null, east_m: null, heading_deg: null, status: v.status, age_s: v.age_s };
      }
      return out;
    },
    get camera() { return { ...S.cam }; },
    fit() { S.cam.auto = true; S.cam.target = null; markDirty(); },
  };
  window.seaguide = api;

  // ---------------------------------------------------------------- events
  function connect() {
    const es = new EventSource("events");
    es.addEventListener("open", () => setConnected(true));
    es.addEventListener("error", () => setConnected(false));
    es.addEventListener("full", (ev) => apply(JSON.parse(ev.data), true));
    es.addEventListener("tick", (ev) => apply(JSON.parse(ev.data), false));
  }

  function setConnected(on) {
    S.connected = on;
    document.body.dataset.connected = String(on);
    const pill = el("conn");
    pill.textContent = on ? "live" : "reconnecting…";
    pill.className = "pill " + (on ? "live" : "down");
  }

  function apply(view, full) {
    S.events += 1;
    const t = performance.now();
    S.eventTimes.push(t);
    if (S.firstEventAt === undefined) S.firstEventAt = t;
    const seen = new Set();
    for (const v of view.vessels) {
      seen.add(v.id);
      let h = S.hist.get(v.id);
      if (full || !h || h.epoch !== v.history_epoch) {
        // a full view, a new vessel or a new run: the history sent is all there is
        h = { epoch: v.history_epoch, end: v.history_end, points: v.history.slice() };
        S.hist.set(v.id, h);
      } else {
        const fresh = v.history_end - h.end;
        if (fresh > 0) {
          const tail = v.history.slice(Math.max(0, v.history.length - fresh));
          for (const p of tail) h.points.push(p);
          if (h.points.length > HISTORY_MAX) h.points.splice(0, h.points.length - HISTORY_MAX);
        }
        h.end = Math.max(h.end, v.history_end);
      }
    }
    for (const id of [...S.hist.keys()]) if (!seen.has(id)) S.hist.delete(id);
    S.view = view;
    if (!S.connected) setConnected(true);
    document.body.dataset.events = String(S.events);
    updatePanels(view);
    updateStats(view);
    markDirty();
  }

  // ---------------------------------------------------------------- panels
  const fmt = (x, d = 2, unit = "") => (x === null || x === undefined ? "–" : `${Number(x).toFixed(d)}${unit}`);
  const vcolor = (v) => (v.status === "live" || v.status === "waiting" ? PALETTE[v.color % PALETTE.length] : GREY);
  const badgeText = (v) => {
    if (v.status === "live") return "LIVE";
    if (v.status === "waiting") return "NO STATE";
    return `${v.status.toUpperCase()} ${fmt(v.age_s, 1, " s")}`;
  };

  function node(tag, cls, text) {
    const n = document.createElement(tag);
    if (cls) n.className = cls;
    if (text !== undefined) n.textContent = text;
    return n;
  }

  const FIELDS = [
    ["mode", "mode"], ["autopilot", "autopilot"],
    ["setpoint", "setpoint_mode"], ["planner", "planner"],
    ["speed", "speed"], ["heading", "heading"],
    ["to target", "target"], ["segment", "segment"],
    ["position", "position", true],
    ["links", "links", true],
    ["rejected", "rejected", true],
    ["planner step", "step", true],
    ["stuck planner", "stuck", true],
    ["bus", "bus", true],
  ];

  function makePanel(v) {
    const card = node("section", "vessel");
    card.dataset.vessel = v.id;
    const head = node("div", "head");
    const name = node("span", "name", v.id);
    const badge = node("span", "badge", "");
    head.append(name, badge);
    const grid = node("div", "grid");
    const cells = {};
    for (const [label, key, wide] of FIELDS) {
      grid.append(node("span", "k", label));
      const val = node("span", "v" + (wide ? " wide" : ""), "–");
      grid.append(val);
      cells[key] = val;
    }
    const encs = node("div", "encs");
    card.append(head, grid, encs);
    card._parts = { badge, cells, encs, encKey: "" };
    return card;
  }

  function linksNode(links) {
    const wrap = node("span", "links");
    if (!links.length) wrap.textContent = "–";
    for (const l of links) {
      const item = node("span", "");
      item.append(node("i", "dot " + (l.up ? "up" : "down")), document.createTextNode(`${l.name} ${fmt(l.age_s, 1, " s")}`));
      wrap.append(item);
    }
    return wrap;
  }

  function updatePanels(view) {
    const box = el("vessels");
    const have = new Map([...box.children].map((c) => [c.dataset.vessel, c]));
    el("empty").classList.toggle("hidden", view.vessels.length > 0);
    view.vessels.forEach((v, i) => {
      let card = have.get(v.id);
      if (!card) card = makePanel(v);
      have.delete(v.id);
      if (box.children[i] !== card) box.insertBefore(card, box.children[i] || null);
      const { badge, cells, encs } = card._parts;
      const p = v.panel;
      card.className = "vessel " + v.status;
      card.style.setProperty("--vcolor", PALETTE[v.color % PALETTE.length]);
      card.dataset.status = v.status;
      card.dataset.ageS = v.age_s === null ? "" : String(v.age_s);
      card.dataset.northM = v.pose ? String(v.pose.north_m) : "";
      card.dataset.eastM = v.pose ? String(v.pose.east_m) : "";
      badge.textContent = badgeText(v);
      badge.className = "badge " + v.status;
      cells.mode.textContent = p.mode || "–";
      cells.autopilot.textContent = p.autopilot ? `${p.autopilot}${p.armed ? " · armed" : ""}` : "–";
      cells.setpoint_mode.textContent = p.setpoint_mode || "–";
      cells.planner.textContent = p.planner || "–";
      cells.speed.textContent = fmt(p.speed_mps, 2, " m/s");
      cells.heading.textContent = fmt(p.heading_deg, 1, "°");
      cells.target.textContent = fmt(p.distance_to_target_m, 2, " m");
      cells.segment.textContent = p.segment_index === null ? "–" : `${p.segment_index} · s ${fmt(p.path_parameter, 2)}`;
      cells.position.textContent = v.pose ? `N ${fmt(v.pose.north_m, 2)}  E ${fmt(v.pose.east_m, 2)} m   (t ${fmt(v.t_s, 1, " s")})` : "–";
      cells.links.replaceChildren(linksNode(p.links));
      const rt = p.rejected_tracks, rf = p.rejected_frames;
      cells.rejected.textContent = rt || rf
        ? `tracks ${rt ? rt.total : "–"}${rt && rt.total ? " (" + Object.entries(rt.by_reason).map(([k, n]) => `${k} ${n}`).join(", ") + ")" : ""} · frames ${rf ? rf.total : "–"}`
        : "–";
      const st = p.planner_step_ms;
      cells.step.textContent = st && st.count
        ? `${fmt(st.last, 1)} ms (mean ${fmt(st.mean, 1)}, p95 ${fmt(st.p95, 1)}, max ${fmt(st.max, 1)})`
        : "–";
      updateStuck(cells.stuck, p);
      cells.bus.textContent = p.bus_up === null ? "–"
        : `${p.bus_up ? "up" : "DOWN"} · QP fallbacks ${p.qp_fallbacks} · publish failures ${p.bus_publish_failures}`;
      updateEncounters(card, v);
    });
    for (const stale of have.values()) stale.remove();
  }

  // stuck-planner fallbacks of the stepwise guidance: "2 of 40 steps (5.0 %)"; greyed when the
  // health does not carry them (no health yet, or a daemon older than the field)
  function updateStuck(cell, p) {
    const absent = p.stuck_fallbacks === null || p.stuck_fallbacks === undefined;
    cell.classList.toggle("absent", absent);
    cell.classList.toggle("warn", !absent && p.stuck_fallbacks > 0);
    cell.dataset.stuck = absent ? "" : String(p.stuck_fallbacks);
    if (absent) {
      cell.textContent = p.bus_up === null ? "–" : "not reported";
      return;
    }
    const steps = p.planner_steps === null ? "–" : String(p.planner_steps);
    const share = p.stuck_fallback_fraction === null ? "" : ` (${fmt(100 * p.stuck_fallback_fraction, 1, " %")})`;
    cell.textContent = `${p.stuck_fallbacks} of ${steps} steps${share}`;
  }

  function updateEncounters(card, v) {
    const parts = card._parts;
    const key = JSON.stringify(v.encounters.map((e) => [e.obstacle_id, e.level, e.label]));
    if (key === parts.encKey) return;
    parts.encKey = key;
    const box = parts.encs;
    box.replaceChildren(node("div", "title", `encounters (${v.encounters.length})`));
    if (!v.encounters.length) box.append(node("div", "none", "none"));
    for (const e of v.encounters) {
      const row = node("div", "enc");
      row.dataset.obstacle = e.obstacle_id;
      row.dataset.level = e.level;
      row.style.setProperty("--ecolor", e.color);
      const [what, cpa] = e.label.split(" | ");
      row.append(node("span", "who", e.obstacle_id), node("span", "lvl", e.level), node("span", "what", what), node("span", "cpa", cpa));
      box.append(row);
    }
  }

  // update events per second over the last 2 s (also ticking without events: drops to 0)
  function updateRate() {
    const t = performance.now();
    while (S.eventTimes.length && S.eventTimes[0] < t - 2000) S.eventTimes.shift();
    const n = S.eventTimes.length;
    const span = Math.min(2000, t - (S.firstEventAt ?? t));
    const rate = span > 250 ? (n * 1000) / span : 0;
    el("stat-rate").textContent = rate.toFixed(1);
  }

  function updateStats(view) {
    el("stat-vessels").textContent = String(view.vessels.length);
    el("stat-tracks").textContent = String(view.tracks.length);
    updateRate();
    const live = view.vessels.find((v) => v.t_s !== null);
    el("stat-time").textContent = live ? `t = ${live.t_s.toFixed(1)} s${live.time_base === "simulation" ? " (sim)" : ""}` : "t = –";
    const rej = Object.entries(view.rejected || {});
    const rec = view.received || {};
    el("foot").textContent =
      `received: state ${rec.state || 0}, plan ${rec.plan || 0}, encounters ${rec.encounters || 0}, ` +
      `health ${rec.health || 0}, tracks ${rec.track || 0}` +
      (rej.length ? ` · dashboard rejected: ${rej.map(([k, c]) => `${k} ${c}`).join(", ")}` : "");
  }

  // ---------------------------------------------------------------- camera
  function size() {
    const dpr = window.devicePixelRatio || 1;
    const r = canvas.getBoundingClientRect();
    const w = Math.max(1, Math.round(r.width * dpr)), h = Math.max(1, Math.round(r.height * dpr));
    if (canvas.width !== w || canvas.height !== h) {
      canvas.width = w;
      canvas.height = h;
    }
    return { w: r.width, h: r.height, dpr };
  }

  // world (north, east) -> screen (x right = east, y down = south)
  const toX = (e, W) => W.w / 2 + (e - S.cam.e) * S.cam.scale;
  const toY = (n, W) => W.h / 2 - (n - S.cam.n) * S.cam.scale;

  function contentBounds(view) {
    let n0 = Infinity, n1 = -Infinity, e0 = Infinity, e1 = -Infinity;
    const add = (n, e, r = 0) => {
      if (n - r < n0) n0 = n - r;
      if (n + r > n1) n1 = n + r;
      if (e - r < e0) e0 = e - r;
      if (e + r > e1) e1 = e + r;
    };
    for (const v of view.vessels) {
      if (v.status === "lost") continue;
      if (v.pose) add(v.pose.north_m, v.pose.east_m, 1);
      const h = S.hist.get(v.id);
      if (h) for (const p of h.points) add(p[0], p[1]);
      if (v.plan) {
        for (const p of v.plan.waypoints) add(p[0], p[1]);
        for (const p of v.plan.segment) add(p[0], p[1]);
        if (v.plan.target) add(v.plan.target[0], v.plan.target[1], 1);
      }
    }
    for (const t of view.tracks) if (t.status === "live") add(t.north_m, t.east_m, t.radius_m);
    if (!isFinite(n0)) return null;
    return { n0, n1, e0, e1 };
  }

  // open water: when everything spans more than follow_span_m, show the first live vessel's follow box
  function followBounds(view, b) {
    const span = view.params && view.params.follow_span_m;
    if (!span || Math.max(b.n1 - b.n0, b.e1 - b.e0) <= span) return b;
    const v = view.vessels.find((x) => x.status === "live" && x.follow);
    if (!v) return b;
    const [n, e] = v.follow.center, h = v.follow.half_m;
    return { n0: n - h, n1: n + h, e0: e - h, e1: e + h };
  }

  function autoFit(W) {
    if (!S.cam.auto || !S.view) return false;
    const all = contentBounds(S.view);
    if (!all) return false;
    const b = followBounds(S.view, all);
    const pad = 48;
    const spanN = Math.max(b.n1 - b.n0, 4), spanE = Math.max(b.e1 - b.e0, 4);
    const want = Math.min((W.w - 2 * pad) / spanE, (W.h - 2 * pad) / spanN);
    const cn = (b.n0 + b.n1) / 2, ce = (b.e0 + b.e1) / 2;
    const c = S.cam;
    // hysteresis: move only when something leaves the view or the view is much too wide
    const inside = toX(b.e0, W) >= pad / 3 && toX(b.e1, W) <= W.w - pad / 3 && toY(b.n1, W) >= pad / 3 && toY(b.n0, W) <= W.h - pad / 3;
    if (!c.target && inside && want < c.scale * 1.6) return false;
    c.target = { n: cn, e: ce, scale: want };
    const k = S.frames < 2 ? 1 : 0.2;
    c.n += (cn - c.n) * k;
    c.e += (ce - c.e) * k;
    c.scale *= Math.pow(want / c.scale, k);
    if (Math.abs(cn - c.n) * c.scale < 0.5 && Math.abs(ce - c.e) * c.scale < 0.5 && Math.abs(want / c.scale - 1) < 0.01) {
      c.n = cn; c.e = ce; c.scale = want; c.target = null;
      return false;
    }
    return true; // keep animating
  }

  // ---------------------------------------------------------------- drawing helpers
  function niceStep(x) {
    const k = Math.pow(10, Math.floor(Math.log10(x)));
    for (const m of [1, 2, 5, 10]) if (m * k >= x) return m * k;
    return 10 * k;
  }

  function arrow(x0, y0, x1, y1, color, width = 1.5, head = 7) {
    const dx = x1 - x0, dy = y1 - y0, len = Math.hypot(dx, dy);
    if (len < 1) return;
    const ux = dx / len, uy = dy / len;
    ctx.strokeStyle = color;
    ctx.fillStyle = color;
    ctx.lineWidth = width;
    ctx.beginPath();
    ctx.moveTo(x0, y0);
    ctx.lineTo(x1 - ux * head * 0.6, y1 - uy * head * 0.6);
    ctx.stroke();
    ctx.beginPath();
    ctx.moveTo(x1, y1);
    ctx.lineTo(x1 - ux * head - uy * head * 0.45, y1 - uy * head + ux * head * 0.45);
    ctx.lineTo(x1 - ux * head + uy * head * 0.45, y1 - uy * head - ux * head * 0.45);
    ctx.closePath();
    ctx.fill();
  }

  function polyline(points, W) {
    ctx.beginPath();
    points.forEach((p, i) => (i ? ctx.lineTo(toX(p[1], W), toY(p[0], W)) : ctx.moveTo(toX(p[1], W), toY(p[0], W))));
  }

  function roundRect(x, y, w, h, r) {
    ctx.beginPath();
    ctx.moveTo(x + r, y);
    ctx.arcTo(x + w, y, x + w, y + h, r);
    ctx.arcTo(x + w, y + h, x, y + h, r);
    ctx.arcTo(x, y + h, x, y, r);
    ctx.arcTo(x, y, x + w, y, r);
    ctx.closePath();
  }

  function drawGrid(W) {
    const step = niceStep(90 / S.cam.scale); // ~90 px between lines
    const eMin = S.cam.e - W.w / 2 / S.cam.scale, eMax = S.cam.e + W.w / 2 / S.cam.scale;
    const nMin = S.cam.n - W.h / 2 / S.cam.scale, nMax = S.cam.n + W.h / 2 / S.cam.scale;
    ctx.lineWidth = 1;
    ctx.font = "10.5px system-ui, sans-serif";
    ctx.fillStyle = "#5c7186";
    const digits = step < 1 ? Math.ceil(-Math.log10(step)) : 0;
    for (let e = Math.ceil(eMin / step) * step; e <= eMax; e += step) {
      const x = Math.round(toX(e, W)) + 0.5;
      ctx.strokeStyle = Math.abs(e) < step / 2 ? "#2c4a63" : "#15293a";
      ctx.beginPath(); ctx.moveTo(x, 0); ctx.lineTo(x, W.h); ctx.stroke();
      ctx.textAlign = "center"; ctx.textBaseline = "bottom";
      if (x > 90 && x < W.w - 40) ctx.fillText(`${e.toFixed(digits)}`, x, W.h - 4);
    }
    for (let n = Math.ceil(nMin / step) * step; n <= nMax; n += step) {
      const y = Math.round(toY(n, W)) + 0.5;
      ctx.strokeStyle = Math.abs(n) < step / 2 ? "#2c4a63" : "#15293a";
      ctx.beginPath(); ctx.moveTo(0, y); ctx.lineTo(W.w, y); ctx.stroke();
      ctx.textAlign = "left"; ctx.textBaseline = "middle";
      if (y > 16 && y < W.h - 24) ctx.fillText(`${n.toFixed(digits)}`, 56, y - 7);
    }
    ctx.textAlign = "left"; ctx.textBaseline = "alphabetic";
    ctx.fillText("east (m) →", W.w - 150, W.h - 18);
    ctx.save();
    ctx.translate(70, 120); ctx.rotate(-Math.PI / 2); ctx.fillText("north (m) →", 0, 0);
    ctx.restore();
  }

  function drawScaleBar(W) {
    const len = niceStep(110 / S.cam.scale);
    const px = len * S.cam.scale;
    const x = 64, y = W.h - 34;
    ctx.fillStyle = "#0a1824cc";
    roundRect(x - 10, y - 22, px + 20, 34, 6); ctx.fill();
    ctx.strokeStyle = "#d0dbe6"; ctx.lineWidth = 2;
    ctx.beginPath(); ctx.moveTo(x, y - 5); ctx.lineTo(x, y); ctx.lineTo(x + px, y); ctx.lineTo(x + px, y - 5); ctx.stroke();
    ctx.fillStyle = "#d0dbe6"; ctx.font = "600 11px system-ui, sans-serif"; ctx.textAlign = "center";
    ctx.fillText(`${len >= 1 ? len : len.toPrecision(1)} m`, x + px / 2, y - 8);
    ctx.textAlign = "left";
  }

  function drawNorth(W) {
    const x = W.w - 34, y = 118;
    ctx.fillStyle = "#0a1824cc";
    ctx.beginPath(); ctx.arc(x, y, 19, 0, 2 * Math.PI); ctx.fill();
    ctx.fillStyle = "#e6edf3";
    ctx.beginPath(); ctx.moveTo(x, y - 13); ctx.lineTo(x + 6, y + 6); ctx.lineTo(x, y + 2); ctx.lineTo(x - 6, y + 6); ctx.closePath(); ctx.fill();
    ctx.font = "700 10px system-ui, sans-serif"; ctx.textAlign = "center";
    ctx.fillText("N", x, y + 16);
    ctx.textAlign = "left";
  }

  function drawTrack(t, W) {
    const x = toX(t.east_m, W), y = toY(t.north_m, W);
    const stale = t.status === "stale";
    const color = stale ? "#5f6b78" : "#c3ccd6";
    const r = t.radius_m * S.cam.scale;
    ctx.setLineDash([5, 4]);
    ctx.lineWidth = 1.2;
    ctx.strokeStyle = t.vessel ? "#4dabf755" : stale ? "#5f6b7888" : "#adb5bdaa";
    ctx.beginPath(); ctx.arc(x, y, r, 0, 2 * Math.PI); ctx.stroke();
    ctx.setLineDash([]);
    if (t.vessel) return; // a vessel's own track: its marker is the vessel's
    ctx.fillStyle = stale ? "#5f6b7818" : "#adb5bd14";
    ctx.beginPath(); ctx.arc(x, y, r, 0, 2 * Math.PI); ctx.fill();
    const vx = t.velocity_east_mps * VECTOR_S * S.cam.scale, vy = -t.velocity_north_mps * VECTOR_S * S.cam.scale;
    if (Math.hypot(vx, vy) >= 2) arrow(x, y, x + vx, y + vy, color, 1.6, 7);
    // hull: a triangle along the course (or heading), a diamond when still
    const moving = t.sog_mps > 0.01;
    const ang = ((t.heading_deg ?? t.cog_deg) * Math.PI) / 180;
    ctx.save();
    ctx.translate(x, y);
    ctx.fillStyle = color;
    ctx.strokeStyle = "#0a1824";
    ctx.lineWidth = 1;
    ctx.beginPath();
    if (moving || t.heading_deg !== null) {
      ctx.rotate(ang);
      ctx.moveTo(0, -8); ctx.lineTo(5, 6); ctx.lineTo(0, 3); ctx.lineTo(-5, 6);
    } else {
      ctx.moveTo(0, -6); ctx.lineTo(6, 0); ctx.lineTo(0, 6); ctx.lineTo(-6, 0);
    }
    ctx.closePath(); ctx.fill(); ctx.stroke();
    ctx.restore();
    if (S.cam.scale * t.radius_m > 6 || S.view.tracks.length <= 30) {
      ctx.fillStyle = stale ? "#5f6b78" : "#8b9bab";
      ctx.font = "10.5px system-ui, sans-serif";
      ctx.fillText(t.id + (stale ? ` (${fmt(t.age_s, 0, " s")})` : ""), x + 8, y + 14);
    }
  }

  function drawPlan(v, W, color) {
    const plan = v.plan;
    if (!plan) return;
    const wps = plan.waypoints;
    if (wps.length) {
      ctx.setLineDash([2, 4]); ctx.lineWidth = 1; ctx.strokeStyle = color + "99";
      polyline(wps, W); ctx.stroke(); ctx.setLineDash([]);
      ctx.fillStyle = color;
      for (const p of wps) { ctx.beginPath(); ctx.arc(toX(p[1], W), toY(p[0], W), 2.6, 0, 2 * Math.PI); ctx.fill(); }
    }
    if (plan.control_points.length > 1) {
      ctx.strokeStyle = color + "40"; ctx.lineWidth = 1; ctx.setLineDash([3, 3]);
      polyline(plan.control_points, W); ctx.stroke(); ctx.setLineDash([]);
      ctx.strokeStyle = color + "80";
      for (const p of plan.control_points) ctx.strokeRect(toX(p[1], W) - 2, toY(p[0], W) - 2, 4, 4);
    }
    if (plan.segment.length > 1) {
      ctx.strokeStyle = color + "b0"; ctx.lineWidth = 4; ctx.lineCap = "round";
      polyline(plan.segment, W); ctx.stroke(); ctx.lineCap = "butt";
    }
    if (plan.next_waypoint) {
      const x = toX(plan.next_waypoint[1], W), y = toY(plan.next_waypoint[0], W);
      ctx.strokeStyle = color; ctx.lineWidth = 1.5;
      ctx.beginPath(); ctx.arc(x, y, 6, 0, 2 * Math.PI); ctx.stroke();
    }
    if (plan.target) {
      const x = toX(plan.target[1], W), y = toY(plan.target[0], W);
      ctx.strokeStyle = color; ctx.lineWidth = 2;
      ctx.beginPath(); ctx.arc(x, y, 9, 0, 2 * Math.PI); ctx.stroke();
      ctx.beginPath(); ctx.moveTo(x - 13, y); ctx.lineTo(x + 13, y); ctx.moveTo(x, y - 13); ctx.lineTo(x, y + 13); ctx.stroke();
      ctx.fillStyle = color; ctx.font = "600 11px system-ui, sans-serif";
      ctx.fillText(plan.target_reached ? "target ✓" : "target", x + 12, y - 10);
    }
  }

  function drawVessel(v, W, color, placed) {
    const h = S.hist.get(v.id);
    if (h && h.points.length > 1) {
      ctx.strokeStyle = color; ctx.lineWidth = 2; ctx.lineJoin = "round";
      polyline(h.points, W); ctx.stroke();
    }
    if (!v.pose) return;
    const x = toX(v.pose.east_m, W), y = toY(v.pose.north_m, W);
    const hd = (v.pose.heading_deg * Math.PI) / 180;
    // heading arrow (fixed length) and the velocity over ground (10 s)
    const hx = Math.sin(hd), hy = -Math.cos(hd);
    arrow(x + hx * 14, y + hy * 14, x + hx * 46, y + hy * 46, color, 2, 8);
    const cog = (v.pose.cog_deg * Math.PI) / 180;
    const sv = v.pose.sog_mps * VECTOR_S * S.cam.scale;
    if (sv > 3) {
      ctx.setLineDash([4, 3]); ctx.strokeStyle = color + "aa"; ctx.lineWidth = 1.2;
      ctx.beginPath(); ctx.moveTo(x, y); ctx.lineTo(x + Math.sin(cog) * sv, y - Math.cos(cog) * sv); ctx.stroke();
      ctx.setLineDash([]);
    }
    // hull
    ctx.save();
    ctx.translate(x, y);
    ctx.rotate(hd);
    ctx.fillStyle = color;
    ctx.strokeStyle = "#ffffff";
    ctx.lineWidth = 1.5;
    ctx.beginPath();
    ctx.moveTo(0, -14); ctx.quadraticCurveTo(7, -4, 6, 10); ctx.lineTo(-6, 10); ctx.quadraticCurveTo(-7, -4, 0, -14);
    ctx.closePath(); ctx.fill(); ctx.stroke();
    ctx.restore();
    // name (and age when stale / lost)
    ctx.font = "700 12px system-ui, sans-serif";
    const text = v.status === "live" ? v.id : `${v.id} · ${badgeText(v)}`;
    const tw = ctx.measureText(text).width;
    const spots = [[14, 10], [14, -29], [-tw - 26, 10], [-tw - 26, -29], [14, 31], [14, -50]];
    let at = spots[0];
    for (const [dx, dy] of spots) {
      const r = { x: x + dx, y: y + dy, w: tw + 12, h: 19 };
      if (!placed.some((p) => r.x < p.x + p.w && p.x < r.x + r.w && r.y < p.y + p.h && p.y < r.y + r.h)) {
        at = [dx, dy];
        break;
      }
    }
    ctx.fillStyle = "#0a1824cc";
    roundRect(x + at[0], y + at[1], tw + 12, 19, 5); ctx.fill();
    ctx.fillStyle = v.status === "live" ? color : "#ced4da";
    ctx.fillText(text, x + at[0] + 6, y + at[1] + 14);
    placed.push({ x: x + at[0], y: y + at[1], w: tw + 12, h: 19 }, { x: x - 13, y: y - 14, w: 26, h: 28 });
  }

  // encounter labels: a rounded box coloured by risk near the obstacle, placed to avoid overlaps
  function drawEncounters(view, W, placed) {
    const tracks = new Map(view.tracks.map((t) => [t.key, t]));
    const labels = [];
    for (const v of view.vessels) {
      if (!v.pose || v.status === "lost") continue;
      const vx = toX(v.pose.east_m, W), vy = toY(v.pose.north_m, W);
      for (const e of v.encounters) {
        const t = tracks.get(e.obstacle_id);
        if (!t || e.level === "clear") continue; // clear ones are listed in the panel only
        const ox = toX(t.east_m, W), oy = toY(t.north_m, W);
        const strong = e.level === "risk" || e.level === "danger";
        ctx.strokeStyle = e.color + (strong ? "dd" : "66");
        ctx.lineWidth = strong ? 1.6 : 1;
        ctx.setLineDash(strong ? [6, 4] : [2, 5]);
        ctx.beginPath(); ctx.moveTo(vx, vy); ctx.lineTo(ox, oy); ctx.stroke();
        ctx.setLineDash([]);
        if (e.level === "danger") {
          ctx.strokeStyle = e.color; ctx.lineWidth = 2.5;
          ctx.beginPath(); ctx.arc(ox, oy, Math.max(10, t.radius_m * S.cam.scale), 0, 2 * Math.PI); ctx.stroke();
        }
        labels.push({ e, v, ox, oy, r: Math.max(8, t.radius_m * S.cam.scale * 0.7) });
      }
    }
    const drawn = [];
    ctx.font = "600 11.5px system-ui, sans-serif";
    for (const L of labels) {
      const [l1, l2] = L.e.label.split(" | ");
      const head = view.vessels.length > 1 ? `${L.v.id} → ${L.e.obstacle_id}` : L.e.obstacle_id;
      const line1 = `${head}: ${l1}`;
      const w = Math.max(ctx.measureText(line1).width, ctx.measureText(l2).width) + 16;
      const hgt = 36;
      const r = L.r, gap = 4;
      const tries = [];
      for (let ring = 0; ring < 4; ring++) {
        const d = ring * (hgt + gap);
        tries.push([r, -r - hgt - d], [r, r + d], [-r - w, -r - hgt - d], [-r - w, r + d]);
      }
      for (let ring = 1; ring < 4; ring++) {
        const dx = ring * (w * 0.5 + gap);
        tries.push([r + dx, -hgt / 2], [-r - w - dx, -hgt / 2], [r + dx, -r - hgt * 2], [-r - w - dx, r + hgt]);
      }
      let box = null;
      for (const [dx, dy] of tries) {
        const cand = {
          x: Math.min(Math.max(L.ox + dx, 4), W.w - w - 4),
          y: Math.min(Math.max(L.oy + dy, 4), W.h - hgt - 4),
          w, h: hgt,
        };
        const hit = placed.some((p) => cand.x < p.x + p.w && p.x < cand.x + cand.w && cand.y < p.y + p.h && p.y < cand.y + cand.h);
        if (!box) box = cand;
        if (!hit) { box = cand; break; }
      }
      ctx.globalAlpha = L.v.status === "live" ? 1 : 0.5;
      placed.push(box);
      ctx.strokeStyle = L.e.color; ctx.lineWidth = 1;
      ctx.beginPath(); ctx.moveTo(L.ox, L.oy);
      ctx.lineTo(box.x + (box.x > L.ox ? 0 : box.w), box.y + box.h / 2); ctx.stroke();
      ctx.fillStyle = "#0b1520ee";
      roundRect(box.x, box.y, box.w, box.h, 6); ctx.fill();
      ctx.strokeStyle = L.e.color; ctx.lineWidth = 1.5;
      roundRect(box.x, box.y, box.w, box.h, 6); ctx.stroke();
      ctx.fillStyle = L.e.color;
      roundRect(box.x, box.y, 5, box.h, 3); ctx.fill();
      ctx.fillStyle = "#f1f3f5"; ctx.font = "600 11.5px system-ui, sans-serif";
      ctx.fillText(line1, box.x + 10, box.y + 15);
      ctx.fillStyle = L.e.color; ctx.font = "600 11px ui-monospace, monospace";
      ctx.fillText(l2, box.x + 10, box.y + 30);
      ctx.font = "600 11.5px system-ui, sans-serif";
      ctx.globalAlpha = 1;
      drawn.push({ vessel: L.v.id, obstacle: L.e.obstacle_id, level: L.e.level, text: `${line1} | ${l2}` });
    }
    return drawn;
  }

  // ---------------------------------------------------------------- frame
  // screen rectangles of the HTML overlays (legend, zoom buttons): labels avoid them
  function overlays() {
    const c = canvas.getBoundingClientRect();
    return [el("legend"), document.querySelector(".mapctl")].map((n) => {
      const r = n.getBoundingClientRect();
      return { x: r.left - c.left - 4, y: r.top - c.top - 4, w: r.width + 8, h: r.height + 8 };
    });
  }

  function draw() {
    S.dirty = false;
    const W = size();
    ctx.setTransform(W.dpr, 0, 0, W.dpr, 0, 0);
    const animating = autoFit(W);
    ctx.fillStyle = "#0a1824";
    ctx.fillRect(0, 0, W.w, W.h);
    drawGrid(W);
    const view = S.view;
    let labels = [];
    if (view) {
      for (const t of view.tracks) drawTrack(t, W);
      const order = [...view.vessels].sort((a, b) => (a.status === "live") - (b.status === "live"));
      const placed = overlays();
      for (const v of order) {
        const color = vcolor(v);
        ctx.globalAlpha = v.status === "live" || v.status === "waiting" ? 1 : 0.55;
        drawPlan(v, W, color);
        drawVessel(v, W, color, placed);
        ctx.globalAlpha = 1;
      }
      labels = drawEncounters(view, W, placed);
      if (!view.vessels.length && !view.tracks.length) {
        ctx.fillStyle = "#5c7186"; ctx.font = "14px system-ui, sans-serif"; ctx.textAlign = "center";
        ctx.fillText("no telemetry yet", W.w / 2, W.h / 2); ctx.textAlign = "left";
      }
    }
    drawScaleBar(W);
    drawNorth(W);
    S.labels = labels;
    S.frames += 1;
    canvas.dataset.frames = String(S.frames);
    canvas.dataset.labels = String(labels.length);
    if (animating) markDirty();
  }

  function markDirty() {
    if (S.dirty) return;
    S.dirty = true;
    requestAnimationFrame(draw);
  }

  // ---------------------------------------------------------------- interaction
  function setAuto(on) {
    S.cam.auto = on;
    S.cam.target = null;
    el("zoom-fit").classList.toggle("on", on);
    markDirty();
  }
  function zoomAt(factor, px, py) {
    const W = size();
    const e = S.cam.e + (px - W.w / 2) / S.cam.scale, n = S.cam.n - (py - W.h / 2) / S.cam.scale;
    S.cam.scale = Math.min(5000, Math.max(0.001, S.cam.scale * factor));
    S.cam.e = e - (px - W.w / 2) / S.cam.scale;
    S.cam.n = n + (py - W.h / 2) / S.cam.scale;
    setAuto(false);
  }
  canvas.addEventListener("wheel", (ev) => {
    ev.preventDefault();
    const r = canvas.getBoundingClientRect();
    zoomAt(Math.exp(-ev.deltaY * 0.0015), ev.clientX - r.left, ev.clientY - r.top);
  }, { passive: false });
  let drag = null;
  canvas.addEventListener("pointerdown", (ev) => { drag = { x: ev.clientX, y: ev.clientY }; canvas.classList.add("dragging"); canvas.setPointerCapture(ev.pointerId); });
  canvas.addEventListener("pointerup", () => { drag = null; canvas.classList.remove("dragging"); });
  canvas.addEventListener("pointermove", (ev) => {
    const r = canvas.getBoundingClientRect();
    const W = { w: r.width, h: r.height };
    const px = ev.clientX - r.left, py = ev.clientY - r.top;
    el("cursor").textContent = `N ${(S.cam.n - (py - W.h / 2) / S.cam.scale).toFixed(2)}  E ${(S.cam.e + (px - W.w / 2) / S.cam.scale).toFixed(2)} m`;
    if (!drag) return;
    const dx = ev.clientX - drag.x, dy = ev.clientY - drag.y;
    if (Math.abs(dx) + Math.abs(dy) < 1) return;
    drag = { x: ev.clientX, y: ev.clientY };
    S.cam.e -= dx / S.cam.scale;
    S.cam.n += dy / S.cam.scale;
    setAuto(false);
  });
  canvas.addEventListener("pointerleave", () => { el("cursor").textContent = ""; });
  canvas.addEventListener("dblclick", () => setAuto(true));
  el("zoom-in").addEventListener("click", () => { const W = size(); zoomAt(1.4, W.w / 2, W.h / 2); });
  el("zoom-out").addEventListener("click", () => { const W = size(); zoomAt(1 / 1.4, W.w / 2, W.h / 2); });
  el("zoom-fit").addEventListener("click", () => setAuto(true));
  window.addEventListener("keydown", (ev) => { if (ev.key === "f" || ev.key === "F") setAuto(true); });
  window.addEventListener("resize", markDirty);
  api.fit = () => setAuto(true);

  setInterval(updateRate, 1000);
  markDirty();
  connect();
})();
