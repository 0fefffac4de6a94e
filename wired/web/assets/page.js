// The operator's page: draws /api/cell as SVG, laid out by layout.js (ELK), and follows the
// cell on /api/stream: the whole document once, then numbered deltas. A delta that only
// changes states recolours what is drawn (the layout does not move); one that changes what
// is drawn (machines, capabilities, wires) lays the cell out again. A delta whose base is
// not the version held means one was missed: the page reconnects and gets the whole.
// Plain JavaScript, no network beyond the daemon: plant networks are offline.
"use strict";
(function () {
  const W = 240, HEAD = 24, ROW = 19, PAD = 16, INDENT = 10;
  const GROUP_W = 240, GROUP_H = 64;
  const TOKEN_KEY = "wired.editToken";
  const EVENT_LIMIT = 100;
  const CALL_EVENTS = new Set(["wire.applied", "wire.failed"]);
  const $ = (id) => document.getElementById(id);
  const graph = $("graph");
  let cell = null, seq = 0, picked = null, preview = null, query = "";
  let shapeKey = "", layoutRun = 0, drawing = null, view = null, resyncs = 0, stream = null;
  const collapsedGroups = new Set(), collapsedActors = new Set();
  let els = { caps: new Map(), wires: new Map(), machines: new Map(), groups: new Map() };

  // The edit token of the link wired run printed (#token=...): kept for this tab only, and
  // taken out of the address bar (and so out of bookmarks and screen shares). The fragment
  // never reaches a server; the token goes to the daemon only as Authorization: Bearer.
  function keepToken() {
    const found = /(?:^#|&)token=([^&]*)/.exec(location.hash);
    if (!found) return;
    if (found[1]) sessionStorage.setItem(TOKEN_KEY, decodeURIComponent(found[1]));
    history.replaceState(null, "", location.pathname + location.search);
  }
  function editToken() { return $("token").value.trim() || sessionStorage.getItem(TOKEN_KEY) || ""; }

  const ESCAPES = { "&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;", "'": "&#39;" };
  const esc = (text) => String(text).replace(/[&<>"']/g, (c) => ESCAPES[c]);
  const attrs = (a) => Object.entries(a).map(([k, v]) => ` ${k}="${esc(v)}"`).join("");
  function li(parent, text, cls) {
    const item = document.createElement("li");
    item.textContent = text;
    if (cls) item.className = cls;
    parent.appendChild(item);
    return item;
  }
  const wireKey = (w) => `${w.required} ${w.provider}`;
  const serverOf = (ref) => ref.split("/")[0];

  // ------------------------------------------------------------------ rows of a machine

  // The machine's rows: its actors nested as discovery found them (a collapsed actor shows
  // one row), each actor's required then provided capabilities. `anchor` maps each
  // capability to the row its wires attach to (its own, or its collapsed actor's).
  function rowsOf(server) {
    const rows = [], anchor = {};
    const known = new Map((server.actors || []).map((a) => [a.id, a]));
    const children = new Map();
    for (const a of server.actors || []) {
      const key = a.parent && known.has(a.parent) ? a.parent : "";
      if (!children.has(key)) children.set(key, []);
      children.get(key).push(a);
    }
    const capsOf = new Map();
    for (const c of server.capabilities) {
      const key = known.has(c.actor) ? c.actor : `?${c.actor}`;
      if (!capsOf.has(key)) capsOf.set(key, []);
      capsOf.get(key).push(c);
    }
    const nested = (server.actors || []).length > 1;
    function caps(list, depth, hiddenAt) {
      const ordered = [...list.filter((c) => !c.provided), ...list.filter((c) => c.provided)];
      for (const c of ordered) {
        if (hiddenAt !== null) { anchor[c.ref] = hiddenAt; continue; }
        anchor[c.ref] = rows.length;
        rows.push({ cap: c, depth });
      }
    }
    function actor(a, depth, hiddenAt) {
      const key = `${server.name} ${a.id}`;
      let inner = hiddenAt;
      if (nested && hiddenAt === null) {
        const below = countCaps(a);
        rows.push({ actor: a, depth, key, collapsed: collapsedActors.has(key), count: below });
        if (collapsedActors.has(key)) inner = rows.length - 1;
      }
      const d = nested ? depth + 1 : depth;
      caps(capsOf.get(a.id) || [], d, inner);
      for (const child of children.get(a.id) || []) actor(child, d, inner);
    }
    function countCaps(a) {
      return (capsOf.get(a.id) || []).length + (children.get(a.id) || []).reduce((n, c) => n + countCaps(c), 0);
    }
    for (const root of children.get("") || []) actor(root, 0, null);
    // Capabilities of actors discovery did not describe (a server remembered while down).
    for (const [key, list] of capsOf) {
      if (!key.startsWith("?")) continue;
      const actorId = key.slice(1);
      if (capsOf.size > 1 && actorId) rows.push({ actor: { id: actorId, name: actorId.split(/[;=]/).pop() }, depth: 0, key: "" });
      caps(list, 0, null);
    }
    if (!rows.length) rows.push({ note: server.up ? "no capabilities" : "not seen: down" });
    return { rows, anchor, height: HEAD + rows.length * ROW + 6 };
  }
  const rowY = (r) => HEAD + 3 + r * ROW + 9;

  // ------------------------------------------------------------------ the layout model

  function groupOf(server) { return server.group || null; }

  // What is drawn, as units (machines, collapsed groups) and edges (wires, several between
  // the same ends of a collapsed group counted in one) for layout.js.
  function model() {
    const units = [], edges = new Map(), rowsByServer = new Map(), unitOf = new Map();
    const groupUnits = new Map();
    cell.servers.forEach((s, order) => {
      const g = groupOf(s);
      if (g && collapsedGroups.has(g)) {
        unitOf.set(s.name, `group:${g}`);
        if (!groupUnits.has(g)) {
          groupUnits.set(g, true);
          const hinted = cell.servers.find((x) => x.group === g && x.position);
          units.push({ id: `group:${g}`, w: GROUP_W, h: GROUP_H, group: null, order, position: hinted ? hinted.position : null });
        }
        return;
      }
      const rows = rowsOf(s);
      rowsByServer.set(s.name, rows);
      unitOf.set(s.name, s.name);
      units.push({ id: s.name, w: W, h: rows.height, group: g, order, position: s.position || null });
    });
    function end(ref) {
      const server = serverOf(ref);
      const unit = unitOf.get(server);
      if (!unit) return null;
      const rows = rowsByServer.get(server);
      if (!rows) return { unit, y: null };
      const row = rows.anchor[ref];
      return { unit, y: row === undefined ? HEAD / 2 : rowY(row) };
    }
    for (const w of cell.wires) {
      const from = end(w.provider), to = end(w.required);
      if (!from || !to) continue;
      if (from.unit === to.unit && from.unit.startsWith("group:")) continue;
      const hint = WiredLayout.compass(w.required.split("/")[1]);
      const bundled = from.y === null || to.y === null;
      const id = bundled ? `bundle ${from.unit} ${from.y} ${to.unit} ${to.y}` : `wire ${wireKey(w)}`;
      if (!edges.has(id)) edges.set(id, { id, from, to, hint, reverse: hint === "EAST", wires: [] });
      edges.get(id).wires.push(w);
    }
    return { units, edges: [...edges.values()], rowsByServer, unitOf };
  }

  function shapeOf() {
    return JSON.stringify([
      cell.servers.map((s) => [s.name, s.group, s.position, s.capabilities.map((c) => c.ref), (s.actors || []).map((a) => [a.id, a.parent])]),
      // Sorted: a delta that drops a wire and brings it back moves it to the end of the list,
      // which changes nothing drawn (and must not lay the cell out again).
      cell.wires.map(wireKey).sort(),
      [...collapsedGroups].sort(), [...collapsedActors].sort(),
    ]);
  }

  // ------------------------------------------------------------------ drawing

  // Timed for the benchmark: the layout (ELK in its worker), the markup built, and the next
  // frame (the browser's style, layout and paint of it): `drawnAt` is when it is on screen.
  const nextFrame = () => new Promise((resolve) => requestAnimationFrame(() => setTimeout(resolve, 0)));
  async function relayout() {
    const run = ++layoutRun;
    const began = performance.now();
    const m = model();
    const laid = await WiredLayout.compute({ units: m.units, edges: m.edges });
    if (run !== layoutRun) return;  // a newer layout is under way
    const laidAt = performance.now();
    draw(m, laid);
    const built = performance.now();
    await nextFrame();
    const drawn = performance.now();
    graph.dataset.layoutMs = String(Math.round(laidAt - began));
    graph.dataset.drawMs = String(Math.round(built - laidAt));
    graph.dataset.paintMs = String(Math.round(drawn - built));
    graph.dataset.drawnAt = String(Math.round(drawn));
    graph.dataset.drawn = String(Number(graph.dataset.drawn || 0) + 1);
    const compiled = WiredLayout.ready();
    if (compiled) compiled.then((at) => { graph.dataset.elkReadyAt = String(at); });
  }

  // The drawing is written as one piece of SVG markup and parsed once (innerHTML): at 200
  // machines that is about 5,300 elements, several times faster than one createElementNS
  // and its setAttribute calls each. Clicks and keys are handled once, on the drawing
  // (see `act`), not by a listener per capability.
  function draw(m, laid) {
    const width = laid.width + 2 * PAD, height = laid.height + 2 * PAD;
    const firstDrawing = drawing === null;
    drawing = { width, height, laid, m, detailed: false };
    const byName = new Map(cell.servers.map((s) => [s.name, s]));
    const groups = [], machines = [], wires = [], labels = [];
    for (const [name, r] of Object.entries(laid.groups)) { groups.push(groupBox(name, r, false)); labels.push(groupLabel(name, r)); }
    for (const u of m.units) {
      const r = laid.units[u.id];
      if (u.id.startsWith("group:")) { machines.push(groupBox(u.id.slice(6), r, true)); labels.push(groupLabel(u.id.slice(6), r)); }
      else machines.push(machine(byName.get(u.id), r));
    }
    for (const e of m.edges) {
      const points = laid.edges[e.id];
      if (!points || !points.length) continue;
      const d = "M" + points.map(([x, y]) => `${x},${y}`).join(" L");
      if (e.id.startsWith("wire ")) {
        const w = e.wires[0];
        wires.push(`<path d="${d}"${attrs({ "data-required": w.required, "data-provider": w.provider })}><title></title></path>`);
      } else {
        const [mx, my] = points[Math.floor(points.length / 2)];
        const n = e.wires.length;
        wires.push(`<g class="bundle" data-count="${n}"><path d="${d}" class="bundle"></path>`
          + `<text x="${mx + 4}" y="${my - 4}" class="count">${n} wire${n === 1 ? "" : "s"}</text>`
          + `<title>${esc(e.wires.map((w) => `${w.required} → ${w.provider}: ${w.state}`).join("\n"))}</title></g>`);
      }
    }
    graph.innerHTML = `<rect class="drawing" data-testid="drawing" x="0" y="0" width="${width}" height="${height}"></rect>`
      + `<g id="scene" transform="translate(${PAD},${PAD})"><g class="groups">${groups.join("")}</g>`
      + `<g class="machines">${machines.join("")}</g><g class="wires">${wires.join("")}</g>`
      + `<g class="labels">${labels.join("")}</g></g>`;
    els = { caps: new Map(), wires: new Map(), machines: new Map(), groups: new Map() };
    for (const g of graph.querySelectorAll("g.machine")) els.machines.set(g.dataset.server, g);
    for (const g of graph.querySelectorAll("g.cap")) els.caps.set(g.dataset.ref, g);
    for (const g of graph.querySelectorAll("g.group")) els.groups.set(g.dataset.group, g);
    for (const p of graph.querySelectorAll("path[data-required]")) els.wires.set(wireKey({ required: p.dataset.required, provider: p.dataset.provider }), p);
    graph.dataset.width = String(width);
    graph.dataset.height = String(height);
    if (firstDrawing || !view) fit(); else setView(view);
    if (!drawing.detailed) updateStates();  // (addDetail, when near, has)
    highlight(false);
  }

  function groupBox(name, r, collapsed) {
    const members = cell.servers.filter((s) => s.group === name).length;
    return `<g${attrs({ class: `group${collapsed ? " collapsed" : ""}`, "data-group": name })} transform="translate(${r.x},${r.y})">`
      + `<rect class="gbox" width="${r.w}" height="${r.h}" rx="6"></rect>`
      + `<g${attrs({ class: "ghead", tabindex: "0", role: "button", "aria-label": `${collapsed ? "expand" : "collapse"} group ${name}` })}>`
      + `<rect class="ghead" width="${r.w}" height="24" rx="6"></rect>`
      + `<text class="gname" x="10" y="16">${collapsed ? "▸" : "▾"} ${esc(name)}</text>`
      + `<text class="gcount" x="${r.w - 10}" y="16" text-anchor="end">${members} machines</text></g>`
      + (collapsed ? `<text class="gwires" x="10" y="46" data-testid="group-wires"></text>` : "")
      + "</g>";
  }
  // The group's name written large across its box, over its machines, shown only when the
  // view is far out (at 200 machines' fit, 12-pixel words are 2 pixels high): the line then
  // reads by group.
  function groupLabel(name, r) {
    const big = Math.max(14, Math.min(r.w / 7, r.h / 3));
    return `<text class="glabel"${attrs({ "data-group": name })} x="${r.x + r.w / 2}" y="${r.y + r.h / 2}" font-size="${big.toFixed(0)}" text-anchor="middle" dominant-baseline="middle">${esc(name)}</text>`;
  }

  // A machine's box, head and name. Its rows (actors, capabilities) are written by
  // `rowsMarkup` once the view is near enough to read them (see `setView`): far out, 200
  // machines are about 1,800 elements to draw instead of 5,300.
  function machine(server, r) {
    return `<g class="machine"${attrs({ "data-server": server.name })} transform="translate(${r.x},${r.y})">`
      + `<rect class="box" width="${W}" height="${r.h}" rx="4"></rect><rect class="head" width="${W}" height="${HEAD}" rx="4"></rect>`
      + `<text class="name" x="8" y="16">${esc(server.name)}</text>`
      + `<text class="badge" x="${W - 8}" y="16" text-anchor="end" data-testid="server-state"></text><title></title></g>`;
  }

  function rowsMarkup(layout) {
    const out = [];
    layout.rows.forEach((row, i) => {
      const ry = HEAD + 3 + i * ROW;
      const x0 = 8 + (row.depth || 0) * INDENT;
      if (row.actor) {
        const words = `${row.key ? (row.collapsed ? "▸ " : "▾ ") : ""}actor ${row.actor.name}${row.collapsed ? ` (${row.count})` : ""}`;
        const toggle = row.key ? attrs({ tabindex: "0", role: "button", "data-key": row.key }) : "";
        out.push(`<g class="actor-row"${attrs({ "data-actor": row.actor.id })}${toggle}><text class="actor" x="${x0}" y="${ry + 13}">${esc(words)}</text></g>`);
        return;
      }
      if (row.note) { out.push(`<text class="actor" x="${x0}" y="${ry + 13}">${esc(row.note)}</text>`); return; }
      const c = row.cap;
      const kind = c.provided ? "provided" : "required";
      const mx = x0 + 6;
      const marker = c.provided
        ? `<circle class="prov" cx="${mx}" cy="${ry + 9}" r="7"></circle><text class="marker" x="${mx}" y="${ry + 12}" text-anchor="middle">P</text>`
        : `<rect class="req" x="${mx - 7}" y="${ry + 2}" width="14" height="14"></rect><text class="marker" x="${mx}" y="${ry + 12}" text-anchor="middle">R</text>`;
      // Only a required row is picked, hovered or focused: only it has a row to colour.
      const pick = c.provided ? "" : attrs({ tabindex: "0", role: "button", "aria-label": `wire ${c.ref}: pick a provider` });
      const band = c.provided ? "" : `<rect class="row" x="2" y="${ry}" width="${W - 4}" height="${ROW - 1}"></rect>`;
      out.push(`<g class="cap ${kind}"${attrs({ "data-ref": c.ref, "data-kind": kind })}${pick}>${band}${marker}`
        + `<text class="id" x="${mx + 12}" y="${ry + 13}">${esc(c.id)}</text>`
        + `<text class="type" x="${W - 8}" y="${ry + 13}" text-anchor="end"></text><title></title></g>`);
    });
    return out.join("");
  }

  // The machines' rows, written once the view is near (and at once on a small cell).
  function addDetail() {
    if (!drawing || drawing.detailed) return;
    drawing.detailed = true;
    for (const [name, rows] of drawing.m.rowsByServer) {
      const g = els.machines.get(name);
      if (g) g.insertAdjacentHTML("beforeend", rowsMarkup(rows));
    }
    for (const g of graph.querySelectorAll("g.cap")) els.caps.set(g.dataset.ref, g);
    updateStates();
    if (query) highlight(false);  // updateStates wrote the machines' classes afresh
  }

  // A click, Enter or Space on the drawing: a required capability opens the editor, a
  // group's header or an actor folds. True when something was done.
  function act(target) {
    const node = target.closest ? target : target.parentElement;
    if (!node) return false;
    const cap = node.closest("g.cap.required");
    if (cap) { openPick(cap.dataset.ref); return true; }
    const head = node.closest("g.ghead");
    if (head) { toggle(collapsedGroups, head.parentElement.dataset.group); return true; }
    const actor = node.closest("g.actor-row[data-key]");
    if (actor) { toggle(collapsedActors, actor.dataset.key); return true; }
    return false;
  }
  function toggle(set, key) {
    if (set.has(key)) set.delete(key); else set.add(key);
    rerender();
  }
  graph.addEventListener("click", (ev) => act(ev.target));
  graph.addEventListener("keydown", (ev) => {
    if ((ev.key === "Enter" || ev.key === " ") && act(ev.target)) ev.preventDefault();
  });

  // States, colours and words of what is drawn: all a delta that keeps the shape changes.
  // `touched` (a delta's servers and wires): only those, and the machines whose attention
  // changed, are redrawn; without it, everything.
  let attentionBefore = new Set();
  function updateStates(touched) {
    const wires = new Map(cell.wires.map((w) => [wireKey(w), w]));
    const attention = new Set();
    for (const w of cell.wires) {
      if (w.state !== "ok") { attention.add(serverOf(w.required)); attention.add(serverOf(w.provider)); }
    }
    for (const s of cell.servers) if (!s.up) attention.add(s.name);
    let names = null, keys = null;
    if (touched) {
      names = new Set(touched.servers);
      for (const n of attention) if (!attentionBefore.has(n)) names.add(n);
      for (const n of attentionBefore) if (!attention.has(n)) names.add(n);
      keys = new Set(touched.wires);
    }
    attentionBefore = attention;
    const byName = new Map(cell.servers.map((s) => [s.name, s]));
    for (const s of names ? [...names].map((n) => byName.get(n)).filter(Boolean) : cell.servers) {
      const g = els.machines.get(s.name);
      if (!g) continue;
      const up = s.up ? "up" : "down";
      g.setAttribute("class", `machine ${up}${attention.has(s.name) ? " attention" : ""}`);
      g.dataset.up = String(s.up);
      g.querySelector("[data-testid='server-state']").textContent = s.suspended ? "suspended" : (s.up ? "● up" : "✕ down");
      g.querySelector(":scope > title").textContent = `${s.name} ${s.endpoint} (${up}${s.remembered ? ", as last seen" : ""})${s.group ? `\ngroup ${s.group}` : ""}`;
      for (const c of s.capabilities) {
        const cg = els.caps.get(c.ref);
        if (!cg) continue;
        const kind = c.provided ? "provided" : "required";
        cg.setAttribute("class", `cap ${kind}${picked === c.ref ? " selected" : ""}`);
        cg.dataset.state = c.state || "";
        const note = c.provided ? `${c.typeName}${c.maxWirings ? ` ${c.consumers}/${c.maxWirings}` : ""}` : (c.state === "ok" ? c.typeName : c.state === "drift" ? c.reason : c.state);
        const type = cg.querySelector("text.type");
        type.textContent = note.length > 16 ? note.slice(0, 15) + "…" : note;
        type.setAttribute("class", `type ${c.state || ""}`);
        cg.querySelector("title").textContent = `${c.ref} (${kind}, ${c.type})${c.message ? "\n" + c.message : ""}`;
      }
    }
    for (const [key, path] of els.wires) {
      if (keys && !keys.has(key)) continue;
      const w = wires.get(key);
      if (!w) continue;
      path.setAttribute("class", `wire ${w.state}${w.missing ? " missing" : ""}`);
      path.dataset.state = w.state;
      path.querySelector("title").textContent = `${w.required} → ${w.provider}: ${w.state}${w.reason ? " (" + w.reason + ")" : ""}${w.missing ? ", the spec's wire, not in the cell" : ""}`;
    }
    const groupsTouched = names ? new Set([...names].map((n) => (byName.get(n) || {}).group)) : null;
    const tally = new Map();  // group -> its wires, those not ok, its machines down
    const count = (group) => {
      if (!tally.has(group)) tally.set(group, { wires: 0, bad: 0, down: 0 });
      return tally.get(group);
    };
    for (const w of cell.wires) {
      const ends = new Set([(byName.get(serverOf(w.required)) || {}).group, (byName.get(serverOf(w.provider)) || {}).group]);
      for (const group of ends) {
        if (!group || !els.groups.has(group)) continue;
        const t = count(group);
        t.wires += 1;
        if (w.state !== "ok") t.bad += 1;
      }
    }
    for (const s of cell.servers) if (s.group && !s.up) count(s.group).down += 1;
    for (const [name, g] of els.groups) {
      if (groupsTouched && !groupsTouched.has(name) && !g.classList.contains("collapsed")) continue;
      const { wires: inside, bad, down } = tally.get(name) || { wires: 0, bad: 0, down: 0 };
      g.classList.toggle("attention", bad > 0 || down > 0);
      const words = g.querySelector("[data-testid='group-wires']");
      if (words) {
        words.textContent = `${inside} wires${bad ? ` · ${bad} not ok` : " · all ok"}${down ? ` · ${down} down` : ""}`;
        g.dataset.wires = String(inside);
        g.dataset.notOk = String(bad);
      }
    }
  }

  // ------------------------------------------------------------------ zoom, pan, focus

  // The pane's size, kept (a ResizeObserver follows it): asking the browser for it after
  // the drawing changed would make it lay out thousands of elements there and then.
  let pane = null;
  function paneSize() {
    if (!pane) { const r = graph.getBoundingClientRect(); pane = { width: r.width, height: r.height }; }
    return pane;
  }
  new ResizeObserver((entries) => {
    const r = entries[entries.length - 1].contentRect;
    if (pane && r.width === pane.width && r.height === pane.height) return;
    pane = { width: r.width, height: r.height };
    if (view) setView(view);
  }).observe(graph);
  paneSize();

  // Far out (words under about 5 pixels), the drawing leaves out the capabilities' words and
  // writes each group's name across its box: the line reads by group, and the browser lays
  // out a few dozen words instead of thousands.
  const FAR = 0.42;
  function setView(v) {
    const { width, height } = paneSize();
    const aspect = width / Math.max(1, height);
    let { x, y, w, h } = v;
    if (w / h > aspect) { const nh = w / aspect; y -= (nh - h) / 2; h = nh; } else { const nw = h * aspect; x -= (nw - w) / 2; w = nw; }
    view = { x, y, w, h };
    graph.setAttribute("viewBox", `${x} ${y} ${w} ${h}`);
    graph.dataset.zoom = (width / w).toFixed(3);
    const far = width / w < FAR;
    graph.classList.toggle("far", far);
    if (!far) addDetail();
  }
  function fit() { if (drawing) setView({ x: 0, y: 0, w: drawing.width, h: drawing.height }); }
  function zoom(factor, cx, cy) {
    if (!view) return;
    const w = Math.min(Math.max(view.w * factor, 80), Math.max(drawing.width, drawing.height) * 4);
    const k = w / view.w;
    const px = cx === undefined ? view.x + view.w / 2 : cx, py = cy === undefined ? view.y + view.h / 2 : cy;
    setView({ x: px - (px - view.x) * k, y: py - (py - view.y) * k, w, h: view.h * k });
  }
  function toScene(ev) {
    const pane = graph.getBoundingClientRect();
    return [view.x + ((ev.clientX - pane.left) / pane.width) * view.w, view.y + ((ev.clientY - pane.top) / pane.height) * view.h];
  }
  graph.addEventListener("wheel", (ev) => { ev.preventDefault(); const [x, y] = toScene(ev); zoom(ev.deltaY > 0 ? 1.2 : 1 / 1.2, x, y); }, { passive: false });
  let dragging = null;
  graph.addEventListener("pointerdown", (ev) => {
    if (ev.target.closest && ev.target.closest(".cap.required, .ghead, .actor-row")) return;
    dragging = { x: ev.clientX, y: ev.clientY, view: { ...view } };
    graph.setPointerCapture(ev.pointerId);
  });
  graph.addEventListener("pointermove", (ev) => {
    if (!dragging) return;
    const k = dragging.view.w / paneSize().width;
    setView({ ...dragging.view, x: dragging.view.x - (ev.clientX - dragging.x) * k, y: dragging.view.y - (ev.clientY - dragging.y) * k });
  });
  graph.addEventListener("pointerup", () => { dragging = null; });

  // The box of a machine (or of the collapsed group it is in) in the drawing's coordinates.
  function boxOf(name) {
    const laid = drawing.laid;
    const unit = drawing.m.unitOf.get(name);
    const r = unit && laid.units[unit];
    return r ? { x: r.x + PAD, y: r.y + PAD, w: r.w, h: r.h } : null;
  }
  function focusOn(names) {
    const boxes = names.map(boxOf).filter(Boolean);
    if (!boxes.length) return;
    const x0 = Math.min(...boxes.map((b) => b.x)), y0 = Math.min(...boxes.map((b) => b.y));
    const x1 = Math.max(...boxes.map((b) => b.x + b.w)), y1 = Math.max(...boxes.map((b) => b.y + b.h));
    const margin = 60, least = 700;
    const w = Math.max(x1 - x0 + 2 * margin, least), h = Math.max(y1 - y0 + 2 * margin, least * 0.5);
    setView({ x: (x0 + x1) / 2 - w / 2, y: (y0 + y1) / 2 - h / 2, w, h });
    graph.dataset.focus = names.join(" ");
  }
  // A machine asked for by name (search, a drift, an event): its group opened if collapsed.
  async function reveal(name) {
    const server = cell.servers.find((s) => s.name === name);
    if (server && server.group && collapsedGroups.has(server.group)) {
      collapsedGroups.delete(server.group);
      shapeKey = shapeOf();
      await relayout();
    }
    focusOn([name]);
  }

  // ------------------------------------------------------------------ search, drift view

  function matches(server) {
    if (!query) return false;
    if (server.name.toLowerCase().includes(query) || (server.group || "").toLowerCase().includes(query)) return true;
    return server.capabilities.some((c) => c.id.toLowerCase().includes(query) || c.typeName.toLowerCase().includes(query));
  }
  // Matches highlighted, the rest dimmed (nothing hidden); `focus`: the view moves to them.
  function highlight(focus) {
    const found = cell.servers.filter(matches).map((s) => s.name);
    graph.classList.toggle("searching", Boolean(query));
    for (const [name, g] of els.machines) g.classList.toggle("match", found.includes(name));
    for (const [name, g] of els.groups) g.classList.toggle("match", cell.servers.some((s) => s.group === name && found.includes(s.name)));
    $("search-count").textContent = query ? `${found.length} found` : "";
    if (focus && found.length) {
      if (found.length === 1) reveal(found[0]); else focusOn(found);
    }
  }
  function driftOnly() {
    const on = $("drift-only").checked;
    graph.classList.toggle("drift-only", on);
    if (!on) { fit(); return; }
    const names = [...els.machines.values()].filter((g) => g.classList.contains("attention")).map((g) => g.dataset.server);
    if (names.length) focusOn(names);
  }

  // ------------------------------------------------------------------ the side panel

  // The machines an event is about: the servers its fields name (a ref's server, or a name).
  function machinesOf(e) {
    const names = new Set();
    for (const [k, v] of Object.entries(e)) {
      if (typeof v !== "string" || k === "text" || k === "time") continue;
      const head = v.split("/")[0];
      if (servers.has(head)) names.add(head);
    }
    return names;
  }
  let servers = new Set();

  function linked(parent, text, cls, name) {
    const item = li(parent, text, cls);
    if (name) {
      item.classList.add("link");
      item.tabIndex = 0;
      item.dataset.server = name;
      item.addEventListener("click", () => reveal(name));
      item.addEventListener("keydown", (ev) => { if (ev.key === "Enter") reveal(name); });
    }
    return item;
  }

  // Repeats grouped: neighbours of the same event and kind become one line with a count.
  function grouped(events) {
    const groups = [];
    for (const e of events) {
      const key = `${e.event}|${e.kind || e.reason || ""}|${e.level}`;
      const last = groups[groups.length - 1];
      if (last && last.key === key) last.items.push(e); else groups.push({ key, items: [e] });
    }
    return groups;
  }

  function drawEvents() {
    const filter = $("event-machine").value;
    const list = $("events"); list.textContent = "";
    const events = cell.events.filter((e) => !filter || machinesOf(e).has(filter));
    for (const g of grouped(events).slice(0, 40)) {
      const first = g.items[0];
      const cls = first.level === "warning" ? "drift" : "";
      const only = [...machinesOf(first)][0];
      if (g.items.length === 1) { linked(list, `${first.time.slice(11, 19)} ${first.text}`, cls, only); continue; }
      const item = li(list, "", `${cls} repeated`);
      item.dataset.count = String(g.items.length);
      const details = document.createElement("details");
      const summary = document.createElement("summary");
      const oldest = g.items[g.items.length - 1];
      const kind = first.kind || first.reason || "";
      summary.textContent = `${g.items.length} × ${first.event}${kind ? " " + kind : ""} · ${oldest.time.slice(11, 19)}–${first.time.slice(11, 19)}`;
      details.appendChild(summary);
      const inner = document.createElement("ul");
      g.items.forEach((e) => linked(inner, `${e.time.slice(11, 19)} ${e.text}`, "", [...machinesOf(e)][0]));
      details.appendChild(inner);
      item.appendChild(details);
    }
    if (!events.length) li(list, filter ? `nothing about ${filter} among the recent events` : "none yet");
  }

  function drawSide() {
    const s = cell.spec;
    $("spec").textContent = `${s.name || "?"} · generation ${s.generation} · digest ${(s.digest || "none").slice(0, 12)}${s.error ? " · SPEC REJECTED" : ""}`;
    $("spec").title = `${s.source || ""}\n${s.digest || ""}`;
    const ready = cell.ready && cell.ready.status === "True" ? "Ready" : `not ready${cell.ready ? ": " + cell.ready.reason : ""}`;
    $("pass").textContent = cell.lastPass ? `last pass ${cell.lastPass.time} · ${ready}` : "no pass yet";
    drawLeadership(cell.leadership, cell.cellSpec);
    $("undo").hidden = !(cell.edit && cell.edit.allowed);
    const drift = $("drift"); drift.textContent = "";
    $("drift-count").textContent = `(${cell.drift.length})`;
    cell.drift.slice(0, 200).forEach((d) => linked(drift, `${d.ref}: ${d.kind}: ${d.message}`, "", serverOf(d.ref)));
    if (!cell.drift.length) li(drift, "none: the cell matches the spec", "ok");
    const plan = $("plan"); plan.textContent = "";
    cell.plan.slice(0, 200).forEach((a) => li(plan, a));
    if (!cell.plan.length) li(plan, "no calls planned");
    const calls = $("calls"); calls.textContent = "";
    cell.events.filter((e) => CALL_EVENTS.has(e.event)).slice(0, 10).forEach((e) => linked(calls, `${e.time.slice(11, 19)} ${e.text}`, e.event === "wire.failed" ? "drift" : "ok", [...machinesOf(e)][0]));
    const select = $("event-machine");
    const names = cell.servers.map((x) => x.name);
    if (select.options.length !== names.length + 1) {
      const chosen = select.value;
      select.textContent = "";
      select.appendChild(new Option("every machine", ""));
      names.forEach((n) => select.appendChild(new Option(n, n)));
      select.value = names.includes(chosen) ? chosen : "";
    }
    drawEvents();
  }

  // Active/standby (wired run --ha-etcd): who calls, and who watches. Hidden when alone.
  function drawLeadership(l, cs) {
    const badge = $("leader");
    badge.hidden = !l;
    if (!l) return;
    const standby = (l.standby || []).join(", ") || "none";
    let text, state;
    if (!l.coordinationUp) {
      text = `etcd unreachable: no member calls, edits wait for etcd (${l.member})`; state = "drift";
    } else if (l.leading) {
      text = `leader: ${l.member} (this member) · standby: ${standby}`; state = "ok";
    } else {
      text = `standby: ${l.member} · leader: ${l.leader || "none"}`; state = l.leader ? "standby" : "drift";
    }
    if (cs && cs.digest) {
      // The cell follows the spec in etcd; say when this member's file (or another's) differs.
      const out = cs.outOfSync || [];
      if (!cs.inSync) {
        text += ` · this member's file differs from the cell's spec (generation ${cs.generation})`;
        state = "drift";
      } else if (out.length) {
        text += ` · out of sync: ${out.join(", ")}`;
      } else {
        text += ` · spec generation ${cs.generation} on every member`;
      }
    }
    badge.textContent = text;
    badge.className = `leader ${state}`;
    badge.title = `reason ${l.reason}; lease ${l.lease} s; etcd ${(l.endpoints || []).join(", ")}`;
  }

  // ------------------------------------------------------------------ the document, its deltas

  function rerender(touched) {
    const key = shapeOf();
    if (key !== shapeKey || !drawing) { shapeKey = key; return relayout(); }
    updateStates(touched);
    if (query) highlight(false);
    return Promise.resolve();
  }
  // The first document: the drawing first, the side's lists (drift, plan, events, 200
  // machines in the filter) once it is on screen, so that their style and layout do not
  // hold up the answer of /api/layouts and the drawing's frame (`sideAt`: when they are).
  function render(touched) {
    servers = new Set(cell.servers.map((s) => s.name));
    graph.dataset.seq = String(seq);
    if (!drawing) {
      const side = () => { drawSide(); if (!graph.dataset.sideAt) graph.dataset.sideAt = String(Math.round(performance.now())); };
      return rerender(touched).then(side, (error) => { side(); throw error; });
    }
    drawSide();
    return rerender(touched);
  }
  function whole(doc) {
    if (!graph.dataset.cellAt) graph.dataset.cellAt = String(Math.round(performance.now()));
    cell = doc; seq = doc.seq || 0; render();
  }

  function applyDelta(d, began) {
    Object.assign(cell, d.set);
    const changed = new Map(d.servers.map((s) => [s.name, s]));
    cell.servers = cell.servers.map((s) => changed.get(s.name) || s);
    const wires = new Map(cell.wires.map((w) => [wireKey(w), w]));
    for (const key of d.wiresRemoved) wires.delete(key);
    for (const w of d.wires) wires.set(wireKey(w), w);
    cell.wires = [...wires.values()];
    cell.events = [...d.events, ...cell.events].slice(0, EVENT_LIMIT);
    seq = d.seq;
    const touched = { servers: d.servers.map((x) => x.name), wires: [...d.wires.map(wireKey), ...d.wiresRemoved] };
    // Timed for the benchmark from the message's arrival (before its JSON is parsed) to
    // the frame that shows it.
    render(touched).then(() => {
      graph.dataset.updateScriptMs = (performance.now() - began).toFixed(1);
      return nextFrame();
    }).then(() => {
      graph.dataset.updateMs = (performance.now() - began).toFixed(1);
      graph.dataset.updates = String(Number(graph.dataset.updates || 0) + 1);
    });
  }

  // One message of the stream. A delta for another version than the one held: one was
  // missed (or the page was given a stale one); the whole document is asked for again.
  function receive(kind, data, began) {
    if (kind === "cell") { whole(data); return; }
    if (!cell || data.base !== seq) { resync(); return; }
    applyDelta(data, began === undefined ? performance.now() : began);
  }
  function resync() {
    resyncs += 1;
    graph.dataset.resyncs = String(resyncs);
    if (stream) stream.close();
    connect();
  }

  // ------------------------------------------------------------------ the editor: pick, undo

  // A pick and an undo go the same way: the server's diff of the spec file as it is and as it
  // would be, shown to confirm; the write names the digest that diff applied to (`base`), so
  // a file changed since the preview is refused (409) rather than written unseen.
  // Keyboard: Enter on a required capability opens its providers with the first focused;
  // the arrows move among them, Enter previews one and focuses Apply, Enter confirms;
  // Escape cancels the preview (back to the providers), then closes (back to the drawing).
  const candidateButtons = () => [...$("pick-list").querySelectorAll("button")];

  function resetPick(title) {
    preview = null;
    $("pick").hidden = false; $("pick-ref").textContent = title;
    $("pick-diff").hidden = true; $("pick-actions").hidden = true; $("pick-result").textContent = "";
    $("pick-info").textContent = ""; $("pick-hint").hidden = true;
    $("pick-list").textContent = "";
  }

  async function openPick(ref) {
    picked = ref;
    resetPick(ref);
    const list = $("pick-list");
    updateStates();
    const reply = await fetch(`/api/candidates?required=${encodeURIComponent(ref)}`);
    if (!reply.ok) { $("pick-info").textContent = await reply.text(); $("pick-close").focus(); return; }
    const found = await reply.json();
    $("pick-info").textContent = `${found.typeName}; the spec says ${found.desired || "nothing"}. Compatible providers, ${found.order}:`;
    if (!found.candidates.length) li(list, "none with room");
    found.candidates.forEach((c) => {
      const item = document.createElement("li");
      const button = document.createElement("button");
      button.dataset.provider = c.provider;
      button.dataset.rank = String(c.rank);
      const name = document.createElement("span");
      name.className = "provider";
      name.textContent = c.provider;
      const why = document.createElement("span");
      why.className = "why";
      why.textContent = c.reasons.join(" · ");
      button.append(name, why);
      button.addEventListener("click", () => showPreview({ kind: "pick", ref, provider: c.provider }));
      item.appendChild(button); list.appendChild(item);
    });
    const first = candidateButtons()[0];
    (first || $("pick-close")).focus();
  }

  async function openUndo() {
    picked = null;
    resetPick("undo the last edit");
    if (cell) updateStates();
    $("pick-info").textContent = "The spec as it was before the page's last write, restored:";
    await showPreview({ kind: "undo" });
  }

  async function showPreview(what) {
    const url = what.kind === "undo" ? "/api/undo/preview" : "/api/preview";
    const payload = what.kind === "undo" ? { digest: cell.spec.digest } : { required: what.ref, provider: what.provider, digest: cell.spec.digest };
    const reply = await fetch(url, { method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify(payload) });
    const diff = $("pick-diff"); diff.textContent = "";
    if (!reply.ok) {
      preview = null;
      diff.hidden = true; $("pick-actions").hidden = true; $("pick-hint").hidden = true;
      const message = await reply.text();
      $("pick-result").textContent = reply.status === 404 && what.kind === "undo" ? message.replace(/^nothing/, "Nothing") : `Refused (${reply.status}): ${message}`;
      $("pick-close").focus();
      return;
    }
    preview = { ...what, ...(await reply.json()) };
    diff.hidden = false;
    for (const line of preview.diff.split("\n")) {
      const span = document.createElement("span");
      span.className = line.startsWith("+") && !line.startsWith("+++") ? "add" : line.startsWith("-") && !line.startsWith("---") ? "del" : "";
      span.textContent = line + "\n"; diff.appendChild(span);
    }
    $("pick-actions").hidden = false;
    $("apply").hidden = !preview.edit.allowed;
    $("apply").textContent = what.kind === "undo" ? "Confirm undo" : "Apply";
    $("token-label").hidden = !preview.edit.tokenRequired || Boolean(sessionStorage.getItem(TOKEN_KEY));
    const blob = new Blob([preview.yaml], { type: "application/yaml" });
    $("download").href = URL.createObjectURL(blob);
    $("pick-hint").hidden = !preview.edit.allowed;
    $("pick-result").textContent = preview.edit.allowed ? "" : "Editing is off (wired run without --allow-edit): copy or download the YAML.";
    (preview.edit.allowed ? $("apply") : $("copy")).focus();
  }

  async function apply() {
    if (!preview) return;
    const done = preview;
    const headers = { "Content-Type": "application/json" };
    const token = editToken();
    if (token) headers.Authorization = `Bearer ${token}`;
    const by = $("by").value;
    const [url, payload] = done.kind === "undo"
      ? ["/api/undo", { digest: done.base, by }]
      : ["/api/edit", { required: done.ref, provider: done.provider, digest: done.base, by }];
    const reply = await fetch(url, { method: "POST", headers, body: JSON.stringify(payload) });
    const body = await reply.text();
    if (reply.ok && token) sessionStorage.setItem(TOKEN_KEY, token);
    if (reply.status === 401) { sessionStorage.removeItem(TOKEN_KEY); $("token-label").hidden = false; $("token").focus(); }
    if (!reply.ok) { $("pick-result").textContent = `Refused (${reply.status}): ${body}`; return; }
    preview = null;  // written: a second Enter writes nothing
    $("apply").hidden = true; $("pick-hint").hidden = true;
    const digest = JSON.parse(body).digest.slice(0, 12);
    $("pick-result").textContent = done.kind === "undo"
      ? `Restored the spec as it was before the last edit (digest ${digest}): the daemon applies it now.`
      : `Written (digest ${digest}): the daemon applies it now. Undo restores the spec as it was.`;
    $("pick-close").focus();
  }

  function closePick() {
    const ref = picked;
    $("pick").hidden = true; picked = null; preview = null;
    if (cell) updateStates();
    const cap = ref && document.querySelector(`g.cap[data-ref="${CSS.escape(ref)}"]`);
    if (cap) cap.focus(); else $("undo").focus();
  }
  // Escape: a preview not yet confirmed goes back to the providers; else the panel closes.
  function cancel() {
    if (preview && candidateButtons().length) {
      const chosen = preview.provider;
      preview = null;
      $("pick-diff").hidden = true; $("pick-actions").hidden = true; $("pick-result").textContent = "";
      $("pick-hint").hidden = true;
      const back = candidateButtons().find((b) => b.dataset.provider === chosen) || candidateButtons()[0];
      back.focus();
      return;
    }
    closePick();
  }
  $("pick").addEventListener("keydown", (ev) => {
    if (ev.key === "Escape") { ev.preventDefault(); cancel(); return; }
    const buttons = candidateButtons();
    const at = buttons.indexOf(document.activeElement);
    if (at < 0) return;
    const to = { ArrowDown: at + 1, ArrowUp: at - 1, Home: 0, End: buttons.length - 1 }[ev.key];
    if (to === undefined) return;
    ev.preventDefault();
    buttons[Math.max(0, Math.min(buttons.length - 1, to))].focus();
  });

  $("apply").addEventListener("click", apply);
  $("cancel").addEventListener("click", cancel);
  $("undo").addEventListener("click", openUndo);
  $("copy").addEventListener("click", () => { if (preview) navigator.clipboard.writeText(preview.yaml).catch(() => {}); });
  $("pick-close").addEventListener("click", closePick);
  $("search").addEventListener("input", (e) => { query = e.target.value.trim().toLowerCase(); if (drawing) highlight(true); });
  $("search").addEventListener("keydown", (e) => { if (e.key === "Enter" && drawing) highlight(true); });
  $("fit").addEventListener("click", fit);
  $("zoom-in").addEventListener("click", () => zoom(1 / 1.4));
  $("zoom-out").addEventListener("click", () => zoom(1.4));
  $("drift-only").addEventListener("change", driftOnly);
  $("collapse").addEventListener("click", () => { cell.servers.forEach((s) => s.group && collapsedGroups.add(s.group)); rerender().then(fit); });
  $("expand").addEventListener("click", () => { collapsedGroups.clear(); rerender().then(fit); });
  $("event-machine").addEventListener("change", () => { if (cell) drawEvents(); });

  // The stream, from the version the page holds (`since`, EPOCH.SEQ), or from the whole.
  function connect(since) {
    stream = new EventSource(`/api/stream${since ? `?since=${encodeURIComponent(since)}` : ""}`);
    if (!graph.dataset.streamAt) graph.dataset.streamAt = String(Math.round(performance.now()));
    stream.addEventListener("cell", (e) => receive("cell", JSON.parse(e.data)));
    stream.addEventListener("delta", (e) => { const began = performance.now(); receive("delta", JSON.parse(e.data), began); });
    stream.onopen = () => { $("live").textContent = "live"; $("live").className = "live on"; };
    const mine = stream;
    stream.onerror = () => {
      if (mine !== stream) return;
      $("live").className = "live off";
      if (stream.readyState !== EventSource.CLOSED) { $("live").textContent = "reconnecting…"; return; }
      // Refused (429: too many pages follow the cell): EventSource gives up; try again later.
      $("live").textContent = "not live: the daemon refused the stream (too many pages open?)";
      setTimeout(connect, 5000);
    };
  }
  // The first document is /api/cell, which index.html preloads beside the scripts; the
  // stream then starts from its version. Without it (an error), the stream sends the whole.
  async function begin() {
    try {
      const reply = await fetch("/api/cell");
      const version = reply.headers.get("X-Wired-Version");
      if (!reply.ok || !version) throw new Error(`/api/cell: ${reply.status}`);
      whole(await reply.json());
      connect(version);
    } catch (_) {
      connect();
    }
  }
  // For the browser tests: a message as the stream would deliver it (a gap, made on purpose).
  window.wiredPage = { receive };
  keepToken();
  begin();
})();
