/* Scalewatch dashboard: plain JavaScript, no build step, nothing loaded from elsewhere.
 *
 * Views (hash routes): #/ overview, #/pass/ID train view, #/wheel/ID wheel view, #/upload,
 * #/keys. Every datum comes from /api/v1 with a key entered once and kept in localStorage.
 * Plots use uPlot (vendor/); the plots of the page are at window.scalewatch.plots for tests.
 */
"use strict";

(function () {
  const API = "/api/v1";
  const STORE = "scalewatch.keys";
  const POLL_MS = Number(localStorage.getItem("scalewatch.poll_ms")) || 5000;
  const LEVEL_SHAPES = { ok: "●", watch: "◆", exceeds: "▲", unknown: "?" };
  const HEALTH_SHAPES = { ok: "●", degraded: "◆", failing: "▲", silent: "○" };
  const LEVEL_COLOURS = { ok: "#1e7b34", watch: "#9a5b00", exceeds: "#b3261e", unknown: "#5b3fa6" };
  const SENSOR_COLOURS = [
    "#0b57d0", "#b3261e", "#1e7b34", "#9a5b00", "#5b3fa6", "#00796b", "#c2185b", "#455a64",
    "#6d4c41", "#827717",
  ];

  const PASS_ROWS = 100;
  const state = { timer: null, version: null, view: null, overview: null, passRows: PASS_ROWS };
  const scalewatch = (window.scalewatch = { plots: {}, state });

  // --- small DOM helper (text only: nothing from the server is parsed as HTML) -------------
  function h(tag, attrs, ...children) {
    const svg = tag.startsWith("svg:");
    const el = svg
      ? document.createElementNS("http://www.w3.org/2000/svg", tag.slice(4))
      : document.createElement(tag);
    for (const [k, v] of Object.entries(attrs || {})) {
      if (v === null || v === undefined || v === false) continue;
      if (k.startsWith("on")) el.addEventListener(k.slice(2), v);
      else if (k === "class") el.setAttribute("class", v);
      else if (k === "text") el.textContent = v;
      else el.setAttribute(k, v === true ? "" : String(v));
    }
    for (const c of children.flat()) {
      if (c === null || c === undefined || c === false) continue;
      el.append(c instanceof Node ? c : document.createTextNode(String(c)));
    }
    return el;
  }
  const $ = (sel) => document.querySelector(sel);

  function say(message, isError) {
    const box = $("#status");
    box.textContent = message;
    box.classList.toggle("error", !!isError);
    clearTimeout(say.t);
    say.t = setTimeout(() => (box.textContent = ""), isError ? 8000 : 4000);
  }

  // --- keys ---------------------------------------------------------------------------------
  function keys() {
    try {
      return JSON.parse(localStorage.getItem(STORE) || "{}");
    } catch (e) {
      return {};
    }
  }
  function saveKeys(k) {
    localStorage.setItem(STORE, JSON.stringify(k));
  }
  /** The key to call a route that needs one of `roles` with (an admin key does for all). */
  function keyFor(...roles) {
    const k = keys();
    for (const r of roles) if (k[r]) return k[r].key;
    return k.admin ? k.admin.key : null;
  }
  const can = (...roles) => keyFor(...roles) !== null;

  class ApiError extends Error {
    constructor(status, code, message) {
      super(message);
      this.status = status;
      this.code = code;
    }
  }

  async function api(path, { roles = ["read"], method = "GET", body, headers } = {}) {
    const key = keyFor(...roles);
    if (!key) throw new ApiError(401, "no_key", `this needs a ${roles.join(" or ")} key`);
    const init = { method, headers: { Authorization: `Bearer ${key}`, ...(headers || {}) } };
    if (body !== undefined) {
      init.body = JSON.stringify(body);
      init.headers["Content-Type"] = "application/json";
    }
    const answer = await fetch(API + path, init);
    if (!answer.ok) {
      let code = "http_" + answer.status;
      let message = answer.statusText;
      try {
        const detail = (await answer.json()).detail;
        if (detail && detail.code) ({ code, message } = detail);
        else if (Array.isArray(detail)) message = detail.map((d) => d.msg).join("; ");
      } catch (e) {
        /* not JSON */
      }
      throw new ApiError(answer.status, code, message);
    }
    return answer.status === 204 ? null : answer.json();
  }

  async function addKey(key) {
    const answer = await fetch(API + "/me", { headers: { Authorization: `Bearer ${key}` } });
    if (!answer.ok) throw new Error(answer.status === 401 ? "unknown or revoked key" : answer.statusText);
    const me = await answer.json();
    const k = keys();
    k[me.role] = { key, name: me.name, prefix: me.prefix };
    saveKeys(k);
    return me;
  }

  // --- formatting ---------------------------------------------------------------------------
  function fmtTime(iso) {
    if (!iso) return "—";
    const d = new Date(iso);
    if (isNaN(d)) return iso;
    return d.toISOString().replace("T", " ").replace(/\.\d+Z$/, "Z").replace(/Z$/, " UTC");
  }
  function ago(iso) {
    if (!iso) return "";
    const s = (Date.now() - new Date(iso).getTime()) / 1000;
    if (s < 90) return `${Math.max(0, Math.round(s))} s ago`;
    if (s < 5400) return `${Math.round(s / 60)} min ago`;
    if (s < 172800) return `${Math.round(s / 3600)} h ago`;
    return `${Math.round(s / 86400)} d ago`;
  }
  const num = (x, digits = 2) => (x === null || x === undefined ? "—" : Number(x).toFixed(digits));
  function height(mm, interval) {
    if (mm === null || mm === undefined) return "—";
    let text = `${num(mm)} mm`;
    if (Array.isArray(interval) && interval.length === 2)
      text += ` (${num(interval[0])}–${num(interval[1])})`;
    return text;
  }
  const restriction = (kmh) => (kmh === null || kmh === undefined ? "none" : `${num(kmh, 0)} km/h`);

  function levelBadge(level) {
    const word = level || "not assessed";
    const cls = level ? `level level-${level}` : "level level-none";
    return h(
      "span",
      { class: cls, "data-level": level || "none" },
      h("span", { class: "shape", "aria-hidden": "true", text: LEVEL_SHAPES[level] || "–" }),
      word,
    );
  }
  function healthBadge(health) {
    return h(
      "span",
      { class: `health health-${health}`, "data-health": health },
      h("span", { class: "shape", "aria-hidden": "true", text: HEALTH_SHAPES[health] || "–" }),
      health,
    );
  }
  const sideWord = (s) => s || "—";
  const plural = (n, word) => `${n} ${word}${n === 1 ? "" : "s"}`;

  // --- routing ------------------------------------------------------------------------------
  const routes = [
    [/^#?\/?$/, overviewView, "overview"],
    [/^#\/pass\/(\d+)$/, trainView, "overview"],
    [/^#\/wheel\/(\d+)$/, wheelView, "overview"],
    [/^#\/upload$/, uploadView, "upload"],
    [/^#\/keys$/, keysView, "keys"],
  ];

  function stopPolling() {
    clearTimeout(state.timer);
    state.timer = null;
  }

  async function route() {
    stopPolling();
    for (const name of Object.keys(scalewatch.plots)) {
      scalewatch.plots[name].destroy();
      delete scalewatch.plots[name];
    }
    const hash = location.hash || "#/";
    let found = routes.find(([re]) => re.test(hash));
    if (!found) found = routes[0];
    const [re, view, nav] = found;
    document.querySelectorAll("[data-nav]").forEach((a) => {
      if (a.dataset.nav === nav) a.setAttribute("aria-current", "page");
      else a.removeAttribute("aria-current");
    });
    const main = $("#view");
    if (view !== keysView && view !== uploadView && !can("read") && !can("maintenance")) {
      location.hash = "#/keys";
      return;
    }
    main.setAttribute("aria-busy", "true");
    state.view = view;
    try {
      await view(main, ...(hash.match(re) || []).slice(1));
    } catch (err) {
      main.replaceChildren(h("h1", { text: "Something went wrong" }), h("p", { class: "error", text: err.message }));
      if (err.status === 401) main.append(h("p", {}, h("a", { href: "#/keys", text: "Enter a key" })));
    } finally {
      main.setAttribute("aria-busy", "false");
      document.body.dataset.view = nav;
      document.body.dataset.ready = hash;
    }
  }

  function focusMain(title) {
    document.title = `${title} · Scalewatch`;
    const main = $("#view");
    if (route.moved) main.focus({ preventScroll: false });
    route.moved = true;
  }

  // --- overview -----------------------------------------------------------------------------
  async function overviewView(main) {
    state.version = null;
    state.passRows = PASS_ROWS;
    main.replaceChildren(
      h("h1", { text: "Overview" }),
      h(
        "div",
        { class: "grid" },
        h("section", { class: "card wide", "aria-labelledby": "h-stations" },
          h("h2", { id: "h-stations" }, "Stations", h("span", { class: "count", id: "stations-note" })),
          h("ul", { class: "stations", id: "stations" })),
        h("section", { class: "card wide", "aria-labelledby": "h-alarms" },
          h("h2", { id: "h-alarms" }, "Open alarms", h("span", { class: "count", id: "alarms-count" })),
          h("div", { class: "table-wrap", id: "alarms" })),
        h("section", { class: "card wide deferred", "aria-labelledby": "h-passes" },
          h("h2", { id: "h-passes" }, "Passes of the last 24 h", h("span", { class: "count", id: "passes-count" })),
          h("div", { class: "table-wrap", id: "passes" }),
          h("div", { class: "buttons", id: "passes-footer" })),
      ),
    );
    focusMain("Overview");
    await refreshOverview(true);
  }

  async function refreshOverview(first) {
    if (state.view !== overviewView) return;
    const t0 = performance.now();
    try {
      const data = await api(`/overview?passes=${state.passRows}`, { roles: ["read", "maintenance"] });
      const t1 = performance.now();
      if (state.view !== overviewView) return;
      if (data.version !== state.version) {
        const focused = document.activeElement && document.activeElement.id;
        renderOverview(data);
        const t2 = performance.now();  // since the navigation started
        const timings = { start: t0, fetch_ms: t1 - t0, render_ms: t2 - t1, drawn_ms: t2 };
        scalewatch.timings = timings;  // painted: after the next frame's layout and paint
        requestAnimationFrame(() => setTimeout(() => (timings.painted_ms = performance.now())));
        state.version = data.version;
        if (focused && document.getElementById(focused)) document.getElementById(focused).focus();
        if (!first) say("Overview updated");
      }
      scalewatch.lastOverviewMs = performance.now() - t0;
      $("#live").textContent = `live · updated ${new Date().toLocaleTimeString()}`;
    } catch (err) {
      $("#live").textContent = `not updated: ${err.message}`;
      if (first) throw err;
    }
    if (state.view === overviewView) state.timer = setTimeout(() => refreshOverview(false), POLL_MS);
  }

  function renderOverview(data) {
    state.overview = data;
    const stations = $("#stations");
    $("#stations-note").textContent = `${data.stations.length} · health over the last ${data.hours} h`;
    stations.replaceChildren(
      ...(data.stations.length
        ? data.stations.map((s) =>
            h("li", { class: `station h-${s.health}`, "data-station": s.id },
              h("div", { class: "name" }, s.name || s.id, " ", healthBadge(s.health)),
              h("div", { class: "muted", text: s.health_reason }),
              h("dl", {},
                h("dt", { text: "passes" }), h("dd", { text: `${s.passes} (${s.failed} failed, ${s.pending} pending)` }),
                h("dt", { text: "wheels" }), h("dd", { text: `${s.wheels} (${s.unknown_wheels} unknown)` }),
                h("dt", { text: "last pass" }), h("dd", { text: `${fmtTime(s.last_pass_at)} ${s.last_pass_at ? "· " + ago(s.last_pass_at) : ""}` }))))
        : [h("li", { class: "muted", text: "No station has sent a pass yet." })]),
    );

    const alarms = data.alarms;
    const levels = Object.entries(alarms.by_level).map(([l, n]) => `${n} ${l}`).join(", ");
    $("#alarms-count").textContent = `${alarms.open} open, ${alarms.acknowledged} acknowledged${levels ? " · " + levels : ""}`;
    const maintenance = can("maintenance");
    $("#alarms").replaceChildren(
      alarms.items.length
        ? h("table", { id: "alarms-table" },
            h("caption", { class: "muted caption" },
              maintenance ? "" : "Enter a maintenance key to acknowledge or close alarms."),
            h("thead", {}, h("tr", {},
              ["Level", "Vehicle", "Axle", "Side", "Height (interval)", "Restriction", "State", "", "Rule", "Station", "Last seen"].map(
                (t, i) => h("th", { scope: "col", class: [2, 4].includes(i) ? "num" : null, text: t })))),
            h("tbody", {}, alarms.items.map((a) => alarmRow(a, maintenance))))
        : h("p", { class: "muted", text: "No open alarms." }),
    );

    const passes = data.passes;
    $("#passes-count").textContent =
      passes.total > passes.items.length ? `${passes.total} (newest ${passes.items.length} shown)` : `${passes.total}`;
    const more = passes.total > passes.items.length && passes.items.length < 1000
      ? h("button", { type: "button", id: "passes-more", onclick: () => {
          state.passRows = Math.min(1000, state.passRows + PASS_ROWS);
          state.version = null;
          refreshNow().then(() => { const b = $("#passes-more"); if (b) b.focus(); });
        } }, `Show ${Math.min(PASS_ROWS, passes.total - passes.items.length)} more`)
      : null;
    $("#passes").replaceChildren(
      passes.items.length
        ? h("table", { id: "passes-table" },
            h("thead", {}, h("tr", {},
              ["Recorded", "Station", "Train", "Direction", "Status", "Wheels", "Worst level", "Restriction", ""].map(
                (t, i) => h("th", { scope: "col", class: i === 5 ? "num" : null, text: t })))),
            h("tbody", {}, passes.items.map(passRow)))
        : h("p", { class: "muted", text: "No pass recorded or received in the last 24 h." }),
    );
    $("#passes-footer").replaceChildren(...(more ? [more] : []));
  }

  function alarmRow(a, maintenance) {
    const what = `vehicle ${a.vehicle_id || a.vehicle_key} axle ${a.axle} ${a.side}`;
    const actions = h("td", { class: "actions" });
    if (maintenance) {
      if (a.state === "open")
        actions.append(h("button", { type: "button", id: `ack-${a.id}`, "aria-label": `Acknowledge alarm of ${what}`, onclick: () => acknowledge(a) }, "Acknowledge"));
      actions.append(h("button", { type: "button", id: `close-${a.id}`, "aria-label": `Close alarm of ${what}`, onclick: () => closeAlarm(a, what) }, "Close…"));
    }
    return h("tr", { class: `state-${a.state}`, "data-alarm": a.id, "data-wheel": a.wheel_id },
      h("td", {}, levelBadge(a.level)),
      h("td", {}, h("a", { href: `#/wheel/${a.wheel_id}`, text: a.vehicle_id || `#${a.vehicle_key}` })),
      h("td", { class: "num", text: a.axle }),
      h("td", { text: sideWord(a.side) }),
      h("td", { class: "num", text: height(a.height_mm, a.height_interval_mm) }),
      h("td", { text: restriction(a.speed_limit_kmh) }),
      h("td", { text: a.state + (a.acknowledged_by ? ` (${a.acknowledged_by})` : "") }),
      actions,
      h("td", { class: "wrap", text: a.rule || a.reason || "—", title: a.reason || "" }),
      h("td", { text: a.station_id || "—" }),
      h("td", { title: fmtTime(a.last_seen_at), text: ago(a.last_seen_at) }));
  }

  function passRow(p) {
    return h("tr", { "data-pass": p.id },
      h("td", {}, h("a", { href: `#/pass/${p.id}`, text: fmtTime(p.recorded_at) })),
      h("td", { text: p.station_id }),
      h("td", { text: p.train_id || "—" }),
      h("td", { text: p.direction }),
      h("td", { text: p.status + (p.error_code ? ` (${p.error_code})` : "") }),
      h("td", { class: "num", text: p.wheels }),
      h("td", {}, p.status === "processed" || p.worst_level ? levelBadge(p.worst_level) : h("span", { class: "muted", text: "—" })),
      h("td", { text: p.wheels ? restriction(p.speed_limit_kmh) : "—" }),
      h("td", {}, rawButton(p.id, p.raw_format)));
  }

  async function acknowledge(a) {
    try {
      await api(`/alarms/${a.id}/acknowledge`, { roles: ["maintenance"], method: "POST", body: {} });
      say(`Alarm ${a.id} acknowledged`);
      state.version = null;
      await refreshNow();
    } catch (err) {
      say(`Could not acknowledge: ${err.message}`, true);
    }
  }

  function closeAlarm(a, what) {
    const dialog = $("#close-dialog");
    $("#close-what").textContent = `Alarm of ${what} (${a.level}).`;
    $("#close-note").value = "";
    dialog.returnValue = "";
    dialog.onclose = async () => {
      if (dialog.returnValue !== "close") return;
      try {
        await api(`/alarms/${a.id}/close`, {
          roles: ["maintenance"],
          method: "POST",
          body: { reason: $("#close-reason").value, note: $("#close-note").value || null },
        });
        say(`Alarm ${a.id} closed`);
        state.version = null;
        await refreshNow();
        const heading = $("#h-alarms");
        if (heading) { heading.tabIndex = -1; heading.focus(); }
      } catch (err) {
        say(`Could not close: ${err.message}`, true);
      }
    };
    dialog.showModal();
    $("#close-reason").focus();
  }

  async function refreshNow() {
    if (state.view === overviewView) {
      stopPolling();
      await refreshOverview(false);
    }
  }

  // --- raw download ---------------------------------------------------------------------------
  function rawButton(passId, format) {
    return h("button", { type: "button", class: "raw", "data-raw": passId, "aria-label": `Download the raw file of pass ${passId}`, onclick: () => downloadRaw(passId, format) }, "Raw file");
  }
  async function downloadRaw(passId, format) {
    try {
      const answer = await fetch(`${API}/passes/${passId}/raw`, { headers: { Authorization: `Bearer ${keyFor("read")}` } });
      if (!answer.ok) throw new Error(`${answer.status} ${answer.statusText}`);
      const blob = await answer.blob();
      const url = URL.createObjectURL(blob);
      const link = h("a", { href: url, download: `pass-${passId}.${format || "mcap"}` });
      document.body.append(link);
      link.click();
      link.remove();
      setTimeout(() => URL.revokeObjectURL(url), 10000);
      say(`Pass ${passId}: ${blob.size} bytes downloaded`);
    } catch (err) {
      say(`Could not download: ${err.message}`, true);
    }
  }

  // --- train view -----------------------------------------------------------------------------
  async function trainView(main, passId) {
    const report = await api(`/passes/${passId}`);
    const s = report.summary || {};
    focusMain(`Pass ${passId}`);
    main.replaceChildren(
      h("p", {}, h("a", { href: "#/", text: "← Overview" })),
      h("h1", {}, `Train ${report.train_id || ""} at ${report.station_id}`, " ", levelBadge(s.worst_level)),
      h("div", { class: "grid" },
        h("section", { class: "card", "aria-labelledby": "h-pass" },
          h("h2", { id: "h-pass", text: "Pass" }),
          h("dl", { class: "facts" },
            h("dt", { text: "recorded" }), h("dd", { text: fmtTime(report.recorded_at) }),
            h("dt", { text: "direction" }), h("dd", { text: report.direction }),
            h("dt", { text: "status" }), h("dd", { text: report.status + (report.error_message ? ` — ${report.error_message}` : "") }),
            h("dt", { text: "wheels" }), h("dd", { text: `${s.wheels || 0} (${Object.entries(s.levels || {}).map(([l, n]) => `${n} ${l}`).join(", ") || "none assessed"})` }),
            h("dt", { text: "restriction" }), h("dd", { text: restriction(s.speed_limit_kmh) }),
            h("dt", { text: "library, policy" }), h("dd", { text: `${s.library_version || "—"}, ${s.policy_version || "—"}` }),
            h("dt", { text: "raw file" }), h("dd", {}, `${report.raw_format}, ${report.size_bytes} bytes `, rawButton(report.id, report.raw_format)))),
        h("section", { class: "card", "aria-labelledby": "h-legend" },
          h("h2", { id: "h-legend", text: "Levels" }),
          h("ul", { class: "legend" }, ["ok", "watch", "exceeds", "unknown"].map((l) => h("li", {}, levelBadge(l)))),
          h("p", { class: "muted", text: "Each wheel is drawn in its level's colour with its shape; select a wheel to open it." })),
        h("section", { class: "card wide", "aria-labelledby": "h-consist" },
          h("h2", { id: "h-consist", text: "Consist" }),
          h("div", { class: "consist-wrap" }, consistSvg(report.vehicles || []))),
        h("section", { class: "card wide", "aria-labelledby": "h-wheels" },
          h("h2", { id: "h-wheels", text: "Wheels" }),
          h("div", { class: "table-wrap" }, wheelTable(report.vehicles || [])))),
    );
  }

  function consistSvg(vehicles) {
    const AX = 46, PAD = 24, GAP = 16, H = 150;
    let x = 10;
    const groups = [];
    vehicles.forEach((v) => {
      const axles = v.axles && v.axles.length ? v.axles : [];
      const n = Math.max(axles.length, 2);
      const label = `${v.position}. ${v.vehicle_id || "no id"}`;
      const detail = `${v.vehicle_type} · ${v.worst_level || "not assessed"} · ${restriction(v.speed_limit_kmh)}`;
      const width = Math.max(PAD * 2 + (n - 1) * AX + 20, 7.2 * Math.max(label.length, detail.length) + 12);
      const axleX = (i) => (axles.length < 2 ? width / 2 : PAD + 10 + (i * (width - 2 * PAD - 20)) / (axles.length - 1));
      const g = h("svg:g", { transform: `translate(${x},0)`, "data-vehicle": v.position },
        h("svg:rect", { class: "vehicle-body", x: 0, y: 42, width, height: 72, rx: 8 }),
        h("svg:text", { class: "vehicle-label", x: 6, y: 16, text: label }),
        h("svg:text", { class: "vehicle-label", x: 6, y: 33, text: detail }));
      if (!axles.length) g.append(h("svg:text", { class: "side-label", x: 10, y: 82, text: "not assessed" }));
      axles.forEach((axle, i) => {
        const cx = axleX(i);
        g.append(h("svg:line", { class: "axle", x1: cx, y1: 52, x2: cx, y2: 104 }));
        g.append(h("svg:text", { class: "side-label", x: cx - 4, y: 132, text: String(axle.axle) }));
        for (const w of axle.wheels) {
          const cy = w.side === "left" ? 52 : 104;
          const word = w.level || "not assessed";
          const title = `Vehicle ${v.position} (${v.vehicle_id || "no id"}) axle ${w.axle} ${w.side}: ${word}, ${height(w.height_mm, w.height_interval_mm)}, restriction ${restriction(w.speed_limit_kmh)}`;
          const link = h("svg:a", { href: `#/wheel/${w.wheel_id}`, "aria-label": title, "data-wheel": w.wheel_id, "data-level": w.level },
            h("svg:title", { text: title }),
            h("svg:circle", { class: "focus-ring", cx, cy, r: 15 }),
            h("svg:circle", { class: `wheel level-${w.level || "none"}`, cx, cy, r: 12 }),
            h("svg:text", { class: "wheel-mark", x: cx, y: cy + 4, "text-anchor": "middle", text: LEVEL_SHAPES[w.level] || "–" }));
          g.append(link);
        }
      });
      if (axles.length) {
        g.append(h("svg:text", { class: "side-label", x: 4, y: 57, text: "L" }));
        g.append(h("svg:text", { class: "side-label", x: 4, y: 109, text: "R" }));
      }
      groups.push(g);
      x += width + GAP;
    });
    return h("svg:svg", { class: "consist", width: Math.max(x, 200), height: H, role: "group", "aria-label": `Consist of ${vehicles.length} vehicles` }, groups);
  }

  function wheelTable(vehicles) {
    const rows = [];
    for (const v of vehicles)
      for (const axle of v.axles || [])
        for (const w of axle.wheels)
          rows.push(h("tr", { "data-wheel": w.wheel_id },
            h("td", { text: `${v.position}. ${v.vehicle_id || "no id"}` }),
            h("td", { text: v.vehicle_type }),
            h("td", { class: "num", text: w.axle }),
            h("td", { text: w.side }),
            h("td", {}, levelBadge(w.level)),
            h("td", { text: w.defect }),
            h("td", { class: "num", text: height(w.height_mm, w.height_interval_mm) }),
            h("td", { text: restriction(w.speed_limit_kmh) }),
            h("td", { class: "wrap", text: w.reason || w.rule || "" }),
            h("td", {}, h("a", { href: `#/wheel/${w.wheel_id}`, text: "open" }))));
    if (!rows.length) return h("p", { class: "muted", text: "No wheel assessed yet." });
    return h("table", {},
      h("thead", {}, h("tr", {}, ["Vehicle", "Type", "Axle", "Side", "Level", "Defect", "Height (interval)", "Restriction", "Rule or reason", ""].map((t) => h("th", { scope: "col", text: t })))),
      h("tbody", {}, rows));
  }

  // --- wheel view -----------------------------------------------------------------------------
  /** uPlot (vendor/), script and stylesheet, loaded the first time a plot is drawn: the
   *  overview does without it, and nothing of it blocks the first paint. */
  function plotting() {
    if (window.uPlot) return Promise.resolve(window.uPlot);
    if (!plotting.loading)
      plotting.loading = new Promise((resolve, reject) => {
        document.head.append(h("link", { rel: "stylesheet", href: "/dashboard/vendor/uPlot.min.css" }));
        const script = h("script", { src: "/dashboard/vendor/uPlot.iife.min.js" });
        script.onload = () => resolve(window.uPlot);
        script.onerror = () => reject(new Error("the plotting library did not load"));
        document.head.append(script);
      });
    return plotting.loading;
  }

  const X_KEYS = ["xi_m", "x_m", "position_m", "x", "t_s", "time_s", "t"];
  const Y_KEYS = ["dynamic_kn", "signature_kn", "load_kn", "pad_load_kn", "pad_force_kn", "force_kn", "values_kn", "kn", "values", "samples", "y", "signature", "data"];
  const LABEL_KEYS = ["sensors", "sensor_labels", "labels", "channels", "sleepers"];

  const isNumbers = (a) => Array.isArray(a) && a.length > 0 && a.every((v) => v === null || typeof v === "number");
  const isMatrix = (a) => Array.isArray(a) && a.length > 0 && a.every(isNumbers);

  /** A signature in any of the forms docs/dashboard.md lists → {x, ys, labels, unit, xUnit, meta}. */
  function normalise(value) {
    if (value === null || value === undefined) return null;
    if (isNumbers(value)) return { x: null, ys: [value], labels: null, unit: "kN", xKey: null, meta: {} };
    if (isMatrix(value)) {
      if (value.length > 2 && value.every((r) => r.length === 2))
        return { x: value.map((r) => r[0]), ys: [value.map((r) => r[1])], labels: null, unit: "kN", xKey: "x", meta: {} };
      return { x: null, ys: value, labels: null, unit: "kN", xKey: null, meta: {} };
    }
    if (typeof value === "object") {
      const yKey = Y_KEYS.find((k) => k in value && (isNumbers(value[k]) || isMatrix(value[k]) || (value[k] && typeof value[k] === "object")));
      if (!yKey) return null;
      const inner = isNumbers(value[yKey]) || isMatrix(value[yKey]) ? null : normalise(value[yKey]);
      const meta = {};
      for (const [k, v] of Object.entries(value))
        if (v === null || ["string", "number", "boolean"].includes(typeof v)) meta[k] = v;
      if (inner) return { ...inner, meta: { ...meta, ...inner.meta } };
      const ys = isNumbers(value[yKey]) ? [value[yKey]] : value[yKey];
      let xKey = X_KEYS.find((k) => isNumbers(value[k]));
      let x = xKey ? value[xKey] : null;
      if (!x && typeof value.sample_rate_hz === "number" && value.sample_rate_hz > 0) {
        // sampled in time: t = start_s + i / sample_rate_hz (the detector's form)
        const start = typeof value.start_s === "number" ? value.start_s : 0;
        x = ys[0].map((_, i) => start + i / value.sample_rate_hz);
        xKey = "t_s";
      }
      const labelKey = LABEL_KEYS.find((k) => Array.isArray(value[k]));
      const label = (v) => (labelKey === "sleepers" ? `sleeper ${v}` : String(v));
      return {
        x,
        ys,
        labels: labelKey ? value[labelKey].map(label) : null,
        unit: /_kn$/.test(yKey) || yKey === "kn" ? "kN" : "kN",
        xKey: xKey || null,
        meta,
      };
    }
    return null;
  }

  function xLabel(key) {
    return { xi_m: "wheel position from the impact ξ [m]", x_m: "position [m]", position_m: "position [m]", t_s: "time [s]", time_s: "time [s]", t: "time [s]", x: "x" }[key] || "sample";
  }

  function signaturePlot(container, measured, match) {
    const tables = [];
    const series = [{ label: xLabel(measured.xKey) }];
    const xs = (n, s) => s.x || Array.from({ length: n }, (_, i) => i);
    const sensorName = (s, i) => (s.labels && s.labels[i]) || (s.ys.length > 1 ? `sensor ${i + 1}` : "");
    tables.push([xs(measured.ys[0].length, measured), ...measured.ys]);
    measured.ys.forEach((_, i) =>
      series.push({ label: `measured ${sensorName(measured, i)}`.trim(), stroke: SENSOR_COLOURS[i % 10], width: 2, spanGaps: true }));
    if (match) {
      tables.push([xs(match.ys[0].length, match), ...match.ys]);
      match.ys.forEach((_, i) =>
        series.push({ label: `best match ${sensorName(match, i)}`.trim(), stroke: SENSOR_COLOURS[i % 10], width: 1.5, dash: [6, 4], spanGaps: true }));
    }
    const data = tables.length > 1 ? uPlot.join(tables) : tables[0];
    const opts = {
      width: Math.max(320, container.clientWidth - 8),
      height: 300,
      title: "Pad-load signature over its best library match",
      scales: { x: { time: false } },
      axes: [{ label: xLabel(measured.xKey) }, { label: `pad load [${measured.unit}]` }],
      series,
    };
    return new uPlot(opts, data, container);
  }

  function historyPlot(container, history, wheel) {
    const items = (history.items || []).filter((r) => r.height_mm !== null && r.height_mm !== undefined);
    const measured = (wheel.events || []).filter((e) => e.kind === "measured" && e.measured_height_mm !== null);
    const toS = (iso) => new Date(iso).getTime() / 1000;
    const points = new Map();
    const put = (t, idx, v) => {
      if (!points.has(t)) points.set(t, [null, null, null, null]);
      points.get(t)[idx] = v;
    };
    for (const r of items) {
      const t = toS(r.recorded_at);
      put(t, 0, r.height_mm);
      if (Array.isArray(r.height_interval_mm)) {
        put(t, 1, r.height_interval_mm[0]);
        put(t, 2, r.height_interval_mm[1]);
      }
    }
    for (const e of measured) put(toS(e.at), 3, e.measured_height_mm);
    const ts = [...points.keys()].sort((a, b) => a - b);
    if (!ts.length) return null;
    if (ts.length === 1) ts.push(ts[0] + 3600);
    const col = (i) => ts.map((t) => (points.has(t) ? points.get(t)[i] : null));
    const limit = ts.map(() => wheel.limit_mm);
    const data = [ts, col(0), col(1), col(2), col(3), limit];
    const opts = {
      width: Math.max(320, container.clientWidth - 8),
      height: 280,
      title: "Height across passes",
      scales: { x: { time: true }, y: { range: (u, min, max) => [0, Math.max(max, wheel.limit_mm) * 1.15 || 1] } },
      axes: [{}, { label: "scale height [mm]" }],
      series: [
        { label: "recorded" },
        { label: "estimate", stroke: "#0b57d0", width: 2, spanGaps: true, points: { show: true, size: 7 } },
        { label: "interval low", stroke: "#7aa7ee", width: 1, dash: [3, 3], spanGaps: true },
        { label: "interval high", stroke: "#7aa7ee", width: 1, dash: [3, 3], spanGaps: true },
        { label: "workshop measurement", stroke: "#1b1f24", width: 0, paths: () => null, points: { show: true, size: 11, fill: "#ffbf47", stroke: "#1b1f24", width: 2 } },
        { label: `limit ${wheel.limit_mm} mm (${wheel.vehicle_type})`, stroke: "#b3261e", width: 2, dash: [10, 5] },
      ],
    };
    return new uPlot(opts, data, container);
  }

  async function wheelView(main, wheelId) {
    const [wheel, history] = await Promise.all([
      api(`/wheels/${wheelId}/assessment`, { roles: ["read", "maintenance"] }),
      api(`/wheels/${wheelId}/history`, { roles: ["read", "maintenance"] }),
      plotting(),
    ]);
    const a = wheel.assessment;
    const vehicleName = wheel.vehicle_id || `#${wheel.vehicle_key}`;
    const t = history.trend || {};
    focusMain(`Wheel ${vehicleName} axle ${wheel.axle} ${wheel.side}`);
    const sigBox = h("div", { class: "plot", id: "signature-plot" });
    const histBox = h("div", { class: "plot", id: "history-plot" });
    main.replaceChildren(
      h("p", {}, a ? h("a", { href: `#/pass/${a.pass_id}`, text: "← Train of the newest pass" }) : h("a", { href: "#/", text: "← Overview" })),
      h("h1", {}, `Vehicle ${vehicleName}, axle ${wheel.axle}, ${wheel.side} wheel `, levelBadge(a ? a.level : null)),
      h("div", { class: "grid" },
        h("section", { class: "card", "aria-labelledby": "h-verdict" },
          h("h2", { id: "h-verdict", text: "Verdict" }),
          a
            ? h("dl", { class: "facts", id: "verdict" },
                h("dt", { text: "level" }), h("dd", {}, levelBadge(a.level)),
                h("dt", { text: "defect" }), h("dd", { text: a.defect }),
                h("dt", { text: "height (interval)" }), h("dd", { text: height(a.height_mm, a.height_interval_mm) }),
                h("dt", { text: "limit" }), h("dd", { text: `${wheel.limit_mm} mm (${wheel.vehicle_type})` }),
                h("dt", { text: "P(exceeds)" }), h("dd", { text: a.p_exceeds ? Object.entries(a.p_exceeds).map(([k, v]) => `${k} mm: ${num(v)}`).join(", ") : "—" }),
                h("dt", { text: "restriction" }), h("dd", { id: "restriction", text: restriction(a.speed_limit_kmh) }),
                h("dt", { text: "rule" }), h("dd", { id: "rule", text: a.rule || "—" }),
                a.reason ? [h("dt", { text: "why" }), h("dd", { text: a.reason })] : null,
                h("dt", { text: "speed, load" }), h("dd", { text: `${num(a.speed_kmh, 1)} km/h, ${num(a.static_load_kn, 1)} kN` }),
                h("dt", { text: "impact, ratio" }), h("dd", { text: `${num(a.impact_force_kn, 1)} kN, ${num(a.dynamic_ratio)}` }),
                h("dt", { text: "pass" }), h("dd", {}, h("a", { href: `#/pass/${a.pass_id}`, text: `${fmtTime(a.recorded_at)} at ${a.station_id}` })),
                h("dt", { text: "library, policy" }), h("dd", { text: `${a.library_version || "—"}, ${a.policy_version || "—"}` }))
            : h("p", { class: "muted", text: "Not assessed yet." })),
        h("section", { class: "card", "aria-labelledby": "h-history-facts" },
          h("h2", { id: "h-history-facts", text: "History" }),
          h("dl", { class: "facts" },
            h("dt", { text: "passes" }), h("dd", { text: `${(history.seen || {}).passes || 0} since ${fmtTime((history.seen || {}).first_seen_at)}` }),
            h("dt", { text: "trend" }), h("dd", { text: t.mm_per_month !== null && t.mm_per_month !== undefined ? `${num(t.mm_per_month, 3)} mm/month` : t.reason || "—" }),
            h("dt", { text: "per 100 passes" }), h("dd", { text: t.mm_per_100_passes !== null && t.mm_per_100_passes !== undefined ? `${num(t.mm_per_100_passes, 3)} mm` : "—" }),
            h("dt", { text: "workshop" }), h("dd", { text: (wheel.events || []).map((e) => `${e.kind}${e.measured_height_mm !== null ? " " + num(e.measured_height_mm) + " mm" : ""} ${fmtTime(e.at)}`).join("; ") || "no events" }),
            h("dt", { text: "alarm" }), h("dd", { text: history.alarm ? `${history.alarm.state} (${history.alarm.level})` : "none" }))),
        h("section", { class: "card wide", "aria-labelledby": "h-signature" },
          h("h2", { id: "h-signature", text: "Signature" }), sigBox),
        h("section", { class: "card wide", "aria-labelledby": "h-history" },
          h("h2", { id: "h-history", text: "Height history" }), histBox)),
    );
    const measured = a ? normalise(a.signature) : null;
    if (measured) {
      const match = normalise(a.best_match);
      scalewatch.plots.signature = signaturePlot(sigBox, measured, match);
      if (match && Object.keys(match.meta).length)
        sigBox.append(h("p", { class: "muted", text: "best match: " + Object.entries(match.meta).map(([k, v]) => `${k} ${v}`).join(", ") }));
    } else {
      sigBox.append(h("p", { class: "muted", text: a ? "The assessment carries no signature." : "No assessment yet." }));
    }
    const hp = historyPlot(histBox, history, wheel);
    if (hp) scalewatch.plots.history = hp;
    else histBox.append(h("p", { class: "muted", text: "No height estimate yet." }));
  }

  // --- upload -----------------------------------------------------------------------------------
  async function uploadView(main) {
    focusMain("Upload");
    const form = h("form", { id: "upload-form" },
      h("label", { for: "upload-file", text: "Recorded pass (MCAP, or its JSON form)" }),
      h("input", { type: "file", id: "upload-file", name: "file", accept: ".mcap,.json,application/json", required: true }),
      h("div", { class: "buttons" }, h("button", { type: "submit", class: "primary", id: "upload-submit" }, "Upload")),
      h("label", { for: "upload-progress", text: "Progress" }),
      h("progress", { id: "upload-progress", max: 100, value: 0 }),
      h("p", { id: "upload-result", role: "status", "aria-live": "polite" }));
    main.replaceChildren(
      h("h1", { text: "Upload a pass" }),
      h("section", { class: "card" },
        can("ingest")
          ? form
          : h("p", {}, "Uploading needs an ingest key: ", h("a", { href: "#/keys", text: "enter one" }), ".")),
    );
    form.addEventListener("submit", (event) => {
      event.preventDefault();
      const file = $("#upload-file").files[0];
      if (file) upload(file);
    });
  }

  function upload(file) {
    const progress = $("#upload-progress");
    const result = $("#upload-result");
    const button = $("#upload-submit");
    const xhr = new XMLHttpRequest();
    xhr.open("POST", `${API}/passes`);
    xhr.setRequestHeader("Authorization", `Bearer ${keyFor("ingest")}`);
    const json = /\.json$/i.test(file.name);
    xhr.setRequestHeader("Content-Type", json ? "application/json" : "application/vnd.mcap");
    xhr.upload.onprogress = (e) => {
      if (e.lengthComputable) {
        progress.value = Math.round((100 * e.loaded) / e.total);
        result.textContent = `Sending… ${progress.value} %`;
      }
    };
    xhr.onerror = () => {
      button.disabled = false;
      result.textContent = "The upload failed (network).";
    };
    xhr.onload = () => {
      button.disabled = false;
      let body = {};
      try { body = JSON.parse(xhr.responseText); } catch (e) { /* not JSON */ }
      if (xhr.status === 202 || xhr.status === 200) {
        progress.value = 100;
        result.replaceChildren(
          xhr.status === 200 ? `Already stored as pass ${body.id}. ` : `Stored as pass ${body.id}, ${body.status}. `,
          h("a", { href: `#/pass/${body.id}`, id: "upload-pass-link", text: "Open its train view" }));
        result.dataset.passId = body.id;
        if (body.job_id && can("read")) watchJob(body.id, result);
      } else {
        const d = body.detail || {};
        result.replaceChildren(h("span", { class: "error", text: `Refused (${xhr.status} ${d.code || ""}): ${d.message || xhr.statusText}` }));
      }
    };
    button.disabled = true;
    progress.value = 0;
    result.textContent = "Sending…";
    xhr.send(file);
  }

  async function watchJob(passId, result) {
    for (let i = 0; i < 120 && state.view === uploadView; i++) {
      await new Promise((r) => setTimeout(r, 1000));
      try {
        const p = await api(`/passes/${passId}`);
        if (p.status === "processed" || p.status === "failed") {
          result.append(` · ${p.status}${p.error_code ? " (" + p.error_code + ")" : ""}`);
          return;
        }
      } catch (e) {
        return;
      }
    }
  }

  // --- keys -------------------------------------------------------------------------------------
  async function keysView(main) {
    focusMain("Keys");
    const k = keys();
    const list = h("ul", { id: "key-list" },
      Object.entries(k).map(([role, v]) =>
        h("li", { "data-role": role }, `${role}: ${v.prefix}… ${v.name ? "(" + v.name + ")" : ""} `,
          h("button", { type: "button", "aria-label": `Forget the ${role} key`, onclick: () => { const all = keys(); delete all[role]; saveKeys(all); route(); } }, "Forget"))));
    const form = h("form", { id: "key-form" },
      h("label", { for: "key-input", text: "API key" }),
      h("input", { type: "password", id: "key-input", autocomplete: "off", spellcheck: "false", required: true, placeholder: "sw_…" }),
      h("div", { class: "buttons" }, h("button", { type: "submit", class: "primary", id: "key-submit" }, "Use this key")),
      h("p", { id: "key-result", role: "status" }));
    form.addEventListener("submit", async (event) => {
      event.preventDefault();
      const input = $("#key-input");
      try {
        const me = await addKey(input.value.trim());
        input.value = "";
        say(`${me.role} key kept in this browser`);
        await route();
      } catch (err) {
        $("#key-result").replaceChildren(h("span", { class: "error", text: `Not accepted: ${err.message}` }));
      }
    });
    main.replaceChildren(
      h("h1", { text: "Keys" }),
      h("section", { class: "card" },
        h("p", { text: "Enter a read key to see the dashboard (once: it is kept in this browser's local storage). A maintenance key adds acknowledge and close; an ingest key adds uploads; an admin key does everything." }),
        form,
        h("h2", { text: "Kept in this browser" }),
        can("read") || can("maintenance") ? h("p", {}, h("a", { href: "#/", id: "to-overview", text: "Open the overview →" })) : null,
        Object.keys(k).length ? list : h("p", { class: "muted", text: "none" })),
    );
    $("#key-input").focus();
  }

  // --- start --------------------------------------------------------------------------------
  window.addEventListener("hashchange", route);
  document.addEventListener("visibilitychange", () => {
    if (!document.hidden && state.view === overviewView && !state.timer) refreshOverview(false);
  });
  let resizeTimer = null;
  window.addEventListener("resize", () => {
    clearTimeout(resizeTimer);
    resizeTimer = setTimeout(() => {
      for (const [name, plot] of Object.entries(scalewatch.plots)) {
        const box = document.getElementById(`${name}-plot`);
        if (box) plot.setSize({ width: Math.max(320, box.clientWidth - 8), height: plot.height });
      }
    }, 150);
  });
  route();
})();
