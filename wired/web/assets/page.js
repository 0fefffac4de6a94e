// The operator's page: draws /api/cell as SVG and redraws on each Server-Sent Event.
// Plain JavaScript, no library, no network beyond the daemon: plant networks are offline.
"use strict";
(function () {
  const NS = "http://www.w3.org/2000/svg";
  const W = 230, HEAD = 24, ROW = 19, GAP_X = 70, GAP_Y = 36, PAD = 12;
  const TOKEN_KEY = "wired.editToken";
  let cell = null, query = "", picked = null, preview = null;
  const $ = (id) => document.getElementById(id);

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

  function el(tag, attrs, text) {
    const node = document.createElementNS(NS, tag);
    for (const [k, v] of Object.entries(attrs || {})) node.setAttribute(k, v);
    if (text !== undefined) node.textContent = text;
    return node;
  }
  function li(parent, html, cls) {
    const item = document.createElement("li");
    item.textContent = html;
    if (cls) item.className = cls;
    parent.appendChild(item);
    return item;
  }
  function short(actor) { return actor.split(/[;=]/).pop(); }

  function visible(server) {
    if (!query) return true;
    if (server.name.toLowerCase().includes(query)) return true;
    return server.capabilities.some((c) => c.id.toLowerCase().includes(query) || c.typeName.toLowerCase().includes(query));
  }

  function rowsOf(server) {
    const rows = [];
    const actors = [...new Set(server.capabilities.map((c) => c.actor))];
    for (const actor of actors) {
      if (actors.length > 1 && actor) rows.push({ actor });
      const caps = server.capabilities.filter((c) => c.actor === actor);
      caps.filter((c) => !c.provided).forEach((c) => rows.push({ cap: c }));
      caps.filter((c) => c.provided).forEach((c) => rows.push({ cap: c }));
    }
    if (!rows.length) rows.push({ note: server.up ? "no capabilities" : "not seen: down" });
    return rows;
  }

  function drawGraph() {
    const svg = $("graph");
    svg.textContent = "";
    const servers = cell.servers.filter(visible);
    const width = Math.max($("graph-scroll").clientWidth - 4, W + 2 * PAD);
    const cols = Math.max(1, Math.floor((width - PAD) / (W + GAP_X)));
    const anchors = {};
    const wiresLayer = el("g", { class: "wires" });
    const boxes = el("g", { class: "machines" });
    let y = PAD, maxH = 0, col = 0;
    servers.forEach((server, i) => {
      if (col === cols) { col = 0; y += maxH + GAP_Y; maxH = 0; }
      const x = PAD + col * (W + GAP_X);
      col += 1;
      const rows = rowsOf(server);
      const h = HEAD + rows.length * ROW + 6;
      maxH = Math.max(maxH, h);
      const up = server.up ? "up" : "down";
      const g = el("g", { class: `machine ${up}`, "data-server": server.name, "data-up": String(server.up), transform: `translate(${x},${y})` });
      g.appendChild(el("rect", { class: "box", width: W, height: h, rx: 4 }));
      g.appendChild(el("rect", { class: "head", width: W, height: HEAD, rx: 4 }));
      g.appendChild(el("text", { class: "name", x: 8, y: 16 }, server.name));
      const badge = server.suspended ? "suspended" : (server.up ? "● up" : "✕ down");
      g.appendChild(el("text", { class: "badge", x: W - 8, y: 16, "text-anchor": "end", "data-testid": "server-state" }, badge));
      const title = el("title", {}, `${server.name} ${server.endpoint} (${up}${server.remembered ? ", as last seen" : ""})`);
      g.appendChild(title);
      rows.forEach((row, r) => {
        const ry = HEAD + 3 + r * ROW;
        if (row.actor) { g.appendChild(el("text", { class: "actor", x: 8, y: ry + 13 }, `actor ${short(row.actor)}`)); return; }
        if (row.note) { g.appendChild(el("text", { class: "actor", x: 8, y: ry + 13 }, row.note)); return; }
        const c = row.cap;
        const kind = c.provided ? "provided" : "required";
        const cg = el("g", { class: `cap ${kind}`, "data-ref": c.ref, "data-kind": kind, "data-state": c.state || "" });
        if (picked === c.ref) cg.classList.add("selected");
        cg.appendChild(el("rect", { class: "row", x: 2, y: ry, width: W - 4, height: ROW - 1 }));
        if (c.provided) {
          cg.appendChild(el("circle", { class: "prov", cx: 14, cy: ry + 9, r: 7 }));
          cg.appendChild(el("text", { class: "marker", x: 14, y: ry + 12, "text-anchor": "middle" }, "P"));
        } else {
          cg.appendChild(el("rect", { class: "req", x: 7, y: ry + 2, width: 14, height: 14 }));
          cg.appendChild(el("text", { class: "marker", x: 14, y: ry + 12, "text-anchor": "middle" }, "R"));
        }
        cg.appendChild(el("text", { class: "id", x: 26, y: ry + 13 }, c.id));
        const note = c.provided ? `${c.typeName}${c.maxWirings ? ` ${c.consumers}/${c.maxWirings}` : ""}` : (c.state === "ok" ? c.typeName : c.state === "drift" ? c.reason : c.state);
        const label = note.length > 16 ? note.slice(0, 15) + "…" : note;
        cg.appendChild(el("text", { class: `type ${c.state || ""}`, x: W - 8, y: ry + 13, "text-anchor": "end" }, label));
        cg.appendChild(el("title", {}, `${c.ref} (${kind}, ${c.type})${c.message ? "\n" + c.message : ""}`));
        if (!c.provided) cg.addEventListener("click", () => openPick(c.ref));
        g.appendChild(cg);
        anchors[c.ref] = { x: c.provided ? x : x + W, y: y + ry + 9, provided: c.provided };
      });
      boxes.appendChild(g);
    });
    for (const wire of cell.wires) {
      const a = anchors[wire.required], b = anchors[wire.provider];
      if (!a || !b) continue;
      const dx = Math.max(50, Math.abs(b.x - a.x) / 3);
      const d = `M${a.x},${a.y} C${a.x + dx},${a.y} ${b.x - dx},${b.y} ${b.x},${b.y}`;
      const cls = `wire ${wire.state}${wire.missing ? " missing" : ""}`;
      const path = el("path", { class: cls, d, "data-required": wire.required, "data-provider": wire.provider, "data-state": wire.state });
      path.appendChild(el("title", {}, `${wire.required} → ${wire.provider}: ${wire.state}${wire.reason ? " (" + wire.reason + ")" : ""}${wire.missing ? ", the spec's wire, not in the cell" : ""}`));
      wiresLayer.appendChild(path);
    }
    svg.appendChild(boxes);
    svg.appendChild(wiresLayer);
    svg.setAttribute("width", Math.max(width, PAD + cols * (W + GAP_X)));
    svg.setAttribute("height", y + maxH + PAD);
  }

  function drawSide() {
    const s = cell.spec;
    $("spec").textContent = `${s.name || "?"} · generation ${s.generation} · digest ${(s.digest || "none").slice(0, 12)}${s.error ? " · SPEC REJECTED" : ""}`;
    $("spec").title = `${s.source || ""}\n${s.digest || ""}`;
    const ready = cell.ready && cell.ready.status === "True" ? "Ready" : `not ready${cell.ready ? ": " + cell.ready.reason : ""}`;
    $("pass").textContent = cell.lastPass ? `last pass ${cell.lastPass.time} · ${ready}` : "no pass yet";
    drawLeadership(cell.leadership);
    const drift = $("drift"); drift.textContent = "";
    $("drift-count").textContent = `(${cell.drift.length})`;
    cell.drift.forEach((d) => li(drift, `${d.ref}: ${d.kind}: ${d.message}`));
    if (!cell.drift.length) li(drift, "none: the cell matches the spec", "ok");
    const plan = $("plan"); plan.textContent = "";
    cell.plan.forEach((a) => li(plan, a));
    if (!cell.plan.length) li(plan, "no calls planned");
    const calls = $("calls"); calls.textContent = "";
    cell.calls.slice(0, 10).forEach((e) => li(calls, `${e.time.slice(11, 19)} ${e.text}`, e.event === "wire.failed" ? "drift" : "ok"));
    const events = $("events"); events.textContent = "";
    cell.events.slice(0, 40).forEach((e) => {
      li(events, `${e.time.slice(11, 19)} ${e.text}`, e.level === "warning" ? "drift" : "");
    });
  }

  // Active/standby (wired run --ha-etcd): who calls, and who watches. Hidden when alone.
  function drawLeadership(l) {
    const badge = $("leader");
    badge.hidden = !l;
    if (!l) return;
    const standby = (l.standby || []).join(", ") || "none";
    let text, state;
    if (!l.coordinationUp) {
      text = `etcd unreachable: no member calls (${l.member})`; state = "drift";
    } else if (l.leading) {
      text = `leader: ${l.member} (this member) · standby: ${standby}`; state = "ok";
    } else {
      text = `standby: ${l.member} · leader: ${l.leader || "none"}`; state = l.leader ? "standby" : "drift";
    }
    badge.textContent = text;
    badge.className = `leader ${state}`;
    badge.title = `reason ${l.reason}; lease ${l.lease} s; etcd ${(l.endpoints || []).join(", ")}`;
  }

  function render(next) { cell = next; drawGraph(); drawSide(); }

  async function openPick(ref) {
    picked = ref; preview = null;
    $("pick").hidden = false; $("pick-ref").textContent = ref;
    $("pick-diff").hidden = true; $("pick-actions").hidden = true; $("pick-result").textContent = "";
    const list = $("pick-list"); list.textContent = "";
    drawGraph();
    const reply = await fetch(`/api/candidates?required=${encodeURIComponent(ref)}`);
    if (!reply.ok) { $("pick-info").textContent = await reply.text(); return; }
    const found = await reply.json();
    $("pick-info").textContent = `${found.typeName}; the spec says ${found.desired || "nothing"}. Compatible providers, best first:`;
    if (!found.candidates.length) li(list, "none with room");
    found.candidates.forEach((c) => {
      const item = document.createElement("li");
      const button = document.createElement("button");
      button.dataset.provider = c.provider;
      button.textContent = `${c.provider} · ${c.typeName}${c.exact ? "" : " (declared compatible)"} · ${c.free === null ? "unlimited" : c.free + " free"}`;
      button.addEventListener("click", () => showPreview(ref, c.provider));
      item.appendChild(button); list.appendChild(item);
    });
  }

  async function showPreview(ref, provider) {
    const reply = await fetch("/api/preview", { method: "POST", headers: { "Content-Type": "application/json" },
      body: JSON.stringify({ required: ref, provider, digest: cell.spec.digest }) });
    const diff = $("pick-diff"); diff.textContent = ""; diff.hidden = false;
    if (!reply.ok) { diff.textContent = await reply.text(); return; }
    preview = { ref, provider, ...(await reply.json()) };
    for (const line of preview.diff.split("\n")) {
      const span = document.createElement("span");
      span.className = line.startsWith("+") && !line.startsWith("+++") ? "add" : line.startsWith("-") && !line.startsWith("---") ? "del" : "";
      span.textContent = line + "\n"; diff.appendChild(span);
    }
    $("pick-actions").hidden = false;
    $("apply").hidden = !preview.edit.allowed;
    $("token-label").hidden = !preview.edit.tokenRequired || Boolean(sessionStorage.getItem(TOKEN_KEY));
    const blob = new Blob([preview.yaml], { type: "application/yaml" });
    $("download").href = URL.createObjectURL(blob);
    $("pick-result").textContent = preview.edit.allowed ? "" : "Editing is off (wired run without --allow-edit): copy or download the YAML.";
  }

  async function apply() {
    if (!preview) return;
    const headers = { "Content-Type": "application/json" };
    const token = editToken();
    if (token) headers.Authorization = `Bearer ${token}`;
    const reply = await fetch("/api/edit", { method: "POST", headers,
      body: JSON.stringify({ required: preview.ref, provider: preview.provider, digest: cell.spec.digest, by: $("by").value }) });
    const body = await reply.text();
    if (reply.ok && token) sessionStorage.setItem(TOKEN_KEY, token);
    if (reply.status === 401) { sessionStorage.removeItem(TOKEN_KEY); $("token-label").hidden = false; }
    $("pick-result").textContent = reply.ok ? `Written (digest ${JSON.parse(body).digest.slice(0, 12)}): the daemon applies it now.` : `Refused (${reply.status}): ${body}`;
  }

  $("apply").addEventListener("click", apply);
  $("copy").addEventListener("click", () => { if (preview) navigator.clipboard.writeText(preview.yaml).catch(() => {}); });
  $("pick-close").addEventListener("click", () => { $("pick").hidden = true; picked = null; drawGraph(); });
  $("search").addEventListener("input", (e) => { query = e.target.value.trim().toLowerCase(); if (cell) drawGraph(); });
  window.addEventListener("resize", () => { if (cell) drawGraph(); });

  function connect() {
    const stream = new EventSource("/api/stream");
    stream.addEventListener("cell", (e) => render(JSON.parse(e.data)));
    stream.onopen = () => { $("live").textContent = "live"; $("live").className = "live on"; };
    stream.onerror = () => {
      $("live").className = "live off";
      if (stream.readyState !== EventSource.CLOSED) { $("live").textContent = "reconnecting…"; return; }
      // Refused (429: too many pages follow the cell): EventSource gives up; try again later.
      $("live").textContent = "not live: the daemon refused the stream (too many pages open?)";
      setTimeout(connect, 5000);
    };
  }
  keepToken();
  fetch("/api/cell").then((r) => r.json()).then(render).catch(() => {});
  connect();
})();
