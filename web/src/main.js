// TDL mission control: plan composite tasks on the map, preview the allocation, start, watch.
import "./style.css";
import { Connection } from "./connection.js";
import { MissionMap, stateColor } from "./map.js";

const $ = (id) => document.getElementById(id);
const el = (tag, props = {}, ...children) => {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(props)) {
    if (k === "class") e.className = v;
    else if (k.startsWith("on")) e.addEventListener(k.slice(2), v);
    else if (k === "dataset") Object.assign(e.dataset, v);
    else e.setAttribute(k, v);
  }
  for (const c of children) e.append(c instanceof Node ? c : document.createTextNode(String(c)));
  return e;
};

const params = new URLSearchParams(location.hash.slice(1));
const token = params.get("token") || sessionStorage.getItem("tdl-token");
if (params.get("token")) {
  sessionStorage.setItem("tdl-token", params.get("token"));
  history.replaceState(null, "", location.pathname); // the token leaves the address bar
}

const state = {
  tasks: [], robots: new Map(), missions: new Map(), planned: [], selected: null, control: false,
  preview: null, map: null, events: [], seq: 0, counters: {}, open: null,
};
window.tdl = state; // for tests and the console

const conn = new Connection({
  onState(s, wait) {
    const c = $("conn");
    c.textContent = s === "connected" ? "connected" : s === "reconnecting" ? `reconnecting in ${(wait / 1000).toFixed(1)} s` : s;
    c.className = "conn" + (s === "connected" ? " up" : "");
    c.dataset.state = s;
  },
  onMessage(m) {
    if (m.type === "welcome") welcome(m);
    else if (m.type === "snapshot") snapshot(m);
    else if (m.type === "robots") robots(m.robots);
    else if (m.type === "missions") missions(m.missions);
    else if (m.type === "events") addEvents(m.events);
    else if (m.type === "world") state.map && state.map.setBall(m.ball);
    else if (m.type === "error") addEvents([{ text: `server: ${m.code}: ${m.reason}` }]);
  },
});

function welcome(m) {
  state.control = m.control;
  state.tasks = m.tasks;
  if (!state.map) {
    state.map = new MissionMap($("map"), { field: m.field, tiles: m.tiles });
    state.map.onClick = place;
  }
  renderPalette();
  renderPlanned();
}

function snapshot(m) {
  state.robots = new Map();
  state.missions = new Map();
  robots(m.robots);
  missions(m.missions);
  if (m.ball) state.map.setBall(m.ball);
  $("events").replaceChildren();
  addEvents(m.events);
  conn.request({ type: "hello", token: token || null }).then((r) => setControl(r.control), () => setControl(false));
}

function setControl(on) {
  state.control = on;
  $("mode").textContent = on ? "control" : "view only (open the URL tdl serve printed, with its token)";
  $("mode").dataset.control = on ? "yes" : "no";
  renderPlanned();
}

// ------------------------------------------------------------------ palette and planning
function renderPalette() {
  const ul = $("palette");
  ul.replaceChildren();
  for (const t of state.tasks) {
    const li = el("li", { class: state.selected === t.name ? "selected" : "", dataset: { task: t.name },
      onclick: () => { state.selected = state.selected === t.name ? null : t.name; renderPalette(); } },
      el("b", {}, t.name), el("div", { class: "subs" },
        t.tasks.map((s) => `${s.name}: ${s.actions.join(", ")} — capable: ${s.capable_robots.join(", ") || "none"}`).join(" · ")));
    ul.append(li);
  }
}

function place(lat, lng) {
  if (!state.selected) return;
  state.counters[state.selected] = (state.counters[state.selected] || 0) + 1; // ids are never reused
  const n = state.counters[state.selected];
  state.seq += 1;
  state.planned.push({ key: `p${state.seq}`, id: `${state.selected}-${n}`, name: state.selected, lat, lng });
  planChanged();
}

function planChanged() {
  state.map.setPlanned(state.planned, (key, lat, lng) => {
    const p = state.planned.find((q) => q.key === key);
    if (p) { p.lat = lat; p.lng = lng; planChanged(); }
  });
  renderPlanned();
  schedulePreview();
}

let previewTimer = null;
function schedulePreview() {
  clearTimeout(previewTimer);
  state.preview = null;
  if (!state.planned.length) { renderPlanned(); return; }
  previewTimer = setTimeout(async () => {
    const asked = JSON.stringify(state.planned);
    try {
      const r = await conn.request({ type: "preview", composite_tasks: state.planned.map(({ id, name, lat, lng }) => ({ id, name, lat, lng })) });
      if (asked === JSON.stringify(state.planned)) { state.preview = r.preview; renderPlanned(); }
    } catch (e) {
      $("preview-note").textContent = `preview failed: ${e.reason || e}`;
    }
  }, 150);
}

function renderPlanned() {
  const ul = $("planned");
  ul.replaceChildren();
  const pv = state.preview;
  for (const p of state.planned) {
    const li = el("li", { dataset: { planned: p.id } },
      el("div", { class: "row" }, el("b", {}, `${p.id}`), el("span", {}, `${p.lat.toFixed(6)}, ${p.lng.toFixed(6)}`),
        el("button", { title: "remove", dataset: { remove: p.id }, onclick: () => { state.planned = state.planned.filter((q) => q !== p); planChanged(); } }, "✕")));
    if (pv) {
      const mine = pv.assignments.filter((a) => a.composite_task === p.id);
      const bad = pv.unassigned.find((u) => u.composite_task === p.id);
      for (const a of mine) li.append(el("div", { class: "pv", dataset: { preview: "assignment" } }, `${a.task} → ${a.robot} (${a.cost.toFixed(1)} m)`));
      if (bad) li.append(el("div", { class: "pv bad", dataset: { preview: "unassigned" } }, `cannot be served: ${bad.reason} — ${bad.detail}`));
    }
    ul.append(li);
  }
  $("preview-note").textContent = !state.planned.length ? "" : pv ? `preview over ${pv.robots_considered.length} robot(s); the auction decides` : "computing the preview…";
  $("start").disabled = !state.planned.length || !state.control;
}

$("start").addEventListener("click", async () => {
  const items = state.planned.map(({ id, name, lat, lng }) => ({ id, name, lat, lng }));
  $("start").disabled = true;
  try {
    const r = await conn.request({ type: "submit", composite_tasks: items });
    addEvents([{ text: `submitted mission ${r.mission}` }]);
    state.planned = [];
    planChanged();
  } catch (e) {
    addEvents([{ text: `submit refused: ${e.reason || e}` }]);
    renderPlanned();
  }
});

// ------------------------------------------------------------------ live state
function robots(list) {
  for (const r of list) state.robots.set(r.name, r);
  if (state.map) state.map.setRobots(list);
  renderRobots();
  if (state.map) state.map.setMissions([...state.missions.values()]);
}

// The table keeps one row per robot and refills its cells: heartbeats arrive many times a second
// (more in an unpaced simulation), and rows rebuilt at each one could not be clicked (a click
// landed on a row already replaced).
function renderRobots() {
  const body = $("robots").querySelector("tbody");
  const old = new Map([...body.children].map((tr) => [tr.dataset.robot ? `r:${tr.dataset.robot}` : `d:${tr.dataset.details}`, tr]));
  const rows = [];
  for (const r of [...state.robots.values()].sort((a, b) => a.name.localeCompare(b.name))) {
    const doing = r.assignment ? `${r.assignment.key} step ${r.assignment.done + 1}` : r.error || "";
    const tr = old.get(`r:${r.name}`) || el("tr", { dataset: { robot: r.name },
      onclick: () => { state.open = state.open === r.name ? null : r.name; renderRobots(); } });
    tr.dataset.state = r.state;
    tr.title = `actions: ${r.actions.join(", ")}`;
    tr.replaceChildren(
      el("td", {}, el("span", { class: "dot", style: `background:${stateColor(r.state)}` }), r.name + (r.role === "leader" ? " ★" : "")),
      el("td", {}, r.kind || "-"), el("td", {}, r.state), el("td", {}, `${r.age.toFixed(1)} s`), el("td", {}, doing));
    rows.push(tr);
    if (state.open === r.name) {
      const where = r.position ? `${r.position.lat.toFixed(6)}, ${r.position.lng.toFixed(6)}` : "unknown";
      const details = old.get(`d:${r.name}`) || el("tr", { class: "details", dataset: { details: r.name } });
      details.replaceChildren(el("td", { colspan: "5" },
        `actions: ${r.actions.join(", ") || "none"} · position ${where} · ${r.role || "member"} of term ${r.term ?? "-"}` +
        (r.error ? ` · error: ${r.error}` : "")));
      rows.push(details);
    }
  }
  // move rows only when the order changed (a robot joined or left, a panel opened or closed)
  if (rows.length !== body.children.length || rows.some((tr, i) => body.children[i] !== tr)) body.replaceChildren(...rows);
}

function missions(list) {
  for (const m of list) state.missions.set(m.id, m);
  renderMissions();
  if (state.map) state.map.setMissions([...state.missions.values()]);
}

function renderMissions() {
  const box = $("missions");
  box.replaceChildren();
  const all = [...state.missions.values()].sort((a, b) => (b.submitted || 0) - (a.submitted || 0));
  for (const m of all) {
    const div = el("div", { class: "mission", dataset: { mission: m.id, status: m.status } },
      el("div", { class: "head" }, el("b", {}, m.id), el("span", { class: `status ${m.status}` }, m.status),
        m.status === "running" && state.control ? el("button", { dataset: { cancel: m.id }, onclick: () => cancel(m.id) }, "cancel") : ""));
    for (const c of m.composites) {
      const cd = el("div", { class: "comp", dataset: { composite: c.id, status: c.status } },
        el("div", { class: "head" }, el("span", { class: "name" }, `${c.id} (${c.name})`), el("span", { class: `status ${c.status}` }, c.status),
          ["queued", "running", "unallocatable"].includes(c.status) && state.control
            ? el("button", { dataset: { cancel: `${m.id}/${c.id}` }, onclick: () => cancel(m.id, c.id) }, "cancel") : ""));
      if (c.reason) cd.append(el("div", { class: "reason" }, `${c.reason}: ${c.detail}`));
      for (const t of c.tasks) {
        const steps = t.steps.map((s) => el("span", { class: `step ${s.state}`, title: s.state }, s.name));
        cd.append(el("div", { class: "task", dataset: { task: t.name, status: t.status } },
          `${t.name}: `, el("span", { class: `status ${t.status}` }, t.status), ` ${t.robot || "-"}${t.cost != null ? ` (${t.cost.toFixed(1)} m)` : ""}${t.attempts > 1 ? `, attempt ${t.attempts}` : ""} `, ...steps));
      }
      div.append(cd);
    }
    box.append(div);
  }
}

async function cancel(mission, composite) {
  try {
    await conn.request({ type: "cancel", mission, ...(composite ? { composite } : {}) });
  } catch (e) {
    addEvents([{ text: `cancel refused: ${e.reason || e}` }]);
  }
}

function addEvents(events) {
  const ol = $("events");
  for (const e of events) {
    const t = e.at ? new Date(e.at * 1000).toLocaleTimeString() : new Date().toLocaleTimeString();
    ol.prepend(el("li", { dataset: { kind: e.kind || "local" } }, `${t} ${e.text}`));
  }
  while (ol.children.length > 300) ol.lastChild.remove();
}

// ------------------------------------------------------------------ history
function showTab(which) {
  $("live-pane").hidden = which !== "live";
  $("history-pane").hidden = which !== "history";
  $("tab-live").classList.toggle("active", which === "live");
  $("tab-history").classList.toggle("active", which === "history");
  if (which === "history") loadHistory();
}
$("tab-live").addEventListener("click", () => showTab("live"));
$("tab-history").addEventListener("click", () => showTab("history"));
$("history-refresh").addEventListener("click", loadHistory);

async function loadHistory() {
  const body = $("history").querySelector("tbody");
  try {
    const r = await conn.request({ type: "history", limit: 100 });
    body.replaceChildren();
    for (const h of r.history) {
      body.append(el("tr", { dataset: { history: h.id, status: h.status }, onclick: () => loadMission(h.id) },
        el("td", {}, new Date(h.submitted_at * 1000).toLocaleString()), el("td", {}, h.id), el("td", {}, h.status),
        el("td", {}, h.composites), el("td", {}, h.events)));
    }
  } catch (e) {
    body.replaceChildren(el("tr", {}, el("td", {}, `history unavailable: ${e.reason || e}`)));
  }
}

async function loadMission(id) {
  const box = $("history-detail");
  try {
    const r = await conn.request({ type: "mission", mission: id });
    const m = r.mission;
    box.replaceChildren(el("h2", {}, `${m.id}: ${m.status}`),
      el("ul", {}, ...m.attempts.map((a) => el("li", {}, `${a.composite}/${a.task} → ${a.robot} (${a.cost == null ? "-" : a.cost.toFixed(1)} m): ${a.outcome || "running"}${a.reason ? " — " + a.reason : ""}`))),
      el("ol", { class: "events" }, ...m.events.map((e) => el("li", {}, `${new Date(e.at * 1000).toLocaleTimeString()} ${e.text}`))));
  } catch (e) {
    box.replaceChildren(el("p", {}, `mission unavailable: ${e.reason || e}`));
  }
}
