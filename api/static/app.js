// torquewatch dashboard: plain JavaScript, no build step, no network beyond this service.
//
// Reads the REST API under /v1 with the API key the user enters (kept in sessionStorage,
// sent as "Authorization: Bearer KEY"), draws the fleet table, the active alarms with an
// acknowledge button and, for the selected machine, one SVG chart per monitored parameter
// (estimates, min/max band, baseline, alarm onsets), refreshed every POLL_MS.
"use strict";

(() => {
  const KEY_STORAGE = "torquewatch.apiKey";
  const POLL_MS = 3000;
  const MAX_POINTS = 400;

  // Parameter units on a prismatic axis (as estimator.identify); revolute axes convert
  // kg -> kg m^2, N -> N m, m -> rad (estimator.terms.revolute_unit).
  const PRISMATIC_UNITS = {
    inertia: "kg",
    coulomb: "N",
    sqrt: "N (s/m)^0.5",
    viscous: "N s/m",
    periodic: "N",
    periodic_sin: "N",
    periodic_cos: "N",
    offset: "N",
  };
  const REVOLUTE = { kg: "kg m^2", N: "N m", m: "rad" };
  const STATUS_TEXT = {
    healthy: "healthy",
    break: "break",
    wear: "wear",
    change: "break or wear",
    not_enough_baseline: "calibrating",
    not_excited: "not excited",
    model_mismatch: "model mismatch",
    not_modelled: "not modelled",
    insufficient_excitation: "not excited",
    no_data: "no data yet",
  };

  const state = {
    key: null,
    timer: null,
    running: false,
    selected: null,
    configs: new Map(), // machine id -> config mapping (or null when unavailable)
    alarms: [],
    rendered: { fleet: "", alarms: "", charts: new Map() },
  };

  const $ = (id) => document.getElementById(id);

  class HttpError extends Error {
    constructor(status, detail) {
      super(`HTTP ${status}${detail ? `: ${detail}` : ""}`);
      this.status = status;
      this.detail = detail;
    }
  }

  // -- HTTP -------------------------------------------------------------------------------
  async function api(method, path, body) {
    const headers = { Authorization: `Bearer ${state.key}`, Accept: "application/json" };
    const init = { method, headers, cache: "no-store" };
    if (body !== undefined) {
      headers["Content-Type"] = "application/json";
      init.body = JSON.stringify(body);
    }
    const res = await fetch(path, init);
    if (!res.ok) {
      let detail = "";
      try {
        const doc = await res.json();
        detail = typeof doc.detail === "string" ? doc.detail : JSON.stringify(doc.detail);
      } catch (_) {
        detail = res.statusText;
      }
      throw new HttpError(res.status, detail);
    }
    if (res.status === 204) return null;
    return res.json();
  }

  function enc(s) {
    return encodeURIComponent(String(s));
  }

  // -- messages ---------------------------------------------------------------------------
  // `source` "read": a polling failure, cleared by the next successful refresh; "action":
  // the outcome of what the user did (acknowledge, forget the key), kept until the next one.
  function showMessage(text, { ok = false, source = "action" } = {}) {
    const box = $("message");
    box.textContent = text;
    box.className = ok ? "ok" : "";
    box.dataset.source = source;
    box.hidden = false;
  }

  function clearMessage() {
    $("message").hidden = true;
    $("message").textContent = "";
    $("message").dataset.source = "";
  }

  // Turns an error into one plain sentence; 401 and 403 also stop polling.
  function explain(err, action) {
    if (err instanceof HttpError) {
      if (err.status === 401) {
        stop();
        sessionStorage.removeItem(KEY_STORAGE);
        $("api-key").focus();
        return (
          "The API key was not accepted (HTTP 401): it is unknown, mistyped or revoked. " +
          "Enter a valid key."
        );
      }
      if (err.status === 403) {
        const need = action === "read" ? "a read, write or admin key" : "a write or admin key";
        if (action === "read") stop();
        return (
          `This key's role is too small to ${action === "read" ? "read the fleet" : action} ` +
          `(HTTP 403): that needs ${need}.` + (err.detail ? ` The service says: ${err.detail}` : "")
        );
      }
      return `Could not ${action === "read" ? "read the fleet" : action}: ${err.message}.`;
    }
    return (
      `The service does not answer (${err.message}); ` +
      `retrying every ${POLL_MS / 1000} s.`
    );
  }

  // -- formatting -------------------------------------------------------------------------
  function fmt(x, digits = 4) {
    if (x === null || x === undefined || Number.isNaN(Number(x))) return "–";
    const v = Number(x);
    if (v === 0) return "0";
    const a = Math.abs(v);
    if (a >= 1e5 || a < 1e-3) return v.toExponential(digits - 1);
    return String(Number(v.toPrecision(digits)));
  }

  function axisUnitOf(config, axis) {
    const units = config && config.model ? config.model.axis_units : undefined;
    if (typeof units === "string") return units;
    if (units && typeof units === "object" && typeof units[axis] === "string") return units[axis];
    return "m";
  }

  // Splits "coulomb_pos_x" into {base: "coulomb", axis: "x"} given the machine's axes.
  function splitParameter(name, axes) {
    for (const axis of axes) {
      if (name.endsWith(`_${axis}`)) return { base: name.slice(0, -axis.length - 1), axis };
    }
    const i = name.lastIndexOf("_");
    return i > 0 ? { base: name.slice(0, i), axis: name.slice(i + 1) } : { base: name, axis: "" };
  }

  function unitOf(base, axis, config) {
    const plain = base.replace(/_(pos|neg)$/, "");
    const unit = PRISMATIC_UNITS[plain];
    if (!unit) return "";
    if (axisUnitOf(config, axis) !== "rad") return unit;
    return unit.replace(/\b(kg|N|m)\b/g, (m) => REVOLUTE[m]);
  }

  function statusText(status) {
    return STATUS_TEXT[status] || String(status || "unknown").replace(/_/g, " ");
  }

  function statusBadge(status) {
    const span = document.createElement("span");
    span.className = `status status-${String(status).replace(/[^a-z_]/g, "")}`;
    span.textContent = statusText(status);
    return span;
  }

  // One short line on why an axis has no plain healthy / fault answer.
  function statusDetail(h) {
    const parts = [];
    if (h.status === "not_enough_baseline" && h.baseline_needed != null) {
      parts.push(`${fmt(h.baseline_needed, 3)} s of excited motion still needed`);
    }
    if (h.not_excited && typeof h.not_excited === "object") {
      const since = Object.values(h.not_excited).filter((x) => x !== null);
      if (since.length) parts.push(`not excited since t = ${fmt(Math.min(...since), 5)} s`);
    }
    if (h.model_check && h.model_check.advice) parts.push(h.model_check.advice);
    else if (h.reason && h.status !== "healthy") parts.push(h.reason);
    return parts.join("; ");
  }

  // -- reading the service's documents ----------------------------------------------------
  function asList(doc, ...keys) {
    if (Array.isArray(doc)) return doc;
    for (const k of keys) {
      if (doc && Array.isArray(doc[k])) return doc[k];
    }
    for (const k of keys) {
      if (doc && doc[k] && typeof doc[k] === "object") {
        return Object.entries(doc[k]).map(([id, v]) => ({ machine: id, ...v }));
      }
    }
    return [];
  }

  function openCount(h, fallback) {
    if (Array.isArray(h.open_alarms)) return h.open_alarms.length;
    if (typeof h.open_alarms === "number") return h.open_alarms;
    return fallback;
  }

  // The fleet document as rows {machine, axis, status, t_last, stale, open, detail}.
  function fleetRows(doc) {
    const rows = [];
    for (const item of asList(doc, "fleet", "entries", "items", "health", "machines")) {
      const machine = item.machine ?? item.machine_id ?? item.id;
      const tLast = item.t_last ?? item.t ?? null;
      const axes = item.axis === undefined ? item.health ?? item.axes : null;
      if (axes && typeof axes === "object" && !Array.isArray(axes)) {
        const alarms = Array.isArray(item.alarms) ? item.alarms : [];
        for (const [axis, h] of Object.entries(axes)) {
          const own = alarms.filter((a) => a.axis === axis).length;
          rows.push(row(machine, axis, h, tLast, openCount(h, own)));
        }
      } else if (Array.isArray(axes)) {
        for (const h of axes) rows.push(row(machine, h.axis, h, tLast, openCount(h, 0)));
      } else {
        rows.push(row(machine, item.axis, item, tLast, openCount(item, 0)));
      }
    }
    rows.sort((a, b) => (a.machine + "\0" + a.axis).localeCompare(b.machine + "\0" + b.axis));
    return rows;
  }

  function row(machine, axis, h, tLast, open) {
    return {
      machine: String(machine),
      axis: axis === undefined || axis === null ? "" : String(axis),
      status: h.status ?? "unknown",
      t_last: h.t_last ?? tLast,
      stale: Boolean(h.stale),
      open,
      detail: statusDetail(h),
    };
  }

  // An estimates document as {t, y, lo, hi, unit}, whatever its exact layout.
  function seriesOf(doc, parameter) {
    let d = doc && doc.series && !Array.isArray(doc.series) ? doc.series : doc;
    if (d && d[parameter] && typeof d[parameter] === "object" && !Array.isArray(d[parameter])) {
      d = d[parameter];
    }
    let t;
    let y;
    let lo = null;
    let hi = null;
    const points = Array.isArray(d) ? d : d && Array.isArray(d.points) ? d.points : null;
    if (points) {
      t = points.map((p) => (Array.isArray(p) ? p[0] : p.t));
      y = points.map((p) => (Array.isArray(p) ? p[1] : p.value ?? p.mean ?? p.y));
      if (points.length && !Array.isArray(points[0]) && points[0].min !== undefined) {
        lo = points.map((p) => p.min);
        hi = points.map((p) => p.max);
      }
    } else {
      t = d.t ?? d.time ?? [];
      y = d.value ?? d.values ?? d.mean ?? d.estimate ?? d.y ??
        (d.estimates ? d.estimates[parameter] : null) ?? d[parameter] ?? [];
      // A min/max envelope when the service sends one. (The estimates' own std is not
      // drawn: on the simulated XY-table it is about ten times the scatter of the
      // windows' estimates, and a band that wide hides the trend.)
      lo = d.min ?? d.low ?? d.lo ?? null;
      hi = d.max ?? d.high ?? d.hi ?? null;
    }
    if (!Array.isArray(y) || y.length !== t.length) y = [];
    if (!Array.isArray(lo) || !Array.isArray(hi) || lo.length !== t.length) {
      lo = null;
      hi = null;
    }
    return { t, y, lo, hi, unit: doc.unit ?? (d ? d.unit : undefined) };
  }

  // -- SVG charts -------------------------------------------------------------------------
  const SVG_NS = "http://www.w3.org/2000/svg";

  function el(name, attrs = {}, text) {
    const node = document.createElementNS(SVG_NS, name);
    for (const [k, v] of Object.entries(attrs)) node.setAttribute(k, String(v));
    if (text !== undefined) node.textContent = text;
    return node;
  }

  // About n "nice" ticks (1, 2 or 5 times a power of ten) covering [lo, hi].
  function niceTicks(lo, hi, n = 5) {
    const span = hi - lo;
    if (!(span > 0)) return [lo];
    const raw = span / n;
    const p = 10 ** Math.floor(Math.log10(raw));
    const step = [1, 2, 5, 10].map((m) => m * p).find((s) => s >= raw) || 10 * p;
    const out = [];
    for (let k = Math.ceil(lo / step); k * step <= hi + step * 1e-9; k += 1) out.push(k * step);
    out.step = step;
    return out;
  }

  // A tick label with just the digits its step needs.
  function tickLabel(v, step) {
    if (v === 0) return "0";
    const a = Math.max(Math.abs(v), step);
    if (a >= 1e5 || a < 1e-3) return v.toExponential(Math.max(0, Math.round(Math.log10(a / step))));
    return v.toFixed(Math.max(0, -Math.floor(Math.log10(step) + 1e-9)));
  }

  function finite(xs) {
    return xs.filter((x) => x !== null && x !== undefined && Number.isFinite(Number(x)));
  }

  // One chart: estimates (line; min/max band when present), baseline, alarm onsets.
  function drawChart(spec) {
    const { parameter, series, baseline, alarms, unit } = spec;
    const W = 520;
    const H = 230;
    const m = { left: 70, right: 14, top: 14, bottom: 44 };
    const pw = W - m.left - m.right;
    const ph = H - m.top - m.bottom;
    const titleId = `chart-title-${parameter}`;
    const descId = `chart-desc-${parameter}`;
    const svg = el("svg", {
      class: "plot",
      viewBox: `0 0 ${W} ${H}`,
      role: "img",
      "aria-labelledby": `${titleId} ${descId}`,
    });
    const yLabel = unit ? `${parameter} [${unit}]` : parameter;
    svg.appendChild(el("title", { id: titleId }, `Estimates of ${yLabel} over time t [s]`));

    const { t, y } = series;
    const n = t.length;
    const onsets = alarms.map((a) => Number(a.onset)).filter(Number.isFinite);
    const desc = [];
    if (n === 0) {
      svg.appendChild(el("desc", { id: descId }, "No estimates yet."));
      svg.appendChild(el("rect", { class: "frame", x: m.left, y: m.top, width: pw, height: ph }));
      svg.appendChild(el("text", { class: "empty", x: m.left + pw / 2, y: m.top + ph / 2,
        "text-anchor": "middle" }, "no estimates yet"));
      return svg;
    }
    const ts = finite(t).map(Number);
    let x0 = Math.min(...ts, ...onsets);
    let x1 = Math.max(...ts, ...onsets);
    if (x0 > 0 && x0 < 0.1 * (x1 - x0)) x0 = 0; // a stream from t = 0: show the origin
    if (!(x1 > x0)) {
      x0 -= 0.5;
      x1 += 0.5;
    }
    const ys = finite(y.concat(series.lo || [], series.hi || [])).map(Number);
    if (Number.isFinite(baseline)) ys.push(baseline);
    let y0 = Math.min(...ys);
    let y1 = Math.max(...ys);
    const pad = y1 > y0 ? 0.06 * (y1 - y0) : Math.max(Math.abs(y0) * 0.05, 1e-9);
    y0 -= pad;
    y1 += pad;
    const X = (v) => m.left + ((v - x0) / (x1 - x0)) * pw;
    const Y = (v) => m.top + (1 - (v - y0) / (y1 - y0)) * ph;

    const yTicks = niceTicks(y0, y1, 5);
    for (const v of yTicks) {
      svg.appendChild(el("line", { class: "grid", x1: m.left, x2: m.left + pw, y1: Y(v), y2: Y(v) }));
      svg.appendChild(el("text", { class: "tick", x: m.left - 6, y: Y(v) + 4,
        "text-anchor": "end" }, tickLabel(v, yTicks.step)));
    }
    const xTicks = niceTicks(x0, x1, 6);
    for (const v of xTicks) {
      svg.appendChild(el("line", { class: "grid", x1: X(v), x2: X(v), y1: m.top, y2: m.top + ph }));
      svg.appendChild(el("text", { class: "tick", x: X(v), y: m.top + ph + 15,
        "text-anchor": "middle" }, tickLabel(v, xTicks.step)));
    }
    svg.appendChild(el("text", { class: "label", x: m.left + pw / 2, y: H - 8,
      "text-anchor": "middle" }, "t [s]"));
    svg.appendChild(el("text", { class: "label", x: 0, y: 0, "text-anchor": "middle",
      transform: `translate(14 ${m.top + ph / 2}) rotate(-90)` }, yLabel));

    const clipId = `clip-${parameter}`;
    const clip = el("clipPath", { id: clipId });
    clip.appendChild(el("rect", { x: m.left, y: m.top, width: pw, height: ph }));
    svg.appendChild(clip);
    if (series.lo && series.hi) {
      const upper = [];
      const lower = [];
      for (let i = 0; i < n; i += 1) {
        if (Number.isFinite(series.lo[i]) && Number.isFinite(series.hi[i])) {
          upper.push(`${X(t[i]).toFixed(1)},${Y(series.hi[i]).toFixed(1)}`);
          lower.unshift(`${X(t[i]).toFixed(1)},${Y(series.lo[i]).toFixed(1)}`);
        }
      }
      if (upper.length > 1) {
        svg.appendChild(el("polygon", { class: "band", points: upper.concat(lower).join(" "),
          "clip-path": `url(#${clipId})` }));
        desc.push("shaded: minimum to maximum of each interval");
      }
    }
    // Gaps (null values: unexcited stretches) break the line.
    let d = "";
    let pen = false;
    for (let i = 0; i < n; i += 1) {
      if (y[i] === null || !Number.isFinite(Number(y[i]))) {
        pen = false;
        continue;
      }
      d += `${pen ? "L" : "M"}${X(t[i]).toFixed(1)},${Y(y[i]).toFixed(1)}`;
      pen = true;
    }
    svg.appendChild(el("path", { class: "line", d }));
    if (Number.isFinite(baseline)) {
      svg.appendChild(el("line", { class: "baseline", x1: m.left, x2: m.left + pw,
        y1: Y(baseline), y2: Y(baseline) }));
      desc.push(`baseline ${fmt(baseline)} ${unit}`);
    }
    for (const a of alarms) {
      const on = Number(a.onset);
      if (!Number.isFinite(on)) continue;
      svg.appendChild(el("line", { class: "alarm", x1: X(on), x2: X(on), y1: m.top, y2: m.top + ph }));
      const label = `${a.kind}${a.status === "acknowledged" ? " (ack.)" : ""}`;
      svg.appendChild(el("text", { class: "alarm-label", x: Math.min(X(on) + 4, m.left + pw - 60),
        y: m.top + 12 }, label));
      desc.push(`${a.kind} alarm, onset t = ${fmt(on, 5)} s, ${a.status}`);
    }
    svg.appendChild(el("rect", { class: "frame", x: m.left, y: m.top, width: pw, height: ph }));
    const last = finite(y).map(Number);
    desc.unshift(
      `${n} points from t = ${fmt(ts[0], 5)} s to ${fmt(ts[ts.length - 1], 5)} s` +
        (last.length ? `, latest ${fmt(last[last.length - 1])} ${unit}` : ""),
    );
    svg.insertBefore(el("desc", { id: descId }, desc.join("; ") + "."), svg.children[1]);
    return svg;
  }

  // -- rendering --------------------------------------------------------------------------
  function cell(tr, content, cls) {
    const td = document.createElement("td");
    if (cls) td.className = cls;
    if (content instanceof Node) td.appendChild(content);
    else td.textContent = content;
    tr.appendChild(td);
    return td;
  }

  function renderFleet(rows) {
    const key = JSON.stringify([rows, state.selected]);
    if (key === state.rendered.fleet) return;
    state.rendered.fleet = key;
    const body = $("fleet").querySelector("tbody");
    body.replaceChildren();
    for (const r of rows) {
      const tr = document.createElement("tr");
      tr.dataset.machine = r.machine;
      tr.dataset.axis = r.axis;
      tr.dataset.status = r.status;
      if (r.machine === state.selected) tr.className = "selected";
      const link = document.createElement("a");
      link.className = "machine-link";
      link.href = `#machine=${enc(r.machine)}`;
      link.textContent = r.machine;
      if (r.machine === state.selected) link.setAttribute("aria-current", "true");
      cell(tr, link);
      cell(tr, r.axis);
      const td = cell(tr, statusBadge(r.status), "status-cell");
      if (r.stale) {
        const s = document.createElement("span");
        s.className = "stale";
        s.textContent = "stale";
        td.appendChild(s);
      }
      if (r.detail) {
        const p = document.createElement("div");
        p.className = "help";
        p.textContent = r.detail;
        td.appendChild(p);
      }
      cell(tr, fmt(r.t_last, 6), "num");
      cell(tr, String(r.open ?? 0), "num");
      body.appendChild(tr);
    }
    $("fleet-empty").hidden = rows.length > 0;
  }

  function alarmChange(a) {
    const cfg = state.configs.get(a.machine);
    const unit = unitOf(a.parameter, a.axis, cfg);
    let s = `${Number(a.magnitude) >= 0 ? "+" : ""}${fmt(a.magnitude)}${unit ? ` ${unit}` : ""}`;
    if (a.relative_change !== null && a.relative_change !== undefined) {
      s += ` (${a.relative_change >= 0 ? "+" : ""}${fmt(100 * a.relative_change, 3)} %)`;
    }
    if (a.kind === "wear" && a.slope !== null && a.slope !== undefined) {
      s += `, ${a.slope >= 0 ? "+" : ""}${fmt(a.slope, 3)}${unit ? ` ${unit}` : ""} per s`;
    }
    return s;
  }

  // The service's alarm id (<machine>:<monitor alarm id>); the monitor's own id otherwise.
  function alarmUid(a) {
    return a.uid ?? a.id;
  }

  function renderAlarms(alarms) {
    const key = JSON.stringify(alarms);
    if (key === state.rendered.alarms) return;
    state.rendered.alarms = key;
    const body = $("alarms").querySelector("tbody");
    const focused = document.activeElement && document.activeElement.dataset
      ? document.activeElement.dataset.alarm : undefined;
    body.replaceChildren();
    for (const a of alarms) {
      const tr = document.createElement("tr");
      tr.dataset.alarm = alarmUid(a);
      tr.dataset.status = a.status;
      tr.dataset.machine = a.machine ?? "";
      cell(tr, a.machine ?? "");
      cell(tr, a.axis ?? "");
      cell(tr, a.parameter ?? "");
      cell(tr, statusBadge(a.kind));
      cell(tr, fmt(a.onset, 6), "num");
      const change = cell(tr, alarmChange(a), "num");
      const life = a.remaining_life;
      if (a.kind === "wear" && life && typeof life === "object") {
        const unit = unitOf(a.parameter, a.axis, state.configs.get(a.machine));
        const rl = document.createElement("div");
        rl.className = "help";
        const span = (x) => (x === null || x === undefined ? "∞" : fmt(x, 3));
        rl.textContent = `remaining life ${span(life.value)} s (${span(life.low)} to ` +
          `${span(life.high)} s) to ${fmt(life.limit)}${unit ? ` ${unit}` : ""}`;
        change.appendChild(rl);
      }
      const part = cell(tr, a.part ?? "");
      if (Array.isArray(a.causes) && a.causes.length) {
        const c = document.createElement("div");
        c.className = "help causes";
        c.textContent = `Possible causes: ${a.causes.join("; ")}.`;
        part.appendChild(c);
      }
      cell(tr, statusBadge(a.status));
      const action = cell(tr, "");
      if (a.status === "open") {
        const b = document.createElement("button");
        b.type = "button";
        b.className = "ack";
        b.dataset.alarm = alarmUid(a);
        b.textContent = "Acknowledge";
        b.setAttribute("aria-label",
          `Acknowledge the ${a.kind} alarm of ${a.parameter} on ${a.machine ?? ""} axis ${a.axis}`);
        b.addEventListener("click", () => acknowledge(a, b));
        action.appendChild(b);
        if (focused === alarmUid(a)) b.focus();
      }
      body.appendChild(tr);
    }
    $("alarms-empty").hidden = alarms.length > 0;
  }

  async function acknowledge(alarm, button) {
    button.disabled = true;
    button.textContent = "Acknowledging…";
    try {
      await api("POST", `/v1/alarms/${enc(alarmUid(alarm))}/ack`);
      showMessage(`The ${alarm.kind} alarm of ${alarm.parameter} on ${alarm.machine ?? ""} ` +
        `axis ${alarm.axis} is acknowledged.`, { ok: true });
      await refresh();
    } catch (err) {
      showMessage(explain(err, "acknowledge an alarm"));
      button.disabled = false;
      button.textContent = "Acknowledge";
    }
  }

  // The charts of a machine: its monitored parameters per axis, from its health (else config).
  function chartParameters(health, config) {
    const axes = Object.keys(health.health || {});
    const out = [];
    for (const axis of axes) {
      const h = health.health[axis] || {};
      let params = h.parameters;
      if (params && !Array.isArray(params)) params = Object.keys(params);
      if (!params || !params.length) {
        params = (config && config.monitor && config.monitor.parameters) ||
          ["coulomb", "viscous"];
      }
      for (const p of params) {
        const info = h.parameters && !Array.isArray(h.parameters) ? h.parameters[p] : undefined;
        if (p === "periodic") {
          out.push({ base: "periodic_sin", axis, info: undefined });
          out.push({ base: "periodic_cos", axis, info: undefined });
        } else {
          out.push({ base: p, axis, info });
        }
      }
    }
    return out;
  }

  async function machineConfig(id) {
    if (!state.configs.has(id)) {
      try {
        const doc = await api("GET", `/v1/machines/${enc(id)}`);
        state.configs.set(id, doc.config ?? doc);
      } catch (err) {
        if (err instanceof HttpError && (err.status === 401 || err.status === 403)) throw err;
        state.configs.set(id, null);
      }
    }
    return state.configs.get(id);
  }

  async function renderMachine(id) {
    const section = $("machine");
    if (!id) {
      section.hidden = true;
      return;
    }
    let health;
    try {
      health = await api("GET", `/v1/machines/${enc(id)}/health`);
    } catch (err) {
      if (err instanceof HttpError && err.status === 404) {
        showMessage(`Machine ${id} is not registered (HTTP 404).`, { source: "read" });
        state.selected = null;
        section.hidden = true;
        return;
      }
      throw err;
    }
    const config = await machineConfig(id);
    section.hidden = false;
    $("machine-title").textContent = `Machine ${id}`;
    const axes = Object.entries(health.health || {});
    $("machine-summary").textContent = health.t_last === null || health.t_last === undefined
      ? "No samples yet." : `Latest sample t = ${fmt(health.t_last, 6)} s.`;
    const summary = JSON.stringify(axes);
    if ($("machine-axes").dataset.summary !== summary) {
      $("machine-axes").dataset.summary = summary;
      $("machine-axes").replaceChildren(...axes.map(([axis, h]) => {
        const li = document.createElement("li");
        li.append(`Axis ${axis}: `, statusBadge(h.status));
        const detail = statusDetail(h);
        if (h.stale) li.append(` stale (latest trusted estimate at t = ${fmt(h.t_trusted, 6)} s)`);
        if (detail) li.append(` ${detail}`);
        return li;
      }));
    }

    // The alarm list (active ones, with the service's ids) and the machine's open alarms
    // (the monitor's ids, unique within the machine).
    const alarmsOf = state.alarms.filter((a) => (a.machine ?? id) === id);
    for (const a of health.alarms || []) {
      if (!alarmsOf.some((b) => b.id === a.id)) alarmsOf.push(a);
    }
    const specs = chartParameters(health, config);
    const charts = $("charts");
    if (charts.dataset.machine !== id) {
      charts.replaceChildren();
      charts.dataset.machine = id;
      state.rendered.charts.clear();
    }
    const wanted = new Set();
    const series = await Promise.all(specs.map(async (s) => {
      const parameter = `${s.base}_${s.axis}`;
      try {
        const q = `parameter=${enc(parameter)}&max_points=${MAX_POINTS}`;
        return seriesOf(await api("GET", `/v1/machines/${enc(id)}/estimates?${q}`), parameter);
      } catch (err) {
        if (err instanceof HttpError && (err.status === 401 || err.status === 403)) throw err;
        return { t: [], y: [], lo: null, hi: null, error: err.message };
      }
    }));
    specs.forEach((s, i) => {
      const parameter = `${s.base}_${s.axis}`;
      wanted.add(parameter);
      const own = alarmsOf.filter((a) => a.axis === s.axis &&
        (a.parameter === s.base || (a.parameter === "periodic" && s.base.startsWith("periodic"))));
      let baseline = s.info && s.info.baseline !== undefined ? s.info.baseline : null;
      if (baseline === null) {
        const withBase = own.find((a) => a.parameter === s.base && a.baseline !== undefined);
        baseline = withBase ? withBase.baseline : null;
      }
      const unit = series[i].unit || unitOf(s.base, s.axis, config);
      const spec = { parameter, series: series[i], baseline: Number(baseline ?? NaN),
        alarms: own, unit };
      const key = JSON.stringify(spec);
      let fig = charts.querySelector(`figure[data-parameter="${CSS.escape(parameter)}"]`);
      if (!fig) {
        fig = document.createElement("figure");
        fig.className = "chart";
        fig.dataset.parameter = parameter;
        const cap = document.createElement("figcaption");
        cap.textContent = `${parameter}${unit ? ` [${unit}]` : ""}`;
        fig.appendChild(cap);
        charts.appendChild(fig);
      }
      if (state.rendered.charts.get(`${id}/${parameter}`) === key) return;
      state.rendered.charts.set(`${id}/${parameter}`, key);
      fig.dataset.points = String(series[i].t.length);
      fig.dataset.tLast = series[i].t.length ? String(series[i].t[series[i].t.length - 1]) : "";
      fig.dataset.alarms = String(own.length);
      const old = fig.querySelector("svg, p.help");
      const node = series[i].error ? Object.assign(document.createElement("p"),
        { className: "help", textContent: `No series: ${series[i].error}` }) : drawChart(spec);
      if (old) old.replaceWith(node);
      else fig.appendChild(node);
    });
    for (const fig of [...charts.querySelectorAll("figure")]) {
      if (!wanted.has(fig.dataset.parameter)) fig.remove();
    }
  }

  // -- polling ----------------------------------------------------------------------------
  async function refresh() {
    if (!state.key) return;
    try {
      const [fleet, alarmDoc, machineDoc] = await Promise.all([
        api("GET", "/v1/health"),
        api("GET", "/v1/alarms"),
        api("GET", "/v1/machines"),
      ]);
      const alarms = asList(alarmDoc, "alarms", "items")
        .filter((a) => a.status !== "cleared")
        .sort((a, b) => Number(b.detected_at ?? b.onset ?? 0) - Number(a.detected_at ?? a.onset ?? 0));
      state.alarms = alarms;
      await Promise.all([...new Set(alarms.map((a) => a.machine).filter(Boolean))]
        .map((id) => machineConfig(id)));
      $("content").hidden = false;
      // A registered machine with no axis reported yet has no fleet entry: one row for it.
      const rows = fleetRows(fleet);
      for (const m of asList(machineDoc, "machines", "items")) {
        const mid = String(m.id ?? m.machine);
        if (!rows.some((r) => r.machine === mid)) {
          rows.push({ machine: mid, axis: "", status: "no_data", t_last: null, stale: false,
            open: 0, detail: "registered; no samples or estimates received yet" });
        }
      }
      rows.sort((a, b) => a.machine.localeCompare(b.machine) || a.axis.localeCompare(b.axis));
      renderFleet(rows);
      renderAlarms(alarms);
      await renderMachine(state.selected);
      if ($("message").dataset.source === "read") clearMessage();
      $("updated").textContent = `Updated ${new Date().toLocaleTimeString()}; ` +
        `refreshing every ${POLL_MS / 1000} s.`;
    } catch (err) {
      showMessage(explain(err, "read"), { source: "read" });
    }
  }

  async function loop() {
    if (!state.running) return;
    if (!document.hidden) await refresh();
    if (state.running) state.timer = setTimeout(loop, POLL_MS);
  }

  function start(key) {
    stop();
    state.key = key;
    state.configs.clear();
    state.running = true;
    loop();
  }

  function stop() {
    state.running = false;
    if (state.timer) clearTimeout(state.timer);
    state.timer = null;
  }

  function selectFromHash() {
    const m = /^#machine=(.+)$/.exec(window.location.hash);
    state.selected = m ? decodeURIComponent(m[1]) : null;
    state.rendered.fleet = "";
    if (state.running) refresh();
  }

  document.addEventListener("DOMContentLoaded", () => {
    $("key-form").addEventListener("submit", (ev) => {
      ev.preventDefault();
      const key = $("api-key").value.trim();
      if (!key) return;
      sessionStorage.setItem(KEY_STORAGE, key);
      $("api-key").value = "";
      clearMessage();
      start(key);
    });
    $("key-forget").addEventListener("click", () => {
      stop();
      sessionStorage.removeItem(KEY_STORAGE);
      state.key = null;
      $("content").hidden = true;
      showMessage("The key is forgotten; enter a key to see the fleet.", { ok: true });
      $("api-key").focus();
    });
    window.addEventListener("hashchange", selectFromHash);
    selectFromHash();
    const saved = sessionStorage.getItem(KEY_STORAGE);
    if (saved) start(saved);
    else $("api-key").focus();
  });
})();
